#include "solvers/minimize/minimizer.h"

#include <sstream>

#include "src/model/error.h"

namespace granprobe {

void MinimizerOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* what) {
    std::ostringstream m;
    m << "MinimizerOptions::" << field << " = " << v << ": must be " << what;
    throw InputError(m.str());
  };
  if (max_evaluations <= 0) fail("max_evaluations", max_evaluations, "> 0");
  if (lbfgs_memory < 1) fail("lbfgs_memory", lbfgs_memory, ">= 1");
  if (!(fire_dt_max > 0)) fail("fire_dt_max", fire_dt_max, "> 0");
  if (!(fire_max_step > 0)) fail("fire_max_step", fire_max_step, "> 0");
}

std::unique_ptr<Minimizer> MakeMinimizer(const std::string& name) {
  if (name == "lbfgs") return MakeLbfgsMinimizer();
  if (name == "ipopt") return MakeIpoptMinimizer();
  if (name == "fire") return MakeFireMinimizer();
  throw InputError("minimizer = '" + name + "': must be one of lbfgs, ipopt, fire");
}

}  // namespace granprobe
