#include "src/model/cell.h"

#include <cmath>
#include <limits>

#include "src/model/error.h"

namespace granprobe {

Cell::Cell(const Mat2& h) : h_(h) {
  Require(h.allFinite(), "cell matrix h is not finite");
  Require(h.determinant() > 0, "cell matrix h must have a positive determinant");
  h_inv_ = h.inverse();
  // Lagrange–Gauss reduction of the two columns, tracking the unimodular U.
  Vec2 a = h.col(0), b = h.col(1);
  IntMat2 u = IntMat2::Identity();
  for (int iter = 0; iter < 200; ++iter) {
    if (a.squaredNorm() > b.squaredNorm()) {
      std::swap(a, b);
      u.col(0).swap(u.col(1));
    }
    const double m = std::round(a.dot(b) / a.squaredNorm());
    if (m == 0) break;
    b -= m * a;
    u.col(1) -= static_cast<int>(m) * u.col(0);
  }
  Mat2 basis;
  basis << a, b;
  if (basis.determinant() < 0) {  // keep a right-handed basis
    b = -b;
    u.col(1) = -u.col(1);
  }
  h_red_ << a, b;
  h_red_inv_ = h_red_.inverse();
  u_ = u;
  u_inv_ = (u.cast<double>().inverse()).array().round().cast<int>().matrix();
}

Cell Cell::FromLengths(double lx, double ly, double h12) {
  Require(std::isfinite(lx) && lx > 0, "cell length Lx must be finite and > 0");
  Require(std::isfinite(ly) && ly > 0, "cell length Ly must be finite and > 0");
  Require(std::isfinite(h12), "cell shear h12 must be finite");
  Mat2 h;
  h << lx, h12, 0.0, ly;
  return Cell(h);
}

Vec2 Cell::Heights() const {
  const double area = Area();
  return Vec2(area / h_.col(1).norm(), area / h_.col(0).norm());
}

Vec2 Cell::Wrap(Vec2 s) {
  for (int a = 0; a < 2; ++a) {
    s[a] -= std::floor(s[a]);
    if (s[a] >= 1.0) s[a] = 0.0;  // floor of a tiny negative number
  }
  return s;
}

Int2 Cell::MinimumImageShift(const Vec2& ds) const {
  // In the reduced basis: ds' = U⁻¹ ds, candidates k' = −round(ds') + {−1,0,1}².
  const Vec2 dsr = u_inv_.cast<double>() * ds;
  const Int2 k0(-static_cast<int>(std::lround(dsr[0])), -static_cast<int>(std::lround(dsr[1])));
  double best = std::numeric_limits<double>::infinity();
  Int2 best_k = k0;
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      const Int2 k = k0 + Int2(dx, dy);
      const double d2 = (h_red_ * (dsr + k.cast<double>())).squaredNorm();
      if (d2 < best) {
        best = d2;
        best_k = k;
      }
    }
  }
  return u_ * best_k;
}

}  // namespace granprobe
