// Newton polish of a frictionless enthalpy minimum down to round-off (DESIGN.md §2 criterion at
// 10⁻⁹ or better): rattlers (FindRattlers on the overlapping pairs, μ = 0 rule) are moved just
// out of contact, one backbone disk is pinned (global translation), and Newton steps with the
// exact sparse Hessian (SimplicialLDLT, AMD ordering; a diagonal shift if it is not positive
// definite) and a backtracking line search on |∇H| are taken on backbone positions and cell.
// Energy differences are below round-off at this level, so the merit is the gradient norm.
#pragma once
#include <string>
#include <vector>

#include "solvers/minimize/enthalpy.h"

namespace granprobe {

struct PolishOptions {
  double tol = 1e-9;       // target: max |F| on non-rattlers (P·d) and |σ − P| (P)
  int max_iterations = 60;  // Newton iterations in all
  int max_rounds = 8;       // rattler detection / push-out / Newton rounds
  double max_growth = 100;  // give up when the residual exceeds this × the initial one
  bool verbose = false;
  void Validate() const;
};

struct PolishSummary {
  bool converged = false;
  int iterations = 0;
  int rounds = 0;
  int n_rattlers = 0;
  double max_force = 0;     // P·d over non-rattlers
  double stress_error = 0;  // P
  std::string message;
};

// Polishes x (in/out) of `problem`; on return the problem was last evaluated at x.
PolishSummary PolishEquilibrium(EnthalpyProblem& problem, std::vector<double>& x,
                                const PolishOptions& options);

// Rattlers of the last evaluation of `problem` (μ = 0 rule of DESIGN.md §2).
std::vector<bool> FindProblemRattlers(const EnthalpyProblem& problem);

}  // namespace granprobe
