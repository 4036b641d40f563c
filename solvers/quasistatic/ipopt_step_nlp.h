// Internal to the Ipopt cross-check (ipopt_step.cpp, docs/quasistatic.md "Ipopt cross-check"):
// one quasistatic step as a constrained optimisation over the disk dofs and cell strains x
// (as in ResidualSystem) and a slip s_c = s⁺_c − s⁻_c (s± ≥ 0) per contact.
//
//   tangential displacement δ_c = δ_trial,c(x) − s_c: the shared residual with
//     TangentialLaw::kStick on contacts whose delta0 is shifted by −s_c (F_T = −K_T·δ);
//   equality constraints  r(x, s) = 0 (all rows of the shared residual);
//   inequalities          μF_N − F_T ≥ 0, μF_N + F_T ≥ 0 per contact (the Coulomb cone);
//   objective             Σ_c s⁺_c (μF_N + F_T) + s⁻_c (μF_N − F_T) + ε Σ_c (s⁺_c + s⁻_c),
//                         the complementarity gap (≥ 0 on the feasible set, 0 iff every slip
//                         is at the cone in the direction of its force), ε a tiny regulariser.
// A per-contact SlipMode fixes parts of the complementarity: kStick fixes s = 0, kSlide±
// turns the matching cone inequality into an equality (s± free, s∓ = 0), kOpen drops the
// cone and fixes s = 0. Variables are scaled by L = P·d/K_N, rows by P (disk rows) and A·P
// (stress rows); exact first derivatives, limited-memory Hessian.
#pragma once
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "solvers/quasistatic/residual.h"

namespace granprobe::quasistatic {

enum class SlipMode { kFree, kStick, kSlidePositive, kSlideNegative, kOpen };

struct StepNlpSettings {
  double tol = 1e-9;              // Ipopt tol (scaled NLP error)
  double constraint_tol = 1e-9;   // stop once the max constraint violation (P·d, P) is below
  bool stop_at_feasibility = false;  // stop as soon as constraint_tol is reached (fixed modes)
  double mu_init = 1e-4;          // initial barrier parameter
  double bound_push = 1e-6;       // initial distance from the bounds (scaled units)
  double regularization = 1e-9;   // ε of the objective (dimensionless)
  double cone_relaxation = 1e-12; // cone inequalities ≥ −this (P·d), for open contacts
  int max_iterations = 3000;
  bool verbose = false;
  // Frozen thresholds (the variational sub-step's convex problem, tests/variational_test.cpp):
  // the cone is |F_T| ≤ s_c with these fixed s_c (P·d, one per contact of the system) instead
  // of μF_N. Null: Coulomb.
  const std::vector<double>* thresholds = nullptr;
};

struct StepNlpResult {
  bool ok = false;            // Ipopt reported success (or the feasibility stop)
  std::string status;         // Ipopt's return status
  Eigen::VectorXd x;          // unknowns of the residual system
  std::vector<double> slip;   // s_c per contact (length)
  int iterations = 0;
  std::vector<double> violation_history;  // max constraint violation per iteration
};

// Solves the NLP on `system` (its contacts' delta0 are overwritten during the solve and
// restored to `delta0` at the end), from (x0, s0).
StepNlpResult SolveStepNlp(ResidualSystem& system, const std::vector<double>& delta0,
                           const std::vector<SlipMode>& modes, const Eigen::VectorXd& x0,
                           const std::vector<double>& s0, const StepNlpSettings& settings);

// Per-contact forces of the shifted-δ evaluation at (x, s): F_N, F_T (P·d) and activity.
struct ContactForces {
  bool active = false;
  double fn = 0, ft = 0;
};
std::vector<ContactForces> EvaluateShifted(ResidualSystem& system, const std::vector<double>& delta0,
                                           const Eigen::VectorXd& x, const std::vector<double>& slip,
                                           Evaluation* evaluation);

// One implicit sub-step of the frozen-threshold problem (thresholds s_c = μF_N of the
// reference contacts, kept; no contact joins) by Ipopt: the cross-check of the variational
// sub-step's convex problem (QuasistaticOptions::frozen_thresholds). `state` holds the solution
// with its frozen-threshold forces.
struct FrozenSubstepResult {
  StepSummary::Status status = StepSummary::Status::kNoConvergence;
  std::string message;
  State state;
  int iterations = 0;
};
FrozenSubstepResult SolveFrozenSubstepIpopt(const State& reference, const StepLoad& load, const QuasistaticOptions& options);

}  // namespace granprobe::quasistatic
