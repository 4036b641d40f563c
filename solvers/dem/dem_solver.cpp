#include "solvers/dem/dem_solver.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "src/model/error.h"

namespace granprobe {

namespace {
constexpr std::int64_t kDivergenceCheck = 1000;  // steps between finiteness checks

Observation ToObservation(const DemObservation& d, int n) {
  Observation o;
  o.step = d.step;
  o.time = d.time;
  o.stress = d.stress;
  o.strain = d.strain;
  o.n_disks = n;
  o.n_contacts = d.n_contacts;
  o.n_sliding = d.n_sliding;
  o.kinetic_energy = d.kinetic_energy;
  return o;
}
}  // namespace

void RequireReachableDemTolerance(const State& state, double tol) {
  RequireResolvableTolerance(tol, DemToleranceBound(state), "dem", "in this state's positions", [&] {
    return "K_N.eps.L/P = " + FormatNumber(RoundingFloor(state)) +
           " P.d (L the largest entry of the cell matrix; the explicit engine's residual stalls at 1-2.4 of it), " +
           FormatNumber(kDemFloorFactor) + " of which is the bound";
  });
}

DemSolver::DemSolver(const DemSolverOptions& options) : options_(options) { options_.Validate(); }

void ClearDemData(State& state) {
  for (auto it = state.extra.begin(); it != state.extra.end();) {
    if (it->first.rfind("dem.", 0) == 0)
      it = state.extra.erase(it);
    else
      ++it;
  }
}

AdvanceSummary DemSolver::Advance(State& state, const StopRule& rule, const AdvanceOptions& options) {
  options.Validate();
  if (rule.equilibrium_tol > 0) RequireReachableDemTolerance(state, rule.equilibrium_tol);
  const auto t0 = std::chrono::steady_clock::now();
  DemEngine engine(state, rule.relaxation ? options_.relaxation : options_.loading);
  const int n = state.NumDisks();
  const std::int64_t check = options.check_every;
  std::int64_t ckpt = options.checkpoint_every;
  if (ckpt > 0 && ckpt % check != 0) ckpt += check - ckpt % check;
  const std::int64_t start = engine.step();

  AdvanceSummary summary;
  double last_residual = -1;
  auto observe = [&]() {
    Observation o = ToObservation(engine.Observe(), n);
    o.residual = last_residual;
    return o;
  };
  auto test = [&]() -> bool {
    if (rule.until && rule.until(observe())) {
      state = engine.ExportState();
      return true;
    }
    if (rule.equilibrium_tol <= 0) return false;
    const Residuals r = engine.StaticResiduals();
    last_residual = r.Max();
    if (r.Below(rule.equilibrium_tol)) {
      State st = engine.ExportState();
      // Confirmation by the shared criterion on the exported (static) configuration.
      if (ComputeResiduals(st, FindRattlers(st)).Below(rule.equilibrium_tol)) {
        state = std::move(st);
        return true;
      }
    }
    return false;
  };

  bool done = test();
  bool diverged = false;
  std::string divergence;
  bool in_checkpoint = false;
  try {
    while (!done) {
      if (engine.step() - start >= options.max_steps) break;
      engine.Step();
      const std::int64_t s = engine.step();
      // A diverging integration (time step too large, a huge overlap) is a failure, never a
      // state: checked every kDivergenceCheck steps and before each checkpoint.
      if (s % kDivergenceCheck == 0 || (ckpt > 0 && s % ckpt == 0)) {
        const DemObservation o = engine.Observe();
        if (!o.stress.allFinite() || !std::isfinite(o.kinetic_energy)) {
          diverged = true;
          break;
        }
      }
      if (options.observer && s % options.observe_every == 0)
        options.observer(observe());
      if (s % check == 0) {
        done = test();
        if (done) break;
      }
      if (ckpt > 0 && options.checkpoint && s % ckpt == 0) {
        engine.ForceRebuild();
        const State snapshot = engine.ExportState();
        in_checkpoint = true;  // the writer's own errors are not a divergence
        options.checkpoint(snapshot);
        in_checkpoint = false;
      }
    }
  } catch (const InputError& e) {
    // A diverged configuration fails the model's own checks (e.g. a cell matrix that is no
    // longer finite) inside the engine: the same failure, with that reason.
    if (in_checkpoint) throw;
    diverged = true;
    divergence = std::string(" (") + e.what() + ")";
  }
  summary.steps = engine.step() - start;
  if (diverged) {  // `state` keeps its input value: nothing non-finite leaves the engine
    summary.status = AdvanceSummary::Status::kFailure;
    summary.message = "the integration diverged (non-finite stress or kinetic energy) at step " +
                      std::to_string(engine.step()) + divergence +
                      "; the state is left as it was given (time step too large?)";
    summary.last = ObserveState(state);
    summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return summary;
  }
  if (!done) state = engine.ExportState();
  summary.status = done ? AdvanceSummary::Status::kConverged : AdvanceSummary::Status::kNoConvergence;
  if (!done) summary.message = "step budget of " + std::to_string(options.max_steps) + " exhausted";
  summary.residuals = ComputeResiduals(state, FindRattlers(state));
  summary.last = observe();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace granprobe
