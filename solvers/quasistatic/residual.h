// The ONE equilibrium residual of the quasistatic engine and its exact Jacobian (DESIGN.md
// §3, §5; docs/moduli.md gives the formulas). The stiffness analysis (moduli) and the Newton
// solver both use it.
//
// Unknowns x, relative to a reference state (the equilibrium the step starts from, cell h_ref):
//   per non-rattler disk i: displacement u_i (2, length) and rotation increment Δθ_i (rad),
//   then the cell strain increments ε⃗ (3-vector, compressive positive) of the
//   stress-controlled components. The cell is h = (I − E)·h_ref, E = FromVec3(ε⃗), and disk i
//   sits at r_i = (I − E)·r_ref,i + u_i (u = 0 is the affine motion). Strain-controlled
//   components of ε⃗ are given by the StepLoad. Global translation is removed by pinning the
//   displacement of the lowest-index non-rattler disk (u = 0, its rotation stays free): the
//   force on it is implied by the others, since contact forces sum to zero.
// Residual r(x), ordered as x:
//   r_u,i = −(net contact force on i)  (P·d),  r_θ,i = −(net contact moment on i)  (P·d²),
//   r_ε,a = A·(σ_a − σ_target,a) = Σ_c (f_c ⊗ b_c)_a − A·σ_target,a for stress-controlled a,
// with the Love stress of the contact forces (contacts between non-rattlers only). The signs
// make the Jacobian J = ∂r/∂x the tangent stiffness: K_uu positive definite while contacts
// stick, and J ≈ [[K_uu, K_uε], [K_εu, K_εε]] with C = (1/A)(K_εε − K_εu K_uu⁻¹ K_uε).
// Each contact is evaluated on the current geometry: branch b = (I − E)·b_ref + u_j − u_i,
// F_N = K_N·h_c (nothing when h_c ≤ 0), trial δ = δ0 + (b − b0)·t − (R_iΔθ_i + R_jΔθ_j − ρ0)
// with t from the current branch, then the Coulomb return mapping (or no limit, kStick).
// The Jacobian is the exact (semismooth) derivative of r: symmetric up to the geometric
// terms of the tangential forces (of order μP/K_N relative) while contacts stick,
// unsymmetric when they slide.
#pragma once
#include <array>
#include <memory>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "solvers/quasistatic/sparse_solver.h"
#include "src/model/observables.h"
#include "src/model/state.h"

namespace granprobe {

enum class TangentialLaw {
  kCoulomb,  // Coulomb return mapping (the friction law of the engines)
  kStick,    // no Coulomb limit: every contact sticks (the elastic tangent of DESIGN §3)
};

struct ResidualOptions {
  // Include the geometric (prestress) terms in the Jacobian: rotation of n, t with the branch,
  // f ⊗ db in the stress rows, the area change. false gives the symmetric material tangent
  // with n, t frozen (not the derivative of r; the residual itself is unchanged).
  bool geometric = true;
  TangentialLaw tangential = TangentialLaw::kCoulomb;
  // Jacobian with a fixed sparsity pattern: every contact of the system (open, sticking or
  // sliding) contributes its full 9×9 block, zeros stored explicitly, so the pattern depends
  // only on the contact list and the dofs (a solver's symbolic analysis can be reused while
  // contacts open, close and slide). Assembled into a cached pattern, without sorting.
  bool fixed_pattern = false;
  // Optional, per contact of the system (parallel to contacts()): 1 takes the stiff side of
  // the contact's kink in the generalized Jacobian — the sticking element where it slides,
  // the normal stiffness of a closed contact where it is open (with no force). The residual
  // is unchanged. The variational sub-step uses it for contacts on a kink.
  const std::vector<char>* stick_tangent = nullptr;
  // Optional, per contact of the system: frozen friction thresholds s_c (forces, ≥ 0) in place
  // of μF_N(x). The tangential force is then ReturnToLimit(δ_trial, s_c) (contact_law.h): it
  // does not depend on F_N, and the tangential spring keeps acting on a contact that opens
  // (its threshold vanishes only when the thresholds are updated), so that r is continuous in
  // x. r is then the gradient of the incremental potential of the variational sub-step up to
  // the non-conservative terms listed in docs/quasistatic.md (tested in variational_test).
  const std::vector<double>* thresholds = nullptr;
  // Assemble the symmetric part of each contact's Jacobian block and of the cell–cell
  // pressure term, i.e. sym(J) (with `thresholds`: the Hessian of the incremental potential).
  bool symmetric = false;
  // Optional, per disk of the reference: the disk's diagonal 3×3 block of the Jacobian
  // (components x, y, θ; zero for dofs the disk does not have), summed in the same order as
  // the Jacobian's entries (so equal to them to the bit), with or without the Jacobian itself.
  std::vector<Eigen::Matrix3d>* disk_blocks = nullptr;
  // Optional, with a Jacobian: per disk, the diagonal blocks of the symmetric part of the
  // blocks of the contacts where sym_block_contacts[k] is 1 (both per contact of the system).
  // The variational sub-step takes its frozen-threshold Hessian's blocks from the tangent's
  // evaluation this way wherever the two contact elements are equal (SameElementContacts;
  // AddDiskBlocks the rest).
  std::vector<Eigen::Matrix3d>* sym_disk_blocks = nullptr;
  const std::vector<char>* sym_block_contacts = nullptr;
};

struct Evaluation;

// The contacts whose Jacobian block is the same in two evaluations at the x of `ev` that
// differ only in their stiff-side masks (ResidualOptions::stick_tangent: mask_a, mask_b) and
// in the thresholds, exact in one and frozen at μF_N(x) (FrictionThresholds(ev)) in the other:
// a contact closed at x that sticks, or slides with the stiff side in both masks. (Those
// thresholds give the exact return mapping's sticking decision at x.) Elsewhere the blocks
// differ: an open contact keeps a frozen threshold's tangential spring, and a sliding one off
// its stiff side carries ±μ dF_N in the exact tangent and nothing with a frozen threshold.
std::vector<char> SameElementContacts(const Evaluation& ev, const std::vector<char>& mask_a,
                                      const std::vector<char>& mask_b);

// The load of one step, per 3-vector component (11, 22, 12).
struct StepLoad {
  std::array<bool, 3> stress_controlled{true, true, true};
  Vec3 stress_target = Vec3::Zero();  // σ⃗ target (P) of the stress-controlled components
  Vec3 strain = Vec3::Zero();         // imposed ε⃗ increment of the strain-controlled ones
  // Optional, per disk (empty: none): a constant (r_u,x, r_u,y, r_θ) subtracted from the disk's
  // residual rows, i.e. an external force −(x, y) and moment −θ. The polish of a state that is
  // not quite in equilibrium removes its out-of-balance forces gradually with it.
  std::vector<Vec3> disk_offset;
  // Throws InputError naming the field if a value is not finite.
  void Validate() const;
};

// A contact of the system. The tangential displacement is δ = delta0 + (b − branch0)·t −
// (R_iΔθ_i + R_jΔθ_j − rot0): for a contact of the reference state branch0 = branch_ref,
// rot0 = 0, delta0 its stored δ; a contact formed during a step at iterate x_f takes
// branch0 = b(x_f), rot0 = (R_iΔθ_i + R_jΔθ_j)(x_f), delta0 = 0.
struct ResidualContact {
  int i = 0, j = 0;
  Int2 k = Int2::Zero();
  Vec2 branch_ref = Vec2::Zero();  // h_ref·(s_j − s_i + k), reference configuration
  double delta0 = 0;
  Vec2 branch0 = Vec2::Zero();
  double rot0 = 0;
};

// Per-contact result of an evaluation.
struct ContactEvaluation {
  bool active = false;  // h_c > 0 (an open contact carries nothing)
  double fn = 0, ft = 0;  // forces on j along n, t (P·d)
  double delta = 0;       // elastic tangential displacement after the return mapping
  double slip = 0;        // trial − delta: the slip of the return mapping (0 if sticking)
  bool sliding = false;
};

// The motion of one disk at an iterate: displacement u relative to the affine motion
// (length) and rotation increment (rad).
struct DiskMotion {
  Vec2 u = Vec2::Zero();
  double rotation = 0;
};

// One contact's share of an evaluation: its result, and its rows of r and block of J over the
// local vector q = (u_i, Δθ_i, u_j, Δθ_j, ε⃗) (entries of absent dofs are computed too).
struct ContactTerms {
  bool carries = false;  // false: an open contact that carries nothing (the rest is unset)
  ContactEvaluation eval;
  Vec2 force = Vec2::Zero();   // on j (P·d)
  Vec2 branch = Vec2::Zero();  // current branch vector
  Eigen::Matrix<double, 9, 1> rows;
  Eigen::Matrix<double, 9, 9> block;  // only when the Jacobian is asked for
};

struct Evaluation {
  Eigen::VectorXd residual;  // r(x), see above
  Vec3 stress = Vec3::Zero();  // Love stress σ⃗ at x (P), all three components
  double area = 0;             // A = det h
  std::vector<ContactEvaluation> contacts;  // parallel to ResidualSystem::contacts()
  int n_active = 0, n_sliding = 0;
};

class ResidualSystem {
 public:
  // `rattler` flags disks left out (FindRattlers(reference) if empty). Contacts touching a
  // rattler are left out too. Throws InputError if no disk is left.
  ResidualSystem(const State& reference, const StepLoad& load, std::vector<bool> rattler = {});

  int num_dofs() const { return num_dofs_; }
  int num_disk_dofs() const { return num_disk_dofs_; }  // the strain unknowns follow these
  // Index in x of component c (0: u_x, 1: u_y, 2: Δθ) of disk i, or −1 (rattler / pinned).
  int DiskDof(int i, int c) const { return disk_dof_[3 * i + c]; }
  // Index in x of strain component a, or −1 if strain-controlled.
  int StrainDof(int a) const { return strain_dof_[a]; }
  int pinned_disk() const { return pinned_; }
  const std::vector<bool>& rattler() const { return rattler_; }
  const State& reference() const { return reference_; }

  const StepLoad& load() const { return load_; }
  // Changes targets/imposed strains; which components are stress-controlled must not change.
  void SetLoad(const StepLoad& load);

  const std::vector<ResidualContact>& contacts() const { return contacts_; }
  std::vector<ResidualContact>& mutable_contacts() {
    pattern_.reset();
    return contacts_;
  }
  // A contact of the reference geometry between i and j with image shift k (δ0 = delta).
  ResidualContact MakeContact(int i, int j, const Int2& k, double delta) const;

  // Full strain 3-vector ε⃗ at x (imposed + unknown components), displacement and rotation.
  Vec3 Strain(const Eigen::VectorXd& x) const;
  Vec2 Displacement(const Eigen::VectorXd& x, int i) const;
  double Rotation(const Eigen::VectorXd& x, int i) const;
  // Current branch vector of a contact at x.
  Vec2 Branch(const Eigen::VectorXd& x, const ResidualContact& c) const;

  // The share of contact `ci` (index in contacts()) with disk motions mi, mj of its disks and
  // the full strain 3-vector `strain` (Strain(x)); the block only if `jacobian`. Evaluate sums
  // these; local solves call it for the contacts of one disk.
  void EvaluateContact(size_t ci, const DiskMotion& mi, const DiskMotion& mj, const Vec3& strain,
                       const ResidualOptions& options, bool jacobian, ContactTerms* out) const;
  DiskMotion Motion(const Eigen::VectorXd& x, int i) const { return {Displacement(x, i), Rotation(x, i)}; }

  // Adds into (*blocks)[i] (one per disk of the reference) the disk diagonal blocks of the
  // contacts where skip[k] is 0, evaluated with `options` (as ResidualOptions::disk_blocks):
  // the rest of a sum that sym_disk_blocks began over the contacts where skip[k] is 1.
  void AddDiskBlocks(const Eigen::VectorXd& x, const ResidualOptions& options, const std::vector<char>& skip,
                     std::vector<Eigen::Matrix3d>* blocks) const;

  // r(x) and optionally J(x) (num_dofs × num_dofs, compressed).
  void Evaluate(const Eigen::VectorXd& x, const ResidualOptions& options, Evaluation* out,
                SparseMatrix* jacobian = nullptr) const;

  // The state at x: cell (I − E)·h_ref, positions, rotations, contacts with their δ, F_N, F_T
  // (open ones removed), reduced positions wrapped. Time, control etc. copied from the reference.
  State ApplySolution(const Eigen::VectorXd& x, const ResidualOptions& options) const;

 private:
  State reference_;
  StepLoad load_;
  std::vector<bool> rattler_;
  std::vector<int> disk_dof_;
  std::array<int, 3> strain_dof_{-1, -1, -1};
  int num_dofs_ = 0, num_disk_dofs_ = 0, pinned_ = -1;
  std::vector<Vec2> r_ref_;
  std::vector<ResidualContact> contacts_;
  // ResidualOptions::fixed_pattern: the Jacobian pattern and, per contact, the 81 positions
  // of its block in the value array (−1 where a dof is absent). Built on first use.
  struct Pattern {
    SparseMatrix matrix;
    std::vector<int> slots;
    size_t num_contacts = 0;
    std::array<int, 9> strain_slots{};
  };
  const Pattern& FixedPattern() const;
  mutable std::shared_ptr<Pattern> pattern_;
};

}  // namespace granprobe
