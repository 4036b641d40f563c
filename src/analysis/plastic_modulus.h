// Plastic moduli of DESIGN.md §7 (docs/analysis.md), fits through the origin by least squares.
//  - In-plane: |δε⃗ᴾ| = [δσ̂]₊ / C_P with δσ̂ = N_C·δσ⃗, N_C = (cos α_NYC, sin α_NYC, 0):
//    slope s = Σ x₊·y / Σ x₊² over the loading records (x = δσ̂ > 0); unloading records (x ≤ 0)
//    have no free parameter and enter only the residual.
//  - Shear: δε3ᴾ = δσ3 / C_S for each sign of δσ3.
// Stresses in P, strains raw; moduli are returned in units of K_N: C = 1/(κ·s), κ = K_N/P.
#pragma once
#include <vector>

namespace granprobe {

struct OriginFit {
  double modulus = 0;              // K_N (infinite when no plastic strain: reported as 0 slope)
  double slope = 0;                // strain per P
  double modulus_uncertainty = 0;  // K_N, 1-σ from the residual variance of the loading records
  double rms_residual = 0;         // raw strain, over every record given
  double relative_residual = 0;    // √(Σ r² / Σ y²)
  int n_records = 0;               // records given
  int n_loading = 0;               // records with x > 0 (those that determine the slope)
};

// y ≈ s·max(x, 0). `x` stresses (P), `y` strains, κ = K_N/P > 0. Throws InputError when
// no record has x > 0 or the sizes differ.
OriginFit FitThroughOrigin(const std::vector<double>& x, const std::vector<double>& y,
                           double kappa);

}  // namespace granprobe
