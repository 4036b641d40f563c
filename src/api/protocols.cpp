// Public protocols (include/granprobe/protocols.h): assembly, equilibrate and biaxial over the
// engines, with the CLI's engine settings.
#include <memory>
#include <string>
#include <utility>

#include <granprobe/protocols.h>
#include <granprobe/version.h>
#include "solvers/dem/dem_solver.h"
#include "src/api/convert.h"
#include "src/model/error.h"
#include "src/protocols/assembly.h"
#include "src/protocols/biaxial.h"
#include "src/protocols/equilibrate.h"
#include "src/protocols/quasistatic_engine.h"

namespace granprobe::api {

namespace {

// Frictionless assembly from a gas relaxes fastest with a weak drag (docs/dem.md), as
// `granprobe assemble`.
constexpr double kAssemblyDrag = 0.01;

std::unique_ptr<granprobe::Engine> MakeEngine(Engine engine, double relaxation_drag = -1) {
  if (engine == Engine::kQuasistatic) return std::make_unique<QuasistaticEngine>(QuasistaticEngineOptions{});
  DemSolverOptions o;
  if (relaxation_drag >= 0) o.relaxation.drag = relaxation_drag;
  // The loading phases share the numerical settings, without the relaxation drag (as the CLI).
  o.loading.dt_fraction = o.relaxation.dt_fraction;
  o.loading.skin = o.relaxation.skin;
  o.loading.cell_damping = o.relaxation.cell_damping;
  o.loading.cell_mass = o.relaxation.cell_mass;
  o.Validate();
  return std::make_unique<DemSolver>(o);
}

AdvanceOptions MakeAdvance(const ProgressCallback& progress, std::int64_t observe_every) {
  AdvanceOptions adv;
  adv.observe_every = observe_every;
  if (progress)
    adv.observer = [progress](const Observation& o) {
      progress(Progress{o.step, o.time, ToApi(o.stress), o.n_contacts, o.residual});
    };
  return adv;
}

Status ToApi(granprobe::AdvanceSummary::Status s) {
  switch (s) {
    case granprobe::AdvanceSummary::Status::kConverged: return Status::kConverged;
    case granprobe::AdvanceSummary::Status::kNoConvergence: return Status::kNoConvergence;
    default: return Status::kFailure;
  }
}

AdvanceSummary ToApi(const granprobe::AdvanceSummary& s) {
  AdvanceSummary out;
  out.status = ToApi(s.status);
  out.message = s.message;
  out.steps = s.steps;
  out.max_force_residual = s.residuals.max_force;
  out.max_moment_residual = s.residuals.max_moment;
  out.max_stress_residual = s.residuals.max_stress_error;
  out.seconds = s.seconds;
  return out;
}

granprobe::AssemblyOptions FromApi(const AssembleOptions& o) {
  granprobe::AssemblyOptions a;
  a.n = o.n;
  a.kappa = o.kappa;
  a.seed = o.seed;
  a.tol = o.tol;
  a.gas_solid_fraction = o.gas_solid_fraction;
  a.max_steps = o.max_steps;
  return a;
}

granprobe::EquilibrateOptions FromApi(const EquilibrateOptions& o) {
  granprobe::EquilibrateOptions e;
  if (o.stress) e.stress = std::array<double, 3>{(*o.stress)[0], (*o.stress)[1], (*o.stress)[2]};
  e.fixed_cell = o.fixed_cell;
  e.tol = o.tol;
  e.max_steps = o.max_steps;
  return e;
}

granprobe::BiaxialOptions FromApi(const BiaxialOptions& o) {
  granprobe::BiaxialOptions b;
  b.mu = o.mu;
  b.stops = o.stops;
  b.inertia = o.inertia;
  b.tol = o.tol;
  b.curve_strain = o.curve_strain;
  b.max_loading_steps = o.max_loading_steps;
  b.max_stop_steps = o.max_stop_steps;
  return b;
}

}  // namespace

const char* ToString(Status status) {
  switch (status) {
    case Status::kConverged: return "converged";
    case Status::kNoConvergence: return "no_convergence";
    default: return "failure";
  }
}

const char* ToString(Engine engine) { return engine == Engine::kDem ? "dem" : "quasistatic"; }

Engine ParseEngine(const std::string& name) {
  if (name == "dem") return Engine::kDem;
  if (name == "quasistatic") return Engine::kQuasistatic;
  throw InputError("engine '" + name + "': expected dem or quasistatic");
}

std::string AdvanceSummary::BriefReport() const {
  granprobe::AdvanceSummary s;
  s.status = status == Status::kConverged       ? granprobe::AdvanceSummary::Status::kConverged
             : status == Status::kNoConvergence ? granprobe::AdvanceSummary::Status::kNoConvergence
                                                : granprobe::AdvanceSummary::Status::kFailure;
  s.message = message;
  s.steps = steps;
  s.residuals.max_force = max_force_residual;
  s.residuals.max_moment = max_moment_residual;
  s.residuals.max_stress_error = max_stress_residual;
  s.seconds = seconds;
  return s.BriefReport();
}

void AssembleOptions::Validate() const { FromApi(*this).Validate(); }
void EquilibrateOptions::Validate() const { FromApi(*this).Validate(); }
void BiaxialOptions::Validate() const { FromApi(*this).Validate(); }

AssembleResult Assemble(const AssembleOptions& options, const ProgressCallback& progress) {
  const granprobe::AssemblyOptions a = FromApi(options);
  a.Validate();
  auto engine = MakeEngine(Engine::kDem, kAssemblyDrag);
  granprobe::State st = MakeAssemblyGas(a);
  const granprobe::AdvanceSummary s = granprobe::Assemble(st, *engine, a, MakeAdvance(progress, 1000));
  st.provenance = NewProvenance("granprobe::api::Assemble", options.seed);
  return AssembleResult{State(std::move(st)), ToApi(s)};
}

EquilibrateResult Equilibrate(const State& state, const EquilibrateOptions& options,
                              const ProgressCallback& progress) {
  const granprobe::EquilibrateOptions e = FromApi(options);
  e.Validate();
  RequireDisks(state, "Equilibrate");
  auto engine = MakeEngine(options.engine);
  granprobe::State st = state.internal();
  const granprobe::AdvanceSummary s = granprobe::Equilibrate(st, *engine, e, MakeAdvance(progress, 100));
  st.provenance = NewProvenance("granprobe::api::Equilibrate", st.provenance.seed);
  return EquilibrateResult{State(std::move(st)), ToApi(s)};
}

BiaxialResult Biaxial(const State& state, const BiaxialOptions& options, const ProgressCallback& progress) {
  const granprobe::BiaxialOptions b = FromApi(options);
  b.Validate();
  RequireDisks(state, "Biaxial");
  auto engine = MakeEngine(options.engine);
  granprobe::State st = state.internal();
  BiaxialResult out;
  BiaxialCallbacks cb;
  cb.on_stop = [&](const granprobe::State& s, int, double ratio) {
    granprobe::State copy = s;
    copy.provenance = NewProvenance("granprobe::api::Biaxial", s.provenance.seed);
    out.stops.emplace_back(std::move(copy));
    out.ratios.push_back(ratio);
  };
  const BiaxialSummary s = RunBiaxial(st, *engine, b, cb, MakeAdvance(progress, 100));
  out.status = ToApi(s.status);
  out.message = s.message.empty() ? s.BriefReport() : s.message;
  out.curve_columns = BiaxialCurveColumns();
  out.curve = s.curve;
  out.seconds = s.seconds;
  return out;
}

}  // namespace granprobe::api
