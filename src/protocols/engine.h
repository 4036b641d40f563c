// The one small interface both engines implement (DESIGN.md §8): advance a state under its
// control until a condition holds. Protocols (assembly, biaxial, equilibrate) are written
// against it once; the explicit DEM (solvers/dem/dem_solver.h) implements it, the quasistatic
// engine will.
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include "src/model/observables.h"
#include "src/model/state.h"

namespace granprobe {

// What a protocol sees of a running engine (no allocation; units of DESIGN.md §1).
struct Observation {
  std::int64_t step = 0;       // engine steps (absolute, as State::step)
  double time = 0;             // physical time (DEM) or load parameter
  Vec3 stress = Vec3::Zero();  // elastic Love stress, 3-vector (P)
  Vec3 strain = Vec3::Zero();  // relative to state.reference_cell, 3-vector
  int n_disks = 0;
  int n_contacts = 0;          // contacts with h_c > 0
  int n_sliding = 0;           // contacts at the Coulomb limit
  double kinetic_energy = 0;   // of the fluctuations
  double residual = -1;        // last static residual tested (max of force, moment, stress), -1: none
  double StressRatio() const { return stress[1] / stress[0]; }  // σ22/σ11
};

// The observation of a static state: elastic stress and strain, contact and sliding counts
// (no kinetic energy). `residual` as in Observation::residual.
Observation ObserveState(const State& state, double residual = -1);

struct StopRule {
  // > 0: stop when the static configuration is in equilibrium (ComputeResiduals, DESIGN §2).
  double equilibrium_tol = 0;
  // Optional: stop as soon as this holds (checked every AdvanceOptions::check_every steps).
  std::function<bool(const Observation&)> until;
  // A relaxation (equilibrate, stops, assembly) uses the engine's relaxation settings (drag);
  // a loading path at constant rate its loading settings.
  bool relaxation = true;
};

struct AdvanceOptions {
  std::int64_t max_steps = 2'000'000;  // budget of this call (> 0)
  int check_every = 10;                // steps between checks of the stop rule (> 0)
  // Called every observe_every steps of the absolute step count (curve tables, progress).
  std::int64_t observe_every = 1000;
  std::function<void(const Observation&)> observer;
  // Every checkpoint_every absolute steps (0 = never) the engine hands a resumable state to
  // `checkpoint` (the caller writes it). Continuing from it gives a bit-identical trajectory.
  std::int64_t checkpoint_every = 0;
  std::function<void(const State&)> checkpoint;
  void Validate() const;
};

struct AdvanceSummary {
  enum class Status { kConverged, kNoConvergence, kFailure };
  Status status = Status::kFailure;
  std::string message;
  std::int64_t steps = 0;   // steps taken in this call
  Residuals residuals;      // static residuals at the end (when equilibrium was tested)
  Observation last;         // observables at the end
  double seconds = 0;
  bool ok() const { return status == Status::kConverged; }
  std::string BriefReport() const;
};

class Engine {
 public:
  virtual ~Engine() = default;
  virtual std::string Name() const = 0;
  // Advances `state` (in place) under state.control until `rule` holds or the budget is spent.
  // kConverged: the rule held; kNoConvergence: budget exhausted (state = where it stopped).
  virtual AdvanceSummary Advance(State& state, const StopRule& rule, const AdvanceOptions& options) = 0;
  // The smallest StopRule::equilibrium_tol the engine accepts on `state` (a smaller one is an
  // InputError: below what double precision resolves in its unknowns). 0: no bound.
  virtual double SmallestTolerance(const State& /*state*/) const { return 0.0; }
};

}  // namespace granprobe
