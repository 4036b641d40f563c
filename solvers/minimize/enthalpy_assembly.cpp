#include "solvers/minimize/enthalpy_assembly.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "solvers/minimize/minimize_enthalpy.h"
#include "solvers/minimize/minimizer.h"
#include "src/model/error.h"
#include "src/model/observables.h"

namespace granprobe {

void MinimizeAssemblyOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* what) {
    std::ostringstream m;
    m << "MinimizeAssemblyOptions::" << field << " = " << v << ": must be " << what;
    throw InputError(m.str());
  };
  if (minimizer != "lbfgs" && minimizer != "ipopt" && minimizer != "fire")
    throw InputError("MinimizeAssemblyOptions::minimizer = '" + minimizer + "': must be lbfgs, ipopt or fire");
  if (!(tol > 0 && tol < 1)) fail("tol", tol, "in (0, 1)");
  if (!(initial_kappa > 0 && std::isfinite(initial_kappa))) fail("initial_kappa", initial_kappa, "finite and > 0");
  if (!(kappa_factor > 1 && std::isfinite(kappa_factor))) fail("kappa_factor", kappa_factor, "finite and > 1");
  if (!(stage_tol > 0)) fail("stage_tol", stage_tol, "> 0");
  if (!(handover_tol > 0)) fail("handover_tol", handover_tol, "> 0");
  if (!(skin > 0)) fail("skin", skin, "> 0");
  if (max_evaluations <= 0) fail("max_evaluations", max_evaluations, "> 0");
}

std::string MinimizeAssemblySummary::BriefReport() const {
  std::ostringstream o;
  o << (status == Status::kConverged ? "CONVERGED" : status == Status::kNoConvergence ? "NO_CONVERGENCE" : "FAILURE")
    << ": " << message << " | " << stages << " stages, " << evaluations << " evaluations, "
    << newton_iterations << " Newton iterations, max|F| = " << max_force_residual
    << " P·d, |σ−P| = " << stress_residual << " P, solid fraction " << solid_fraction
    << ", z_backbone " << z_backbone << ", " << n_rattlers << " rattlers, " << seconds << " s";
  return o.str();
}

MinimizeAssemblySummary AssembleByMinimization(State& state, const MinimizeAssemblyOptions& options) {
  options.Validate();
  state.Validate();
  const auto start = std::chrono::steady_clock::now();
  const double kappa = state.params.Kappa();
  std::vector<double> kappas;
  for (double k = options.initial_kappa; k < kappa * (1 - 1e-12); k *= options.kappa_factor) kappas.push_back(k);
  kappas.push_back(kappa);

  MinimizeAssemblySummary summary;
  for (size_t stage = 0; stage < kappas.size(); ++stage) {
    const bool last = stage + 1 == kappas.size();
    EnthalpyMinimizationOptions mo;
    mo.minimizer = options.minimizer;
    mo.pressure = last ? state.params.pressure : state.params.kn / kappas[stage];
    mo.handover_tol = last ? options.handover_tol : options.stage_tol;
    mo.polish = last;
    mo.tol = options.tol;
    mo.free_shear = last && options.free_shear;
    mo.skin = options.skin;
    mo.max_evaluations = options.max_evaluations;
    mo.verbose = options.verbose;
    const EnthalpyMinimizationSummary s = MinimizeEnthalpy(state, mo);
    ++summary.stages;
    summary.evaluations += s.evaluations;
    summary.newton_iterations += s.newton_iterations;
    if (options.verbose)
      std::fprintf(stderr, "stage %zu (kappa %g): %s\n", stage, kappas[stage], s.BriefReport().c_str());
    summary.message = s.message;
    if (s.status != EnthalpyMinimizationSummary::Status::kConverged && last) {
      summary.status = MinimizeAssemblySummary::Status::kNoConvergence;
    } else if (last) {
      summary.status = MinimizeAssemblySummary::Status::kConverged;
    }
  }
  state.reference_cell = state.cell;
  state.control = Control::Isotropic(state.params.pressure);
  if (!options.free_shear) {
    state.control.mode[2] = ControlMode::kStrainRate;
    state.control.value[2] = 0.0;
  }
  state.time = 0.0;
  state.step = 0;
  const std::vector<bool> rattler = FindRattlers(state);
  const Residuals res = ComputeResiduals(state, rattler);
  const Coordination z = ComputeCoordination(state, rattler);
  summary.max_force_residual = res.max_force;
  summary.stress_residual = res.max_stress_error;
  summary.solid_fraction = SolidFraction(state);
  summary.z_backbone = z.z_backbone;
  summary.n_rattlers = z.n_rattlers;
  if (summary.status == MinimizeAssemblySummary::Status::kConverged && !res.Below(options.tol))
    summary.status = MinimizeAssemblySummary::Status::kNoConvergence;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace granprobe
