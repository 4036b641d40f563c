#include "solvers/quasistatic/residual.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/error.h"

namespace granprobe {

namespace {

using Row9 = Eigen::Matrix<double, 1, 9>;
using Mat29 = Eigen::Matrix<double, 2, 9>;
using Mat99 = Eigen::Matrix<double, 9, 9>;
using Vec9 = Eigen::Matrix<double, 9, 1>;

// The symmetric basis tensors M_a of the 3-vector notation: E = Σ_a ε_a M_a, x_a = M_a : X.
const std::array<Mat2, 3>& Basis() {
  static const std::array<Mat2, 3> m = [] {
    std::array<Mat2, 3> b;
    b[0] << 1, 0, 0, 0;
    b[1] << 0, 0, 0, 1;
    const double s = 1.0 / std::sqrt(2.0);
    b[2] << 0, s, s, 0;
    return b;
  }();
  return m;
}

// db/dq of a branch vector b = (I − E)·b_ref + u_j − u_i over q = (u_i, Δθ_i, u_j, Δθ_j, ε⃗):
// −I on u_i, +I on u_j, −M_a·branch on ε_a (branch = b_ref for the exact derivative; the
// material tangent uses the current b, so that it is symmetric at any configuration).
Mat29 BranchDerivative(const std::array<Mat2, 3>& basis, const Vec2& branch) {
  Mat29 db = Mat29::Zero();
  db.block<2, 2>(0, 0) = -Mat2::Identity();
  db.block<2, 2>(0, 3) = Mat2::Identity();
  for (int a = 0; a < 3; ++a) db.col(6 + a) = -basis[a] * branch;
  return db;
}

// det(I − E) and its gradient with respect to ε⃗.
double DetDeformation(const Vec3& e, Vec3* grad) {
  if (grad) *grad = Vec3(-(1 - e[1]), -(1 - e[0]), -e[2]);
  return (1 - e[0]) * (1 - e[1]) - 0.5 * e[2] * e[2];
}

}  // namespace

void StepLoad::Validate() const {
  for (int a = 0; a < 3; ++a) {
    RequireElse(std::isfinite(stress_target[a]),
                [a] { return "StepLoad::stress_target[" + std::to_string(a) + "] is not finite"; });
    RequireElse(std::isfinite(strain[a]), [a] { return "StepLoad::strain[" + std::to_string(a) + "] is not finite"; });
  }
}

ResidualSystem::ResidualSystem(const State& reference, const StepLoad& load, std::vector<bool> rattler)
    : reference_(reference), load_(load), rattler_(std::move(rattler)) {
  reference_.Validate();
  load_.Validate();
  const int n = reference_.NumDisks();
  if (rattler_.empty()) rattler_ = FindRattlers(reference_);
  Require(static_cast<int>(rattler_.size()) == n, "ResidualSystem: rattler flags do not match the number of disks");
  disk_dof_.assign(3 * n, -1);
  int next = 0;
  for (int i = 0; i < n; ++i) {
    if (rattler_[i]) continue;
    if (pinned_ < 0) {
      pinned_ = i;  // translation removed: u of the first non-rattler is fixed
      disk_dof_[3 * i + 2] = next++;
      continue;
    }
    for (int c = 0; c < 3; ++c) disk_dof_[3 * i + c] = next++;
  }
  Require(pinned_ >= 0, "ResidualSystem: every disk is a rattler (no force-carrying network)");
  num_disk_dofs_ = next;
  for (int a = 0; a < 3; ++a)
    if (load_.stress_controlled[a]) strain_dof_[a] = next++;
  num_dofs_ = next;
  r_ref_.resize(n);
  for (int i = 0; i < n; ++i) r_ref_[i] = reference_.Position(i);
  for (const Contact& c : reference_.contacts) {
    if (rattler_[c.i] || rattler_[c.j]) continue;
    contacts_.push_back(MakeContact(c.i, c.j, c.k, c.delta));
  }
}

void ResidualSystem::SetLoad(const StepLoad& load) {
  load.Validate();
  Require(load.stress_controlled == load_.stress_controlled,
          "ResidualSystem::SetLoad: the stress-controlled components cannot change");
  load_ = load;
}

ResidualContact ResidualSystem::MakeContact(int i, int j, const Int2& k, double delta) const {
  ResidualContact rc;
  rc.i = i;
  rc.j = j;
  rc.k = k;
  rc.branch_ref = reference_.cell.h() * (reference_.s[j] - reference_.s[i] + k.cast<double>());
  rc.delta0 = delta;
  rc.branch0 = rc.branch_ref;
  rc.rot0 = 0;
  return rc;
}

Vec3 ResidualSystem::Strain(const Eigen::VectorXd& x) const {
  Vec3 e = load_.strain;
  for (int a = 0; a < 3; ++a)
    if (strain_dof_[a] >= 0) e[a] = x[strain_dof_[a]];
  return e;
}

Vec2 ResidualSystem::Displacement(const Eigen::VectorXd& x, int i) const {
  Vec2 u = Vec2::Zero();
  for (int c = 0; c < 2; ++c)
    if (disk_dof_[3 * i + c] >= 0) u[c] = x[disk_dof_[3 * i + c]];
  return u;
}

double ResidualSystem::Rotation(const Eigen::VectorXd& x, int i) const {
  const int d = disk_dof_[3 * i + 2];
  return d >= 0 ? x[d] : 0.0;
}

Vec2 ResidualSystem::Branch(const Eigen::VectorXd& x, const ResidualContact& c) const {
  const Mat2 f = Mat2::Identity() - FromVec3(Strain(x));
  return f * c.branch_ref + Displacement(x, c.j) - Displacement(x, c.i);
}

const ResidualSystem::Pattern& ResidualSystem::FixedPattern() const {
  if (pattern_ && pattern_->num_contacts == contacts_.size()) return *pattern_;
  // Built column by column (the dofs are numbered disk by disk, the strain dofs last, so a
  // column's rows are in order when its disks are): a disk's dof column holds the dofs of the
  // disk and of its neighbours, then the strain dofs; a strain column every dof of a disk
  // with a contact, then the strain dofs. Every diagonal entry is present.
  auto pat = std::make_shared<Pattern>();
  const int n_disks = reference_.NumDisks();
  std::vector<int> strain_dofs;
  for (int a = 0; a < 3; ++a)
    if (strain_dof_[a] >= 0) strain_dofs.push_back(strain_dof_[a]);
  std::vector<std::vector<int>> neighbours(n_disks);
  for (const ResidualContact& c : contacts_) {
    neighbours[c.i].push_back(c.j);
    neighbours[c.j].push_back(c.i);
  }
  std::vector<char> in_contact(n_disks, 0);
  for (int i = 0; i < n_disks; ++i) {
    auto& nb = neighbours[i];
    if (nb.empty()) continue;
    in_contact[i] = 1;
    nb.push_back(i);
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
  }
  std::vector<int> outer(num_dofs_ + 1, 0), inner;
  inner.reserve(contacts_.size() * 40 + 4 * num_dofs_);
  auto append_disk_dofs = [&](int j) {
    for (int c = 0; c < 3; ++c)
      if (DiskDof(j, c) >= 0) inner.push_back(DiskDof(j, c));
  };
  int col = 0;
  for (int i = 0; i < n_disks; ++i)
    for (int c = 0; c < 3; ++c) {
      const int dof = DiskDof(i, c);
      if (dof < 0) continue;
      Require(dof == col, "ResidualSystem::FixedPattern: the disk dofs are not numbered in order");
      if (in_contact[i]) {
        for (int j : neighbours[i]) append_disk_dofs(j);
        inner.insert(inner.end(), strain_dofs.begin(), strain_dofs.end());
      } else {
        inner.push_back(dof);
      }
      outer[++col] = static_cast<int>(inner.size());
    }
  const size_t strain_start = inner.size();
  std::vector<int> strain_position(num_disk_dofs_, -1);  // a disk dof's row within a strain column
  for (int i = 0; i < n_disks; ++i)
    if (in_contact[i]) append_disk_dofs(i);
  for (size_t k = strain_start; k < inner.size(); ++k) strain_position[inner[k]] = static_cast<int>(k - strain_start);
  const int strain_rows_disks = static_cast<int>(inner.size() - strain_start);
  for (size_t a = 0; a < strain_dofs.size(); ++a) {
    if (a > 0) inner.insert(inner.end(), inner.begin() + strain_start, inner.begin() + strain_start + strain_rows_disks);
    inner.insert(inner.end(), strain_dofs.begin(), strain_dofs.end());
    outer[++col] = static_cast<int>(inner.size());
  }
  Require(col == num_dofs_, "ResidualSystem::FixedPattern: the strain dofs do not follow the disk dofs");
  const std::vector<double> zeros(inner.size(), 0.0);
  pat->matrix = Eigen::Map<const SparseMatrix>(num_dofs_, num_dofs_, static_cast<Eigen::Index>(inner.size()),
                                               outer.data(), inner.data(), zeros.data());
  // The position of (row, col) in the value array.
  auto slot = [&](int row, int column) {
    if (column >= num_disk_dofs_) {
      const int base = outer[column];
      if (row < num_disk_dofs_) return base + strain_position[row];
      return base + strain_rows_disks +
             static_cast<int>(std::find(strain_dofs.begin(), strain_dofs.end(), row) - strain_dofs.begin());
    }
    const int* lo = inner.data() + outer[column];
    const int* hi = inner.data() + outer[column + 1];
    return static_cast<int>(std::lower_bound(lo, hi, row) - inner.data());
  };
  // A contact's slots without searching each of its 81 entries: in the columns of disk e, the
  // rows of a neighbour d start at rows_before[e][rank of d among e's neighbours], d's dofs in
  // component order (dof_rank), then the strain dofs (strain_rank, after every neighbour).
  std::vector<std::vector<int>> rows_before(n_disks);
  for (int i = 0; i < n_disks; ++i) {
    rows_before[i].assign(neighbours[i].size() + 1, 0);
    for (size_t t = 0; t < neighbours[i].size(); ++t) {
      rows_before[i][t + 1] = rows_before[i][t];
      for (int c = 0; c < 3; ++c) rows_before[i][t + 1] += DiskDof(neighbours[i][t], c) >= 0;
    }
  }
  std::array<int, 3> strain_rank{-1, -1, -1};
  for (int a = 0, r = 0; a < 3; ++a)
    if (strain_dof_[a] >= 0) strain_rank[a] = r++;
  auto rank_of = [&](int e, int d) {
    const auto& nb = neighbours[e];
    return static_cast<int>(std::lower_bound(nb.begin(), nb.end(), d) - nb.begin());
  };
  pat->slots.assign(contacts_.size() * 81, -1);
  for (size_t ci = 0; ci < contacts_.size(); ++ci) {
    const ResidualContact& ct = contacts_[ci];
    const int disk[2] = {ct.i, ct.j};
    // rows_before of disk d within the columns of disk e (both of the contact)
    int before[2][2];
    for (int e = 0; e < 2; ++e)
      for (int d = 0; d < 2; ++d) before[e][d] = rows_before[disk[e]][rank_of(disk[e], disk[d])];
    // The contact's 9 dofs (its disks' components, then the strain), each looked up once, and
    // the rank of each disk dof among its disk's present ones.
    int dof[9], dof_rank[6];
    for (int q = 0; q < 9; ++q) dof[q] = q < 6 ? DiskDof(disk[q / 3], q % 3) : strain_dof_[q - 6];
    for (int e = 0; e < 2; ++e)
      for (int c = 0, r = 0; c < 3; ++c) {
        dof_rank[3 * e + c] = r;
        r += dof[3 * e + c] >= 0;
      }
    int* out = &pat->slots[81 * ci];
    for (int q = 0; q < 9; ++q) {
      const int row = dof[q];
      if (row < 0) continue;
      for (int s = 0; s < 9; ++s) {
        const int column = dof[s];
        if (column < 0) continue;
        if (s >= 6) {
          out[9 * q + s] = slot(row, column);
        } else if (q >= 6) {
          out[9 * q + s] = outer[column] + rows_before[disk[s / 3]].back() + strain_rank[q - 6];
        } else {
          out[9 * q + s] = outer[column] + before[s / 3][q / 3] + dof_rank[q];
        }
      }
    }
  }
  pat->strain_slots.fill(-1);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      if (strain_dof_[a] >= 0 && strain_dof_[b] >= 0) pat->strain_slots[3 * a + b] = slot(strain_dof_[a], strain_dof_[b]);
  pat->num_contacts = contacts_.size();
  pattern_ = std::move(pat);
  return *pattern_;
}

namespace {
// A contact's share of the disk diagonal blocks (ResidualOptions::disk_blocks): the entries
// of its block between dofs of one disk; of the block's symmetric part if `symmetrize`.
void AddContactDiskBlocks(const ResidualContact& c, const int (&dofs)[9], const Eigen::Matrix<double, 9, 9>& block,
                          bool symmetrize, std::vector<Eigen::Matrix3d>* blocks) {
  const int disk[6] = {c.i, c.i, c.i, c.j, c.j, c.j};
  for (int q = 0; q < 6; ++q)
    for (int s = 0; s < 6; ++s)
      if (dofs[q] >= 0 && dofs[s] >= 0 && disk[q] == disk[s])
        (*blocks)[disk[q]](q % 3, s % 3) += symmetrize ? 0.5 * (block(q, s) + block(s, q)) : block(q, s);
}
}  // namespace

std::vector<char> SameElementContacts(const Evaluation& ev, const std::vector<char>& mask_a,
                                      const std::vector<char>& mask_b) {
  Require(mask_a.size() == ev.contacts.size() && mask_b.size() == ev.contacts.size(),
          "SameElementContacts: the masks do not match the evaluation's contacts");
  std::vector<char> same(ev.contacts.size());
  for (size_t k = 0; k < same.size(); ++k) {
    const ContactEvaluation& ce = ev.contacts[k];
    same[k] = ce.active && (!ce.sliding || (mask_a[k] && mask_b[k]));
  }
  return same;
}

void ResidualSystem::AddDiskBlocks(const Eigen::VectorXd& x, const ResidualOptions& options,
                                   const std::vector<char>& skip, std::vector<Eigen::Matrix3d>* blocks) const {
  Require(skip.size() == contacts_.size() && blocks->size() == static_cast<size_t>(reference_.NumDisks()),
          "ResidualSystem::AddDiskBlocks: sizes do not match the system");
  const Vec3 e = Strain(x);
  ContactTerms t;
  for (size_t ci = 0; ci < contacts_.size(); ++ci) {
    if (skip[ci]) continue;
    const ResidualContact& c = contacts_[ci];
    EvaluateContact(ci, Motion(x, c.i), Motion(x, c.j), e, options, true, &t);
    if (!t.carries) continue;
    const int dofs[9] = {DiskDof(c.i, 0), DiskDof(c.i, 1), DiskDof(c.i, 2), DiskDof(c.j, 0), DiskDof(c.j, 1),
                         DiskDof(c.j, 2), -1, -1, -1};
    AddContactDiskBlocks(c, dofs, t.block, false, blocks);
  }
}

void ResidualSystem::EvaluateContact(size_t ci, const DiskMotion& mi, const DiskMotion& mj, const Vec3& e,
                                     const ResidualOptions& options, bool jacobian, ContactTerms* out) const {
  const Parameters& p = reference_.params;
  const auto& basis = Basis();
  const bool geometric = options.geometric;
  const bool stick = options.tangential == TangentialLaw::kStick;
  const bool frozen = options.thresholds != nullptr && !stick;
  const ResidualContact& c = contacts_[ci];
  const double ri = reference_.radius[c.i], rj = reference_.radius[c.j];
  const Vec2 b = (Mat2::Identity() - FromVec3(e)) * c.branch_ref + mj.u - mi.u;
  const ContactGeometry g = ComputeGeometry(b, ri, rj);
  const bool closed = g.overlap > 0;
  const bool stiff_side = options.stick_tangent && (*options.stick_tangent)[ci];
  // An open contact carries nothing, except the tangential spring of frozen thresholds.
  out->carries = closed || (frozen && (*options.thresholds)[ci] > 0);
  if (!out->carries) {
    if (!(stiff_side && jacobian)) return;
    // The stiff side of the opening kink: the normal stiffness of the closed contact.
    out->carries = true;
    out->eval = ContactEvaluation{};
    out->force = Vec2::Zero();
    out->branch = b;
    out->rows.setZero();
    const Mat29 db = BranchDerivative(basis, geometric ? c.branch_ref : b);
    const Mat29 df = g.n * Row9(-p.kn * g.n.transpose() * db);
    Mat99& jl = out->block;
    jl.setZero();
    jl.row(0) = df.row(0);
    jl.row(1) = df.row(1);
    jl.row(3) = -df.row(0);
    jl.row(4) = -df.row(1);
    for (int a = 0; a < 3; ++a) jl.row(6 + a) = (basis[a] * b).transpose() * df;
    if (options.symmetric) jl = (0.5 * (jl + jl.transpose())).eval();
    return;
  }
  ContactEvaluation& ce = out->eval;
  ce = ContactEvaluation{};
  ce.active = closed;
  const double fn = NormalForce(g.overlap, p.kn);
  const Vec2 w = b - c.branch0;
  const double rho = ri * mi.rotation + rj * mj.rotation - c.rot0;
  const double delta_trial = c.delta0 + w.dot(g.t) - rho;
  double ft;
  bool sliding = false;
  double sign = 0;
  if (stick) {
    ft = -p.kt * delta_trial;
    ce.delta = delta_trial;
  } else {
    const TangentialResult tr =
        frozen ? ReturnToLimit(delta_trial, (*options.thresholds)[ci], p.kt) : CoulombReturn(delta_trial, fn, p.kt, p.mu);
    ft = tr.ft;
    ce.delta = tr.delta;
    sliding = tr.sliding;
    sign = ft > 0 ? 1.0 : -1.0;
    ce.slip = delta_trial - tr.delta;
  }
  ce.fn = fn;
  ce.ft = ft;
  ce.sliding = sliding;
  const Vec2 f = fn * g.n + ft * g.t;  // force on j
  out->force = f;
  out->branch = b;
  Vec9& r_local = out->rows;
  r_local.segment<2>(0) = f;
  r_local[2] = ri * ft;
  r_local.segment<2>(3) = -f;
  r_local[5] = rj * ft;
  for (int a = 0; a < 3; ++a) r_local[6 + a] = f.dot(basis[a] * b);
  if (!jacobian) return;

  const Mat29 db = BranchDerivative(basis, geometric ? c.branch_ref : b);
  Row9 drho = Row9::Zero();
  drho[2] = ri;
  drho[5] = rj;
  const Row9 dfn = closed ? Row9(-p.kn * g.n.transpose() * db) : Row9::Zero();
  // d(w·t)/db = (1 − w·n/d) tᵀ, since dt/db = −n tᵀ/d.
  const double stretch = geometric ? 1.0 - w.dot(g.n) / g.distance : 1.0;
  const Row9 ddelta = stretch * g.t.transpose() * db - drho;
  const bool stick_element = stick || !sliding || stiff_side;
  // Sliding: dF_T = ±μ dF_N (Coulomb), or nothing (frozen threshold).
  const Row9 dft = stick_element ? Row9(-p.kt * ddelta) : frozen ? Row9::Zero() : Row9(sign * p.mu * dfn);
  Mat29 df = g.n * dfn + g.t * dft;
  if (geometric) {
    const Row9 dangle = g.t.transpose() * db / g.distance;  // dn = t·dangle, dt = −n·dangle
    df += (fn * g.t - ft * g.n) * dangle;
  }
  Mat99& jl = out->block;
  jl.row(0) = df.row(0);
  jl.row(1) = df.row(1);
  jl.row(2) = ri * dft;
  jl.row(3) = -df.row(0);
  jl.row(4) = -df.row(1);
  jl.row(5) = rj * dft;
  for (int a = 0; a < 3; ++a) {
    jl.row(6 + a) = (basis[a] * b).transpose() * df;
    if (geometric) jl.row(6 + a) += (basis[a] * f).transpose() * db;
  }
  if (options.symmetric) jl = (0.5 * (jl + jl.transpose())).eval();
}

void ResidualSystem::Evaluate(const Eigen::VectorXd& x, const ResidualOptions& options, Evaluation* out,
                              SparseMatrix* jacobian) const {
  const bool geometric = options.geometric;
  const bool frozen = options.thresholds != nullptr && options.tangential != TangentialLaw::kStick;
  Require(!frozen || options.thresholds->size() == contacts_.size(),
          "ResidualSystem::Evaluate: thresholds do not match the contacts");
  const Vec3 e = Strain(x);
  Vec3 ddet;
  const double det = DetDeformation(e, &ddet);
  const double area_ref = reference_.cell.Area();

  out->residual.setZero(num_dofs_);
  out->contacts.assign(contacts_.size(), ContactEvaluation{});
  out->n_active = out->n_sliding = 0;
  out->area = area_ref * det;
  Mat2 stress_sum = Mat2::Zero();  // Σ f ⊗ b

  const bool fixed = jacobian && options.fixed_pattern;
  const Pattern* pat = fixed ? &FixedPattern() : nullptr;
  double* values = nullptr;
  if (fixed) {
    // Zeros in the fixed pattern; a Jacobian that already has it keeps its storage.
    const SparseMatrix& m = pat->matrix;
    const bool same = jacobian->isCompressed() && jacobian->rows() == m.rows() && jacobian->cols() == m.cols() &&
                      jacobian->nonZeros() == m.nonZeros() &&
                      std::equal(m.outerIndexPtr(), m.outerIndexPtr() + m.cols() + 1, jacobian->outerIndexPtr()) &&
                      std::equal(m.innerIndexPtr(), m.innerIndexPtr() + m.nonZeros(), jacobian->innerIndexPtr());
    if (same)
      std::fill_n(jacobian->valuePtr(), jacobian->nonZeros(), 0.0);
    else
      *jacobian = m;
    values = jacobian->valuePtr();
  }
  std::vector<Eigen::Triplet<double>> triplets;
  if (jacobian && !fixed) triplets.reserve(contacts_.size() * 81 + 9);
  if (options.disk_blocks) options.disk_blocks->assign(reference_.NumDisks(), Eigen::Matrix3d::Zero());
  if (options.sym_disk_blocks) {
    Require(jacobian && options.sym_block_contacts && options.sym_block_contacts->size() == contacts_.size(),
            "ResidualSystem::Evaluate: sym_disk_blocks needs a Jacobian and sym_block_contacts for the contacts");
    options.sym_disk_blocks->assign(reference_.NumDisks(), Eigen::Matrix3d::Zero());
  }
  const bool blocks = jacobian != nullptr || options.disk_blocks != nullptr;

  ContactTerms t;
  for (size_t ci = 0; ci < contacts_.size(); ++ci) {
    const ResidualContact& c = contacts_[ci];
    EvaluateContact(ci, Motion(x, c.i), Motion(x, c.j), e, options, blocks, &t);
    if (!t.carries) continue;
    out->contacts[ci] = t.eval;
    out->n_active += t.eval.active;
    out->n_sliding += t.eval.sliding;
    stress_sum += t.force * t.branch.transpose();
    // Local vector q = (u_i, Δθ_i, u_j, Δθ_j, ε⃗) and the matching residual rows.
    const int dofs[9] = {DiskDof(c.i, 0), DiskDof(c.i, 1), DiskDof(c.i, 2), DiskDof(c.j, 0), DiskDof(c.j, 1),
                         DiskDof(c.j, 2), strain_dof_[0], strain_dof_[1], strain_dof_[2]};
    for (int q = 0; q < 9; ++q)
      if (dofs[q] >= 0) out->residual[dofs[q]] += t.rows[q];
    if (options.disk_blocks) AddContactDiskBlocks(c, dofs, t.block, false, options.disk_blocks);
    if (!jacobian) continue;
    if (options.sym_disk_blocks && (*options.sym_block_contacts)[ci])
      AddContactDiskBlocks(c, dofs, t.block, true, options.sym_disk_blocks);
    const Mat99& jl = t.block;
    if (fixed) {
      const int* slots = &pat->slots[81 * ci];
      for (int q = 0; q < 9; ++q)
        for (int s = 0; s < 9; ++s)
          if (slots[9 * q + s] >= 0) values[slots[9 * q + s]] += jl(q, s);
      continue;
    }
    for (int q = 0; q < 9; ++q) {
      if (dofs[q] < 0) continue;
      for (int s = 0; s < 9; ++s)
        if (dofs[s] >= 0 && jl(q, s) != 0.0) triplets.emplace_back(dofs[q], dofs[s], jl(q, s));
    }
  }

  for (size_t i = 0; i < load_.disk_offset.size(); ++i)
    for (int c = 0; c < 3; ++c)
      if (DiskDof(static_cast<int>(i), c) >= 0) out->residual[DiskDof(static_cast<int>(i), c)] -= load_.disk_offset[i][c];
  out->stress = ToVec3(stress_sum) / out->area;
  for (int a = 0; a < 3; ++a) {
    if (strain_dof_[a] < 0) continue;
    out->residual[strain_dof_[a]] -= out->area * load_.stress_target[a];
    if (jacobian && geometric)
      for (int b = 0; b < 3; ++b)
        if (strain_dof_[b] >= 0) {
          double v = -area_ref * load_.stress_target[a] * ddet[b];
          if (options.symmetric) v = 0.5 * (v - area_ref * load_.stress_target[b] * ddet[a]);
          if (fixed)
            values[pat->strain_slots[3 * a + b]] += v;
          else
            triplets.emplace_back(strain_dof_[a], strain_dof_[b], v);
        }
  }
  if (jacobian && !fixed) {
    jacobian->resize(num_dofs_, num_dofs_);
    jacobian->setFromTriplets(triplets.begin(), triplets.end());
    jacobian->makeCompressed();
  }
}

State ResidualSystem::ApplySolution(const Eigen::VectorXd& x, const ResidualOptions& options) const {
  Evaluation ev;
  Evaluate(x, options, &ev, nullptr);
  State st = reference_;
  const Mat2 def = Mat2::Identity() - FromVec3(Strain(x));
  st.cell = Cell(def * reference_.cell.h());
  const int n = st.NumDisks();
  for (int i = 0; i < n; ++i) {
    if (rattler_[i]) {
      st.s[i] = reference_.s[i];  // affine: r = (I − E)·r_ref
      continue;
    }
    st.s[i] = st.cell.ToReduced(def * r_ref_[i] + Displacement(x, i));
    st.theta[i] = reference_.theta[i] + Rotation(x, i);
  }
  // The explicit engine's integrator data (forces, stress, low parts of the positions) belong
  // to the positions it left; they are stale here.
  st.EraseExtra("dem.");
  std::fill(st.v.begin(), st.v.end(), Vec2::Zero());
  std::fill(st.omega.begin(), st.omega.end(), 0.0);
  st.cell_rate = Mat2::Zero();
  st.contacts.clear();
  for (size_t ci = 0; ci < contacts_.size(); ++ci) {
    const ContactEvaluation& ce = ev.contacts[ci];
    if (!ce.active) continue;
    Contact c;
    c.i = contacts_[ci].i;
    c.j = contacts_[ci].j;
    c.k = contacts_[ci].k;
    c.delta = ce.delta;
    c.fn = ce.fn;
    c.ft = ce.ft;
    c.sliding = ce.sliding;
    st.contacts.push_back(c);
  }
  // Contacts of rattlers are outside the system: re-evaluated on the new geometry.
  for (const Contact& c0 : reference_.contacts) {
    if (!rattler_[c0.i] && !rattler_[c0.j]) continue;
    Contact c = c0;
    granprobe::EvaluateContact(st, c);
    if (c.fn > 0) st.contacts.push_back(c);
  }
  WrapPositions(st);
  return st;
}

}  // namespace granprobe
