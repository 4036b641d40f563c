#include "src/protocols/probe.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <numbers>
#include <sstream>

#include "solvers/dem/dem_solver.h"
#include "src/analysis/moduli.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "src/model/packing_check.h"
#include "src/protocols/equilibrate.h"

namespace granprobe {

namespace {

// The DEM relaxes a state to this residual before the quasistatic polish (RunProbes), within
// this many steps (the 5600-disk 1.8 stop needs 39 790 from 10⁻⁴; 200 000 take about a
// minute at 5600 disks).
constexpr double kPrePolishTol = 1e-8;
constexpr std::int64_t kPrePolishMaxSteps = 200'000;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string Format(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, d);
  return buf;
}

// Status names of the table (probe_table.h): converged | no_convergence | unstable |
// load_limit | failure; "not_reached" for the amplitudes after a failure.
std::string StatusName(StepSummary::Status s) {
  switch (s) {
    case StepSummary::Status::kConverged: return "converged";
    case StepSummary::Status::kNoConvergence: return "no_convergence";
    case StepSummary::Status::kUnstable: return "unstable";
    case StepSummary::Status::kLoadLimit: return "load_limit";
    case StepSummary::Status::kFailure: return "failure";
  }
  return "failure";
}

// Normal forces of the contacts of a record state, looked up by unordered pair and normal.
class NormalForceLookup {
 public:
  explicit NormalForceLookup(const State& st) : st_(st) {
    for (int c = 0; c < static_cast<int>(st.contacts.size()); ++c)
      by_pair_.emplace(std::minmax(st.contacts[c].i, st.contacts[c].j), c);
  }
  double operator()(const ContactSlip& s) const {
    const auto [lo, hi] = by_pair_.equal_range(std::minmax(s.i, s.j));
    for (auto it = lo; it != hi; ++it) {
      const Contact& k = st_.contacts[it->second];
      Vec2 n = st_.Branch(k).normalized();
      if (k.i != s.i) n = -n;
      if (n.dot(s.normal) > 0.9) return k.fn;
    }
    return 0.0;
  }

 private:
  const State& st_;
  std::multimap<std::pair<int, int>, int> by_pair_;
};

double NormalAngle(const Vec2& n) {
  double a = std::atan2(n[1], n[0]) * 180.0 / std::numbers::pi;
  while (a < 0) a += 180.0;
  while (a >= 180.0) a -= 180.0;
  return a;
}

// The ipopt path: each amplitude as one step from σ₀ (an independent cross-check).
PathResult IpoptPath(const State& s0, const Vec3& sigma0, const Vec3& unit, const ProbeOptions& o,
                     const QuasistaticOptions& q) {
  PathResult out;
  out.summary.status = StepSummary::Status::kConverged;
  const auto t0 = std::chrono::steady_clock::now();
  for (double amp : o.amplitudes) {
    const Vec3 dsig = amp * o.base * unit;
    StepResult r = SolveStepIpopt(s0, StressStep(sigma0 + dsig), q);
    out.summary.iterations += r.summary.iterations;
    if (!r.summary.ok()) {
      out.summary.status = r.summary.status;
      out.summary.message = "amplitude " + FormatNumber(amp) + ": " + r.summary.message;
      out.summary.residuals = r.summary.residuals;
      break;
    }
    PathRecord rec;
    rec.amplitude = amp;
    rec.dsig = dsig;
    rec.deps = StrainVec3(r.state.cell, s0.cell);
    rec.summary = r.summary;
    rec.slips = std::move(r.slips);
    rec.state = std::move(r.state);
    out.records.push_back(std::move(rec));
  }
  out.summary.seconds = Seconds(t0);
  return out;
}

// The cost of the amplitude that failed: the path's wall time and iterations less those of its
// converged amplitudes (each PathRecord carries its own segment's cost, the path summary the
// whole path's), so that the rows of a direction add up to the path's cost, never twice it.
struct Cost {
  double seconds = 0;
  int iterations = 0;
};
Cost FailedAmplitudeCost(const PathResult& path) {
  Cost c{path.summary.seconds, path.summary.iterations};
  for (const PathRecord& rec : path.records) {
    c.seconds -= rec.summary.seconds;
    c.iterations -= rec.summary.iterations;
  }
  return {std::max(0.0, c.seconds), std::max(0, c.iterations)};
}

}  // namespace

const char* ToString(ProbeSolver solver) {
  switch (solver) {
    case ProbeSolver::kQuasistatic: return "quasistatic";
    case ProbeSolver::kDem: return "dem";
    case ProbeSolver::kIpopt: return "ipopt";
  }
  return "unknown";
}

ProbeSolver ParseProbeSolver(const std::string& name) {
  if (name == "quasistatic") return ProbeSolver::kQuasistatic;
  if (name == "dem") return ProbeSolver::kDem;
  if (name == "ipopt") return ProbeSolver::kIpopt;
  throw InputError("--solver " + name + ": unknown solver (quasistatic, dem or ipopt)");
}

double ProbeOptions::Tolerance() const {
  if (tol > 0) return tol;
  return solver == ProbeSolver::kDem ? 1e-4 : 1e-9;
}

void ProbeOptions::Validate() const {
  Require(std::isfinite(base) && base > 0, "ProbeOptions::base = " + FormatNumber(base) + ": must be > 0");
  Require(std::isfinite(tol) && tol >= 0, "ProbeOptions::tol = " + FormatNumber(tol) + ": must be >= 0");
  Require(!amplitudes.empty(), "ProbeOptions::amplitudes: empty");
  for (size_t a = 0; a < amplitudes.size(); ++a)
    Require(std::isfinite(amplitudes[a]) && amplitudes[a] > 0 && (a == 0 || amplitudes[a] > amplitudes[a - 1]),
            "ProbeOptions::amplitudes: must be finite, > 0 and increasing");
  Require(polish_substeps >= 0,
          "ProbeOptions::polish_substeps = " + std::to_string(polish_substeps) + ": must be >= 0");
  Require(std::isfinite(slip_threshold) && slip_threshold >= 0,
          "ProbeOptions::slip_threshold = " + std::to_string(slip_threshold) + ": must be >= 0");
  QuasistaticOptions q = quasistatic;
  q.tol = Tolerance();
  q.max_input_residual = std::max(q.max_input_residual, q.tol);
  q.Validate();
  DemProbeOptions d = dem;
  d.tol = Tolerance();
  d.Validate();
}

std::string ProbeRunSummary::BriefReport() const {
  std::ostringstream os;
  os << n_directions << " directions, " << records.size() << " records, " << n_failed << " failed, " << seconds
     << " s";
  return os.str();
}

ProbeStart PrepareProbeStart(const State& state, const ProbeOptions& options, bool compute_moduli) {
  options.Validate();
  state.Validate();
  const double tol = options.Tolerance();
  ProbeStart out;

  // σ₀: the measured stress, all three components stress-controlled at it.
  State& s0 = out.s0;
  s0 = state;
  EvaluateContacts(s0);
  {
    const Vec3 sig = StressVec3(s0);
    s0.control = s0.control.WithStress({sig[0], sig[1], sig[2]});
  }
  const std::vector<bool> rattler0 = FindRattlers(s0);
  RequireBackbone(s0, rattler0, "probe: state " + options.state_id);
  const Residuals r0 = ComputeResiduals(s0, rattler0);
  out.input_residual = r0.Max();

  const QuasistaticOptions q = ProbeQuasistaticOptions(options);
  if (!r0.Below(tol)) {
    const std::string what = "state " + options.state_id + " is not in equilibrium to --tol " + Format("%.3g", tol) +
                             ": " + Format("max|F| %.3g P.d, max|M| %.3g P.d^2", r0.max_force, r0.max_moment);
    // A state equilibrated further than its stored positions can hold reads back with the
    // forces of their rounding (RoundingFloor). Equilibrating it again need not lower that;
    // the polish, on the solver's own unknowns, does.
    const double floor = RoundingFloor(s0);
    const bool at_floor = r0.Max() < kRoundingFloorFactor * floor;
    const std::string floor_note = Format("this is within %g K_N.eps.L = %.3g P.d, the rounding floor of its stored "
                                          "positions, which equilibrating again may not lower",
                                          kRoundingFloorFactor, kRoundingFloorFactor * floor);
    std::string advice;
    if (options.polish_offered)
      advice = at_floor ? " (pass --polish: " + floor_note + ")" : " (equilibrate it first, or pass --polish)";
    else
      advice = at_floor ? " (" + floor_note + ": use a --tol above its residual)"
                        : " (equilibrate it first: granprobe equilibrate)";
    Require(options.polish, what + advice);
    // DEM relaxation (the engine's tuned drag) to `relax_tol`: the whole polish of the explicit
    // solver, the first stage of the others.
    auto relax = [&](State& st, double relax_tol, std::int64_t max_steps) {
      DemSolverOptions dso;
      dso.relaxation = options.dem.dem;
      dso.check_every = options.dem.check_every;
      DemSolver engine(dso);
      EquilibrateOptions eo;
      eo.tol = relax_tol;
      eo.max_steps = max_steps;
      return Equilibrate(st, engine, eo);
    };
    std::string how;  // what the polish did
    if (options.solver == ProbeSolver::kDem) {
      const AdvanceSummary a = relax(s0, tol, options.dem.max_steps);
      how = "relaxed by the DEM (" + std::to_string(a.steps) + " steps)";
      Require(a.ok(), what + "; polishing by DEM relaxation failed: " + a.BriefReport());
    } else {
      // Quasistatic and Ipopt: the quasistatic polish of the input, within polish_substeps
      // sub-steps (no restart). If that fails (or polish_substeps = 0), the DEM first relaxes
      // the state to kPrePolishTol and the quasistatic polish takes it from there; a
      // relaxation that does not converge is kept only if it lowered the residual. The DEM
      // came first while the semismooth sub-step crawled through such polishes near a stress
      // peak; the variational one polishes the biaxial stops directly, in a tenth of the
      // relaxation's time (docs/performance.md, eleventh session).
      const bool try_direct = options.polish_substeps > 0;
      StepResult p;
      if (try_direct) {
        QuasistaticOptions direct = q;
        direct.max_substeps = options.polish_substeps;
        direct.restart_substeps = 0;
        p = Polish(s0, direct);
      }
      if (try_direct && p.summary.ok()) {
        s0 = p.state;
        how = "by the quasistatic solver (" + std::to_string(p.summary.iterations) + " Newton iterations)";
      } else {
        State relaxed = s0;
        const AdvanceSummary a =
            relax(relaxed, std::max(tol, kPrePolishTol), std::min(options.dem.max_steps, kPrePolishMaxSteps));
        const double relaxed_residual = ComputeResiduals(relaxed, FindRattlers(relaxed)).Max();
        const bool keep = a.ok() || relaxed_residual < r0.Max();
        if (keep) s0 = std::move(relaxed);
        how = (try_direct ? "the quasistatic polish of the input failed (" + p.summary.BriefReport() + "); "
                          : std::string()) +
              (keep ? "relaxed by the DEM to " + Format("%.3g", relaxed_residual) + " (" + std::to_string(a.steps) +
                          " steps)"
                    : std::string("the DEM relaxation discarded (it did not lower the residual)"));
        if (!a.ok())
          out.warnings.push_back("the DEM relaxation before the quasistatic polish did not converge (" +
                                 a.BriefReport() + ")" + (keep ? "; its state is polished" : "; the input is polished"));
        const StepResult p2 = Polish(s0, q);
        Require(p2.summary.ok(), what + "; polishing failed: " + p2.summary.BriefReport());
        s0 = p2.state;
        how += ", then by the quasistatic solver (" + std::to_string(p2.summary.iterations) + " Newton iterations)";
      }
    }
    const Residuals r1 = ComputeResiduals(s0, FindRattlers(s0));
    out.warnings.push_back(what + "; polished to " + Format("%.3g", r1.Max()) + ": " + how);
    const Vec3 sig = StressVec3(s0);
    s0.control = s0.control.WithStress({sig[0], sig[1], sig[2]});
  }
  out.stress0 = StressVec3(s0);
  if (compute_moduli) ComputeProbeModuli(out);
  return out;
}

void ComputeProbeModuli(ProbeStart& start) {
  const ModuliSummary ms = ComputeModuli(start.s0, ModuliOptions{});
  start.moduli_ok = ms.ok();
  if (ms.ok()) {
    start.moduli = ms.C * (start.s0.params.kn / start.s0.params.pressure);
  } else {
    start.moduli.setConstant(kNaN);
    start.warnings.push_back("moduli of the state failed (" + ms.BriefReport() + "): deps_e, deps_p are NaN");
  }
}

QuasistaticOptions ProbeQuasistaticOptions(const ProbeOptions& options) {
  QuasistaticOptions q = options.quasistatic;
  q.tol = options.Tolerance();
  q.keep_states = true;
  q.input_policy = InputPolicy::kRefuse;
  return q;
}

ProbeDirectionResult RunProbeDirection(const ProbeStart& start, const ProbeDirection& dir, int index,
                                       const ProbeOptions& options, QuasistaticSolver* solver) {
  Require(dir.unit.allFinite() && dir.unit.norm() > 1e-12,
          "probe: direction " + std::to_string(index) + " (" + dir.label + ") is zero or not finite");
  const Vec3 unit = dir.unit.normalized();
  const QuasistaticOptions q = ProbeQuasistaticOptions(options);
  PathResult path;
  switch (options.solver) {
    case ProbeSolver::kQuasistatic: {
      std::unique_ptr<QuasistaticSolver> own;
      if (!solver) solver = (own = std::make_unique<QuasistaticSolver>(start.s0, q)).get();
      path = solver->FollowStressPath(unit, options.base, options.amplitudes);
      break;
    }
    case ProbeSolver::kDem: {
      DemProbeOptions dem = options.dem;
      dem.tol = options.Tolerance();
      dem.keep_states = true;
      path = FollowStressPathDem(start.s0, unit, options.base, options.amplitudes, dem);
      break;
    }
    case ProbeSolver::kIpopt: path = IpoptPath(start.s0, start.stress0, unit, options, q); break;
  }
  ProbeDirectionResult out;
  for (size_t a = 0; a < options.amplitudes.size(); ++a) {
    ProbeRecord r;
    r.state = options.state_id;
    r.direction = index;
    r.label = dir.label;
    r.alpha = dir.AlphaDegrees();
    r.k = options.amplitudes[a];
    r.dsig = r.k * options.base * unit;
    r.solver = ToString(options.solver);
    if (a < path.records.size()) {
      PathRecord& rec = path.records[a];
      r.deps = rec.deps;
      r.status = "converged";
      r.iterations = rec.summary.iterations;
      r.residual = rec.summary.residuals.Max();
      r.n_opened = rec.summary.n_opened;
      r.n_created = rec.summary.n_created;
      r.n_rattlers_removed = rec.summary.n_rattlers_removed;
      r.seconds = rec.summary.seconds;
      const double threshold = options.slip_threshold * rec.deps.norm();
      const NormalForceLookup fn(rec.state);
      for (const ContactSlip& c : rec.slips) {
        if (!(std::abs(c.slip) > threshold)) continue;
        ++r.n_sliding;
        SlidingRecord sr;
        sr.state = options.state_id;
        sr.direction = index;
        sr.k = r.k;
        sr.i = c.i;
        sr.j = c.j;
        sr.normal_angle = NormalAngle(c.normal);
        sr.slip = c.slip;
        sr.fn = fn(c);
        out.sliding.push_back(sr);
      }
      DecomposeStrain(start.moduli, r);
      rec.state = State{};  // release memory early
    } else {
      r.deps = Vec3::Constant(kNaN);
      r.deps_e = start.moduli_ok ? Vec3(start.moduli.lu().solve(r.dsig)) : Vec3::Constant(kNaN);
      r.deps_p = Vec3::Constant(kNaN);
      if (a == path.records.size()) {
        const Cost cost = FailedAmplitudeCost(path);
        r.status = StatusName(path.summary.status);
        r.iterations = cost.iterations;
        r.residual = path.summary.residual_history.empty() ? path.summary.residuals.Max()
                                                           : path.summary.residual_history.back();
        r.seconds = cost.seconds;
      } else {
        r.status = "not_reached";
        r.residual = kNaN;
      }
    }
    out.records.push_back(r);
  }
  for (const PathRecord& rec : path.records)  // e.g. an unload–reload retry on the way
    for (const std::string& w : rec.summary.warnings)
      out.warnings.push_back("direction " + std::to_string(index) + " (" + dir.label + "), k = " +
                             Format("%g", rec.amplitude) + ": " + w);
  if (!path.summary.ok()) {
    out.failed = true;
    out.failure = StatusName(path.summary.status) + ": " + path.summary.message;
    out.warnings.push_back("direction " + std::to_string(index) + " (" + dir.label + "): " + out.failure);
  }
  return out;
}

ProbeRunSummary RunProbes(const State& state, const std::vector<ProbeDirection>& directions,
                          const ProbeOptions& options, const ProbeProgress& progress) {
  options.Validate();
  Require(!directions.empty(), "probe: no directions");
  for (size_t d = 0; d < directions.size(); ++d)
    Require(directions[d].unit.allFinite() && directions[d].unit.norm() > 1e-12,
            "probe: direction " + std::to_string(d) + " (" + directions[d].label + ") is zero or not finite");
  const auto t_all = std::chrono::steady_clock::now();
  ProbeStart start = PrepareProbeStart(state, options);
  ProbeRunSummary out;
  out.n_directions = static_cast<int>(directions.size());
  out.input_residual = start.input_residual;
  out.stress0 = start.stress0;
  out.moduli = start.moduli;
  out.warnings = start.warnings;

  // One quasistatic solver for all the directions of the state (its symbolic analyses reused).
  std::unique_ptr<QuasistaticSolver> qs;
  if (options.solver == ProbeSolver::kQuasistatic)
    qs = std::make_unique<QuasistaticSolver>(start.s0, ProbeQuasistaticOptions(options));
  for (int d = 0; d < out.n_directions; ++d) {
    ProbeDirectionResult r = RunProbeDirection(start, directions[d], d, options, qs.get());
    out.warnings.insert(out.warnings.end(), r.warnings.begin(), r.warnings.end());
    out.n_failed += r.failed;
    if (progress) progress(d, r.records);
    out.records.insert(out.records.end(), r.records.begin(), r.records.end());
    out.sliding.insert(out.sliding.end(), r.sliding.begin(), r.sliding.end());
  }
  out.seconds = Seconds(t_all);
  return out;
}

}  // namespace granprobe
