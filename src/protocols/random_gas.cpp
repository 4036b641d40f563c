#include "src/protocols/random_gas.h"

#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

#include "src/model/error.h"

namespace granprobe {

void RandomGasOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* what) {
    std::ostringstream m;
    m << "RandomGasOptions::" << field << " = " << v << ": must be " << what;
    throw InputError(m.str());
  };
  if (n <= 0) fail("n", n, "> 0");
  if (!(solid_fraction > 0 && solid_fraction <= 0.5)) fail("solid_fraction", solid_fraction, "in (0, 0.5]");
  if (!(d_min > 0 && d_max >= d_min)) fail("d_min", d_min, "> 0 and <= d_max");
}

State MakeRandomGas(const RandomGasOptions& o, const Parameters& params) {
  o.Validate();
  params.Validate();
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  State st;
  st.params = params;
  st.Resize(o.n);
  double area = 0;
  for (double& r : st.radius) {
    r = 0.5 * (o.d_min + (o.d_max - o.d_min) * uniform(rng));
    area += std::numbers::pi * r * r;
  }
  const double l = std::sqrt(area / o.solid_fraction);
  st.cell = Cell::FromLengths(l, l);
  st.reference_cell = st.cell;
  st.control = Control::Isotropic(params.pressure);

  // Bin grid of width ≥ d_max: a new disk can only overlap disks in the 3×3 bins around it.
  const int nb = std::max(1, static_cast<int>(std::floor(l / o.d_max)));
  std::vector<std::vector<int>> bins(nb * nb);
  auto bin_of = [&](const Vec2& s) {
    const int bx = std::min(nb - 1, static_cast<int>(s[0] * nb));
    const int by = std::min(nb - 1, static_cast<int>(s[1] * nb));
    return std::pair<int, int>(bx, by);
  };
  for (int i = 0; i < o.n; ++i) {
    for (long attempt = 0;; ++attempt) {
      Require(attempt < 10'000'000, "MakeRandomGas: could not place disk " + std::to_string(i));
      const Vec2 s(uniform(rng), uniform(rng));
      const auto [bx, by] = bin_of(s);
      bool free = true;
      for (int dx = -1; dx <= 1 && free; ++dx)
        for (int dy = -1; dy <= 1 && free; ++dy) {
          const auto& bin = bins[((bx + dx + nb) % nb) * nb + (by + dy + nb) % nb];
          for (int j : bin)
            if (st.cell.MinimumImage(st.s[j] - s).norm() <= st.radius[i] + st.radius[j]) {
              free = false;
              break;
            }
        }
      if (!free) continue;
      st.s[i] = s;
      bins[bx * nb + by].push_back(i);
      break;
    }
  }
  return st;
}

}  // namespace granprobe
