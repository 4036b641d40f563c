#include "src/analysis/superposition.h"

#include <algorithm>
#include <cmath>

#include "src/analysis/flow_rule.h"
#include "src/model/error.h"

namespace granprobe {

CouplingEstimate EstimateCoupling(const std::vector<Eigen::Vector2d>& inplane_plastic,
                                  double alpha_pfd) {
  CouplingEstimate c;
  double longest = 0;
  for (const auto& v : inplane_plastic) longest = std::max(longest, v.norm());
  if (longest == 0) return c;
  double w = 0, m = 0, m2 = 0;
  for (const auto& v : inplane_plastic) {
    if (v.norm() < 0.05 * longest) continue;
    const double d = AxisDeviation(v, alpha_pfd);
    w += v.squaredNorm();
    m += v.squaredNorm() * d;
    m2 += v.squaredNorm() * d * d;
    c.max_deviation = std::max(c.max_deviation, std::abs(d));
    ++c.n_records;
  }
  c.mean_deviation = m / w;
  c.rms_deviation = std::sqrt(m2 / w);
  return c;
}

double InterpolateThroughOrigin(const std::vector<double>& x, const std::vector<double>& y,
                                double at) {
  Require(!x.empty() && x.size() == y.size(), "interpolation: empty or mismatched table");
  if (at <= x.front()) return x.front() > 0 ? y.front() * at / x.front() : y.front();
  const size_t n = x.size();
  if (n == 1) return y.front() * at / x.front();
  size_t i = std::upper_bound(x.begin(), x.end(), at) - x.begin();
  i = std::min(std::max<size_t>(i, 1), n - 1);
  const double t = (at - x[i - 1]) / (x[i] - x[i - 1]);
  return y[i - 1] + t * (y[i] - y[i - 1]);
}

double InterpolateClamped(const std::vector<double>& x, const std::vector<double>& y, double at) {
  Require(!x.empty() && x.size() == y.size(), "interpolation: empty or mismatched table");
  if (at <= x.front()) return y.front();
  if (at >= x.back()) return y.back();
  const size_t i = std::upper_bound(x.begin(), x.end(), at) - x.begin();
  const double t = (at - x[i - 1]) / (x[i] - x[i - 1]);
  return y[i - 1] + t * (y[i] - y[i - 1]);
}

SuperpositionStats CompareSuperposition(const std::vector<SuperpositionTerms>& predicted,
                                        const std::vector<double>& measured,
                                        const std::vector<double>& measured_plastic) {
  Require(predicted.size() == measured.size() && measured.size() == measured_plastic.size(),
          "superposition: sizes differ");
  SuperpositionStats s;
  s.n_records = static_cast<int>(measured.size());
  if (s.n_records == 0) return s;
  double e2 = 0, m2 = 0, pe2 = 0, pm2 = 0;
  for (size_t i = 0; i < measured.size(); ++i) {
    const double e = predicted[i].Predicted() - measured[i];
    e2 += e * e;
    m2 += measured[i] * measured[i];
    s.max_abs_error = std::max(s.max_abs_error, std::abs(e));
    const double pe = predicted[i].inplane + predicted[i].shear - measured_plastic[i];
    pe2 += pe * pe;
    pm2 += measured_plastic[i] * measured_plastic[i];
  }
  s.rms_error = std::sqrt(e2 / s.n_records);
  s.relative_error = m2 > 0 ? std::sqrt(e2 / m2) : 0;
  s.plastic_relative_error = pm2 > 0 ? std::sqrt(pe2 / pm2) : 0;
  return s;
}

}  // namespace granprobe
