#include "src/analysis/flow_rule.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "src/model/error.h"

namespace granprobe {

namespace {
constexpr double kDeg = 180.0 / std::numbers::pi;
}

double WrapDegrees(double a) {
  double w = std::fmod(a, 360.0);
  if (w < 0) w += 360.0;
  return w >= 360.0 ? 0.0 : w;
}

double DegreesDifference(double a, double b) {
  double d = WrapDegrees(a - b);
  return d > 180.0 ? d - 360.0 : d;
}

double AxisDeviation(const Eigen::Vector2d& v, double axis_deg) {
  double d = std::fmod(std::atan2(v.y(), v.x()) * kDeg - axis_deg, 180.0);
  if (d <= -90.0) d += 180.0;
  if (d > 90.0) d -= 180.0;
  return d;
}

FlowRuleEstimate EstimateFlowRule(const std::vector<Eigen::Vector2d>& plastic,
                                  double min_fraction) {
  double longest = 0;
  for (const auto& v : plastic) longest = std::max(longest, v.norm());
  Require(longest > 0, "flow rule: no non-zero plastic strain increment");
  std::vector<Eigen::Vector2d> used;
  for (const auto& v : plastic)
    if (v.norm() >= min_fraction * longest) used.push_back(v);
  Require(used.size() >= 2, "flow rule: fewer than 2 plastic strain increments above " +
                                std::to_string(min_fraction) + " of the largest");
  Eigen::Matrix2d m = Eigen::Matrix2d::Zero();
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (const auto& v : used) {
    m += v * v.transpose();
    sum += v;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(m);
  Eigen::Vector2d axis = eig.eigenvectors().col(1);  // largest eigenvalue
  if (axis.dot(sum) < 0) axis = -axis;
  FlowRuleEstimate e;
  e.alpha_pfd = WrapDegrees(std::atan2(axis.y(), axis.x()) * kDeg);
  e.collinearity =
      eig.eigenvalues()(1) > 0 ? 1.0 - eig.eigenvalues()(0) / eig.eigenvalues()(1) : 0.0;
  double w = 0, s2 = 0;
  for (const auto& v : used) {
    const double d = AxisDeviation(v, e.alpha_pfd);
    s2 += v.squaredNorm() * d * d;
    w += v.squaredNorm();
    e.max_deviation = std::max(e.max_deviation, std::abs(d));
  }
  e.spread = std::sqrt(s2 / w);
  e.n_records = static_cast<int>(used.size());
  return e;
}

}  // namespace granprobe
