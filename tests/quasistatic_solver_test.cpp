// The quasistatic Newton solver (issue 5): analytic lattices (elastic shear, sliding beyond
// μP, the slip of a contact driven past the Coulomb limit), sub-step refinement, neutral and
// unloading probes on a disordered packing, bad input.
#include "solvers/quasistatic/quasistatic_solver.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>

#include <gtest/gtest.h>

#include "solvers/minimize/minimize_enthalpy.h"
#include "src/analysis/moduli.h"
#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "tests/quasistatic_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

// tol = 10⁻¹⁰ on the κ = 10³ packing; 10⁻⁹ (the default) on the κ = 10⁵ lattices, whose
// rounding floor K_N·ε_machine·d·(contacts) is ~10⁻¹⁰.
QuasistaticOptions Options(double tol = 1e-10) {
  QuasistaticOptions o;
  o.tol = tol;
  if (const char* v = std::getenv("GRANPROBE_QS_VERBOSITY")) o.verbosity = std::atoi(v);
  return o;
}

// Below μP the hexagonal lattice responds elastically to a shear stress τ: no sliding and
// δε3 = δσ3/(2·C33), C33 = (√3/4)(K_N + K_T) (DESIGN §3; prestress terms O(P/K_N)).
TEST(QuasistaticLattice, ElasticShearBelowMuP) {
  const double kn = 1e5;
  const State st = testing::QsLattice(kn, 1e-5);
  const double p = StressVec3(st)[0];
  const double tau = 0.5 * st.params.mu * p;
  const Vec3 target = StressVec3(st) + Vec3(0, 0, std::sqrt(2.0) * tau);
  const StepResult r = SolveStep(st, StressStep(target), Options(1e-9));
  std::printf("%s\n", r.summary.BriefReport().c_str());
  ASSERT_TRUE(r.summary.ok()) << r.summary.FullReport();
  const double c33 = std::sqrt(3.0) / 4 * 2 * kn;
  const ModuliSummary m = ComputeModuli(st, ModuliOptions{});
  const double expected = std::sqrt(2.0) * tau / (2 * c33);
  const double expected_exact = std::sqrt(2.0) * tau / (2 * m.c33 * kn);
  std::printf("deps3 = %.10g, analytic %.10g, from the moduli %.10g\n", r.strain[2], expected, expected_exact);
  EXPECT_EQ(r.summary.n_sliding, 0);
  EXPECT_NEAR(r.strain[2] / expected, 1.0, 1e-3);
  EXPECT_NEAR(r.strain[2] / expected_exact, 1.0, 1e-4);
  EXPECT_NEAR(r.strain[0], 0.0, 1e-3 * std::abs(expected));
  EXPECT_LT(r.summary.residuals.Max(), 1e-9);
}

// Beyond μP the contacts along the shear direction (n ∥ e1) slide (|F_T| = μF_N0 exactly at
// τ = μP); the moment balance then fixes the tangential forces of the other two families and
// the shear stiffness drops to half: ε12 = μP/(√3K_N) + (τ − μP)/((√3/2)K_N), so the
// irreversible part is (τ − μP)/(√3 K_N). Valid until the family whose normal force drops
// reaches |F_T| = μF_N, at τ ≈ 0.44P.
TEST(QuasistaticLattice, SlidingBeyondMuPHalvesTheShearStiffness) {
  const double kn = 1e5;
  const State st = testing::QsLattice(kn, 1e-5);
  const double p = StressVec3(st)[0], mu = st.params.mu;
  for (double tau : {0.33 * p, 0.4 * p}) {
    const Vec3 target = StressVec3(st) + Vec3(0, 0, std::sqrt(2.0) * tau);
    const StepResult r = SolveStep(st, StressStep(target), Options(1e-9));
    std::printf("tau = %.3f P: %s\n", tau / p, r.summary.BriefReport().c_str());
    ASSERT_TRUE(r.summary.ok()) << r.summary.FullReport();
    const double eps12 = mu * p / (std::sqrt(3.0) * kn) + (tau - mu * p) / (std::sqrt(3.0) / 2 * kn);
    const double plastic = (tau - mu * p) / (std::sqrt(3.0) * kn);
    const double elastic = tau / (std::sqrt(3.0) * kn);
    const double measured = r.strain[2] / std::sqrt(2.0);
    std::printf("  eps12 = %.8g, analytic %.8g; irreversible %.8g, analytic %.8g\n", measured, eps12,
                measured - elastic, plastic);
    EXPECT_NEAR(measured / eps12, 1.0, 2e-3);
    EXPECT_NEAR((measured - elastic) / plastic, 1.0, 2e-2);
    // One contact family in three slides: N·3 contacts, N sliding.
    EXPECT_EQ(r.summary.n_sliding, st.NumDisks());
    for (const Contact& c : r.state.contacts) {
      const Vec2 n = r.state.Branch(c).normalized();
      if (std::abs(n.x()) > 0.99) {
        EXPECT_TRUE(c.sliding);
        EXPECT_NEAR(std::abs(c.ft), mu * c.fn, 1e-12 * c.fn);
      } else {
        EXPECT_FALSE(c.sliding);
      }
    }
  }
}

// A contact driven past the Coulomb limit (every horizontal contact of the lattice sees the
// same kinematics): cell strain-controlled in pure shear ε12 = e. The relative tangential
// displacement is a·e; past a·e = μF_N/K_T the contact slides, the moment balance keeps the
// two sticking families at F_T = μF_N/2, and the analytic slip is 1.5·(a·e − μF_N/K_T) — until
// the family whose normal force drops by (√3/2)K_N·a·e slides as well (a·e ≈ 1.92 μF_N/K_T).
TEST(QuasistaticLattice, SingleContactPastTheCoulombLimitSlipsAnalytically) {
  const double kn = 1e5;
  const State st = testing::QsLattice(kn, 1e-5);
  const double mu = st.params.mu;
  const double fn = st.contacts[0].fn;
  const double a = st.Branch(st.contacts[0]).norm();
  const double onset = mu * fn / (st.params.kt * a);
  // The horizontal family (a third of the contacts) starts sliding at once. Solved in one
  // sub-step, the indeterminacy below lets the solver put the whole slip on two thirds of the
  // rows (measured: 24 of 36 contacts slid, 1.5 times the slip each); sub-steps halved while
  // more than 10 % of the contacts change status follow the onset and share it evenly.
  QuasistaticOptions o = Options(1e-9);
  o.max_status_change_fraction = 0.1;
  for (double factor : {0.5, 1.5, 1.8}) {
    const double e = factor * onset;
    const StepResult r = SolveStep(st, MixedStep({false, false, false}, Vec3::Zero(), Vec3(0, 0, std::sqrt(2.0) * e)), o);
    ASSERT_TRUE(r.summary.ok()) << r.summary.FullReport();
    const double expected = factor > 1 ? 1.5 * (a * e - mu * fn / st.params.kt) : 0.0;
    // Individual slips are indeterminate: once the horizontal contacts slide, rows can
    // counter-rotate (θ_n = θ̄ + (−1)ⁿc) at no cost, shifting slip between alternate rows; the
    // mean over the rows is fixed by the moment balance.
    int horizontal = 0;
    double mean = 0;
    for (const ContactSlip& s : r.slips) {
      if (std::abs(s.normal.x()) < 0.99) continue;
      ++horizontal;
      mean += std::abs(s.slip);
    }
    if (horizontal) mean /= horizontal;
    std::printf("e = %.2f onset: %d horizontal contacts slid, mean slip %.8g (analytic %.8g)\n", factor, horizontal,
                mean, expected);
    EXPECT_NEAR(mean, expected, 1e-3 * expected + 1e-15);
    EXPECT_EQ(horizontal, factor > 1 ? st.NumDisks() : 0);
    EXPECT_EQ(static_cast<int>(r.slips.size()), horizontal);
  }
}

// ---------------------------------------------------------------- disordered packing

TEST(QuasistaticPacking, InputIsEquilibriumOfTheFrictionalModel) {
  const State& st = testing::QsPacking();
  const Residuals res = ComputeResiduals(st, FindRattlers(st));
  std::printf("input residual %.3g\n", res.Max());
  ASSERT_LT(res.Max(), 1e-10);
}

// A neutral probe δσ⃗ ∝ σ⃗₀ on a state with δ = 0 everywhere: a proportional, isotropic load
// of a frictionless equilibrium: no contact slides.
TEST(QuasistaticPacking, NeutralProbeProducesNoSliding) {
  const State& st = testing::QsPacking();
  const Vec3 s0 = StressVec3(st);
  const PathResult r = FollowStressPath(st, s0, 2.828e-3, {1, 2, 3, 4}, Options());
  std::printf("%s\n", r.summary.BriefReport().c_str());
  ASSERT_TRUE(r.ok()) << r.summary.FullReport();
  ASSERT_EQ(r.records.size(), 4u);
  for (const PathRecord& rec : r.records) {
    std::printf("  k = %g: deps = (%.4g %.4g %.4g), sliding %d, slid %d\n", rec.amplitude, rec.deps[0], rec.deps[1],
                rec.deps[2], rec.summary.n_sliding, rec.summary.n_slid);
    EXPECT_EQ(rec.summary.n_sliding, 0);
    EXPECT_EQ(rec.summary.n_slid, 0);
    EXPECT_LT(rec.summary.residuals.Max(), 1e-10);
  }
}

// Sub-step refinement does not change the result beyond tolerance (deviatoric probe, with
// sliding contacts).
TEST(QuasistaticPacking, RefiningSubstepsDoesNotChangeTheResult) {
  const State& st = testing::QsPacking();
  const Vec3 target = StressVec3(st) + Vec3(-0.01, 0.01, 0.0);
  QuasistaticOptions coarse = Options(), fine = Options();
  fine.initial_substeps = 16;
  fine.grow_after = 1000;  // stay at 1/16
  const StepResult a = SolveStep(st, StressStep(target), coarse);
  const StepResult b = SolveStep(st, StressStep(target), fine);
  std::printf("coarse: %s\nfine:   %s\n", a.summary.BriefReport().c_str(), b.summary.BriefReport().c_str());
  ASSERT_TRUE(a.summary.ok() && b.summary.ok());
  std::printf("deps coarse (%.8g %.8g %.8g), fine (%.8g %.8g %.8g)\n", a.strain[0], a.strain[1], a.strain[2],
              b.strain[0], b.strain[1], b.strain[2]);
  EXPECT_GT(a.summary.n_sliding, 0);
  EXPECT_GE(b.summary.n_substeps, 16);
  EXPECT_LT((a.strain - b.strain).norm(), 1e-3 * a.strain.norm());
}

// GMRES preconditioned by the single-precision copy of the factor (the default above 2 M
// nonzeros of L; here forced on this small packing) reaches the same equilibria: a path with
// sliding contacts agrees with the double-precision one to the solver's tolerance, its
// Newton iterations within a few.
TEST(QuasistaticPacking, SinglePrecisionPreconditionerGivesTheSamePath) {
  const State& st = testing::QsPacking();
  QuasistaticOptions exact = Options(), single = Options();
  exact.single_precision_factor_nonzeros = 1e300;
  single.single_precision_factor_nonzeros = 0;
  const Vec3 dir(-1.0, 1.0, 0.0);
  const PathResult a = FollowStressPath(st, dir, 5e-3, {1, 2, 3, 4}, exact);
  const PathResult b = FollowStressPath(st, dir, 5e-3, {1, 2, 3, 4}, single);
  std::printf("double: %s\nsingle: %s\n", a.summary.BriefReport().c_str(), b.summary.BriefReport().c_str());
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a.records.size(), b.records.size());
  double largest = 0;
  for (size_t k = 0; k < a.records.size(); ++k) {
    const double diff = (a.records[k].deps - b.records[k].deps).norm() / a.records[k].deps.norm();
    largest = std::max(largest, diff);
    std::printf("  k = %zu: |deps_single - deps_double| / |deps| = %.3e, n_sliding %d / %d\n", k + 1, diff,
                a.records[k].summary.n_sliding, b.records[k].summary.n_sliding);
    EXPECT_LT(diff, 1e-6);
  }
  EXPECT_GT(largest, 0.0);  // the copy was used: the iterates differ in their last bits
  EXPECT_GT(a.records.back().summary.n_sliding, 0);
  EXPECT_GT(b.summary.krylov_iterations, 0);
  EXPECT_NEAR(b.summary.iterations, a.summary.iterations, 0.2 * a.summary.iterations + 2);
}

// Unloading part of the network (σ11 decreased): weak contacts open within the first
// amplitudes; the solver converges through it and reports the counts.
TEST(QuasistaticPacking, ContactsOpenDuringAnUnloadingProbe) {
  const State& st = testing::QsPacking();
  // base 10⁻² P (δσ11 down to −0.12 P): the weakest contacts of this small packing open
  // within these amplitudes whatever the details of its assembly.
  const PathResult r = FollowStressPath(st, Vec3(-1, 0, 0), 1e-2, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}, Options());
  std::printf("%s\n", r.summary.BriefReport().c_str());
  ASSERT_TRUE(r.ok()) << r.summary.FullReport();
  int opened = 0;
  for (const PathRecord& rec : r.records) {
    std::printf("  k = %g: deps = (%.4g %.4g %.4g), sliding %d, opened %d, created %d, rattlers removed %d\n",
                rec.amplitude, rec.deps[0], rec.deps[1], rec.deps[2], rec.summary.n_sliding, rec.summary.n_opened,
                rec.summary.n_created, rec.summary.n_rattlers_removed);
    EXPECT_LT(rec.summary.residuals.Max(), 1e-10);
    opened = std::max(opened, rec.summary.n_opened);
    EXPECT_GT(rec.deps[0], 0.0 * rec.deps[0] - 1.0);  // finite
  }
  EXPECT_GT(opened, 0);
  // σ11 decreased: the sample extends along 1 (compressive-positive strain decreases).
  EXPECT_LT(r.records.back().deps[0], 0.0);
}

TEST(QuasistaticPacking, NonEquilibratedInputIsRefusedOrPolished) {
  State st = testing::QsPacking();
  // Disturb: move one backbone disk by 10⁻⁴ d.
  const std::vector<bool> rat = FindRattlers(st);
  int i = 0;
  while (rat[i]) ++i;
  st.s[i] += st.cell.ToReduced(Vec2(3e-6, 0));
  EvaluateContacts(st);
  const double res = ComputeResiduals(st, FindRattlers(st)).Max();
  std::printf("disturbed residual %.3g\n", res);
  ASSERT_GT(res, 1e-6);
  QuasistaticOptions refuse = Options();
  refuse.input_policy = InputPolicy::kRefuse;
  EXPECT_THROW(QuasistaticSolver(st, refuse), InputError);
  QuasistaticOptions tight = Options();
  tight.max_input_residual = 1e-8;
  EXPECT_THROW(QuasistaticSolver(st, tight), InputError);
  QuasistaticSolver polished(st, Options());
  ASSERT_EQ(polished.warnings().size(), 1u);
  std::printf("warning: %s\n", polished.warnings()[0].c_str());
  EXPECT_LT(ComputeResiduals(polished.state(), FindRattlers(polished.state())).Max(), 1e-10);
}

TEST(QuasistaticPacking, PolishesAStateWithSlidingContactsAndImbalanceEverywhere) {
  // A state after loading (many contacts on the Coulomb limit), then every disk moved at
  // random by up to 2·10⁻⁸ d: out of balance everywhere (about 10⁻⁴, a DEM state stopped there).
  const PathResult loaded = FollowStressPath(testing::QsPacking(), Vec3(0, 1, 0), 1e-2, {4, 8, 12}, Options());
  ASSERT_TRUE(loaded.ok()) << loaded.summary.FullReport();
  State st = loaded.records.back().state;
  const std::vector<bool> rat = FindRattlers(st);
  int on_limit = 0;
  for (const Contact& c : st.contacts) on_limit += AtCoulombLimit(c.ft, c.fn, st.params.mu);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uni(-2e-8, 2e-8);
  for (int i = 0; i < st.NumDisks(); ++i)
    if (!rat[i]) st.s[i] = Cell::Wrap(st.s[i] + st.cell.ToReduced(Vec2(uni(rng), uni(rng))));
  EvaluateContacts(st);
  const double before = ComputeResiduals(st, FindRattlers(st)).Max();
  std::printf("%d contacts on the Coulomb limit, disturbed residual %.3g\n", on_limit, before);
  ASSERT_GT(on_limit, 10);
  ASSERT_GT(before, 1e-5);
  const StepResult p = Polish(st, Options());
  std::printf("%s\n", p.summary.BriefReport().c_str());
  ASSERT_TRUE(p.summary.ok()) << p.summary.FullReport();
  EXPECT_LT(ComputeResiduals(p.state, FindRattlers(p.state)).Max(), 1e-9);
  // Near the disturbed state: the disks move by about the disturbance, not more.
  double moved = 0;
  for (int i = 0; i < st.NumDisks(); ++i)
    if (!rat[i]) moved = std::max(moved, st.cell.MinimumImage(Vec2(p.state.s[i] - st.s[i])).norm());
  std::printf("max displacement %.3g d\n", moved);
  EXPECT_LT(moved, 1e-3);
}

TEST(Quasistatic, BadOptionsAndDirections) {
  QuasistaticOptions o;
  o.tol = -1;
  EXPECT_THROW(o.Validate(), InputError);
  o = QuasistaticOptions{};
  o.shift_floor = 0;
  EXPECT_THROW(o.Validate(), InputError);
  o = QuasistaticOptions{};
  o.refactor_krylov_iterations = o.max_krylov_iterations + 1;  // would never trigger
  EXPECT_THROW(o.Validate(), InputError);
  o.refactor_krylov_iterations = 0;
  EXPECT_THROW(o.Validate(), InputError);
  o = QuasistaticOptions{};
  o.collective_shift_step = 1;
  EXPECT_THROW(o.Validate(), InputError);
  o.collective_shift_step = NAN;
  EXPECT_THROW(o.Validate(), InputError);
  o.collective_shift_step = -1e-4;
  EXPECT_THROW(o.Validate(), InputError);
  o.collective_shift_step = 0;  // off
  EXPECT_NO_THROW(o.Validate());
  o = QuasistaticOptions{};
  o.stall_relax_sweeps = -1;
  EXPECT_THROW(o.Validate(), InputError);
  o.stall_relax_sweeps = 0;  // off
  EXPECT_NO_THROW(o.Validate());
  for (const double ratio : {0.0, -0.5, 1.5, static_cast<double>(NAN)}) {
    o.stall_relax_ratio = ratio;
    EXPECT_THROW(o.Validate(), InputError) << ratio;
  }
  o = QuasistaticOptions{};
  for (const double early : {-1.0, 0.5, static_cast<double>(NAN)}) {
    o.early_contact_check = early;
    EXPECT_THROW(o.Validate(), InputError) << early;
  }
  o.early_contact_check = 0;  // off
  EXPECT_NO_THROW(o.Validate());
  o = QuasistaticOptions{};
  for (const double move : {-0.01, static_cast<double>(NAN), static_cast<double>(INFINITY)}) {
    o.contact_search_move = move;
    EXPECT_THROW(o.Validate(), InputError) << move;
  }
  o.contact_search_move = 0;  // off
  EXPECT_NO_THROW(o.Validate());
  o = QuasistaticOptions{};
  for (const double eta : {-1e-3, 0.5, static_cast<double>(NAN)}) {
    o.rebuild_forcing = eta;
    EXPECT_THROW(o.Validate(), InputError) << eta;
  }
  o.rebuild_forcing = 0;  // off
  EXPECT_NO_THROW(o.Validate());
  const State st = testing::QsLattice(1e4, 1e-4, 4, 4);
  QuasistaticSolver solver(st, Options());
  EXPECT_THROW(solver.FollowStressPath(Vec3::Zero(), 1e-3, {1}), InputError);
  EXPECT_THROW(solver.FollowStressPath(Vec3(NAN, 0, 0), 1e-3, {1}), InputError);
  EXPECT_THROW(solver.FollowStressPath(Vec3(1, 0, 0), -1, {1}), InputError);
  EXPECT_THROW(solver.FollowStressPath(Vec3(1, 0, 0), 1e-3, {2, 1}), InputError);
  EXPECT_THROW(solver.SolveStep(StressStep(Vec3(INFINITY, 0, 0))), InputError);
}

}  // namespace
}  // namespace granprobe
