// Public estimators (include/granprobe/analysis.h) over src/analysis.
#include <granprobe/analysis.h>

#include <algorithm>
#include <cmath>

#include "src/analysis/flow_rule.h"
#include "src/analysis/plastic_modulus.h"
#include "src/analysis/yield_fit.h"
#include "src/model/error.h"

namespace granprobe::api {

namespace {

bool InPlaneConverged(const ProbeRecord& r) { return r.status == "converged" && std::isfinite(r.alpha); }

}  // namespace

FlowRule EstimateFlowRule(const std::vector<std::array<double, 2>>& plastic, double min_fraction) {
  std::vector<Eigen::Vector2d> v;
  for (const auto& p : plastic) {
    Require(std::isfinite(p[0]) && std::isfinite(p[1]), "plastic: increments must be finite");
    v.emplace_back(p[0], p[1]);
  }
  const FlowRuleEstimate e = granprobe::EstimateFlowRule(v, min_fraction);
  return FlowRule{e.alpha_pfd, e.spread, e.max_deviation, e.collinearity, e.n_records};
}

FlowRule EstimateFlowRule(const std::vector<ProbeRecord>& records, double min_fraction) {
  std::vector<std::array<double, 2>> plastic;
  for (const auto& r : records)
    if (InPlaneConverged(r)) plastic.push_back({r.deps_p[0], r.deps_p[1]});
  return EstimateFlowRule(plastic, min_fraction);
}

YieldFit FitYieldNormal(const std::vector<double>& alpha, const std::vector<double>& magnitude,
                        const std::vector<int>& group) {
  Require(alpha.size() == magnitude.size() && alpha.size() == group.size(),
          "alpha, magnitude, group: sizes differ");
  std::vector<YieldSample> samples;
  for (std::size_t i = 0; i < alpha.size(); ++i) {
    Require(std::isfinite(alpha[i]) && std::isfinite(magnitude[i]), "alpha, magnitude: must be finite");
    samples.push_back(YieldSample{alpha[i], magnitude[i], group[i]});
  }
  const granprobe::YieldFit f = granprobe::FitYieldNormal(samples);
  return YieldFit{f.alpha_nyc, f.alpha_uncertainty, f.amplitude, f.rms_residual, f.relative_residual, f.n_records};
}

YieldFit FitYieldNormal(const std::vector<ProbeRecord>& records) {
  std::vector<double> ks;
  for (const auto& r : records)
    if (InPlaneConverged(r) && std::find(ks.begin(), ks.end(), r.k) == ks.end()) ks.push_back(r.k);
  std::sort(ks.begin(), ks.end());
  std::vector<double> alpha, magnitude;
  std::vector<int> group;
  for (const auto& r : records) {
    if (!InPlaneConverged(r)) continue;
    alpha.push_back(r.alpha);
    magnitude.push_back(std::sqrt(r.deps_p[0] * r.deps_p[0] + r.deps_p[1] * r.deps_p[1] + r.deps_p[2] * r.deps_p[2]));
    group.push_back(static_cast<int>(std::find(ks.begin(), ks.end(), r.k) - ks.begin()));
  }
  return FitYieldNormal(alpha, magnitude, group);
}

OriginFit FitThroughOrigin(const std::vector<double>& x, const std::vector<double>& y, double kappa) {
  const granprobe::OriginFit f = granprobe::FitThroughOrigin(x, y, kappa);
  return OriginFit{f.modulus, f.slope, f.modulus_uncertainty, f.rms_residual, f.relative_residual, f.n_records,
                   f.n_loading};
}

}  // namespace granprobe::api
