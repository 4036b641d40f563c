// Internal to the quasistatic engine: one sub-step solved by semismooth Newton with a line
// search on the shared residual (residual.h), from an equilibrated reference state.
// Contacts form (neighbour search at converged iterates, δ = 0 from there), open (carry
// nothing) and disks leave / rejoin the system as rattlers. See docs/quasistatic.md.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "solvers/quasistatic/residual.h"
#include "solvers/quasistatic/sparse_solver.h"

namespace granprobe::quasistatic {

// The linear solvers reused across iterations and sub-steps (symbolic analyses cached), and
// an optional preconditioner: the Cholesky factor of a sticking tangent of the same dofs.
struct LinearSolvers {
  CholeskySolver cholesky;
  LuSolver lu;
  // Preconditioner (LinearSolverType::kPreconditioned): factor of sym(J) of a reference
  // tangent; valid while the rattler set (the dofs) is unchanged.
  CholeskySolver preconditioner;
  std::vector<bool> preconditioner_rattlers;
  bool preconditioner_valid = false;
  int preconditioner_uses = 0;
  int factorizations = 0;
  int gmres_iterations = 0;
};

struct SubstepResult {
  StepSummary::Status status = StepSummary::Status::kFailure;
  std::string message;
  State state;                      // the equilibrium (converged only)
  std::vector<bool> rattler;        // the system's rattler set at the end
  int iterations = 0;
  int linear_solves = 0;
  std::vector<double> history;      // max residual / P after each evaluation
  int status_changes = 0;           // reference contacts that changed stick/slide/open, + created
  int removed = 0, rejoined = 0;
  double max_strain = 0;            // max |ε⃗| over the iterates (load-limit diagnosis)
  std::vector<ContactSlip> slips;   // contacts sliding at the end, slip in this sub-step
  double residual = 0;              // final max residual / P
};

// Solves the step from `reference` (its rattlers `rattler`) to `load`.
SubstepResult SolveSubstep(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                           const QuasistaticOptions& options, LinearSolvers& solvers);

// Inertia diagnosis of sym(J) at the reference under `load` (Coulomb tangent): negative pivots.
int NegativePivots(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                   const QuasistaticOptions& options);

// Rattler-contact cleanup: pushes rattler disks out of overlap with non-rattlers so that
// they carry nothing, then refreshes the contact forces of those contacts.
void SeparateRattlers(State& state, const std::vector<bool>& rattler);

}  // namespace granprobe::quasistatic
