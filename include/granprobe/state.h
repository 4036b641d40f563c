// States (docs/api.md): one packing of N frictional disks in a periodic cell, with its contacts
// (forces and history), parameters and loading control — the value every other function of
// the API takes and returns. Units of DESIGN.md §1: lengths in d (the mean diameter), stresses
// in P (the reference pressure), forces in P·d. 3-vector notation: (11, 22, √2·12).
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace granprobe {
struct State;  // the internal value type (not installed)
}

namespace granprobe::api {

using Vec3 = std::array<double, 3>;  // 3-vector notation (11, 22, √2·12)
using Mat2 = std::array<double, 4>;  // 2×2, row-major
using Mat3 = std::array<double, 9>;  // 3×3, row-major

// Material and model parameters; defaults as `granprobe import`.
struct Parameters {
  double kn = 1e4;        // normal contact stiffness K_N (P·d/d; κ = K_N/P), > 0
  double kt = 1e4;        // tangential contact stiffness K_T, > 0
  double mu = 0.3;        // Coulomb friction coefficient, ≥ 0
  double zeta = 0.98;     // normal viscous damping ratio (dynamics only), ≥ 0
  double density = 1.0;   // mass per area ρ, > 0
  double pressure = 1.0;  // reference pressure P (the stress unit), > 0
  void Validate() const;  // InputError naming the first bad field ("Parameters::kn = -1: …")
};

// A contact i→j: branch r_ij = h·(s_j − s_i + image), n = r_ij/|r_ij|, t = n turned by +90°.
struct Contact {
  int i = 0, j = 0;                // disk indices
  std::array<int, 2> image{0, 0};  // periodic image of j
  double delta = 0;                // history: elastic tangential displacement δ (d), F_T = −K_T·δ
  double fn = 0;                   // normal force on j (P·d), ≥ 0
  double ft = 0;                   // tangential force on j along t (P·d)
  bool sliding = false;            // |F_T| = μ·F_N after the last update
};

// What a state is made of, for StateFromArrays.
struct StateArrays {
  std::vector<double> positions;  // N×2 real positions (d), row-major (x0, y0, x1, y1, …); finite
  std::vector<double> radii;      // N radii (d), finite and > 0
  Mat2 cell{1, 0, 0, 1};          // cell matrix h (d), row-major, det > 0; columns = cell vectors
  Parameters parameters;
  void Validate() const;          // InputError naming the argument (positions, radii, cell, …)
};

// `granprobe info` of a state (stresses in P, strains raw).
struct StateInfo {
  int n = 0, n_rattlers = 0, n_contacts = 0, n_backbone_contacts = 0;
  double solid_fraction = 0, z = 0, z_backbone = 0;
  Vec3 stress{};           // σ⃗/P
  double stress_ratio = 0; // σ22/σ11 (NaN without stress)
  double p = 0, q = 0;     // (σ1 + σ2)/2P, (σ1 − σ2)/2P of the principal stresses
  Vec3 strain{};           // relative to the reference cell, compressive positive
  double max_force_residual = 0, max_moment_residual = 0, max_stress_residual = 0;
  double sliding_fraction = 0;  // contacts at the Coulomb limit / force-carrying contacts
  double kappa = 0;             // K_N/P
  std::string BriefReport() const;
};

// The residuals a reader of the state's file finds (`probe`'s input check, `granprobe info`'s
// "re-evaluated" line): every stored contact's forces computed again from the positions and
// the history δ. They differ from StateInfo's, on the stored forces, by the forces of the
// positions' rounding (docs/quasistatic.md, "Rounding floor of stored states").
struct StateResiduals {
  double max_force = 0, max_moment = 0, max_stress = 0;  // P·d, P·d², P
};

class State {
 public:
  State();  // an empty state (0 disks, unit cell)
  State(const State& other);
  State(State&& other) noexcept;
  State& operator=(const State& other);
  State& operator=(State&& other) noexcept;
  ~State();

  // HDF5 state files (docs/file-formats.md); InputError naming the file and the problem.
  static State Load(const std::string& path);
  void Save(const std::string& path) const;  // atomic

  int NumDisks() const;
  std::vector<double> Positions() const;  // N×2 real positions (d), row-major
  std::vector<double> Radii() const;      // N (d)
  std::vector<double> Rotations() const;  // N (rad)
  Mat2 Cell() const;                      // h (d), row-major
  Mat2 ReferenceCell() const;             // h₀ of the strains
  std::vector<Contact> Contacts() const;
  api::Parameters Parameters() const;
  Vec3 Stress() const;                    // elastic Love stress σ⃗ (P·d/d, i.e. units of P)
  StateInfo Info() const;
  StateResiduals ReevaluatedResiduals() const;
  std::uint64_t Checksum() const;         // of everything a state file stores

  // The internal value (for the library's own implementation; not part of the installed API).
  const granprobe::State& internal() const { return *state_; }
  granprobe::State& internal() { return *state_; }
  explicit State(granprobe::State&& state);

 private:
  std::unique_ptr<granprobe::State> state_;
};

// A state from arrays, as `granprobe import`: positions wrapped into the cell, zero velocities
// and rotations, reference cell = cell, contacts found from the geometry with zero history,
// isotropic stress control at P. InputError naming the argument.
State StateFromArrays(const StateArrays& arrays);

}  // namespace granprobe::api
