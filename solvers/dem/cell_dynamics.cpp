#include "solvers/dem/cell_dynamics.h"

#include <cmath>

namespace granprobe {

namespace {
constexpr int kRow[3] = {0, 1, 0};
constexpr int kCol[3] = {0, 1, 1};
}  // namespace

void CellDynamics::ApplyStrainRates(const Control& control, Mat2& rate) {
  rate(1, 0) = 0.0;
  for (int a = 0; a < 3; ++a) {
    if (control.IsStressControlled(a)) continue;
    const double scale = a == 2 ? -std::sqrt(2.0) : -1.0;
    rate(kRow[a], kCol[a]) = scale * control.value[a];
  }
}

void CellDynamics::Kick(const Control& control, const Mat2& sigma, double dt_half, Mat2& rate) const {
  const double sym12 = 0.5 * (sigma(0, 1) + sigma(1, 0));
  const double stress[3] = {sigma(0, 0), sigma(1, 1), sym12};
  const double target[3] = {control.value[0], control.value[1], control.value[2] / std::sqrt(2.0)};
  for (int a = 0; a < 3; ++a) {
    if (!control.IsStressControlled(a)) continue;
    double& l = rate(kRow[a], kCol[a]);
    const double drive = stress[a] - target[a];
    if (mass_per_area <= 0) {
      l = drive / damping;
    } else {
      l = l * std::exp(-damping / mass_per_area * dt_half) + dt_half * drive / mass_per_area;
    }
  }
  rate(1, 0) = 0.0;
}

}  // namespace granprobe
