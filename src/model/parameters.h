// Material and model parameters (DESIGN.md §1). Units: d = 1 (mean diameter), P = 1, ρ = 1.
#pragma once
#include <string>

namespace granprobe {

struct Parameters {
  double kn = 1e4;        // normal contact stiffness K_N (force/length; κ = K_N/P)
  double kt = 1e4;        // tangential contact stiffness K_T
  double mu = 0.3;        // Coulomb friction coefficient
  double zeta = 0.98;     // normal viscous damping ratio (dynamics only)
  double density = 1.0;   // mass per area ρ
  double pressure = 1.0;  // reference pressure P (the stress unit)

  // Throws InputError naming the first field that violates its constraint.
  void Validate() const;
  double Kappa() const { return kn / pressure; }
};

}  // namespace granprobe
