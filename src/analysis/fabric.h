// Contact fabrics of DESIGN.md §7 (docs/analysis.md): angular distributions over the contact
// normal orientation θ ∈ [0°, 180°), histogrammed in equal bins and normalized per disk so
// that their angular average is a coordination number:
//   z(θ_b) = 2·count_b / N_disks / (Δθ/180°),   (1/B)·Σ_b z(θ_b) = 2·count/N_disks.
// The contact fabric counts the force-carrying contacts between non-rattlers of a state over
// the non-rattlers (its average is z_backbone); the sliding fabric counts the contacts that
// slid in a probe over the same disks. The slip distribution weighs each contact by
// |slip|/(|δε⃗ᴾ|·d): its average is the sliding displacement per disk in units of the plastic
// strain.
#pragma once
#include <vector>

#include "src/model/state.h"

namespace granprobe {

struct AngularDistribution {
  std::vector<double> center;  // bin centres (degrees)
  std::vector<double> value;   // per bin, normalized as above
  double average = 0;          // (1/B)·Σ value
  // Second harmonic: value ≈ average·(1 + a2·cos 2(θ − theta2)).
  double a2 = 0;
  double theta2 = 0;  // degrees in [0, 180)
};

// Histogram of `angles` (degrees, any range: taken mod 180) with optional weights (empty: 1),
// normalized by n_disks (> 0), `bins` ≥ 2 equal bins.
AngularDistribution OrientationDistribution(const std::vector<double>& angles,
                                            const std::vector<double>& weights, double n_disks,
                                            int bins);

// The contact fabric of a state and the number of non-rattler disks it is normalized by.
struct ContactFabric {
  AngularDistribution fabric;
  int n_disks = 0;     // non-rattlers
  int n_contacts = 0;  // force-carrying contacts between non-rattlers
};
ContactFabric ComputeContactFabric(const State& state, int bins);

}  // namespace granprobe
