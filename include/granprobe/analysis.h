// Estimators of the incremental response (docs/api.md, docs/analysis.md): flow-rule direction,
// yield-criterion normal and plastic moduli, from probe records or plain arrays.
#pragma once
#include <array>
#include <vector>

#include <granprobe/probe.h>

namespace granprobe::api {

struct FlowRule {
  double alpha_pfd = 0;      // degrees in [0, 360): direction of the plastic increments
  double spread = 0;         // degrees, weighted RMS of the deviations
  double max_deviation = 0;  // degrees
  double collinearity = 0;   // 1 − λ2/λ1 (1: all on one line)
  int n_records = 0;         // increments used
};
// `plastic`: in-plane plastic strain increments (δε1ᴾ, δε2ᴾ). Increments shorter than
// min_fraction × the longest are left out. InputError when fewer than 2 remain.
FlowRule EstimateFlowRule(const std::vector<std::array<double, 2>>& plastic, double min_fraction = 0.05);
// From the converged in-plane records of a probe table (those with a finite alpha).
FlowRule EstimateFlowRule(const std::vector<ProbeRecord>& records, double min_fraction = 0.05);

struct YieldFit {
  double alpha_nyc = 0;           // degrees in [0, 360): normal of the yield criterion
  double alpha_uncertainty = 0;   // degrees (1-σ)
  std::vector<double> amplitude;  // A per group
  double rms_residual = 0, relative_residual = 0;
  int n_records = 0;
};
// |δε⃗ᴾ|_i ≈ A_group·max(0, cos(α_i − α_NYC)); groups numbered 0…G−1, ≥ 3 angles each.
YieldFit FitYieldNormal(const std::vector<double>& alpha, const std::vector<double>& magnitude,
                        const std::vector<int>& group);
// From the converged in-plane records (one group per amplitude k).
YieldFit FitYieldNormal(const std::vector<ProbeRecord>& records);

struct OriginFit {
  double modulus = 0;              // K_N
  double slope = 0;                // strain per P
  double modulus_uncertainty = 0;  // K_N
  double rms_residual = 0, relative_residual = 0;
  int n_records = 0, n_loading = 0;
};
// y ≈ s·max(x, 0) through the origin; modulus = 1/(κ·s) in K_N.
OriginFit FitThroughOrigin(const std::vector<double>& x, const std::vector<double>& y, double kappa);

}  // namespace granprobe::api
