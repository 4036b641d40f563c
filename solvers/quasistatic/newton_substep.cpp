#include "src/model/error.h"
#include "solvers/quasistatic/newton_substep.h"
#include "solvers/quasistatic/krylov.h"
#include "solvers/quasistatic/topology.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/neighbors.h"

namespace granprobe::quasistatic {

namespace {

// Disks of the system left with fewer than min_contacts active contacts (peeled iteratively).
// Hysteresis: a disk that already left or rejoined in this step (flips > 0) is peeled
// again only when it has no active contact left; with one, it is a local mechanism that the
// tangent regularisation handles (it either comes to equilibrium or its contact opens).
// Without it, a disk wedged at the converged point but loose at an intermediate iterate is
// removed and rejoined until the flip limit leaves it out while it still touches. The count
// runs over the sub-steps of a step: reset at each sub-step, a disk of the 5600-disk 1.8
// stop left and rejoined 53 times in a row, once per sub-step, and the sub-steps never grew.
std::vector<int> PeelRattlers(const ResidualSystem& sys, const Evaluation& ev, int min_contacts,
                              const std::vector<int>& flips) {
  const int n = sys.reference().NumDisks();
  std::vector<int> count(n, 0);
  std::vector<std::vector<int>> adj(n);
  const auto& cs = sys.contacts();
  for (size_t k = 0; k < cs.size(); ++k) {
    if (!ev.contacts[k].active) continue;
    ++count[cs[k].i], ++count[cs[k].j];
    adj[cs[k].i].push_back(cs[k].j);
    adj[cs[k].j].push_back(cs[k].i);
  }
  std::vector<bool> out = sys.rattler();
  std::vector<int> removed, stack;
  auto threshold = [&](int i) { return flips[i] > 0 ? 1 : min_contacts; };
  for (int i = 0; i < n; ++i)
    if (!out[i] && count[i] < threshold(i)) out[i] = true, stack.push_back(i), removed.push_back(i);
  while (!stack.empty()) {
    const int i = stack.back();
    stack.pop_back();
    for (int j : adj[i])
      if (!out[j] && --count[j] < threshold(j)) out[j] = true, stack.push_back(j), removed.push_back(j);
  }
  std::sort(removed.begin(), removed.end());
  return removed;
}

// Disks whose active contacts all slide have no rotational (and, with two contacts, no
// tangential) stiffness in the sliding elements of the generalized Jacobian: the Newton step
// spins them until the line search fails. For each such disk, its sliding contact with the
// smallest slip (the one closest to sticking) takes the sticking element. Returns the
// per-contact mask (empty if no disk needs it).
std::vector<char> SpinningDiskMask(const ResidualSystem& sys, const Evaluation& ev, const std::set<int>& watch,
                                   const std::set<int>& banned, std::vector<int>* contacts) {
  contacts->clear();
  const int n = sys.reference().NumDisks();
  std::vector<int> best(n, -1), sticking(n, 0);
  std::vector<double> fmax(n, 0.0);
  const auto& cs = sys.contacts();
  double fsum = 0;
  for (const ContactEvaluation& ce : ev.contacts) fsum += ce.fn;
  const double fmin = 1e-2 * fsum / std::max(1, ev.n_active);
  for (size_t k = 0; k < cs.size(); ++k) {
    const ContactEvaluation& ce = ev.contacts[k];
    if (!ce.active) continue;
    for (int d : {cs[k].i, cs[k].j}) {
      fmax[d] = std::max(fmax[d], ce.fn);
      if (!ce.sliding) {
        ++sticking[d];
      } else if (banned.count(static_cast<int>(k))) {
        continue;  // this contact's sticking element failed a line search: next candidate
      } else if (best[d] < 0 || std::abs(ce.slip) < std::abs(ev.contacts[best[d]].slip)) {
        best[d] = static_cast<int>(k);
      }
    }
  }
  std::vector<char> mask;
  for (int i = 0; i < n; ++i) {
    if (sys.rattler()[i] || sticking[i] > 0 || best[i] < 0) continue;  // best < 0: no candidate
    if (fmax[i] < fmin && !watch.count(i)) continue;  // a near-rattler: only where Newton stalled
    if (mask.empty()) mask.assign(cs.size(), 0);
    mask[best[i]] = 1;
    contacts->push_back(best[i]);
  }
  return mask;
}

// Disks whose net force or moment (in units of P·d) exceeds `threshold` in `ev`.
std::vector<int> HotDisks(const ResidualSystem& sys, const Evaluation& ev, double threshold) {
  std::vector<int> hot;
  for (int i = 0; i < sys.reference().NumDisks(); ++i) {
    if (sys.rattler()[i]) continue;
    const DiskRows d = RowsOf(sys, ev.residual, i);
    if (std::max(d.force.norm(), std::abs(d.moment)) > threshold) hot.push_back(i);
  }
  return hot;
}

struct LinearOutcome {
  bool ok = false;
  FactorStatus status = FactorStatus::kFailure;
  std::vector<int> bad_columns;  // where the tangent fails (diagnosis)
  bool negative = false;         // negative pivots of the symmetric tangent
  std::string message;
};

// Solves J·dx = rhs. kAuto / kLu: a fresh factorization at every solve — sticking: Cholesky
// of sym(J) with iterative refinement on J; sliding (or a refinement that stalls): UMFPACK LU
// of J. kPreconditioned: GMRES on J with the factor kept in `ls` when it belongs to the same
// dofs, refactoring (Cholesky or LU as above) only when GMRES does not converge.
LinearOutcome SolveLinear(const SparseMatrix& j_exact, const Eigen::VectorXd& rhs, bool sliding, bool mechanisms,
                          const Eigen::VectorXd& rotation_reg, const Eigen::VectorXd& weights,
                          const ResidualSystem& sys, const QuasistaticOptions& o, LinearSolvers& ls,
                          double krylov_tol, Eigen::VectorXd* dx) {
  // With sliding contacts, rolling mechanisms (e.g. counter-rotating rows whose mutual
  // contacts all slide) make the rotation block exactly singular: the moments do not depend
  // on those rotations at first order. A tiny rotational stiffness (10⁻⁸ K_N R²) picks the
  // minimal rotation; elsewhere its effect on the step is of relative order 10⁻⁸/(soft mode).
  const bool reuse = o.linear_solver == LinearSolverType::kPreconditioned;
  SparseMatrix j = j_exact;
  if (sliding || reuse || mechanisms) {
    for (int k = 0; k < rotation_reg.size(); ++k)
      if (rotation_reg[k] != 0) j.coeffRef(k, k) += rotation_reg[k];
    j.makeCompressed();  // (a no-op unless a diagonal entry had to be inserted)
  }
  LinearOutcome out;
  ls.last_krylov = 0;
  ls.last_reused = false;
  const double rhs_norm = std::max(rhs.norm(), 1e-300);
  const int n = static_cast<int>(rhs.size());
  auto layout_matches = [&] {
    return ls.factor != LinearSolvers::Factor::kNone && ls.factor_dofs == n && ls.factor_rattlers == sys.rattler() &&
           ls.factor_stress == sys.load().stress_controlled;
  };
  auto apply_factor = [&ls](const Eigen::VectorXd& v, Eigen::VectorXd* z) {
    if (ls.factor == LinearSolvers::Factor::kLu) return ls.lu.SolveFactorsOnly(v, z);
    Eigen::MatrixXd out;
    const bool ok = ls.cholesky.Solve(v, &out);
    if (ok) *z = out.col(0);
    return ok;
  };
  if (reuse) {
    const double tol = krylov_tol;
    if (layout_matches() && !ls.force_refactor) {
      bool conv = false;
      const int its = Gmres(j, rhs, weights, apply_factor, tol, o.max_krylov_iterations, dx, &conv);
      ls.krylov_iterations += its;
      ls.last_krylov = its;
      if (o.verbosity >= 3) std::fprintf(stderr, "      gmres: %d iterations, %s\n", its, conv ? "converged" : "not converged");
      if (conv) {
        ++ls.krylov_solves;
        ls.last_reused = true;
        out.ok = true;
        out.status = FactorStatus::kOk;
        return out;
      }
    }
    ls.force_refactor = false;
    ls.Invalidate();
  }
  const bool try_cholesky = o.linear_solver != LinearSolverType::kLu && !sliding;
  if (try_cholesky) {
    const SparseMatrix s = Symmetric(j);
    const FactorInfo fi = ls.cholesky.Factorize(s);
    ++ls.factorizations;
    if (fi.status == FactorStatus::kNotPositiveDefinite) {
      const Inertia in = ComputeInertia(s, 1e-12);
      out.status = fi.status;
      out.bad_columns = in.columns;
      if (out.bad_columns.empty() && fi.column >= 0) out.bad_columns.push_back(fi.column);
      out.negative = in.ok && in.negative > 0;
      out.message = "sticking tangent not positive definite: " + in.message;
      return out;
    }
    if (fi.ok()) {
      if (reuse) {
        ls.factor = LinearSolvers::Factor::kCholesky;
        ls.factor_dofs = n;
        ls.factor_rattlers = sys.rattler();
        ls.factor_stress = sys.load().stress_controlled;
        bool conv = false;
        const int its = Gmres(j, rhs, weights, apply_factor, 1e-12, 20, dx, &conv);
        ls.krylov_iterations += its;
        ls.last_krylov = its;
        if (conv) {
          out.ok = true;
          out.status = FactorStatus::kOk;
          return out;
        }
        ls.Invalidate();
      } else {
        Eigen::MatrixXd sol, corr;
        if (ls.cholesky.Solve(rhs, &sol)) {
          double last = 1e300;
          for (int it = 0; it < 8; ++it) {
            const Eigen::VectorXd res = rhs - j * sol.col(0);
            const double rn = res.norm();
            if (rn <= 1e-12 * rhs_norm) break;
            if (rn > 0.5 * last) break;  // stalls: LU below
            last = rn;
            ls.cholesky.Solve(res, &corr);
            sol += corr;
          }
          *dx = sol.col(0);
          if ((rhs - j * *dx).norm() <= 1e-8 * rhs_norm) {
            out.ok = true;
            out.status = FactorStatus::kOk;
            return out;
          }
        }
      }
    }
  }
  FactorInfo fi = ls.lu.Factorize(j);
  ++ls.factorizations;
  SparseMatrix jr;
  if (fi.status == FactorStatus::kSingular) {
    // A rotation (or a disk) whose every contact slides is indeterminate at first order:
    // regularise slightly and let the line search decide.
    out.bad_columns.push_back(fi.column);
    double dmax = 0;
    for (int k = 0; k < j.outerSize(); ++k) dmax = std::max(dmax, std::abs(j.coeff(k, k)));
    jr = j;
    for (int k = 0; k < jr.outerSize(); ++k) jr.coeffRef(k, k) += 1e-8 * dmax;
    jr.makeCompressed();
    fi = ls.lu.Factorize(jr);
    ++ls.factorizations;
  }
  if (!fi.ok()) {
    out.status = fi.status;
    out.message = "LU: " + fi.message;
    if (fi.column >= 0) out.bad_columns.push_back(fi.column);
    return out;
  }
  Eigen::MatrixXd sol;
  if (!ls.lu.Solve(rhs, &sol) || !sol.allFinite()) {
    out.status = FactorStatus::kFailure;
    out.message = "LU solve failed";
    return out;
  }
  *dx = sol.col(0);
  if (reuse) {
    ls.factor = LinearSolvers::Factor::kLu;
    ls.factor_dofs = n;
    ls.factor_rattlers = sys.rattler();
    ls.factor_stress = sys.load().stress_controlled;
  }
  out.ok = true;
  out.status = FactorStatus::kOk;
  return out;
}

}  // namespace

int NegativePivots(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                   const QuasistaticOptions& options) {
  ResidualSystem sys(reference, load, rattler);
  ResidualOptions ro;
  ro.geometric = options.geometric;
  Evaluation ev;
  SparseMatrix j;
  sys.Evaluate(Eigen::VectorXd::Zero(sys.num_dofs()), ro, &ev, &j);
  const Inertia in = ComputeInertia(Symmetric(j), 1e-12);
  return in.ok ? in.negative : 0;
}

SubstepResult SolveSubstep(const State& reference, const std::vector<bool>& rattler_in, const StepLoad& load,
                           const QuasistaticOptions& o, LinearSolvers& ls, const SubstepGuess& guess,
                           const std::vector<int>* prior_flips) {
  SubstepResult res;
  const double pressure = reference.params.pressure;
  const int min_contacts = reference.params.mu > 0 ? 2 : 3;
  ResidualOptions ro;
  ro.geometric = o.geometric;
  ro.tangential = TangentialLaw::kCoulomb;
  ro.fixed_pattern = true;

  Builder builder(reference, load, rattler_in);
  std::unique_ptr<ResidualSystem> sys = builder.Build();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(sys->num_dofs());
  // Guards against remove/rejoin cycles, counted from the start of the step.
  std::vector<int> flips = prior_flips && static_cast<int>(prior_flips->size()) == reference.NumDisks()
                               ? *prior_flips
                               : std::vector<int>(reference.NumDisks(), 0);
  // Watchdog (non-monotone) globalisation: full semismooth Newton steps are taken even when
  // they raise the merit (contacts crossing the Coulomb limit make the first steps of a
  // sub-step overshoot, and a monotone line search then crawls), up to `watchdog_steps` in a
  // row without a new best merit; then the iterate returns to the best point and the Armijo
  // line search takes over for the rest of the sub-step.
  const int watchdog_steps = o.line_search ? o.watchdog_steps : 0;
  bool watchdog = watchdog_steps > 0;
  double best_merit = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x;
  int free_steps = watchdog_steps;
  std::map<int, double> mechanism;  // disk → regularisation level (fraction of K_N)
  std::map<int, double> damping;    // disk → local damping of overshooting disks (fraction of K_N)
  auto rebuild = [&](const std::vector<int>& remove, const std::vector<int>& join) {
    if (!remove.empty()) {
      Cell cell;
      const std::vector<Vec2> current = CurrentReduced(*sys, x, &cell);
      for (int i : remove) builder.KeepPosition(i, current[i]);
    }
    for (int i : remove) builder.rattler()[i] = true, ++flips[i];
    for (int i : join) builder.rattler()[i] = false, ++flips[i];
    auto next = builder.Build();
    x = MapUnknowns(*sys, x, *next);
    sys = std::move(next);
    best_merit = std::numeric_limits<double>::infinity();  // the watchdog restarts
  };

  Evaluation ev;
  SparseMatrix jac;
  if (guess.previous && static_cast<int>(guess.previous->du.size()) == reference.NumDisks()) {
    const Eigen::VectorXd y = PredictedStart(*sys, guess);
    Evaluation e0, e1;
    sys->Evaluate(x, ro, &e0, nullptr);
    sys->Evaluate(y, ro, &e1, nullptr);
    const Norms n0 = Measure(*sys, e0, pressure), n1 = Measure(*sys, e1, pressure);
    if (o.verbosity >= 2)
      std::fprintf(stderr, "    predictor (scale %.3g): merit %.3e (max %.3e, sliding %d) vs affine %.3e (max %.3e, sliding %d)\n",
                   guess.scale, n1.merit, n1.max, e1.n_sliding, n0.merit, n0.max, e0.n_sliding);
    // The max residual, not the merit: the prediction puts the contacts that will slide
    // near their Coulomb limit, which the merit (dominated by those kinks) punishes although
    // Newton converges faster from there; on the 5600-disk probe path, the merit rule never
    // chose the prediction, and taking it always cost more iterations.
    if (n1.max < n0.max) x = y;
  }
  int structural_changes = 0;
  std::set<int> spin_watch;  // disks where Newton stalled: spinning-disk tangent at any force
  std::set<int> spin_banned;  // contacts whose sticking element made a line search fail
  std::vector<int> spin_contacts;  // the contacts with the sticking element at this iteration
  double prev_merit = 0;  // merit at the previous linear solve (inexact Newton forcing term)
  Eigen::VectorXd kink_dir;  // set after a failed line search: one-sided tangent along it
  int kink_retries = 0;
  bool converged = false;
  bool at_floor = false;  // the line search stalled at a residual below 2·tol (rounding floor)
  for (int it = 0; it <= o.max_iterations; ++it) {
    {
      // One-sided tangent after a failed line search: the contacts at a Coulomb limit (or at
      // opening) take the status they have a little way along the last direction, where the
      // merit could not decrease (at a kink, the element of the generalized Jacobian taken at
      // x need not be the one on the side the step goes to).
      // The tangent is evaluated a second time only when it differs from the plain one at x.
      const bool one_sided = kink_dir.size() == sys->num_dofs();
      sys->Evaluate(x, ro, &ev, one_sided ? nullptr : &jac);
      const std::vector<char> mask = SpinningDiskMask(*sys, ev, spin_watch, spin_banned, &spin_contacts);
      if (one_sided || !mask.empty()) {
        ResidualOptions rt = ro;
        if (!mask.empty()) rt.stick_tangent = &mask;
        Evaluation at;
        sys->Evaluate(one_sided ? Eigen::VectorXd(x + 1e-3 * kink_dir) : x, rt, &at, &jac);
      }
      kink_dir.resize(0);
    }
    Norms nm = Measure(*sys, ev, pressure);
    res.history.push_back(nm.max);
    if (o.verbosity >= 4) {  // where the residual is largest, with that disk's contacts
      int arg = 0;
      Eigen::VectorXd wr = ev.residual;
      for (int k = sys->num_disk_dofs(); k < sys->num_dofs(); ++k) wr[k] /= ev.area;
      wr.cwiseAbs().maxCoeff(&arg);
      const std::vector<int> owner = DisksOfColumns(*sys, {arg});
      const int disk = owner.empty() ? -1 : owner[0];
      std::fprintf(stderr, "      max |r| at dof %d (disk %d) = %.3e:", arg, disk, wr[arg]);
      for (size_t k = 0; k < sys->contacts().size(); ++k) {
        const auto& c = sys->contacts()[k];
        if (c.i != disk && c.j != disk) continue;
        std::fprintf(stderr, " [%d-%d %s fn %.2e ft %.2e]", c.i, c.j,
                     !ev.contacts[k].active ? "open" : ev.contacts[k].sliding ? "slide" : "stick", ev.contacts[k].fn,
                     ev.contacts[k].ft);
      }
      std::fprintf(stderr, "\n");
    }
    if (o.verbosity >= 2)
      std::fprintf(stderr, "    newton %d: residual %.3e, sliding %d, active %d, dofs %d, last solve: %s, %d krylov\n",
                   it, nm.max, ev.n_sliding, ev.n_active, sys->num_dofs(), ls.last_reused ? "reused" : "factored",
                   ls.last_krylov);
    if (!IterateIsSound(*sys, x, nm.max, o.max_strain, &res)) return res;
    if (nm.max < o.tol || at_floor) {
      at_floor = false;
      // Rattlers are taken out at converged iterates only: there the contacts of a disk left
      // with fewer than min_contacts carry less than tol, so removing it leaves the others in
      // equilibrium. (Peeling at intermediate iterates, where the first Newton steps of a
      // sub-step unload many disks for a moment, made disks leave and rejoin in cycles.)
      if (o.remove_rattlers) {
        std::vector<int> peel = PeelRattlers(*sys, ev, min_contacts, flips);
        peel.erase(std::remove_if(peel.begin(), peel.end(), [&](int i) { return flips[i] >= 3; }), peel.end());
        if (!peel.empty() && structural_changes < 50) {
          ++structural_changes;
          res.removed += static_cast<int>(peel.size());
          rebuild(peel, {});
          continue;
        }
      }
      std::vector<int> join;
      const int added = AddFormedContacts(*sys, x, builder, &join, min_contacts);
      if (!o.remove_rattlers) join.clear();
      // No flip limit on joining: a wedged rattler left out would load its cage from outside
      // the system. (A peeled disk moves affinely from where it was taken out while its
      // neighbours keep moving, so a disk peeled at a converged iterate where it touched with
      // no force can be wedged at the next one.) The limit on peeling (flips ≥ 3) ends the
      // cycle with the disk in the system.
      if ((added > 0 || !join.empty()) && structural_changes < 50) {
        ++structural_changes;
        res.rejoined += static_cast<int>(join.size());
        rebuild({}, join);
        if (!join.empty()) {  // the contacts the rejoined disks make (new overlaps included)
          std::vector<int> ignored;
          if (AddFormedContacts(*sys, x, builder, &ignored, min_contacts) > 0) rebuild({}, {});
        }
        continue;
      }
      converged = true;
      break;
    }
    if (it == o.max_iterations) break;

    if (watchdog) {
      if (nm.merit < (1 - 2 * o.armijo) * best_merit) {
        best_merit = nm.merit;
        best_x = x;
        free_steps = watchdog_steps;
      } else if (free_steps <= 0) {
        watchdog = false;  // back to the best point, monotone from there
        x = best_x;
        continue;
      }
    }
    Eigen::VectorXd dx;
    Eigen::VectorXd reg = Eigen::VectorXd::Zero(sys->num_dofs());
    for (int i = 0; i < reference.NumDisks(); ++i)
      if (sys->DiskDof(i, 2) >= 0)
        reg[sys->DiskDof(i, 2)] = 1e-8 * reference.params.kn * reference.radius[i] * reference.radius[i];
    // A tangent-only stiffness `level`·K_N (K_N·R² for the rotation) on the dofs of disk i.
    auto stiffen = [&](int i, double level) {
      if (sys->rattler()[i]) return;
      for (int c = 0; c < 3; ++c)
        if (sys->DiskDof(i, c) >= 0)
          reg[sys->DiskDof(i, c)] += level * reference.params.kn * (c == 2 ? reference.radius[i] * reference.radius[i] : 1.0);
    };
    // Disks left with fewer than min_contacts active contacts at this iterate (they stay in
    // the system until it converges): 10⁻² K_N, so that the step moves them out of their last
    // contact instead of failing on a zero pivot. Then the locally damped disks and the
    // local mechanisms.
    bool loose = !damping.empty();
    {
      std::vector<int> count(reference.NumDisks(), 0);
      for (size_t k = 0; k < sys->contacts().size(); ++k)
        if (ev.contacts[k].active) ++count[sys->contacts()[k].i], ++count[sys->contacts()[k].j];
      for (int i = 0; i < reference.NumDisks(); ++i)
        if (!sys->rattler()[i] && count[i] < min_contacts) loose = true, stiffen(i, 1e-2);
    }
    for (const auto& [i, level] : damping) stiffen(i, level);
    for (const auto& [i, level] : mechanism) stiffen(i, level);
    Eigen::VectorXd weights = Eigen::VectorXd::Ones(sys->num_dofs());
    for (int k = sys->num_disk_dofs(); k < sys->num_dofs(); ++k) weights[k] = 1.0 / ev.area;
    // Inexact Newton (Eisenstat–Walker, choice 2): the GMRES tolerance relative to |W r|
    // follows the observed convergence, η = 0.9 (|r_k| / |r_k−1|)² in [η_min, 10⁻²], and is
    // never tighter than needed for the step to land below tol/10 (η_min = 0.1 tol / max|r|).
    const double eta_floor = std::min(1e-2, std::max(1e-10, 0.1 * o.tol / nm.max));
    double eta = 1e-2;
    if (prev_merit > 0) eta = std::min(eta, 0.9 * nm.merit / prev_merit);  // merit ∝ |r|²
    eta = std::max(eta, eta_floor);
    prev_merit = nm.merit;
    LinearOutcome lo = SolveLinear(jac, -ev.residual, ev.n_sliding > 0, loose || !mechanism.empty(), reg, weights,
                                   *sys, o, ls, eta, &dx);
    ++res.linear_solves;
    if (!lo.ok) {
      const std::vector<int> disks = DisksOfColumns(*sys, lo.bad_columns);
      const int limit = std::max(3, reference.NumDisks() / 100);
      if (o.remove_rattlers && !disks.empty() && static_cast<int>(disks.size()) <= limit) {
        // A local mechanism (a zero or negative pivot on a few disks, typically a disk whose
        // remaining contacts slide): the disks stay in the system — they touch their
        // neighbours and carry load, so taking them out would leave those neighbours
        // unbalanced and make them rejoin at once — and their dofs get a small stiffness in
        // the tangent only (10⁻⁶ K_N, ×100 each time they fail again, up to 10⁻² K_N) until the
        // sub-step ends. The residual is unchanged: the equilibrium reached is exact.
        bool escalated = false;
        for (int i : disks) {
          double& level = mechanism[i];
          if (level == 0) {
            level = 1e-6, escalated = true;
          } else if (level < 1e-2) {
            level *= 100, escalated = true;
          }
        }
        if (escalated) {
          res.mechanism_disks = static_cast<int>(mechanism.size());
          continue;
        }
      }
      res.status = lo.negative || lo.status == FactorStatus::kSingular || lo.status == FactorStatus::kNotPositiveDefinite
                       ? StepSummary::Status::kUnstable
                       : StepSummary::Status::kFailure;
      std::ostringstream os;
      os << lo.message << " (" << disks.size() << " disks involved";
      for (size_t k = 0; k < std::min<size_t>(10, disks.size()); ++k) os << (k ? " " : ": ") << disks[k];
      os << ")";
      res.message = os.str();
      res.iterations = it;
      return res;
    }
    // Backtracking on the merit ½|W r|² (the Newton direction is a descent direction for it).
    double alpha = 1.0;
    bool accepted = false, retry = false;
    Evaluation trial;
    for (int ls_it = 0; ls_it < (o.line_search ? o.max_line_search : 1); ++ls_it) {
      const Eigen::VectorXd xt = x + alpha * dx;
      sys->Evaluate(xt, ro, &trial, nullptr);
      const Norms nt = Measure(*sys, trial, pressure);
      if (o.verbosity >= 3)
        std::fprintf(stderr, "      alpha %.3g: residual %.3e merit %.3e (from %.3e), sliding %d, |dx| %.3e\n", alpha,
                     nt.max, nt.merit, nm.merit, trial.n_sliding, dx.norm());
      if (!o.line_search || nt.merit <= (1 - 2 * o.armijo * alpha) * nm.merit || nt.max < o.tol) {
        x = xt;
        accepted = true;
        break;
      }
      if (ls_it == 0 && o.line_search && std::isfinite(nt.merit) && nt.max > 10 * nm.max) {
        // A full step that overshoots on a few disks only (typically a disk whose moment its
        // contacts, nearly all sliding, can no longer balance: the tangent is nearly singular
        // there): those disks get a stiffness in the tangent (Levenberg–Marquardt, local), so
        // that they stop blocking the full steps of all the others. Lowered ×10 after every
        // full step; the residual is unchanged, so is the equilibrium reached.
        const std::vector<int> hot = HotDisks(*sys, trial, 10 * nm.max * pressure);
        if (!hot.empty() && static_cast<int>(hot.size()) <= std::max(3, reference.NumDisks() / 100)) {
          for (int i : hot) {
            double& level = damping[i];
            if (level >= 100) continue;  // at its cap: backtracking below
            level = level == 0 ? 0.1 : 10 * level;
            retry = true;
          }
          if (retry) break;
        }
      }
      if (watchdog && ls_it == 0 && free_steps > 0 && std::isfinite(nt.merit)) {
        --free_steps;
        x = xt;
        accepted = true;
        break;
      }
      alpha *= 0.5;
    }
    res.iterations = it + 1;
    if (!retry && nm.worst_disk >= 0 && (!accepted || alpha < 1)) spin_watch.insert(nm.worst_disk);
    if (retry) continue;
    if (accepted && alpha == 1.0) {
      for (auto d = damping.begin(); d != damping.end();) {
        d->second *= 0.1;
        d = d->second < 1e-3 ? damping.erase(d) : std::next(d);
      }
    }
    if (!accepted && ls.last_reused) {
      // The direction came from an older factor (GMRES): retry with a fresh factorization,
      // which also diagnoses a tangent that has become singular or indefinite.
      ls.force_refactor = true;
      continue;
    }
    if (!accepted && nm.max < 2 * o.tol) {
      at_floor = true;
      continue;
    }
    if (!accepted && !spin_contacts.empty()) {
      // The sticking element taken for a spinning disk is not the derivative where the
      // contact keeps sliding: retry with the disk's next candidate (the exact tangent once
      // all its contacts have failed).
      spin_banned.insert(spin_contacts.begin(), spin_contacts.end());
      continue;
    }
    if (!accepted && !damping.empty()) {
      // The damped tangent need not give a descent direction (J·(J + D)⁻¹ is not positive
      // for an unsymmetric or indefinite J): retry undamped.
      damping.clear();
      continue;
    }
    if (!accepted && kink_retries < 3) {
      ++kink_retries;
      kink_dir = dx;
      continue;
    }
    if (!accepted) {
      res.status = StepSummary::Status::kNoConvergence;
      res.message = "line search failed at residual " + FormatNumber(nm.max);
      return res;
    }
  }
  res.iterations = std::max(res.iterations, static_cast<int>(res.history.size()) - 1);
  res.residual = res.history.back();
  if (!converged) {
    res.status = StepSummary::Status::kNoConvergence;
    res.message = "no convergence in " + std::to_string(o.max_iterations) + " iterations (residual " +
                  FormatNumber(res.residual) + ")";
    return res;
  }

  FinishConvergedSubstep(*sys, x, ev, ro, builder.rattler(), &res);
  res.flips = std::move(flips);
  res.status = StepSummary::Status::kConverged;
  return res;
}

}  // namespace granprobe::quasistatic
