#include "solvers/dem/dem_engine.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <tuple>

#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/neighbors.h"

namespace granprobe {

namespace {

// Keys of the integrator data in State::extra.
constexpr const char* kForceKey = "dem.force";    // fx(N), fy(N), torque(N) of the last evaluation
constexpr const char* kStressKey = "dem.stress";  // elastic Love stress 2×2 (row major)
constexpr const char* kCountKey = "dem.counts";   // contacts, sliding contacts
constexpr const char* kLowKey = "dem.position_low";  // low parts of s: x(N), y(N)

struct Carried {
  int i, j, kx, ky;
  double delta;
  bool operator<(const Carried& o) const {
    return std::tie(i, j, kx, ky) < std::tie(o.i, o.j, o.kx, o.ky);
  }
};

double DiskMassD(const Parameters& p) { return p.density * std::numbers::pi / 4.0; }

// hi + lo ← hi + lo + inc without rounding error (Knuth's TwoSum on hi and lo + inc): hi stays
// the double nearest to the sum, lo the remainder.
inline void AddCompensated(double& hi, double& lo, double inc) {
  const double y = lo + inc;
  const double t = hi + y;
  const double yb = t - hi;
  lo = (hi - (t - yb)) + (y - yb);
  hi = t;
}

}  // namespace

DemEngine::DemEngine(const State& state, const DemOptions& options)
    : options_(options),
      params_(state.params),
      reference_cell_(state.reference_cell),
      provenance_(state.provenance),
      control_(state.control) {
  for (const auto& [key, value] : state.extra)
    if (key.rfind("dem.", 0) != 0) other_extra_[key] = value;
  options_.Validate();
  state.Validate();
  n_ = state.NumDisks();
  auto resize = [&](std::vector<double>& a) { a.assign(n_, 0.0); };
  for (auto* a : {&sx_, &sy_, &vx_, &vy_, &w_, &theta_, &rad_, &inv_m_, &inv_i_, &m_, &fx_, &fy_,
                  &tq_, &sx0_, &sy0_, &lx_, &ly_, &ex_, &ey_, &et_})
    resize(*a);
  count_.assign(n_, 0);
  rattler_.assign(n_, 0);
  double m_min = 1e300;
  for (int i = 0; i < n_; ++i) {
    sx_[i] = state.s[i].x();
    sy_[i] = state.s[i].y();
    vx_[i] = state.v[i].x();
    vy_[i] = state.v[i].y();
    w_[i] = state.omega[i];
    theta_[i] = state.theta[i];
    rad_[i] = state.radius[i];
    m_[i] = state.Mass(i);
    inv_m_[i] = 1.0 / m_[i];
    inv_i_[i] = 1.0 / state.Inertia(i);
    m_min = std::min(m_min, m_[i]);
    max_radius_ = std::max(max_radius_, rad_[i]);
  }
  dt_ = options_.dt_fraction * std::sqrt(m_min / params_.kn);
  const double md = DiskMassD(params_);
  drag_rate_ = options_.drag * std::sqrt(params_.kn / md);
  cell_dyn_.mass_per_area = options_.cell_mass * md;
  cell_dyn_.damping = options_.cell_damping * std::sqrt(md * params_.kn);
  h_ = state.cell.h();
  h_ref_inv_ = state.reference_cell.h_inverse();
  rate_ = state.cell_rate;
  CellDynamics::ApplyStrainRates(control_, rate_);
  time_ = state.time;
  step_ = state.step;
  BuildPairs(&state.contacts);

  const auto low = state.extra.find(kLowKey);
  if (low != state.extra.end() && low->second.size() == 2u * n_) {
    std::copy(low->second.begin(), low->second.begin() + n_, lx_.begin());
    std::copy(low->second.begin() + n_, low->second.end(), ly_.begin());
  }
  const auto f = state.extra.find(kForceKey);
  const auto s = state.extra.find(kStressKey);
  const auto c = state.extra.find(kCountKey);
  if (f != state.extra.end() && s != state.extra.end() && c != state.extra.end() &&
      f->second.size() == 3u * n_ && s->second.size() == 4 && c->second.size() == 2) {
    std::copy(f->second.begin(), f->second.begin() + n_, fx_.begin());
    std::copy(f->second.begin() + n_, f->second.begin() + 2 * n_, fy_.begin());
    std::copy(f->second.begin() + 2 * n_, f->second.end(), tq_.begin());
    sigma_ << s->second[0], s->second[1], s->second[2], s->second[3];
    n_contacts_ = static_cast<int>(c->second[0]);
    n_sliding_ = static_cast<int>(c->second[1]);
  } else {
    ComputeForces();
  }
}

void DemEngine::SetControl(const Control& control) {
  control_ = control;
  CellDynamics::ApplyStrainRates(control_, rate_);
}

void DemEngine::BuildPairs(const std::vector<Contact>* contacts) {
  // History to carry: (i < j, k) → δ, from the given contacts or the current pair list.
  std::vector<Carried> carried;
  if (contacts) {
    carried.reserve(contacts->size());
    for (const Contact& c : *contacts) {
      if (c.i < c.j)
        carried.push_back({c.i, c.j, c.k[0], c.k[1], c.delta});
      else
        carried.push_back({c.j, c.i, -c.k[0], -c.k[1], c.delta});  // n and t flip together: δ kept
    }
  } else {
    for (const Pair& p : pairs_)
      if (p.delta != 0.0)
        carried.push_back({p.i, p.j, static_cast<int>(p.kx), static_cast<int>(p.ky), p.delta});
  }
  // Wrap positions into [0,1)², shifting the image of every carried pair (branch unchanged).
  std::vector<int> shx(n_), shy(n_);
  auto wrap = [](double& x, int& shift) {
    double f = std::floor(x);
    double y = x - f;
    if (y >= 1.0) {
      y = 0.0;
      f += 1.0;
    }
    x = y;
    shift = static_cast<int>(f);
  };
  for (int i = 0; i < n_; ++i) {
    wrap(sx_[i], shx[i]);
    wrap(sy_[i], shy[i]);
  }
  for (Carried& c : carried) {
    c.kx += shx[c.j] - shx[c.i];
    c.ky += shy[c.j] - shy[c.i];
  }
  std::sort(carried.begin(), carried.end());

  std::vector<Vec2> s(n_);
  for (int i = 0; i < n_; ++i) s[i] = Vec2(sx_[i], sy_[i]);
  const std::vector<PairCandidate> found = FindPairs(Cell(h_), s, rad_, options_.skin);
  pairs_.clear();
  pairs_.reserve(found.size());
  for (const PairCandidate& pc : found) {
    Pair p;
    p.i = pc.i;
    p.j = pc.j;
    p.kx = pc.k[0];
    p.ky = pc.k[1];
    const Carried key{pc.i, pc.j, pc.k[0], pc.k[1], 0.0};
    const auto it = std::lower_bound(carried.begin(), carried.end(), key);
    p.delta = (it != carried.end() && !(key < *it)) ? it->delta : 0.0;
    p.gamma = options_.contact_damping
                  ? DampingCoefficient(m_[p.i], m_[p.j], params_.kn, params_.zeta)
                  : 0.0;
    pairs_.push_back(p);
  }
  sx0_ = sx_;
  sy0_ = sy_;
  h_build_inv_ = h_.inverse();
  max_disp2_ = 0.0;
  ++rebuilds_;
}

void DemEngine::Rebuild() { BuildPairs(nullptr); }

void DemEngine::ForceRebuild() { Rebuild(); }

void DemEngine::ComputeForces() {
  std::fill(fx_.begin(), fx_.end(), 0.0);
  std::fill(fy_.begin(), fy_.end(), 0.0);
  std::fill(tq_.begin(), tq_.end(), 0.0);
  const double h00 = h_(0, 0), h01 = h_(0, 1), h10 = h_(1, 0), h11 = h_(1, 1);
  const double l00 = rate_(0, 0), l01 = rate_(0, 1), l10 = rate_(1, 0), l11 = rate_(1, 1);
  const double kn = params_.kn, kt = params_.kt, mu = params_.mu, dt = dt_;
  double s00 = 0, s01 = 0, s10 = 0, s11 = 0;
  int n_contacts = 0, n_sliding = 0;
  const double* sx = sx_.data();
  const double* sy = sy_.data();
  const double* vx = vx_.data();
  const double* vy = vy_.data();
  const double* w = w_.data();
  const double* rad = rad_.data();
  double* fx = fx_.data();
  double* fy = fy_.data();
  double* tq = tq_.data();
  for (Pair& p : pairs_) {
    const int i = p.i, j = p.j;
    const double dx = sx[j] - sx[i] + p.kx;
    const double dy = sy[j] - sy[i] + p.ky;
    const Vec2 b(h00 * dx + h01 * dy, h10 * dx + h11 * dy);
    const double ri = rad[i], rj = rad[j];
    const double rc = ri + rj;
    if (b.squaredNorm() >= rc * rc) {
      p.delta = 0.0;  // open: the history is deleted
      continue;
    }
    const ContactGeometry g = ComputeGeometry(b, ri, rj);
    const double fn = NormalForce(g.overlap, kn);
    // Relative velocity of j's image with respect to i: fluctuations + affine part L·r_ij.
    const Vec2 u(vx[j] - vx[i] + l00 * b.x() + l01 * b.y(), vy[j] - vy[i] + l10 * b.x() + l11 * b.y());
    const double ddelta = TangentialIncrement(u * dt, g.t, ri, rj, w[i] * dt, w[j] * dt);
    const TangentialResult tr = CoulombReturn(p.delta + ddelta, fn, kt, mu);
    p.delta = tr.delta;
    n_sliding += tr.sliding;
    ++n_contacts;
    const PairForce el = ContactForce(g, fn, tr.ft, ri, rj);
    s00 += el.force_on_j.x() * b.x();
    s01 += el.force_on_j.x() * b.y();
    s10 += el.force_on_j.y() * b.x();
    s11 += el.force_on_j.y() * b.y();
    const Vec2 f = el.force_on_j - (p.gamma * u.dot(g.n)) * g.n;  // + normal damping
    fx[j] += f.x();
    fy[j] += f.y();
    fx[i] -= f.x();
    fy[i] -= f.y();
    tq[i] += el.moment_i;
    tq[j] += el.moment_j;
  }
  const double inv_area = 1.0 / h_.determinant();
  sigma_ << s00 * inv_area, s01 * inv_area, s10 * inv_area, s11 * inv_area;
  n_contacts_ = n_contacts;
  n_sliding_ = n_sliding;
}

void DemEngine::Kick(double half_dt) {
  // First half of the step: v ← c·v + ½dt·F/m; drag exact (c = exp(−γ·½dt)).
  const double c = std::exp(-drag_rate_ * half_dt);
  for (int i = 0; i < n_; ++i) {
    vx_[i] = vx_[i] * c + half_dt * fx_[i] * inv_m_[i];
    vy_[i] = vy_[i] * c + half_dt * fy_[i] * inv_m_[i];
    w_[i] = w_[i] * c + half_dt * tq_[i] * inv_i_[i];
  }
}

void DemEngine::Step() {
  const double half = 0.5 * dt_;
  Kick(half);
  cell_dyn_.Kick(control_, sigma_, half, rate_);
  CellDynamics::ApplyStrainRates(control_, rate_);

  // Drift: s ← s + dt·h_mid⁻¹·v (ṡ = h⁻¹v), h ← (I + dt·L)·h.
  const Mat2 h_new = CellDynamics::Advance(h_, rate_, dt_);
  const Mat2 hm_inv = (0.5 * (h_ + h_new)).inverse();
  h_ = h_new;
  const double a00 = dt_ * hm_inv(0, 0), a01 = dt_ * hm_inv(0, 1), a10 = dt_ * hm_inv(1, 0),
               a11 = dt_ * hm_inv(1, 1);
  const double h00 = h_(0, 0), h01 = h_(0, 1), h10 = h_(1, 0), h11 = h_(1, 1);
  double max_disp2 = max_disp2_;
  for (int i = 0; i < n_; ++i) {
    AddCompensated(sx_[i], lx_[i], a00 * vx_[i] + a01 * vy_[i]);
    AddCompensated(sy_[i], ly_[i], a10 * vx_[i] + a11 * vy_[i]);
    theta_[i] += dt_ * w_[i];
    const double ddx = sx_[i] - sx0_[i], ddy = sy_[i] - sy0_[i];
    const double rx = h00 * ddx + h01 * ddy, ry = h10 * ddx + h11 * ddy;
    max_disp2 = std::max(max_disp2, rx * rx + ry * ry);
  }
  max_disp2_ = max_disp2;
  // Verlet criterion of src/model/neighbors.h: every branch vector changed by less than the skin.
  const double strain = (h_ * h_build_inv_ - Mat2::Identity()).norm();
  if (2.0 * std::sqrt(max_disp2_) + strain * (2.0 * max_radius_ + options_.skin) >= options_.skin)
    Rebuild();

  ComputeForces();
  // Second half: v ← c·(v + ½dt·F/m).
  const double c = std::exp(-drag_rate_ * half);
  for (int i = 0; i < n_; ++i) {
    vx_[i] = (vx_[i] + half * fx_[i] * inv_m_[i]) * c;
    vy_[i] = (vy_[i] + half * fy_[i] * inv_m_[i]) * c;
    w_[i] = (w_[i] + half * tq_[i] * inv_i_[i]) * c;
  }
  cell_dyn_.Kick(control_, sigma_, half, rate_);
  CellDynamics::ApplyStrainRates(control_, rate_);
  time_ += dt_;
  ++step_;
}

void DemEngine::Run(std::int64_t steps) {
  for (std::int64_t k = 0; k < steps; ++k) Step();
}

State DemEngine::ExportState() const {
  State st;
  st.params = params_;
  st.cell = Cell(h_);
  st.reference_cell = reference_cell_;
  st.provenance = provenance_;
  st.extra = other_extra_;
  st.Resize(n_);
  for (int i = 0; i < n_; ++i) {
    st.radius[i] = rad_[i];
    st.s[i] = Vec2(sx_[i], sy_[i]);
    st.theta[i] = theta_[i];
    st.v[i] = Vec2(vx_[i], vy_[i]);
    st.omega[i] = w_[i];
  }
  // Contacts: the pairs in contact, with fn from the geometry and ft = −K_T δ as stored (δ is
  // already on the Coulomb cone; it is not returned again, to keep the bits of δ).
  const double h00 = h_(0, 0), h01 = h_(0, 1), h10 = h_(1, 0), h11 = h_(1, 1);
  st.contacts.reserve(n_contacts_);
  for (const Pair& p : pairs_) {
    const double dx = sx_[p.j] - sx_[p.i] + p.kx, dy = sy_[p.j] - sy_[p.i] + p.ky;
    const Vec2 b(h00 * dx + h01 * dy, h10 * dx + h11 * dy);
    const ContactGeometry g = ComputeGeometry(b, rad_[p.i], rad_[p.j]);
    if (g.overlap <= 0) continue;
    Contact c;
    c.i = p.i;
    c.j = p.j;
    c.k = Int2(static_cast<int>(p.kx), static_cast<int>(p.ky));
    c.delta = p.delta;
    c.fn = NormalForce(g.overlap, params_.kn);
    c.ft = -params_.kt * p.delta;
    c.sliding = AtCoulombLimit(c.ft, c.fn, params_.mu);
    st.contacts.push_back(c);
  }
  // Positions wrapped into [0,1)² (a no-op right after a rebuild), image shifts adjusted.
  WrapPositions(st);
  st.cell_rate = rate_;
  st.control = control_;
  st.time = time_;
  st.step = step_;
  std::vector<double> f(3 * n_);
  std::copy(fx_.begin(), fx_.end(), f.begin());
  std::copy(fy_.begin(), fy_.end(), f.begin() + n_);
  std::copy(tq_.begin(), tq_.end(), f.begin() + 2 * n_);
  st.extra[kForceKey] = std::move(f);
  st.extra[kStressKey] = {sigma_(0, 0), sigma_(0, 1), sigma_(1, 0), sigma_(1, 1)};
  st.extra[kCountKey] = {static_cast<double>(n_contacts_), static_cast<double>(n_sliding_)};
  std::vector<double> low(2 * n_);
  std::copy(lx_.begin(), lx_.end(), low.begin());
  std::copy(ly_.begin(), ly_.end(), low.begin() + n_);
  st.extra[kLowKey] = std::move(low);
  return st;
}

Residuals DemEngine::StaticResiduals() {
  std::fill(ex_.begin(), ex_.end(), 0.0);
  std::fill(ey_.begin(), ey_.end(), 0.0);
  std::fill(et_.begin(), et_.end(), 0.0);
  std::fill(count_.begin(), count_.end(), 0);
  const double h00 = h_(0, 0), h01 = h_(0, 1), h10 = h_(1, 0), h11 = h_(1, 1);
  // Elastic loads and force-carrying contact counts.
  for (const Pair& p : pairs_) {
    const double dx = sx_[p.j] - sx_[p.i] + p.kx, dy = sy_[p.j] - sy_[p.i] + p.ky;
    const Vec2 b(h00 * dx + h01 * dy, h10 * dx + h11 * dy);
    const double rc = rad_[p.i] + rad_[p.j];
    if (b.squaredNorm() >= rc * rc) continue;
    const ContactGeometry g = ComputeGeometry(b, rad_[p.i], rad_[p.j]);
    const PairForce f = ContactForce(g, NormalForce(g.overlap, params_.kn), -params_.kt * p.delta,
                                     rad_[p.i], rad_[p.j]);
    ex_[p.j] += f.force_on_j.x();
    ey_[p.j] += f.force_on_j.y();
    ex_[p.i] -= f.force_on_j.x();
    ey_[p.i] -= f.force_on_j.y();
    et_[p.i] += f.moment_i;
    et_[p.j] += f.moment_j;
    ++count_[p.i];
    ++count_[p.j];
  }
  // Rattlers (FindRattlers' rule): peel disks with too few force-carrying contacts.
  const int min_contacts = params_.mu > 0 ? 2 : 3;
  std::fill(rattler_.begin(), rattler_.end(), 0);
  bool changed = true;
  while (changed) {
    changed = false;
    for (int i = 0; i < n_; ++i)
      if (!rattler_[i] && count_[i] < min_contacts) rattler_[i] = 1, changed = true;
    if (!changed) break;
    std::fill(count_.begin(), count_.end(), 0);
    for (const Pair& p : pairs_) {
      if (rattler_[p.i] || rattler_[p.j]) continue;
      const double dx = sx_[p.j] - sx_[p.i] + p.kx, dy = sy_[p.j] - sy_[p.i] + p.ky;
      const double bx = h00 * dx + h01 * dy, by = h10 * dx + h11 * dy;
      const double rc = rad_[p.i] + rad_[p.j];
      if (bx * bx + by * by >= rc * rc) continue;
      ++count_[p.i];
      ++count_[p.j];
    }
  }
  Residuals r;
  const double p = params_.pressure;
  for (int i = 0; i < n_; ++i) {
    if (rattler_[i]) continue;
    const double f = std::sqrt(ex_[i] * ex_[i] + ey_[i] * ey_[i]) / p;
    if (f > r.max_force) r.max_force = f, r.worst_disk = i;
    r.max_moment = std::max(r.max_moment, std::abs(et_[i]) / p);
  }
  const Vec3 sigma = ToVec3(sigma_);
  for (int a = 0; a < 3; ++a)
    if (control_.IsStressControlled(a))
      r.max_stress_error = std::max(r.max_stress_error, std::abs(sigma[a] - control_.value[a]) / p);
  return r;
}

DemObservation DemEngine::Observe() const {
  DemObservation o;
  o.step = step_;
  o.time = time_;
  o.stress = ToVec3(sigma_);
  const Mat2 f = h_ * h_ref_inv_ - Mat2::Identity();
  o.strain = -ToVec3(0.5 * (f + f.transpose()));
  o.n_contacts = n_contacts_;
  o.n_sliding = n_sliding_;
  o.kinetic_energy = KineticEnergy();
  return o;
}

double DemEngine::KineticEnergy() const {
  double e = 0;
  for (int i = 0; i < n_; ++i)
    e += 0.5 * m_[i] * (vx_[i] * vx_[i] + vy_[i] * vy_[i]) + 0.5 * w_[i] * w_[i] / inv_i_[i];
  return e;
}

double DemEngine::ElasticEnergy() const {
  double e = 0;
  for (const Pair& p : pairs_) {
    const double dx = sx_[p.j] - sx_[p.i] + p.kx, dy = sy_[p.j] - sy_[p.i] + p.ky;
    const Vec2 b = h_ * Vec2(dx, dy);
    const double overlap = rad_[p.i] + rad_[p.j] - b.norm();
    if (overlap <= 0) continue;
    e += 0.5 * params_.kn * overlap * overlap + 0.5 * params_.kt * p.delta * p.delta;
  }
  return e;
}

Vec2 DemEngine::Momentum() const {
  Vec2 p = Vec2::Zero();
  for (int i = 0; i < n_; ++i) p += m_[i] * Vec2(vx_[i], vy_[i]);
  return p;
}

}  // namespace granprobe
