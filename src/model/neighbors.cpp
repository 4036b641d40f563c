#include "src/model/neighbors.h"

#include <algorithm>
#include <cmath>

#include "src/model/error.h"

namespace granprobe {

namespace {

bool PairLess(const PairCandidate& a, const PairCandidate& b) {
  if (a.i != b.i) return a.i < b.i;
  if (a.j != b.j) return a.j < b.j;
  if (a.k[0] != b.k[0]) return a.k[0] < b.k[0];
  return a.k[1] < b.k[1];
}

std::vector<PairCandidate> BruteForce(const Cell& cell, const std::vector<Vec2>& s,
                                      const std::vector<double>& radius, double skin) {
  std::vector<PairCandidate> out;
  const int n = static_cast<int>(s.size());
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const Vec2 ds = s[j] - s[i];
      const Int2 k = cell.MinimumImageShift(ds);
      const double rc = radius[i] + radius[j] + skin;
      if ((cell.h() * (ds + k.cast<double>())).squaredNorm() < rc * rc) out.push_back({i, j, k});
    }
  }
  return out;
}

}  // namespace

namespace {

// The distances between the two pairs of opposite faces of the cell with reduced matrix hr.
Vec2 FaceSpacings(const Mat2& hr) {
  const double area = hr.determinant();
  return Vec2(area / hr.col(1).norm(), area / hr.col(0).norm());
}

// The disks binned in the reduced cell (bins at least the cutoff wide, counting-sorted, so that
// every pair within the cutoff is in neighbouring bins), with their wrapped reduced
// coordinates; `brute` when the cell is too small for 3 × 3 bins.
struct Binning {
  bool brute = false;
  int nb0 = 0, nb1 = 0;
  Mat2 hr;
  IntMat2 u;
  std::vector<Vec2> sr;
  std::vector<Int2> m;
  std::vector<int> bin, start, order;

  Binning(const Cell& cell, const std::vector<Vec2>& s, double cutoff) {
    const int n = static_cast<int>(s.size());
    hr = cell.reduced_h();
    const Vec2 heights = FaceSpacings(hr);
    Require(heights.minCoeff() > 2.0 * cutoff,
            "cell too small: a face spacing is below twice the contact cutoff (a pair would touch "
            "through two images)");
    nb0 = static_cast<int>(std::floor(heights[0] / cutoff));
    nb1 = static_cast<int>(std::floor(heights[1] / cutoff));
    if (nb0 < 3 || nb1 < 3) {
      brute = true;
      return;
    }
    // Reduced coordinates in the reduced basis, wrapped; m = integer offset of the wrapping.
    u = cell.reduction();
    const Mat2 u_inv = u.cast<double>().inverse();
    sr.resize(n);
    m.resize(n);
    bin.resize(n);
    for (int i = 0; i < n; ++i) {
      const Vec2 x = u_inv * s[i];
      const Vec2 f(std::floor(x[0]), std::floor(x[1]));
      sr[i] = x - f;
      m[i] = (-f).cast<int>();
      int b0 = std::min(nb0 - 1, static_cast<int>(sr[i][0] * nb0));
      int b1 = std::min(nb1 - 1, static_cast<int>(sr[i][1] * nb1));
      bin[i] = b0 * nb1 + b1;
    }
    // Counting sort of disks by bin (stable: deterministic order).
    start.assign(nb0 * nb1 + 1, 0);
    order.resize(n);
    for (int i = 0; i < n; ++i) ++start[bin[i] + 1];
    for (int b = 0; b < nb0 * nb1; ++b) start[b + 1] += start[b];
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < n; ++i) order[fill[bin[i]]++] = i;
  }

  // Calls f(j) for every disk of the 3 × 3 bins around disk i's.
  template <class F>
  void ForNeighbourBins(int i, F&& f) const {
    const int b0 = bin[i] / nb1, b1 = bin[i] % nb1;
    for (int d0 = -1; d0 <= 1; ++d0) {
      const int c0 = (b0 + d0 + nb0) % nb0;
      for (int d1 = -1; d1 <= 1; ++d1) {
        const int c1 = (b1 + d1 + nb1) % nb1;
        const int b = c0 * nb1 + c1;
        for (int q = start[b]; q < start[b + 1]; ++q) f(order[q]);
      }
    }
  }

  // Pair (i, j), i < j, into *out if within R_i + R_j + skin (the image shift of FindPairs).
  void Test(int i, int j, const std::vector<double>& radius, double skin, std::vector<PairCandidate>* out) const {
    const Vec2 dsr = sr[j] - sr[i];
    // std::rint (one instruction) instead of std::lround (a call): they differ only at a
    // distance of exactly half a reduced cell, beyond the cutoff (the cell is at least two
    // cutoffs high), so no pair within it changes.
    const Int2 kr(-static_cast<int>(std::rint(dsr[0])), -static_cast<int>(std::rint(dsr[1])));
    const Vec2 branch = hr * (dsr + kr.cast<double>());
    const double rc = radius[i] + radius[j] + skin;
    if (branch.squaredNorm() < rc * rc) out->push_back({i, j, u * (m[j] - m[i] + kr)});
  }
};

double Cutoff(const std::vector<double>& radius, double skin) {
  return 2.0 * *std::max_element(radius.begin(), radius.end()) + skin;
}

}  // namespace

std::vector<PairCandidate> FindPairs(const Cell& cell, const std::vector<Vec2>& s,
                                     const std::vector<double>& radius, double skin) {
  const int n = static_cast<int>(s.size());
  if (n < 2) return {};
  const Binning g(cell, s, Cutoff(radius, skin));
  if (g.brute) {
    auto out = BruteForce(cell, s, radius, skin);
    std::sort(out.begin(), out.end(), PairLess);
    return out;
  }
  std::vector<PairCandidate> out;
  out.reserve(3 * n);
  std::vector<PairCandidate> row;
  for (int i = 0; i < n; ++i) {
    row.clear();
    g.ForNeighbourBins(i, [&](int j) {
      if (j > i) g.Test(i, j, radius, skin, &row);
    });
    std::sort(row.begin(), row.end(), PairLess);
    out.insert(out.end(), row.begin(), row.end());
  }
  return out;
}

std::vector<PairCandidate> FindPairsWith(const Cell& cell, const std::vector<Vec2>& s,
                                         const std::vector<double>& radius, double skin,
                                         const std::vector<bool>& subset) {
  const int n = static_cast<int>(s.size());
  Require(subset.size() == s.size(), "FindPairsWith: one subset flag per disk");
  if (n < 2) return {};
  const Binning g(cell, s, Cutoff(radius, skin));
  std::vector<PairCandidate> out;
  if (g.brute) {
    for (const PairCandidate& p : BruteForce(cell, s, radius, skin))
      if (subset[p.i] || subset[p.j]) out.push_back(p);
  } else {
    for (int a = 0; a < n; ++a) {
      if (!subset[a]) continue;
      g.ForNeighbourBins(a, [&](int b) {
        // A pair of two subset disks is found once, from its first disk.
        if (b == a || (subset[b] && b < a)) return;
        g.Test(std::min(a, b), std::max(a, b), radius, skin, &out);
      });
    }
  }
  std::sort(out.begin(), out.end(), PairLess);
  return out;
}

double MinFaceSpacing(const Cell& cell) { return FaceSpacings(cell.reduced_h()).minCoeff(); }

void VerletList::Build(const Cell& cell, const std::vector<Vec2>& s,
                       const std::vector<double>& radius) {
  pairs_ = FindPairs(cell, s, radius, skin_);
  s_build_ = s;
  h_build_inv_ = cell.h_inverse();
  max_radius_ = radius.empty() ? 0.0 : *std::max_element(radius.begin(), radius.end());
  ++builds_;
}

bool VerletList::NeedsRebuild(const Cell& cell, const std::vector<Vec2>& s) const {
  if (s.size() != s_build_.size()) return true;
  const Mat2 f = cell.h() * h_build_inv_ - Mat2::Identity();
  // Spectral norm bound by the Frobenius norm (cheap, conservative).
  const double strain = f.norm();
  double max_disp2 = 0.0;
  for (size_t i = 0; i < s.size(); ++i) {
    Vec2 ds = s[i] - s_build_[i];
    ds -= ds.array().round().matrix();  // a disk that crossed the boundary was rewrapped
    max_disp2 = std::max(max_disp2, (cell.h() * ds).squaredNorm());
  }
  return 2.0 * std::sqrt(max_disp2) + strain * (2.0 * max_radius_ + skin_) >= skin_;
}

}  // namespace granprobe
