// O(N) neighbour search in a periodic cell of any shape, and a Verlet list with a skin.
//
// Binning works in the Lagrange–Gauss reduced basis of the cell, with bins at least as wide as
// the cutoff in the direction normal to each face, so two disks closer than the cutoff are in
// the same or adjacent bins whatever the shear. Cells too small for 3 bins fall back to an
// exact O(N²) search.
#pragma once
#include <vector>

#include "src/model/cell.h"

namespace granprobe {

struct PairCandidate {
  int i;  // i < j
  int j;
  Int2 k;  // image shift: r_ij = h·(s_j − s_i + k)
};

// All pairs with |r_ij| < R_i + R_j + skin, sorted by (i, j, k). Deterministic.
std::vector<PairCandidate> FindPairs(const Cell& cell, const std::vector<Vec2>& s,
                                     const std::vector<double>& radius, double skin);
// The pairs of FindPairs with at least one disk in `subset` (one flag per disk), the same
// pairs with the same image shifts in the same order, found from the subset's disks only.
std::vector<PairCandidate> FindPairsWith(const Cell& cell, const std::vector<Vec2>& s,
                                         const std::vector<double>& radius, double skin,
                                         const std::vector<bool>& subset);

// The smallest distance between opposite faces of the cell (in its reduced basis): a pair
// within less than half of it has a single image within that distance.
double MinFaceSpacing(const Cell& cell);

// Verlet list: candidates within R_i + R_j + skin at build time, valid while no pair can have
// come into contact. Rebuild when 2·max|h·Δs_i| + ‖h·h_b⁻¹ − I‖·(2R_max + skin) ≥ skin, which
// bounds the change of every branch vector, including the affine part of a deforming cell.
class VerletList {
 public:
  explicit VerletList(double skin = 0.2) : skin_(skin) {}
  void Build(const Cell& cell, const std::vector<Vec2>& s, const std::vector<double>& radius);
  bool NeedsRebuild(const Cell& cell, const std::vector<Vec2>& s) const;
  const std::vector<PairCandidate>& pairs() const { return pairs_; }
  double skin() const { return skin_; }
  int builds() const { return builds_; }

 private:
  double skin_;
  double max_radius_ = 0.0;
  Mat2 h_build_inv_ = Mat2::Identity();
  std::vector<Vec2> s_build_;
  std::vector<PairCandidate> pairs_;
  int builds_ = 0;
};

}  // namespace granprobe
