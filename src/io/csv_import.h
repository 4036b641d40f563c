// Import of disk packings from CSV (docs/file-formats.md): a header line naming the columns
// x, y, r (any order, case-insensitive, extra columns ignored), then one disk per line in real
// coordinates (units of d). Blank lines and lines starting with '#' are skipped.
#pragma once
#include <string>
#include <vector>

#include "src/model/state.h"

namespace granprobe {

struct DiskTable {
  std::vector<Vec2> position;  // N real positions (d)
  std::vector<double> radius;  // N radii (d), > 0
};

// Reads a disk CSV; every bad line (wrong column count, non-number, non-finite value, r ≤ 0)
// throws InputError naming the file and line ("disks.csv:7: ...").
DiskTable ReadDiskCsv(const std::string& path);

// A state from a disk table in the cell h: reduced positions wrapped into [0,1)², zero
// velocities and rotations, reference cell = cell, contacts from the geometry with δ = 0
// (RefreshContacts), isotropic stress control at params.pressure. Validates params.
State StateFromDisks(const DiskTable& disks, const Cell& cell, const Parameters& params);

}  // namespace granprobe
