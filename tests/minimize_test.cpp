// Enthalpy minimization (solvers/minimize, issue 4): exact gradient and Hessian against central
// finite differences, a hexagonal lattice under P with its analytic spacing, the assembly
// protocol from a gas (equilibrium criterion, isostaticity, determinism), bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "solvers/dem/dem_engine.h"
#include "solvers/minimize/enthalpy.h"
#include "solvers/minimize/enthalpy_assembly.h"
#include "solvers/minimize/minimize_enthalpy.h"
#include "solvers/minimize/minimizer.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

Parameters Frictionless(double kn) {
  Parameters p;
  p.kn = p.kt = kn;
  p.mu = 0.0;
  p.pressure = 1.0;
  return p;
}

// A gas squeezed into a sheared cell so that many pairs overlap (φ ≈ 0.95).
State OverlappingPacking(int n, std::uint64_t seed) {
  State st = testing::RandomGas(n, 0.3, seed, Frictionless(1e3));
  const double l = st.cell.h()(0, 0) * std::sqrt(0.3 / 0.95);
  st.cell = Cell::FromLengths(l, 1.05 * l, 0.07 * l);
  return st;
}

TEST(EnthalpyProblem, GradientMatchesCentralDifferences) {
  const State st = OverlappingPacking(60, 3);
  for (bool free_shear : {true, false}) {
    EnthalpyOptions eo;
    eo.pressure = 2.5;
    eo.free_shear = free_shear;
    EnthalpyProblem problem(st, eo);
    const std::vector<double> x = problem.InitialPoint();
    std::vector<double> g, gp, gm;
    problem.Evaluate(x, g);
    ASSERT_GT(problem.active_pairs().size(), 60u) << "test packing should have many contacts";
    double worst = 0, scale = 0;
    for (int a = 0; a < problem.Size(); ++a) {
      const double eps = 1e-6;
      std::vector<double> xp = x, xm = x;
      xp[a] += eps;
      xm[a] -= eps;
      const double fd = (problem.Evaluate(xp, gp) - problem.Evaluate(xm, gm)) / (2 * eps);
      worst = std::max(worst, std::abs(fd - g[a]));
      scale = std::max(scale, std::abs(g[a]));
      if (a >= 2 * problem.NumDisks())
        std::printf("free_shear %d cell variable %d: analytic %.10g, finite difference %.10g\n",
                    free_shear, a - 2 * problem.NumDisks(), g[a], fd);
    }
    std::printf("free_shear %d: max |analytic − FD| = %.3g (max |g| = %.3g)\n", free_shear, worst, scale);
    EXPECT_LT(worst, 1e-8 * scale);
  }
}

TEST(EnthalpyProblem, HessianMatchesDifferencesOfGradient) {
  const State st = OverlappingPacking(60, 4);
  EnthalpyOptions eo;
  eo.pressure = 2.5;
  eo.free_shear = true;
  EnthalpyProblem problem(st, eo);
  const std::vector<double> x = problem.InitialPoint();
  std::vector<double> g, gp, gm;
  problem.Evaluate(x, g);
  const Eigen::SparseMatrix<double> hess = problem.Hessian();
  std::mt19937_64 rng(9);
  std::normal_distribution<double> normal;
  Eigen::VectorXd v(problem.Size());
  for (int a = 0; a < problem.Size(); ++a) v[a] = normal(rng);
  const Eigen::VectorXd hv = hess * v;
  const double eps = 1e-6;
  std::vector<double> xp = x, xm = x;
  for (int a = 0; a < problem.Size(); ++a) xp[a] += eps * v[a], xm[a] -= eps * v[a];
  problem.Evaluate(xp, gp);
  problem.Evaluate(xm, gm);
  double worst = 0;
  for (int a = 0; a < problem.Size(); ++a) worst = std::max(worst, std::abs((gp[a] - gm[a]) / (2 * eps) - hv[a]));
  std::printf("max |H·v − FD| = %.3g, max |H·v| = %.3g\n", worst, hv.lpNorm<Eigen::Infinity>());
  EXPECT_LT(worst, 1e-6 * hv.lpNorm<Eigen::Infinity>());
  const Eigen::SparseMatrix<double> asym = hess - Eigen::SparseMatrix<double>(hess.transpose());
  EXPECT_LT(asym.norm(), 1e-12 * hess.norm());
}

class Minimizers : public ::testing::TestWithParam<std::string> {};

// Equal disks on a hexagonal lattice under isotropic P: σ = √3 K_N h_c / a = P with
// a = 2R − h_c gives h_c = 2RP/(√3 K_N + P); the cell is (nx·a, ny·a·√3/2).
TEST_P(Minimizers, HexagonalLatticeReachesAnalyticSpacing) {
  const double kn = 1e3, p = 1.0, r = 0.5;
  const int nx = 8, ny = 8;
  State st = testing::HexagonalLattice(nx, ny, r, 0.02, Frictionless(kn));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> jitter(-0.003, 0.003);
  for (Vec2& s : st.s) s += st.cell.ToReduced(Vec2(jitter(rng), jitter(rng)));
  EnthalpyMinimizationOptions o;
  o.minimizer = GetParam();
  o.pressure = p;
  o.free_shear = true;  // the lattice must also come out unsheared
  const EnthalpyMinimizationSummary s = MinimizeEnthalpy(st, o);
  std::printf("%s\n", s.BriefReport().c_str());
  const double hc = 2 * r * p / (std::sqrt(3.0) * kn + p);
  const double a = 2 * r - hc;
  const Mat2& h = st.cell.h();
  std::printf("lx/nx = %.15g, ly/(ny·√3/2) = %.15g, h12 = %.3g, analytic a = %.15g\n", h(0, 0) / nx,
              h(1, 1) / (ny * std::sqrt(3.0) / 2), h(0, 1), a);
  EXPECT_EQ(s.status, EnthalpyMinimizationSummary::Status::kConverged);
  EXPECT_NEAR(h(0, 0) / nx, a, 1e-10);
  EXPECT_NEAR(h(1, 1) / (ny * std::sqrt(3.0) / 2), a, 1e-10);
  EXPECT_NEAR(h(0, 1), 0.0, 1e-9);
  ASSERT_EQ(st.contacts.size(), 3u * nx * ny);
  for (const Contact& c : st.contacts) EXPECT_NEAR(c.fn, kn * hc, 1e-7);
  const Residuals res = ComputeResiduals(st, FindRattlers(st));
  std::printf("residuals: force %.3g, stress %.3g\n", res.max_force, res.max_stress_error);
  EXPECT_TRUE(res.Below(1e-9));
}

INSTANTIATE_TEST_SUITE_P(All, Minimizers, ::testing::Values("lbfgs", "ipopt", "fire"));

class Assembly : public ::testing::TestWithParam<std::string> {};

TEST_P(Assembly, GasToIsostaticEquilibrium) {
  const Parameters params = Frictionless(1e3);
  // Ipopt's limited-memory iterations cost milliseconds each: a smaller system for it.
  State st = testing::RandomGas(GetParam() == "ipopt" ? 120 : 300, 0.3, 11, params);
  MinimizeAssemblyOptions o;
  o.minimizer = GetParam();
  const MinimizeAssemblySummary s = AssembleByMinimization(st, o);
  std::printf("%s\n", s.BriefReport().c_str());
  ASSERT_EQ(s.status, MinimizeAssemblySummary::Status::kConverged);
  // The criterion of DESIGN.md §2 on the returned state, recomputed independently.
  const std::vector<bool> rattler = FindRattlers(st);
  const Residuals res = ComputeResiduals(st, rattler);
  const Coordination z = ComputeCoordination(st, rattler);
  std::printf("force %.3g, stress %.3g, phi %.5f, z_backbone %.4f (isostatic 4 + O(κ^-1/2)), rattlers %d\n",
              res.max_force, res.max_stress_error, SolidFraction(st), z.z_backbone, z.n_rattlers);
  EXPECT_TRUE(res.Below(1e-9));
  // Frictionless jamming: φ ≈ 0.84, backbone z slightly above isostatic 4 (2N'/N' − 2/N' terms).
  EXPECT_GT(SolidFraction(st), 0.82);
  EXPECT_LT(SolidFraction(st), 0.87);
  EXPECT_GT(z.z_backbone, 4.0);
  EXPECT_LT(z.z_backbone, 4.4);
  // The final state's bookkeeping.
  EXPECT_EQ(st.params.mu, 0.0);
  EXPECT_TRUE(st.reference_cell.h() == st.cell.h());
  EXPECT_EQ(st.cell.h()(0, 1), 0.0);  // rectangular by default, ε12 held like the DEM assembly
  EXPECT_TRUE(st.control.IsStressControlled(0) && st.control.IsStressControlled(1));
  EXPECT_FALSE(st.control.IsStressControlled(2));
  for (const Vec2& v : st.v) EXPECT_EQ(v.norm(), 0.0);
  for (const Contact& c : st.contacts) EXPECT_EQ(c.delta, 0.0);
}

INSTANTIATE_TEST_SUITE_P(All, Assembly, ::testing::Values("lbfgs", "ipopt", "fire"));

TEST(Assembly, FreeShearAlsoZeroesSigma12) {
  State st = testing::RandomGas(300, 0.3, 12, Frictionless(1e3));
  MinimizeAssemblyOptions o;
  o.free_shear = true;
  const MinimizeAssemblySummary s = AssembleByMinimization(st, o);
  std::printf("%s\n", s.BriefReport().c_str());
  ASSERT_EQ(s.status, MinimizeAssemblySummary::Status::kConverged);
  for (int a = 0; a < 3; ++a) EXPECT_TRUE(st.control.IsStressControlled(a));
  const Vec3 sigma = StressVec3(st);
  std::printf("sigma = (%.15g, %.15g, %.3g), h12/ly = %.3g\n", sigma[0], sigma[1], sigma[2],
              st.cell.h()(0, 1) / st.cell.h()(1, 1));
  EXPECT_NEAR(sigma[0], 1.0, 1e-9);
  EXPECT_NEAR(sigma[1], 1.0, 1e-9);
  EXPECT_NEAR(sigma[2], 0.0, 1e-9);
  EXPECT_NE(st.cell.h()(0, 1), 0.0);  // a random packing needs a (small) shear for σ12 = 0
  EXPECT_TRUE(ComputeResiduals(st, FindRattlers(st)).Below(1e-9));
}

// The minimized state is an equilibrium of the explicit engine too: an undamped, drag-free
// DEM run from it (zero velocities, stress-controlled cell) keeps the static forces at 10⁻⁹.
TEST(Assembly, MinimumIsAnEquilibriumOfTheDem) {
  State st = testing::RandomGas(300, 0.3, 13, Frictionless(1e3));
  const MinimizeAssemblySummary s = AssembleByMinimization(st, MinimizeAssemblyOptions{});
  ASSERT_EQ(s.status, MinimizeAssemblySummary::Status::kConverged) << s.BriefReport();
  DemOptions undamped;
  undamped.drag = 0.0;
  undamped.contact_damping = false;
  DemEngine dem(st, undamped);
  const Residuals r0 = dem.StaticResiduals();
  dem.Run(2000);
  const Residuals r1 = dem.StaticResiduals();
  const double ke = dem.KineticEnergy();
  std::printf("DEM residuals: at start %.3g (force %.3g, stress %.3g), after 2000 steps %.3g; "
              "kinetic energy %.3g; time %.3g\n",
              r0.Max(), r0.max_force, r0.max_stress_error, r1.Max(), ke, dem.time());
  EXPECT_LT(r0.Max(), 1e-9);
  EXPECT_LT(r1.Max(), 1e-9);
  EXPECT_LT(ke, 1e-20);
}

TEST(Assembly, Deterministic) {
  const Parameters params = Frictionless(1e3);
  State a = testing::RandomGas(150, 0.3, 2, params), b = a;
  MinimizeAssemblyOptions o;
  AssembleByMinimization(a, o);
  AssembleByMinimization(b, o);
  ASSERT_EQ(a.s.size(), b.s.size());
  for (size_t i = 0; i < a.s.size(); ++i) ASSERT_TRUE(a.s[i] == b.s[i]) << "disk " << i;
  EXPECT_TRUE(a.cell.h() == b.cell.h());
}

TEST(Assembly, BadOptionsNameTheField) {
  State st = testing::RandomGas(50, 0.3, 1, Frictionless(1e3));
  MinimizeAssemblyOptions o;
  o.minimizer = "newton";
  try {
    AssembleByMinimization(st, o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("minimizer"), std::string::npos) << e.what();
  }
  o = MinimizeAssemblyOptions{};
  o.kappa_factor = 1.0;
  EXPECT_THROW(AssembleByMinimization(st, o), InputError);
  EXPECT_THROW(MakeMinimizer("bfgs"), InputError);
}

}  // namespace
}  // namespace granprobe
