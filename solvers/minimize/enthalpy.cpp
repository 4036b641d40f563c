#include "solvers/minimize/enthalpy.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "src/model/contact_law.h"
#include "src/model/error.h"

namespace granprobe {

void EnthalpyOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* what) {
    std::ostringstream m;
    m << "EnthalpyOptions::" << field << " = " << v << ": must be " << what;
    throw InputError(m.str());
  };
  if (!(pressure > 0 && std::isfinite(pressure))) fail("pressure", pressure, "finite and > 0");
  if (!(skin > 0 && std::isfinite(skin))) fail("skin", skin, "finite and > 0");
  if (!(force_tol > 0)) fail("force_tol", force_tol, "> 0");
  if (!(stress_tol > 0)) fail("stress_tol", stress_tol, "> 0");
  if (!(max_solid_fraction > 0)) fail("max_solid_fraction", max_solid_fraction, "> 0");
  if (!(max_expansion > 1)) fail("max_expansion", max_expansion, "> 1");
}

EnthalpyProblem::EnthalpyProblem(const State& state, const EnthalpyOptions& options)
    : options_(options), n_(state.NumDisks()), kn_(state.params.kn), radius_(state.radius),
      verlet_(options.skin) {
  options_.Validate();
  const Mat2& h = state.cell.h();
  Require(h(1, 0) == 0.0, "EnthalpyProblem: the cell must be upper triangular (h21 = 0)");
  l0_ = Vec2(h(0, 0), h(1, 1));
  a0_ = l0_[0] * l0_[1];
  sqrt_a0_ = std::sqrt(a0_);
  h12_fixed_ = h(0, 1);
  s_ = state.s;
  forces_.resize(n_);
}

std::vector<double> EnthalpyProblem::InitialPoint() const {
  // x of the state given to the constructor (s_ holds its positions until the first Evaluate).
  Require(evaluations_ == 0, "EnthalpyProblem::InitialPoint: call it before any Evaluate");
  std::vector<double> x(Size(), 0.0);
  for (int i = 0; i < n_; ++i) x[2 * i] = l0_[0] * s_[i][0], x[2 * i + 1] = l0_[1] * s_[i][1];
  if (options_.free_shear) x[2 * n_ + 2] = sqrt_a0_ * h12_fixed_ / l0_[1];
  return x;
}

void EnthalpyProblem::Bounds(std::vector<double>& lower, std::vector<double>& upper) const {
  const double inf = std::numeric_limits<double>::infinity();
  lower.assign(Size(), -inf);
  upper.assign(Size(), inf);
  double disk_area = 0;
  for (double r : radius_) disk_area += std::numbers::pi * r * r;
  const double phi0 = disk_area / a0_;
  const double shrink = std::min(1.0, std::sqrt(phi0 / options_.max_solid_fraction));
  for (int a = 0; a < 2; ++a) {
    lower[2 * n_ + a] = sqrt_a0_ * std::log(shrink);
    upper[2 * n_ + a] = sqrt_a0_ * std::log(options_.max_expansion);
  }
  if (options_.free_shear) {
    lower[2 * n_ + 2] = -0.5 * sqrt_a0_;
    upper[2 * n_ + 2] = 0.5 * sqrt_a0_;
  }
}

Mat2 EnthalpyProblem::CellMatrixAt(const std::vector<double>& x) const {
  const double lx = l0_[0] * std::exp(x[2 * n_] / sqrt_a0_);
  const double ly = l0_[1] * std::exp(x[2 * n_ + 1] / sqrt_a0_);
  const double h12 = options_.free_shear ? l0_[1] * x[2 * n_ + 2] / sqrt_a0_ : h12_fixed_;
  Mat2 h;
  h << lx, h12, 0.0, ly;
  return h;
}

void EnthalpyProblem::Decode(const std::vector<double>& x) {
  h_ = CellMatrixAt(x);
  for (int i = 0; i < n_; ++i) s_[i] = Vec2(x[2 * i] / l0_[0], x[2 * i + 1] / l0_[1]);
}

void EnthalpyProblem::Store(const std::vector<double>& x, State& state) const {
  EnthalpyProblem copy = *this;  // Decode without touching this problem's last evaluation
  copy.Decode(x);
  state.s = copy.s_;
  state.cell = Cell(copy.h_);
  state.contacts.clear();
  for (auto& v : state.v) v = Vec2::Zero();
  for (auto& w : state.omega) w = 0.0;
  state.cell_rate = Mat2::Zero();
}

double EnthalpyProblem::Evaluate(const std::vector<double>& x, std::vector<double>& grad) {
  ++evaluations_;
  Decode(x);
  const Cell cell(h_);
  if (verlet_.NeedsRebuild(cell, s_)) verlet_.Build(cell, s_, radius_);
  const double p = options_.pressure;
  for (auto& f : forces_) f = Vec2::Zero();
  active_.clear();
  double u = 0;
  Mat2 s_sum = Mat2::Zero();  // Σ F_N n ⊗ r_ij = A·σ
  for (const PairCandidate& pc : verlet_.pairs()) {
    const Vec2 ds = s_[pc.j] - s_[pc.i] + pc.k.cast<double>();
    const Vec2 branch = h_ * ds;
    const double rsum = radius_[pc.i] + radius_[pc.j];
    if (branch.squaredNorm() >= rsum * rsum) continue;
    const ContactGeometry g = ComputeGeometry(branch, radius_[pc.i], radius_[pc.j]);
    if (g.overlap <= 0) continue;
    const double fn = NormalForce(g.overlap, kn_);
    u += 0.5 * fn * g.overlap;
    const Vec2 f = fn * g.n;  // on j
    forces_[pc.j] += f;
    forces_[pc.i] -= f;
    s_sum += f * branch.transpose();
    active_.push_back({pc.i, pc.j, pc.k, fn, g.n, g.distance, ds});
  }
  const double area = h_(0, 0) * h_(1, 1);
  stress_ = s_sum / area;
  // ∂U/∂h = Σ (−F_N n) ⊗ ds = −(A σ) h⁻ᵀ.
  const Mat2 du_dh = -s_sum * h_.inverse().transpose();
  dh_dl_ = Vec2(du_dh(0, 0) + p * h_(1, 1), du_dh(1, 1) + p * h_(0, 0));
  grad.resize(Size());
  for (int i = 0; i < n_; ++i) {
    const Vec2 du_ds = -h_.transpose() * forces_[i];
    grad[2 * i] = du_ds[0] / l0_[0];
    grad[2 * i + 1] = du_ds[1] / l0_[1];
  }
  grad[2 * n_] = dh_dl_[0] * h_(0, 0) / sqrt_a0_;
  grad[2 * n_ + 1] = dh_dl_[1] * h_(1, 1) / sqrt_a0_;
  if (options_.free_shear) grad[2 * n_ + 2] = du_dh(0, 1) * l0_[1] / sqrt_a0_;

  max_force_ = 0;
  for (int i = 0; i < n_; ++i)
    if (ignored_.empty() || !ignored_[i]) max_force_ = std::max(max_force_, forces_[i].norm());
  max_force_ /= p;
  stress_error_ = std::max(std::abs(stress_(0, 0) - p), std::abs(stress_(1, 1) - p));
  if (options_.free_shear)
    stress_error_ = std::max(stress_error_, std::sqrt(2.0) * 0.5 * std::abs(stress_(0, 1) + stress_(1, 0)));
  stress_error_ /= p;
  const double log_area = std::log(h_(0, 0) / l0_[0]) + std::log(h_(1, 1) / l0_[1]);
  return u + p * a0_ * std::expm1(log_area);
}

bool EnthalpyProblem::Converged() const {
  return max_force_ <= options_.force_tol && stress_error_ <= options_.stress_tol;
}

Eigen::SparseMatrix<double> EnthalpyProblem::Hessian() const {
  // Raw variables θ: positions s (x = L0 ⊙ s) and cell (lx, ly, h12); b = h·ds is linear in
  // each, bilinear in (h, s). ∇²U = Jᵀ K_b J + Σ_a (∂U/∂b_a) ∂²b_a, with the pair stiffness
  // K_b = K_N n nᵀ − (F_N/|b|)(I − n nᵀ) (the second term is the prestress/geometric one).
  const int m = NumCellVariables();
  const int c0 = 2 * n_;
  const double p = options_.pressure;
  const double lx = h_(0, 0), ly = h_(1, 1);
  // dθ_c/dx_c for the cell variables, and ∂s/∂x for positions.
  const double dc[3] = {lx / sqrt_a0_, ly / sqrt_a0_, l0_[1] / sqrt_a0_};
  const Vec2 dpos(1.0 / l0_[0], 1.0 / l0_[1]);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(active_.size() * (4 + m) * (4 + m) + 8);
  Eigen::Matrix<double, 2, 7> jac;
  int index[7];
  for (const ActivePair& ap : active_) {
    const Mat2 nn = ap.n * ap.n.transpose();
    const Mat2 kb = kn_ * nn - (ap.fn / ap.dist) * (Mat2::Identity() - nn);
    const Mat2 hj = h_ * dpos.asDiagonal();
    jac.setZero();
    jac.block<2, 2>(0, 0) = -hj;
    jac.block<2, 2>(0, 2) = hj;
    // ∂b/∂lx = (ds0, 0), ∂b/∂ly = (0, ds1), ∂b/∂h12 = (ds1, 0).
    jac(0, 4) = ap.ds[0] * dc[0];
    jac(1, 5) = ap.ds[1] * dc[1];
    if (m == 3) jac(0, 6) = ap.ds[1] * dc[2];
    index[0] = 2 * ap.i, index[1] = 2 * ap.i + 1, index[2] = 2 * ap.j, index[3] = 2 * ap.j + 1;
    for (int c = 0; c < m; ++c) index[4 + c] = c0 + c;
    const int w = 4 + m;
    const Eigen::MatrixXd block = jac.leftCols(w).transpose() * kb * jac.leftCols(w);
    for (int a = 0; a < w; ++a)
      for (int b = 0; b < w; ++b)
        if (block(a, b) != 0.0) t.emplace_back(index[a], index[b], block(a, b));
    // Mixed second derivatives of b: ∂²b/∂s_j0∂lx = e0, ∂²b/∂s_j1∂ly = e1, ∂²b/∂s_j1∂h12 = e0
    // (opposite for s_i), contracted with ∂U/∂b = −F_N n.
    const Vec2 gb = -ap.fn * ap.n;
    auto mixed = [&](int pos, int cell, double value) {
      t.emplace_back(pos, cell, value);
      t.emplace_back(cell, pos, value);
    };
    mixed(2 * ap.j, c0, gb[0] * dpos[0] * dc[0]);
    mixed(2 * ap.i, c0, -gb[0] * dpos[0] * dc[0]);
    mixed(2 * ap.j + 1, c0 + 1, gb[1] * dpos[1] * dc[1]);
    mixed(2 * ap.i + 1, c0 + 1, -gb[1] * dpos[1] * dc[1]);
    if (m == 3) {
      mixed(2 * ap.j + 1, c0 + 2, gb[0] * dpos[1] * dc[2]);
      mixed(2 * ap.i + 1, c0 + 2, -gb[0] * dpos[1] * dc[2]);
    }
  }
  // P·A = P·lx·ly, and the curvature of the exponential length map: ∂²l/∂x² = l/A0.
  t.emplace_back(c0, c0 + 1, p * dc[0] * dc[1]);
  t.emplace_back(c0 + 1, c0, p * dc[0] * dc[1]);
  t.emplace_back(c0, c0, dh_dl_[0] * lx / a0_);
  t.emplace_back(c0 + 1, c0 + 1, dh_dl_[1] * ly / a0_);
  Eigen::SparseMatrix<double> hess(Size(), Size());
  hess.setFromTriplets(t.begin(), t.end());
  return hess;
}

}  // namespace granprobe
