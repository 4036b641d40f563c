// Internal to the quasistatic engine: one sub-step solved by semismooth Newton with a line
// search on the shared residual (residual.h), from an equilibrated reference state.
// Contacts form (neighbour search at converged iterates, δ = 0 from there), open (carry
// nothing) and disks leave / rejoin the system as rattlers. See docs/quasistatic.md.
#pragma once
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "solvers/quasistatic/residual.h"
#include "solvers/quasistatic/sparse_solver.h"
#include "solvers/quasistatic/topology.h"

namespace granprobe::quasistatic {

// The linear solvers reused across iterations and sub-steps (symbolic analyses cached), and
// the factorization reused as a preconditioner (LinearSolverType::kPreconditioned): the last
// factor computed (Cholesky of sym(J) while every contact sticks, LU of J with sliding),
// valid for systems with the same dofs (same rattler set and stress-controlled components).
// Newton systems are solved by GMRES on J preconditioned by it; the tangent is refactored
// only when GMRES does not reach its tolerance within `max_krylov` iterations.
struct LinearSolvers {
  CholeskySolver cholesky;
  LuSolver lu;
  // The reusable factor: which solver holds it and the dof layout it belongs to.
  enum class Factor { kNone, kCholesky, kLu };
  Factor factor = Factor::kNone;
  std::vector<bool> factor_rattlers;
  int factor_dofs = 0;
  std::array<bool, 3> factor_stress{false, false, false};
  bool force_refactor = false;  // the next solve refactors (set after a failed line search)
  int factorizations = 0;
  int krylov_iterations = 0;    // GMRES iterations, all solves
  int krylov_solves = 0;        // solves that reused an older factor
  int last_krylov = 0;          // GMRES iterations of the last solve
  bool last_reused = false;     // the last solve used an older factor
  void Invalidate() { factor = Factor::kNone; }
};

// Solves the step from `reference` (its rattlers `rattler`) to `load`. `flips` (optional,
// per disk): how often each disk left or rejoined the system in the earlier sub-steps of the
// step, so that a disk peeled and rejoined there is peeled again only without any contact.
SubstepResult SolveSubstep(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                           const QuasistaticOptions& options, LinearSolvers& solvers,
                           const SubstepGuess& guess = {}, const std::vector<int>* flips = nullptr);

// Inertia diagnosis of sym(J) at the reference under `load` (Coulomb tangent): negative pivots.
int NegativePivots(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                   const QuasistaticOptions& options);

}  // namespace granprobe::quasistatic
