// The flow rule of DESIGN.md §7 (docs/analysis.md): the common direction α_PFD of a set of
// in-plane plastic strain increments (δε1ᴾ, δε2ᴾ), taken as the principal axis of their second
// moment Σ v·vᵀ (so that large, well-resolved increments weigh most), oriented along their
// resultant, with the spread of the individual directions about it.
#pragma once
#include <Eigen/Core>
#include <vector>

namespace granprobe {

struct FlowRuleEstimate {
  double alpha_pfd = 0;      // degrees in [0, 360): the axis, oriented along Σ v
  double spread = 0;         // degrees: RMS of the axis deviations, weighted by |v|²
  double max_deviation = 0;  // degrees: largest |axis deviation| among the records used
  double collinearity = 0;   // 1 − λ2/λ1 of Σ v·vᵀ (1: all increments on one line)
  int n_records = 0;         // increments used (|v| ≥ min_fraction·max|v|)
};

// `plastic`: in-plane plastic strain increments (any common unit). Increments shorter than
// min_fraction × the longest are left out (their direction is noise). Throws InputError when
// fewer than 2 increments remain or all are zero.
FlowRuleEstimate EstimateFlowRule(const std::vector<Eigen::Vector2d>& plastic,
                                  double min_fraction = 0.05);

// Signed deviation of the direction of v from the axis at angle `axis_deg`, as an axis (mod
// 180°), in degrees in (−90, 90].
double AxisDeviation(const Eigen::Vector2d& v, double axis_deg);

// Angle helpers (degrees): a wrapped into [0, 360), and a − b wrapped into (−180, 180].
double WrapDegrees(double a);
double DegreesDifference(double a, double b);

}  // namespace granprobe
