// Placeholder until the minimizer lands (issue 4): reports that the method is unavailable.
#include "solvers/minimize/enthalpy_assembly.h"

#include "src/model/error.h"

namespace granprobe {

void MinimizeAssemblyOptions::Validate() const {}

std::string MinimizeAssemblySummary::BriefReport() const { return message; }

MinimizeAssemblySummary AssembleByMinimization(State&, const MinimizeAssemblyOptions&) {
  throw InputError("assemble --method minimize is not available yet");
}

}  // namespace granprobe
