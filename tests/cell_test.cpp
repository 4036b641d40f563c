// Minimum image and neighbour search in sheared cells against brute force over images; the
// Love stress of a compressed hexagonal lattice against its analytic value.
#include <gtest/gtest.h>

#include <random>

#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/neighbors.h"
#include "src/model/observables.h"
#include "src/model/tiling.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

Vec2 BruteForceMinimumImage(const Cell& cell, const Vec2& ds) {
  Vec2 best = cell.h() * ds;
  for (int a = -8; a <= 8; ++a)
    for (int b = -8; b <= 8; ++b) {
      const Vec2 r = cell.h() * (ds + Vec2(a, b));
      if (r.squaredNorm() < best.squaredNorm()) best = r;
    }
  return best;
}

class ShearedCell : public ::testing::TestWithParam<double> {};

TEST_P(ShearedCell, MinimumImageMatchesBruteForce) {
  const Cell cell = Cell::FromLengths(10.0, 8.0, GetParam());
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const Vec2 ds(u(rng), u(rng));
    const Vec2 fast = cell.MinimumImage(ds), brute = BruteForceMinimumImage(cell, ds);
    ASSERT_NEAR(fast.norm(), brute.norm(), 1e-12) << "ds = " << ds.transpose();
  }
}

TEST_P(ShearedCell, NeighbourSearchMatchesBruteForce) {
  Parameters p;
  State st = testing::RandomGas(300, 0.4, 3, p);
  const double l = st.cell.h()(0, 0);
  Mat2 h;
  h << l, GetParam() / 10.0 * l, 0, l;
  st.cell = Cell(h);
  const double skin = 0.3;
  const auto pairs = FindPairs(st.cell, st.s, st.radius, skin);
  size_t brute = 0;
  for (int i = 0; i < st.NumDisks(); ++i)
    for (int j = i + 1; j < st.NumDisks(); ++j)
      if (BruteForceMinimumImage(st.cell, st.s[j] - st.s[i]).norm() < st.radius[i] + st.radius[j] + skin)
        ++brute;
  EXPECT_EQ(pairs.size(), brute);
  for (const PairCandidate& pc : pairs) {
    const Vec2 r = st.cell.h() * (st.s[pc.j] - st.s[pc.i] + pc.k.cast<double>());
    EXPECT_LT(r.norm(), st.radius[pc.i] + st.radius[pc.j] + skin);
    EXPECT_NEAR(r.norm(), BruteForceMinimumImage(st.cell, st.s[pc.j] - st.s[pc.i]).norm(), 1e-12);
  }
}

// FindPairsWith gives FindPairs' pairs with a disk of the subset, the same image shifts in the
// same order: a tenth of the disks, all of them, none, in the sheared cells and in an unsheared
// cell small enough for the brute-force path (6 disks).
TEST_P(ShearedCell, SubsetNeighbourSearchIsTheFilteredSearch) {
  Parameters p;
  for (int n : {300, 6}) {
    State st = testing::RandomGas(n, 0.4, 5, p);
    const double l = st.cell.h()(0, 0);
    Mat2 h;
    h << l, (n > 6 ? GetParam() / 10.0 : 0.0) * l, 0, l;  // the small cell unsheared (it must fit the cutoff)
    st.cell = Cell(h);
    const double skin = 0.3;
    const auto all = FindPairs(st.cell, st.s, st.radius, skin);
    ASSERT_FALSE(all.empty());
    for (int every : {10, 1, 0}) {
      std::vector<bool> subset(n, false);
      for (int i = 0; every > 0 && i < n; i += every) subset[i] = true;
      std::vector<PairCandidate> expected;
      for (const PairCandidate& pc : all)
        if (subset[pc.i] || subset[pc.j]) expected.push_back(pc);
      const auto found = FindPairsWith(st.cell, st.s, st.radius, skin, subset);
      ASSERT_EQ(found.size(), expected.size()) << n << " disks, every " << every;
      for (size_t q = 0; q < found.size(); ++q) {
        EXPECT_EQ(found[q].i, expected[q].i);
        EXPECT_EQ(found[q].j, expected[q].j);
        EXPECT_EQ(found[q].k, expected[q].k);
      }
      if (every == 10) {
        EXPECT_LT(found.size(), all.size());
      }
    }
    EXPECT_THROW(FindPairsWith(st.cell, st.s, st.radius, skin, std::vector<bool>(n + 1, true)), InputError);
  }
}

INSTANTIATE_TEST_SUITE_P(Shears, ShearedCell, ::testing::Values(0.0, 2.5, 5.0, 13.0, -27.0));

TEST(Stress, CompressedHexagonalLatticeMatchesAnalytic) {
  Parameters p;
  const double r = 0.5, overlap = 1e-3;
  State st = testing::HexagonalLattice(8, 8, r, overlap, p);
  ASSERT_EQ(st.contacts.size(), 3u * 64);
  const double a = 2 * r - overlap, f = p.kn * overlap;
  const double expected = std::sqrt(3.0) * f / a;  // σ = √3 f/a · I
  const Vec3 sigma = StressVec3(st);
  EXPECT_NEAR(sigma[0] / expected, 1.0, 1e-12);
  EXPECT_NEAR(sigma[1] / expected, 1.0, 1e-12);
  EXPECT_NEAR(sigma[2], 0.0, 1e-9 * expected);
  const auto rattler = FindRattlers(st);
  const Coordination z = ComputeCoordination(st, rattler);
  EXPECT_EQ(z.n_rattlers, 0);
  EXPECT_DOUBLE_EQ(z.z, 6.0);
  // A perfect lattice is in equilibrium.
  EXPECT_LT(ComputeResiduals(st, rattler).max_force, 1e-9);
}

TEST(Strain, CompressiveStrainOfShrunkCell) {
  const Cell ref = Cell::FromLengths(10, 10);
  const Cell cur = Cell::FromLengths(9.99, 10.0, 0.02);
  const Vec3 e = StrainVec3(cur, ref);
  EXPECT_NEAR(e[0], 1e-3, 1e-15);
  EXPECT_NEAR(e[1], 0.0, 1e-15);
  EXPECT_NEAR(e[2], -std::sqrt(2.0) * 0.5 * 0.002, 1e-15);
}

TEST(Wrap, WrappingKeepsBranchVectors) {
  Parameters p;
  State st = testing::HexagonalLattice(6, 6, 0.5, 1e-3, p);
  std::vector<Vec2> before;
  for (const Contact& c : st.contacts) before.push_back(st.Branch(c));
  for (auto& s : st.s) s += Vec2(0.73, -1.41);
  WrapPositions(st);
  for (size_t c = 0; c < st.contacts.size(); ++c)
    EXPECT_NEAR((st.Branch(st.contacts[c]) - before[c]).norm(), 0.0, 1e-12);
  for (const Vec2& s : st.s) EXPECT_TRUE(s.minCoeff() >= 0 && s.maxCoeff() < 1);
}

TEST(Rattlers, LooseDiskIsRattler) {
  Parameters p;
  p.mu = 0;
  State st = testing::HexagonalLattice(6, 6, 0.5, 1e-3, p);
  st.radius[7] = 0.3;  // shrunk: no contact
  RefreshContacts(st);
  const auto rattler = FindRattlers(st);
  EXPECT_TRUE(rattler[7]);
  EXPECT_EQ(ComputeCoordination(st, rattler).n_rattlers, 1);
}

}  // namespace
}  // namespace granprobe

namespace granprobe {
namespace {

TEST(Tiling, TiledPackingKeepsStressContactsAndEquilibrium) {
  Parameters p;
  p.mu = 0.3;
  // A sheared, perturbed lattice: non-trivial image shifts and tangential history.
  State st = testing::HexagonalLattice(6, 6, 0.5, 2e-3, p);
  for (int i = 0; i < st.NumDisks(); ++i) st.s[i] += Vec2(1e-4 * std::sin(i), 1e-4 * std::cos(3 * i));
  RefreshContacts(st);
  for (size_t c = 0; c < st.contacts.size(); ++c) st.contacts[c].delta = 1e-6 * std::sin(c);
  EvaluateContacts(st);
  const State big = TileState(st, 3, 2);
  ASSERT_EQ(big.NumDisks(), 6 * st.NumDisks());
  ASSERT_EQ(big.contacts.size(), 6 * st.contacts.size());
  // Every tiled contact has the same branch vector as its original.
  for (size_t c = 0; c < big.contacts.size(); ++c) {
    const Contact& o = st.contacts[c % st.contacts.size()];
    EXPECT_NEAR((big.Branch(big.contacts[c]) - st.Branch(o)).norm(), 0.0, 1e-12) << "contact " << c;
    EXPECT_EQ(big.contacts[c].delta, o.delta);
  }
  // Same stress, and each disk feels the load of its original.
  EXPECT_NEAR((StressVec3(big) - StressVec3(st)).norm(), 0.0, 1e-10 * StressVec3(st).norm());
  const DiskLoads a = ComputeDiskLoads(st), b = ComputeDiskLoads(big);
  for (int k = 0; k < big.NumDisks(); ++k)
    ASSERT_NEAR((b.force[k] - a.force[k % st.NumDisks()]).norm(), 0.0, 1e-9) << "disk " << k;
  // The tiling's contacts are exactly the overlaps of its geometry.
  State refreshed = big;
  RefreshContacts(refreshed);
  EXPECT_EQ(refreshed.contacts.size(), big.contacts.size());
}

}  // namespace
}  // namespace granprobe
