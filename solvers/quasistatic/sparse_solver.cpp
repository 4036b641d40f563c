#include "solvers/quasistatic/sparse_solver.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>
#include <sstream>

#include <cholmod.h>
#include <umfpack.h>

namespace granprobe {

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A non-owning CHOLMOD view of compressed columns (sorted, packed, real, int indices).
cholmod_sparse CscView(size_t n, size_t nnz, const int* outer, const int* inner, const double* values, int stype) {
  cholmod_sparse s{};
  s.nrow = s.ncol = n;
  s.nzmax = nnz;
  s.p = const_cast<int*>(outer);
  s.i = const_cast<int*>(inner);
  s.nz = nullptr;
  s.x = const_cast<double*>(values);
  s.z = nullptr;
  s.stype = stype;
  s.itype = CHOLMOD_INT;
  s.xtype = CHOLMOD_REAL;
  s.dtype = CHOLMOD_DOUBLE;
  s.sorted = 1;
  s.packed = 1;
  return s;
}

// A non-owning CHOLMOD view of a square Eigen compressed column matrix.
cholmod_sparse View(const SparseMatrix& a, int stype) {
  return CscView(static_cast<size_t>(a.cols()), static_cast<size_t>(a.nonZeros()), a.outerIndexPtr(),
                 a.innerIndexPtr(), a.valuePtr(), stype);
}

struct Pattern {
  std::vector<int> outer, inner;
  bool Matches(const SparseMatrix& a) const {
    if (outer.size() != static_cast<size_t>(a.outerSize() + 1) || inner.size() != static_cast<size_t>(a.nonZeros()))
      return false;
    return std::equal(outer.begin(), outer.end(), a.outerIndexPtr()) &&
           std::equal(inner.begin(), inner.end(), a.innerIndexPtr());
  }
  void Store(const SparseMatrix& a) {
    outer.assign(a.outerIndexPtr(), a.outerIndexPtr() + a.outerSize() + 1);
    inner.assign(a.innerIndexPtr(), a.innerIndexPtr() + a.nonZeros());
  }
  // a's values at this pattern's entries into *values (0 where a has none); false if a has an
  // entry outside the pattern or another size. Both sorted by row within a column.
  bool Scatter(const SparseMatrix& a, std::vector<double>* values) const {
    if (outer.size() != static_cast<size_t>(a.outerSize() + 1)) return false;
    values->assign(inner.size(), 0.0);
    const int* ao = a.outerIndexPtr();
    const int* ai = a.innerIndexPtr();
    const double* ax = a.valuePtr();
    for (size_t c = 0; c + 1 < outer.size(); ++c) {
      int q = outer[c];
      for (int k = ao[c]; k < ao[c + 1]; ++k) {
        while (q < outer[c + 1] && inner[q] < ai[k]) ++q;
        if (q == outer[c + 1] || inner[q] != ai[k]) return false;
        (*values)[q++] = ax[k];
      }
    }
    return true;
  }
  // This pattern with a's entries added (same size).
  void Unite(const SparseMatrix& a) {
    std::vector<int> o(1, 0), in;
    in.reserve(inner.size() + static_cast<size_t>(a.nonZeros()) / 16);
    const int* ao = a.outerIndexPtr();
    const int* ai = a.innerIndexPtr();
    for (size_t c = 0; c + 1 < outer.size(); ++c) {
      std::set_union(inner.begin() + outer[c], inner.begin() + outer[c + 1], ai + ao[c], ai + ao[c + 1],
                     std::back_inserter(in));
      o.push_back(static_cast<int>(in.size()));
    }
    outer = std::move(o);
    inner = std::move(in);
  }
  // A CHOLMOD view of this pattern with `values`.
  cholmod_sparse View(const std::vector<double>& values, int stype) const {
    return CscView(outer.size() - 1, inner.size(), outer.data(), inner.data(), values.data(), stype);
  }
};

// A CHOLMOD view of a column-major rows × cols array (not owned).
cholmod_dense DenseView(const double* data, Eigen::Index rows, Eigen::Index cols) {
  cholmod_dense d{};
  d.nrow = rows;
  d.ncol = cols;
  d.nzmax = rows * cols;
  d.d = rows;
  d.x = const_cast<double*>(data);
  d.z = nullptr;
  d.xtype = CHOLMOD_REAL;
  d.dtype = CHOLMOD_DOUBLE;
  return d;
}

FactorInfo BadInput(const std::string& what) {
  FactorInfo info;
  info.status = FactorStatus::kFailure;
  info.message = what;
  return info;
}

}  // namespace

const char* ToString(FactorStatus status) {
  switch (status) {
    case FactorStatus::kOk: return "ok";
    case FactorStatus::kNotPositiveDefinite: return "not_positive_definite";
    case FactorStatus::kSingular: return "singular";
    case FactorStatus::kFailure: return "failure";
  }
  return "unknown";
}

// ---------------------------------------------------------------- CHOLMOD supernodal LLᵀ

namespace {

// y ← (L·Lᵀ)⁻¹ y for a supernodal factor, its blocks' values in `lx` (the layout of f.x, here
// in single precision) and the reciprocals of its diagonal in `inv_diag`; `work`: as many
// entries as the most rows below a diagonal block. Supernode s holds the columns super[s] … super[s+1]−1 of L at the rows
// s[pi[s]] … s[pi[s+1]−1] (its own columns first), column by column from px[s], the diagonal
// block lower triangular. The rows below the diagonal block are gathered into `work` once per
// supernode, and four columns are applied per pass over them.
void SupernodalSolve(const cholmod_factor& f, const float* lx, const double* inv_diag, double* y, double* work) {
  const int* super = static_cast<const int*>(f.super);
  const int* pi = static_cast<const int*>(f.pi);
  const int* px = static_cast<const int*>(f.px);
  const int* rows_all = static_cast<const int*>(f.s);
  const int nsuper = static_cast<int>(f.nsuper);
  double* t = work;
  for (int sn = 0; sn < nsuper; ++sn) {  // L·z = y
    const int k1 = super[sn], nc = super[sn + 1] - k1, nr = pi[sn + 1] - pi[sn], ne = nr - nc;
    const int* rows = rows_all + pi[sn] + nc;
    const float* blk = lx + px[sn];
    double* z = y + k1;
    for (int j = 0; j < nc; ++j) {
      const float* col = blk + static_cast<std::ptrdiff_t>(j) * nr;
      const double zj = (z[j] *= inv_diag[k1 + j]);
      for (int i = j + 1; i < nc; ++i) z[i] -= col[i] * zj;
    }
    std::fill(t, t + ne, 0.0);
    int j = 0;
    for (; j + 3 < nc; j += 4) {
      const float* c0 = blk + static_cast<std::ptrdiff_t>(j) * nr + nc;
      const float *c1 = c0 + nr, *c2 = c1 + nr, *c3 = c2 + nr;
      const double z0 = z[j], z1 = z[j + 1], z2 = z[j + 2], z3 = z[j + 3];
      for (int i = 0; i < ne; ++i) t[i] += (c0[i] * z0 + c1[i] * z1) + (c2[i] * z2 + c3[i] * z3);
    }
    for (; j < nc; ++j) {
      const float* c0 = blk + static_cast<std::ptrdiff_t>(j) * nr + nc;
      const double z0 = z[j];
      for (int i = 0; i < ne; ++i) t[i] += c0[i] * z0;
    }
    for (int i = 0; i < ne; ++i) y[rows[i]] -= t[i];
  }
  for (int sn = nsuper - 1; sn >= 0; --sn) {  // Lᵀ·x = z
    const int k1 = super[sn], nc = super[sn + 1] - k1, nr = pi[sn + 1] - pi[sn], ne = nr - nc;
    const int* rows = rows_all + pi[sn] + nc;
    const float* blk = lx + px[sn];
    double* z = y + k1;
    for (int i = 0; i < ne; ++i) t[i] = y[rows[i]];
    for (int j = 0; j < nc; ++j) {
      const float* col = blk + static_cast<std::ptrdiff_t>(j) * nr + nc;
      double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
      int i = 0;
      for (; i + 3 < ne; i += 4)
        s0 += col[i] * t[i], s1 += col[i + 1] * t[i + 1], s2 += col[i + 2] * t[i + 2], s3 += col[i + 3] * t[i + 3];
      for (; i < ne; ++i) s0 += col[i] * t[i];
      z[j] -= (s0 + s1) + (s2 + s3);
    }
    for (int j = nc - 1; j >= 0; --j) {
      const float* col = blk + static_cast<std::ptrdiff_t>(j) * nr;
      double sum = z[j];
      for (int i = j + 1; i < nc; ++i) sum -= col[i] * z[i];
      z[j] = sum * inv_diag[k1 + j];
    }
  }
}

}  // namespace

struct CholeskySolver::Impl {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  Pattern pattern;
  std::vector<double> scattered;  // a matrix on `pattern` (pattern reuse)
  bool valid = false;
  // SolveVector's solution and workspace (cholmod_solve2 reuses them).
  cholmod_dense* x = nullptr;
  cholmod_dense* y = nullptr;
  cholmod_dense* e = nullptr;
  // PreconditionVector: the factor's values in single precision and the reciprocals of its
  // diagonal, for the factorization numbered `single_of` (`factorizations` counts them).
  std::vector<float> single;
  std::vector<double> inv_diag, permuted, work;
  long factorizations = 0, single_of = -1;
  explicit Impl(Ordering ordering) {
    cholmod_start(&common);
    if (ordering != Ordering::kDefault) {
      common.nmethods = 1;
      common.method[0].ordering = ordering == Ordering::kAmd     ? CHOLMOD_AMD
                                  : ordering == Ordering::kMetis ? CHOLMOD_METIS
                                                                 : CHOLMOD_NESDIS;
      common.postorder = 1;
    }
    common.supernodal = CHOLMOD_SUPERNODAL;
    common.final_ll = 1;
    common.print = 0;
    common.error_handler = nullptr;
  }
  ~Impl() {
    if (factor) cholmod_free_factor(&factor, &common);
    for (cholmod_dense** d : {&x, &y, &e})
      if (*d) cholmod_free_dense(d, &common);
    cholmod_finish(&common);
  }
};

CholeskySolver::CholeskySolver(Ordering ordering) : impl_(std::make_unique<Impl>(ordering)) {}
CholeskySolver::~CholeskySolver() = default;

FactorInfo CholeskySolver::Factorize(const SparseMatrix& a) {
  if (a.rows() != a.cols() || a.rows() == 0) return BadInput("CholeskySolver: matrix must be square and non-empty");
  if (!a.isCompressed()) return BadInput("CholeskySolver: matrix must be compressed");
  Impl& m = *impl_;
  m.valid = false;
  FactorInfo info;
  cholmod_sparse view = View(a, 1);
  auto t0 = std::chrono::steady_clock::now();
  const bool same = m.factor && m.pattern.Matches(a);
  // Pattern reuse: a within the analyzed pattern is factored on it (explicit zeros).
  const bool within = !same && pattern_reuse_ && m.factor && m.pattern.Scatter(a, &m.scattered);
  if (within) view = m.pattern.View(m.scattered, 1);
  if (!same && !within) {
    // The union, unless it has grown a tenth beyond a (then a's own pattern, afresh).
    const bool unite = pattern_reuse_ && m.factor && m.pattern.outer.size() == static_cast<size_t>(a.outerSize() + 1) &&
                       static_cast<double>(m.pattern.inner.size()) <= 1.1 * static_cast<double>(a.nonZeros());
    if (m.factor) cholmod_free_factor(&m.factor, &m.common);
    if (unite) {
      m.pattern.Unite(a);
      if (!m.pattern.Scatter(a, &m.scattered)) return BadInput("CholeskySolver: pattern union failed");
      view = m.pattern.View(m.scattered, 1);
    } else {
      m.pattern.Store(a);
    }
    m.factor = cholmod_analyze(&view, &m.common);
    if (!m.factor || m.common.status < CHOLMOD_OK) {
      m.pattern = {};
      return BadInput("CHOLMOD analyze failed (status " + std::to_string(m.common.status) + ")");
    }
    ++analyses_;
  } else {
    info.reused_analysis = true;
  }
  info.analyze_seconds = Seconds(t0);
  t0 = std::chrono::steady_clock::now();
  const int ok = cholmod_factorize(&view, m.factor, &m.common);
  info.factor_seconds = Seconds(t0);
  if (m.common.status == CHOLMOD_NOT_POSDEF) {
    info.status = FactorStatus::kNotPositiveDefinite;
    const size_t minor = m.factor->minor;
    const int* perm = static_cast<const int*>(m.factor->Perm);
    info.column = (minor < m.factor->n && perm) ? perm[minor] : static_cast<int>(minor);
    std::ostringstream os;
    os << "matrix not positive definite: pivot " << minor << " of " << m.factor->n
       << " (original column " << info.column << ")";
    info.message = os.str();
    return info;
  }
  if (!ok || m.common.status < CHOLMOD_OK) {
    info.status = FactorStatus::kFailure;
    info.message = "CHOLMOD factorize failed (status " + std::to_string(m.common.status) + ")";
    return info;
  }
  m.valid = true;
  ++m.factorizations;
  info.status = FactorStatus::kOk;
  info.message = "ok";
  return info;
}

bool CholeskySolver::Solve(const Eigen::MatrixXd& b, Eigen::MatrixXd* x) const {
  const Impl& mc = *impl_;
  if (!mc.valid || b.rows() != static_cast<Eigen::Index>(mc.factor->n)) return false;
  Impl& m = const_cast<Impl&>(mc);
  cholmod_dense rhs = DenseView(b.data(), b.rows(), b.cols());
  cholmod_dense* sol = cholmod_solve(CHOLMOD_A, m.factor, &rhs, &m.common);
  if (!sol) return false;
  x->resize(b.rows(), b.cols());
  std::copy_n(static_cast<const double*>(sol->x), b.size(), x->data());
  cholmod_free_dense(&sol, &m.common);
  return true;
}

bool CholeskySolver::SolveVector(const Eigen::VectorXd& b, Eigen::VectorXd* x) const {
  const Impl& mc = *impl_;
  if (!mc.valid || b.size() != static_cast<Eigen::Index>(mc.factor->n)) return false;
  Impl& m = const_cast<Impl&>(mc);
  cholmod_dense rhs = DenseView(b.data(), b.size(), 1);
  if (!cholmod_solve2(CHOLMOD_A, m.factor, &rhs, nullptr, &m.x, nullptr, &m.y, &m.e, &m.common) || !m.x) return false;
  x->resize(b.size());
  std::copy_n(static_cast<const double*>(m.x->x), b.size(), x->data());
  return true;
}

bool CholeskySolver::PreconditionVector(const Eigen::VectorXd& b, Eigen::VectorXd* x) const {
  const Impl& mc = *impl_;
  if (!mc.valid || b.size() != static_cast<Eigen::Index>(mc.factor->n)) return false;
  Impl& m = const_cast<Impl&>(mc);
  const cholmod_factor& f = *m.factor;
  if (!f.is_super || !f.is_ll || f.xtype != CHOLMOD_REAL) return SolveVector(b, x);
  const Eigen::Index n = b.size();
  if (m.single_of != m.factorizations) {
    const double* lx = static_cast<const double*>(f.x);
    m.single.assign(lx, lx + f.xsize);
    m.inv_diag.resize(n);
    const int* super = static_cast<const int*>(f.super);
    const int* pi = static_cast<const int*>(f.pi);
    const int* px = static_cast<const int*>(f.px);
    int below = 0;
    for (size_t sn = 0; sn < f.nsuper; ++sn) {
      const int k1 = super[sn], nc = super[sn + 1] - k1, nr = pi[sn + 1] - pi[sn];
      below = std::max(below, nr - nc);
      for (int j = 0; j < nc; ++j) m.inv_diag[k1 + j] = 1.0 / lx[px[sn] + static_cast<std::ptrdiff_t>(j) * nr + j];
    }
    m.work.resize(below);
    m.single_of = m.factorizations;
  }
  // L·Lᵀ = P·A·Pᵀ, (P·b)_k = b[Perm[k]].
  const int* perm = static_cast<const int*>(f.Perm);
  m.permuted.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) m.permuted[k] = b[perm[k]];
  SupernodalSolve(f, m.single.data(), m.inv_diag.data(), m.permuted.data(), m.work.data());
  x->resize(n);
  for (Eigen::Index k = 0; k < n; ++k) (*x)[perm[k]] = m.permuted[k];
  return true;
}

std::size_t CholeskySolver::factor_nonzeros() const {
  const cholmod_factor* f = impl_->factor;
  if (!f) return 0;
  if (f->is_super) {
    // Supernodal: the row-index blocks of each supernode times its columns.
    const int* super = static_cast<const int*>(f->super);
    const int* pi = static_cast<const int*>(f->pi);
    std::size_t nnz = 0;
    for (size_t s = 0; s < f->nsuper; ++s) {
      const size_t ncols = super[s + 1] - super[s];
      const size_t nrows = pi[s + 1] - pi[s];
      nnz += ncols * nrows - ncols * (ncols - 1) / 2;
    }
    return nnz;
  }
  const int* colcount = static_cast<const int*>(f->ColCount);
  std::size_t nnz = 0;
  for (size_t k = 0; k < f->n; ++k) nnz += colcount[k];
  return nnz;
}

std::size_t CholeskySolver::peak_memory_bytes() const { return impl_->common.memory_usage; }
bool CholeskySolver::supernodal() const { return impl_->factor && impl_->factor->is_super; }
double CholeskySolver::rcond() const {
  if (!impl_->valid) return 0.0;
  return cholmod_rcond(impl_->factor, &impl_->common);
}

// ---------------------------------------------------------------- UMFPACK LU

struct LuSolver::Impl {
  void* symbolic = nullptr;
  void* numeric = nullptr;
  Pattern pattern;
  SparseMatrix matrix;  // UMFPACK's solve needs the matrix values
  double control[UMFPACK_CONTROL];
  double info[UMFPACK_INFO];
  Impl() { umfpack_di_defaults(control); }
  ~Impl() {
    if (numeric) umfpack_di_free_numeric(&numeric);
    if (symbolic) umfpack_di_free_symbolic(&symbolic);
  }
};

LuSolver::LuSolver() : impl_(std::make_unique<Impl>()) {}
LuSolver::~LuSolver() = default;

FactorInfo LuSolver::Factorize(const SparseMatrix& a) {
  if (a.rows() != a.cols() || a.rows() == 0) return BadInput("LuSolver: matrix must be square and non-empty");
  if (!a.isCompressed()) return BadInput("LuSolver: matrix must be compressed");
  Impl& m = *impl_;
  if (m.numeric) umfpack_di_free_numeric(&m.numeric);
  FactorInfo info;
  const int n = static_cast<int>(a.rows());
  auto t0 = std::chrono::steady_clock::now();
  if (!m.symbolic || !m.pattern.Matches(a)) {
    if (m.symbolic) umfpack_di_free_symbolic(&m.symbolic);
    const int st = umfpack_di_symbolic(n, n, a.outerIndexPtr(), a.innerIndexPtr(), a.valuePtr(), &m.symbolic,
                                       m.control, m.info);
    if (st != UMFPACK_OK) {
      m.symbolic = nullptr;
      m.pattern = {};
      return BadInput("UMFPACK symbolic failed (status " + std::to_string(st) + ")");
    }
    m.pattern.Store(a);
    ++analyses_;
  } else {
    info.reused_analysis = true;
  }
  info.analyze_seconds = Seconds(t0);
  t0 = std::chrono::steady_clock::now();
  const int st = umfpack_di_numeric(a.outerIndexPtr(), a.innerIndexPtr(), a.valuePtr(), m.symbolic, &m.numeric,
                                    m.control, m.info);
  info.factor_seconds = Seconds(t0);
  if (st == UMFPACK_WARNING_singular_matrix) {
    info.status = FactorStatus::kSingular;
    info.message = "matrix singular (UMFPACK: zero pivot)";
    umfpack_di_free_numeric(&m.numeric);
    m.numeric = nullptr;
    return info;
  }
  if (st != UMFPACK_OK) {
    info.status = FactorStatus::kFailure;
    info.message = "UMFPACK numeric failed (status " + std::to_string(st) + ")";
    if (m.numeric) umfpack_di_free_numeric(&m.numeric);
    m.numeric = nullptr;
    return info;
  }
  m.matrix = a;
  info.status = FactorStatus::kOk;
  info.message = "ok";
  return info;
}

bool LuSolver::Solve(const Eigen::MatrixXd& b, Eigen::MatrixXd* x) const {
  Impl& m = *impl_;
  if (!m.numeric || b.rows() != m.matrix.rows()) return false;
  x->resize(b.rows(), b.cols());
  for (Eigen::Index c = 0; c < b.cols(); ++c) {
    const int st = umfpack_di_solve(UMFPACK_A, m.matrix.outerIndexPtr(), m.matrix.innerIndexPtr(),
                                    m.matrix.valuePtr(), x->col(c).data(), b.col(c).data(), m.numeric, m.control,
                                    m.info);
    if (st != UMFPACK_OK) return false;
  }
  return true;
}

bool LuSolver::SolveFactorsOnly(const Eigen::VectorXd& b, Eigen::VectorXd* x) const {
  Impl& m = *impl_;
  if (!m.numeric || b.rows() != m.matrix.rows()) return false;
  x->resize(b.rows());
  double control[UMFPACK_CONTROL];
  std::copy_n(m.control, UMFPACK_CONTROL, control);
  control[UMFPACK_IRSTEP] = 0;
  const int st = umfpack_di_solve(UMFPACK_A, m.matrix.outerIndexPtr(), m.matrix.innerIndexPtr(), m.matrix.valuePtr(),
                                  x->data(), b.data(), m.numeric, control, m.info);
  return st == UMFPACK_OK;
}

// ---------------------------------------------------------------- inertia by LDLᵀ

namespace {
// One LDLᵀ attempt; returns false if CHOLMOD stopped at an exactly zero pivot (minor < n).
bool LdlPivots(const SparseMatrix& a, std::vector<double>* d, std::vector<int>* perm, std::string* error) {
  cholmod_common common;
  cholmod_start(&common);
  common.supernodal = CHOLMOD_SIMPLICIAL;
  common.final_ll = 0;
  common.print = 0;
  common.error_handler = nullptr;
  cholmod_sparse view = View(a, -1);
  cholmod_factor* f = cholmod_analyze(&view, &common);
  bool complete = false;
  if (!f) {
    *error = "CHOLMOD analyze failed";
  } else {
    cholmod_factorize(&view, f, &common);
    if (common.status < CHOLMOD_OK || f->is_super || f->is_ll || f->xtype != CHOLMOD_REAL) {
      *error = "CHOLMOD LDL' failed (status " + std::to_string(common.status) + ")";
    } else {
      const int* p = static_cast<const int*>(f->p);
      const int* pm = static_cast<const int*>(f->Perm);
      const double* lx = static_cast<const double*>(f->x);
      d->assign(f->n, 0.0);
      perm->assign(f->n, 0);
      for (size_t k = 0; k < f->n; ++k) {
        (*d)[k] = lx[p[k]];
        (*perm)[k] = pm ? pm[k] : static_cast<int>(k);
      }
      complete = f->minor >= f->n;
      error->clear();
    }
    cholmod_free_factor(&f, &common);
  }
  cholmod_finish(&common);
  return complete;
}
}  // namespace

Inertia ComputeInertia(const SparseMatrix& a, double zero_tolerance) {
  Inertia result;
  if (a.rows() != a.cols() || a.rows() == 0 || !a.isCompressed()) {
    result.message = "ComputeInertia: matrix must be square, non-empty and compressed";
    return result;
  }
  std::vector<double> d;
  std::vector<int> perm;
  std::string error;
  bool shifted = false;
  if (!LdlPivots(a, &d, &perm, &error)) {
    if (!error.empty()) {
      result.message = error;
      return result;
    }
    // An exactly zero pivot stops CHOLMOD's LDLᵀ: shift the diagonal by a fraction of the
    // zero threshold, which leaves negative pivots negative and makes zero ones tiny positive.
    const double shift = 0.1 * zero_tolerance * a.diagonal().cwiseAbs().maxCoeff();
    SparseMatrix id(a.rows(), a.cols());
    id.setIdentity();
    SparseMatrix b = a + shift * id;
    b.makeCompressed();
    shifted = true;
    if (!LdlPivots(b, &d, &perm, &error)) {
      result.message = error.empty() ? "CHOLMOD LDL' stopped at a zero pivot after a diagonal shift" : error;
      return result;
    }
  }
  double dmax = 0;
  for (double v : d)
    if (std::isfinite(v)) dmax = std::max(dmax, std::abs(v));
  for (size_t k = 0; k < d.size(); ++k) {
    if (!std::isfinite(d[k]) || std::abs(d[k]) <= zero_tolerance * dmax) {
      ++result.zero;
    } else if (d[k] < 0) {
      ++result.negative;
    } else {
      ++result.positive;
      continue;
    }
    result.columns.push_back(perm[k]);
  }
  std::sort(result.columns.begin(), result.columns.end());
  result.ok = true;
  std::ostringstream os;
  os << result.positive << " positive, " << result.negative << " negative, " << result.zero << " zero pivots";
  if (shifted) os << " (diagonal shifted by " << 0.1 * zero_tolerance << "·max|A_kk| to resolve exact zeros)";
  result.message = os.str();
  return result;
}

}  // namespace granprobe
