// SolveStepIpopt: the quasistatic step as a constrained optimisation (ipopt_step_nlp.h),
// independent of the Newton solver except for the shared residual. Per sub-step:
//   1. stage 1 — the full complementarity problem (every contact kFree) solved by Ipopt:
//      identifies which contacts slide and in which direction;
//   2. stage 2 — the same NLP with the identified complementarity imposed exactly (stick:
//      s = 0; sliding: the cone equality, s of one sign), a square feasibility problem solved
//      to the equilibrium tolerance; the identification is corrected (cone violated → slide,
//      slip of the wrong sign → stick, opened/closed contacts, new overlaps added with δ = 0
//      at that configuration) and stage 2 repeated until the set is stable;
//   3. verification through the shared Coulomb law: the residual of the Newton solver's own
//      formulation (kCoulomb, unshifted δ) at the solution, and the complementarity gap.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "solvers/quasistatic/ipopt_step_nlp.h"
#include "solvers/quasistatic/topology.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/contact_law.h"
#include "src/model/error.h"
#include "src/model/neighbors.h"

namespace granprobe {

namespace {

using quasistatic::SlipMode;
using Key = std::tuple<int, int, int, int>;

Key MakeKey(int i, int j, const Int2& k) {
  if (i > j || (i == j && (k[0] < 0 || (k[0] == 0 && k[1] < 0)))) return {j, i, -k[0], -k[1]};
  return {i, j, k[0], k[1]};
}

// Complementarity residual of one contact (P·d) with friction limit `limit` (μF_N, or a
// frozen threshold): cone violation max(0, |F_T| − limit) and, for a slip s, min(K_T|s|,
// distance to the cone on the side of the slip) (0 iff the slip is at the cone, with the force
// opposing it: F_T = −sign(s)·limit).
double Complementarity(double limit, double ft, double slip, double kt) {
  double v = std::max(0.0, std::abs(ft) - limit);
  if (slip > 0) v = std::max(v, std::min(kt * slip, limit + ft));
  if (slip < 0) v = std::max(v, std::min(-kt * slip, limit - ft));
  return v;
}

// Overlapping non-rattler pairs at x that are not contacts of `sys` (k relative to the
// unwrapped positions of the reference).
std::vector<ResidualContact> NewOverlaps(const ResidualSystem& sys, const Eigen::VectorXd& x) {
  const State& ref = sys.reference();
  const Mat2 def = Mat2::Identity() - FromVec3(sys.Strain(x));
  const Cell cell(def * ref.cell.h());
  const int n = ref.NumDisks();
  std::vector<Vec2> wrapped(n);
  std::vector<Int2> w(n);
  for (int i = 0; i < n; ++i) {
    const Vec2 s = cell.ToReduced(def * ref.Position(i) + (sys.rattler()[i] ? Vec2::Zero() : sys.Displacement(x, i)));
    w[i] = Int2(static_cast<int>(std::floor(s[0])), static_cast<int>(std::floor(s[1])));
    wrapped[i] = s - w[i].cast<double>();
  }
  std::set<Key> existing;
  for (const ResidualContact& c : sys.contacts()) existing.insert(MakeKey(c.i, c.j, c.k));
  std::vector<ResidualContact> out;
  for (PairCandidate p : FindPairs(cell, wrapped, ref.radius, 0.0)) {
    p.k = p.k - w[p.j] + w[p.i];
    if (sys.rattler()[p.i] || sys.rattler()[p.j] || existing.count(MakeKey(p.i, p.j, p.k))) continue;
    ResidualContact c = sys.MakeContact(p.i, p.j, p.k, 0.0);
    c.branch0 = sys.Branch(x, c);
    c.rot0 = ref.radius[p.i] * sys.Rotation(x, p.i) + ref.radius[p.j] * sys.Rotation(x, p.j);
    out.push_back(c);
  }
  return out;
}

struct SubstepOutcome {
  StepSummary::Status status = StepSummary::Status::kNoConvergence;
  std::string message;
  State state;
  std::vector<ContactSlip> slips;
  int iterations = 0, rounds = 0, n_opened = 0, n_created = 0;
  std::vector<double> history;
  double gap = 0;            // max complementarity residual / P
  double gap_objective = 0;  // Σ s⁺(μF_N + F_T) + s⁻(μF_N − F_T)  (P·d²)
  double coulomb_residual = 0;  // max residual of the kCoulomb formulation / P
};

// One implicit sub-step. frozen: the friction thresholds s_c = μF_N of the reference contacts
// are kept (the variational sub-step's convex problem, SolveFrozenSubstepIpopt) and no
// contact joins; otherwise Coulomb, s_c = μF_N at the solution.
SubstepOutcome SolveSubstepIpopt(const State& reference, const StepLoad& load, const QuasistaticOptions& o,
                                 bool frozen = false) {
  SubstepOutcome out;
  ResidualSystem sys(reference, load);
  const Parameters& p = reference.params;
  const double pressure = p.pressure;
  const int n_reference = static_cast<int>(sys.contacts().size());
  std::vector<double> delta0;
  for (const ResidualContact& c : sys.contacts()) delta0.push_back(c.delta0);
  std::vector<double> thresholds;
  if (frozen) {
    Evaluation e0;
    sys.Evaluate(Eigen::VectorXd::Zero(sys.num_dofs()), ResidualOptions{}, &e0, nullptr);
    thresholds = quasistatic::FrictionThresholds(e0, p.mu);
  }
  // The friction limit of contact k at normal force fn.
  auto limit = [&](size_t k, double fn) { return frozen ? thresholds[k] : p.mu * fn; };
  auto zero_slips = [&] {
    std::vector<double> z(delta0.size(), 0.0);
    return z;
  };
  std::vector<double> slip = zero_slips();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(sys.num_dofs());
  quasistatic::StepNlpSettings s1;
  s1.verbose = o.verbosity >= 3;
  s1.tol = 1e-10;
  s1.constraint_tol = 0.5 * o.tol;  // identification only; the rounding floor is ~K_N·ε·d
  s1.max_iterations = 500;
  if (frozen) s1.thresholds = &thresholds;
  // Stage 1: the full complementarity problem.
  std::vector<SlipMode> modes(delta0.size(), SlipMode::kFree);
  quasistatic::StepNlpResult r = quasistatic::SolveStepNlp(sys, delta0, modes, x, slip, s1);
  out.iterations += r.iterations;
  out.history.insert(out.history.end(), r.violation_history.begin(), r.violation_history.end());
  if (o.verbosity >= 1)
    std::fprintf(stderr, "  ipopt stage 1: %s, %d iterations\n", r.status.c_str(), r.iterations);
  x = r.x;
  slip = r.slip;
  Evaluation ev;
  std::vector<quasistatic::ContactForces> forces = quasistatic::EvaluateShifted(sys, delta0, x, slip, &ev);
  for (size_t k = 0; k < modes.size(); ++k) {
    const auto& f = forces[k];
    if (!f.active) modes[k] = SlipMode::kOpen;
    else if (p.kt * std::max(slip[k], 0.0) > limit(k, f.fn) + f.ft) modes[k] = SlipMode::kSlidePositive;
    else if (p.kt * std::max(-slip[k], 0.0) > limit(k, f.fn) - f.ft) modes[k] = SlipMode::kSlideNegative;
    else modes[k] = SlipMode::kStick;
  }
  // Stage 2: fixed complementarity, corrected until stable.
  quasistatic::StepNlpSettings s2 = s1;
  s2.stop_at_feasibility = true;
  s2.constraint_tol = 0.25 * o.tol;
  s2.mu_init = 1e-9;
  s2.bound_push = 1e-9;
  s2.max_iterations = 200;
  const double force_tol = o.tol * pressure;
  bool stable = false;
  for (int round = 0; round < 10 && !stable; ++round) {
    ++out.rounds;
    for (size_t k = 0; k < modes.size(); ++k)
      if (modes[k] == SlipMode::kStick || modes[k] == SlipMode::kOpen) slip[k] = 0.0;
    r = quasistatic::SolveStepNlp(sys, delta0, modes, x, slip, s2);
    out.iterations += r.iterations;
    out.history.insert(out.history.end(), r.violation_history.begin(), r.violation_history.end());
    x = r.x;
    slip = r.slip;
    forces = quasistatic::EvaluateShifted(sys, delta0, x, slip, &ev);
    int changes = 0;
    for (size_t k = 0; k < modes.size(); ++k) {
      const auto& f = forces[k];
      SlipMode m = modes[k];
      if (!f.active) {
        m = SlipMode::kOpen;
      } else if (m == SlipMode::kOpen || m == SlipMode::kStick) {
        m = SlipMode::kStick;
        if (f.ft < -limit(k, f.fn) - force_tol) m = SlipMode::kSlidePositive;
        if (f.ft > limit(k, f.fn) + force_tol) m = SlipMode::kSlideNegative;
      } else if (m == SlipMode::kSlidePositive && p.kt * slip[k] < force_tol) {
        m = SlipMode::kStick;
      } else if (m == SlipMode::kSlideNegative && -p.kt * slip[k] < force_tol) {
        m = SlipMode::kStick;
      }
      changes += m != modes[k];
      modes[k] = m;
    }
    const std::vector<ResidualContact> formed = frozen ? std::vector<ResidualContact>{} : NewOverlaps(sys, x);
    for (const ResidualContact& c : formed) {
      sys.mutable_contacts().push_back(c);
      delta0.push_back(0.0);
      slip.push_back(0.0);
      modes.push_back(SlipMode::kStick);
    }
    if (o.verbosity >= 1)
      std::fprintf(stderr, "  ipopt stage 2 round %d: %s, %d iterations, %d mode changes, %zu formed\n", round,
                   r.status.c_str(), r.iterations, changes, formed.size());
    stable = r.ok && changes == 0 && formed.empty();
    if (!r.ok && changes == 0 && formed.empty()) break;  // infeasible with a stable set: give up
  }
  // Verification through the shared Coulomb law (unshifted δ).
  forces = quasistatic::EvaluateShifted(sys, delta0, x, slip, &ev);
  for (size_t k = 0; k < forces.size(); ++k) {
    const auto& f = forces[k];
    if (!f.active) continue;
    out.gap = std::max(out.gap, Complementarity(limit(k, f.fn), f.ft, slip[k], p.kt) / pressure);
    out.gap_objective +=
        std::max(slip[k], 0.0) * (limit(k, f.fn) + f.ft) + std::max(-slip[k], 0.0) * (limit(k, f.fn) - f.ft);
  }
  ResidualOptions coulomb;  // (the frozen-threshold law when frozen)
  coulomb.tangential = TangentialLaw::kCoulomb;
  if (frozen) coulomb.thresholds = &thresholds;
  Evaluation ec;
  sys.Evaluate(x, coulomb, &ec, nullptr);
  double m = 0;
  for (int q = 0; q < sys.num_disk_dofs(); ++q) m = std::max(m, std::abs(ec.residual[q]));
  for (int a = 0; a < 3; ++a)
    if (sys.StrainDof(a) >= 0) m = std::max(m, std::abs(ec.residual[sys.StrainDof(a)]) / ec.area);
  out.coulomb_residual = m / pressure;
  for (int k = 0; k < static_cast<int>(forces.size()); ++k) {
    if (k < n_reference) out.n_opened += !forces[k].active;
    else out.n_created += forces[k].active;
    if (forces[k].active && slip[k] != 0.0 && (modes[k] == SlipMode::kSlidePositive || modes[k] == SlipMode::kSlideNegative)) {
      const ResidualContact& c = sys.contacts()[k];
      ContactSlip cs;
      cs.i = c.i;
      cs.j = c.j;
      cs.k = c.k;
      cs.normal = sys.Branch(x, c).normalized();
      cs.slip = slip[k];
      out.slips.push_back(cs);
    }
  }
  const double strain = sys.Strain(x).norm();
  if (strain > o.max_strain) {
    out.status = StepSummary::Status::kLoadLimit;
    out.message = "the cell strain runs away (|eps| = " + FormatNumber(strain) + " > max_strain)";
    return out;
  }
  out.state = sys.ApplySolution(x, coulomb);
  quasistatic::SeparateRattlers(out.state, sys.rattler());
  for (int a = 0; a < 3; ++a) {
    out.state.control.mode[a] = load.stress_controlled[a] ? ControlMode::kStress : ControlMode::kStrainRate;
    out.state.control.value[a] = load.stress_controlled[a] ? load.stress_target[a] : 0.0;
  }
  std::ostringstream os;
  os << "ipopt: " << r.status << " after " << out.rounds << " active-set rounds; Coulomb residual "
     << out.coulomb_residual << ", complementarity " << out.gap << ", gap " << out.gap_objective;
  out.message = os.str();
  const bool ok = stable && out.coulomb_residual < o.tol && out.gap < o.tol;
  out.status = ok ? StepSummary::Status::kConverged : StepSummary::Status::kNoConvergence;
  return out;
}

}  // namespace

quasistatic::FrozenSubstepResult quasistatic::SolveFrozenSubstepIpopt(const State& reference, const StepLoad& load,
                                                                      const QuasistaticOptions& options) {
  options.Validate();
  reference.Validate();
  SubstepOutcome sub = SolveSubstepIpopt(reference, load, options, /*frozen=*/true);
  FrozenSubstepResult r;
  r.status = sub.status;
  r.message = sub.message;
  r.state = std::move(sub.state);
  r.iterations = sub.iterations;
  return r;
}

StepResult SolveStepIpopt(const State& state, const StepControl& control, const QuasistaticOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  options.Validate();
  state.Validate();
  state.params.Validate();
  control.Validate();
  StepResult result;
  StepSummary& s = result.summary;
  State start = state;
  const Residuals res0 = ComputeResiduals(state, FindRattlers(state));
  if (!res0.Below(options.tol)) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "SolveStepIpopt: input state not in equilibrium to tol = %.3g (residual %.3g)",
                  options.tol, res0.Max());
    Require(options.input_policy == InputPolicy::kPolish && res0.Max() <= options.max_input_residual,
            std::string(buf) + "; refused");
    const StepResult polished = Polish(state, options);
    Require(polished.summary.ok(), std::string(buf) + "; polishing failed: " + polished.summary.BriefReport());
    start = polished.state;
    s.warnings.push_back(std::string(buf) + "; polished first (Newton)");
  }
  const Vec3 sigma_in = StressVec3(start);
  State cur = start;
  const int n = options.initial_substeps;  // equal sub-steps, no adaptation
  s.status = StepSummary::Status::kConverged;
  for (int k = 1; k <= n; ++k) {
    const double t = static_cast<double>(k) / n;
    StepLoad load;
    load.stress_controlled = control.stress_controlled;
    for (int a = 0; a < 3; ++a) {
      if (control.stress_controlled[a])
        load.stress_target[a] = k == n ? control.stress_target[a] : sigma_in[a] + t * (control.stress_target[a] - sigma_in[a]);
      else
        load.strain[a] = control.strain[a] / n;
    }
    SubstepOutcome sub = SolveSubstepIpopt(cur, load, options);
    s.iterations += sub.iterations;
    s.residual_history.insert(s.residual_history.end(), sub.history.begin(), sub.history.end());
    s.message = sub.message;
    s.n_opened += sub.n_opened;
    s.n_created += sub.n_created;
    if (options.verbosity >= 1) std::fprintf(stderr, "  ipopt sub-step %d/%d: %s\n", k, n, sub.message.c_str());
    if (sub.status != StepSummary::Status::kConverged) {
      s.status = sub.status;
      s.message = "sub-step " + std::to_string(k) + "/" + std::to_string(n) + ": " + sub.message;
      break;
    }
    ++s.n_substeps;
    for (const ContactSlip& cs : sub.slips) result.slips.push_back(cs);  // per sub-step entries
    cur = std::move(sub.state);
  }
  if (s.ok()) {
    result.state = std::move(cur);
    result.strain = StrainVec3(result.state.cell, start.cell);
    result.stress = StressVec3(result.state);
    s.residuals = ComputeResiduals(result.state, FindRattlers(result.state));
    s.n_sliding = 0;
    for (const Contact& c : result.state.contacts) s.n_sliding += c.fn > 0 && c.sliding;
    s.n_slid = static_cast<int>(result.slips.size());
    if (!s.residuals.Below(options.tol)) {
      s.status = StepSummary::Status::kNoConvergence;
      s.message += "; the state-wide equilibrium check failed: " + FormatNumber(s.residuals.Max());
    }
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace granprobe
