// The periodic, deformable cell (DESIGN.md §1): h is a 2×2 matrix whose columns are the cell
// vectors; a point is r = h·s with reduced coordinates s ∈ [0,1)². The image shift k ∈ ℤ² of a
// pair gives the branch vector r_ij = h·(s_j − s_i + k).
//
// Minimum image is exact for any cell shape: it works in a Lagrange–Gauss reduced basis
// h' = h·U (U unimodular), where the nearest image is among the rounding ±1 candidates, and
// maps the shift back with k = U·k'.
#pragma once
#include <Eigen/Dense>

namespace granprobe {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;
using Int2 = Eigen::Vector2i;
using IntMat2 = Eigen::Matrix2i;

class Cell {
 public:
  Cell() : Cell(Mat2::Identity()) {}
  explicit Cell(const Mat2& h);
  // Rectangular-or-sheared cell of the import convention h = [[lx, h12], [0, ly]].
  static Cell FromLengths(double lx, double ly, double h12 = 0.0);

  const Mat2& h() const { return h_; }
  const Mat2& h_inverse() const { return h_inv_; }
  double Area() const { return h_.determinant(); }
  // Distances between opposite faces of the cell (the two lattice plane spacings).
  Vec2 Heights() const;

  Vec2 ToReal(const Vec2& s) const { return h_ * s; }
  Vec2 ToReduced(const Vec2& r) const { return h_inv_ * r; }
  // Brings reduced coordinates into [0,1)².
  static Vec2 Wrap(Vec2 s);

  // Image shift k minimising |h·(ds + k)| for a reduced separation ds = s_j − s_i.
  Int2 MinimumImageShift(const Vec2& ds) const;
  // Branch vector h·(ds + k) of the minimum image.
  Vec2 MinimumImage(const Vec2& ds) const { return h_ * (ds + MinimumImageShift(ds).cast<double>()); }

  // The reduced basis h·U and U (columns of U are integer combinations of the cell vectors).
  const Mat2& reduced_h() const { return h_red_; }
  const IntMat2& reduction() const { return u_; }

 private:
  Mat2 h_, h_inv_, h_red_, h_red_inv_;
  IntMat2 u_, u_inv_;
};

}  // namespace granprobe
