#include "src/protocols/dem_probe.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <utility>

#include "solvers/dem/dem_engine.h"
#include "solvers/dem/dem_solver.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"

namespace granprobe {

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Vec2 Rot90(const Vec2& n) { return Vec2(-n[1], n[0]); }

}  // namespace

void DemProbeOptions::Validate() const {
  Require(std::isfinite(tol) && tol > 0, "DemProbeOptions::tol = " + FormatNumber(tol) + ": must be > 0");
  Require(ramp_steps >= 0, "DemProbeOptions::ramp_steps = " + std::to_string(ramp_steps) + ": must be >= 0");
  Require(check_every > 0, "DemProbeOptions::check_every = " + std::to_string(check_every) + ": must be > 0");
  Require(max_steps > 0, "DemProbeOptions::max_steps = " + std::to_string(max_steps) + ": must be > 0");
  dem.Validate();
}

KinematicSlipResult KinematicSlips(const State& from, const State& to) {
  Require(from.NumDisks() == to.NumDisks(), "KinematicSlips: the two states have different numbers of disks");
  const int n = from.NumDisks();
  // Reduced displacements, unwrapped to the nearest image (displacements ≪ cell size).
  std::vector<Vec2> ds(n);
  for (int i = 0; i < n; ++i) {
    Vec2 d = to.s[i] - from.s[i];
    d[0] -= std::round(d[0]);
    d[1] -= std::round(d[1]);
    ds[i] = d;
  }
  // Contacts of `to` by unordered pair.
  std::multimap<std::pair<int, int>, int> by_pair;
  for (int c = 0; c < static_cast<int>(to.contacts.size()); ++c) {
    const Contact& k = to.contacts[c];
    by_pair.emplace(std::minmax(k.i, k.j), c);
  }
  std::vector<char> matched(to.contacts.size(), 0);
  const Mat2& h0 = from.cell.h();
  const Mat2& h1 = to.cell.h();
  KinematicSlipResult out;
  for (const Contact& c : from.contacts) {
    const Vec2 rel = from.s[c.j] - from.s[c.i] + c.k.cast<double>();
    const Vec2 b0 = h0 * rel;
    const Vec2 b1 = h1 * (rel + ds[c.j] - ds[c.i]);  // the same branch at the end
    int found = -1;
    double delta1 = 0;
    const auto [lo, hi] = by_pair.equal_range(std::minmax(c.i, c.j));
    for (auto it = lo; it != hi; ++it) {
      const Contact& k = to.contacts[it->second];
      Vec2 b = to.Branch(k);
      if (k.i != c.i) b = -b;  // reversed: δ is unchanged (n and t flip together)
      if ((b - b1).norm() < 0.25 * (from.radius[c.i] + from.radius[c.j])) {
        found = it->second;
        delta1 = k.delta;
        break;
      }
    }
    if (found < 0) {
      ++out.n_opened;
      continue;
    }
    matched[found] = 1;
    const Vec2 n_mid = (b0 + b1).normalized();
    const Vec2 t_mid = Rot90(n_mid);
    const double dtheta_i = to.theta[c.i] - from.theta[c.i];
    const double dtheta_j = to.theta[c.j] - from.theta[c.j];
    const double du_t = (b1 - b0).dot(t_mid) - (from.radius[c.i] * dtheta_i + from.radius[c.j] * dtheta_j);
    ContactSlip s;
    s.i = c.i;
    s.j = c.j;
    s.k = c.k;
    s.normal = b1.normalized();
    s.slip = du_t - (delta1 - c.delta);
    out.slips.push_back(s);
  }
  for (char m : matched)
    if (!m) ++out.n_created;
  return out;
}

PathResult FollowStressPathDem(const State& state, const Vec3& dsig_direction, double base,
                               const std::vector<double>& amplitudes, const DemProbeOptions& options) {
  options.Validate();
  RequireReachableDemTolerance(state, options.tol);
  Require(dsig_direction.allFinite() && dsig_direction.norm() > 0,
          "FollowStressPathDem: the direction must be finite and non-zero");
  Require(std::isfinite(base) && base > 0, "FollowStressPathDem: base = " + FormatNumber(base) + ": must be > 0");
  for (size_t a = 0; a < amplitudes.size(); ++a)
    Require(std::isfinite(amplitudes[a]) && amplitudes[a] > 0 && (a == 0 || amplitudes[a] > amplitudes[a - 1]),
            "FollowStressPathDem: amplitudes must be positive and increasing");
  const auto t_all = std::chrono::steady_clock::now();
  const Vec3 unit = dsig_direction.normalized();

  // σ₀: the static state, at rest, all three components stress-controlled at its own stress.
  State s0 = state;
  for (auto& v : s0.v) v = Vec2::Zero();
  for (auto& w : s0.omega) w = 0.0;
  s0.cell_rate = Mat2::Zero();
  s0.EraseExtra("dem.");
  EvaluateContacts(s0);
  const Vec3 sigma0 = StressVec3(s0);
  auto control_at = [&](double t) {
    const Vec3 target = sigma0 + t * base * unit;
    return s0.control.WithStress({target[0], target[1], target[2]});
  };
  s0.control = control_at(0.0);

  DemEngine engine(s0, options.dem);
  PathResult result;
  result.summary.status = StepSummary::Status::kConverged;
  double t_prev = 0;
  for (double amp : amplitudes) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::int64_t start = engine.step();
    const std::int64_t ramp = static_cast<std::int64_t>(std::llround(options.ramp_steps * (amp - t_prev)));
    for (std::int64_t s = 1; s <= ramp; ++s) {
      engine.SetControl(control_at(t_prev + (amp - t_prev) * static_cast<double>(s) / static_cast<double>(ramp)));
      engine.Step();
    }
    engine.SetControl(control_at(amp));
    StepSummary sum;
    bool done = false;
    double last = -1;
    while (true) {
      const Residuals r = engine.StaticResiduals();
      last = r.Max();
      sum.residual_history.push_back(last);
      if (r.Below(options.tol)) {
        State st = engine.ExportState();
        const Residuals confirmed = ComputeResiduals(st, FindRattlers(st));
        if (confirmed.Below(options.tol)) {
          done = true;
          PathRecord rec;
          rec.amplitude = amp;
          rec.dsig = amp * base * unit;
          rec.deps = StrainVec3(st.cell, s0.cell);
          KinematicSlipResult ks = KinematicSlips(s0, st);
          rec.slips = std::move(ks.slips);
          sum.residuals = confirmed;
          sum.n_sliding = 0;
          for (const Contact& c : st.contacts) sum.n_sliding += c.sliding ? 1 : 0;
          sum.n_opened = ks.n_opened;
          sum.n_created = ks.n_created;
          if (options.keep_states) rec.state = std::move(st);
          rec.summary = sum;
          result.records.push_back(std::move(rec));
          break;
        }
      }
      if (engine.step() - start >= options.max_steps) break;
      if (!engine.Observe().stress.allFinite()) break;
      engine.Run(options.check_every);
    }
    const std::int64_t steps = engine.step() - start;
    result.summary.iterations += static_cast<int>(std::min<std::int64_t>(steps, 2'000'000'000));
    if (done) {
      PathRecord& rec = result.records.back();
      rec.summary.status = StepSummary::Status::kConverged;
      rec.summary.iterations = static_cast<int>(std::min<std::int64_t>(steps, 2'000'000'000));
      rec.summary.seconds = Seconds(t0);
      rec.summary.message = "equilibrium to " + FormatNumber(options.tol) + " after " + std::to_string(steps) +
                            " steps";
      t_prev = amp;
      continue;
    }
    const bool finite = engine.Observe().stress.allFinite();
    result.summary.status = finite ? StepSummary::Status::kNoConvergence : StepSummary::Status::kFailure;
    char buf[160];
    std::snprintf(buf, sizeof buf, "amplitude %g: step budget of %lld exhausted, residual %.3g (tol %.3g)", amp,
                  static_cast<long long>(options.max_steps), last, options.tol);
    result.summary.message = finite ? std::string(buf) : "amplitude " + FormatNumber(amp) + ": non-finite stress";
    result.summary.residual_history = std::move(sum.residual_history);  // every check_every steps
    break;
  }
  if (result.summary.ok()) {
    result.summary.message = "all " + std::to_string(amplitudes.size()) + " amplitudes in equilibrium";
    if (!result.records.empty()) result.summary.residuals = result.records.back().summary.residuals;
  }
  result.summary.seconds = Seconds(t_all);
  return result;
}

}  // namespace granprobe
