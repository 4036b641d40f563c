#include "src/analysis/yield_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "src/analysis/flow_rule.h"
#include "src/model/error.h"

namespace granprobe {

namespace {

constexpr double kRad = std::numbers::pi / 180.0;

struct Sums {
  std::vector<double> yc, cc;
  double yy = 0;
};

Sums Accumulate(const std::vector<YieldSample>& s, int groups, double alpha0) {
  Sums t{std::vector<double>(groups, 0.0), std::vector<double>(groups, 0.0), 0.0};
  for (const auto& x : s) {
    const double c = std::max(0.0, std::cos((x.alpha - alpha0) * kRad));
    t.yc[x.group] += x.magnitude * c;
    t.cc[x.group] += c * c;
    t.yy += x.magnitude * x.magnitude;
  }
  return t;
}

// Residual S(α0) with the optimal A_k (A_k ≥ 0: a negative amplitude would mean plastic
// strain opposite to the loading, which the model does not describe). Summed as Σ (y − A c)²
// rather than Σy² − Σ(yc)²/Σc², whose cancellation would limit α_NYC to ~10⁻⁶°.
double Residual(const std::vector<YieldSample>& s, int groups, double alpha0) {
  const Sums t = Accumulate(s, groups, alpha0);
  double r = 0;
  for (const auto& x : s) {
    const double c = std::max(0.0, std::cos((x.alpha - alpha0) * kRad));
    const double a = t.cc[x.group] > 0 ? std::max(0.0, t.yc[x.group] / t.cc[x.group]) : 0.0;
    r += (x.magnitude - a * c) * (x.magnitude - a * c);
  }
  return r;
}

}  // namespace

YieldFit FitYieldNormal(const std::vector<YieldSample>& samples) {
  int groups = 0;
  for (const auto& x : samples) {
    Require(x.group >= 0, "yield fit: negative amplitude group");
    Require(std::isfinite(x.alpha) && std::isfinite(x.magnitude), "yield fit: non-finite sample");
    groups = std::max(groups, x.group + 1);
  }
  Require(groups > 0, "yield fit: no records");
  for (int g = 0; g < groups; ++g) {
    std::set<long> angles;
    for (const auto& x : samples)
      if (x.group == g) angles.insert(std::lround(WrapDegrees(x.alpha) * 1e6));
    Require(
        angles.size() >= 3,
        "yield fit: amplitude group " + std::to_string(g) + " has " +
            std::to_string(angles.size()) +
            " distinct directions; the fit of A*max(0, cos(alpha - alpha_NYC)) needs at least 3");
  }
  // Scan, then golden section on the best bracket.
  const double step = 0.25;
  double best = 0, best_s = Residual(samples, groups, 0.0);
  for (int i = 1; i < static_cast<int>(360.0 / step); ++i) {
    const double s = Residual(samples, groups, i * step);
    if (s < best_s) best_s = s, best = i * step;
  }
  double a = best - step, b = best + step;
  const double phi = (std::sqrt(5.0) - 1.0) / 2.0;
  double x1 = b - phi * (b - a), x2 = a + phi * (b - a);
  double f1 = Residual(samples, groups, x1), f2 = Residual(samples, groups, x2);
  for (int it = 0; it < 80 && b - a > 1e-10; ++it) {
    if (f1 < f2) {
      b = x2, x2 = x1, f2 = f1;
      x1 = b - phi * (b - a), f1 = Residual(samples, groups, x1);
    } else {
      a = x1, x1 = x2, f1 = f2;
      x2 = a + phi * (b - a), f2 = Residual(samples, groups, x2);
    }
  }
  YieldFit fit;
  const double alpha0 = 0.5 * (a + b);
  const double s_min = Residual(samples, groups, alpha0);
  fit.alpha_nyc = WrapDegrees(alpha0);
  const Sums t = Accumulate(samples, groups, alpha0);
  fit.amplitude.resize(groups);
  for (int g = 0; g < groups; ++g)
    fit.amplitude[g] = t.cc[g] > 0 ? std::max(0.0, t.yc[g] / t.cc[g]) : 0.0;
  const int n = static_cast<int>(samples.size());
  fit.n_records = n;
  fit.rms_residual = std::sqrt(s_min / n);
  fit.relative_residual = t.yy > 0 ? std::sqrt(s_min / t.yy) : 0.0;
  // σ_α² = 2σ²/S'' (Gauss–Newton), σ² = S/(n − parameters), S'' by central differences (degrees).
  const double h = 0.05;
  const double curvature =
      (Residual(samples, groups, alpha0 + h) - 2 * s_min + Residual(samples, groups, alpha0 - h)) /
      (h * h);
  const int dof = n - groups - 1;
  if (dof > 0 && curvature > 0) fit.alpha_uncertainty = std::sqrt(2.0 * (s_min / dof) / curvature);
  return fit;
}

}  // namespace granprobe
