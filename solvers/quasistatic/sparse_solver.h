// Small interface over the SuiteSparse direct solvers used by the stiffness analysis and the
// quasistatic Newton solver (DESIGN.md §3, §5):
//   CholeskySolver — CHOLMOD supernodal LLᵀ of a symmetric positive-definite matrix,
//   LuSolver       — UMFPACK LU of a general square matrix (unsymmetric tangents; not used by
//                    the quasistatic solver since its semismooth sub-step was removed),
//   ComputeInertia — simplicial LDLᵀ pivots (counts of negative / zero pivots and where).
// The symbolic analysis (fill-reducing ordering, elimination tree) is computed once and reused
// as long as the sparsity pattern of the matrix does not change. Factorize/Solve return a
// status; a failed factorization is never turned into numbers.
#pragma once
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

namespace granprobe {

using SparseMatrix = Eigen::SparseMatrix<double>;  // column-major, int indices

enum class FactorStatus {
  kOk,
  kNotPositiveDefinite,  // Cholesky: a pivot ≤ 0 (column in FactorInfo::column)
  kSingular,             // LU: a zero pivot
  kFailure,              // out of memory, bad matrix, solver error
};
const char* ToString(FactorStatus status);

struct FactorInfo {
  FactorStatus status = FactorStatus::kFailure;
  int column = -1;       // original (unpermuted) column where the factorization failed, or −1
  std::string message;   // human-readable diagnosis
  bool reused_analysis = false;  // the symbolic analysis of the previous call was reused
  double analyze_seconds = 0;
  double factor_seconds = 0;
  bool ok() const { return status == FactorStatus::kOk; }
};

// CHOLMOD supernodal Cholesky. The matrix must be square and symmetric; only its upper
// triangle is read (store both triangles or the upper one): CHOLMOD then forms the permuted
// lower triangle it factors in one transpose, where the lower one takes two.
class CholeskySolver {
 public:
  // Fill-reducing ordering of the symbolic analysis. kDefault is CHOLMOD's choice (AMD, then
  // METIS if AMD fills badly); kMetis and kNestedDissection are nested dissections.
  enum class Ordering { kDefault, kAmd, kMetis, kNestedDissection };
  explicit CholeskySolver(Ordering ordering = Ordering::kDefault);
  ~CholeskySolver();
  CholeskySolver(const CholeskySolver&) = delete;
  CholeskySolver& operator=(const CholeskySolver&) = delete;

  FactorInfo Factorize(const SparseMatrix& a);
  // With pattern reuse on, the analysis is kept for every matrix whose pattern is within the
  // analyzed one (the matrix is factored with explicit zeros there), and a matrix with
  // entries outside it is analyzed on the union of the two patterns (same size): a sequence
  // of matrices whose patterns lose and regain a few entries (contacts opening and forming)
  // is analyzed once per new entry set instead of once per pattern. Off by default.
  void set_pattern_reuse(bool on) { pattern_reuse_ = on; }
  // Solves A·X = B (B: n×m). Returns false if there is no valid factorization.
  bool Solve(const Eigen::MatrixXd& b, Eigen::MatrixXd* x) const;
  // The same for one right-hand side, with CHOLMOD's solution and workspace kept between
  // calls (no allocation: the preconditioner of a Krylov iteration).
  bool SolveVector(const Eigen::VectorXd& b, Eigen::VectorXd* x) const;
  // The same with a single-precision copy of the factor (made at the first call after each
  // factorization; the arithmetic in double): the exact solve of a matrix within about 10⁻⁷
  // of A in relative terms, symmetric positive definite as A. A preconditioner: it moves half
  // the bytes of L per solve (1.9× faster than SolveVector on a 22 400-disk Hessian, 7 % on a
  // 5 600-disk one; docs/performance.md).
  bool PreconditionVector(const Eigen::VectorXd& b, Eigen::VectorXd* x) const;

  int analyses() const { return analyses_; }  // number of symbolic analyses so far
  std::size_t factor_nonzeros() const;       // nnz(L) of the current factor
  std::size_t peak_memory_bytes() const;     // CHOLMOD's peak memory usage
  bool supernodal() const;
  // Reciprocal condition estimate (min L_kk / max L_kk)² = min D / max D of the current factor.
  double rcond() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int analyses_ = 0;
  bool pattern_reuse_ = false;
};

// UMFPACK LU of a general square matrix, symbolic analysis reused for an unchanged pattern.
class LuSolver {
 public:
  LuSolver();
  ~LuSolver();
  LuSolver(const LuSolver&) = delete;
  LuSolver& operator=(const LuSolver&) = delete;

  FactorInfo Factorize(const SparseMatrix& a);
  bool Solve(const Eigen::MatrixXd& b, Eigen::MatrixXd* x) const;
  // Solves with the factors only (no iterative refinement on A): the cheap application of
  // the factorization as a preconditioner.
  bool SolveFactorsOnly(const Eigen::VectorXd& b, Eigen::VectorXd* x) const;
  int analyses() const { return analyses_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int analyses_ = 0;
};

// Sylvester inertia of a symmetric matrix from a simplicial LDLᵀ (CHOLMOD, fill-reducing
// ordering, no pivoting): pivots D_k with |D_k| ≤ zero_tolerance·max|D| (or non-finite)
// count as zero. `columns` lists the original columns of the zero and negative pivots
// (ascending), i.e. where the matrix fails to be positive definite.
struct Inertia {
  int positive = 0;
  int negative = 0;
  int zero = 0;
  std::vector<int> columns;
  bool ok = false;  // the LDLᵀ could be computed
  std::string message;
};
Inertia ComputeInertia(const SparseMatrix& a, double zero_tolerance = 1e-10);

}  // namespace granprobe
