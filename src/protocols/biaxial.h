// Biaxial compression (DESIGN.md §2): friction switched on (δ = 0 on every contact), the cell
// rectangular, σ11 = P stress-controlled, ε22 at the constant rate set by the inertia number
// I = ε̇·√(m/P) (m the mass of a disk of diameter d), the shear component held fixed. At each
// stop σ22/σ11 = r the sample is equilibrated at constant stress (σ11, σ22, σ12) = (P, r·P, 0),
// all three components stress-controlled, and handed to the caller; loading then resumes.
// The path is tabulated (BiaxialCurveColumns) every curve_strain/κ of ε22 and at each stop.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "src/protocols/engine.h"

namespace granprobe {

struct BiaxialOptions {
  double mu = 0.3;                              // friction during the test (≥ 0)
  std::vector<double> stops{1.2, 1.4, 1.6, 1.8};  // σ22/σ11 investigation points (> 1, increasing)
  double inertia = 1e-5;                        // inertia number I of the loading (> 0)
  double tol = 1e-4;                            // equilibrium criterion at the stops (> 0)
  double curve_strain = 0.05;                   // curve row spacing in κ·Δε22 (> 0)
  std::int64_t max_loading_steps = 200'000'000;  // budget per loading segment (> 0)
  std::int64_t max_stop_steps = 5'000'000;       // budget per stop equilibration (> 0)
  void Validate() const;
};

// Columns of the curve table (one row per record; phase 0 = loading, 1 = equilibrated stop).
const std::vector<std::string>& BiaxialCurveColumns();

struct BiaxialStop {
  double ratio = 0;             // target σ22/σ11
  std::int64_t loading_steps = 0;
  std::int64_t relaxation_steps = 0;
  AdvanceSummary relaxation;    // the equilibration at the stop
};

struct BiaxialSummary {
  AdvanceSummary::Status status = AdvanceSummary::Status::kFailure;
  std::string message;
  std::vector<BiaxialStop> stops;         // completed in this call
  std::vector<std::vector<double>> curve;  // all rows so far (columns BiaxialCurveColumns)
  double seconds = 0;
  bool ok() const { return status == AdvanceSummary::Status::kConverged; }
  std::string BriefReport() const;
};

struct BiaxialCallbacks {
  // An equilibrated stop: the state (control = its stress targets) and its index in `stops`.
  std::function<void(const State&, int index, double ratio)> on_stop;
  // The curve after each stop (for incremental writing).
  std::function<void(const std::vector<std::vector<double>>&)> on_curve;
};

// Runs the test from an assembled state, or continues a checkpoint of this protocol (its
// State::extra holds the stage and the curve so far). `advance` carries the observer and the
// checkpoint writer; its max_steps is replaced by the phase budgets.
BiaxialSummary RunBiaxial(State& state, Engine& engine, const BiaxialOptions& options,
                          const BiaxialCallbacks& callbacks, AdvanceOptions advance = {});

}  // namespace granprobe
