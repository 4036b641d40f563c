#include "solvers/quasistatic/quasistatic_solver.h"

namespace granprobe {

StepResult SolveStepIpopt(const State& state, const StepControl& control, const QuasistaticOptions& options) {
  (void)state;
  (void)control;
  options.Validate();
  StepResult r;
  r.summary.status = StepSummary::Status::kFailure;
  r.summary.message = "SolveStepIpopt: not implemented yet";
  return r;
}

}  // namespace granprobe
