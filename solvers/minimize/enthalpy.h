// The enthalpy H = U + P·A of a frictionless packing (DESIGN.md §2) and its exact gradient and
// Hessian, as a MinimizationProblem over scaled variables (docs/minimize.md):
//
//   x[2i+a] = L0_a·s_i,a                  reduced positions scaled by the initial cell lengths
//   x[2N]   = √A0·ln(lx/L0x), x[2N+1] = √A0·ln(ly/L0y)   (cell lengths; always > 0)
//   x[2N+2] = √A0·h12/L0y                 (shear of h = [[lx, h12], [0, ly]]; only if free_shear)
//
// so that every gradient component is a force (P·d) or √A·(σ − P), and the curvatures of the
// position and cell directions are both of order K_N. U = Σ ½K_N h_c² over overlapping pairs
// (normal springs only: μ = 0), h_c from the shared contact geometry (contact_law.h), pairs from
// a VerletList rebuilt whenever a branch vector may have changed by more than the skin.
// f(x) = U + P·A0·expm1(ln(A/A0)) = H − P·A0: the constant offset keeps round-off at the level
// of U rather than of P·A.
#pragma once
#include <Eigen/Sparse>
#include <vector>

#include "solvers/minimize/minimizer.h"
#include "src/model/neighbors.h"
#include "src/model/state.h"

namespace granprobe {

struct EnthalpyOptions {
  double pressure = 1.0;     // P (force/length), the isotropic target
  bool free_shear = false;   // h12 is a variable (σ12 → 0); else the cell keeps its shape h12
  double skin = 0.3;         // Verlet skin (units of d)
  double force_tol = 1e-6;   // stopping: max |F_i| over counted disks (units of P·d)
  double stress_tol = 1e-6;  // stopping: |σ − P| on the controlled components (units of P)
  double max_solid_fraction = 1.5;  // cell bounds: no length below L0·√(φ0/φ_max) ...
  double max_expansion = 3.0;       // ... or above max_expansion·L0
  void Validate() const;
};

class EnthalpyProblem : public MinimizationProblem {
 public:
  // Takes radii, positions, cell and K_N from `state` (μ is ignored: frictionless).
  EnthalpyProblem(const State& state, const EnthalpyOptions& options);

  int Size() const override { return 2 * n_ + NumCellVariables(); }
  int NumDisks() const { return n_; }
  int NumCellVariables() const { return options_.free_shear ? 3 : 2; }
  void Bounds(std::vector<double>& lower, std::vector<double>& upper) const override;
  double Evaluate(const std::vector<double>& x, std::vector<double>& grad) override;
  bool Converged() const override;
  double Residual() const override { return std::max(max_force_, stress_error_); }

  // The variables of the state the problem was built from.
  std::vector<double> InitialPoint() const;
  Mat2 CellMatrixAt(const std::vector<double>& x) const;
  // Writes positions (not wrapped) and cell of x into `state`; clears contacts, velocities.
  void Store(const std::vector<double>& x, State& state) const;

  // Disks left out of max_force() (rattlers during the polish). Empty: all counted.
  void SetIgnored(std::vector<bool> ignored) { ignored_ = std::move(ignored); }

  // Results of the last Evaluate.
  double max_force() const { return max_force_; }        // P·d over counted disks
  double stress_error() const { return stress_error_; }  // P, 3-vector components
  Mat2 stress() const { return stress_; }                // Love stress (2×2)
  const std::vector<Vec2>& forces() const { return forces_; }  // net contact force per disk
  const std::vector<Vec2>& reduced_positions() const { return s_; }
  const Mat2& h() const { return h_; }
  // Overlapping pairs of the last Evaluate: (i, j, k) with F_N = K_N h_c > 0.
  struct ActivePair {
    int i, j;
    Int2 k;
    double fn;
    Vec2 n;       // unit normal i → j
    double dist;  // |r_ij|
    Vec2 ds;      // s_j − s_i + k
  };
  const std::vector<ActivePair>& active_pairs() const { return active_; }
  long evaluations() const { return evaluations_; }
  int list_builds() const { return verlet_.builds(); }
  double pressure() const { return options_.pressure; }
  double kn() const { return kn_; }
  const Vec2& l0() const { return l0_; }  // position scales: x[2i+a] = L0_a·s_i,a

  // Exact Hessian ∇²f at the last evaluated point, in x variables, both triangles (Size()²).
  Eigen::SparseMatrix<double> Hessian() const;

 private:
  void Decode(const std::vector<double>& x);

  EnthalpyOptions options_;
  int n_;
  double kn_;
  std::vector<double> radius_;
  Vec2 l0_;
  double a0_, sqrt_a0_, h12_fixed_;
  VerletList verlet_;
  // State of the last Evaluate.
  std::vector<Vec2> s_, forces_;
  Mat2 h_ = Mat2::Identity();
  Mat2 stress_ = Mat2::Zero();
  Vec2 dh_dl_ = Vec2::Zero();  // ∂H/∂lx, ∂H/∂ly
  std::vector<ActivePair> active_;
  std::vector<bool> ignored_;
  double max_force_ = 0, stress_error_ = 0;
  long evaluations_ = 0;
};

}  // namespace granprobe
