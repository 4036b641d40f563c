#include "src/protocols/biaxial.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/protocols/protocol_util.h"

namespace granprobe {

namespace {

constexpr const char* kStageKey = "biaxial.stage";  // {stop index, phase 0 load / 1 relax}
constexpr const char* kCurveKey = "biaxial.curve";  // rows, flattened

enum Col { kStep, kTime, kEps11, kEps22, kEps12, kEpsV, kS11, kS22, kS12, kRatio, kQp, kZ, kSliding, kPhase, kNCols };

std::vector<double> Row(const Observation& o, int phase) {
  std::vector<double> r(kNCols);
  const double s12 = o.stress[2] / std::sqrt(2.0);
  const double p = 0.5 * (o.stress[0] + o.stress[1]);
  const double q = std::hypot(0.5 * (o.stress[0] - o.stress[1]), s12);
  r[kStep] = static_cast<double>(o.step);
  r[kTime] = o.time;
  r[kEps11] = o.strain[0];
  r[kEps22] = o.strain[1];
  r[kEps12] = o.strain[2] / std::sqrt(2.0);
  r[kEpsV] = o.strain[0] + o.strain[1];
  r[kS11] = o.stress[0];
  r[kS22] = o.stress[1];
  r[kS12] = s12;
  r[kRatio] = o.stress[1] / o.stress[0];
  r[kQp] = q / p;
  r[kZ] = o.n_disks ? 2.0 * o.n_contacts / o.n_disks : 0.0;
  r[kSliding] = o.n_contacts ? static_cast<double>(o.n_sliding) / o.n_contacts : 0.0;
  r[kPhase] = phase;
  return r;
}

std::vector<std::vector<double>> Unflatten(const std::vector<double>& flat) {
  std::vector<std::vector<double>> rows;
  for (size_t k = 0; k + kNCols <= flat.size(); k += kNCols)
    rows.emplace_back(flat.begin() + k, flat.begin() + k + kNCols);
  return rows;
}

std::vector<double> Flatten(const std::vector<std::vector<double>>& rows) {
  std::vector<double> flat;
  flat.reserve(rows.size() * kNCols);
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  return flat;
}

Control LoadingControl(const State& st, double inertia) {
  const double md = st.params.density * std::numbers::pi / 4.0;
  Control c;
  c.mode = {ControlMode::kStress, ControlMode::kStrainRate, ControlMode::kStrainRate};
  c.value = {st.params.pressure, inertia / std::sqrt(md / st.params.pressure), 0.0};
  return c;
}

}  // namespace

const std::vector<std::string>& BiaxialCurveColumns() {
  static const std::vector<std::string> cols{"step", "time", "eps11", "eps22", "eps12", "epsv", "sigma11",
                                             "sigma22", "sigma12", "stress_ratio", "q_over_p", "z",
                                             "sliding_fraction", "phase"};
  return cols;
}

void BiaxialOptions::Validate() const {
  Require(std::isfinite(mu) && mu >= 0, "biaxial: mu = " + FormatNumber(mu) + ": must be >= 0");
  Require(!stops.empty(), "biaxial: stops: at least one stop is required");
  for (size_t k = 0; k < stops.size(); ++k) {
    Require(std::isfinite(stops[k]) && stops[k] > 1.0,
            "biaxial: stops: " + FormatNumber(stops[k]) + " must be > 1 (a ratio sigma22/sigma11)");
    Require(k == 0 || stops[k] > stops[k - 1], "biaxial: stops must be strictly increasing");
  }
  Require(std::isfinite(inertia) && inertia > 0, "biaxial: inertia = " + std::to_string(inertia) + ": must be > 0");
  Require(std::isfinite(tol) && tol > 0, "biaxial: tol = " + FormatNumber(tol) + ": must be > 0");
  Require(std::isfinite(curve_strain) && curve_strain > 0, "biaxial: curve_strain must be > 0");
  Require(max_loading_steps > 0 && max_stop_steps > 0, "biaxial: step budgets must be > 0");
}

std::string BiaxialSummary::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s: %zu stops in %.1f s", ok() ? "CONVERGED" : "FAILED", stops.size(), seconds);
  return message.empty() ? std::string(buf) : std::string(buf) + "; " + message;
}

BiaxialSummary RunBiaxial(State& state, Engine& engine, const BiaxialOptions& options,
                          const BiaxialCallbacks& callbacks, AdvanceOptions advance) {
  options.Validate();
  const auto t0 = std::chrono::steady_clock::now();
  BiaxialSummary summary;
  int stop = 0, phase = 0;
  if (const auto it = state.extra.find(kStageKey); it != state.extra.end() && it->second.size() == 2) {
    stop = static_cast<int>(it->second[0]);
    phase = static_cast<int>(it->second[1]);
    if (const auto c = state.extra.find(kCurveKey); c != state.extra.end()) summary.curve = Unflatten(c->second);
    Require(stop < static_cast<int>(options.stops.size()), "biaxial: the checkpoint is past the last stop");
  } else {
    const Mat2& h = state.cell.h();
    Require(std::abs(h(0, 1)) <= 1e-12 * h(0, 0) && std::abs(h(1, 0)) <= 1e-12 * h(1, 1),
            "biaxial: the initial cell must be rectangular");
    state.params.mu = options.mu;
    state.params.Validate();
    for (Contact& c : state.contacts) c.delta = 0.0;
    EvaluateContacts(state);
    state.extra.erase("dem.force");  // forces of another parameter set are stale
    state.extra.erase("dem.stress");
    state.extra.erase("dem.counts");
    state.reference_cell = state.cell;
    state.cell_rate = Mat2::Zero();
    state.control = LoadingControl(state, options.inertia);
    MarkPhaseStart(state);
    summary.curve.push_back(Row(ObserveState(state), 0));
  }

  const double row_strain = options.curve_strain / state.params.Kappa();
  const auto user_observer = advance.observer;
  const std::int64_t observe_every = advance.observe_every;
  const auto user_checkpoint = advance.checkpoint;
  auto set_stage = [&](State& st) { st.extra[kStageKey] = {static_cast<double>(stop), static_cast<double>(phase)}; };
  advance.checkpoint = [&](const State& st) {
    if (!user_checkpoint) return;
    State copy = st;
    copy.extra[kCurveKey] = Flatten(summary.curve);
    user_checkpoint(copy);
  };

  for (; stop < static_cast<int>(options.stops.size()); ++stop, phase = 0) {
    const double ratio = options.stops[stop];
    BiaxialStop record;
    record.ratio = ratio;
    if (phase == 0) {
      set_stage(state);
      StopRule rule;
      rule.relaxation = false;
      rule.until = [ratio](const Observation& o) { return o.stress[0] > 0 && o.StressRatio() >= ratio; };
      advance.max_steps = RemainingBudget(state, options.max_loading_steps);
      advance.observe_every = advance.check_every;  // curve rows are spaced in strain
      advance.observer = [&](const Observation& o) {
        if (o.strain[1] - summary.curve.back()[kEps22] >= row_strain) summary.curve.push_back(Row(o, 0));
        if (user_observer) user_observer(o);
      };
      const AdvanceSummary load = engine.Advance(state, rule, advance);
      record.loading_steps = load.steps;
      if (!load.ok()) {
        summary.status = load.status;
        summary.message = "loading to sigma22/sigma11 = " + std::to_string(ratio) + ": " + load.BriefReport();
        break;
      }
      // Equilibrate at the stop under constant stress.
      phase = 1;
      state.control = state.control.WithStress({state.params.pressure, ratio * state.params.pressure, 0.0});
      MarkPhaseStart(state);
    }
    set_stage(state);
    StopRule rule;
    rule.equilibrium_tol = options.tol;
    rule.relaxation = true;
    advance.max_steps = RemainingBudget(state, options.max_stop_steps);
    advance.observer = user_observer;
    advance.observe_every = observe_every;
    record.relaxation = engine.Advance(state, rule, advance);
    record.relaxation_steps = record.relaxation.steps;
    if (!record.relaxation.ok()) {
      summary.status = record.relaxation.status;
      summary.message = "equilibrium at sigma22/sigma11 = " + std::to_string(ratio) + ": " +
                        record.relaxation.BriefReport();
      break;
    }
    summary.curve.push_back(Row(ObserveState(state), 1));
    {
      State out = state;
      out.extra.erase(kStageKey);
      out.extra.erase(kCurveKey);
      out.extra.erase(kPhaseStartKey);
      if (callbacks.on_stop) callbacks.on_stop(out, stop, ratio);
    }
    if (callbacks.on_curve) callbacks.on_curve(summary.curve);
    summary.stops.push_back(record);
    // Back to loading from the equilibrated state.
    state.control = LoadingControl(state, options.inertia);
    MarkPhaseStart(state);
  }
  if (stop == static_cast<int>(options.stops.size())) {
    summary.status = AdvanceSummary::Status::kConverged;
    state.extra.erase(kStageKey);
    state.extra.erase(kPhaseStartKey);
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace granprobe
