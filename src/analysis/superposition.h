// Coupling and superposition of DESIGN.md §7 (docs/analysis.md).
//  - Coupling: the in-plane plastic strain (δε1ᴾ, δε2ᴾ) of out-of-plane and shear probes
//    against the in-plane flow rule: the deviation of each direction from the α_PFD axis.
//  - Superposition: for a combined probe δσ⃗ = (δσ1, δσ2, δσ3), the prediction
//      δε2 ≈ (C⁻¹δσ⃗)₂ + sin(α_PFD)·[δσ̂]₊·s(|δσ_in|) + δε2ᴾ_shear(sign δσ3, |δσ3|)
//    with δσ̂ = N_C·δσ⃗, s(a) the in-plane compliance 1/C_P fitted at each amplitude and
//    interpolated linearly in a = |(δσ1, δσ2)| (constant beyond the amplitudes probed), and
//    δε2ᴾ_shear the in-plane δε2ᴾ of the shear probe of the same sign, interpolated linearly in
//    |δσ3| (through the origin below the smallest amplitude, linearly extrapolated beyond the
//    largest).
#pragma once
#include <Eigen/Core>
#include <vector>

namespace granprobe {

struct CouplingEstimate {
  int n_records = 0;          // increments used (|v| ≥ 5% of the largest)
  double mean_deviation = 0;  // degrees, weighted by |v|²
  double rms_deviation = 0;   // degrees, weighted by |v|²
  double max_deviation = 0;   // degrees
};
// Deviations of `inplane_plastic` from the axis alpha_pfd (degrees). Empty input: n_records 0.
CouplingEstimate EstimateCoupling(const std::vector<Eigen::Vector2d>& inplane_plastic,
                                  double alpha_pfd);

// A tabulated function y(x), x ≥ 0 increasing, evaluated by linear interpolation: through the
// origin below x_0, extrapolated from the last two points beyond x_{n−1}. Needs n ≥ 1.
double InterpolateThroughOrigin(const std::vector<double>& x, const std::vector<double>& y,
                                double at);
// The same table, held constant outside [x_0, x_{n−1}] (for ratios such as a compliance).
double InterpolateClamped(const std::vector<double>& x, const std::vector<double>& y, double at);

struct SuperpositionTerms {
  double elastic = 0, inplane = 0, shear = 0;
  double Predicted() const { return elastic + inplane + shear; }
};

struct SuperpositionStats {
  int n_records = 0;
  double rms_error = 0;               // raw strain: √mean (predicted − measured)²
  double relative_error = 0;          // rms_error / √mean measured²
  double max_abs_error = 0;           // raw strain
  double plastic_relative_error = 0;  // √Σ (inplane + shear − δε2ᴾ)² / √Σ (δε2ᴾ)²
};
// predicted[i] vs measured[i] (δε2) and the plastic parts (predicted inplane + shear vs
// measured δε2ᴾ).
SuperpositionStats CompareSuperposition(const std::vector<SuperpositionTerms>& predicted,
                                        const std::vector<double>& measured,
                                        const std::vector<double>& measured_plastic);

}  // namespace granprobe
