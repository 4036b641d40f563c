// Internal to the quasistatic engine: one sub-step solved by the variational method
// (DESIGN.md §5, docs/quasistatic.md "Variational sub-step").
//
// With the friction thresholds s_c frozen, the sub-step is the minimization of the
// incremental potential (docs/quasistatic.md): C¹, piecewise quadratic, its Hessian the
// symmetric frozen-threshold tangent H. Coulomb (non-associated: s_c = μF_N(x)) couples the
// thresholds to the normal forces. Each iteration:
//   - thresholds at the current iterate (the return-mapped forces are the Coulomb ones there,
//     so the potential's gradient is the exact residual r up to the terms listed in
//     docs/quasistatic.md, tested in tests/variational_test.cpp);
//   - H + Λ factored by CHOLMOD (symbolic analysis reused), Λ a per-disk shift that gives
//     every disk's block a curvature floor (rattlers, disks whose contacts all slide, the
//     negative geometric curvature of sliding contacts: zero- or negative-curvature directions
//     of the potential, and the trust region of the step);
//   - the direction: Newton on the exact residual (GMRES on J + Λ, preconditioned by that
//     factor), or the frozen-threshold Newton direction −(H + Λ)⁻¹r when GMRES does not give
//     a descent direction of the potential;
//   - an exact line search on the directional derivative of the potential along the
//     direction, r(x + a·d)·d (secant / bisection; it passes any number of kinks at once).
// Contacts that form are found at converged iterates (neighbour search) and the sub-step goes
// on with them; rattlers that get wedged rejoin. Disks that lose their contacts stay in the
// system (their zero-curvature directions are shifted), so no disk is taken out.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "solvers/quasistatic/krylov.h"
#include "solvers/quasistatic/sparse_solver.h"
#include "solvers/quasistatic/topology.h"

namespace granprobe::quasistatic {

// The factorization kept across iterations and sub-steps (its symbolic analysis reused while
// the pattern stays within the analyzed one: CholeskySolver::set_pattern_reuse) and the
// work counters.
struct VariationalSolvers {
  VariationalSolvers() { cholesky.set_pattern_reuse(true); }
  CholeskySolver cholesky;
  GmresWorkspace gmres;  // kept between solves
  PairCandidates pair_candidates;  // the contact checks' neighbour pairs, kept between sub-steps
  // What the factor belongs to: the dof layout (rattler set, stress-controlled components),
  // and within the system it was computed for, each contact's element (open, sticking,
  // sliding, stiff side) and the shifts. A factor of the same layout is kept as long as few
  // elements change and GMRES converges with it.
  bool factor_valid = false;
  std::vector<bool> factor_rattlers;
  std::array<bool, 3> factor_stress{false, false, false};
  int factor_dofs = 0;
  // The system (numbered per construction: an address could be reused by the next one and
  // make the choice depend on the heap layout) the factor was computed for.
  std::uint64_t systems_built = 0;
  std::uint64_t factor_system = 0;
  std::vector<signed char> factor_elements;
  bool force_refactor = false;
  bool factor_collective = false;  // the factor has a collective shift (SolveSubstepVariational)
  int factorizations = 0;
  int krylov_iterations = 0;
  // CPU seconds of this thread by phase (profiling; docs/performance.md).
  double cpu_evaluate = 0, cpu_assemble = 0, cpu_factor = 0, cpu_krylov = 0, cpu_relax = 0;
};

SubstepResult SolveSubstepVariational(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                                      const QuasistaticOptions& options, VariationalSolvers& solvers,
                                      const SubstepGuess& guess = {});

}  // namespace granprobe::quasistatic
