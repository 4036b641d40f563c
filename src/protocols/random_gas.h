// The random, non-overlapping gas that every assembly starts from (DESIGN.md §2).
#pragma once
#include <cstdint>

#include "src/model/state.h"

namespace granprobe {

struct RandomGasOptions {
  int n = 5600;                 // number of disks (> 0)
  double solid_fraction = 0.3;  // of the initial square cell, in (0, 0.5]
  double d_min = 0.7;           // diameters uniform in [d_min, d_max] (units of d)
  double d_max = 1.3;
  std::uint64_t seed = 1;
  void Validate() const;
};

// N disks with diameters uniform in [d_min, d_max], placed by random sequential addition
// (O(N) with a bin grid) in a square cell of the requested solid fraction; zero velocities,
// no contacts, reference cell = cell, control = isotropic `params.pressure`. Deterministic in
// the seed (std::mt19937_64).
State MakeRandomGas(const RandomGasOptions& options, const Parameters& params);

}  // namespace granprobe
