// Elastic moduli of an equilibrated state (docs/api.md, docs/moduli.md; `granprobe moduli`):
// the sticking tangent stiffness condensed onto the cell strains, δσ⃗ = C·δε⃗.
#pragma once
#include <string>
#include <vector>

#include <granprobe/state.h>

namespace granprobe::api {

struct ModuliOptions {
  bool geometric = true;               // include the geometric (prestress) terms
  double regularization = 1e-8;        // mechanisms: K_uu + λ·max|diag|·I, λ in (0, 1e-2]
  double coupling_tolerance = 1e-6;    // a mechanism coupled to strain above this refuses, in (0, 1)
  void Validate() const;
};

struct ModuliSummary {
  std::string status = "failure";  // ok | singular | indefinite | failure
  std::string message;
  Mat3 C{};                        // condensed stiffness / K_N, 3-vector notation, row-major
  Mat3 C_affine{};                 // affine (Voigt) estimate / K_N
  double c11 = 0, c12 = 0, c22 = 0, c33 = 0;  // K_N; C33 = C(3,3)/2 the shear modulus
  double c11_affine = 0, c12_affine = 0, c22_affine = 0, c33_affine = 0;
  double asymmetry = 0;            // max|C − Cᵀ| / max|C|
  int n_disks = 0, n_rattlers = 0, n_contacts = 0, n_mechanisms = 0;
  double z = 0, z_backbone = 0;
  std::vector<int> unstable_disks;  // status singular / indefinite
  std::vector<std::string> warnings;
  double seconds = 0;
  bool ok() const { return status == "ok"; }
  std::string BriefReport() const;
};

ModuliSummary ComputeModuli(const State& state, const ModuliOptions& options = {});

}  // namespace granprobe::api
