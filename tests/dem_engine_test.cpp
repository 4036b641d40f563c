// Explicit DEM engine: NVE energy drift ∝ dt² and momentum conservation on a compressed
// frictionless packing; a stress-controlled cell converging to its target (hexagonal lattice:
// analytic spacing); checkpoint/resume bit-identical (in memory and through the state file);
// the compensated drift (sub-ulp displacements accumulate; a κ = 10⁴ probe relaxes below the
// old rounding floor).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>

#include "solvers/dem/dem_engine.h"
#include "solvers/dem/dem_solver.h"
#include "solvers/minimize/minimize_enthalpy.h"
#include "src/protocols/dem_probe.h"
#include "src/io/state_file.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

Control FixedCell() {
  Control c;
  c.mode.fill(ControlMode::kStrainRate);
  c.value = {0, 0, 0};
  return c;
}

// A random gas squeezed affinely to φ ≈ 0.88 (many overlaps), with random velocities.
State CompressedPacking(double mu) {
  Parameters p;
  p.kn = p.kt = 1e3;
  p.mu = mu;
  State st = testing::RandomGas(200, 0.45, 7, p);
  const double scale = std::sqrt(0.45 / 0.88);
  st.cell = Cell(st.cell.h() * scale);
  st.reference_cell = st.cell;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 0.05);
  Vec2 mom = Vec2::Zero();
  double mass = 0;
  for (int i = 0; i < st.NumDisks(); ++i) {
    st.v[i] = Vec2(g(rng), g(rng));
    st.omega[i] = g(rng);
    mom += st.Mass(i) * st.v[i];
    mass += st.Mass(i);
  }
  for (int i = 0; i < st.NumDisks(); ++i) st.v[i] -= mom / mass;  // zero total momentum
  RefreshContacts(st);
  st.control = FixedCell();
  return st;
}

// An enthalpy minimum of n disks (random gas at φ = 0.4, seed `seed`) at κ = 10⁴, to `tol`.
State MinimizedPacking(int n, std::uint64_t seed, double tol) {
  Parameters p;
  p.kn = p.kt = 1e4;
  State st = testing::RandomGas(n, 0.4, seed, p);
  EnthalpyMinimizationOptions mo;
  mo.tol = tol;
  MinimizeEnthalpy(st, mo);
  return st;
}

// Max |E(t) − E(0)| / E(0) over a run of fixed physical duration.
double EnergyDrift(const State& st, double dt_fraction, double duration, Vec2* momentum_change) {
  DemOptions o;
  o.dt_fraction = dt_fraction;
  o.contact_damping = false;
  DemEngine e(st, o);
  const double e0 = e.KineticEnergy() + e.ElasticEnergy();
  const Vec2 p0 = e.Momentum();
  double worst = 0;
  const auto steps = static_cast<std::int64_t>(std::llround(duration / e.dt()));
  Vec2 dp = Vec2::Zero();
  for (std::int64_t k = 0; k < steps; ++k) {
    e.Step();
    worst = std::max(worst, std::abs(e.KineticEnergy() + e.ElasticEnergy() - e0) / e0);
    const Vec2 d = e.Momentum() - p0;
    if (d.norm() > dp.norm()) dp = d;
  }
  if (momentum_change) *momentum_change = dp;
  return worst;
}

TEST(DemEngine, NveEnergyDriftShrinksAsDtSquared) {
  const State st = CompressedPacking(0.0);
  ASSERT_GT(st.contacts.size(), 200u);
  const double duration = 2.0;  // ≈ 60 contact times at κ = 10³
  Vec2 dp1, dp2;
  const double d1 = EnergyDrift(st, 0.1, duration, &dp1);
  const double d2 = EnergyDrift(st, 0.05, duration, &dp2);
  std::printf("energy drift dt: %.3e, dt/2: %.3e, ratio %.2f (expected ~4)\n", d1, d2, d1 / d2);
  EXPECT_LT(d1, 1e-2);
  EXPECT_GT(d1 / d2, 3.0);
  EXPECT_LT(d1 / d2, 5.5);
  std::printf("momentum change: %.3e %.3e\n", dp1.norm(), dp2.norm());
  EXPECT_LT(dp1.norm(), 1e-10);
  EXPECT_LT(dp2.norm(), 1e-10);
}

TEST(DemEngine, StressControlledCellReachesAnalyticHexagonalSpacing) {
  // Hexagonal lattice of equal disks: σ11 = σ22 = √3·K_N·h/a with a = 2r − h, so the target P
  // fixes h = 2rP/(√3K_N + P), independently of the starting overlap.
  Parameters p;
  p.kn = p.kt = 1e3;
  p.mu = 0.0;
  const double r = 0.5, target = 1.0;
  State st = testing::HexagonalLattice(8, 8, r, 2e-3, p);
  st.control = Control::Isotropic(target);
  st.control.mode[2] = ControlMode::kStrainRate;  // keep the cell rectangular
  DemSolverOptions so;
  DemSolver solver(so);
  StopRule rule;
  rule.equilibrium_tol = 1e-9;
  AdvanceOptions ao;
  ao.max_steps = 200000;
  const AdvanceSummary s = solver.Advance(st, rule, ao);
  ASSERT_TRUE(s.ok()) << s.BriefReport();
  const double h_expected = 2 * r * target / (std::sqrt(3.0) * p.kn + target);
  const double a = st.cell.h()(0, 0) / 8;
  const Vec3 sigma = StressVec3(st);
  std::printf("spacing %.12f expected %.12f; stress %.3e %.3e (%lld steps)\n", a, 2 * r - h_expected, sigma[0],
              sigma[1], static_cast<long long>(s.steps));
  EXPECT_NEAR(a, 2 * r - h_expected, 1e-9);
  EXPECT_NEAR(sigma[0], target, 1e-8);
  EXPECT_NEAR(sigma[1], target, 1e-8);
}

void ExpectSameBits(const State& a, const State& b) {
  ASSERT_EQ(a.NumDisks(), b.NumDisks());
  auto same = [](const void* x, const void* y, size_t n) { return std::memcmp(x, y, n) == 0; };
  const size_t n = a.NumDisks();
  EXPECT_TRUE(same(a.s.data(), b.s.data(), n * sizeof(Vec2)));
  EXPECT_TRUE(same(a.v.data(), b.v.data(), n * sizeof(Vec2)));
  EXPECT_TRUE(same(a.theta.data(), b.theta.data(), n * sizeof(double)));
  EXPECT_TRUE(same(a.omega.data(), b.omega.data(), n * sizeof(double)));
  EXPECT_TRUE(same(a.cell.h().data(), b.cell.h().data(), 4 * sizeof(double)));
  EXPECT_TRUE(same(a.cell_rate.data(), b.cell_rate.data(), 4 * sizeof(double)));
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(std::memcmp(&a.time, &b.time, sizeof(double)), 0);
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  for (size_t c = 0; c < a.contacts.size(); ++c) {
    EXPECT_EQ(a.contacts[c].i, b.contacts[c].i);
    EXPECT_EQ(a.contacts[c].j, b.contacts[c].j);
    EXPECT_EQ(a.contacts[c].k, b.contacts[c].k);
    EXPECT_EQ(std::memcmp(&a.contacts[c].delta, &b.contacts[c].delta, sizeof(double)), 0) << "contact " << c;
  }
}

TEST(DemEngine, CheckpointResumeIsBitIdentical) {
  // Frictional packing under a mixed control (σ11 stress, ε22 rate) so that every part of the
  // integrator (cell dynamics, history, rebuilds) is exercised.
  State start = CompressedPacking(0.3);
  start.control.mode = {ControlMode::kStress, ControlMode::kStrainRate, ControlMode::kStress};
  start.control.value = {5.0, 1e-2, 0.0};
  DemSolverOptions so;
  DemSolver solver(so);
  StopRule rule;
  rule.relaxation = false;
  rule.until = [](const Observation&) { return false; };
  AdvanceOptions ao;
  ao.max_steps = 3000;
  ao.checkpoint_every = 1000;
  std::vector<State> checkpoints;
  ao.checkpoint = [&](const State& st) { checkpoints.push_back(st); };
  State full = start;
  solver.Advance(full, rule, ao);
  ASSERT_EQ(checkpoints.size(), 3u);
  EXPECT_EQ(checkpoints[0].step, 1000);

  // In memory, from the checkpoint at step 1000.
  State resumed = checkpoints[0];
  ao.checkpoint = nullptr;
  ao.max_steps = 2000;
  solver.Advance(resumed, rule, ao);
  ExpectSameBits(full, resumed);

  // Through the HDF5 state file.
  const std::string dir = testing::TempDir("dem_ckpt");
  WriteState(checkpoints[1], dir + "/ckpt.h5");
  State from_file = ReadState(dir + "/ckpt.h5");
  ao.max_steps = 1000;
  solver.Advance(from_file, rule, ao);
  ExpectSameBits(full, from_file);
  std::printf("resumed runs reproduce step %lld bit for bit (%zu contacts)\n", static_cast<long long>(full.step),
              full.contacts.size());
}

// Displacements below the spacing of doubles near s = 1 accumulate: the drift adds each
// step's increment by an error-free sum. A free disk (no contact, no drag) at s = (0.75, 0.75)
// moves by 0.3 ulp(0.75) per step; after 10⁵ steps it has moved 3·10⁴ ulp, within 10⁻³ of
// v·t. (A plain s += v·dt/L rounds every increment away, and the disk does not move at all.
// Near equilibrium the displacements per step are of this order: rounded away, they held the
// relaxation at a residual of ~10⁻⁹ balanced by the contact damping.)
TEST(DemEngine, DisplacementsBelowThePositionSpacingAccumulate) {
  Parameters p;
  p.kn = p.kt = 1e4;
  State st = testing::RandomGas(2, 0.02, 5, p);
  st.contacts.clear();
  st.s[0] = Vec2(0.75, 0.75);
  st.s[1] = Vec2(0.25, 0.25);
  st.control = FixedCell();
  DemOptions o;
  o.contact_damping = false;
  DemEngine probe(st, o);
  const double dt = probe.dt();
  const double lx = st.cell.h()(0, 0), ly = st.cell.h()(1, 1);
  const double ulp = std::nextafter(0.75, 1.0) - 0.75;
  st.v[0] = Vec2(0.3 * ulp * lx / dt, 0.3 * ulp * ly / dt);
  DemEngine e(st, o);
  const int steps = 100000;
  e.Run(steps);
  const State out = e.ExportState();
  const double moved_x = (out.s[0].x() - 0.75) / ulp, moved_y = (out.s[0].y() - 0.75) / ulp;
  std::printf("moved %.1f, %.1f ulp (expected %.1f)\n", moved_x, moved_y, 0.3 * steps);
  EXPECT_NEAR(moved_x, 0.3 * steps, 1e-3 * 0.3 * steps);
  EXPECT_NEAR(moved_y, 0.3 * steps, 1e-3 * 0.3 * steps);
  EXPECT_EQ(out.s[1], Vec2(0.25, 0.25));
}

// The same at the scale of a packing: a stress probe on 250 disks at κ = 10⁴ (enthalpy
// minimum, μ = 0.3 switched on) relaxes to 3·10⁻¹⁰ at every amplitude. With the rounded drift
// the first amplitude stalled at 5.4·10⁻¹⁰ for 2·10⁵ steps; now each takes about 1 700.
TEST(DemEngine, ProbeRelaxesBelowTheOldRoundingFloor) {
  State st = MinimizedPacking(250, 7, 1e-11);
  st.params.mu = 0.3;
  for (Contact& c : st.contacts) c.delta = 0.0;
  EvaluateContacts(st);
  const Vec3 sig = StressVec3(st);
  st.control = st.control.WithStress({sig[0], sig[1], sig[2]});
  DemProbeOptions o;
  o.tol = 3e-10;
  o.ramp_steps = 0;
  o.keep_states = false;
  o.max_steps = 200000;
  const PathResult r = FollowStressPathDem(st, Vec3(0, 1, 0), 1e-2, {1, 2, 3, 4}, o);
  std::printf("%s\n", r.summary.BriefReport().c_str());
  ASSERT_TRUE(r.ok()) << r.summary.FullReport();
  ASSERT_EQ(r.records.size(), 4u);
  for (const PathRecord& rec : r.records) {
    std::printf("  k = %g: %d steps, residual %.3g\n", rec.amplitude, rec.summary.iterations, rec.summary.residuals.Max());
    EXPECT_LT(rec.summary.residuals.Max(), 3e-10);
  }
}

// A tolerance below what double precision resolves in the positions (kDemFloorFactor·
// RoundingFloor, K_N·ε·L/P) is refused before any step, by the engine, the explicit probe and
// the command line (exit 2, nothing written): the engine's residual stalls at 1–2.4 K_N·ε·L/P,
// and such a tolerance ran until the step budget (16 s at 1 400 disks for 3·10⁵ steps). Four
// times the floor is reached from a perturbed state.
TEST(DemEngine, RefusesAToleranceBelowTheRoundingOfItsPositions) {
  State st = MinimizedPacking(120, 3, 1e-9);
  st.s[7] += Vec2(1e-7, 0);  // out of equilibrium: the engine must step
  EvaluateContacts(st);
  const State given = st;
  const double bound = DemToleranceBound(st);
  DemSolver solver;
  StopRule rule;
  rule.equilibrium_tol = 0.5 * bound;
  EXPECT_THROW(solver.Advance(st, rule, AdvanceOptions{}), InputError);
  EXPECT_EQ(testing::DifferentBits(given, st), "");
  DemProbeOptions po;
  po.tol = 0.5 * bound;
  EXPECT_THROW(FollowStressPathDem(st, Vec3(0, 1, 0), 1e-2, {1}, po), InputError);

  const std::string dir = testing::TempDir("dem_unreachable");
  WriteState(st, dir + "/in.h5");
  char below[32];
  std::snprintf(below, sizeof below, "%.3g", 0.5 * bound);
  const auto eq = testing::RunCli("equilibrate " + dir + "/in.h5 -o " + dir + "/out.h5 --engine dem --quiet --tol " + below);
  EXPECT_EQ(eq.exit_code, 2) << eq.err;
  EXPECT_NE(eq.err.find("tol " + std::string(below) + " is below what double precision resolves in this state's positions"),
            std::string::npos)
      << eq.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out.h5"));
  const auto pr = testing::RunCli("probe " + dir + "/in.h5 --solver dem --polish --set neutral --amplitudes 1 --quiet --tol " +
                         std::string(below) + " -o " + dir + "/p.csv");
  EXPECT_EQ(pr.exit_code, 2) << pr.err;
  EXPECT_NE(pr.err.find("is below what double precision resolves in this state's positions"), std::string::npos)
      << pr.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/p.csv"));

  rule.equilibrium_tol = 4 * RoundingFloor(st);
  AdvanceOptions ao;
  ao.max_steps = 200000;
  const AdvanceSummary s = solver.Advance(st, rule, ao);
  std::printf("  bound %.3g; at 4 K_N.eps.L/P: %s\n", bound, s.BriefReport().c_str());
  EXPECT_TRUE(s.ok()) << s.BriefReport();
  EXPECT_LT(s.residuals.Max(), rule.equilibrium_tol);
}

}  // namespace
}  // namespace granprobe
