// The one value type that flows between engines, protocols and files (DESIGN.md §8):
// packing + cell + contacts + parameters + control + provenance.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "src/model/cell.h"
#include "src/model/parameters.h"

namespace granprobe {

// A contact i→j with its image shift: branch r_ij = h·(s_j − s_i + k), n = r_ij/|r_ij|,
// t = n rotated by +90°. Forces are those on j (the force on i is opposite).
struct Contact {
  int i = 0;
  int j = 0;
  Int2 k = Int2::Zero();
  double delta = 0.0;  // elastic tangential displacement δ (length), F_T = −K_T δ
  double fn = 0.0;     // normal force K_N·h_c ≥ 0 (P·d)
  double ft = 0.0;     // tangential force along t (P·d)
  bool sliding = false;  // |F_T| = μF_N after the last update
};

// Per-component loading control in 3-vector notation (11, 22, 12): either a stress target
// (σ11, σ22, √2σ12; units of P) or a strain rate (ε̇11, ε̇22, √2ε̇12; compressive positive).
enum class ControlMode : int { kStress = 0, kStrainRate = 1 };

struct Control {
  std::array<ControlMode, 3> mode{ControlMode::kStress, ControlMode::kStress, ControlMode::kStress};
  std::array<double, 3> value{1.0, 1.0, 0.0};
  static Control Isotropic(double pressure) { return Control{}.WithStress({pressure, pressure, 0.0}); }
  Control WithStress(std::array<double, 3> target) const {
    Control c = *this;
    c.mode.fill(ControlMode::kStress);
    c.value = target;
    return c;
  }
  bool IsStressControlled(int a) const { return mode[a] == ControlMode::kStress; }
};

struct Provenance {
  std::string command;   // command line that produced the state
  std::string version;   // granprobe version
  std::uint64_t seed = 0;
  std::string created;   // UTC time stamp
};
// The provenance of a state made now by `command`: this build's version, the seed, the
// current UTC time (ISO 8601).
Provenance NewProvenance(const std::string& command, std::uint64_t seed);

struct State {
  Parameters params;
  Cell cell;                 // current cell h
  Cell reference_cell;       // h₀ for small strains ε = −sym(h·h₀⁻¹ − I)
  std::vector<double> radius;          // N
  std::vector<Vec2> s;                 // N reduced positions in [0,1)²
  std::vector<double> theta;           // N rotations (rad)
  std::vector<Vec2> v;                 // N fluctuating velocities (real units; total = L·r + v)
  std::vector<double> omega;           // N spins
  std::vector<Contact> contacts;       // current contacts with their history
  Mat2 cell_rate = Mat2::Zero();       // L = ḣ·h⁻¹ (cell velocity gradient)
  Control control;
  double time = 0.0;
  std::int64_t step = 0;
  Provenance provenance;
  // Engine-specific data needed to continue a run bit-for-bit (e.g. a DEM's integrator
  // state), stored as named 1-D datasets under /extra in the state file.
  std::map<std::string, std::vector<double>> extra;
  // Removes the entries of `extra` whose names start with `prefix` (e.g. "dem.": the explicit
  // engine's integrator data, stale once the positions or the forces change).
  void EraseExtra(const std::string& prefix);

  int NumDisks() const { return static_cast<int>(radius.size()); }
  Vec2 Position(int i) const { return cell.ToReal(s[i]); }
  double Mass(int i) const;
  double Inertia(int i) const { return 0.5 * Mass(i) * radius[i] * radius[i]; }
  // Branch vector r_ij of a contact (from i to the image of j).
  Vec2 Branch(const Contact& c) const {
    return cell.h() * (s[c.j] - s[c.i] + c.k.cast<double>());
  }
  // Resizes every per-disk array to n (new entries zero).
  void Resize(int n);
  // Throws InputError if arrays disagree in size or hold non-finite values.
  void Validate() const;
};

}  // namespace granprobe
