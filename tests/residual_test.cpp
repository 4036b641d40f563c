// The shared quasistatic residual and its Jacobian (solvers/quasistatic/residual.h), and the
// sparse solver wrappers (solvers/quasistatic/sparse_solver.h).
#include "solvers/quasistatic/residual.h"

#include <cmath>
#include <memory>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "solvers/quasistatic/krylov.h"
#include "solvers/quasistatic/sparse_solver.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

using testing::HexagonalLattice;
using testing::RandomGas;

Parameters Params(double kn = 1e3, double kt = 1e3, double mu = 0.3) {
  Parameters p;
  p.kn = kn;
  p.kt = kt;
  p.mu = mu;
  return p;
}

// A contact-rich frictional configuration: a random gas squeezed affinely to solid fraction
// phi, contacts refreshed, tangential displacements δ drawn inside the Coulomb cone (a fraction
// `fill` of the limit). Not an equilibrium: the Jacobian check does not need one.
State SqueezedGas(int n, double phi, std::uint64_t seed, double fill, const Parameters& p) {
  State st = RandomGas(n, 0.4, seed, p);
  st.cell = Cell(st.cell.h() * std::sqrt(0.4 / phi));
  st.reference_cell = st.cell;
  RefreshContacts(st);
  std::mt19937_64 rng(seed + 7);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  for (Contact& c : st.contacts) c.delta = fill * uni(rng) * p.mu * c.fn / p.kt;
  EvaluateContacts(st);
  return st;
}

Eigen::VectorXd RandomIncrement(int n, double scale, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  Eigen::VectorXd x(n);
  for (int k = 0; k < n; ++k) x[k] = scale * uni(rng);
  return x;
}

// Every third contact of `sys` driven far past the Coulomb limit (trial |F_T| = 2 μ F_N).
void DriveEveryThirdContactPastTheLimit(const State& st, ResidualSystem* sys) {
  int k = 0;
  for (ResidualContact& c : sys->mutable_contacts()) {
    if (k++ % 3) continue;
    const double fn = st.params.kn * (st.radius[c.i] + st.radius[c.j] - c.branch_ref.norm());
    c.delta0 = (k % 2 ? 2.0 : -2.0) * st.params.mu * fn / st.params.kt;
  }
}

// The driven configuration of the sliding tests: the 250-disk gas under `load`, every third
// contact past its limit.
std::unique_ptr<ResidualSystem> DrivenGas(const StepLoad& load) {
  const State st = SqueezedGas(250, 0.86, 12, 0.5, Params());
  auto sys = std::make_unique<ResidualSystem>(st, load);
  DriveEveryThirdContactPastTheLimit(st, sys.get());
  return sys;
}

// A driven gas under stress targets and a random increment of its unknowns (size 1e-4).
struct Driven {
  std::unique_ptr<ResidualSystem> sys;
  Eigen::VectorXd x;
};
Driven DrivenIncrement(const Vec3& stress_target, std::uint64_t seed) {
  StepLoad load;
  load.stress_target = stress_target;
  Driven d{DrivenGas(load), {}};
  d.x = RandomIncrement(d.sys->num_dofs(), 1e-4, seed);
  return d;
}

// Max over entries of |J_ij − J_fd,ij| / max_k |J_ik| (each row on its own scale: force rows,
// moment rows and stress rows differ by orders of magnitude), J_fd the central difference of
// r, column by column.
double JacobianError(const ResidualSystem& sys, const Eigen::VectorXd& x, const ResidualOptions& jac_options,
                     const ResidualOptions& res_options, double h) {
  Evaluation ev;
  SparseMatrix jac;
  sys.Evaluate(x, jac_options, &ev, &jac);
  const Eigen::MatrixXd dense = Eigen::MatrixXd(jac);
  const Eigen::VectorXd row_scale = dense.cwiseAbs().rowwise().maxCoeff().cwiseMax(1e-300);
  double err = 0;
  Evaluation ep, em;
  for (int col = 0; col < sys.num_dofs(); ++col) {
    Eigen::VectorXd xp = x, xm = x;
    xp[col] += h;
    xm[col] -= h;
    sys.Evaluate(xp, res_options, &ep, nullptr);
    sys.Evaluate(xm, res_options, &em, nullptr);
    const Eigen::VectorXd fd = (ep.residual - em.residual) / (2 * h);
    err = std::max(err, ((fd - dense.col(col)).cwiseAbs().array() / row_scale.array()).maxCoeff());
  }
  std::printf("  max_ij |J - J_fd| / max_k |J_ik| = %.3e (%d dofs)\n", err, sys.num_dofs());
  return err;
}

TEST(Residual, MatchesSharedModelAtTheReference) {
  const State st = SqueezedGas(200, 0.86, 3, 0.5, Params());
  const std::vector<bool> rattler = FindRattlers(st);
  StepLoad load;
  load.stress_target = Vec3(0.3, 0.2, 0.1);
  ResidualSystem sys(st, load, rattler);
  Evaluation ev;
  sys.Evaluate(Eigen::VectorXd::Zero(sys.num_dofs()), ResidualOptions{}, &ev);
  // Forces and moments: r = −(net load) of ComputeDiskLoads for disks without rattler neighbours.
  State only = st;
  only.contacts.clear();
  for (const Contact& c : st.contacts)
    if (!rattler[c.i] && !rattler[c.j]) only.contacts.push_back(c);
  const DiskLoads loads = ComputeDiskLoads(only);
  double err = 0, fmax = 0;
  for (int i = 0; i < st.NumDisks(); ++i) {
    for (int c = 0; c < 2; ++c) {
      fmax = std::max(fmax, std::abs(loads.force[i][c]));
      if (sys.DiskDof(i, c) >= 0) err = std::max(err, std::abs(ev.residual[sys.DiskDof(i, c)] + loads.force[i][c]));
    }
    if (sys.DiskDof(i, 2) >= 0) err = std::max(err, std::abs(ev.residual[sys.DiskDof(i, 2)] + loads.moment[i]));
  }
  std::printf("  force/moment mismatch %.3e (max force %.3e)\n", err, fmax);
  EXPECT_LT(err, 1e-12 * fmax);
  const Vec3 sigma = StressVec3(only);
  std::printf("  stress %.12g %.12g %.12g vs Love %.12g %.12g %.12g\n", ev.stress[0], ev.stress[1], ev.stress[2],
              sigma[0], sigma[1], sigma[2]);
  EXPECT_LT((ev.stress - sigma).norm(), 1e-12 * sigma.norm());
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(ev.residual[sys.StrainDof(a)], ev.area * (sigma[a] - load.stress_target[a]), 1e-10 * sigma.norm());
  // Translation removed: the pinned disk keeps only its rotation.
  EXPECT_EQ(sys.DiskDof(sys.pinned_disk(), 0), -1);
  EXPECT_GE(sys.DiskDof(sys.pinned_disk(), 2), 0);
  EXPECT_EQ(sys.num_dofs(), sys.num_disk_dofs() + 3);
}

TEST(Residual, DiskOffsetShiftsTheDiskRowsOnly) {
  const State st = SqueezedGas(120, 0.86, 4, 0.5, Params());
  StepLoad load;
  load.stress_target = Vec3(0.3, 0.2, 0.1);
  StepLoad shifted = load;
  shifted.disk_offset.resize(st.NumDisks());
  for (int i = 0; i < st.NumDisks(); ++i) shifted.disk_offset[i] = Vec3(1e-3 * i, -2e-3 * i, 5e-4);
  const std::vector<bool> rattler = FindRattlers(st);
  ResidualSystem a(st, load, rattler), b(st, shifted, rattler);
  const Eigen::VectorXd x = RandomIncrement(a.num_dofs(), 1e-6, 9);
  Evaluation ea, eb;
  SparseMatrix ja, jb;
  a.Evaluate(x, ResidualOptions{}, &ea, &ja);
  b.Evaluate(x, ResidualOptions{}, &eb, &jb);
  Eigen::VectorXd expected = ea.residual;
  for (int i = 0; i < st.NumDisks(); ++i)
    for (int c = 0; c < 3; ++c)
      if (a.DiskDof(i, c) >= 0) expected[a.DiskDof(i, c)] -= shifted.disk_offset[i][c];
  EXPECT_EQ((eb.residual - expected).cwiseAbs().maxCoeff(), 0.0);
  for (int k = a.num_disk_dofs(); k < a.num_dofs(); ++k) EXPECT_EQ(eb.residual[k], ea.residual[k]);
  EXPECT_EQ(SparseMatrix(jb - ja).norm(), 0.0);
}

TEST(Residual, JacobianMatchesFiniteDifferencesStick) {
  const State st = SqueezedGas(250, 0.86, 11, 0.5, Params());
  StepLoad load;
  load.stress_target = Vec3(1.0, 1.2, 0.1);
  ResidualSystem sys(st, load);
  // Small increment: every contact stays inside its Coulomb cone.
  const Eigen::VectorXd x = RandomIncrement(sys.num_dofs(), 1e-6, 5);
  ResidualOptions opt;  // Coulomb, geometric
  Evaluation ev;
  sys.Evaluate(x, opt, &ev);
  std::printf("  %d active contacts, %d sliding\n", ev.n_active, ev.n_sliding);
  ASSERT_EQ(ev.n_sliding, 0);
  ASSERT_GT(ev.n_active, 250);
  EXPECT_LT(JacobianError(sys, x, opt, opt, 1e-7), 1e-7);
  // The test can fail: the material tangent lacks the prestress terms.
  ResidualOptions material = opt;
  material.geometric = false;
  EXPECT_GT(JacobianError(sys, x, material, opt, 1e-7), 1e-4);
}

TEST(Residual, JacobianMatchesFiniteDifferencesSliding) {
  StepLoad load;
  load.stress_controlled = {true, false, true};  // mixed control: ε22 imposed
  load.stress_target = Vec3(1.0, 0.0, -0.2);
  load.strain = Vec3(0.0, 2e-3, 0.0);
  const auto driven = DrivenGas(load);
  ResidualSystem& sys = *driven;
  const State& st = sys.reference();
  EXPECT_EQ(sys.StrainDof(1), -1);
  const Eigen::VectorXd x = RandomIncrement(sys.num_dofs(), 1e-4, 6);
  ResidualOptions opt;
  Evaluation ev;
  sys.Evaluate(x, opt, &ev);
  std::printf("  %d active contacts, %d sliding\n", ev.n_active, ev.n_sliding);
  ASSERT_GT(ev.n_sliding, 50);
  EXPECT_LT(JacobianError(sys, x, opt, opt, 1e-7), 1e-7);
  // The tangent is unsymmetric with sliding contacts.
  SparseMatrix jac;
  sys.Evaluate(x, opt, &ev, &jac);
  const double asym = Eigen::MatrixXd(jac - SparseMatrix(jac.transpose())).cwiseAbs().maxCoeff();
  std::printf("  max|J - J^T| = %.3e\n", asym);
  EXPECT_GT(asym, 1e-2 * st.params.kn * st.params.mu);
}

// ResidualOptions::disk_blocks: each disk's diagonal block equals the Jacobian's entries to
// the bit (the variational sub-step's shift is computed from them without assembling H), with
// frozen thresholds and the symmetric part, on the fixed pattern, with or without the matrix.
TEST(Residual, DiskBlocksAreTheJacobiansDiagonalBlocks) {
  const Driven driven = DrivenIncrement(Vec3(1.0, 0.9, -0.2), 7);
  const ResidualSystem& sys = *driven.sys;
  const State& st = sys.reference();
  const Eigen::VectorXd& x = driven.x;
  ResidualOptions opt;
  Evaluation ev;
  sys.Evaluate(x, opt, &ev);
  ASSERT_GT(ev.n_sliding, 50);
  std::vector<double> thresholds(ev.contacts.size());
  for (size_t k = 0; k < thresholds.size(); ++k) thresholds[k] = st.params.mu * ev.contacts[k].fn;
  ResidualOptions frozen;
  frozen.thresholds = &thresholds;
  frozen.symmetric = true;
  frozen.fixed_pattern = true;
  std::vector<char> mask(ev.contacts.size(), 0);  // the sub-step's kink mask: some stiff sides
  for (size_t k = 0; k < mask.size(); k += 5) mask[k] = 1;
  frozen.stick_tangent = &mask;
  std::vector<Eigen::Matrix3d> with_matrix, alone;
  frozen.disk_blocks = &with_matrix;
  SparseMatrix h;
  sys.Evaluate(x, frozen, &ev, &h);
  frozen.disk_blocks = &alone;
  sys.Evaluate(x, frozen, &ev, nullptr);
  ASSERT_EQ(with_matrix.size(), static_cast<size_t>(st.NumDisks()));
  int compared = 0, nonzero = 0;
  for (int i = 0; i < st.NumDisks(); ++i)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        const int ra = sys.DiskDof(i, a), cb = sys.DiskDof(i, b);
        if (ra < 0 || cb < 0) {
          EXPECT_EQ(with_matrix[i](a, b), 0.0);
          continue;
        }
        EXPECT_EQ(with_matrix[i](a, b), h.coeff(ra, cb)) << i << " " << a << " " << b;
        EXPECT_EQ(alone[i](a, b), with_matrix[i](a, b)) << i << " " << a << " " << b;
        ++compared;
        nonzero += h.coeff(ra, cb) != 0.0;
      }
  std::printf("  %d diagonal-block entries compared, %d nonzero\n", compared, nonzero);
  EXPECT_GT(nonzero, 3 * st.NumDisks());
}

// ResidualOptions::fixed_pattern: the Jacobian assembled into the cached pattern (each
// contact's 81 slots computed from its disks' neighbour ranks) equals the one assembled from
// triplets, entry by entry, with a disk whose translation is pinned (fewer dofs).
TEST(Residual, FixedPatternJacobianEqualsTheTripletAssembly) {
  const Driven driven = DrivenIncrement(Vec3(1.0, 0.9, -0.2), 11);
  const ResidualSystem& sys = *driven.sys;
  int missing = 0;
  for (int i = 0; i < sys.reference().NumDisks(); ++i)
    for (int c = 0; c < 3; ++c) missing += !sys.rattler()[i] && sys.DiskDof(i, c) < 0;
  EXPECT_GT(missing, 0);
  const Eigen::VectorXd& x = driven.x;
  ResidualOptions triplets, fixed;
  fixed.fixed_pattern = true;
  Evaluation ev;
  SparseMatrix a, b;
  sys.Evaluate(x, triplets, &ev, &a);
  sys.Evaluate(x, fixed, &ev, &b);
  const Eigen::MatrixXd da(a), db(b);
  EXPECT_GT(b.nonZeros(), a.nonZeros());  // the fixed pattern stores zeros explicitly
  EXPECT_LE((da - db).cwiseAbs().maxCoeff(), 1e-14 * da.cwiseAbs().maxCoeff());
  EXPECT_GT(da.cwiseAbs().maxCoeff(), 0.0);
}

// ResidualOptions::sym_disk_blocks, SameElementContacts and AddDiskBlocks, as the variational
// sub-step uses them when it keeps its factor: the frozen-threshold Hessian's disk blocks are
// the symmetric part of the exact tangent's wherever the elements agree (a closed contact that
// sticks at x, or slides with the stiff side in both masks), plus the other contacts evaluated
// alone. Taking every contact from the tangent would be wrong: a sliding contact's tangent
// carries ±μ dF_N.
TEST(Residual, FrozenHessianBlocksFromTheTangentsEvaluation) {
  const Driven driven = DrivenIncrement(Vec3(1.0, 0.9, -0.2), 7);
  const ResidualSystem& sys = *driven.sys;
  const State& st = sys.reference();
  const Eigen::VectorXd& x = driven.x;
  ResidualOptions exact;
  exact.fixed_pattern = true;
  Evaluation ev;
  sys.Evaluate(x, exact, &ev);
  ASSERT_GT(ev.n_sliding, 50);
  const size_t nc = ev.contacts.size();
  std::vector<double> thresholds(nc);
  for (size_t k = 0; k < nc; ++k) thresholds[k] = ev.contacts[k].active ? st.params.mu * ev.contacts[k].fn : 0.0;
  std::vector<char> frozen_mask(nc, 0), exact_mask(nc, 0);
  for (size_t k = 0; k < nc; k += 5) frozen_mask[k] = 1;
  for (size_t k = 0; k < nc; k += 3) exact_mask[k] = 1;
  const std::vector<char> same = SameElementContacts(ev, frozen_mask, exact_mask), all(nc, 1);
  int sliding_same = 0, sliding_other = 0;
  for (size_t k = 0; k < nc; ++k) {
    const ContactEvaluation& ce = ev.contacts[k];
    sliding_same += same[k] && ce.sliding;
    sliding_other += ce.sliding && !same[k];
  }
  // Both sliding kinds are exercised: with the stiff side in both masks (same) and off it
  // (evaluated again). This configuration has no open contact.
  EXPECT_GT(sliding_same, 0);
  EXPECT_GT(sliding_other, 0);
  ResidualOptions frozen = exact;
  frozen.thresholds = &thresholds;
  frozen.symmetric = true;
  frozen.stick_tangent = &frozen_mask;
  std::vector<Eigen::Matrix3d> reference;
  frozen.disk_blocks = &reference;
  SparseMatrix h;
  sys.Evaluate(x, frozen, &ev, &h);
  frozen.disk_blocks = nullptr;

  ResidualOptions tangent = exact;
  tangent.stick_tangent = &exact_mask;
  auto tangent_blocks = [&](const std::vector<char>& which) {
    std::vector<Eigen::Matrix3d> blocks;
    ResidualOptions t = tangent;
    t.sym_disk_blocks = &blocks;
    t.sym_block_contacts = &which;
    SparseMatrix jac;
    Evaluation e;
    sys.Evaluate(x, t, &e, &jac);
    return blocks;
  };
  std::vector<Eigen::Matrix3d> blocks = tangent_blocks(same);
  sys.AddDiskBlocks(x, frozen, same, &blocks);
  const std::vector<Eigen::Matrix3d> wrong = tangent_blocks(all);
  double worst = 0, worst_wrong = 0;
  for (int i = 0; i < st.NumDisks(); ++i) {
    const double scale = std::max(reference[i].norm(), 1e-300);
    worst = std::max(worst, (blocks[i] - reference[i]).norm() / scale);
    worst_wrong = std::max(worst_wrong, (wrong[i] - reference[i]).norm() / scale);
  }
  std::printf("  blocks from the tangent: worst relative difference %.2e (every contact from it: %.2e)\n", worst,
              worst_wrong);
  EXPECT_LT(worst, 1e-13);
  EXPECT_GT(worst_wrong, 1e-3);
  EXPECT_THROW(sys.AddDiskBlocks(x, frozen, std::vector<char>(nc + 1, 1), &blocks), InputError);
  EXPECT_THROW(SameElementContacts(ev, std::vector<char>(nc + 1, 0), exact_mask), InputError);
  ResidualOptions without_jacobian = tangent;
  without_jacobian.sym_disk_blocks = &blocks;
  without_jacobian.sym_block_contacts = &same;
  EXPECT_THROW(sys.Evaluate(x, without_jacobian, &ev), InputError);
}

TEST(Residual, StickTangentMaskChangesTheTangentOfTheMaskedContactsOnly) {
  // The same driven configuration as the sliding test.
  const Driven driven = DrivenIncrement(Vec3(1.0, 1.0, -0.2), 6);
  const ResidualSystem& sys = *driven.sys;
  const State& st = sys.reference();
  const Eigen::VectorXd& x = driven.x;
  ResidualOptions coulomb;
  coulomb.geometric = false;
  Evaluation ec, em, es;
  SparseMatrix jc, jm, js;
  sys.Evaluate(x, coulomb, &ec, &jc);
  ASSERT_GT(ec.n_sliding, 50);
  // The slip of the return mapping: zero where a contact sticks, beyond the limit where it slides.
  for (const ContactEvaluation& ce : ec.contacts) {
    if (!ce.active || !ce.sliding) {
      EXPECT_EQ(ce.slip, 0.0);
      continue;
    }
    EXPECT_NEAR(st.params.kt * std::abs(ce.delta), st.params.mu * ce.fn, 1e-12 * ce.fn);
    EXPECT_GT(ce.slip * ce.delta, 0.0);
  }
  // Every contact masked: the residual is the Coulomb one, the tangent the sticking one.
  std::vector<char> all(sys.contacts().size(), 1);
  ResidualOptions masked = coulomb;
  masked.stick_tangent = &all;
  sys.Evaluate(x, masked, &em, &jm);
  EXPECT_EQ((em.residual - ec.residual).cwiseAbs().maxCoeff(), 0.0);
  ResidualOptions stick = coulomb;
  stick.tangential = TangentialLaw::kStick;
  sys.Evaluate(x, stick, &es, &js);
  EXPECT_LT(SparseMatrix(jm - js).norm(), 1e-12 * js.norm());
  EXPECT_GT(SparseMatrix(jm - jc).norm(), 1e-3 * js.norm());
  // One sliding contact masked: the tangent changes in that contact's rows and columns only.
  std::vector<char> one(sys.contacts().size(), 0);
  size_t m = 0;
  while (!(ec.contacts[m].active && ec.contacts[m].sliding)) ++m;
  one[m] = 1;
  masked.stick_tangent = &one;
  sys.Evaluate(x, masked, &em, &jm);
  const ResidualContact& c = sys.contacts()[m];
  std::vector<bool> touched(sys.num_dofs(), false);
  for (int d : {c.i, c.j})
    for (int q = 0; q < 3; ++q)
      if (sys.DiskDof(d, q) >= 0) touched[sys.DiskDof(d, q)] = true;
  for (int a = 0; a < 3; ++a) touched[sys.StrainDof(a)] = true;
  const Eigen::MatrixXd diff = Eigen::MatrixXd(SparseMatrix(jm - jc));
  double outside = 0;
  for (int r = 0; r < diff.rows(); ++r)
    for (int q = 0; q < diff.cols(); ++q)
      if (!touched[r] || !touched[q]) outside = std::max(outside, std::abs(diff(r, q)));
  EXPECT_EQ(outside, 0.0);
  EXPECT_GT(diff.cwiseAbs().maxCoeff(), 0.1 * st.params.kt);
}

TEST(Residual, JacobianMatchesFiniteDifferencesNoFrictionLimit) {
  // kStick ignores the Coulomb limit: δ far beyond it still acts as an elastic spring.
  State st = SqueezedGas(150, 0.87, 13, 3.0, Params());
  StepLoad load;
  load.stress_target = Vec3(0.5, 0.5, 0.0);
  ResidualSystem sys(st, load);
  ResidualOptions opt;
  opt.tangential = TangentialLaw::kStick;
  Evaluation ev;
  const Eigen::VectorXd x = RandomIncrement(sys.num_dofs(), 1e-3, 7);
  sys.Evaluate(x, opt, &ev);
  EXPECT_EQ(ev.n_sliding, 0);
  EXPECT_LT(JacobianError(sys, x, opt, opt, 1e-6), 1e-7);
}

TEST(Residual, SymmetryOfTheStickingTangent) {
  const State st = testing::PerturbedHexagonalLattice(16, 16, 14, Params());  // δ = 0: no tangential prestress
  StepLoad load;
  ResidualSystem sys(st, load);
  Evaluation ev;
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(sys.num_dofs());
  sys.Evaluate(x0, {}, &ev);
  load.stress_target = ev.stress;  // σ_target = σ₀: C = dσ/dε
  sys.SetLoad(load);
  ResidualOptions material;
  material.geometric = false;
  SparseMatrix jm, jg;
  sys.Evaluate(x0, material, &ev, &jm);
  sys.Evaluate(x0, {}, &ev, &jg);
  const int nu = sys.num_disk_dofs();
  const Eigen::MatrixXd m = Eigen::MatrixXd(jm), g = Eigen::MatrixXd(jg);
  const double asym_m = (m - m.transpose()).cwiseAbs().maxCoeff() / m.cwiseAbs().maxCoeff();
  // With F_T = 0, the grain block including geometric terms is symmetric (a potential).
  const Eigen::MatrixXd guu = g.topLeftCorner(nu, nu);
  const double asym_g = (guu - guu.transpose()).cwiseAbs().maxCoeff() / guu.cwiseAbs().maxCoeff();
  std::printf("  asymmetry: material %.3e, geometric K_uu %.3e\n", asym_m, asym_g);
  EXPECT_LT(asym_m, 1e-14);
  EXPECT_LT(asym_g, 1e-14);
  // Positive definite grain block (Cholesky succeeds).
  SparseMatrix kuu = jg.topLeftCorner(nu, nu);
  kuu.makeCompressed();
  CholeskySolver chol;
  EXPECT_TRUE(chol.Factorize(kuu).ok());
}

TEST(Residual, ApplySolutionAtZeroReproducesTheState) {
  const State st = HexagonalLattice(6, 6, 0.5, 1e-3, Params());
  ResidualSystem sys(st, StepLoad{});
  const State out = sys.ApplySolution(Eigen::VectorXd::Zero(sys.num_dofs()), {});
  ASSERT_EQ(out.contacts.size(), st.contacts.size());
  double err = 0;
  for (size_t k = 0; k < st.contacts.size(); ++k)
    err = std::max(err, std::abs(out.contacts[k].fn - st.contacts[k].fn) + (out.Branch(out.contacts[k]) - st.Branch(st.contacts[k])).norm());
  std::printf("  max contact mismatch %.3e\n", err);
  EXPECT_LT(err, 1e-12);
  // A uniform strain with u = 0 moves the cell and the disks affinely.
  Eigen::VectorXd x = Eigen::VectorXd::Zero(sys.num_dofs());
  x[sys.StrainDof(0)] = 1e-3;
  const State strained = sys.ApplySolution(x, {});
  const Vec3 eps = StrainVec3(strained.cell, st.cell);
  std::printf("  strain %.6g %.6g %.6g\n", eps[0], eps[1], eps[2]);
  EXPECT_NEAR(eps[0], 1e-3, 1e-15);
  EXPECT_NEAR(eps[1], 0, 1e-15);
}

TEST(Residual, BadInput) {
  State st = HexagonalLattice(4, 4, 0.5, 1e-3, Params());
  StepLoad load;
  load.stress_target[1] = std::nan("");
  EXPECT_THROW(ResidualSystem(st, load), InputError);
  // No network: a gas is all rattlers.
  EXPECT_THROW(ResidualSystem(RandomGas(20, 0.2, 1, Params()), StepLoad{}), InputError);
  ResidualSystem sys(st, StepLoad{});
  StepLoad mixed;
  mixed.stress_controlled = {true, false, true};
  EXPECT_THROW(sys.SetLoad(mixed), InputError);
}

// ---------------------------------------------------------------- sparse solvers

SparseMatrix Laplacian1d(int n, double shift) {
  std::vector<Eigen::Triplet<double>> t;
  for (int k = 0; k < n; ++k) {
    t.emplace_back(k, k, 2.0 + shift);
    if (k + 1 < n) t.emplace_back(k, k + 1, -1.0), t.emplace_back(k + 1, k, -1.0);
  }
  SparseMatrix a(n, n);
  a.setFromTriplets(t.begin(), t.end());
  a.makeCompressed();
  return a;
}

TEST(SparseSolver, CholeskySolvesAndReusesTheAnalysis) {
  const SparseMatrix a = Laplacian1d(50, 0.01);
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(50, 2);
  CholeskySolver chol;
  ASSERT_TRUE(chol.Factorize(a).ok());
  Eigen::MatrixXd x;
  ASSERT_TRUE(chol.Solve(b, &x));
  const Eigen::MatrixXd ref = Eigen::MatrixXd(a).ldlt().solve(b);
  std::printf("  |x - x_dense| = %.3e\n", (x - ref).norm());
  EXPECT_LT((x - ref).norm(), 1e-10 * ref.norm());
  const FactorInfo again = chol.Factorize(Laplacian1d(50, 0.02));  // same pattern, new values
  EXPECT_TRUE(again.ok());
  EXPECT_TRUE(again.reused_analysis);
  EXPECT_EQ(chol.analyses(), 1);
}

// Pattern reuse (the variational sub-step's factor): a matrix whose pattern lies within the
// analyzed one is factored on it without a new analysis, and one with new entries is
// analyzed once on the union, which then serves both; the solutions are those of each
// matrix. Without pattern reuse every new pattern is analyzed.
TEST(SparseSolver, CholeskyPatternReuseKeepsTheAnalysisForSubpatterns) {
  const int n = 40;
  auto with_links = [&](const std::vector<std::pair<int, int>>& links) {
    SparseMatrix a = Laplacian1d(n, 0.05);
    for (auto [i, j] : links) a.coeffRef(i, j) += -0.3, a.coeffRef(j, i) += -0.3, a.coeffRef(i, i) += 0.3,
                              a.coeffRef(j, j) += 0.3;
    a.makeCompressed();
    return a;
  };
  const SparseMatrix full = with_links({{0, 10}, {5, 30}});  // two long links
  const SparseMatrix one = with_links({{0, 10}});          // one of them opened
  const SparseMatrix other = with_links({{0, 10}, {7, 20}});  // another formed
  const Eigen::VectorXd b = Eigen::VectorXd::Random(n);
  auto check = [&](CholeskySolver& chol, const SparseMatrix& a) {
    const FactorInfo fi = chol.Factorize(a);
    EXPECT_TRUE(fi.ok());
    Eigen::VectorXd x;
    EXPECT_TRUE(chol.SolveVector(b, &x));
    const Eigen::VectorXd ref = Eigen::MatrixXd(a).ldlt().solve(b);
    EXPECT_LT((x - ref).norm(), 1e-12 * ref.norm());
    return fi.reused_analysis;
  };
  CholeskySolver reuse;
  reuse.set_pattern_reuse(true);
  EXPECT_FALSE(check(reuse, full));
  EXPECT_TRUE(check(reuse, one));     // within the analyzed pattern
  EXPECT_FALSE(check(reuse, other));  // (7, 20) is new: the union is analyzed
  EXPECT_TRUE(check(reuse, full));    // within the union
  EXPECT_TRUE(check(reuse, one));
  EXPECT_EQ(reuse.analyses(), 2);
  CholeskySolver plain;
  for (const SparseMatrix* a : {&full, &one, &other, &full, &one}) check(plain, *a);
  EXPECT_EQ(plain.analyses(), 5);
  // Another size is analyzed afresh.
  const FactorInfo bigger = reuse.Factorize(Laplacian1d(n + 1, 0.05));
  EXPECT_TRUE(bigger.ok());
  EXPECT_FALSE(bigger.reused_analysis);
  EXPECT_EQ(reuse.analyses(), 3);
}

// GMRES preconditioned by the factor of a nearby matrix, in a weighted norm: it converges,
// and its first preconditioned vector scaled by first_direction is the preconditioner applied
// to b (the variational sub-step's frozen-threshold direction); 0 when b = 0 or when the
// preconditioner fails.
TEST(SparseSolver, GmresFirstDirectionIsThePreconditionedRightHandSide) {
  const SparseMatrix a = Laplacian1d(60, 0.01);
  CholeskySolver near;
  ASSERT_TRUE(near.Factorize(Laplacian1d(60, 0.05)).ok());
  const Eigen::VectorXd b = Eigen::VectorXd::Random(60);
  Eigen::VectorXd w = Eigen::VectorXd::Ones(60);
  for (int k = 0; k < 60; k += 3) w[k] = 0.25;
  auto precond = [&](const Eigen::VectorXd& v, Eigen::VectorXd* z) { return near.SolveVector(v, z); };
  quasistatic::GmresWorkspace ws;
  Eigen::VectorXd x, mb;
  bool converged = false;
  const int its = quasistatic::Gmres(a, b, w, precond, 1e-10, 60, &x, &converged, &ws);
  ASSERT_TRUE(converged);
  EXPECT_GT(its, 1);
  EXPECT_LT((a * x - b).norm(), 1e-8 * b.norm());
  ASSERT_TRUE(near.SolveVector(b, &mb));
  const Eigen::VectorXd first = ws.first_direction * ws.z.col(0);
  std::printf("  %d iterations; |first - M^-1 b| / |M^-1 b| = %.3e\n", its, (first - mb).norm() / mb.norm());
  EXPECT_LT((first - mb).norm(), 1e-13 * mb.norm());
  quasistatic::Gmres(a, Eigen::VectorXd::Zero(60), w, precond, 1e-10, 60, &x, &converged, &ws);
  EXPECT_EQ(ws.first_direction, 0.0);
  auto failing = [](const Eigen::VectorXd&, Eigen::VectorXd*) { return false; };
  quasistatic::Gmres(a, b, w, failing, 1e-10, 60, &x, &converged, &ws);
  EXPECT_FALSE(converged);
  EXPECT_EQ(ws.first_direction, 0.0);
}

// The preconditioner's solve with the single-precision copy of the factor: within the
// rounding of single precision of the exact solve, on a 2D grid (supernodes of several sizes,
// with rows below their diagonal blocks), and refreshed when the matrix is factored again.
TEST(SparseSolver, SinglePrecisionPreconditionerIsTheSolveToItsRounding) {
  auto grid = [](int m, double shift, double stretch) {
    std::vector<Eigen::Triplet<double>> t;
    const int n = m * m;
    for (int k = 0; k < n; ++k) {
      const int r = k / m, c = k % m;
      t.emplace_back(k, k, 4.0 + shift + stretch * r / m);
      if (c + 1 < m) t.emplace_back(k, k + 1, -1.0), t.emplace_back(k + 1, k, -1.0);
      if (r + 1 < m) t.emplace_back(k, k + m, -1.0), t.emplace_back(k + m, k, -1.0);
    }
    SparseMatrix a(n, n);
    a.setFromTriplets(t.begin(), t.end());
    a.makeCompressed();
    return a;
  };
  CholeskySolver chol;
  Eigen::VectorXd x;
  EXPECT_FALSE(chol.PreconditionVector(Eigen::VectorXd::Ones(4), &x));  // nothing factored
  const Eigen::VectorXd b = Eigen::VectorXd::Random(900);
  for (double stretch : {0.0, 3.0}) {
    const SparseMatrix a = grid(30, 0.01, stretch);
    ASSERT_TRUE(chol.Factorize(a).ok());
    ASSERT_TRUE(chol.supernodal());
    Eigen::VectorXd exact, approx;
    ASSERT_TRUE(chol.SolveVector(b, &exact));
    ASSERT_TRUE(chol.PreconditionVector(b, &approx));
    const double diff = (approx - exact).norm() / exact.norm();
    const double residual = (a * approx - b).norm() / b.norm();
    std::printf("  stretch %g: |M^-1 b - A^-1 b| / |A^-1 b| = %.3e, |A M^-1 b - b| / |b| = %.3e\n", stretch, diff,
                residual);
    EXPECT_LT(diff, 1e-5);
    EXPECT_LT(residual, 1e-5);
  }
  EXPECT_FALSE(chol.PreconditionVector(Eigen::VectorXd::Ones(899), &x));  // another size
}

TEST(SparseSolver, CholeskyDetectsIndefiniteAndInertiaCountsPivots) {
  SparseMatrix a = Laplacian1d(30, 0.5);
  a.coeffRef(7, 7) = -4.0;  // one negative eigenvalue region
  CholeskySolver chol;
  const FactorInfo fi = chol.Factorize(a);
  std::printf("  %s: %s\n", ToString(fi.status), fi.message.c_str());
  EXPECT_EQ(fi.status, FactorStatus::kNotPositiveDefinite);
  EXPECT_GE(fi.column, 0);
  Eigen::MatrixXd x;
  EXPECT_FALSE(chol.Solve(Eigen::MatrixXd::Ones(30, 1), &x));
  // Inertia against the dense eigenvalues.
  const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(a)).eigenvalues();
  const int negative = static_cast<int>((ev.array() < 0).count());
  const Inertia in = ComputeInertia(a);
  std::printf("  inertia: %s (dense: %d negative)\n", in.message.c_str(), negative);
  ASSERT_TRUE(in.ok);
  EXPECT_EQ(in.negative, negative);
  EXPECT_EQ(in.zero, 0);
  // A zero mode: the singular 1-D Laplacian with periodic ends (null vector = constants).
  std::vector<Eigen::Triplet<double>> t;
  for (int k = 0; k < 20; ++k) {
    t.emplace_back(k, k, 2.0);
    t.emplace_back(k, (k + 1) % 20, -1.0);
    t.emplace_back((k + 1) % 20, k, -1.0);
  }
  SparseMatrix ring(20, 20);
  ring.setFromTriplets(t.begin(), t.end());
  ring.makeCompressed();
  const Inertia z = ComputeInertia(ring);
  std::printf("  ring: %s\n", z.message.c_str());
  EXPECT_EQ(z.zero, 1);
  EXPECT_EQ(z.negative, 0);
}

TEST(SparseSolver, LuSolvesUnsymmetricAndDetectsSingular) {
  SparseMatrix a = Laplacian1d(40, 0.1);
  a.coeffRef(3, 4) = 0.7;  // unsymmetric
  a.coeffRef(10, 9) = -0.3;
  LuSolver lu;
  ASSERT_TRUE(lu.Factorize(a).ok());
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(40, 3);
  Eigen::MatrixXd x;
  ASSERT_TRUE(lu.Solve(b, &x));
  const double err = (Eigen::MatrixXd(a) * x - b).norm();
  std::printf("  |A x - b| = %.3e\n", err);
  EXPECT_LT(err, 1e-12 * b.norm());
  a.coeffRef(3, 4) = 0.6;
  EXPECT_TRUE(lu.Factorize(a).reused_analysis);
  EXPECT_EQ(lu.analyses(), 1);
  SparseMatrix s = a;
  for (int k = 0; k < 40; ++k) s.coeffRef(5, k) = 0.0;  // a zero row
  s.makeCompressed();
  EXPECT_EQ(lu.Factorize(s).status, FactorStatus::kSingular);
}

}  // namespace
}  // namespace granprobe
