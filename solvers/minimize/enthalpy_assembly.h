// Frictionless assembly by enthalpy minimization H = U + P·A (issue 4, DESIGN.md §2).
#pragma once
#include <string>

#include "src/model/state.h"

namespace granprobe {

struct MinimizeAssemblyOptions {
  std::string minimizer = "lbfgs";  // lbfgs (NLopt) | ipopt | fire
  double tol = 1e-9;                // equilibrium criterion of DESIGN.md §2 (P·d)
  bool verbose = false;             // progress on stderr
  void Validate() const;
};

struct MinimizeAssemblySummary {
  enum class Status { kConverged, kNoConvergence, kFailure } status = Status::kFailure;
  std::string message;
  int stages = 0;
  long evaluations = 0;
  double max_force_residual = 0;  // P·d
  double seconds = 0;
  std::string BriefReport() const;
};

// From a random gas (MakeRandomGas) at μ = 0 to a jammed equilibrium at the isotropic
// pressure params.pressure; `state` is replaced by the result.
MinimizeAssemblySummary AssembleByMinimization(State& state, const MinimizeAssemblyOptions& options);

}  // namespace granprobe
