// Protocols on a state (docs/api.md; DESIGN.md §2): assembly, biaxial compression, equilibrate.
// Each takes an Options struct (documented defaults, Validate() throwing InputError naming the
// field) and returns a Summary whose status says whether it converged: non-convergence is a
// status, never an exception.
#pragma once
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <granprobe/state.h>

namespace granprobe::api {

enum class Status { kConverged, kNoConvergence, kFailure };
const char* ToString(Status status);  // "converged" | "no_convergence" | "failure"

// Engine of the protocols: the explicit DEM (default), or the quasistatic Newton engine
// (equilibrate and biaxial only).
enum class Engine { kDem, kQuasistatic };
const char* ToString(Engine engine);  // "dem" | "quasistatic"
Engine ParseEngine(const std::string& name);  // InputError naming the text

// What a running engine reports to a progress callback.
struct Progress {
  std::int64_t step = 0;   // engine steps (absolute)
  double time = 0;         // physical time (DEM) or load parameter
  Vec3 stress{};           // σ⃗ (P)
  int n_contacts = 0;
  double residual = -1;    // last equilibrium residual tested (-1: none yet)
};
// Called every few hundred steps. An exception thrown by the callback ends the run and
// propagates to the caller (the Python module uses this for KeyboardInterrupt).
using ProgressCallback = std::function<void(const Progress&)>;

struct AdvanceSummary {
  Status status = Status::kFailure;
  std::string message;
  std::int64_t steps = 0;  // taken in this call
  double max_force_residual = 0, max_moment_residual = 0, max_stress_residual = 0;
  double seconds = 0;
  bool ok() const { return status == Status::kConverged; }
  std::string BriefReport() const;
};

struct AssembleOptions {
  int n = 5600;                         // number of disks, > 0
  double kappa = 1e4;                   // κ = K_N/P, > 0 (K_T = K_N, μ = 0 during assembly)
  std::uint64_t seed = 1;               // of the random gas
  double tol = 1e-4;                    // equilibrium criterion (P·d), > 0
  double gas_solid_fraction = 0.4;      // initial gas, in (0, 0.5]
  std::int64_t max_steps = 20'000'000;  // DEM step budget, > 0
  void Validate() const;
};
struct AssembleResult {
  State state;  // the packing (where it stopped when !summary.ok())
  AdvanceSummary summary;
};
// `granprobe assemble` (DEM): a random gas compressed at μ = 0 under P to equilibrium.
AssembleResult Assemble(const AssembleOptions& options, const ProgressCallback& progress = {});

struct EquilibrateOptions {
  std::optional<Vec3> stress;        // targets (σ11, σ22, √2σ12) in P; unset: keep the state's control
  bool fixed_cell = false;           // hold the whole cell fixed (overrides stress)
  double tol = 1e-4;                 // equilibrium criterion, > 0
  std::int64_t max_steps = 2'000'000;  // step budget, > 0
  Engine engine = Engine::kDem;
  void Validate() const;
};
struct EquilibrateResult {
  State state;
  AdvanceSummary summary;
};
// `granprobe equilibrate`: relaxes `state` to static equilibrium.
EquilibrateResult Equilibrate(const State& state, const EquilibrateOptions& options,
                              const ProgressCallback& progress = {});

struct BiaxialOptions {
  double mu = 0.3;                                  // friction during the test, ≥ 0
  std::vector<double> stops{1.2, 1.4, 1.6, 1.8};    // σ22/σ11 investigation points (> 1, increasing)
  double inertia = 1e-5;                            // inertia number of the loading, > 0
  double tol = 1e-4;                                // equilibrium criterion at the stops, > 0
  double curve_strain = 0.05;                       // curve row spacing in κ·Δε22, > 0
  std::int64_t max_loading_steps = 200'000'000;     // per loading segment, > 0
  std::int64_t max_stop_steps = 5'000'000;          // per stop equilibration, > 0
  Engine engine = Engine::kDem;
  void Validate() const;
};
struct BiaxialResult {
  Status status = Status::kFailure;
  std::string message;
  std::vector<double> ratios;     // σ22/σ11 of the equilibrated stops, in order
  std::vector<State> stops;       // the equilibrated states (control = their stress targets)
  std::vector<std::string> curve_columns;
  std::vector<std::vector<double>> curve;  // rows of the loading curve
  double seconds = 0;
  bool ok() const { return status == Status::kConverged; }
};
// `granprobe biaxial` from an assembled state.
BiaxialResult Biaxial(const State& state, const BiaxialOptions& options, const ProgressCallback& progress = {});

}  // namespace granprobe::api
