// The formulation of the variational sub-step (docs/quasistatic.md "Variational sub-step"):
// with the friction thresholds frozen, the residual is the gradient of the incremental
// potential Π up to the non-conservative terms named below, and the assembled symmetric
// tangent is Π's Hessian up to their derivatives; checked by finite differences with
// sticking, sliding, opening and forming contacts. Then the two sub-step methods against
// each other on the same probe.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "solvers/quasistatic/ipopt_step_nlp.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "solvers/quasistatic/residual.h"
#include "solvers/quasistatic/topology.h"
#include "solvers/quasistatic/variational_substep.h"
#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "tests/quasistatic_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

using quasistatic::AddFormedContacts;
using quasistatic::AddNearPairs;
using quasistatic::Builder;

// Φ_s(τ) = ∫₀^τ clamp(K_T·τ', −s, s) dτ': the elastic–perfectly-plastic tangential spring with
// frozen threshold s; Φ' = −F_T of ReturnToLimit(τ, s, K_T).
double TangentialEnergy(double tau, double s, double kt) {
  if (kt * std::abs(tau) <= s) return 0.5 * kt * tau * tau;
  return s * std::abs(tau) - 0.5 * s * s / kt;
}

// The incremental potential of a sub-step with frozen thresholds s (per contact of sys):
// Π(x) = Σ_c [½K_N·h_c₊² + Φ_s_c(δ_c)] − A_ref·Σ_a σ_target,a·ε_a (stress-controlled a),
// with h_c and δ_c the overlap and trial tangential displacement of the residual (residual.h).
double Potential(const ResidualSystem& sys, const Eigen::VectorXd& x, const std::vector<double>& s) {
  const State& ref = sys.reference();
  const Parameters& p = ref.params;
  double pi = 0;
  for (size_t k = 0; k < sys.contacts().size(); ++k) {
    const ResidualContact& c = sys.contacts()[k];
    const Vec2 b = sys.Branch(x, c);
    const ContactGeometry g = ComputeGeometry(b, ref.radius[c.i], ref.radius[c.j]);
    if (g.overlap > 0) pi += 0.5 * p.kn * g.overlap * g.overlap;
    const double rho = ref.radius[c.i] * sys.Rotation(x, c.i) + ref.radius[c.j] * sys.Rotation(x, c.j) - c.rot0;
    pi += TangentialEnergy(c.delta0 + (b - c.branch0).dot(g.t) - rho, s[k], p.kt);
  }
  const Vec3 e = sys.Strain(x);
  for (int a = 0; a < 3; ++a)
    if (sys.StrainDof(a) >= 0) pi -= ref.cell.Area() * sys.load().stress_target[a] * e[a];
  return pi;
}

// The terms of r that are not in ∇Π (r − ∇Π), per contact with force f = F_N·n + F_T·t on j,
// w = b − b0, d = |b|:
//  - the rotating frame: F_T·(w·n/d)·t on u_i (−it on u_j): r keeps the force along the
//    current t, while δ's derivative has the factor (1 − w·n/d) of t's rotation;
//  - the stress rows: r has Σ f·M_a·b (the Love stress on the current branches), ∇Π has
//    Σ (F_N·n + (1 − w·n/d)·F_T·t)·M_a·b_ref;
//  - the cell's work: r has A(ε)·σ_target, Π the reference area A_ref.
// Each is of the order of the sub-step's displacement relative to d (a few P/K_N) times the
// forces: the frame term O(μP/K_N)·F_N.
Eigen::VectorXd NonConservativeTerms(const ResidualSystem& sys, const Eigen::VectorXd& x, const Evaluation& ev) {
  const State& ref = sys.reference();
  Eigen::VectorXd out = Eigen::VectorXd::Zero(sys.num_dofs());
  const Vec3 e = sys.Strain(x);
  for (size_t k = 0; k < sys.contacts().size(); ++k) {
    const ResidualContact& c = sys.contacts()[k];
    const Vec2 b = sys.Branch(x, c);
    const ContactGeometry g = ComputeGeometry(b, ref.radius[c.i], ref.radius[c.j]);
    const double fn = NormalForce(g.overlap, ref.params.kn);
    const double ft = ev.contacts[k].ft;
    const double stretch = 1.0 - (b - c.branch0).dot(g.n) / g.distance;
    const Vec2 frame = ft * (1.0 - stretch) * g.t;
    for (int q = 0; q < 2; ++q) {
      if (sys.DiskDof(c.i, q) >= 0) out[sys.DiskDof(c.i, q)] += frame[q];
      if (sys.DiskDof(c.j, q) >= 0) out[sys.DiskDof(c.j, q)] -= frame[q];
    }
    const Vec2 f = fn * g.n + ft * g.t, f_pi = fn * g.n + stretch * ft * g.t;
    for (int a = 0; a < 3; ++a) {
      if (sys.StrainDof(a) < 0) continue;
      Vec3 unit = Vec3::Zero();
      unit[a] = 1;
      const Mat2 m = FromVec3(unit);
      out[sys.StrainDof(a)] += f.dot(m * b) - f_pi.dot(m * c.branch_ref);
    }
  }
  (void)e;
  for (int a = 0; a < 3; ++a)
    if (sys.StrainDof(a) >= 0) out[sys.StrainDof(a)] -= (ev.area - ref.cell.Area()) * sys.load().stress_target[a];
  return out;
}

// A frictional configuration (the residual tests' squeezed gas): contacts with δ inside the
// cone, every third driven past its limit, the pairs within a small gap added as open
// contacts (they form under the increment), mixed stress/strain control.
struct Configuration {
  std::unique_ptr<ResidualSystem> sys;
  Eigen::VectorXd x;
  std::vector<double> thresholds;
};

Configuration MakeConfiguration() {
  const State& st = testing::QsPacking();  // κ = 10³, equilibrated
  const Parameters& p = st.params;
  StepLoad load;
  load.stress_controlled = {true, false, true};
  load.stress_target = StressVec3(st) + Vec3(-0.02, 0.03, 0.008);
  load.strain = Vec3(0.0, 1e-3, 0.0);
  Builder builder(st, load, FindRattlers(st));
  Configuration out;
  out.sys = builder.Build();
  const int formed = AddNearPairs(*out.sys, 4e-3, builder);
  std::printf("  %d pairs within the skin join as open contacts\n", formed);
  out.sys = builder.Build();
  int k = 0;
  for (ResidualContact& c : out.sys->mutable_contacts()) {
    const double fn = p.kn * (st.radius[c.i] + st.radius[c.j] - c.branch_ref.norm());
    if (k++ % 3 || fn <= 0) continue;
    c.delta0 = (k % 2 ? 2.0 : -2.0) * p.mu * fn / p.kt;
  }
  // Frozen thresholds: μF_N at the reference (0 for the open pairs).
  Evaluation ev0;
  out.sys->Evaluate(Eigen::VectorXd::Zero(out.sys->num_dofs()), ResidualOptions{}, &ev0);
  for (const ContactEvaluation& ce : ev0.contacts) out.thresholds.push_back(ce.active ? p.mu * ce.fn : 0.0);
  std::mt19937_64 rx(23);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  out.x.resize(out.sys->num_dofs());
  for (int q = 0; q < out.x.size(); ++q) out.x[q] = 2e-4 * uni(rx);
  for (int q = out.sys->num_disk_dofs(); q < out.x.size(); ++q) out.x[q] *= 1e-1;
  // The open pairs closed: disk j moved towards i by its gap and a bit more.
  for (size_t c = 0; c < out.thresholds.size(); ++c) {
    if (out.thresholds[c] > 0) continue;
    const ResidualContact& rc = out.sys->contacts()[c];
    const Vec2 b = out.sys->Branch(out.x, rc);
    const double gap = b.norm() - st.radius[rc.i] - st.radius[rc.j];
    for (int q = 0; q < 2; ++q)
      if (out.sys->DiskDof(rc.j, q) >= 0) out.x[out.sys->DiskDof(rc.j, q)] -= (gap + 2e-4) * b[q] / b.norm();
  }
  return out;
}

// Counts of the contact kinds at x: sticking, sliding, open with a spring (a contact that
// opened: its threshold is frozen > 0), formed (open at the reference, closed at x).
struct Kinds {
  int sticking = 0, sliding = 0, opened = 0, formed = 0;
};
Kinds CountKinds(const ResidualSystem& sys, const Eigen::VectorXd& x, const std::vector<double>& s) {
  ResidualOptions o;
  o.thresholds = &s;
  Evaluation ev;
  sys.Evaluate(x, o, &ev);
  Kinds k;
  for (size_t c = 0; c < ev.contacts.size(); ++c) {
    const ContactEvaluation& ce = ev.contacts[c];
    if (s[c] == 0 && ce.active) ++k.formed;
    if (s[c] > 0 && !ce.active) ++k.opened;
    if (ce.active && s[c] > 0) (ce.sliding ? k.sliding : k.sticking) += 1;
  }
  std::printf("  at x: %d sticking, %d sliding, %d opened (spring kept), %d formed\n", k.sticking, k.sliding,
              k.opened, k.formed);
  return k;
}

TEST(IncrementalPotential, GradientIsTheResidualUpToTheNonConservativeTerms) {
  const Configuration cf = MakeConfiguration();
  const ResidualSystem& sys = *cf.sys;
  const Kinds kinds = CountKinds(sys, cf.x, cf.thresholds);
  ASSERT_GT(kinds.sticking, 100);
  ASSERT_GT(kinds.sliding, 30);
  ASSERT_GT(kinds.opened, 0);
  ASSERT_GT(kinds.formed, 0);
  ResidualOptions frozen;
  frozen.thresholds = &cf.thresholds;
  Evaluation ev;
  sys.Evaluate(cf.x, frozen, &ev);
  const Eigen::VectorXd terms = NonConservativeTerms(sys, cf.x, ev);
  // Central differences of Π, dof by dof; each row compared on the scale of its residual
  // kind (forces, moments, stress rows).
  const double h = 1e-7;
  double err = 0, raw = 0, fmax = 0;
  for (int q = 0; q < sys.num_dofs(); ++q) {
    Eigen::VectorXd xp = cf.x, xm = cf.x;
    xp[q] += h;
    xm[q] -= h;
    const double g = (Potential(sys, xp, cf.thresholds) - Potential(sys, xm, cf.thresholds)) / (2 * h);
    const bool strain_row = q >= sys.num_disk_dofs();
    const double scale = strain_row ? ev.area * 1.0 : 1.0;
    err = std::max(err, std::abs(ev.residual[q] - terms[q] - g) / scale);
    raw = std::max(raw, std::abs(ev.residual[q] - g) / scale);
    if (!strain_row) fmax = std::max(fmax, std::abs(ev.residual[q]));
  }
  std::printf("  max |r - N - grad Pi| = %.3e, max |r - grad Pi| = %.3e, max |N| = %.3e (forces up to %.3e)\n", err,
              raw, terms.cwiseAbs().maxCoeff(), fmax);
  EXPECT_LT(err, 1e-7 * fmax);
  // The terms are there (the check can fail without them) and small next to the forces.
  EXPECT_GT(raw, 100 * err);
  EXPECT_LT(terms.head(sys.num_disk_dofs()).cwiseAbs().maxCoeff(), 1e-2 * fmax);
}

TEST(IncrementalPotential, HessianIsTheSymmetricPartOfTheFrozenTangent) {
  const Configuration cf = MakeConfiguration();
  const ResidualSystem& sys = *cf.sys;
  const Kinds kinds = CountKinds(sys, cf.x, cf.thresholds);
  ASSERT_GT(kinds.sliding, 30);
  ASSERT_GT(kinds.opened + kinds.formed, 0);
  ResidualOptions frozen;
  frozen.thresholds = &cf.thresholds;
  frozen.fixed_pattern = true;
  ResidualOptions symmetric = frozen;
  symmetric.symmetric = true;
  Evaluation ev;
  SparseMatrix jac, hess;
  sys.Evaluate(cf.x, frozen, &ev, &jac);
  sys.Evaluate(cf.x, symmetric, &ev, &hess);
  const Eigen::MatrixXd j = Eigen::MatrixXd(jac), hs = Eigen::MatrixXd(hess);
  // The frozen tangent is the derivative of the frozen residual, and H its symmetric part.
  const Eigen::VectorXd row_scale = j.cwiseAbs().rowwise().maxCoeff().cwiseMax(1e-300);
  double fd_err = 0, hess_err = 0, pi_err = 0;
  const double h = 1e-7;
  Evaluation ep, em;
  Eigen::MatrixXd fd(sys.num_dofs(), sys.num_dofs()), fd_pi(sys.num_dofs(), sys.num_dofs());
  for (int q = 0; q < sys.num_dofs(); ++q) {
    Eigen::VectorXd xp = cf.x, xm = cf.x;
    xp[q] += h;
    xm[q] -= h;
    sys.Evaluate(xp, frozen, &ep);
    sys.Evaluate(xm, frozen, &em);
    fd.col(q) = (ep.residual - em.residual) / (2 * h);
    // ∇Π = r − N: its difference is the Hessian of Π.
    fd_pi.col(q) = (ep.residual - NonConservativeTerms(sys, xp, ep) - em.residual + NonConservativeTerms(sys, xm, em)) /
                   (2 * h);
  }
  const Eigen::MatrixXd sym_fd = 0.5 * (fd + fd.transpose());
  for (int r = 0; r < sys.num_dofs(); ++r) {
    fd_err = std::max(fd_err, (fd.row(r) - j.row(r)).cwiseAbs().maxCoeff() / row_scale[r]);
    hess_err = std::max(hess_err, (sym_fd.row(r) - hs.row(r)).cwiseAbs().maxCoeff() / row_scale[r]);
    pi_err = std::max(pi_err, (fd_pi.row(r) - hs.row(r)).cwiseAbs().maxCoeff() / row_scale[r]);
  }
  const double asym = (j - j.transpose()).cwiseAbs().maxCoeff() / row_scale.maxCoeff();
  std::printf("  |J - J_fd| %.3e, |H - sym(J_fd)| %.3e, |H - Hess(Pi)_fd| %.3e (row-scaled), |J - J^T| %.3e\n",
              fd_err, hess_err, pi_err, asym);
  EXPECT_LT(fd_err, 1e-6);
  EXPECT_LT(hess_err, 1e-6);
  // H is Π's Hessian up to the derivatives of the non-conservative terms (a few P/K_N of
  // the stiffness), and the frozen tangent itself is not symmetric (the geometric terms).
  // Their relative size: the tangential forces against K_N·d, the increment against d.
  double fmax = 0;
  for (const ContactEvaluation& ce : ev.contacts) fmax = std::max(fmax, std::abs(ce.fn));
  const State& ref = sys.reference();
  const double dmin = 2 * *std::min_element(ref.radius.begin(), ref.radius.end());
  const double bound = 10 * (ref.params.mu * fmax / (ref.params.kn * dmin) + cf.x.cwiseAbs().maxCoeff() / dmin);
  std::printf("  bound on |H - Hess(Pi)|: %.3e\n", bound);
  EXPECT_LT(pi_err, bound);
  EXPECT_GT(asym, 10 * hess_err);
}

// The frozen-threshold sub-step — the convex problem of each variational iteration, the
// thresholds s_c = μF_N of the start kept — against Ipopt on the same problem (slip
// variables, the cone |F_T| ≤ s_c, the complementarity gap as objective): the same
// equilibrium to 10⁻⁸.
TEST(IncrementalPotential, FrozenThresholdSubstepMatchesIpopt) {
  const State& st = testing::QsPacking();
  const std::vector<bool> rattler = FindRattlers(st);
  StepLoad load;
  load.stress_controlled = {true, true, true};
  load.stress_target = StressVec3(st) + Vec3(-0.02, 0.03, 0.008);
  QuasistaticOptions o;
  o.tol = 1e-11;
  o.frozen_thresholds = true;
  quasistatic::VariationalSolvers ls;
  const quasistatic::SubstepResult v = quasistatic::SolveSubstepVariational(st, rattler, load, o, ls);
  ASSERT_EQ(v.status, StepSummary::Status::kConverged) << v.message;
  const quasistatic::FrozenSubstepResult ip = quasistatic::SolveFrozenSubstepIpopt(st, load, o);
  ASSERT_EQ(ip.status, StepSummary::Status::kConverged) << ip.message;
  // The same problem: every contact of the start stays closed (an open one would keep a
  // tangential spring in the frozen residual, none in the Ipopt formulation).
  auto closed = [](const State& s) {
    int n = 0;
    for (const Contact& c : s.contacts) n += c.fn > 0;
    return n;
  };
  int sliding = 0;
  for (const Contact& c : v.state.contacts) sliding += c.fn > 0 && c.sliding;
  std::printf("  variational: %d iterations; ipopt: %d iterations; contacts %zu -> %d, %d sliding\n", v.iterations,
              ip.iterations, st.contacts.size(), closed(v.state), sliding);
  EXPECT_EQ(closed(v.state), static_cast<int>(st.contacts.size()));
  EXPECT_EQ(closed(ip.state), static_cast<int>(st.contacts.size()));
  EXPECT_GE(sliding, 10);  // the thresholds bind
  const Vec3 ev = StrainVec3(v.state.cell, st.cell), ei = StrainVec3(ip.state.cell, st.cell);
  const double de = (ev - ei).norm() / ev.norm();
  const testing::DisplacementComparison d = testing::CompareDisplacements(st, v.state, ip.state);
  std::printf("  |deps_v - deps_ipopt| / |deps| = %.3e; displacements: max diff %.3e of max %.3e\n", de, d.max_diff,
              d.max_disp);
  EXPECT_LT(de, 1e-8);
  EXPECT_LT(d.max_diff / d.max_disp, 1e-8);
  // And it is not the Coulomb equilibrium (the thresholds moved with F_N there).
  QuasistaticOptions coulomb = o;
  coulomb.frozen_thresholds = false;
  quasistatic::VariationalSolvers ls2;
  const quasistatic::SubstepResult c = quasistatic::SolveSubstepVariational(st, rattler, load, coulomb, ls2);
  ASSERT_EQ(c.status, StepSummary::Status::kConverged) << c.message;
  const double dc = (StrainVec3(c.state.cell, st.cell) - ev).norm() / ev.norm();
  std::printf("  frozen against Coulomb: |deps| differ by %.3e\n", dc);
  EXPECT_GT(dc, 1e3 * de);
}

// The factor of the previous sub-step serves only the first iteration of the next one
// (QuasistaticOptions::refactor_second_iteration): its second iteration refactors, so the
// factor then belongs to the sub-step's own system. Without the rule the inherited factor is
// kept as long as GMRES converges with it. Both give the same equilibrium.
TEST(VariationalFactor, SecondIterationRefactorsAnInheritedFactor) {
  const State& st = testing::QsPacking();
  StepLoad load;
  load.stress_controlled = {true, true, true};
  const Vec3 step(-0.004, 0.006, 0.0016);
  load.stress_target = StressVec3(st) + step;
  struct Run {
    quasistatic::SubstepResult second;
    int factorizations = 0;  // in the second sub-step
    bool own_factor = false;  // the factor at the end is of the second sub-step's system
  };
  auto run = [&](bool rule) {
    QuasistaticOptions o;
    o.refactor_second_iteration = rule;
    quasistatic::VariationalSolvers ls;
    const quasistatic::SubstepResult first = quasistatic::SolveSubstepVariational(st, FindRattlers(st), load, o, ls);
    EXPECT_EQ(first.status, StepSummary::Status::kConverged) << first.message;
    StepLoad next = load;
    next.stress_target = load.stress_target + step;
    const int f0 = ls.factorizations;
    const std::uint64_t systems0 = ls.systems_built;
    Run r;
    r.second = quasistatic::SolveSubstepVariational(first.state, first.rattler, next, o, ls,
                                                    quasistatic::SubstepGuess{&first, 1.0});
    r.factorizations = ls.factorizations - f0;
    r.own_factor = ls.factor_system > systems0;
    std::printf("  rule %d: second sub-step %d iterations, %d factorizations, own factor %d\n", rule ? 1 : 0,
                r.second.iterations, r.factorizations, r.own_factor ? 1 : 0);
    return r;
  };
  const Run with = run(true), without = run(false);
  ASSERT_EQ(with.second.status, StepSummary::Status::kConverged) << with.second.message;
  ASSERT_EQ(without.second.status, StepSummary::Status::kConverged) << without.second.message;
  ASSERT_GE(with.second.iterations, 2);  // the rule has an iteration to act on
  EXPECT_GE(with.factorizations, 1);
  EXPECT_TRUE(with.own_factor);
  EXPECT_EQ(without.factorizations, 0);  // the inherited factor serves the whole sub-step
  EXPECT_FALSE(without.own_factor);
  const Vec3 ew = StrainVec3(with.second.state.cell, st.cell), eo = StrainVec3(without.second.state.cell, st.cell);
  EXPECT_LT((ew - eo).norm() / ew.norm(), 1e-7);
}

// ... unless the inherited factor solved the first Newton system in one GMRES iteration (H + Λ
// is then the tangent there, as in an elastic sub-step): it is kept. A factor computed
// instead where a whole contact family of the lattice slides has a collective soft mode
// (QuasistaticLattice.SlidingBeyondMuPHalvesTheShearStiffness stalled with it).
TEST(VariationalFactor, AnInheritedFactorThatSolvesTheFirstSystemIsKept) {
  const State st = testing::QsLattice(1e5, 1e-5);
  const double p = StressVec3(st)[0];
  StepLoad load;
  load.stress_controlled = {true, true, true};
  const Vec3 step(0, 0, std::sqrt(2.0) * 0.1 * p);  // elastic: below μP
  load.stress_target = StressVec3(st) + step;
  QuasistaticOptions o;
  ASSERT_TRUE(o.refactor_second_iteration);
  quasistatic::VariationalSolvers ls;
  const quasistatic::SubstepResult first = quasistatic::SolveSubstepVariational(st, FindRattlers(st), load, o, ls);
  ASSERT_EQ(first.status, StepSummary::Status::kConverged) << first.message;
  StepLoad next = load;
  next.stress_target = load.stress_target + step;
  const int f0 = ls.factorizations, k0 = ls.krylov_iterations;
  const quasistatic::SubstepResult second = quasistatic::SolveSubstepVariational(first.state, first.rattler, next, o, ls);
  ASSERT_EQ(second.status, StepSummary::Status::kConverged) << second.message;
  std::printf("  second sub-step: %d iterations, %d factorizations, %d GMRES iterations\n", second.iterations,
              ls.factorizations - f0, ls.krylov_iterations - k0);
  ASSERT_GE(second.iterations, 2);  // the rule had an iteration to act on
  EXPECT_EQ(ls.factorizations - f0, 0);
  EXPECT_EQ(second.slips.size(), 0u);
}

// A factor computed where the whole horizontal contact family of the sheared lattice slides
// has a collective soft mode (their common slip against the disks' spins), which the
// per-disk shift does not see: its direction is far too long, and the line
// search takes 10⁻⁶ of it, again and again. QuasistaticOptions::collective_shift_step shifts
// every disk after such a step and refactors, and the sub-step converges with the whole
// family on its Coulomb limit. Forced here by refactoring at every element change.
TEST(VariationalFactor, CollectiveShiftGetsPastALatticesSoftMode) {
  const State st = testing::QsLattice(1e5, 1e-5);
  const double p = StressVec3(st)[0], mu = st.params.mu;
  auto shear = [&](double tau) {
    StepLoad load;
    load.stress_controlled = {true, true, true};
    load.stress_target = StressVec3(st) + Vec3(0, 0, std::sqrt(2.0) * tau);
    return load;
  };
  QuasistaticOptions o;
  quasistatic::VariationalSolvers ls0;
  const quasistatic::SubstepResult half = quasistatic::SolveSubstepVariational(st, FindRattlers(st), shear(0.2 * p), o, ls0);
  ASSERT_EQ(half.status, StepSummary::Status::kConverged) << half.message;
  ASSERT_EQ(half.slips.size(), 0u);  // elastic below μP
  o.refactor_changes_min = 0;
  o.refactor_changes_fraction = 0;
  auto beyond = [&](bool collective) {
    QuasistaticOptions q = o;
    q.collective_shift_step = collective ? QuasistaticOptions{}.collective_shift_step : 0.0;
    quasistatic::VariationalSolvers ls;
    return quasistatic::SolveSubstepVariational(half.state, half.rattler, shear(0.4 * p), q, ls);
  };
  const quasistatic::SubstepResult with = beyond(true), without = beyond(false);
  std::printf("  collective shift: %s in %d iterations; without: %s in %d iterations (residual %.3g)\n",
              ToString(with.status), with.iterations, ToString(without.status), without.iterations, without.residual);
  ASSERT_EQ(with.status, StepSummary::Status::kConverged) << with.message;
  EXPECT_GE(with.collective_shifts, 1);
  EXPECT_EQ(without.collective_shifts, 0);
  EXPECT_LE(with.iterations, 15);  // well inside the 40 of the budget that the other run exhausts
  int family = 0, sliding = 0;
  for (const Contact& c : with.state.contacts) {
    if (std::abs(with.state.Branch(c).normalized().x()) <= 0.99) continue;
    ++family;
    if (c.sliding && std::abs(std::abs(c.ft) - mu * c.fn) <= 1e-12 * c.fn) ++sliding;
  }
  EXPECT_EQ(family, st.NumDisks());
  EXPECT_EQ(sliding, family);
  EXPECT_TRUE(without.status != StepSummary::Status::kConverged || without.iterations > 3 * with.iterations);
}

// Contacts that form during a sub-step join the system at the first iterate below
// early_contact_check × tol (once per system) instead of at the converged iterate: the
// iterations that converge again with them overlap the last ones. On the test packing's
// deviatoric step, where a contact forms, both give the same equilibrium with the same
// contacts formed, and the early check needs fewer Newton iterations. Newton goes there from
// 2·10⁻³ to 10⁻⁶ to 2·10⁻¹²: the window of the default (100 × tol) holds no iterate, so the
// test takes 10⁴ × tol.
// The test packing's deviatoric step, where a contact forms (the tests of the contact
// formation rules): solved with `o`, its counts printed under `label`.
StepResult FormingContactStep(const QuasistaticOptions& o, const std::string& label) {
  const State& st = testing::QsPacking();
  const StepResult r = SolveStep(st, StressStep(StressVec3(st) + Vec3(-0.03, 0.05, 0.01)), o);
  std::printf("  %s: %s, %d Newton iterations, %d GMRES iterations, %d early rebuilds, %d searches that rebuilt, "
              "%d contacts created\n",
              label.c_str(), ToString(r.summary.status), r.summary.iterations, r.summary.krylov_iterations,
              r.summary.n_early_rebuilds, r.summary.n_moved_searches, r.summary.n_created);
  EXPECT_TRUE(r.summary.ok()) << r.summary.FullReport();
  return r;
}

// Two solutions of that step reach the same equilibrium: the same contacts created (at least
// one), δε⃗ within `bound` of |δε⃗|.
void ExpectSameEquilibrium(const StepResult& a, const StepResult& b, double bound) {
  EXPECT_GE(b.summary.n_created, 1);
  EXPECT_EQ(a.summary.n_created, b.summary.n_created);
  const double rel = (a.strain - b.strain).norm() / b.strain.norm();
  std::printf("  |deps_a - deps_b| / |deps| = %.3e\n", rel);
  EXPECT_LT(rel, bound);
}

TEST(EarlyContactCheck, FormedContactsJoinBeforeTheTolerance) {
  ASSERT_GT(QuasistaticOptions{}.early_contact_check, 0);
  QuasistaticOptions o;
  o.early_contact_check = 1e4;
  const StepResult with = FormingContactStep(o, "early_contact_check 1e4");
  o.early_contact_check = 0;
  const StepResult without = FormingContactStep(o, "early_contact_check 0");
  EXPECT_GE(with.summary.n_early_rebuilds, 1);
  EXPECT_EQ(without.summary.n_early_rebuilds, 0);
  EXPECT_LT(with.summary.iterations, without.summary.iterations);
  ExpectSameEquilibrium(with, without, 1e-6);
}

// A disk that moves far within a sub-step must not pass through the rattlers, which are
// not in the system: the contact search after a far move (contact_search_move) rejoins a
// rattler that a disk overlaps by more than a quarter of that move; shallower overlaps (a
// rattler's cage closing by a hair) are left to SeparateRattlers. A non-rattler of the test
// packing is moved into the rattler next to it until they overlap by 0.01 d.
TEST(MovedContactSearch, ARattlerThatADiskRunsIntoRejoins) {
  const State& st = testing::QsPacking();
  const std::vector<bool> rattler = FindRattlers(st);
  StepLoad load;
  load.stress_controlled = {true, true, true};
  load.stress_target = StressVec3(st);
  Builder builder(st, load, rattler);
  const auto sys = builder.Build();
  // The closest pair of a rattler and a non-rattler (reference geometry).
  int r = -1, j = -1;
  Vec2 branch = Vec2::Zero();  // from r to j
  double best = 1e300;
  const Cell cell = st.cell;
  for (int a = 0; a < st.NumDisks(); ++a) {
    if (!rattler[a]) continue;
    for (int b = 0; b < st.NumDisks(); ++b) {
      if (rattler[b] || b == sys->pinned_disk()) continue;  // the pinned disk has no dofs
      Vec2 ds = st.s[b] - st.s[a];
      ds += cell.MinimumImageShift(ds).cast<double>();
      const Vec2 bv = cell.h() * ds;
      const double gap = bv.norm() - st.radius[a] - st.radius[b];
      if (gap < best) best = gap, r = a, j = b, branch = bv;
    }
  }
  ASSERT_GE(r, 0) << "the test packing has no rattler";
  std::printf("  rattler %d, non-rattler %d, gap %.3e d\n", r, j, best);
  ASSERT_LT(best, 0.1);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(sys->num_dofs());
  const Vec2 move = -(best + 0.01) * branch.normalized();
  for (int c = 0; c < 2; ++c) x[sys->DiskDof(j, c)] = move[c];
  auto joined = [&](double deep_overlap) {
    std::vector<int> join;
    Builder b = builder;
    AddFormedContacts(*sys, x, b, &join, 2, deep_overlap);
    return std::find(join.begin(), join.end(), r) != join.end();
  };
  EXPECT_TRUE(joined(0.005)) << "the rattler run into by 0.01 d does not rejoin";
  EXPECT_FALSE(joined(0.02)) << "an overlap below the threshold rejoins";
  std::printf("  wedged (the at-tolerance rule): %d\n", static_cast<int>(joined(-1)));
}

// The contact search after a far move, forced at every iterate (a threshold of 10⁻⁹ d) on
// the deviatoric step of the test packing where a contact forms: the contact joins at the
// first iterate that overlaps it, and the equilibrium is the one of the default rules (no
// disk moves 0.02 d there), with the same contacts created, to 10⁻⁴ of |δε⃗| (measured
// 5·10⁻⁵: the formed contact's tangential spring counts from the iterate where it is
// found, a few iterations earlier than at the tolerance).
// The contact checks' pairs kept between searches (PairCandidates) are FindPairs' pairs, with
// the same image shifts in the same order, while disks move, one crosses the periodic boundary
// and the cell shears; a move beyond the margin searches again.
TEST(PairCandidates, KeptPairsAreTheSearchsPairsAsDisksMoveAndTheCellShears) {
  Parameters p;
  const State gas = testing::RandomGas(300, 0.5, 11, p);
  const std::vector<double>& radius = gas.radius;
  const double rmin = *std::min_element(radius.begin(), radius.end());
  const double skin = 0.5 * rmin;
  std::vector<Vec2> s = gas.s;  // unwrapped reduced positions
  s[0] = Vec2(1 - 1e-4, 0.5);   // disk 0 crosses x = 1 below
  Mat2 h = gas.cell.h();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  quasistatic::PairCandidates kept;
  auto compare = [&](int step) {
    const Cell cell(h);
    std::vector<Vec2> wrapped(s.size());
    for (size_t i = 0; i < s.size(); ++i) wrapped[i] = s[i] - Vec2(std::floor(s[i][0]), std::floor(s[i][1]));
    const std::vector<PairCandidate> searched = FindPairs(cell, wrapped, radius, skin);
    const std::vector<PairCandidate>& pairs = kept.Within(cell, wrapped, radius, skin);
    ASSERT_GT(searched.size(), 100u);
    ASSERT_EQ(pairs.size(), searched.size()) << "step " << step;
    for (size_t q = 0; q < pairs.size(); ++q) {
      ASSERT_EQ(pairs[q].i, searched[q].i) << "step " << step << ", pair " << q;
      ASSERT_EQ(pairs[q].j, searched[q].j) << "step " << step << ", pair " << q;
      ASSERT_EQ(pairs[q].k, searched[q].k) << "step " << step << ", pair " << q;
    }
  };
  const int steps = 40;
  int crossed_at = -1;
  for (int step = 0; step < steps; ++step) {
    compare(step);
    const Cell cell(h);
    for (size_t i = 0; i < s.size(); ++i) s[i] += cell.ToReduced(0.001 * rmin * Vec2(g(rng), g(rng)));
    s[0] += cell.ToReduced(Vec2(0.002 * rmin, 0));
    if (crossed_at < 0 && s[0][0] >= 1) crossed_at = step;
    h(0, 1) += 1e-4 * h(1, 1);  // simple shear
  }
  compare(steps);
  EXPECT_GE(crossed_at, 0);  // disk 0's wrapped position jumped by a period meanwhile
  EXPECT_LE(kept.searches(), 3);  // the moves stayed within the margin most of the time
  const int searches = kept.searches();
  s[7] += Cell(h).ToReduced(Vec2(0.3 * rmin, 0));  // beyond the margin (0.1 of the smallest radius)
  compare(steps + 1);
  EXPECT_EQ(kept.searches(), searches + 1);
}

TEST(MovedContactSearch, SearchesAtEveryIterateGiveTheSameEquilibrium) {
  ASSERT_GT(QuasistaticOptions{}.contact_search_move, 0);
  QuasistaticOptions o;
  o.early_contact_check = 0;
  const StepResult standard = FormingContactStep(o, "contact_search_move 0.02");
  o.contact_search_move = 1e-9;
  const StepResult every = FormingContactStep(o, "contact_search_move 1e-9");
  EXPECT_GE(every.summary.n_moved_searches, 1);
  EXPECT_EQ(standard.summary.n_moved_searches, 0);
  ExpectSameEquilibrium(every, standard, 1e-4);
}

// The first Newton system after a rebuild solved tightly (rebuild_forcing): on the test
// packing's deviatoric step, where a contact forms at a converged iterate (early check off),
// Newton converges again in fewer iterations than with the loose Eisenstat–Walker term
// there, to the same equilibrium with the same contacts created.
TEST(RebuildForcing, TheFirstSystemAfterARebuildIsSolvedTightly) {
  ASSERT_GT(QuasistaticOptions{}.rebuild_forcing, 0);
  QuasistaticOptions o;
  o.early_contact_check = 0;
  const StepResult tight = FormingContactStep(o, "rebuild_forcing 1e-3");
  o.rebuild_forcing = 0;
  const StepResult loose = FormingContactStep(o, "rebuild_forcing 0");
  EXPECT_LT(tight.summary.iterations, loose.summary.iterations);
  ExpectSameEquilibrium(tight, loose, 1e-6);
}

// "variational" is the only sub-step formulation; the removed semismooth one is named in
// the error, anything else is unknown (the CLI's --qs-method and the library's qs_method).
TEST(SubstepMethods, OnlyVariationalIsAccepted) {
  EXPECT_NO_THROW(CheckSubstepMethod("variational"));
  try {
    CheckSubstepMethod("semismooth");
    ADD_FAILURE() << "semismooth accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("removed"), std::string::npos) << e.what();
  }
  EXPECT_THROW(CheckSubstepMethod("newton"), InputError);
}

// A step whose sub-steps fail down to the smallest length is tried once more from its start
// with fine sub-steps (QuasistaticOptions::restart_substeps) before it is reported failed.
// Forced here with 6 Newton iterations per sub-step and two halvings: the whole load takes
// 10 iterations in one sub-step, and a quarter of it still more than 6 (the contact that forms
// at about half the load costs a rebuild), so the first attempt fails at 1/4; sixteenths of
// the load, halved where that contact forms, converge.
TEST(SubstepMethods, FailedStepRestartsWithFineSubsteps) {
  const State& st = testing::QsPacking();
  const StepControl control = StressStep(StressVec3(st) + Vec3(-0.03, 0.05, 0.01));
  QuasistaticOptions o;
  o.tol = 1e-10;
  const StepResult reference = SolveStep(st, control, o);
  ASSERT_TRUE(reference.summary.ok()) << reference.summary.FullReport();
  o.max_iterations = 6;
  o.max_halvings = 2;
  o.max_status_halvings = 2;
  o.grow_after = 1000;  // the restarted sub-steps keep their length (growth would bring back the failing ones)
  o.restart_substeps = 0;
  o.rebuild_forcing = 0;  // the rebuild's loose iterations make the quarter fail (a tight solve saves them)
  const StepResult off = SolveStep(st, control, o);
  std::printf("no restart: %s\n", off.summary.BriefReport().c_str());
  EXPECT_FALSE(off.summary.ok());
  o.restart_substeps = 16;
  const StepResult on = SolveStep(st, control, o);
  std::printf("restart: %s\n", on.summary.BriefReport().c_str());
  for (const std::string& w : on.summary.warnings) std::printf("  warning: %s\n", w.c_str());
  ASSERT_TRUE(on.summary.ok()) << on.summary.FullReport();
  ASSERT_EQ(on.summary.warnings.size(), 1u);
  EXPECT_NE(on.summary.warnings[0].find("restarted from the start of the step with sub-steps of 1/16"), std::string::npos);
  EXPECT_LT(on.summary.residuals.Max(), 1e-10);
  // The restarted path is made of sixteenths (or less), and its answer is the reference's up
  // to the path dependence of friction over different sub-step sequences.
  EXPECT_GE(on.summary.n_substeps, 16);
  const double rel = (on.strain - reference.strain).norm() / reference.strain.norm();
  std::printf("  |deps_restart - deps_reference| / |deps| = %.3e (%d against %d sub-steps)\n", rel, on.summary.n_substeps,
              reference.summary.n_substeps);
  EXPECT_LT(rel, 1e-3);
  o.restart_substeps = -1;
  EXPECT_THROW(SolveStep(st, control, o), InputError);
}

}  // namespace
}  // namespace granprobe
