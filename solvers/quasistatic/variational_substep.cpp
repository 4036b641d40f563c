#include "solvers/quasistatic/variational_substep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <sstream>

#include <time.h>

#include <Eigen/Eigenvalues>

#include "solvers/quasistatic/krylov.h"
#include "src/model/error.h"

namespace granprobe::quasistatic {

namespace {

double ThreadCpu() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// Adds the CPU time since construction to a counter.
class CpuTimer {
 public:
  explicit CpuTimer(double* sink) : sink_(sink), t0_(ThreadCpu()) {}
  ~CpuTimer() { *sink_ += ThreadCpu() - t0_; }

 private:
  double* sink_;
  double t0_;
};

// Contacts on their Coulomb limit up to a relative margin (the trial beyond the cone by at
// most margin·limit): their sticking element, the stiffer side of the kink, is taken in the
// tangent. At the start of a sub-step the contacts that slid into the reference sit exactly
// on the limit, and rounding would otherwise decide their element.
// Likewise an open contact whose gap is below `gap` (length): the line search puts a disk
// that comes to rest against a neighbour with no force exactly there, and the closed side
// keeps the next step from pushing it into that neighbour.
std::vector<char> KinkMask(const ResidualSystem& sys, const Eigen::VectorXd& x, const Evaluation& ev, double margin,
                           double gap, int* count) {
  std::vector<char> mask(ev.contacts.size(), 0);
  *count = 0;
  const State& ref = sys.reference();
  for (size_t k = 0; k < mask.size(); ++k) {
    const ContactEvaluation& ce = ev.contacts[k];
    if (ce.active) {
      if (ce.sliding && std::abs(ce.slip) <= margin * std::abs(ce.delta)) mask[k] = 1, ++*count;
      continue;
    }
    const ResidualContact& c = sys.contacts()[k];
    if (ref.radius[c.i] + ref.radius[c.j] - sys.Branch(x, c).norm() > -gap) mask[k] = 1, ++*count;
  }
  return mask;
}

// Whether the symmetric 3×3 b − t·I is positive definite (its LDLᵀ pivots all positive).
bool ClearsFloor(const Eigen::Matrix3d& b, double t) {
  const double d0 = b(0, 0) - t;
  if (!(d0 > 0)) return false;
  const double l1 = b(1, 0) / d0, l2 = b(2, 0) / d0;
  const double d1 = b(1, 1) - t - l1 * b(1, 0);
  if (!(d1 > 0)) return false;
  const double m21 = b(2, 1) - l2 * b(1, 0);
  return b(2, 2) - t - l2 * b(2, 0) - m21 * m21 / d1 > 0;
}

// The shift Λ of the Hessian: every disk's diagonal block of H (`blocks`, per disk as
// ResidualOptions::disk_blocks gives them; 2×2 or 3×3 over its dofs, scaled by K_N
// and K_N·R²) gets its eigenvalues below `floor` (units of K_N) raised to it, along their
// eigenvectors only (a disk whose rotation is free keeps its translational stiffness).
// `weak` receives the disks with a mode of curvature below `weak_floor` that carries a
// residual above `force` (a mode with none, e.g. every rotation when μ = 0, is harmless).
struct Shift {
  std::vector<Eigen::Triplet<double>> entries;  // (dof, dof, value), symmetric
  int disks = 0;
  bool collective = false;  // with the collective shift of every disk (AddCollectiveShift)
};
Shift DiskShifts(const ResidualSystem& sys, const std::vector<Eigen::Matrix3d>& blocks, const Eigen::VectorXd& r,
                 double floor, double weak_floor, double force, std::vector<int>* weak) {
  const State& ref = sys.reference();
  const double root_kn = std::sqrt(ref.params.kn);
  Shift shift;
  weak->clear();
  for (int i = 0; i < ref.NumDisks(); ++i) {
    int dofs[3], comp[3], nd = 0;
    double scale[3];
    for (int c = 0; c < 3; ++c)
      if (sys.DiskDof(i, c) >= 0) {
        dofs[nd] = sys.DiskDof(i, c);
        comp[nd] = c;
        scale[nd] = root_kn * (c == 2 ? ref.radius[i] : 1.0);
        ++nd;
      }
    if (nd == 0) continue;
    Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (int p = 0; p < nd; ++p) {
      g[p] = r[dofs[p]] / scale[p] * root_kn;  // a force (moments divided by R)
      for (int q = 0; q < nd; ++q) b(p, q) = blocks[i](comp[p], comp[q]) / (scale[p] * scale[q]);
    }
    for (int p = nd; p < 3; ++p) b(p, p) = 1;  // padding
    // Most blocks are stiff: those whose every eigenvalue clears both floors (with a margin
    // far above the eigensolver's rounding) need no eigenvectors.
    if (ClearsFloor(b, std::max(floor, weak_floor) + 1e-10 * b.trace())) continue;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(b, Eigen::ComputeEigenvectors);
    Eigen::Matrix3d add = Eigen::Matrix3d::Zero();
    bool is_weak = false;
    for (int k = 0; k < 3; ++k) {
      const double lambda = std::isfinite(es.eigenvalues()[k]) ? es.eigenvalues()[k] : 0.0;
      const Eigen::Vector3d v = es.eigenvectors().col(k);
      if (lambda < weak_floor && std::abs(v.dot(g)) > force) is_weak = true;
      if (lambda < floor) add += (floor - lambda) * v * v.transpose();
    }
    if (is_weak) weak->push_back(i);
    if (add.isZero()) continue;
    ++shift.disks;
    for (int p = 0; p < nd; ++p)
      for (int q = 0; q < nd; ++q)
        if (add(p, q) != 0) shift.entries.emplace_back(dofs[p], dofs[q], add(p, q) * scale[p] * scale[q]);
  }
  return shift;
}

// A disk's shift raised by `level` (units of K_N) on all its dofs (a pivot that failed).
void RaiseShift(const ResidualSystem& sys, int i, double level, Shift* shift) {
  const State& ref = sys.reference();
  for (int c = 0; c < 3; ++c)
    if (sys.DiskDof(i, c) >= 0)
      shift->entries.emplace_back(sys.DiskDof(i, c), sys.DiskDof(i, c),
                                  level * ref.params.kn * (c == 2 ? ref.radius[i] * ref.radius[i] : 1.0));
}

// Adds the shift into m (its pattern has every diagonal and each disk's block).
void AddShiftInPlace(const Shift& shift, SparseMatrix* m) {
  for (const auto& t : shift.entries) m->coeffRef(t.row(), t.col()) += t.value();
}

SparseMatrix AddShift(SparseMatrix m, const Shift& shift) {
  AddShiftInPlace(shift, &m);
  return m;
}

// The collective shift of SolveSubstepVariational (a trust region, collective_shift_step):
// level k ≥ 0 shifts every disk by shift_floor·10^k (units of K_N); k < 0: none. A raise
// refactors; a step of at least 0.1 lowers it by one level in J at once, and in the factor
// from its next refactorization (the factor only preconditions: refactoring at each decay
// brought the soft mode back at every other iteration on the sheared lattice, and keeping
// the level for the rest of the sub-step made the Newton steps crawl at 1.8).
constexpr int kMaxCollectiveLevel = 6;  // as far as the all-disk ladder of a failed pivot
void AddCollectiveShift(const ResidualSystem& sys, int level, double floor, Shift* shift) {
  if (level < 0) return;
  shift->collective = true;
  const double value = floor * std::pow(10.0, level);
  for (int i = 0; i < sys.reference().NumDisks(); ++i) RaiseShift(sys, i, value, shift);
}

// The contacts of each disk (indices in sys.contacts()).
std::vector<std::vector<int>> ContactsOfDisks(const ResidualSystem& sys) {
  std::vector<std::vector<int>> out(sys.reference().NumDisks());
  const auto& cs = sys.contacts();
  for (size_t k = 0; k < cs.size(); ++k) {
    out[cs[k].i].push_back(static_cast<int>(k));
    out[cs[k].j].push_back(static_cast<int>(k));
  }
  return out;
}

// Local relaxation of disk i: its share of the frozen-threshold potential minimized over its
// own motion, the neighbours and the cell held at x — Newton on its 2 or 3 dofs (the contacts
// at a kink on their stiff side) with an exact line search on the local directional
// derivative. A weak disk (a near-mechanism: its contacts nearly all sliding, or too few of
// them) is what makes the global line search crawl: its predicted move is far outside the
// range where the global model holds. Relaxed first, it sits at a kink of one of its
// contacts, whose sticking element then gives it a stiffness. Writes the motion into x;
// returns the number of local iterations.
int RelaxDisk(const ResidualSystem& sys, int i, const std::vector<int>& contacts, const ResidualOptions& frozen, double kink_margin, double max_move, Eigen::VectorXd& x) {
  const State& ref = sys.reference();
  int dofs[3], nd = 0, comp[3];
  for (int c = 0; c < 3; ++c)
    if (sys.DiskDof(i, c) >= 0) dofs[nd] = sys.DiskDof(i, c), comp[nd++] = c;
  if (nd == 0 || contacts.empty()) return 0;
  const Vec3 e = sys.Strain(x);
  const DiskMotion start = sys.Motion(x, i);
  // Local gradient (and Hessian) at the disk's motion m.
  ContactTerms t;
  auto local = [&](const DiskMotion& m, Eigen::Vector3d* g, Eigen::Matrix3d* hess) {
    g->setZero();
    if (hess) hess->setZero();
    for (int ci : contacts) {
      const ResidualContact& c = sys.contacts()[ci];
      const bool first = c.i == i;
      const DiskMotion mi = first ? m : sys.Motion(x, c.i), mj = first ? sys.Motion(x, c.j) : m;
      sys.EvaluateContact(ci, mi, mj, e, frozen, hess != nullptr, &t);
      if (!t.carries) continue;
      const int off = first ? 0 : 3;
      for (int p = 0; p < nd; ++p) (*g)[p] += t.rows[off + comp[p]];
      if (hess) {
        const bool kink = t.eval.sliding && std::abs(t.eval.slip) <= kink_margin * std::abs(t.eval.delta);
        if (kink) {
          // The stiff side: the sticking element's tangential stiffness K_T·(∂δ/∂q)ᵀ(∂δ/∂q),
          // geometric terms aside (a local Newton model; the line search uses the exact
          // gradient). The frozen sliding element has none.
          const double r = ref.radius[i];
          const Vec2 tt(-t.branch.normalized().y(), t.branch.normalized().x());
          Eigen::Vector3d dd(first ? -tt.x() : tt.x(), first ? -tt.y() : tt.y(), -r);
          for (int p = 0; p < nd; ++p)
            for (int q = 0; q < nd; ++q) (*hess)(p, q) += ref.params.kt * dd[comp[p]] * dd[comp[q]];
        }
        for (int p = 0; p < nd; ++p)
          for (int q = 0; q < nd; ++q) (*hess)(p, q) += t.block(off + comp[p], off + comp[q]);
      }
    }
  };
  DiskMotion m = start;
  Eigen::Vector3d g, gt;
  Eigen::Matrix3d hess;
  local(m, &g, nullptr);
  const double g0 = g.head(nd).norm();
  int it = 0;
  for (; it < 20; ++it) {
    if (g.head(nd).norm() <= 1e-3 * g0 || g.head(nd).norm() == 0) break;
    local(m, &g, &hess);
    for (int p = 0; p < nd; ++p) hess(p, p) += 1e-6 * ref.params.kn * (comp[p] == 2 ? ref.radius[i] * ref.radius[i] : 1.0);
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d.head(nd) = hess.topLeftCorner(nd, nd).ldlt().solve(-g.head(nd));
    double slope0 = g.head(nd).dot(d.head(nd));
    if (!(slope0 < 0)) d.head(nd) = -g.head(nd) / ref.params.kn, slope0 = g.head(nd).dot(d.head(nd));
    auto moved = [&](double a) {
      DiskMotion n = m;
      for (int p = 0; p < nd; ++p) (comp[p] == 2 ? n.rotation : n.u[comp[p]]) += a * d[p];
      return n;
    };
    auto slope = [&](double a) {
      local(moved(a), &gt, nullptr);
      return gt.head(nd).dot(d.head(nd));
    };
    double dmax = 0;
    for (int p = 0; p < nd; ++p) dmax = std::max(dmax, std::abs(d[p]) * (comp[p] == 2 ? ref.radius[i] : 1.0));
    const double amax = dmax > 0 ? std::max(1.0, max_move / dmax) : 1.0;
    double lo = 0, slo = slope0, hi = 1, shi = slope(1);
    while (shi < 0 && hi < amax) lo = hi, slo = shi, hi = std::min(2 * hi, amax), shi = slope(hi);
    double a = hi;
    if (shi > 0) {
      for (int k = 0; k < 30; ++k) {
        a = (lo * shi - hi * slo) / (shi - slo);
        if (!(a > lo && a < hi)) a = 0.5 * (lo + hi);
        const double sa = slope(a);
        if (std::abs(sa) <= 1e-6 * std::abs(slope0)) break;
        if (sa < 0) lo = a, slo = sa; else hi = a, shi = sa;
        if (hi - lo <= 1e-9 * hi) break;
      }
    }
    m = moved(a);
    local(m, &g, nullptr);
  }
  for (int p = 0; p < nd; ++p) x[dofs[p]] = comp[p] == 2 ? m.rotation : m.u[comp[p]];
  return it;
}

// Contacts that slide at x (at_x) but stick after the step (at_step) take the stiff side
// in `mask` (kink consistency); returns how many changed.
int StiffenCrossedKinks(const Evaluation& at_x, const Evaluation& at_step, std::vector<char>* mask) {
  int flipped = 0;
  for (size_t k = 0; k < mask->size(); ++k)
    if (!(*mask)[k] && at_x.contacts[k].active && at_x.contacts[k].sliding && at_step.contacts[k].active &&
        !at_step.contacts[k].sliding)
      (*mask)[k] = 1, ++flipped;
  return flipped;
}

// The iteration stalls: its max residual no better than `ratio` (0.9) of its value 4
// iterations back, counting from entry `from` of the history (the last rebuild: a rebuilt
// system's residual, with its formed contacts at rest, starts where the old one converged).
bool Stalled(const std::vector<double>& history, size_t from, double ratio = 0.9) {
  const size_t n = history.size();
  return n >= from + 5 && history[n - 1] > ratio * history[n - 5];
}

struct LineSearchResult {
  double step = 0;
  int evaluations = 0;
};

// Exact line search on the directional derivative of the potential, φ'(a) = r(x + a·d)·d
// (r with Coulomb thresholds at x + a·d): expands while φ' < 0 at a = 1, 2, 4, … (up to
// max_step), then Illinois regula falsi on the bracket to |φ'(a)| ≤ c·|φ'(0)|. Returns the
// step and leaves the evaluation at x + step·d in `ev`.
LineSearchResult LineSearch(const ResidualSystem& sys, const Eigen::VectorXd& x, const Eigen::VectorXd& d,
                            const ResidualOptions& ro, double slope0, double max_step, int max_evaluations,
                            Evaluation* ev) {
  LineSearchResult out;
  const double tol = 0.1 * std::abs(slope0);
  auto slope = [&](double a) {
    ++out.evaluations;
    sys.Evaluate(x + a * d, ro, ev, nullptr);
    const double s = ev->residual.dot(d);
    return std::isfinite(s) ? s : std::numeric_limits<double>::infinity();
  };
  double a_lo = 0, s_lo = slope0;
  double a_hi = std::min(1.0, max_step), s_hi = slope(a_hi);
  while (s_hi < -tol && a_hi < max_step && out.evaluations < max_evaluations) {
    a_lo = a_hi, s_lo = s_hi;
    a_hi = std::min(2 * a_hi, max_step);
    s_hi = slope(a_hi);
  }
  if (s_hi <= tol) {
    out.step = a_hi;
    return out;  // ev holds x + a_hi·d
  }
  // Bracket [a_lo, a_hi] with φ'(a_lo) < 0 < φ'(a_hi).
  double a = a_hi, s = s_hi;
  int side = 0;
  while (out.evaluations < max_evaluations) {
    a = (a_lo * s_hi - a_hi * s_lo) / (s_hi - s_lo);
    if (!(a > a_lo && a < a_hi)) a = 0.5 * (a_lo + a_hi);
    s = slope(a);
    if (std::abs(s) <= tol) break;
    if (s < 0) {
      a_lo = a, s_lo = s;
      if (side == -1) s_hi *= 0.5;
      side = -1;
    } else {
      a_hi = a, s_hi = s;
      if (side == 1) s_lo *= 0.5;
      side = 1;
    }
    if (a_hi - a_lo <= 1e-3 * a_hi) break;
  }
  if (s > tol && a_lo > 0) {
    // Out of evaluations on the rising side: fall back to the last point of descent.
    a = a_lo;
    slope(a);
  } else if (s > tol) {
    a = 0;
    slope(a);
  }
  out.step = a;
  return out;
}

// The iteration's line search, timed. It runs on the exact residual (thresholds following
// F_N along the line), and then passes the Coulomb kinks of the coupled problem; with
// `frozen_thresholds` (a stalled iteration, a two-cycle between the frozen directions and
// the moving thresholds) on the frozen-threshold residual, the exact derivative of the
// convex Π_s along the line: each step then descends Π_s, and the thresholds update between
// steps (the fixed point of the successive approximations). Leaves the exact evaluation at
// the step in `ev`.
LineSearchResult SearchLine(const ResidualSystem& sys, const Eigen::VectorXd& x, const Eigen::VectorXd& d,
                            const ResidualOptions& exact, const std::vector<double>* frozen_thresholds, double slope0,
                            double max_step, Evaluation* ev, VariationalSolvers& ls) {
  CpuTimer timer(&ls.cpu_evaluate);
  ResidualOptions line = exact;
  if (frozen_thresholds) line.thresholds = frozen_thresholds;
  const LineSearchResult lsr = LineSearch(sys, x, d, line, slope0, max_step, 12, ev);
  if (frozen_thresholds) sys.Evaluate(x + lsr.step * d, exact, ev, nullptr);
  return lsr;
}

// Factors H + Λ (Λ = *shift) into ls.cholesky and records what the factor belongs to. A
// pivot that fails (a collective mechanism, or negative curvature beyond the floor) gets its
// disk's shift raised, ×100 up to 4 times; then every disk's, tenfold up to 6 times (a
// collective negative curvature, e.g. the geometric terms of many sliding contacts, as a
// trust region would), before the Hessian is called indefinite.
FactorInfo FactorShiftedHessian(const ResidualSystem& sys, std::uint64_t system_id, const SparseMatrix& h,
                                const std::vector<signed char>& elements, const QuasistaticOptions& o, Shift* shift,
                                VariationalSolvers& ls) {
  const State& ref = sys.reference();
  FactorInfo fi;
  for (int attempt = 0;; ++attempt) {
    {
      CpuTimer timer(&ls.cpu_factor);
      fi = ls.cholesky.Factorize(AddShift(h, *shift));
    }
    ++ls.factorizations;
    if (fi.ok() || fi.status != FactorStatus::kNotPositiveDefinite || attempt == 9) break;
    const std::vector<int> disks = DisksOfColumns(sys, {fi.column});
    if (o.verbosity >= 2)
      std::fprintf(stderr, "    factorization failed at column %d (disk %d): shift raised\n", fi.column,
                   disks.empty() ? -1 : disks[0]);
    if (fi.column < 0) break;
    if (attempt < 4) {
      const double level = o.shift_floor * std::pow(100.0, attempt + 1);
      for (int i : disks) RaiseShift(sys, i, level, shift);
      if (disks.empty()) shift->entries.emplace_back(fi.column, fi.column, level * ref.params.kn);
    } else {
      const double level = o.shift_floor * std::pow(10.0, attempt - 3);
      for (int i = 0; i < ref.NumDisks(); ++i) RaiseShift(sys, i, level, shift);
    }
  }
  ls.factor_valid = fi.ok();
  ls.factor_dofs = sys.num_dofs();
  ls.factor_rattlers = sys.rattler();
  ls.factor_stress = sys.load().stress_controlled;
  ls.factor_system = system_id;
  ls.factor_elements = elements;
  ls.factor_collective = shift->collective;
  ls.force_refactor = false;
  return fi;
}

// The element of each contact in H, as FactorReusable compares them: closed, sliding off its
// stiff side, on its stiff side (the kink mask).
std::vector<signed char> ContactElements(const Evaluation& eh, const std::vector<char>& mask) {
  std::vector<signed char> elements(eh.contacts.size());
  for (size_t k = 0; k < elements.size(); ++k) {
    const ContactEvaluation& ce = eh.contacts[k];
    elements[k] = static_cast<signed char>(ce.active | (ce.sliding && !mask[k]) << 1 | mask[k] << 2);
  }
  return elements;
}

// The kept factor serves iteration `it` of the sub-step: the same dof layout and, within the
// system it was computed for, at most max(refactor_changes_min, refactor_changes_fraction ×
// contacts) contact elements changed. A factor of another system of the same layout (the
// previous sub-step's) serves the sub-step's first iteration, whose loose solve from the
// predicted start it preconditions well enough; from the second iteration on
// (refactor_second_iteration) the factor is of this sub-step's own system, computed where
// the first Newton step put the sliding set — unless the inherited one preconditioned the
// first Newton system to its forcing term (η = 0.1 there) in one GMRES iteration
// (`first_krylov`: it is close to the tangent, as in an elastic sub-step; a factor computed
// where a whole contact family of a lattice slides has a collective soft mode instead). The
// rule counts iterations: after a rebuild at the first one, or without Newton directions
// (variational_newton false), it does not apply. Otherwise GMRES refactors when it fails or needs
// more than refactor_krylov_iterations.
bool FactorReusable(const VariationalSolvers& ls, const ResidualSystem& sys, std::uint64_t system_id,
                    const std::vector<signed char>& elements, int it, int first_krylov, const QuasistaticOptions& o) {
  if (!ls.factor_valid || ls.force_refactor || ls.factor_dofs != sys.num_dofs() || ls.factor_rattlers != sys.rattler() ||
      ls.factor_stress != sys.load().stress_controlled)
    return false;
  if (ls.factor_system != system_id) return !(o.refactor_second_iteration && it == 1 && first_krylov > 1);
  if (ls.factor_elements.size() != elements.size()) return true;
  int changes = 0;
  for (size_t k = 0; k < elements.size(); ++k) changes += elements[k] != ls.factor_elements[k];
  const int max_changes =
      std::max(o.refactor_changes_min, static_cast<int>(o.refactor_changes_fraction * static_cast<double>(elements.size())));
  return changes <= max_changes;
}

// The frozen-threshold direction (H + Λ)⁻¹(−r) by the kept factor: GMRES's first
// preconditioned vector when GMRES ran (`from_gmres`), else one solve; empty if that fails.
Eigen::VectorXd FrozenDirection(const VariationalSolvers& ls, const Eigen::VectorXd& rhs, bool from_gmres) {
  if (from_gmres && ls.gmres.first_direction > 0) return ls.gmres.first_direction * ls.gmres.z.col(0);
  Eigen::MatrixXd out;
  if (!ls.cholesky.Solve(rhs, &out)) return {};
  return out.col(0);
}

// The frozen-threshold Hessian at x: its disks' diagonal blocks always, H itself into *h when
// h is given (only when it is to be factored), the evaluation into *eh; and the shift Λ the
// blocks give (DiskShifts; the weak disks into *weak). Without h, the blocks are those of the
// tangent's evaluation (`tangent`, EvaluateTangent) plus those of the other contacts,
// evaluated alone; *eh is then not filled.
struct TangentBlocks {
  std::vector<Eigen::Matrix3d> blocks;  // of the symmetric part, over `contacts`
  std::vector<char> contacts;           // SameElementContacts of the two masks
};
Shift FrozenHessian(const ResidualSystem& sys, const Eigen::VectorXd& x, const ResidualOptions& frozen,
                    const Eigen::VectorXd& residual, const QuasistaticOptions& o, int collective_level,
                    VariationalSolvers& ls, const TangentBlocks* tangent, Evaluation* eh, SparseMatrix* h,
                    std::vector<int>* weak) {
  std::vector<Eigen::Matrix3d> blocks;
  {
    CpuTimer timer(&ls.cpu_assemble);
    if (h) {
      ResidualOptions with_blocks = frozen;
      with_blocks.disk_blocks = &blocks;
      sys.Evaluate(x, with_blocks, eh, h);
    } else {
      blocks = tangent->blocks;
      sys.AddDiskBlocks(x, frozen, tangent->contacts, &blocks);
    }
  }
  Shift shift = DiskShifts(sys, blocks, residual, o.shift_floor, o.relax_floor,
                           10 * o.tol * sys.reference().params.pressure, weak);
  AddCollectiveShift(sys, collective_level, o.shift_floor, &shift);
  return shift;
}

// The exact tangent at x into *eh and *jac (`tangent`: its kinks on the stiff side of its
// own mask), with the frozen-threshold Hessian's disk blocks of the contacts whose element
// is the same in both (the Hessian's kinks on `frozen_mask`), for FrozenHessian when the
// factor is kept.
TangentBlocks EvaluateTangent(const ResidualSystem& sys, const Eigen::VectorXd& x, const ResidualOptions& tangent,
                              const Evaluation& ev, const std::vector<char>& frozen_mask, VariationalSolvers& ls,
                              Evaluation* eh, SparseMatrix* jac) {
  TangentBlocks tb;
  tb.contacts = SameElementContacts(ev, frozen_mask, *tangent.stick_tangent);
  ResidualOptions with_blocks = tangent;
  with_blocks.sym_disk_blocks = &tb.blocks;
  with_blocks.sym_block_contacts = &tb.contacts;
  CpuTimer timer(&ls.cpu_assemble);
  sys.Evaluate(x, with_blocks, eh, jac);
  return tb;
}

// The result of a sub-step whose shifted Hessian could not be factored: `unstable` (not
// positive definite, naming the disk of the failed pivot) or `failure`.
SubstepResult FactorFailure(const ResidualSystem& sys, const FactorInfo& fi, int iterations, SubstepResult res) {
  const std::vector<int> disks = DisksOfColumns(sys, {fi.column});
  res.status = fi.status == FactorStatus::kNotPositiveDefinite ? StepSummary::Status::kUnstable
                                                               : StepSummary::Status::kFailure;
  std::ostringstream os;
  os << "the shifted frozen-threshold Hessian is not positive definite (" << fi.message << ")";
  if (!disks.empty()) os << " at disk " << disks[0];
  res.message = os.str();
  res.iterations = iterations;
  return res;
}

// The largest translation (d) and rotation (rad) of a disk between x and y (same layout).
struct Moves {
  double moved = 0, turned = 0;
};
Moves LargestMoves(const ResidualSystem& sys, const Eigen::VectorXd& x, const Eigen::VectorXd& y) {
  Moves m;
  for (int i = 0; i < sys.reference().NumDisks(); ++i)
    for (int c = 0; c < 3; ++c)
      if (const int q = sys.DiskDof(i, c); q >= 0) {
        double& largest = c == 2 ? m.turned : m.moved;
        largest = std::max(largest, std::abs(y[q] - x[q]));
      }
  return m;
}

// One Gauss–Seidel sweep of RelaxDisk over `disks` (neighbours and cell held), with the
// thresholds at *ev (stale ones would move the disks away from the Coulomb equilibrium that
// the iteration approaches); then the exact evaluation at the new x into *ev. Returns the
// local iterations.
int RelaxSweep(const ResidualSystem& sys, const std::vector<int>& disks, const std::vector<std::vector<int>>& of_disk,
               const ResidualOptions& exact, const QuasistaticOptions& o, Eigen::VectorXd& x, Evaluation* ev) {
  const std::vector<double> s = exact.thresholds ? *exact.thresholds : FrictionThresholds(*ev, sys.reference().params.mu);
  ResidualOptions local = exact;
  local.thresholds = &s;
  local.symmetric = true;
  int iterations = 0;
  for (int i : disks) iterations += RelaxDisk(sys, i, of_disk[i], local, o.kink_margin, o.max_displacement, x);
  sys.Evaluate(x, exact, ev, nullptr);
  return iterations;
}

// Weak disks relaxed locally after the global step, with the thresholds at the new iterate
// (RelaxSweep). Leaves the exact evaluation at the new x in *ev.
void RelaxWeakDisks(const ResidualSystem& sys, const std::vector<int>& weak, const ResidualOptions& exact,
                    const QuasistaticOptions& o, Eigen::VectorXd& x, Evaluation* ev, VariationalSolvers& ls) {
  CpuTimer timer(&ls.cpu_relax);
  const int local_iterations = RelaxSweep(sys, weak, ContactsOfDisks(sys), exact, o, x, ev);
  if (o.verbosity >= 2)
    std::fprintf(stderr, "      relaxed %zu weak disks (%d local iterations): residual %.3e\n", weak.size(),
                 local_iterations, Measure(sys, *ev, sys.reference().params.pressure).max);
}

// The disks whose force or moment residual exceeds `force` (at most max_disks, largest first).
constexpr int kMaxClusterDisks = 16;
std::vector<int> ResidualCluster(const ResidualSystem& sys, const Evaluation& ev, double force, int max_disks) {
  std::vector<std::pair<double, int>> big;
  for (int i = 0; i < sys.reference().NumDisks(); ++i) {
    if (sys.rattler()[i]) continue;
    if (const double di = DiskResidual(sys, ev.residual, i); di > force) big.emplace_back(-di, i);
  }
  std::sort(big.begin(), big.end());
  std::vector<int> out;
  for (size_t k = 0; k < big.size() && static_cast<int>(k) < max_disks; ++k) out.push_back(big[k].second);
  return out;
}

// The relaxation of a stalled iteration (stall_relax_sweeps): Gauss–Seidel over the disks
// that carry its residual — ResidualCluster above a tenth of the max residual (and above
// 0.3·tol), re-selected each sweep — each disk relaxed on its share of the potential with
// its neighbours and the cell held and the thresholds of the sweep's start (RelaxSweep), the
// thresholds updated between sweeps (the successive approximations, local). A stall of the
// global iteration is typically two or three weak disks (forces ~10⁻³ of the mean, their
// contacts near their kinks) whose global Newton steps overshoot into each other's kinks in
// turn; the local problem is small and its exact line searches pass the kinks. Kept (x and
// *ev updated) if it at least halves the max residual and no disk moved or turned (radians)
// more than max_displacement: the local problem holds the neighbours, so a disk that it
// carries further has left its cage through disks it does not see (on the 1.8 stop,
// translations of up to 8 d and rotations of up to 20 rad were proposed); returns whether
// it was kept.
bool RelaxStalledCluster(const ResidualSystem& sys, const ResidualOptions& exact, const QuasistaticOptions& o,
                         double max_residual, Eigen::VectorXd& x, Evaluation* ev, VariationalSolvers& ls) {
  const double pressure = sys.reference().params.pressure;
  const std::vector<std::vector<int>> of_disk = ContactsOfDisks(sys);
  CpuTimer timer(&ls.cpu_relax);
  Eigen::VectorXd y = x;
  Evaluation ey = *ev;
  int sweeps = 0, local = 0;
  for (; sweeps < o.stall_relax_sweeps; ++sweeps) {
    const std::vector<int> cluster =
        ResidualCluster(sys, ey, std::max(0.1 * max_residual, 0.3 * o.tol) * pressure, kMaxClusterDisks);
    if (cluster.empty()) break;
    local += RelaxSweep(sys, cluster, of_disk, exact, o, y, &ey);
  }
  const double after = Measure(sys, ey, pressure).max;
  const Moves m = LargestMoves(sys, x, y);
  // As the global line search bounds a step (every dof, rotations in radians).
  const bool kept = after <= 0.5 * max_residual && std::max(m.moved, m.turned) <= o.max_displacement;
  if (o.verbosity >= 2)
    std::fprintf(stderr, "      stalled: %d cluster sweeps (%d local iterations), residual %.3e -> %.3e, moved %.3e, turned %.3e: %s\n",
                 sweeps, local, max_residual, after, m.moved, m.turned, kept ? "kept" : "discarded");
  if (!kept) return false;
  x = std::move(y);
  *ev = std::move(ey);
  return true;
}

// The trust region of collective_shift_step after a line search that took `step` of its
// direction and moved the disks by `moved` (max norm), against the frozen-threshold
// direction's `frozen_length`. A direction far longer than the residual lets the iterate
// move (a Newton step takes about 1 of it, a frozen one 0.05–1) runs along a mode that H + Λ
// holds nearly free but the exact residual does not: e.g. every contact of a lattice's
// family sliding, their common slip against the disks' spins, a collective mode that the
// per-disk shift does not see. Every disk is then shifted, tenfold each time this repeats,
// and H refactored; a step of at least 0.1 lowers the level.
void UpdateCollectiveShift(double step, double moved, double frozen_length, const QuasistaticOptions& o, int* level,
                           SubstepResult* res, VariationalSolvers& ls) {
  if (step > 0 && step < o.collective_shift_step && moved < o.collective_shift_step * frozen_length &&
      *level < kMaxCollectiveLevel) {
    ++*level;
    ++res->collective_shifts;
    ls.force_refactor = true;
    if (o.verbosity >= 2)
      std::fprintf(stderr, "      step %.3g: every disk shifted by %.3g K_N\n", step,
                   o.shift_floor * std::pow(10.0, *level));
  } else if (*level >= 0 && step >= 0.1) {
    --*level;  // in J at once; in the factor from its next refactorization
  }
}

// Trace (verbosity 3): the contacts of disk i at an evaluation, with their kink mask.
void TraceDiskContacts(const ResidualSystem& sys, const Evaluation& ev, const std::vector<char>& mask, int i) {
  for (size_t k = 0; i >= 0 && k < sys.contacts().size(); ++k) {
    const ResidualContact& c = sys.contacts()[k];
    if (c.i != i && c.j != i) continue;
    const ContactEvaluation& ce = ev.contacts[k];
    std::fprintf(stderr, "      contact %d-%d: active %d, F_N %.4e, F_T %.4e, slip %.3e, delta %.3e, sliding %d, stiff side %d\n",
                 c.i, c.j, static_cast<int>(ce.active), ce.fn, ce.ft, ce.slip, ce.delta, static_cast<int>(ce.sliding),
                 static_cast<int>(mask[k]));
  }
}

// Inexact Newton forcing term (Eisenstat–Walker, choice 2): η = 0.9·(|r_k|/|r_k−1|)²,
// safeguarded, in [0.1·tol/|r|, 0.1] — no more accuracy than the last step to tol needs.
// `fixed` > 0 replaces the Eisenstat–Walker term (rebuild_forcing, the first system after a
// rebuild); the floor still applies.
double ForcingTerm(double residual, double prev_residual, double tol, double fixed, double* prev_eta) {
  double eta = 0.1;
  if (fixed > 0) {
    eta = fixed;
  } else if (prev_residual > 0) {
    eta = 0.9 * std::pow(residual / prev_residual, 2);
    if (0.9 * *prev_eta * *prev_eta > 0.1) eta = std::max(eta, 0.9 * *prev_eta * *prev_eta);
    eta = std::min(eta, 0.1);
  }
  eta = std::max(eta, std::min(0.1, 0.1 * tol / residual));
  *prev_eta = eta;
  return eta;
}

// One Newton system J·d = −r of an iteration: right-preconditioned GMRES by the kept factor
// (its single-precision copy when `single_precision`), the stress rows weighted by 1/A, to the
// forcing term; iterations counted and timed.
struct KrylovSolve {
  const Eigen::VectorXd& rhs;
  const Eigen::VectorXd& weights;
  double eta;
  int max_iterations;
  VariationalSolvers& ls;
  bool single_precision = false;
  int operator()(const SparseMatrix& j, Eigen::VectorXd* d, bool* ok) const {
    auto precond = [this](const Eigen::VectorXd& v, Eigen::VectorXd* z) {
      return single_precision ? ls.cholesky.PreconditionVector(v, z) : ls.cholesky.SolveVector(v, z);
    };
    CpuTimer timer(&ls.cpu_krylov);
    const int n = Gmres(j, rhs, weights, precond, eta, max_iterations, d, ok, &ls.gmres);
    ls.krylov_iterations += n;
    return n;
  }
};

// GMRES's weights: 1 on the disk rows, 1/A on the stress rows.
Eigen::VectorXd StressRowWeights(const ResidualSystem& sys, double area) {
  Eigen::VectorXd weights = Eigen::VectorXd::Ones(sys.num_dofs());
  for (int k = sys.num_disk_dofs(); k < sys.num_dofs(); ++k) weights[k] = 1.0 / area;
  return weights;
}

// The Newton direction of an iteration: J·d = −r by GMRES preconditioned by the factor.
// The shift of H's weak modes goes into J too: a disk whose contacts all slide has a zero
// rotation column in J (its moment changes only through normal forces), and its rotation
// is then arbitrary to first order; the shift keeps it at the size of the frozen-threshold
// step instead of letting GMRES make it large. When a kept factor (`reuse`) no longer
// preconditions well, H is assembled and refactored and the system solved again; a slow or
// failed solve has the next iteration refactor. Returns the factorization's outcome (kOk
// when none was needed); *d, *ok and *krylov are GMRES's.
FactorInfo NewtonDirection(const ResidualSystem& sys, std::uint64_t system_id, const Eigen::VectorXd& x,
                           const ResidualOptions& frozen, const std::vector<signed char>& elements,
                           const QuasistaticOptions& o, const KrylovSolve& solve, bool reuse, VariationalSolvers& ls,
                           Shift* shift, Evaluation* eh_frozen, SparseMatrix* h, SparseMatrix* jac, Eigen::VectorXd* d,
                           bool* ok, int* krylov) {
  FactorInfo fi;
  fi.status = FactorStatus::kOk;
  AddShiftInPlace(*shift, jac);
  *krylov = solve(*jac, d, ok);
  if (!*ok && reuse) {
    {
      CpuTimer timer(&ls.cpu_assemble);
      sys.Evaluate(x, frozen, eh_frozen, h);
    }
    fi = FactorShiftedHessian(sys, system_id, *h, elements, o, shift, ls);
    if (!fi.ok()) return fi;
    *krylov = solve(*jac, d, ok);
  }
  if (!*ok || *krylov > o.refactor_krylov_iterations) ls.force_refactor = true;
  return fi;
}

// Kink consistency of a stalled Newton iteration (its max residual no better than 0.9 of its
// value 4 iterations back): contacts near a kink cycle between their elements, each step
// overshooting into the other side. A contact that slides at x but sticks at x + d takes the
// sticking element in the tangent (exact_mask) and the direction is recomputed, until the
// elements agree with the side the step goes to (at most 3 times). Updates *d and *krylov.
void StiffenNewtonKinks(const ResidualSystem& sys, const Eigen::VectorXd& x, const ResidualOptions& exact,
                        const ResidualOptions& tangent, const Evaluation& ev, const Shift& shift, const KrylovSolve& solve,
                        int verbosity, std::vector<char>* exact_mask, Evaluation* eh, SparseMatrix* jac,
                        Eigen::VectorXd* d, int* krylov) {
  for (int pass = 0; pass < 3; ++pass) {
    Evaluation e1;
    sys.Evaluate(x + *d, exact, &e1, nullptr);
    const int flipped = StiffenCrossedKinks(ev, e1, exact_mask);
    if (verbosity >= 2) std::fprintf(stderr, "      newton kink consistency: %d contacts to the stiff side\n", flipped);
    if (flipped == 0) break;
    {
      CpuTimer timer(&solve.ls.cpu_assemble);
      sys.Evaluate(x, tangent, eh, jac);
    }
    AddShiftInPlace(shift, jac);
    Eigen::VectorXd d2;
    bool ok2 = false;
    *krylov = solve(*jac, &d2, &ok2);
    if (!ok2) break;
    *d = d2;
  }
}

// The Newton step when it is no descent direction of the potential (the non-associated
// tangent can make r·J⁻¹r negative): backtracked on the merit ½|W r|², for which it is a
// descent direction, while it decreases that merit. Returns the step taken (x and *ev
// updated), or 0 (nothing changed).
double NewtonOnMerit(const ResidualSystem& sys, const ResidualOptions& exact, double merit0, double pressure,
                     const Eigen::VectorXd& d, Eigen::VectorXd& x, Evaluation* ev, VariationalSolvers& ls) {
  Evaluation et;
  for (double a = 1; a >= 0.25; a *= 0.5) {
    {
      CpuTimer timer(&ls.cpu_evaluate);
      sys.Evaluate(x + a * d, exact, &et, nullptr);
    }
    if (Measure(sys, et, pressure).merit <= (1 - 2e-4 * a) * merit0) {
      x += a * d;
      *ev = std::move(et);
      return a;
    }
  }
  return 0;
}

// Kink consistency of a stalled frozen iteration (a two-cycle of frozen steps): a contact
// that slides at x has no tangential stiffness in H, but if the full step brings it back
// inside its cone the potential along the step has its sticking curvature, and the step
// overshoots — the line search then stops short, and the next step goes back. Such contacts
// take the stiff side (mask) and H is refactored, until the elements agree with the side
// the step goes to (at most 3 times). Updates *d, *h, *eh, *shift and *fi.
void StiffenFrozenKinks(const ResidualSystem& sys, std::uint64_t system_id, const Eigen::VectorXd& x,
                        const ResidualOptions& exact, const ResidualOptions& frozen, const std::vector<double>& s,
                        const Evaluation& ev, const Eigen::VectorXd& rhs, const std::vector<signed char>& elements,
                        const QuasistaticOptions& o, int collective_level, VariationalSolvers& ls,
                        std::vector<char>* mask, Evaluation* eh, SparseMatrix* h, Shift* shift, FactorInfo* fi,
                        Eigen::VectorXd* d) {
  ResidualOptions fz = exact;
  fz.thresholds = &s;
  for (int pass = 0; pass < 3; ++pass) {
    Evaluation e1;
    sys.Evaluate(x + *d, fz, &e1, nullptr);
    const int flipped = StiffenCrossedKinks(*eh, e1, mask);
    if (o.verbosity >= 2) std::fprintf(stderr, "      kink consistency: %d contacts to the stiff side\n", flipped);
    if (flipped == 0) break;
    std::vector<int> ignored;
    *shift = FrozenHessian(sys, x, frozen, ev.residual, o, collective_level, ls, nullptr, eh, h, &ignored);
    *fi = FactorShiftedHessian(sys, system_id, *h, elements, o, shift, ls);
    ls.force_refactor = true;  // the kept factor is not the one of the next iteration's elements
    Eigen::MatrixXd out;
    if (!fi->ok() || !ls.cholesky.Solve(rhs, &out)) break;
    *d = out.col(0);
  }
}

// At an iterate within tolerance: the contacts that formed (overlapping pairs not yet in the
// system) and the rattlers wedged or stuck between non-rattlers join the system (`rebuild`,
// at most kMaxStructuralChanges times per sub-step), and Newton goes on; otherwise the sub-step has converged.
// With frozen thresholds a changed contact set is a failure (the convex problem is on the
// start's contacts; *res says so). *separated receives the state at x with its rattlers
// separated when it was computed (empty otherwise), for the sub-step's result.
enum class AtTolerance { kConverged, kRebuilt, kFailed };
constexpr int kMaxStructuralChanges = 50;  // rebuilds per sub-step (CheckAtTolerance, EarlyContactCheck)

// A structural change: the rattlers `join` rejoin and the system is rebuilt with the contacts
// found (`rebuild` replaces *sys and maps x), then once more with the contacts the rejoined
// disks make.
template <class Rebuild>
void RebuildJoining(const std::unique_ptr<ResidualSystem>& sys, const Eigen::VectorXd& x, const std::vector<int>& join,
                    int min_contacts, Builder& builder, int* structural_changes, SubstepResult* res,
                    Rebuild&& rebuild) {
  ++*structural_changes;
  res->rejoined += static_cast<int>(join.size());
  rebuild(join);
  if (!join.empty()) {
    std::vector<int> ignored;
    if (AddFormedContacts(*sys, x, builder, &ignored, min_contacts) > 0) rebuild({});
  }
}

template <class Rebuild>
AtTolerance CheckAtTolerance(const std::unique_ptr<ResidualSystem>& sys, const Eigen::VectorXd& x,
                             const ResidualOptions& exact, const QuasistaticOptions& o, int min_contacts, double residual,
                             Builder& builder, int* structural_changes, SubstepResult* res, Rebuild&& rebuild,
                             std::optional<State>* separated) {
  const double pressure = sys->reference().params.pressure;
  std::vector<int> join;
  const int added = AddFormedContacts(*sys, x, builder, &join, min_contacts);
  separated->reset();
  if (join.empty()) {
    SeparateRattlers(separated->emplace(sys->ApplySolution(x, exact)), builder.rattler());
    join = StuckRattlers(**separated, builder.rattler(), 0.1 * o.tol * pressure);
  }
  if (!o.remove_rattlers) join.clear();
  if ((added > 0 || !join.empty()) && o.frozen_thresholds) {
    res->status = StepSummary::Status::kFailure;
    res->message = "frozen thresholds: the contact set changed (" + std::to_string(added) + " formed, " +
                   std::to_string(join.size()) + " disks rejoined); the convex problem is on the start's contacts";
    return AtTolerance::kFailed;
  }
  if ((added == 0 && join.empty()) || *structural_changes >= kMaxStructuralChanges) return AtTolerance::kConverged;
  if (o.verbosity >= 2)
    std::fprintf(stderr, "    structural change at residual %.3e: %d contacts formed, %zu disks rejoin%s%s\n", residual,
                 added, join.size(), join.empty() ? "" : ", the first ", join.empty() ? "" : std::to_string(join[0]).c_str());
  RebuildJoining(sys, x, join, min_contacts, builder, structural_changes, res, rebuild);
  return AtTolerance::kRebuilt;
}

// The contacts that formed, looked for once per system before the tolerance
// (early_contact_check, at an iterate with `residual` below early_contact_check × tol): they
// join the system (`rebuild`), so that the iterations converging again with them overlap the
// last ones. Rattlers rejoin at a converged iterate only (CheckAtTolerance). Returns whether
// the system was rebuilt.
template <class Rebuild>
bool EarlyContactCheck(const ResidualSystem& sys, const Eigen::VectorXd& x, const QuasistaticOptions& o,
                       int min_contacts, double residual, Builder& builder, int* structural_changes,
                       SubstepResult* res, Rebuild&& rebuild) {
  if (o.early_contact_check == 0 || o.frozen_thresholds || *structural_changes >= kMaxStructuralChanges) return false;
  std::vector<int> ignored;
  const int added = AddFormedContacts(sys, x, builder, &ignored, min_contacts);
  if (added == 0) return false;
  ++*structural_changes;
  ++res->early_rebuilds;
  if (o.verbosity >= 2) std::fprintf(stderr, "    early contact check at residual %.3e: %d contacts formed\n", residual, added);
  rebuild({});
  return true;
}

// The contact search of an iterate at which some disk has moved by more than
// contact_search_move since the last search: the pairs that overlap join the system, and so
// do the rattlers that a disk overlaps by more than kDeepOverlap of that move (`rebuild`, then
// the contacts of the rejoined disks); shallower overlaps of rattlers, their cage closing by
// a hair, are left to SeparateRattlers as at converged iterates. Returns whether the system
// was rebuilt.
constexpr double kDeepOverlap = 0.25;
template <class Rebuild>
bool MovedContactSearch(const std::unique_ptr<ResidualSystem>& sys, const Eigen::VectorXd& x,
                        const QuasistaticOptions& o, int min_contacts, Builder& builder, int* structural_changes,
                        SubstepResult* res, Rebuild&& rebuild) {
  std::vector<int> join;
  const int added = AddFormedContacts(*sys, x, builder, &join, min_contacts, kDeepOverlap * o.contact_search_move);
  if (!o.remove_rattlers) join.clear();
  if (added == 0 && join.empty()) return false;
  ++res->moved_searches;
  if (o.verbosity >= 2)
    std::fprintf(stderr, "    contact search after a move beyond %.3g d: %d contacts formed, %zu rattlers rejoin\n",
                 o.contact_search_move, added, join.size());
  RebuildJoining(sys, x, join, min_contacts, builder, structural_changes, res, rebuild);
  return true;
}

}  // namespace

namespace {

// One sub-step's iteration (SolveSubstepVariational): the system and its iterate, and what
// the iterations remember between them. Run is the loop; each other method is one step of an
// iteration. A step that ends the sub-step returns kStop, with the result in res_.
class SubstepIteration {
 public:
  SubstepIteration(const State& reference, const std::vector<bool>& rattler_in, const StepLoad& load,
                   const QuasistaticOptions& o, VariationalSolvers& ls, const SubstepGuess& guess);
  SubstepResult Run();

 private:
  enum class Next { kOn, kNextIteration, kConverged, kStop };
  // The frozen-threshold Hessian and the exact tangent at x_ (the kinks on their stiff side),
  // and the factor of H + Λ. Options point into the struct's own members: built in place.
  struct Linearization {
    std::vector<double> s;  // thresholds
    int kinks = 0;
    std::vector<char> mask;
    ResidualOptions frozen;
    std::vector<char> exact_mask;
    ResidualOptions tangent;
    Evaluation eh, eh_frozen;
    std::vector<signed char> elements;
    bool reuse = false;
    std::vector<int> weak;
    Shift shift;
    int shifted = 0;  // shift.disks before the direction's solves (the trace)
    FactorInfo fi;
  };
  struct Direction {
    Eigen::VectorXd rhs, d;
    double frozen_length = 0;  // of the frozen-threshold direction, over the disks' dofs
    int krylov = 0;
    bool newton = false, stalled = false;
  };

  void Rebuild(const std::vector<int>& join);
  auto Rebuilder() {
    return [this](const std::vector<int>& join) { Rebuild(join); };
  }
  Next TestIterate();
  bool RelaxIfStalled(int it);
  Next Linearize(int it, Linearization* lin);
  Next ChooseDirection(int it, Linearization& lin, Direction* dir);
  Next LineStep(int it, const Linearization& lin, const Direction& dir);

  const QuasistaticOptions& o_;
  VariationalSolvers& ls_;
  const double pressure_, kn_, mu_;
  const int min_contacts_;
  ResidualOptions exact_;
  Builder builder_;
  std::unique_ptr<ResidualSystem> sys_;
  std::uint64_t system_id_ = 0;
  Eigen::VectorXd x_;
  Evaluation ev_;
  // options.frozen_thresholds: the thresholds of the start, kept (the convex problem).
  std::vector<double> fixed_thresholds_;
  SubstepResult res_;
  Norms nm_;  // of the current iterate (TestIterate)
  size_t history_from_ = 0;
  bool early_checked_ = false;  // early_contact_check done for this system
  bool after_rebuild_ = false;  // the next Newton system is the first after a rebuild
  // The iterate of the last contact search (contact_search_move): the start's contacts are
  // those of the reference.
  Eigen::VectorXd x_searched_;
  int structural_changes_ = 0;
  std::optional<State> separated_;  // the converged iterate's state, rattlers separated
  double prev_residual_ = 0, prev_eta_ = 0.1;
  int last_cluster_ = -4;  // the iteration of the last stall relaxation
  int first_krylov_ = 0;  // GMRES iterations of the first Newton system (FactorReusable)
  // A shift of every disk after a line search that could take almost nothing of its
  // direction (collective_shift_step: a collective soft mode); its level (AddCollectiveShift).
  int collective_level_ = -1;
  SparseMatrix h_, jac_;
};

SubstepIteration::SubstepIteration(const State& reference, const std::vector<bool>& rattler_in, const StepLoad& load,
                                   const QuasistaticOptions& o, VariationalSolvers& ls, const SubstepGuess& guess)
    : o_(o),
      ls_(ls),
      pressure_(reference.params.pressure),
      kn_(reference.params.kn),
      mu_(reference.params.mu),
      min_contacts_(mu_ > 0 ? 2 : 3),
      builder_(reference, load, rattler_in, &ls.pair_candidates) {
  exact_.geometric = o.geometric;
  exact_.fixed_pattern = true;
  sys_ = builder_.Build();
  if (AddNearPairs(*sys_, o.contact_skin, builder_) > 0) sys_ = builder_.Build();
  system_id_ = ++ls.systems_built;
  x_ = Eigen::VectorXd::Zero(sys_->num_dofs());
  sys_->Evaluate(x_, exact_, &ev_, nullptr);
  if (o.frozen_thresholds) {
    fixed_thresholds_ = FrictionThresholds(ev_, mu_);
    exact_.thresholds = &fixed_thresholds_;
    sys_->Evaluate(x_, exact_, &ev_, nullptr);
  }
  // The start: the previous sub-step's increment extrapolated (PredictedStart), when there is one.
  if (const Eigen::VectorXd y = PredictedStart(*sys_, guess); y.size() == x_.size()) {
    x_ = y;
    sys_->Evaluate(x_, exact_, &ev_, nullptr);
  }
  x_searched_ = Eigen::VectorXd::Zero(sys_->num_dofs());
  // A factor with a collective shift is not inherited: its shift is not this sub-step's.
  if (ls.factor_collective) ls.force_refactor = true;
}

void SubstepIteration::Rebuild(const std::vector<int>& join) {
  for (int i : join) builder_.rattler()[i] = false;
  auto next = builder_.Build();
  x_ = MapUnknowns(*sys_, x_, *next);
  sys_ = std::move(next);
  system_id_ = ++ls_.systems_built;
  sys_->Evaluate(x_, exact_, &ev_, nullptr);
  history_from_ = res_.history.size();
  early_checked_ = false;
  x_searched_ = x_;
  after_rebuild_ = true;
}

SubstepResult SubstepIteration::Run() {
  bool converged = false;
  for (int it = 0; it <= o_.max_iterations; ++it) {
    const Next test = TestIterate();
    if (test == Next::kStop) return std::move(res_);
    if (test == Next::kNextIteration) continue;
    if (test == Next::kConverged) {
      converged = true;
      break;
    }
    if (it == o_.max_iterations) break;
    if (RelaxIfStalled(it)) continue;
    Linearization lin;
    if (Linearize(it, &lin) == Next::kStop) return std::move(res_);
    Direction dir;
    const Next chosen = ChooseDirection(it, lin, &dir);
    if (chosen == Next::kStop) return std::move(res_);
    if (chosen == Next::kNextIteration) continue;
    if (LineStep(it, lin, dir) == Next::kStop) return std::move(res_);
  }
  res_.residual = res_.history.back();
  if (!converged) {
    res_.status = StepSummary::Status::kNoConvergence;
    res_.message = "no convergence in " + std::to_string(o_.max_iterations) + " iterations (residual " +
                   FormatNumber(res_.residual) + ")";
    return std::move(res_);
  }
  FinishConvergedSubstep(*sys_, x_, ev_, exact_, builder_.rattler(), &res_, separated_ ? &*separated_ : nullptr);
  return std::move(res_);
}

// The iterate measured: unsound (kStop), the contact checks (a rebuild: kNextIteration), at
// the tolerance or its rounding floor (kConverged unless the contact set changed), or on.
SubstepIteration::Next SubstepIteration::TestIterate() {
  nm_ = Measure(*sys_, ev_, pressure_);
  res_.history.push_back(nm_.max);
  if (!IterateIsSound(*sys_, x_, nm_.max, o_.max_strain, &res_)) return Next::kStop;
  // The rounding floor: below 2·tol and no longer decreasing (K_N·ε_machine per contact).
  const bool at_floor = nm_.max < 2 * o_.tol && res_.history.size() >= 3 &&
                        nm_.max >= 0.5 * res_.history[res_.history.size() - 3];
  if (!early_checked_ && nm_.max < o_.early_contact_check * o_.tol && nm_.max >= o_.tol) {
    early_checked_ = true;
    if (EarlyContactCheck(*sys_, x_, o_, min_contacts_, nm_.max, builder_, &structural_changes_, &res_, Rebuilder()))
      return Next::kNextIteration;
  }
  if (nm_.max < o_.tol || at_floor) {
    const AtTolerance next = CheckAtTolerance(sys_, x_, exact_, o_, min_contacts_, nm_.max, builder_,
                                              &structural_changes_, &res_, Rebuilder(), &separated_);
    if (next == AtTolerance::kFailed) return Next::kStop;
    if (next == AtTolerance::kRebuilt) return Next::kNextIteration;
    return Next::kConverged;
  }
  return Next::kOn;
}

// A slow iteration first relaxes the disks that carry its residual (stall_relax_sweeps):
// true when it did (the iteration is over).
bool SubstepIteration::RelaxIfStalled(int it) {
  if (o_.stall_relax_sweeps <= 0 || !Stalled(res_.history, history_from_, o_.stall_relax_ratio) ||
      it < last_cluster_ + 4)
    return false;
  last_cluster_ = it;
  if (!RelaxStalledCluster(*sys_, exact_, o_, nm_.max, x_, &ev_, ls_)) return false;
  ++res_.stall_relaxations;
  res_.iterations = it + 1;
  return true;
}

SubstepIteration::Next SubstepIteration::Linearize(int it, Linearization* lin) {
  lin->s = o_.frozen_thresholds ? fixed_thresholds_ : FrictionThresholds(ev_, mu_);
  lin->mask = KinkMask(*sys_, x_, ev_, o_.kink_margin, 1e-2 * pressure_ / kn_, &lin->kinks);
  if (o_.verbosity >= 3) TraceDiskContacts(*sys_, ev_, lin->mask, nm_.worst_disk);
  lin->frozen = exact_;
  lin->frozen.thresholds = &lin->s;
  lin->frozen.symmetric = true;
  lin->frozen.stick_tangent = &lin->mask;
  // The exact tangent takes the stiff side only where rounding decides (contacts that slid
  // into the reference sit on their limit to the last bit): elsewhere it is the derivative,
  // and Newton converges quadratically once the sliding set is right.
  int exact_kinks = 0;
  lin->exact_mask = KinkMask(*sys_, x_, ev_, 1e-12, 0.0, &exact_kinks);
  lin->tangent = exact_;
  lin->tangent.stick_tangent = &lin->exact_mask;
  const TangentBlocks tangent_blocks = EvaluateTangent(*sys_, x_, lin->tangent, ev_, lin->mask, ls_, &lin->eh, &jac_);
  // The element of each contact in H: a factor of the same system with few changes is kept.
  lin->elements = ContactElements(lin->eh, lin->mask);
  lin->reuse = FactorReusable(ls_, *sys_, system_id_, lin->elements, it, first_krylov_, o_);
  // H itself only when it is factored; its disks' diagonal blocks (the shift) always.
  lin->shift = FrozenHessian(*sys_, x_, lin->frozen, ev_.residual, o_, collective_level_, ls_, &tangent_blocks,
                             &lin->eh_frozen, lin->reuse ? nullptr : &h_, &lin->weak);
  lin->shifted = lin->shift.disks;
  lin->fi.status = FactorStatus::kOk;
  if (!lin->reuse) lin->fi = FactorShiftedHessian(*sys_, system_id_, h_, lin->elements, o_, &lin->shift, ls_);
  if (!lin->fi.ok()) {
    res_ = FactorFailure(*sys_, lin->fi, it, std::move(res_));
    return Next::kStop;
  }
  return Next::kOn;
}

// Direction: Newton on the exact residual, preconditioned by the factor; the frozen-threshold
// direction if that is no descent direction of the potential. kNextIteration: a Newton step
// on the merit was taken instead.
SubstepIteration::Next SubstepIteration::ChooseDirection(int it, Linearization& lin, Direction* dir) {
  dir->rhs = -ev_.residual;
  const Eigen::VectorXd& rhs = dir->rhs;
  Eigen::VectorXd& d = dir->d;
  const Eigen::VectorXd weights = StressRowWeights(*sys_, ev_.area);
  if (o_.variational_newton) {
    // After a rebuild (contacts formed, rattlers rejoined at a converged iterate) the
    // residual is the new contacts' forces, local, and the Newton step their elastic
    // response: solved tightly, it lands near the tolerance in one step.
    const double fixed = after_rebuild_ ? o_.rebuild_forcing : 0.0;
    after_rebuild_ = false;
    const bool single = static_cast<double>(ls_.cholesky.factor_nonzeros()) > o_.single_precision_factor_nonzeros;
    const KrylovSolve solve{rhs, weights, ForcingTerm(nm_.max, prev_residual_, o_.tol, fixed, &prev_eta_),
                            o_.max_krylov_iterations, ls_, single};
    bool gmres_ok = false;
    lin.fi = NewtonDirection(*sys_, system_id_, x_, lin.frozen, lin.elements, o_, solve, lin.reuse, ls_, &lin.shift,
                             &lin.eh_frozen, &h_, &jac_, &d, &gmres_ok, &dir->krylov);
    if (!lin.fi.ok()) {
      res_ = FactorFailure(*sys_, lin.fi, it, std::move(res_));
      return Next::kStop;
    }
    if (it == 0) first_krylov_ = gmres_ok ? dir->krylov : o_.max_krylov_iterations;
    if (gmres_ok && Stalled(res_.history, history_from_))
      StiffenNewtonKinks(*sys_, x_, exact_, lin.tangent, ev_, lin.shift, solve, o_.verbosity, &lin.exact_mask, &lin.eh,
                         &jac_, &d, &dir->krylov);
  }
  // The frozen-threshold direction: a descent direction of the potential (H + Λ is positive
  // definite), and the yardstick of the Newton direction, which the non-associated tangent
  // can make arbitrarily long (it may be singular where H is not: a disk pair whose mode only
  // the μ-coupling drives).
  const Eigen::VectorXd d_frozen = FrozenDirection(ls_, rhs, dir->krylov > 0);
  if (d_frozen.size() == 0) {
    res_.status = StepSummary::Status::kFailure;
    res_.message = "Cholesky solve failed";
    return Next::kStop;
  }
  const int nd = sys_->num_disk_dofs();
  const double frozen_length = d_frozen.head(nd).cwiseAbs().maxCoeff();
  // The GMRES iterate (converged or not) minimizes the linearized residual over a space
  // that contains the frozen direction: it is used if it descends and is not too long.
  const bool newton_ok = dir->krylov > 0 && d.allFinite() &&
                         d.head(nd).cwiseAbs().maxCoeff() <= o_.newton_length_ratio * frozen_length;
  dir->newton = newton_ok && ev_.residual.dot(d) < 0;
  if (newton_ok && !dir->newton) {
    // Not a descent direction of the potential: the Newton step on the merit, if it
    // decreases it; otherwise the frozen direction.
    if (const double a = NewtonOnMerit(*sys_, exact_, nm_.merit, pressure_, d, x_, &ev_, ls_); a > 0) {
      if (o_.verbosity >= 2)
        std::fprintf(stderr, "    it %d: residual %.3e, sliding %d, newton on the merit (%d krylov), step %.3g\n", it,
                     nm_.max, lin.eh.n_sliding, dir->krylov, a);
      res_.iterations = it + 1;
      prev_residual_ = nm_.max;
      return Next::kNextIteration;
    }
  }
  if (!dir->newton && o_.verbosity >= 3 && dir->krylov > 0)
    std::fprintf(stderr, "      newton rejected: finite %d, r.d %.3e, length ratio %.3e\n", (int)d.allFinite(),
                 ev_.residual.dot(d), d.head(nd).cwiseAbs().maxCoeff() / frozen_length);
  if (!dir->newton) d = d_frozen;
  // A stalled frozen iteration (a two-cycle of frozen steps) gets consistent kinks and a
  // line search on Π_s (LineStep): a descent step of the convex problem.
  dir->stalled = !dir->newton && Stalled(res_.history, history_from_);
  if (dir->stalled) {
    StiffenFrozenKinks(*sys_, system_id_, x_, exact_, lin.frozen, lin.s, ev_, rhs, lin.elements, o_, collective_level_,
                       ls_, &lin.mask, &lin.eh, &h_, &lin.shift, &lin.fi, &d);
    if (!lin.fi.ok()) {
      res_ = FactorFailure(*sys_, lin.fi, it, std::move(res_));
      return Next::kStop;
    }
  }
  dir->frozen_length = frozen_length;
  return Next::kOn;
}

// The line search along the direction, the step, and what follows a move: the weak disks
// relaxed, the contact search after a large move.
SubstepIteration::Next SubstepIteration::LineStep(int it, const Linearization& lin, const Direction& dir) {
  const Eigen::VectorXd& d = dir.d;
  const int nd = sys_->num_disk_dofs();
  ++res_.linear_solves;
  const double slope0 = ev_.residual.dot(d);
  const double max_step = o_.max_displacement / std::max(1e-300, d.head(nd).cwiseAbs().maxCoeff());
  const LineSearchResult lsr = SearchLine(*sys_, x_, d, exact_, dir.stalled ? &lin.s : nullptr, slope0,
                                          std::min(o_.max_step, max_step), &ev_, ls_);
  if (o_.verbosity >= 2)
    std::fprintf(stderr,
                 "    it %d: residual %.3e (disk %d), sliding %d, kinks %d, shifted %d, %s (%d krylov), step %.4g (%d evals)\n",
                 it, nm_.max, nm_.worst_disk, lin.eh.n_sliding, lin.kinks, lin.shifted,
                 dir.newton ? "newton" : dir.stalled ? "frozen, frozen line" : "frozen", dir.krylov, lsr.step,
                 lsr.evaluations);
  res_.iterations = it + 1;
  prev_residual_ = nm_.max;
  UpdateCollectiveShift(lsr.step, lsr.step * d.head(nd).cwiseAbs().maxCoeff(), dir.frozen_length, o_, &collective_level_,
                        &res_, ls_);
  if (lsr.step == 0) {
    res_.status = StepSummary::Status::kNoConvergence;
    res_.message = "line search found no descent at residual " + FormatNumber(nm_.max);
    return Next::kStop;
  }
  x_ += lsr.step * d;
  if (!lin.weak.empty() && o_.relax_floor > 0) RelaxWeakDisks(*sys_, lin.weak, exact_, o_, x_, &ev_, ls_);
  if (o_.contact_search_move > 0 && !o_.frozen_thresholds && structural_changes_ < kMaxStructuralChanges &&
      LargestMoves(*sys_, x_, x_searched_).moved > o_.contact_search_move) {
    // x_searched_ = x_: by the rebuild, or here when nothing was found.
    if (!MovedContactSearch(sys_, x_, o_, min_contacts_, builder_, &structural_changes_, &res_, Rebuilder()))
      x_searched_ = x_;
  }
  return Next::kOn;
}

}  // namespace

SubstepResult SolveSubstepVariational(const State& reference, const std::vector<bool>& rattler_in, const StepLoad& load,
                                      const QuasistaticOptions& o, VariationalSolvers& ls, const SubstepGuess& guess) {
  return SubstepIteration(reference, rattler_in, load, o, ls, guess).Run();
}

}  // namespace granprobe::quasistatic
