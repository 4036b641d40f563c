// Observables of a state (DESIGN.md §1–§2): Love stress, small strain, solid fraction,
// coordination, rattlers, equilibrium residuals. Stresses compressive positive, in units of P;
// 3-vectors (x11, x22, √2·x12).
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "src/model/state.h"

namespace granprobe {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// 3-vector notation of a symmetric tensor, and back.
inline Vec3 ToVec3(const Mat2& t) { return Vec3(t(0, 0), t(1, 1), std::sqrt(2.0) * 0.5 * (t(0, 1) + t(1, 0))); }
inline Mat2 FromVec3(const Vec3& v) {
  Mat2 t;
  t << v[0], v[2] / std::sqrt(2.0), v[2] / std::sqrt(2.0), v[1];
  return t;
}

// Love stress σ = (1/A) Σ_c f_c ⊗ r_ij from the stored contact forces (2×2, not symmetrised).
Mat2 LoveStress(const State& state);
// Symmetric Love stress in 3-vector notation.
inline Vec3 StressVec3(const State& state) { return ToVec3(LoveStress(state)); }

// Small strain relative to the reference cell: ε = −sym(h·h₀⁻¹ − I), 3-vector.
Vec3 StrainVec3(const Cell& cell, const Cell& reference);

double SolidFraction(const State& state);

// Rattlers: iterative removal of disks with fewer than 3 (μ = 0) or 2 (μ > 0) force-carrying
// contacts (F_N > 0) with non-rattlers. Returns a flag per disk.
std::vector<bool> FindRattlers(const State& state);

struct Coordination {
  double z = 0;           // 2·(contacts)/N, all contacts
  double z_backbone = 0;  // 2·(force-carrying contacts among non-rattlers)/(non-rattlers)
  int n_rattlers = 0;
  int n_contacts = 0;
  int n_backbone_contacts = 0;
};
Coordination ComputeCoordination(const State& state, const std::vector<bool>& rattler);

// Equilibrium residuals of DESIGN.md §2 (contact forces only, static configuration):
// max |F| over non-rattlers in P·d, max |Γ| in P·d², and |σ − σ_target| for the
// stress-controlled components in P.
struct Residuals {
  double max_force = 0;
  double max_moment = 0;
  double max_stress_error = 0;
  int worst_disk = -1;
  double Max() const { return std::max(max_force, std::max(max_moment, max_stress_error)); }
  bool Below(double tol) const { return max_force < tol && max_moment < tol && max_stress_error < tol; }
};
Residuals ComputeResiduals(const State& state, const std::vector<bool>& rattler);

// The residuals of `state` as a reader of its file finds them (`probe`'s input check): every
// stored contact's forces re-evaluated from the positions and δ (EvaluateContacts), rattlers
// found again. They differ from ComputeResiduals on the stored forces by the forces of the
// positions' rounding, of the order of RoundingFloor: a state relaxed below that (the
// quasistatic solver's own unknowns reach 10⁻¹¹) reads back at its rounding floor.
Residuals ResidualsOfPositions(const State& state);

// K_N·ε·L in P·d (ε the double precision, L the largest entry of the cell matrix): the force
// of one rounding of a stored position. States read back at about 6 of them (measured on the
// stopping states, docs/quasistatic.md), whatever their solver reached.
double RoundingFloor(const State& state);
// A residual below this many RoundingFloor is said to be at the rounding floor, in the messages
// of the commands that read or write states (`probe`'s refusal, `equilibrate`'s warning); the
// checks themselves compare with the tolerance.
constexpr double kRoundingFloorFactor = 30;

// K_N·ε·d/P in P·d (d the largest diameter): the force of one rounding of a contact's
// overlap, in the quasistatic solver's unknowns (increments about the stored positions). Its
// residual stalls at 1.8–3 of them near an equilibrium (measured on 1400- and 5600-disk
// states at κ = 10⁴ and a 150-disk one at κ = 10³, docs/quasistatic.md), so a tolerance
// below kIncrementFloorFactor of them cannot be reached: the quasistatic engine refuses it at
// once instead of failing after many sub-steps. (Just above the bound a tolerance can still
// be out of reach on some states: the bound catches the tolerances far below it.)
double IncrementRoundingFloor(const State& state);
constexpr double kIncrementFloorFactor = 3;
// The smallest tolerance the quasistatic engine accepts on `state`:
// kIncrementFloorFactor·IncrementRoundingFloor.
inline double ReachableToleranceBound(const State& state) {
  return kIncrementFloorFactor * IncrementRoundingFloor(state);
}

// The explicit engine's counterpart. Its unknowns are the absolute positions, so its residual
// stalls near RoundingFloor (K_N·ε·L/P): aiming below it, the DEM ended at 1.4–2.4 of it, and
// it was never seen below 0.99 of it (150 to 22 400 disks, κ = 10³ and 10⁴, docs/dem.md). A
// tolerance below kDemFloorFactor of it is refused at once (RequireReachableDemTolerance)
// instead of stepping until the budget is spent. (Between the bound and about 2 RoundingFloor
// a tolerance may or may not be reached, depending on the state.)
constexpr double kDemFloorFactor = 0.5;
inline double DemToleranceBound(const State& state) { return kDemFloorFactor * RoundingFloor(state); }

// Each engine's refusal of a tolerance below its bound (ReachableToleranceBound,
// DemToleranceBound): unless tol ≥ bound, InputError "<engine>: tol T is below what double
// precision resolves <where>: <floor>; the smallest tolerance accepted is B P.d", `floor()`
// naming the rounding floor the bound comes from (composed for the message only).
void RequireResolvableTolerance(double tol, double bound, const char* engine, const char* where,
                                const std::function<std::string()>& floor);

double SlidingFraction(const State& state);

}  // namespace granprobe
