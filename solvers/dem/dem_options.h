// Options of the explicit DEM engine (DESIGN.md §1, §6). Damping parameters are dimensionless,
// scaled by the contact time of a disk of diameter d, so that the same defaults serve every κ:
//   drag rate        γ = drag · √(K_N/m_d)        (on fluctuating velocities and spins)
//   cell damping     η = cell_damping · √(m_d K_N) (stress per strain rate, P·time)
//   cell inertia     M/A = cell_mass · m_d          (0: overdamped cell, L = (σ − σ*)/η)
// with m_d = ρπd²/4 the mass of a disk of diameter d = 1. How the defaults were tuned:
// docs/dem.md.
#pragma once
#include <string>

namespace granprobe {

struct DemOptions {
  double dt_fraction = 0.1;    // time step as a fraction of √(m_min/K_N) (> 0, ≤ 0.5)
  double skin = 0.2;           // Verlet-list skin (units of d, > 0)
  double drag = 0.0;           // global viscous drag rate / √(K_N/m_d) (≥ 0; 0 = none)
  double cell_damping = 0.3;   // η / √(m_d K_N) of the stress-controlled cell components (> 0)
  double cell_mass = 0.0;      // cell inertia M/(A·m_d) (≥ 0; 0 = overdamped cell)
  bool contact_damping = true; // normal viscous damping γ_n = 2ζ√(m_ij K_N) (ζ from Parameters)

  // Throws InputError naming the first field that violates its constraint.
  void Validate() const;
};

// Engine options used by the protocols: one set while loading (constant-rate paths), one for
// the relaxation phases (equilibrate, biaxial stops, assembly), with the tuned drag.
struct DemSolverOptions {
  DemOptions loading = LoadingDefaults();
  DemOptions relaxation = RelaxationDefaults();
  int check_every = 10;  // steps between equilibrium checks (static configuration)

  static DemOptions LoadingDefaults() { return DemOptions{}; }
  static DemOptions RelaxationDefaults() {
    DemOptions o;
    o.drag = 0.2;
    o.cell_damping = 0.3;
    return o;
  }
  void Validate() const;
};

}  // namespace granprobe
