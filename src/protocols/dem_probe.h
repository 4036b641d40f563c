// The proportional stress probe σ₀ + t·δσ⃗ with the explicit DEM engine (DESIGN.md §4, §6;
// docs/probes.md). All three cell components are stress-controlled. Between two requested
// amplitudes the stress target is ramped linearly over `ramp_steps` time steps per base
// amplitude, then the packing relaxes at the final target with the tuned drag until the static
// equilibrium criterion (DESIGN §2) holds to `tol`; the record is taken there and the ramp to
// the next amplitude starts from that configuration (velocities as they are).
//
// The strain δε⃗ of a record is measured relative to the cell of the input state σ₀ (3-vector,
// compressive positive). The per-contact sliding increments are measured kinematically between
// σ₀ and the record (KinematicSlips): they are what the tangential springs did not store.
#pragma once
#include <cstdint>
#include <vector>

#include "solvers/dem/dem_options.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/state.h"

namespace granprobe {

struct DemProbeOptions {
  double tol = 1e-4;       // equilibrium at every amplitude: max|F| (P·d), |Γ| (P·d²), |σ−σ*| (P); > 0
  // Steps over which the target moves by one base amplitude (0: the target jumps, the
  // overdamped cell then ramps the strain by itself). ≥ 0.
  std::int64_t ramp_steps = 200;
  // Integrator and damping during the ramp and the relaxation (drag 0.2: docs/dem.md).
  DemOptions dem = DemSolverOptions::RelaxationDefaults();
  int check_every = 10;                    // steps between equilibrium checks (> 0)
  std::int64_t max_steps = 20'000'000;     // budget per amplitude, ramp included (> 0)
  bool keep_states = true;                 // keep the state of each record
  void Validate() const;                   // InputError naming the field
};

// Sliding increments of the contacts of `from` that are still closed in `to` (same disks,
// displacements small compared to the cell): slip = Δu_t − Δδ, with Δu_t the relative
// tangential displacement at the contact, (Δr_j − Δr_i + Δh·k)·t − (R_iΔθ_i + R_jΔθ_j), t at
// mid-increment. Also counts the contacts of `from` that opened and the contacts of `to` that
// are new. Every persistent contact is returned (slip may be ~0).
struct KinematicSlipResult {
  std::vector<ContactSlip> slips;  // one per persistent contact, oriented as in `from`
  int n_opened = 0;
  int n_created = 0;
};
KinematicSlipResult KinematicSlips(const State& from, const State& to);

// The proportional path with the explicit engine. `state` must be in equilibrium (the caller
// checks); its velocities and cell rate are zeroed first. Records as FollowStressPath
// (quasistatic_solver.h): summary.iterations = time steps for that amplitude (ramp included),
// summary.residuals the static residuals, summary.n_sliding the contacts at the Coulomb limit
// at the record, slips the kinematic slips of every persistent contact of σ₀ (cumulated from
// σ₀, including ~0 ones: the caller applies its threshold).
PathResult FollowStressPathDem(const State& state, const Vec3& dsig_direction, double base,
                               const std::vector<double>& amplitudes, const DemProbeOptions& options);

}  // namespace granprobe
