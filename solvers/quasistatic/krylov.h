// Internal to the quasistatic engine: right-preconditioned GMRES (no restart) in a weighted
// norm, for Newton systems solved with a factorization of a nearby matrix as preconditioner.
#pragma once
#include <cmath>

#include <Eigen/Dense>

#include "solvers/quasistatic/sparse_solver.h"

namespace granprobe::quasistatic {

// The Krylov basis and Hessenberg matrix of Gmres, kept between calls (no allocation).
struct GmresWorkspace {
  Eigen::MatrixXd v, z, h;
  Eigen::VectorXd cs, sn, g, zk, av, vk;
  // After a call that applied the preconditioner at least once, M⁻¹b = first_direction ·
  // z.col(0) (the preconditioned right-hand side: the direction of M itself); 0 otherwise.
  double first_direction = 0;
};

// Right-preconditioned GMRES (no restart) on W·A·dx = W·b, W = diag(w): the residual is
// measured in the weighted norm of the Newton residual (stress rows scaled by 1/A).
// `precond` applies M⁻¹ ≈ A⁻¹. Returns the iterations; *converged if |W(b − A dx)| ≤ tol·|W b|.
template <class Precond>
inline int Gmres(const SparseMatrix& a, const Eigen::VectorXd& b, const Eigen::VectorXd& w, const Precond& precond, double tol,
          int max_it, Eigen::VectorXd* x, bool* converged, GmresWorkspace* workspace = nullptr) {
  const int n = static_cast<int>(b.size());
  *converged = false;
  if (workspace) workspace->first_direction = 0;
  x->setZero(n);
  const Eigen::VectorXd wb = w.cwiseProduct(b);
  const double beta = wb.norm();
  if (beta == 0 || !std::isfinite(beta)) {
    *converged = beta == 0;
    return 0;
  }
  GmresWorkspace local;
  GmresWorkspace& ws = workspace ? *workspace : local;
  if (ws.v.rows() != n || ws.v.cols() != max_it + 1) ws.v.resize(n, max_it + 1), ws.z.resize(n, max_it);
  Eigen::MatrixXd& v = ws.v;
  Eigen::MatrixXd& z = ws.z;
  Eigen::MatrixXd& h = ws.h;
  h.setZero(max_it + 1, max_it);
  Eigen::VectorXd& cs = ws.cs;
  Eigen::VectorXd& sn = ws.sn;
  Eigen::VectorXd& g = ws.g;
  cs.setZero(max_it);
  sn.setZero(max_it);
  g.setZero(max_it + 1);
  v.col(0) = wb / beta;
  g[0] = beta;
  int k = 0;
  Eigen::VectorXd& zk = ws.zk;
  Eigen::VectorXd& av = ws.av;
  for (; k < max_it; ++k) {
    ws.vk = v.col(k).cwiseQuotient(w);
    if (!precond(ws.vk, &zk) || !zk.allFinite()) break;
    z.col(k) = zk;
    if (k == 0) ws.first_direction = beta;
    av.noalias() = a * zk;
    av.array() *= w.array();
    for (int i = 0; i <= k; ++i) {  // modified Gram–Schmidt
      h(i, k) = v.col(i).dot(av);
      av -= h(i, k) * v.col(i);
    }
    const double hnext = av.norm();
    h(k + 1, k) = hnext;
    if (hnext > 0) v.col(k + 1) = av / hnext;
    for (int i = 0; i < k; ++i) {  // previous Givens rotations
      const double t = cs[i] * h(i, k) + sn[i] * h(i + 1, k);
      h(i + 1, k) = -sn[i] * h(i, k) + cs[i] * h(i + 1, k);
      h(i, k) = t;
    }
    const double r = std::hypot(h(k, k), h(k + 1, k));
    cs[k] = r > 0 ? h(k, k) / r : 1.0;
    sn[k] = r > 0 ? h(k + 1, k) / r : 0.0;
    h(k, k) = r;
    h(k + 1, k) = 0;
    g[k + 1] = -sn[k] * g[k];
    g[k] = cs[k] * g[k];
    if (std::abs(g[k + 1]) <= tol * beta || hnext == 0) {
      ++k;
      *converged = std::abs(g[k]) <= tol * beta;
      break;
    }
  }
  if (k == 0) return 0;
  const Eigen::VectorXd y =
      h.topLeftCorner(k, k).triangularView<Eigen::Upper>().solve(g.head(k));
  *x = z.leftCols(k) * y;
  if (!x->allFinite()) {
    *converged = false;
    return k;
  }
  // The true residual (the recurrence can drift).
  const double rn = w.cwiseProduct(b - a * *x).norm();
  *converged = rn <= 10 * tol * beta;
  return k;
}

}  // namespace granprobe::quasistatic
