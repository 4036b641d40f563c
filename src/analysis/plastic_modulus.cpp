#include "src/analysis/plastic_modulus.h"

#include <algorithm>
#include <cmath>

#include "src/model/error.h"

namespace granprobe {

OriginFit FitThroughOrigin(const std::vector<double>& x, const std::vector<double>& y,
                           double kappa) {
  Require(x.size() == y.size(), "plastic modulus fit: sizes differ");
  Require(kappa > 0, "plastic modulus fit: kappa must be > 0");
  double sxy = 0, sxx = 0, syy = 0;
  int loading = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    Require(std::isfinite(x[i]) && std::isfinite(y[i]), "plastic modulus fit: non-finite record");
    syy += y[i] * y[i];
    if (x[i] <= 0) continue;
    sxy += x[i] * y[i];
    sxx += x[i] * x[i];
    ++loading;
  }
  Require(loading > 0, "plastic modulus fit: no loading record (all stress increments <= 0)");
  OriginFit f;
  f.n_records = static_cast<int>(x.size());
  f.n_loading = loading;
  f.slope = sxy / sxx;
  double ss = 0, ss_loading = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = y[i] - f.slope * std::max(x[i], 0.0);
    ss += r * r;
    if (x[i] > 0) ss_loading += r * r;
  }
  f.rms_residual = std::sqrt(ss / x.size());
  f.relative_residual = syy > 0 ? std::sqrt(ss / syy) : 0.0;
  if (f.slope > 0) {
    f.modulus = 1.0 / (kappa * f.slope);
    if (loading > 1) {
      const double slope_sigma = std::sqrt(ss_loading / (loading - 1) / sxx);
      f.modulus_uncertainty = f.modulus * slope_sigma / f.slope;
    }
  }
  return f;
}

}  // namespace granprobe
