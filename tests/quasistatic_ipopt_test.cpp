// The Ipopt cross-check of the quasistatic step (issue 5, SolveStepIpopt): an independent
// constrained-optimisation formulation (slip variables, Coulomb cone constraints,
// complementarity gap objective) against the quasistatic solver (variational sub-steps),
// within 10⁻⁶ relative on δε⃗ and on the displacements, and against the analytic slip of the
// lattice.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include <gtest/gtest.h>

#include "solvers/minimize/minimize_enthalpy.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "tests/quasistatic_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

// Newton in one sub-step (the implicit step the Ipopt formulation solves): no status halving.
QuasistaticOptions Options(double tol) {
  QuasistaticOptions o;
  o.tol = tol;
  o.max_status_change_fraction = 1.0;
  if (const char* v = std::getenv("GRANPROBE_QS_VERBOSITY")) o.verbosity = std::atoi(v);
  return o;
}

void ExpectAgreement(const State& in, const StepResult& newton, const StepResult& ipopt, double bound) {
  const double de = (newton.strain - ipopt.strain).norm() / newton.strain.norm();
  const testing::DisplacementComparison d = testing::CompareDisplacements(in, newton.state, ipopt.state);
  std::printf("  deps newton (%.12g %.12g %.12g)\n  deps ipopt  (%.12g %.12g %.12g)\n", newton.strain[0],
              newton.strain[1], newton.strain[2], ipopt.strain[0], ipopt.strain[1], ipopt.strain[2]);
  std::printf("  relative |deps difference| %.3g; displacements: max diff %.3g of max %.3g (relative %.3g); "
              "sliding newton %d ipopt %d\n",
              de, d.max_diff, d.max_disp, d.max_diff / d.max_disp, newton.summary.n_sliding, ipopt.summary.n_sliding);
  EXPECT_LT(de, bound);
  EXPECT_LT(d.max_diff / d.max_disp, bound);
}

// (a) Sticking: a neutral probe δσ⃗ ∝ σ⃗₀ on the δ = 0 packing slides nothing.
TEST(QuasistaticIpopt, StickingProbeAgreesWithNewton) {
  const State& st = testing::QsPacking();
  const Vec3 target = StressVec3(st) * (1 + 2 * 2.828e-3);
  const QuasistaticOptions o = Options(1e-10);
  const StepResult newton = SolveStep(st, StressStep(target), o);
  const StepResult ipopt = SolveStepIpopt(st, StressStep(target), o);
  std::printf("newton: %s\nipopt:  %s\n", newton.summary.BriefReport().c_str(), ipopt.summary.BriefReport().c_str());
  ASSERT_TRUE(newton.summary.ok()) << newton.summary.FullReport();
  ASSERT_TRUE(ipopt.summary.ok()) << ipopt.summary.FullReport();
  EXPECT_EQ(newton.summary.n_substeps, 1);
  EXPECT_EQ(ipopt.summary.n_sliding, 0);
  EXPECT_EQ(newton.summary.n_sliding, 0);
  ExpectAgreement(st, newton, ipopt, 1e-6);
}

// (b) Sliding: a deviatoric probe (σ11 − 0.01 P, σ22 + 0.01 P) makes contacts slide.
TEST(QuasistaticIpopt, SlidingProbeAgreesWithNewton) {
  const State& st = testing::QsPacking();
  const Vec3 target = StressVec3(st) + Vec3(-0.01, 0.01, 0.0);
  const QuasistaticOptions o = Options(1e-10);
  const StepResult newton = SolveStep(st, StressStep(target), o);
  const StepResult ipopt = SolveStepIpopt(st, StressStep(target), o);
  std::printf("newton: %s\nipopt:  %s\n", newton.summary.BriefReport().c_str(), ipopt.summary.BriefReport().c_str());
  ASSERT_TRUE(newton.summary.ok()) << newton.summary.FullReport();
  ASSERT_TRUE(ipopt.summary.ok()) << ipopt.summary.FullReport();
  EXPECT_EQ(newton.summary.n_substeps, 1);
  EXPECT_GT(newton.summary.n_sliding, 0);
  // Newton may take a disk out (its contacts carry nothing) or form a contact that Ipopt's
  // fixed rattler set keeps out; only those force-free contacts may be counted differently.
  EXPECT_LE(std::abs(ipopt.summary.n_sliding - newton.summary.n_sliding),
            newton.summary.n_created + newton.summary.n_rattlers_removed);
  ExpectAgreement(st, newton, ipopt, 1e-6);
}

// A larger deviatoric probe (3·10⁻² P, the order of the 12th amplitude of a probe set): many
// more contacts slide, and the sliding sets must coincide.
TEST(QuasistaticIpopt, LargerDeviatoricProbeAgreesWithNewton) {
  const State& st = testing::QsPacking();
  const Vec3 target = StressVec3(st) + Vec3(0.03, -0.03, 0.02);
  const QuasistaticOptions o = Options(1e-10);
  const StepResult newton = SolveStep(st, StressStep(target), o);
  const StepResult ipopt = SolveStepIpopt(st, StressStep(target), o);
  std::printf("newton: %s\nipopt:  %s\n", newton.summary.BriefReport().c_str(), ipopt.summary.BriefReport().c_str());
  ASSERT_TRUE(newton.summary.ok()) << newton.summary.FullReport();
  ASSERT_TRUE(ipopt.summary.ok()) << ipopt.summary.FullReport();
  EXPECT_EQ(newton.summary.n_substeps, 1);
  EXPECT_GT(newton.summary.n_sliding, 4);
  EXPECT_EQ(ipopt.summary.n_sliding, newton.summary.n_sliding);
  EXPECT_GT(newton.summary.n_opened, 0);  // contacts open too
  EXPECT_EQ(ipopt.summary.n_opened, newton.summary.n_opened);
  ExpectAgreement(st, newton, ipopt, 1e-6);
}

// Unloading σ11: weak contacts open during the step (the contact set is not that of the input).
TEST(QuasistaticIpopt, UnloadingProbeWithOpeningContactsAgreesWithNewton) {
  const State& st = testing::QsPacking();
  const Vec3 target = StressVec3(st) + Vec3(-0.05, 0.0, 0.0);
  const QuasistaticOptions o = Options(1e-10);
  const StepResult newton = SolveStep(st, StressStep(target), o);
  const StepResult ipopt = SolveStepIpopt(st, StressStep(target), o);
  std::printf("newton: %s\nipopt:  %s\n", newton.summary.BriefReport().c_str(), ipopt.summary.BriefReport().c_str());
  ASSERT_TRUE(newton.summary.ok()) << newton.summary.FullReport();
  ASSERT_TRUE(ipopt.summary.ok()) << ipopt.summary.FullReport();
  EXPECT_EQ(newton.summary.n_substeps, 1);
  EXPECT_GT(ipopt.summary.n_opened, 0);
  EXPECT_EQ(ipopt.summary.n_opened, newton.summary.n_opened);
  // Newton may take a disk out (its contacts carry nothing) or form a contact that Ipopt's
  // fixed rattler set keeps out; only those force-free contacts may be counted differently.
  EXPECT_LE(std::abs(ipopt.summary.n_sliding - newton.summary.n_sliding),
            newton.summary.n_created + newton.summary.n_rattlers_removed);
  ExpectAgreement(st, newton, ipopt, 1e-6);
}

// Bad input: a state out of equilibrium is refused under InputPolicy::kRefuse.
TEST(QuasistaticIpopt, NonEquilibratedInputIsRefused) {
  State st = testing::QsPacking();
  st.s[FindRattlers(st)[0] ? 1 : 0] += Vec2(1e-4, 0);
  EvaluateContacts(st);
  QuasistaticOptions o = Options(1e-10);
  o.input_policy = InputPolicy::kRefuse;
  EXPECT_THROW(SolveStepIpopt(st, StressStep(StressVec3(st)), o), InputError);
}

// The lattice contact driven past the Coulomb limit in pure shear (see
// quasistatic_solver_test): mean slip of the horizontal contacts 1.5·(a·e − μF_N/K_T).
TEST(QuasistaticIpopt, LatticeContactPastTheCoulombLimitSlipsAnalytically) {
  const double kn = 1e5;
  const State st = testing::QsLattice(kn, 1e-5);
  const double mu = st.params.mu;
  const double fn = st.contacts[0].fn;
  const double a = st.Branch(st.contacts[0]).norm();
  const double onset = mu * fn / (st.params.kt * a);
  for (double factor : {0.5, 1.5}) {
    const double e = factor * onset;
    const StepControl control = MixedStep({false, false, false}, Vec3::Zero(), Vec3(0, 0, std::sqrt(2.0) * e));
    const QuasistaticOptions o = Options(1e-9);
    const StepResult ipopt = SolveStepIpopt(st, control, o);
    const StepResult newton = SolveStep(st, control, o);
    std::printf("e = %.2f onset: ipopt %s\n  %s\n", factor, ipopt.summary.BriefReport().c_str(),
                ipopt.summary.message.c_str());
    ASSERT_TRUE(ipopt.summary.ok()) << ipopt.summary.FullReport();
    ASSERT_TRUE(newton.summary.ok()) << newton.summary.FullReport();
    const double expected = factor > 1 ? 1.5 * (a * e - mu * fn / st.params.kt) : 0.0;
    // The slips of one row of horizontal contacts are determined only in sum (a contact that
    // stops sliding stays on its limit: any split of the row's slip between its contacts is
    // an equilibrium with the same forces), so the analytic value is the mean over all the
    // horizontal contacts (one per disk), counting those that stick as zero.
    auto mean_slip = [&st](const StepResult& r, int* count) {
      double total = 0;
      *count = 0;
      for (const ContactSlip& s : r.slips) {
        if (std::abs(s.normal.x()) < 0.99) continue;
        ++*count;
        total += std::abs(s.slip);
      }
      return total / st.NumDisks();
    };
    int ni = 0, nn = 0;
    const double mi = mean_slip(ipopt, &ni), mn = mean_slip(newton, &nn);
    std::printf("  horizontal slid: ipopt %d, newton %d; mean slip ipopt %.10g, newton %.10g, analytic %.10g\n", ni,
                nn, mi, mn, expected);
    EXPECT_EQ(ni, factor > 1 ? st.NumDisks() : 0);
    if (factor > 1) {
      EXPECT_GT(nn, 0);
    }
    EXPECT_LE(nn, st.NumDisks());
    EXPECT_EQ(static_cast<int>(ipopt.slips.size()), ni);
    EXPECT_NEAR(mi, expected, 1e-3 * expected + 1e-15);
    EXPECT_NEAR(mn, expected, 1e-3 * expected + 1e-15);
    EXPECT_NEAR(mi, mn, 1e-5 * expected + 1e-15);
  }
}

}  // namespace
}  // namespace granprobe
