// Fixtures shared by the tests: analytic lattices, random packings, running the CLI.
#pragma once
#include <cstdint>
#include <string>

#include "src/model/state.h"

namespace granprobe::testing {

// Hexagonal (triangular) lattice of nx × ny equal disks of radius r, nearest-neighbour
// distance a = 2r − overlap (ny even), in the rectangular cell (nx·a, ny·a·√3/2); contacts
// refreshed from the geometry.
State HexagonalLattice(int nx, int ny, double radius, double overlap, const Parameters& params);

// Square lattice of nx × ny equal disks, spacing a = 2r − overlap.
State SquareLattice(int nx, int ny, double radius, double overlap, const Parameters& params);

// Hexagonal lattice of nx × ny disks with radii 0.5·(1 ± 5·10⁻⁴) and positions perturbed by
// ± 2·10⁻⁴ (uniform, deterministic in seed), nominal overlap 10⁻³: contact-rich (z = 6), small
// overlaps as in a packing at κ ~ 10³, δ = 0; not an equilibrium.
State PerturbedHexagonalLattice(int nx, int ny, std::uint64_t seed, const Parameters& params);

// Random non-overlapping gas of n disks, diameters uniform in [0.7, 1.3], solid fraction phi,
// square cell; deterministic in seed.
State RandomGas(int n, double phi, std::uint64_t seed, const Parameters& params);

struct CliResult {
  int exit_code;
  std::string out;
  std::string err;
};
// Runs the granprobe executable with `args` (a shell-quoted string).
CliResult RunCli(const std::string& args);

// A fresh empty temporary directory for a test, removed when the test process exits
// (GRANPROBE_KEEP_TEST_FILES=1 keeps it).
std::string TempDir(const std::string& name);

// Flips one bit of the byte at `offset` in the data of HDF5 dataset `dataset` of the file
// `path` (a silent corruption that only the state checksum can see).
void FlipByteInDataset(const std::string& path, const std::string& dataset, std::size_t offset);

// Sets element `index` (row-major) of the HDF5 dataset `dataset` of the file `path` to
// `value` (converted to the dataset's type): e.g. a NaN that WriteState would refuse to write.
void SetDatasetElement(const std::string& path, const std::string& dataset, std::size_t index, double value);

// Empty when the two states hold the same bits in every field a state file stores (provenance
// excepted), else the first fields that differ.
std::string DifferentBits(const State& a, const State& b);

// The whole file as bytes ("" if it cannot be read).
std::string Slurp(const std::string& path);

// Max over the input's non-rattlers of |u_a − u_b| (each with its mean translation removed)
// and max |u_a|, displacements from `in` by nearest periodic image.
struct DisplacementComparison {
  double max_diff = 0, max_disp = 0;
};
DisplacementComparison CompareDisplacements(const State& in, const State& a, const State& b);

}  // namespace granprobe::testing
