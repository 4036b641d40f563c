#include "src/model/parameters.h"

#include <cmath>
#include <sstream>

#include "src/model/error.h"

namespace granprobe {

namespace {
void Check(bool ok, const char* field, double value, const char* constraint) {
  if (ok) return;
  std::ostringstream msg;
  msg << "Parameters::" << field << " = " << value << ": must be " << constraint;
  throw InputError(msg.str());
}
}  // namespace

void Parameters::Validate() const {
  Check(std::isfinite(kn) && kn > 0, "kn", kn, "finite and > 0");
  Check(std::isfinite(kt) && kt >= 0, "kt", kt, "finite and >= 0");
  Check(std::isfinite(mu) && mu >= 0, "mu", mu, "finite and >= 0");
  Check(std::isfinite(zeta) && zeta >= 0, "zeta", zeta, "finite and >= 0");
  Check(std::isfinite(density) && density > 0, "density", density, "finite and > 0");
  Check(std::isfinite(pressure) && pressure > 0, "pressure", pressure, "finite and > 0");
}

}  // namespace granprobe
