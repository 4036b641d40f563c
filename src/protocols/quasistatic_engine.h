// The quasistatic engine behind the engine-agnostic protocol interface (engine.h): a
// relaxation (equilibrate, biaxial stops) is one Newton polish at the state's control to
// QuasistaticOptions::tol (10⁻⁹ by default, whatever looser tolerance the protocol asks);
// a loading phase with strain-rate components is a sequence of strain increments
// (Δε = rate·Δt, adaptive), each solved to equilibrium, with the stress-controlled
// components at their targets. One increment counts as one engine step; time advances by Δt.
#pragma once
#include <string>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/observables.h"
#include "src/protocols/engine.h"

namespace granprobe {

struct QuasistaticEngineOptions {
  QuasistaticOptions solver;         // the Newton solver (tol, sub-steps, …)
  double strain_increment = 0.05;    // first loading increment, κ·Δε of the fastest component (> 0)
  double max_strain_increment = 0.5; // cap of the adaptive increment, κ·Δε (≥ strain_increment)
  int max_increment_halvings = 10;   // a failed increment is halved at most this many times (≥ 0)
  void Validate() const;
};

class QuasistaticEngine : public Engine {
 public:
  explicit QuasistaticEngine(QuasistaticEngineOptions options = {});
  std::string Name() const override { return "quasistatic"; }
  AdvanceSummary Advance(State& state, const StopRule& rule, const AdvanceOptions& options) override;
  double SmallestTolerance(const State& state) const override { return ReachableToleranceBound(state); }
  // Summary of the last Newton solve (diagnosis).
  const StepSummary& last_step() const { return last_; }

 private:
  QuasistaticEngineOptions options_;
  StepSummary last_;
};

}  // namespace granprobe
