// One enthalpy minimization at a fixed isotropic pressure: a minimizer (lbfgs | ipopt | fire)
// down to a hand-over tolerance, then (optionally) the Newton polish to the equilibrium
// criterion of DESIGN.md §2. Works from any state (a gas, a packing, a lattice); μ is ignored.
#pragma once
#include <string>

#include "src/model/state.h"

namespace granprobe {

struct EnthalpyMinimizationOptions {
  std::string minimizer = "lbfgs";  // lbfgs (NLopt) | ipopt | fire
  double pressure = 1.0;            // P, isotropic target (force/length)
  double handover_tol = 1e-6;       // minimizer stops at max|F|, |σ − P| below this (units of P)
  bool polish = true;               // Newton polish after the minimizer
  double tol = 1e-9;                // polish target (units of P·d and P)
  bool free_shear = false;          // h12 free (σ12 → 0); false: the cell keeps its shape
  double skin = 0.3;                // Verlet skin (d)
  long max_evaluations = 2'000'000; // minimizer budget (f/∇f evaluations)
  bool verbose = false;             // progress on stderr
  void Validate() const;
};

struct EnthalpyMinimizationSummary {
  enum class Status { kConverged, kNoConvergence, kFailure } status = Status::kFailure;
  std::string message;
  long evaluations = 0;        // f/∇f evaluations, minimizer and polish
  long minimizer_iterations = 0;
  int newton_iterations = 0;
  int list_builds = 0;          // Verlet list rebuilds
  double max_force = 0;         // P·d, non-rattlers (after the polish; all disks otherwise)
  double stress_error = 0;      // P
  int n_rattlers = 0;
  double seconds = 0;
  std::string BriefReport() const;
};

// Minimizes H = U + P·A over the positions and the cell of `state` (upper-triangular h). On
// return: positions wrapped into [0,1)², contacts refreshed (δ = 0), velocities and cell rate
// zero; control = isotropic P (σ12 strain-controlled at zero rate when free_shear is false).
EnthalpyMinimizationSummary MinimizeEnthalpy(State& state, const EnthalpyMinimizationOptions& options);

}  // namespace granprobe
