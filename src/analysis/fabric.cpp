#include "src/analysis/fabric.h"

#include <cmath>
#include <numbers>

#include "src/analysis/flow_rule.h"
#include "src/model/error.h"
#include "src/model/observables.h"

namespace granprobe {

AngularDistribution OrientationDistribution(const std::vector<double>& angles,
                                            const std::vector<double>& weights, double n_disks,
                                            int bins) {
  Require(bins >= 2, "fabric: bins must be >= 2");
  Require(n_disks > 0, "fabric: the number of disks must be > 0");
  Require(weights.empty() || weights.size() == angles.size(),
          "fabric: weights and angles differ in size");
  AngularDistribution d;
  const double width = 180.0 / bins;
  d.center.resize(bins);
  d.value.assign(bins, 0.0);
  for (int b = 0; b < bins; ++b) d.center[b] = (b + 0.5) * width;
  double c2 = 0, s2 = 0;
  for (std::size_t i = 0; i < angles.size(); ++i) {
    const double a = std::fmod(WrapDegrees(angles[i]), 180.0);
    const int b = std::min(bins - 1, static_cast<int>(a / width));
    const double w = weights.empty() ? 1.0 : weights[i];
    d.value[b] += w;
    c2 += w * std::cos(2 * a * std::numbers::pi / 180);
    s2 += w * std::sin(2 * a * std::numbers::pi / 180);
  }
  double total = 0;
  for (double& v : d.value) {
    total += v;
    v = 2.0 * v / n_disks * bins;
  }
  d.average = 2.0 * total / n_disks;
  if (total > 0) {
    d.a2 = 2.0 * std::hypot(c2, s2) / total;
    d.theta2 = std::fmod(WrapDegrees(0.5 * std::atan2(s2, c2) * 180 / std::numbers::pi), 180.0);
  }
  return d;
}

ContactFabric ComputeContactFabric(const State& state, int bins) {
  const std::vector<bool> rattler = FindRattlers(state);
  std::vector<double> angles;
  for (const Contact& c : state.contacts) {
    if (c.fn <= 0 || rattler[c.i] || rattler[c.j]) continue;
    const Vec2 r = state.Branch(c);
    angles.push_back(std::atan2(r.y(), r.x()) * 180 / std::numbers::pi);
  }
  ContactFabric f;
  for (bool r : rattler) f.n_disks += !r;
  f.n_contacts = static_cast<int>(angles.size());
  Require(f.n_disks > 0, "fabric: the state has no non-rattler disk");
  f.fabric = OrientationDistribution(angles, {}, f.n_disks, bins);
  return f;
}

}  // namespace granprobe
