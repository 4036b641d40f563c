#include "src/protocols/engine.h"

#include <cstdio>

#include "src/model/error.h"
#include "src/model/observables.h"

namespace granprobe {

Observation ObserveState(const State& st, double residual) {
  Observation o;
  o.step = st.step;
  o.time = st.time;
  o.stress = StressVec3(st);
  o.strain = StrainVec3(st.cell, st.reference_cell);
  o.n_disks = st.NumDisks();
  for (const Contact& c : st.contacts) {
    if (c.fn <= 0) continue;
    ++o.n_contacts;
    o.n_sliding += c.sliding;
  }
  o.residual = residual;
  return o;
}

void AdvanceOptions::Validate() const {
  Require(max_steps > 0, "AdvanceOptions::max_steps = " + std::to_string(max_steps) + ": must be > 0");
  Require(check_every > 0, "AdvanceOptions::check_every = " + std::to_string(check_every) + ": must be > 0");
  Require(observe_every > 0, "AdvanceOptions::observe_every must be > 0");
  Require(checkpoint_every >= 0, "AdvanceOptions::checkpoint_every must be >= 0");
}

std::string AdvanceSummary::BriefReport() const {
  const char* s = status == Status::kConverged ? "CONVERGED"
                  : status == Status::kNoConvergence ? "NO_CONVERGENCE" : "FAILURE";
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s after %lld steps (%.1f s): max|F| %.3g, max|M| %.3g, stress error %.3g",
                s, static_cast<long long>(steps), seconds, residuals.max_force, residuals.max_moment,
                residuals.max_stress_error);
  return message.empty() ? std::string(buf) : std::string(buf) + "; " + message;
}

}  // namespace granprobe
