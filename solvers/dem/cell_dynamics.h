// Cell dynamics with per-component mixed control (DESIGN.md §6). Components a = 11, 22, 12 map
// to L(0,0), L(1,1), L(0,1) (L stays upper triangular, so h = [[Lx, h12], [0, Ly]] keeps its
// Lees–Edwards form). For a stress-controlled component
//     (M/A)·dL_a/dt = (σ_a − σ*_a) − η·L_a           (expansion when σ_a exceeds the target)
// (σ compressive positive, the symmetric elastic Love stress; σ12 = σ⃗₃/√2), integrated as a
// half kick with exact exponential damping; with M = 0 the overdamped limit L_a = (σ_a − σ*_a)/η.
// A strain-rate component is prescribed: L(0,0) = −ε̇11, L(1,1) = −ε̇22, L(0,1) = −√2·(√2ε̇12).
#pragma once
#include "src/model/observables.h"
#include "src/model/state.h"

namespace granprobe {

struct CellDynamics {
  double mass_per_area = 0;  // M/A (mass); 0 = overdamped
  double damping = 1;        // η (P·time), > 0

  // Sets the prescribed components of L from the control.
  static void ApplyStrainRates(const Control& control, Mat2& rate);
  // Half step dt_half of the stress-controlled components, given the stress σ (2×2).
  void Kick(const Control& control, const Mat2& sigma, double dt_half, Mat2& rate) const;
  // h ← (I + dt·L)·h (first order is exact enough: |L|dt ≪ 1).
  static Mat2 Advance(const Mat2& h, const Mat2& rate, double dt) {
    return h + dt * rate * h;
  }
};

}  // namespace granprobe
