// The explicit DEM behind the protocols' Engine interface (src/protocols/engine.h).
#pragma once
#include "solvers/dem/dem_engine.h"
#include "solvers/dem/dem_options.h"
#include "src/model/observables.h"
#include "src/protocols/engine.h"

namespace granprobe {

class DemSolver : public Engine {
 public:
  explicit DemSolver(const DemSolverOptions& options = {});
  std::string Name() const override { return "dem"; }
  // Steps a DemEngine built from `state` (loading or relaxation options per rule.relaxation).
  // The equilibrium test runs on the static configuration every check_every steps (fast pass
  // on the pair list), and is confirmed by the shared ComputeResiduals on the exported state.
  // Checkpoints: at absolute steps that are multiples of checkpoint_every (rounded up to a
  // multiple of check_every) the pair list is rebuilt and the state exported; resuming from
  // it reproduces the trajectory bit for bit.
  // An equilibrium_tol below DemToleranceBound(state) is an InputError, before any step.
  AdvanceSummary Advance(State& state, const StopRule& rule, const AdvanceOptions& options) override;
  double SmallestTolerance(const State& state) const override { return DemToleranceBound(state); }
  const DemSolverOptions& options() const { return options_; }

 private:
  DemSolverOptions options_;
};

// Removes the integrator data of a DemEngine from state.extra (after a protocol changed the
// contacts or parameters, the stored forces are stale).
void ClearDemData(State& state);

// InputError unless `tol` is at least DemToleranceBound(state): the message names the tolerance,
// the rounding floor of the state's positions and the smallest tolerance accepted.
void RequireReachableDemTolerance(const State& state, double tol);

}  // namespace granprobe
