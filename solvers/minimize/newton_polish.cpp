#include "solvers/minimize/newton_polish.h"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "src/model/error.h"
#include "src/model/observables.h"

namespace granprobe {

void PolishOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* what) {
    std::ostringstream m;
    m << "PolishOptions::" << field << " = " << v << ": must be " << what;
    throw InputError(m.str());
  };
  if (!(tol > 0)) fail("tol", tol, "> 0");
  if (max_iterations < 1) fail("max_iterations", max_iterations, ">= 1");
  if (max_rounds < 1) fail("max_rounds", max_rounds, ">= 1");
}

std::vector<bool> FindProblemRattlers(const EnthalpyProblem& problem) {
  State st;
  st.params.mu = 0.0;
  st.Resize(problem.NumDisks());
  st.contacts.reserve(problem.active_pairs().size());
  for (const auto& ap : problem.active_pairs()) {
    Contact c;
    c.i = ap.i;
    c.j = ap.j;
    c.k = ap.k;
    c.fn = ap.fn;
    st.contacts.push_back(c);
  }
  return FindRattlers(st);
}

namespace {

// Moves every rattler with overlaps by the least-norm displacement that opens all of them
// (slightly overshot so they end strictly open); repeated while any rattler still overlaps.
void PushOutRattlers(EnthalpyProblem& problem, std::vector<double>& x, const std::vector<bool>& rattler) {
  const int n = problem.NumDisks();
  std::vector<double> g;
  std::vector<std::vector<std::pair<Vec2, double>>> touching(n);
  for (int sweep = 0; sweep < 50; ++sweep) {
    problem.Evaluate(x, g);
    for (auto& t : touching) t.clear();
    bool any = false;
    for (const auto& ap : problem.active_pairs()) {
      const double overlap = ap.fn / problem.kn();
      if (rattler[ap.j]) touching[ap.j].push_back({ap.n, overlap}), any = true;
      if (rattler[ap.i]) touching[ap.i].push_back({-ap.n, overlap}), any = true;
    }
    if (!any) return;
    const Mat2 h_inv = problem.h().inverse();
    for (int i = 0; i < n; ++i) {
      if (touching[i].empty()) continue;
      const int m = static_cast<int>(touching[i].size());
      Eigen::MatrixXd u(m, 2);
      Eigen::VectorXd depth(m);
      for (int c = 0; c < m; ++c) u.row(c) = touching[i][c].first.transpose(), depth[c] = touching[i][c].second;
      Vec2 dr = u.completeOrthogonalDecomposition().solve(depth);
      const double len = dr.norm();
      if (!(len > 0)) continue;
      // Overshoot: the gap left (≥ 10⁻⁹ d) is far above the moves of the backbone in the
      // polish and far below a rattler's cage.
      dr = dr * 1.5 + (1e-9 / len) * dr;
      const Vec2 ds = h_inv * dr;
      for (int a = 0; a < 2; ++a) x[2 * i + a] += problem.l0()[a] * ds[a];
    }
  }
  problem.Evaluate(x, g);
}

double FreeNorm(const std::vector<double>& g, const std::vector<int>& free_index) {
  double sum = 0;
  for (size_t a = 0; a < g.size(); ++a)
    if (free_index[a] >= 0) sum += g[a] * g[a];
  return std::sqrt(sum);
}

}  // namespace

PolishSummary PolishEquilibrium(EnthalpyProblem& problem, std::vector<double>& x,
                                const PolishOptions& options) {
  options.Validate();
  PolishSummary summary;
  const int n = problem.NumDisks();
  const int size = problem.Size();
  std::vector<double> g(size), g_trial(size), x_trial(size);
  std::vector<bool> rattler;
  bool fatal = false;
  for (summary.rounds = 1; summary.rounds <= options.max_rounds; ++summary.rounds) {
    problem.SetIgnored({});
    problem.Evaluate(x, g);
    rattler = FindProblemRattlers(problem);
    PushOutRattlers(problem, x, rattler);
    problem.SetIgnored(rattler);
    double f = problem.Evaluate(x, g);

    // Free variables: backbone positions except one pinned disk, and the cell.
    std::vector<int> free_index(size, -1);
    int nfree = 0, pinned = -1;
    for (int i = 0; i < n; ++i) {
      if (pinned < 0 && !rattler[i]) {
        pinned = i;
        continue;
      }
      free_index[2 * i] = nfree++;
      free_index[2 * i + 1] = nfree++;
    }
    for (int a = 2 * n; a < size; ++a) free_index[a] = nfree++;

    double best = problem.Residual();
    const double start_residual = std::max(best, options.tol);
    int stalls = 0, nonmonotone = 3;
    while (summary.iterations < options.max_iterations) {
      const double residual = problem.Residual();
      if (options.verbose)
        std::fprintf(stderr, "  newton round %d it %d: max force %.3e, stress error %.3e, contacts %zu\n",
                     summary.rounds, summary.iterations, problem.max_force(), problem.stress_error(),
                     problem.active_pairs().size());
      if (residual < 0.05 * options.tol) break;
      if (residual > options.max_growth * start_residual) {
        summary.message = "left the basin (indefinite Hessian)";
        fatal = true;
        break;
      }
      if (residual < best * 0.5) {
        best = residual;
        stalls = 0;
      } else if (++stalls >= 2 && residual < options.tol) {
        break;  // at the round-off floor
      }
      ++summary.iterations;
      const Eigen::SparseMatrix<double> full = problem.Hessian();
      std::vector<Eigen::Triplet<double>> t;
      t.reserve(full.nonZeros());
      double max_diag = 0;
      for (int col = 0; col < full.outerSize(); ++col)
        for (Eigen::SparseMatrix<double>::InnerIterator it(full, col); it; ++it) {
          const int r = free_index[it.row()], c = free_index[it.col()];
          if (r < 0 || c < 0) continue;
          t.emplace_back(r, c, it.value());
          if (r == c) max_diag = std::max(max_diag, it.value());
        }
      // Rattlers stay in the system (a backbone disk may move into one), each with a small
      // stiffness of its own that outweighs the negative prestress term of its few contacts:
      // Newton then opens those contacts by a large factor per step.
      std::vector<double> own(n, 1e-6 * problem.kn());
      for (const auto& ap : problem.active_pairs()) {
        own[ap.i] += 2 * ap.fn / ap.dist;
        own[ap.j] += 2 * ap.fn / ap.dist;
      }
      for (int i = 0; i < n; ++i)
        if (rattler[i])
          for (int a = 0; a < 2; ++a) t.emplace_back(free_index[2 * i + a], free_index[2 * i + a], own[i]);
      Eigen::SparseMatrix<double> hess(nfree, nfree);
      hess.setFromTriplets(t.begin(), t.end());
      Eigen::VectorXd rhs(nfree);
      for (int a = 0; a < size; ++a)
        if (free_index[a] >= 0) rhs[free_index[a]] = -g[a];
      Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>> ldlt;
      ldlt.analyzePattern(hess);
      double shift = 0;
      Eigen::VectorXd step;
      for (int attempt = 0; attempt < 12; ++attempt) {
        Eigen::SparseMatrix<double> shifted = hess;
        if (shift > 0)
          for (int a = 0; a < nfree; ++a) shifted.coeffRef(a, a) += shift;
        ldlt.factorize(shifted);
        if (ldlt.info() == Eigen::Success && (ldlt.vectorD().array() > 0).all()) {
          step = ldlt.solve(rhs);
          break;
        }
        shift = shift == 0 ? 1e-10 * max_diag : 10 * shift;
      }
      if (step.size() == 0) {
        summary.message = "Hessian could not be factorized";
        fatal = true;
        break;
      }
      // Armijo on H while its decrease is resolvable above round-off; below, on |∇H| (which
      // may grow for a step that closes a contact: the full step is then accepted once).
      const double merit = FreeNorm(g, free_index);
      double slope = 0;
      for (int a = 0; a < size; ++a)
        if (free_index[a] >= 0) slope += g[a] * step[free_index[a]];
      const bool energy_merit = -slope > 1e-10 * (std::abs(f) + 1e-300);
      double alpha = 1.0, f_trial = f;
      bool accepted = false;
      for (int ls = 0; ls < 30; ++ls, alpha *= 0.5) {
        for (int a = 0; a < size; ++a) x_trial[a] = x[a] + (free_index[a] >= 0 ? alpha * step[free_index[a]] : 0.0);
        f_trial = problem.Evaluate(x_trial, g_trial);
        const double m = FreeNorm(g_trial, free_index);
        if (energy_merit ? f_trial <= f + 1e-4 * alpha * slope : (m < merit || (ls == 0 && m < 10 * merit && nonmonotone-- > 0))) {
          accepted = true;
          break;
        }
      }
      if (options.verbose) std::fprintf(stderr, "    shift %.3g, step length %.3g, %s merit\n", shift, alpha, energy_merit ? "energy" : "gradient");
      if (!accepted) {
        problem.Evaluate(x, g);
        summary.message = "line search failed (round-off floor)";
        break;
      }
      x.swap(x_trial);
      g.swap(g_trial);
      f = f_trial;
    }
    // Done if the rattler set is unchanged at the new point and the criterion holds.
    problem.SetIgnored({});
    problem.Evaluate(x, g);
    const std::vector<bool> again = FindProblemRattlers(problem);
    problem.SetIgnored(again);
    problem.Evaluate(x, g);
    summary.n_rattlers = static_cast<int>(std::count(again.begin(), again.end(), true));
    bool rattlers_touch = false;
    for (const auto& ap : problem.active_pairs())
      if (again[ap.i] || again[ap.j]) rattlers_touch = true;
    if (again == rattler && !rattlers_touch && problem.Residual() < options.tol) {
      summary.converged = true;
      break;
    }
    if (summary.iterations >= options.max_iterations || fatal) break;
  }
  summary.max_force = problem.max_force();
  summary.stress_error = problem.stress_error();
  if (summary.converged) summary.message = "converged";
  else if (summary.message.empty()) summary.message = "not converged";
  return summary;
}

}  // namespace granprobe
