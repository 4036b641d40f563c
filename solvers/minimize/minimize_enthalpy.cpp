#include "solvers/minimize/minimize_enthalpy.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "solvers/minimize/enthalpy.h"
#include "solvers/minimize/minimizer.h"
#include "solvers/minimize/newton_polish.h"
#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/observables.h"

namespace granprobe {

void EnthalpyMinimizationOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* what) {
    std::ostringstream m;
    m << "EnthalpyMinimizationOptions::" << field << " = " << v << ": must be " << what;
    throw InputError(m.str());
  };
  MakeMinimizer(minimizer);  // throws on an unknown name
  if (!(pressure > 0 && std::isfinite(pressure))) fail("pressure", pressure, "finite and > 0");
  if (!(handover_tol > 0)) fail("handover_tol", handover_tol, "> 0");
  if (!(tol > 0)) fail("tol", tol, "> 0");
  if (!(skin > 0)) fail("skin", skin, "> 0");
  if (max_evaluations <= 0) fail("max_evaluations", max_evaluations, "> 0");
}

std::string EnthalpyMinimizationSummary::BriefReport() const {
  std::ostringstream o;
  o << (status == Status::kConverged ? "CONVERGED" : status == Status::kNoConvergence ? "NO_CONVERGENCE" : "FAILURE")
    << ": " << message << "; " << evaluations << " evaluations, " << newton_iterations
    << " Newton iterations, max|F| = " << max_force << " P·d, |σ−P| = " << stress_error << " P, "
    << n_rattlers << " rattlers, " << seconds << " s";
  return o.str();
}

namespace {

bool AllWrapped(const State& state) {
  for (const Vec2& s : state.s)
    if (!(s[0] >= 0.0 && s[0] < 1.0 && s[1] >= 0.0 && s[1] < 1.0)) return false;
  return true;
}

}  // namespace

EnthalpyMinimizationSummary MinimizeEnthalpy(State& state, const EnthalpyMinimizationOptions& options) {
  options.Validate();
  state.Validate();
  const auto start = std::chrono::steady_clock::now();
  EnthalpyMinimizationSummary summary;
  EnthalpyOptions eo;
  eo.pressure = options.pressure;
  eo.free_shear = options.free_shear;
  eo.skin = options.skin;
  eo.force_tol = eo.stress_tol = options.handover_tol;

  // Minimizer to the hand-over tolerance, then the Newton polish. A polish that finds an
  // indefinite Hessian and leaves the basin (the minimizer stopped near a saddle) hands the
  // point back with a 10× tighter hand-over, to FIRE: it needs no energy differences (which
  // are at round-off there, where L-BFGS line searches stall) and slides off flat saddles.
  double handover = options.handover_tol;
  bool polished = false;
  for (int attempt = 0; attempt < 5 && !polished; ++attempt, handover *= 0.1) {
    const std::string minimizer = attempt == 0 ? options.minimizer : "fire";
    WrapPositions(state);
    eo.force_tol = eo.stress_tol = handover;
    {
      EnthalpyProblem problem(state, eo);
      std::vector<double> x = problem.InitialPoint();
      MinimizerOptions mo;
      mo.max_evaluations = std::max(1L, options.max_evaluations - summary.evaluations);
      mo.verbose = options.verbose;
      // FIRE: unit masses on x; the stiffest modes have curvature ≈ a few K_N.
      mo.fire_dt_max = 0.3 / std::sqrt(state.params.kn);
      const MinimizerResult r = MakeMinimizer(minimizer)->Minimize(problem, x, mo);
      summary.evaluations += r.evaluations;
      summary.minimizer_iterations += r.iterations;
      summary.list_builds += problem.list_builds();
      summary.max_force = problem.max_force();
      summary.stress_error = problem.stress_error();
      summary.message = (attempt == 0 ? "" : summary.message + "; ") + minimizer + ": " + r.message;
      problem.Store(x, state);
      summary.status = r.status == MinimizerResult::Status::kConverged
                           ? EnthalpyMinimizationSummary::Status::kConverged
                           : EnthalpyMinimizationSummary::Status::kNoConvergence;
      if (options.verbose)
        std::fprintf(stderr, " %s: %ld evaluations, residual %.3e\n", minimizer.c_str(),
                     r.evaluations, r.residual);
      if (r.status != MinimizerResult::Status::kConverged) break;
    }
    if (!options.polish) break;
    // Polish on wrapped positions, so that the stored state is the polished point bit for bit
    // (wrapping afterwards would round a few positions); repeat if a disk crossed a face.
    PolishSummary ps;
    for (int pass = 0; pass < 4; ++pass) {
      WrapPositions(state);
      EnthalpyProblem problem(state, eo);
      std::vector<double> x = problem.InitialPoint();
      PolishOptions po;
      po.tol = options.tol;
      po.verbose = options.verbose;
      ps = PolishEquilibrium(problem, x, po);
      summary.evaluations += problem.evaluations();
      summary.newton_iterations += ps.iterations;
      summary.list_builds += problem.list_builds();
      problem.Store(x, state);
      if (AllWrapped(state) || !ps.converged) break;
    }
    summary.message += "; polish: " + ps.message;
    polished = ps.converged;
    if (!polished && options.verbose)
      std::fprintf(stderr, " polish failed (%s): back to fire with hand-over %.1e\n", ps.message.c_str(),
                   0.1 * handover);
  }
  WrapPositions(state);
  state.control = Control::Isotropic(options.pressure);
  if (!options.free_shear) {
    state.control.mode[2] = ControlMode::kStrainRate;
    state.control.value[2] = 0.0;
  }
  RefreshContacts(state);

  // The official criterion on the stored state (μ = 0 rattler rule, as in the assembly).
  State frictionless = state;
  frictionless.params.mu = 0.0;
  frictionless.params.pressure = options.pressure;
  const std::vector<bool> rattler = FindRattlers(frictionless);
  const Residuals res = ComputeResiduals(frictionless, rattler);
  summary.n_rattlers = static_cast<int>(std::count(rattler.begin(), rattler.end(), true));
  if (options.polish) {
    summary.max_force = res.max_force;
    summary.stress_error = res.max_stress_error;
    summary.status = res.Below(options.tol) ? EnthalpyMinimizationSummary::Status::kConverged
                                            : EnthalpyMinimizationSummary::Status::kNoConvergence;
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace granprobe
