// Frictionless assembly by enthalpy minimization H = U + P·A (issue 4, DESIGN.md §2;
// docs/minimize.md). From a random gas, staged minimizations at decreasing pressure
// P_k = K_N/κ_k, κ_k = initial_kappa·kappa_factor^k, up to the target κ = K_N/P: the first,
// soft stage (overlaps ~ d/κ_0) turns the gas into a packing whatever the minimizer's steps,
// each later stage starts close to its minimum. The last stage is minimized to handover_tol
// and Newton-polished to the criterion `tol`.
#pragma once
#include <string>

#include "src/model/state.h"

namespace granprobe {

struct MinimizeAssemblyOptions {
  std::string minimizer = "lbfgs";  // lbfgs (NLopt) | ipopt | fire
  double tol = 1e-9;                // equilibrium criterion of DESIGN.md §2 (P·d and P)
  double initial_kappa = 1e3;       // κ of the first stage (≥ target: a single stage at P)
  double kappa_factor = 10;         // κ ratio of successive stages (> 1)
  double stage_tol = 1e-4;          // intermediate stages: max|F|, |σ − P_k| (units of P_k)
  double handover_tol = 1e-5;       // last stage: minimizer → Newton polish (units of P)
  bool free_shear = false;          // last stage: h12 free (σ12 → 0, σ12 controlled); default:
                                    // rectangular cell, ε12 held (as the DEM assembly)
  double skin = 0.3;                // Verlet skin (d)
  long max_evaluations = 2'000'000; // per stage
  bool verbose = false;             // progress on stderr
  void Validate() const;
};

struct MinimizeAssemblySummary {
  enum class Status { kConverged, kNoConvergence, kFailure } status = Status::kFailure;
  std::string message;
  int stages = 0;
  long evaluations = 0;
  int newton_iterations = 0;
  double max_force_residual = 0;  // P·d, non-rattlers
  double stress_residual = 0;     // max |σ − σ_target| over the controlled components (P)
  double solid_fraction = 0;
  double z_backbone = 0;
  int n_rattlers = 0;
  double seconds = 0;
  std::string BriefReport() const;
};

// From a random gas (MakeRandomGas) at μ = 0 to a jammed equilibrium at the isotropic
// pressure params.pressure; `state` is replaced by the result: contacts refreshed (δ = 0),
// velocities zero, reference cell = final cell, params unchanged, control σ11 = σ22 = P and
// (rectangular cell) ε̇12 = 0 as in the DEM assembly, or σ12 = 0 with free_shear.
MinimizeAssemblySummary AssembleByMinimization(State& state, const MinimizeAssemblyOptions& options);

}  // namespace granprobe
