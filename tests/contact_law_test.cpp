// Two-disk contacts against hand-computed forces: normal spring, tangential loading to the
// Coulomb limit and sliding, history rescaling when F_N drops, deletion on opening, Newton's
// third law, torque signs.
#include <gtest/gtest.h>

#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/observables.h"

namespace granprobe {
namespace {

State TwoDisks(double gap, const Parameters& p) {
  State st;
  st.params = p;
  st.cell = Cell::FromLengths(10, 10);
  st.reference_cell = st.cell;
  st.Resize(2);
  st.radius = {0.5, 0.4};
  st.s[0] = st.cell.ToReduced(Vec2(4, 5));
  st.s[1] = st.cell.ToReduced(Vec2(4 + 0.9 + gap, 5));
  RefreshContacts(st);
  return st;
}

TEST(ContactLaw, NormalForceIsSpringOnOverlap) {
  Parameters p;
  State st = TwoDisks(-0.01, p);
  ASSERT_EQ(st.contacts.size(), 1u);
  EXPECT_NEAR(st.contacts[0].fn, p.kn * 0.01, 1e-9 * p.kn);
  const DiskLoads loads = ComputeDiskLoads(st);
  EXPECT_NEAR(loads.force[1].x(), p.kn * 0.01, 1e-9);  // j pushed along +n = +x
  EXPECT_NEAR((loads.force[0] + loads.force[1]).norm(), 0.0, 1e-12);  // third law
}

TEST(ContactLaw, OpenContactIsDeletedWithHistory) {
  Parameters p;
  State st = TwoDisks(-0.01, p);
  st.contacts[0].delta = 1e-4;
  st.s[1] = st.cell.ToReduced(Vec2(4 + 0.9 + 0.001, 5));
  RefreshContacts(st);
  EXPECT_TRUE(st.contacts.empty());
  st.s[1] = st.cell.ToReduced(Vec2(4 + 0.9 - 0.001, 5));
  RefreshContacts(st);
  ASSERT_EQ(st.contacts.size(), 1u);
  EXPECT_EQ(st.contacts[0].delta, 0.0);  // a new contact starts at δ = 0
}

TEST(ContactLaw, ReversedContactKeepsItsForcesOnRefresh) {
  Parameters p;
  p.mu = 1.0;
  State st = TwoDisks(-0.01, p);
  Contact reversed = st.contacts[0];  // stored as j→i: same physical contact
  std::swap(reversed.i, reversed.j);
  reversed.k = -reversed.k;
  reversed.delta = 2e-3;
  st.contacts = {reversed};
  EvaluateContacts(st);
  const DiskLoads before = ComputeDiskLoads(st);
  RefreshContacts(st);  // re-created as i < j with the history carried over
  ASSERT_EQ(st.contacts.size(), 1u);
  EXPECT_EQ(st.contacts[0].i, 0);
  const DiskLoads after = ComputeDiskLoads(st);
  for (int d = 0; d < 2; ++d) {
    EXPECT_NEAR((after.force[d] - before.force[d]).norm(), 0.0, 1e-12) << "disk " << d;
    EXPECT_NEAR(after.moment[d], before.moment[d], 1e-12) << "disk " << d;
  }
}

TEST(ContactLaw, TangentialLoadingToCoulombLimitThenSliding) {
  const double kt = 2.0, mu = 0.3, fn = 1.0;
  double delta = 0;
  // Load in small steps: elastic until K_T|δ| = μF_N = 0.3, i.e. δ = 0.15, then sliding.
  for (int step = 1; step <= 30; ++step) {
    const TangentialResult r = CoulombReturn(delta + 0.01, fn, kt, mu);
    delta = r.delta;
    const double expected_delta = std::min(0.01 * step, mu * fn / kt);
    EXPECT_NEAR(delta, expected_delta, 1e-12) << "step " << step;
    EXPECT_NEAR(r.ft, -kt * expected_delta, 1e-12);
    EXPECT_EQ(r.sliding, 0.01 * step > mu * fn / kt + 1e-12) << "step " << step;
  }
  // Reversal: elastic unloading from the limit.
  const TangentialResult back = CoulombReturn(delta - 0.05, fn, kt, mu);
  EXPECT_FALSE(back.sliding);
  EXPECT_NEAR(back.ft, -kt * (0.15 - 0.05), 1e-12);
}

TEST(ContactLaw, HistoryRescaledWhenNormalForceDrops) {
  const TangentialResult r = CoulombReturn(0.1, 0.5, 1.0, 0.3);  // trial |F_T| = 0.1 > 0.15? no
  EXPECT_FALSE(r.sliding);
  const TangentialResult s = CoulombReturn(0.1, 0.2, 1.0, 0.3);  // limit 0.06 < 0.1
  EXPECT_TRUE(s.sliding);
  EXPECT_NEAR(s.delta, 0.06, 1e-15);
  EXPECT_NEAR(s.ft, -0.06, 1e-15);
}

TEST(ContactLaw, TorqueSignsAndMomentBalance) {
  Parameters p;
  p.mu = 1.0;
  State st = TwoDisks(-0.01, p);
  // j displaced along +t (= +y) relative to i: δ > 0, F_T = −K_T δ < 0 on j along t.
  st.contacts[0].delta = 1e-3;
  EvaluateContacts(st);
  const Contact& c = st.contacts[0];
  EXPECT_NEAR(c.ft, -p.kt * 1e-3, 1e-12);
  const DiskLoads loads = ComputeDiskLoads(st);
  EXPECT_NEAR(loads.force[1].y(), c.ft, 1e-12);
  EXPECT_NEAR(loads.force[0].y(), -c.ft, 1e-12);
  // Force −y at j's left edge turns j counter-clockwise? Force on j at contact point (−R_j n)
  // along −y·|F_T| gives torque (−R_j x̂) × (F_T ŷ) = −R_j F_T > 0.
  EXPECT_NEAR(loads.moment[1], -0.4 * c.ft, 1e-12);
  EXPECT_NEAR(loads.moment[0], -0.5 * c.ft, 1e-12);
  // Angular momentum about the origin: the forces act at the two surface points, h_c apart
  // along n, so Σ(r × F) + ΣΓ = (p_i − p_j) × F_i = −h_c F_T exactly.
  const Vec2 r0 = st.Position(0), r1 = r0 + st.Branch(c);
  auto cross = [](const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); };
  EXPECT_NEAR(cross(r0, loads.force[0]) + cross(r1, loads.force[1]) + loads.moment[0] + loads.moment[1],
              -0.01 * c.ft, 1e-10);
}

TEST(ContactLaw, TangentialIncrementFromRollingWithoutSlip) {
  // Two equal disks rolling on each other without slip: dθ_i = −dθ_j·R_j/R_i gives dδ = 0.
  const Vec2 t(0, 1);
  EXPECT_NEAR(TangentialIncrement(Vec2::Zero(), t, 0.5, 0.5, 0.01, -0.01), 0.0, 1e-15);
  // Pure translation of j along t by 0.02: dδ = 0.02.
  EXPECT_NEAR(TangentialIncrement(Vec2(0, 0.02), t, 0.5, 0.4, 0, 0), 0.02, 1e-15);
  // Same-sense spins: dδ = −(R_i + R_j)·dθ.
  EXPECT_NEAR(TangentialIncrement(Vec2::Zero(), t, 0.5, 0.4, 0.01, 0.01), -0.009, 1e-15);
}

}  // namespace
}  // namespace granprobe
