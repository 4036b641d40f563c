// Options validation, status names and reports of the quasistatic engine.
#include <cmath>
#include <cstdio>
#include <sstream>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/error.h"

namespace granprobe {

StepControl StressStep(const Vec3& target) {
  StepControl c;
  c.stress_controlled = {true, true, true};
  c.stress_target = target;
  return c;
}

StepControl MixedStep(const std::array<bool, 3>& stress_controlled, const Vec3& target, const Vec3& increment) {
  StepControl c;
  c.stress_controlled = stress_controlled;
  for (int a = 0; a < 3; ++a) {
    c.stress_target[a] = stress_controlled[a] ? target[a] : 0.0;
    c.strain[a] = stress_controlled[a] ? 0.0 : increment[a];
  }
  return c;
}

void CheckSubstepMethod(const std::string& name) {
  if (name == "variational") return;
  if (name == "semismooth")
    throw InputError("--qs-method semismooth: the semismooth sub-step was removed (docs/quasistatic.md); "
                     "variational is the only sub-step formulation");
  throw InputError("--qs-method " + name + ": unknown quasistatic sub-step method (variational)");
}

namespace {
std::string Field(const char* name, double v, const char* constraint) {
  std::ostringstream os;
  os << "QuasistaticOptions::" << name << " = " << v << ": " << constraint;
  return os.str();
}
}  // namespace

void QuasistaticOptions::Validate() const {
  Require(std::isfinite(tol) && tol > 0, Field("tol", tol, "must be > 0"));
  Require(max_iterations > 0, Field("max_iterations", max_iterations, "must be > 0"));
  Require(initial_substeps >= 1, Field("initial_substeps", initial_substeps, "must be >= 1"));
  Require(restart_substeps >= 0, Field("restart_substeps", restart_substeps, "must be >= 0"));
  Require(max_halvings >= 0 && max_halvings <= 50, Field("max_halvings", max_halvings, "must be in [0, 50]"));
  Require(max_status_halvings >= 0 && max_status_halvings <= max_halvings,
          Field("max_status_halvings", max_status_halvings, "must be in [0, max_halvings]"));
  Require(max_substeps > 0, Field("max_substeps", max_substeps, "must be > 0"));
  Require(max_status_change_fraction >= 0 && max_status_change_fraction <= 1,
          Field("max_status_change_fraction", max_status_change_fraction, "must be in [0, 1]"));
  Require(grow_after >= 1, Field("grow_after", grow_after, "must be >= 1"));
  Require(easy_iterations >= 1, Field("easy_iterations", easy_iterations, "must be >= 1"));
  Require(max_krylov_iterations >= 1 && max_krylov_iterations <= 500,
          Field("max_krylov_iterations", max_krylov_iterations, "must be in [1, 500]"));
  Require(std::isfinite(single_precision_factor_nonzeros) && single_precision_factor_nonzeros >= 0,
          Field("single_precision_factor_nonzeros", single_precision_factor_nonzeros, "must be >= 0"));
  Require(refactor_krylov_iterations >= 1 && refactor_krylov_iterations <= max_krylov_iterations,
          Field("refactor_krylov_iterations", refactor_krylov_iterations, "must be in [1, max_krylov_iterations]"));
  Require(std::isfinite(early_contact_check) && (early_contact_check == 0 || early_contact_check >= 1),
          Field("early_contact_check", early_contact_check, "must be 0 or >= 1"));
  Require(std::isfinite(contact_search_move) && contact_search_move >= 0,
          Field("contact_search_move", contact_search_move, "must be >= 0"));
  Require(std::isfinite(rebuild_forcing) && rebuild_forcing >= 0 && rebuild_forcing <= 0.1,
          Field("rebuild_forcing", rebuild_forcing, "must be in [0, 0.1] (0: off)"));
  Require(stall_relax_sweeps >= 0, Field("stall_relax_sweeps", stall_relax_sweeps, "must be >= 0"));
  Require(std::isfinite(stall_relax_ratio) && stall_relax_ratio > 0 && stall_relax_ratio <= 1,
          Field("stall_relax_ratio", stall_relax_ratio, "must be in (0, 1]"));
  Require(std::isfinite(collective_shift_step) && collective_shift_step >= 0 && collective_shift_step < 1,
          Field("collective_shift_step", collective_shift_step, "must be in [0, 1)"));
  Require(std::isfinite(max_strain) && max_strain > 0, Field("max_strain", max_strain, "must be > 0"));
  Require(std::isfinite(max_input_residual) && max_input_residual >= tol,
          Field("max_input_residual", max_input_residual, "must be >= tol"));
  Require(std::isfinite(shift_floor) && shift_floor > 0, Field("shift_floor", shift_floor, "must be > 0"));
  Require(std::isfinite(relax_floor) && relax_floor >= 0, Field("relax_floor", relax_floor, "must be >= 0"));
  Require(std::isfinite(kink_margin) && kink_margin >= 0, Field("kink_margin", kink_margin, "must be >= 0"));
  Require(std::isfinite(max_displacement) && max_displacement > 0,
          Field("max_displacement", max_displacement, "must be > 0"));
  Require(std::isfinite(contact_skin) && contact_skin >= 0, Field("contact_skin", contact_skin, "must be >= 0"));
  Require(std::isfinite(max_step) && max_step >= 1, Field("max_step", max_step, "must be >= 1"));
  Require(std::isfinite(newton_length_ratio) && newton_length_ratio >= 1,
          Field("newton_length_ratio", newton_length_ratio, "must be >= 1"));
  Require(verbosity >= 0, Field("verbosity", verbosity, "must be >= 0"));
}

const char* ToString(StepSummary::Status status) {
  switch (status) {
    case StepSummary::Status::kConverged: return "converged";
    case StepSummary::Status::kNoConvergence: return "no_convergence";
    case StepSummary::Status::kUnstable: return "unstable";
    case StepSummary::Status::kLoadLimit: return "load_limit";
    case StepSummary::Status::kFailure: return "failure";
  }
  return "unknown";
}

std::string StepSummary::BriefReport() const {
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "%s: %d iterations, %d sub-steps (%d rejected), residual %.3g, sliding %d, opened %d, "
                "created %d, rattlers removed %d, %.3f s",
                ToString(status), iterations, n_substeps, n_rejected_substeps, residuals.Max(), n_sliding,
                n_opened, n_created, n_rattlers_removed, seconds);
  std::string s = buf;
  if (!message.empty()) s += "; " + message;
  return s;
}

std::string StepSummary::FullReport() const {
  std::ostringstream os;
  os << "quasistatic step: " << ToString(status) << "\n";
  if (!message.empty()) os << "  message: " << message << "\n";
  for (const std::string& w : warnings) os << "  warning: " << w << "\n";
  os << "  Newton iterations: " << iterations << ", linear solves: " << linear_solves
     << ", factorizations: " << factorizations << ", symbolic analyses: " << symbolic_analyses
     << ", GMRES iterations: " << krylov_iterations << "\n";
  os << "  sub-steps: " << n_substeps << " accepted, " << n_rejected_substeps << " rejected\n";
  os << "  contacts: " << n_sliding << " sliding at the end, " << n_slid << " slid, " << n_opened << " opened, "
     << n_created << " created\n";
  os << "  rattlers: " << n_rattlers_removed << " removed, " << n_rattlers_rejoined << " rejoined\n";
  os << "  stalled iterations relaxed: " << n_stall_relaxations << "; early contact rebuilds: " << n_early_rebuilds
     << "; contact searches after far moves: " << n_moved_searches << "\n";
  os << "  residuals: max|F| " << residuals.max_force << ", max|M| " << residuals.max_moment << ", stress error "
     << residuals.max_stress_error << "\n";
  os << "  residual history:";
  for (double r : residual_history) os << " " << r;
  os << "\n  time: " << seconds << " s\n";
  return os.str();
}

}  // namespace granprobe
