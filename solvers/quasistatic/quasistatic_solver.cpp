#include "solvers/quasistatic/quasistatic_solver.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "solvers/quasistatic/variational_substep.h"
#include "src/model/error.h"

namespace granprobe {

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Adds sub-step slips to a cumulated list (contacts matched by (i, j) and normal direction:
// image shifts change when positions are wrapped).
void MergeSlips(std::vector<ContactSlip>& total, const std::vector<ContactSlip>& add) {
  std::multimap<std::pair<int, int>, size_t> index;
  for (size_t k = 0; k < total.size(); ++k) index.emplace(std::make_pair(total[k].i, total[k].j), k);
  for (const ContactSlip& s : add) {
    bool found = false;
    auto [lo, hi] = index.equal_range({s.i, s.j});
    for (auto it = lo; it != hi; ++it) {
      ContactSlip& t = total[it->second];
      if (t.normal.dot(s.normal) > 0.9) {
        t.slip += s.slip;
        t.normal = s.normal;
        found = true;
        break;
      }
    }
    if (!found) {
      index.emplace(std::make_pair(s.i, s.j), total.size());
      total.push_back(s);
    }
  }
}

// The force-carrying contacts of a state by disk pair, with their normals, sorted by pair (a
// pair may carry two contacts in a small periodic cell): computed once per state when its
// contacts are matched against several others.
class ContactNormals {
 public:
  ContactNormals() = default;
  explicit ContactNormals(const State& s) {
    v_.reserve(s.contacts.size());
    for (const Contact& c : s.contacts)
      if (c.fn > 0) v_.push_back({{c.i, c.j}, s.Branch(c).normalized()});
    std::sort(v_.begin(), v_.end(), ByPair);
  }
  // The contacts of this state without a counterpart in `b` (same pair, normal within ~25°).
  int UnmatchedIn(const ContactNormals& b) const {
    int count = 0;
    auto it = b.v_.begin();
    for (const Keyed& c : v_) {
      while (it != b.v_.end() && it->pair < c.pair) ++it;
      bool found = false;
      for (auto jt = it; jt != b.v_.end() && jt->pair == c.pair && !found; ++jt) found = jt->normal.dot(c.normal) > 0.9;
      count += !found;
    }
    return count;
  }

 private:
  struct Keyed {
    std::pair<int, int> pair;
    Vec2 normal;
  };
  static bool ByPair(const Keyed& x, const Keyed& y) { return x.pair < y.pair; }
  std::vector<Keyed> v_;
};

// The step's summary from its state. The contacts opened and created are counted against
// `against` (a path's input, FollowStressPath) or, without it, against `start`.
void Finish(const State& start, StepResult& r, std::chrono::steady_clock::time_point t0,
            const ContactNormals* against = nullptr) {
  StepSummary& s = r.summary;
  if (s.ok()) {
    const State& st = r.state;
    r.strain = StrainVec3(st.cell, start.cell);
    r.stress = StressVec3(st);
    s.residuals = ComputeResiduals(st, FindRattlers(st));
    s.n_sliding = 0;
    for (const Contact& c : st.contacts) s.n_sliding += c.fn > 0 && c.sliding;
    const ContactNormals after(st);
    const ContactNormals own = against ? ContactNormals() : ContactNormals(start);
    const ContactNormals& before = against ? *against : own;
    s.n_opened = before.UnmatchedIn(after);
    s.n_created = after.UnmatchedIn(before);
    s.n_slid = static_cast<int>(r.slips.size());
  }
  s.seconds = Seconds(t0);
}

// Per disk, the residual rows (force, moment) of `start` at its own stress: the imbalance a
// polish carries as external loads shrinking to zero with the load fraction.
std::vector<Vec3> Imbalance(const State& start, const std::vector<bool>& rattler, const StepControl& control,
                            const Vec3& sigma_in) {
  StepLoad own;
  own.stress_controlled = control.stress_controlled;
  own.stress_target = sigma_in;
  const ResidualSystem sys0(start, own, rattler);
  Evaluation ev0;
  sys0.Evaluate(Eigen::VectorXd::Zero(sys0.num_dofs()), ResidualOptions{}, &ev0, nullptr);
  std::vector<Vec3> imbalance(start.NumDisks(), Vec3::Zero());
  for (int i = 0; i < start.NumDisks(); ++i)
    for (int c = 0; c < 3; ++c)
      if (sys0.DiskDof(i, c) >= 0) imbalance[i][c] = ev0.residual[sys0.DiskDof(i, c)];
  return imbalance;
}

// The load of the sub-step from fraction t to t1 of a step from stress sigma_in under
// `control`: stress targets interpolated (the exact target at t1 = 1), strain increments split
// additively, the imbalance (if any) at its share 1 − t1.
StepLoad SubstepLoad(const StepControl& control, const Vec3& sigma_in, const std::vector<Vec3>& imbalance, double t,
                     double t1) {
  StepLoad load;
  load.stress_controlled = control.stress_controlled;
  for (int a = 0; a < 3; ++a) {
    if (control.stress_controlled[a])
      load.stress_target[a] = t1 == 1.0 ? control.stress_target[a]
                                        : sigma_in[a] + t1 * (control.stress_target[a] - sigma_in[a]);
    else
      load.strain[a] = (t1 - t) * control.strain[a];
  }
  if (!imbalance.empty() && t1 < 1.0) {
    load.disk_offset.resize(imbalance.size());
    for (size_t i = 0; i < imbalance.size(); ++i) load.disk_offset[i] = (1.0 - t1) * imbalance[i];
  }
  return load;
}

// The message of a step whose result fails the state-wide equilibrium check: the worst disk,
// its loaded contacts, and how many of them are with disks the solver took out (`rattler`).
std::string StatewideCheckFailure(const StepResult& r, const std::vector<bool>* rattler) {
  const int w = r.summary.residuals.worst_disk;
  int touching = 0, touching_out = 0;
  for (const Contact& c : r.state.contacts)
    if (c.fn > 0 && (c.i == w || c.j == w)) {
      ++touching;
      const int other = c.i == w ? c.j : c.i;
      touching_out += (rattler && static_cast<int>(rattler->size()) > other && (*rattler)[other]);
    }
  return "the state-wide equilibrium check failed: " + FormatNumber(r.summary.residuals.Max()) + " (disk " +
         std::to_string(w) + ", " + std::to_string(touching) + " loaded contacts, " + std::to_string(touching_out) +
         " of them with disks the solver took out)";
}

}  // namespace

struct QuasistaticSolver::Impl {
  QuasistaticOptions options;
  State input;                  // the (polished) input state
  std::vector<bool> rattler;    // its rattlers
  Vec3 stress0 = Vec3::Zero();
  std::vector<std::string> warnings;
  quasistatic::VariationalSolvers variational;
  // The predictor (options.predictor): the increment of the last converged sub-step and its
  // load increment (stress targets in P, imposed strains × K_N).
  quasistatic::SubstepResult last;
  Eigen::Matrix<double, 6, 1> last_load = Eigen::Matrix<double, 6, 1>::Zero();
  bool last_valid = false;

  // A step from `start` (rattlers `rattler0`) under `control`, adaptively sub-stepped.
  // remove_imbalance (the polish of a state not quite in equilibrium): the out-of-balance
  // forces and moments of `start` are carried as external loads that shrink linearly to zero
  // with the load fraction, so that sub-steps follow a path from `start` (an equilibrium with
  // them at fraction 0) to the true equilibrium instead of repeating the same jump.
  // `against`: as in Finish.
  StepResult Step(const State& start, const std::vector<bool>& rattler0, const StepControl& control,
                  std::vector<bool>* rattler_out, bool remove_imbalance = false,
                  const ContactNormals* against = nullptr);
};

StepResult QuasistaticSolver::Impl::Step(const State& start, const std::vector<bool>& rattler0,
                                         const StepControl& control, std::vector<bool>* rattler_out,
                                         bool remove_imbalance, const ContactNormals* against) {
  const auto t0 = std::chrono::steady_clock::now();
  const QuasistaticOptions& o = options;
  control.Validate();
  StepResult r;
  StepSummary& s = r.summary;
  const Vec3 sigma_in = StressVec3(start);
  const int factorizations0 = variational.factorizations;
  const int krylov0 = variational.krylov_iterations;
  const int analyses0 = variational.cholesky.analyses();
  // The walk along the step: the accepted state, the load fraction reached, the next
  // sub-step's length and the adaptation's counters, (re)started together by begin_walk.
  State cur;
  std::vector<bool> rattler;
  double t = 0, dt = 0;
  int easy = 0;
  int stuck = 0;  // consecutive rejected sub-steps whose Newton made no progress
  auto begin_walk = [&](double first_dt) {
    cur = start;
    rattler = rattler0;
    t = 0;
    dt = first_dt;
    easy = stuck = 0;
  };
  begin_walk(1.0 / o.initial_substeps);
  double min_dt = std::ldexp(1.0, -o.max_halvings);
  const double min_status_dt = std::ldexp(1.0, -o.max_status_halvings);
  bool restarted = false;  // the step was restarted from its start (restart_substeps)
  QuasistaticOptions inner = o;
  inner.tol = 0.5 * o.tol;  // margin for the official check on the whole state
  const std::vector<Vec3> imbalance =
      remove_imbalance ? Imbalance(start, rattler0, control, sigma_in) : std::vector<Vec3>{};
  while (t < 1.0) {
    dt = std::min(dt, 1.0 - t);
    const double t1 = (1.0 - t - dt) < 1e-14 ? 1.0 : t + dt;
    const StepLoad load = SubstepLoad(control, sigma_in, imbalance, t, t1);
    Eigen::Matrix<double, 6, 1> inc = Eigen::Matrix<double, 6, 1>::Zero();
    {
      const Vec3 sig_cur = StressVec3(cur);
      for (int a = 0; a < 3; ++a)
        inc[a] = load.stress_controlled[a] ? load.stress_target[a] - sig_cur[a] : 0.0,
        inc[3 + a] = load.stress_controlled[a] ? 0.0 : load.strain[a] * cur.params.kn;
    }
    quasistatic::SubstepGuess guess;
    if (o.predictor && last_valid) {
      const double n0 = last_load.norm(), n1 = inc.norm();
      if (n0 > 0 && n1 > 0 && last_load.dot(inc) > 0.99 * n0 * n1) {
        guess.previous = &last;
        guess.scale = n1 / n0;
      }
    }
    // A converged sub-step becomes the current state; its counts and slips join the step's.
    auto take = [&](quasistatic::SubstepResult& done) {
      cur = std::move(done.state);
      rattler = std::move(done.rattler);
      ++s.n_substeps;
      s.n_rattlers_removed += done.removed;
      s.n_rattlers_rejoined += done.rejoined;
      MergeSlips(r.slips, done.slips);
    };
    quasistatic::SubstepResult sub = quasistatic::SolveSubstepVariational(cur, rattler, load, inner, variational, guess);
    s.iterations += sub.iterations;
    s.n_stall_relaxations += sub.stall_relaxations;
    s.n_early_rebuilds += sub.early_rebuilds;
    s.n_moved_searches += sub.moved_searches;
    s.linear_solves += sub.linear_solves;
    s.residual_history.insert(s.residual_history.end(), sub.history.begin(), sub.history.end());
    const int n_contacts = std::max<int>(1, static_cast<int>(cur.contacts.size()));
    const bool many_changes = sub.status_changes > 2 &&
                              sub.status_changes > o.max_status_change_fraction * n_contacts && dt > min_status_dt;
    if (o.verbosity >= 1)
      std::fprintf(stderr, "  sub-step [%.6g, %.6g]: %s, %d iterations, %d status changes%s\n", t, t1,
                   ToString(sub.status), sub.iterations, sub.status_changes, many_changes ? " (halved)" : "");
    if (sub.status == StepSummary::Status::kConverged && !many_changes) {
      take(sub);
      t = t1;
      last.du = std::move(sub.du);
      last.dtheta = std::move(sub.dtheta);
      last.dstrain = sub.dstrain;
      last_load = inc;
      last_valid = true;
      if (sub.iterations <= o.easy_iterations && ++easy >= o.grow_after) dt *= 2, easy = 0;
      stuck = 0;
    } else {
      easy = 0;
      // Newton that never got below 30 % of its start residual: the difficulty is at the
      // start of the sub-step (a near-critical state), not in its length, and halving repeats
      // the same failure. After two such failures in a row, the sub-step is divided by 16
      // (not below 2·min_dt, so that the last tries still halve).
      const bool no_progress = sub.history.size() > 1 && sub.history.back() > 0.3 * sub.history.front();
      stuck = no_progress ? stuck + 1 : 0;
      ++s.n_rejected_substeps;
      const bool exhausted = dt * 0.5 < min_dt || sub.status == StepSummary::Status::kFailure;
      if (exhausted && !restarted && o.restart_substeps > 0 && sub.status != StepSummary::Status::kFailure) {
        // Once more from the start of the step, with fine sub-steps (QuasistaticOptions::
        // restart_substeps): the accepted part of the path is discarded, its work counted.
        restarted = true;
        s.warnings.push_back("no convergence at load fraction " + FormatNumber(t) + " (sub-step " + FormatNumber(dt) +
                             "): " + sub.message + "; restarted from the start of the step with sub-steps of 1/" +
                             std::to_string(o.restart_substeps));
        if (o.verbosity >= 1) std::fprintf(stderr, "  restart from the start of the step: %s\n", s.warnings.back().c_str());
        begin_walk(1.0 / o.restart_substeps);
        min_dt /= o.restart_substeps;  // as many halvings below the new length
        last_valid = false;
        r.slips.clear();
        s.n_substeps = s.n_rattlers_removed = s.n_rattlers_rejoined = 0;
        continue;
      }
      if (exhausted) {
        s.status = sub.status;
        if (sub.status == StepSummary::Status::kNoConvergence &&
            quasistatic::NegativePivots(cur, rattler, load, o) > 0)
          s.status = StepSummary::Status::kUnstable;
        std::ostringstream os;
        os << "at load fraction " << t << " (sub-step " << dt << "): " << sub.message;
        if (s.status == StepSummary::Status::kUnstable) os << "; the tangent is indefinite (no nearby equilibrium)";
        s.message = os.str();
        break;
      }
      dt = stuck >= 2 ? std::max(dt / 16, std::min(0.5 * dt, 2 * min_dt)) : 0.5 * dt;
    }
    if (s.n_substeps + s.n_rejected_substeps >= o.max_substeps && t < 1.0) {
      s.status = StepSummary::Status::kNoConvergence;
      s.message = "sub-step budget exhausted at load fraction " + FormatNumber(t);
      break;
    }
  }
  if (t >= 1.0) {
    s.status = StepSummary::Status::kConverged;
    r.state = std::move(cur);
    if (rattler_out) *rattler_out = rattler;
  }
  if (o.verbosity >= 1)
    std::fprintf(stderr,
                 "  step cpu so far: evaluate %.3f, assemble %.3f, factor %.3f (%d), krylov %.3f (%d), relax %.3f s\n",
                 variational.cpu_evaluate, variational.cpu_assemble, variational.cpu_factor, variational.factorizations,
                 variational.cpu_krylov, variational.krylov_iterations, variational.cpu_relax);
  s.factorizations = variational.factorizations - factorizations0;
  s.krylov_iterations = variational.krylov_iterations - krylov0;
  s.symbolic_analyses = variational.cholesky.analyses() - analyses0;
  Finish(start, r, t0, against);
  if (s.ok() && !s.residuals.Below(o.tol)) {
    s.status = StepSummary::Status::kNoConvergence;
    s.message = StatewideCheckFailure(r, rattler_out);
  }
  return r;
}

namespace {
// InputError unless `tol` is above what double precision resolves on `state` in the
// solver's unknowns (IncrementRoundingFloor): below it every sub-step would stall, be halved
// and fail (20 s on 1400 disks at --tol 1e-12, κ = 10⁴, before this check).
void RequireReachableTolerance(const State& state, double tol) {
  RequireResolvableTolerance(tol, ReachableToleranceBound(state), "quasistatic", "on this state", [&] {
    return "K_N.eps.d/P = " + FormatNumber(IncrementRoundingFloor(state)) +
           " P.d (d the largest diameter; the solver's residual stalls at 1.8-3 of it near an equilibrium), " +
           FormatNumber(kIncrementFloorFactor) + " of which is the bound";
  });
}

// The checks of a solve's inputs (InputError naming what is wrong).
void ValidateInputs(const State& state, const QuasistaticOptions& options) {
  options.Validate();
  state.Validate();
  state.params.Validate();
  RequireReachableTolerance(state, options.tol);
}
}  // namespace

QuasistaticSolver::QuasistaticSolver(const State& state, const QuasistaticOptions& options)
    : impl_(std::make_unique<Impl>()) {
  ValidateInputs(state, options);
  Impl& m = *impl_;
  m.options = options;
  m.input = state;
  m.rattler = FindRattlers(state);
  const Residuals res = ComputeResiduals(state, m.rattler);
  if (!res.Below(options.tol)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "input state not in equilibrium to tol = %.3g (max|F| %.3g, max|M| %.3g, stress error %.3g)",
                  options.tol, res.max_force, res.max_moment, res.max_stress_error);
    Require(options.input_policy == InputPolicy::kPolish && res.Max() <= options.max_input_residual,
            std::string("quasistatic: ") + buf +
                (options.input_policy == InputPolicy::kPolish ? "; beyond max_input_residual, refused" : "; refused"));
    StepControl c;
    for (int a = 0; a < 3; ++a) {
      c.stress_controlled[a] = state.control.IsStressControlled(a);
      c.stress_target[a] = c.stress_controlled[a] ? state.control.value[a] : 0.0;
    }
    std::vector<bool> r;
    m.last_valid = false;
    StepResult p = m.Step(state, m.rattler, c, &r, /*remove_imbalance=*/true);
    Require(p.summary.ok(), std::string("quasistatic: ") + buf + "; polishing failed: " + p.summary.BriefReport());
    m.warnings.push_back(std::string(buf) + "; polished first (" + p.summary.BriefReport() + ")");
    m.input = std::move(p.state);
    m.rattler = FindRattlers(m.input);
  }
  m.stress0 = StressVec3(m.input);
}

QuasistaticSolver::~QuasistaticSolver() = default;

const State& QuasistaticSolver::state() const { return impl_->input; }
Vec3 QuasistaticSolver::stress() const { return impl_->stress0; }
const std::vector<std::string>& QuasistaticSolver::warnings() const { return impl_->warnings; }

StepResult QuasistaticSolver::SolveStep(const StepControl& control) {
  impl_->last_valid = false;
  StepResult r = impl_->Step(impl_->input, impl_->rattler, control, nullptr);
  r.summary.warnings.insert(r.summary.warnings.begin(), impl_->warnings.begin(), impl_->warnings.end());
  return r;
}

PathResult QuasistaticSolver::FollowStressPath(const Vec3& direction, double base, const std::vector<double>& amplitudes) {
  Require(direction.allFinite() && direction.norm() > 0, "FollowStressPath: the direction must be finite and non-zero");
  Require(std::isfinite(base) && base > 0, "FollowStressPath: base = " + FormatNumber(base) + ": must be > 0");
  Require(!amplitudes.empty(), "FollowStressPath: no amplitudes");
  for (size_t k = 0; k < amplitudes.size(); ++k)
    Require(std::isfinite(amplitudes[k]) && amplitudes[k] > 0 && (k == 0 || amplitudes[k] > amplitudes[k - 1]),
            "FollowStressPath: amplitudes must be finite, > 0 and increasing");
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  const Vec3 unit = direction / direction.norm();
  PathResult out;
  StepSummary& total = out.summary;
  total.warnings = m.warnings;
  total.status = StepSummary::Status::kConverged;
  State cur = m.input;
  std::vector<bool> rattler = m.rattler;
  std::vector<ContactSlip> slips;
  const ContactNormals input_normals(m.input);  // matched against every record's state
  m.last_valid = false;
  for (double amp : amplitudes) {
    const Vec3 dsig = amp * base * unit;
    std::vector<bool> next_rattler;
    StepResult seg = m.Step(cur, rattler, StressStep(m.stress0 + dsig), &next_rattler, /*remove_imbalance=*/false,
                            &input_normals);
    const StepSummary& s = seg.summary;
    total.iterations += s.iterations;
    total.linear_solves += s.linear_solves;
    total.factorizations += s.factorizations;
    total.krylov_iterations += s.krylov_iterations;
    total.symbolic_analyses += s.symbolic_analyses;
    total.residual_history.insert(total.residual_history.end(), s.residual_history.begin(), s.residual_history.end());
    total.n_substeps += s.n_substeps;
    total.n_rejected_substeps += s.n_rejected_substeps;
    total.n_rattlers_removed += s.n_rattlers_removed;
    total.n_rattlers_rejoined += s.n_rattlers_rejoined;
    total.n_stall_relaxations += s.n_stall_relaxations;
    total.n_early_rebuilds += s.n_early_rebuilds;
    total.n_moved_searches += s.n_moved_searches;
    if (!s.ok()) {
      total.status = s.status;
      total.message = "amplitude " + FormatNumber(amp) + ": " + s.message;
      break;
    }
    MergeSlips(slips, seg.slips);
    PathRecord rec;
    rec.amplitude = amp;
    rec.dsig = dsig;
    rec.deps = StrainVec3(seg.state.cell, m.input.cell);
    rec.summary = s;  // its opened and created contacts counted against the input (Step)
    rec.summary.n_slid = static_cast<int>(slips.size());
    rec.slips = slips;
    total.residuals = s.residuals;
    total.n_sliding = s.n_sliding;
    total.n_opened = rec.summary.n_opened;
    total.n_created = rec.summary.n_created;
    total.n_slid = rec.summary.n_slid;
    cur = std::move(seg.state);
    rattler = std::move(next_rattler);
    if (m.options.keep_states) rec.state = cur;
    out.records.push_back(std::move(rec));
  }
  total.seconds = Seconds(t0);
  return out;
}

StepResult SolveStep(const State& state, const StepControl& control, const QuasistaticOptions& options) {
  QuasistaticSolver solver(state, options);
  return solver.SolveStep(control);
}

PathResult FollowStressPath(const State& state, const Vec3& direction, double base,
                            const std::vector<double>& amplitudes, const QuasistaticOptions& options) {
  QuasistaticSolver solver(state, options);
  return solver.FollowStressPath(direction, base, amplitudes);
}

StepResult Polish(const State& state, const QuasistaticOptions& options) {
  ValidateInputs(state, options);
  QuasistaticSolver::Impl m;
  m.options = options;
  StepControl c;
  for (int a = 0; a < 3; ++a) {
    c.stress_controlled[a] = state.control.IsStressControlled(a);
    c.stress_target[a] = c.stress_controlled[a] ? state.control.value[a] : 0.0;
  }
  const std::vector<bool> rattler = FindRattlers(state);
  // In equilibrium as the solver sees the state: forces from its positions (its unknowns are
  // increments about them), not the stored ones, which may be those of positions before
  // their rounding (ResidualsOfPositions).
  if (ResidualsOfPositions(state).Below(options.tol)) {
    StepResult r;
    r.state = state;
    r.summary.status = StepSummary::Status::kConverged;
    r.summary.message = "already in equilibrium";
    Finish(state, r, std::chrono::steady_clock::now());
    return r;
  }
  return m.Step(state, rattler, c, nullptr, /*remove_imbalance=*/true);
}

}  // namespace granprobe
