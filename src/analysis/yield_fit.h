// The yield-criterion normal of DESIGN.md §7 (docs/analysis.md): least-squares fit of the
// plastic strain magnitudes y_i = |δε⃗ᴾ| of in-plane probes at angles α_i to
//     y = A_k · max(0, cos(α − α_NYC))
// with one amplitude A_k per stress amplitude k and a common α_NYC. For a fixed α_NYC the
// model is linear in each A_k (A_k = Σ y·c / Σ c², c = max(0, cos(α − α_NYC))), so the fit is
// a one-dimensional minimization of the residual S(α_NYC): a scan of the circle at 0.25°
// followed by a golden-section refinement (S is smooth between the kinks where a record
// crosses α − α_NYC = ±90°). Deterministic, no starting guess.
#pragma once
#include <vector>

namespace granprobe {

struct YieldSample {
  double alpha = 0;      // direction of the in-plane stress increment (degrees)
  double magnitude = 0;  // |δε⃗ᴾ| (any unit; A carries it)
  int group = 0;         // amplitude group (records of one group share A)
};

struct YieldFit {
  double alpha_nyc = 0;           // degrees in [0, 360)
  double alpha_uncertainty = 0;   // degrees: 1-σ from the curvature of S and the residual variance
  std::vector<double> amplitude;  // A per group (index = group), the unit of `magnitude`
  double rms_residual = 0;        // √(S/n), unit of `magnitude`
  double relative_residual = 0;   // √(S / Σ y²)
  int n_records = 0;
};

// Needs at least 3 distinct angles in every group and groups numbered 0…G−1 (InputError
// otherwise).
YieldFit FitYieldNormal(const std::vector<YieldSample>& samples);

}  // namespace granprobe
