#include "solvers/dem/dem_options.h"

#include <cmath>
#include <string>

#include "src/model/error.h"

namespace granprobe {

namespace {
std::string Field(const char* name, double value) {
  return std::string("DemOptions::") + name + " = " + std::to_string(value);
}
}  // namespace

void DemOptions::Validate() const {
  Require(std::isfinite(dt_fraction) && dt_fraction > 0 && dt_fraction <= 0.5,
          Field("dt_fraction", dt_fraction) + ": must be in (0, 0.5]");
  Require(std::isfinite(skin) && skin > 0, Field("skin", skin) + ": must be > 0");
  Require(std::isfinite(drag) && drag >= 0, Field("drag", drag) + ": must be >= 0");
  Require(std::isfinite(cell_damping) && cell_damping > 0,
          Field("cell_damping", cell_damping) + ": must be > 0");
  Require(std::isfinite(cell_mass) && cell_mass >= 0, Field("cell_mass", cell_mass) + ": must be >= 0");
}

void DemSolverOptions::Validate() const {
  loading.Validate();
  relaxation.Validate();
  Require(check_every > 0, "DemSolverOptions::check_every = " + std::to_string(check_every) + ": must be > 0");
}

}  // namespace granprobe
