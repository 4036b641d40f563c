#include "src/protocols/quasistatic_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "src/model/error.h"

namespace granprobe {

namespace {

AdvanceSummary::Status ToAdvance(StepSummary::Status s) {
  switch (s) {
    case StepSummary::Status::kConverged: return AdvanceSummary::Status::kConverged;
    case StepSummary::Status::kNoConvergence: return AdvanceSummary::Status::kNoConvergence;
    default: return AdvanceSummary::Status::kFailure;
  }
}

}  // namespace

void QuasistaticEngineOptions::Validate() const {
  solver.Validate();
  Require(std::isfinite(strain_increment) && strain_increment > 0,
          "QuasistaticEngineOptions::strain_increment = " + std::to_string(strain_increment) + ": must be > 0");
  Require(std::isfinite(max_strain_increment) && max_strain_increment >= strain_increment,
          "QuasistaticEngineOptions::max_strain_increment must be >= strain_increment");
  Require(max_increment_halvings >= 0, "QuasistaticEngineOptions::max_increment_halvings must be >= 0");
}

QuasistaticEngine::QuasistaticEngine(QuasistaticEngineOptions options) : options_(std::move(options)) {
  options_.Validate();
}

AdvanceSummary QuasistaticEngine::Advance(State& state, const StopRule& rule, const AdvanceOptions& adv) {
  adv.Validate();
  const auto t0 = std::chrono::steady_clock::now();
  AdvanceSummary out;
  QuasistaticOptions o = options_.solver;
  if (rule.equilibrium_tol > 0) o.tol = std::min(o.tol, rule.equilibrium_tol);
  const Control control = state.control;
  bool loading = false;
  double max_rate = 0;
  for (int a = 0; a < 3; ++a)
    if (!control.IsStressControlled(a)) max_rate = std::max(max_rate, std::abs(control.value[a]));
  loading = !rule.relaxation && rule.until && max_rate > 0;
  auto finish = [&](AdvanceSummary::Status status, const std::string& message) {
    out.status = status;
    out.message = message;
    out.residuals = ComputeResiduals(state, FindRattlers(state));
    out.last = ObserveState(state, out.residuals.Max());
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };

  if (!loading) {
    // Relaxation: polish at the control (strain-controlled components held fixed).
    const StepResult r = Polish(state, o);
    last_ = r.summary;
    if (!r.summary.ok()) return finish(ToAdvance(r.summary.status), "quasistatic: " + r.summary.BriefReport());
    const std::int64_t iterations = std::max(1, r.summary.iterations);
    state = r.state;
    state.control = control;
    state.step += iterations;
    out.steps = iterations;
    if (adv.observer) adv.observer(ObserveState(state, r.summary.residuals.Max()));
    if (rule.until && !rule.until(ObserveState(state, r.summary.residuals.Max())))
      return finish(AdvanceSummary::Status::kNoConvergence, "equilibrium reached but the stop condition does not hold");
    return finish(AdvanceSummary::Status::kConverged, "quasistatic: " + r.summary.BriefReport());
  }

  // Loading: strain increments on the strain-rate components.
  const double kappa = state.params.Kappa();
  double dt = options_.strain_increment / (kappa * max_rate);
  const double dt_max = options_.max_strain_increment / (kappa * max_rate);
  const double dt_min = dt * std::ldexp(1.0, -options_.max_increment_halvings);
  while (out.steps < adv.max_steps) {
    Vec3 target = Vec3::Zero(), increment = Vec3::Zero();
    std::array<bool, 3> stress{};
    for (int a = 0; a < 3; ++a) {
      stress[a] = control.IsStressControlled(a);
      (stress[a] ? target[a] : increment[a]) = stress[a] ? control.value[a] : control.value[a] * dt;
    }
    StepResult r;
    try {
      r = SolveStep(state, MixedStep(stress, target, increment), o);
    } catch (const InputError& e) {
      return finish(AdvanceSummary::Status::kFailure, std::string("quasistatic loading: ") + e.what());
    }
    last_ = r.summary;
    if (!r.summary.ok()) {
      if (dt * 0.5 < dt_min)
        return finish(ToAdvance(r.summary.status) == AdvanceSummary::Status::kConverged
                          ? AdvanceSummary::Status::kFailure
                          : ToAdvance(r.summary.status),
                      "quasistatic loading increment failed (" + std::string(ToString(r.summary.status)) +
                          "): " + r.summary.message);
      dt *= 0.5;
      continue;
    }
    const double dt_stop = options_.strain_increment / (16 * kappa * max_rate);
    if (dt > dt_stop) {
      // Overshooting the stop condition by a large increment: bisect towards its onset.
      State trial = r.state;
      trial.step = state.step + 1;
      trial.time = state.time + dt;
      if (rule.until(ObserveState(trial, r.summary.residuals.Max()))) {
        dt *= 0.5;
        continue;
      }
    }
    const std::int64_t step = state.step;
    const double time = state.time;
    state = std::move(r.state);
    state.control = control;
    state.step = step + 1;
    state.time = time + dt;
    ++out.steps;
    const Observation obs = ObserveState(state, r.summary.residuals.Max());
    if (adv.observer) adv.observer(obs);
    if (rule.until(obs)) return finish(AdvanceSummary::Status::kConverged, "");
    if (r.summary.iterations <= 3 * o.easy_iterations) dt = std::min(dt * 1.5, dt_max);
  }
  return finish(AdvanceSummary::Status::kNoConvergence, "increment budget exhausted");
}

}  // namespace granprobe
