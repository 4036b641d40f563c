// The probe table of DESIGN.md §9: one CSV row per direction × amplitude (3-vector notation,
// stresses in P, strains raw), plus a companion table of per-contact sliding increments.
#pragma once
#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include "src/model/observables.h"

namespace granprobe {

struct ProbeRecord {
  std::string state;      // state id (file stem)
  int direction = 0;      // index in the probe set
  std::string label;      // direction label (a030, shear+, …)
  double alpha = 0;       // in-plane angle of δσ⃗ in degrees (NaN for pure shear)
  double k = 0;           // amplitude multiplier
  Vec3 dsig = Vec3::Zero();    // δσ⃗ (P)
  Vec3 deps = Vec3::Zero();    // measured δε⃗
  Vec3 deps_e = Vec3::Zero();  // elastic part C⁻¹·δσ⃗
  Vec3 deps_p = Vec3::Zero();  // irreversible part δε⃗ − δε⃗ᴱ
  std::string solver;     // quasistatic | dem | ipopt
  std::string status;     // converged | no_convergence | unstable | failure …
  int iterations = 0;     // Newton iterations (or DEM steps) for this amplitude
  double residual = 0;    // final max residual (P·d)
  int n_sliding = 0;      // contacts at the Coulomb limit that slid during the probe
  int n_opened = 0;       // contacts of σ₀ that opened
  int n_created = 0;      // contacts created
  int n_rattlers_removed = 0;  // disks taken out of the system during the probe
  double seconds = 0;     // wall time of this amplitude (cumulative along the path: no)
};

// Writes the table atomically (CSV with header).
void WriteProbeTable(const std::string& path, const std::vector<ProbeRecord>& records);
// Reads a table written by WriteProbeTable (InputError on a malformed file).
std::vector<ProbeRecord> ReadProbeTable(const std::string& path);

// Per-contact sliding increments (fabric): one row per (direction, k, contact that slid).
struct SlidingRecord {
  std::string state;        // state id (as the probe table's `state` column)
  int direction = 0;
  double k = 0;
  int i = 0, j = 0;
  double normal_angle = 0;  // orientation of n in degrees [0, 180)
  double slip = 0;          // sliding increment (signed, along t; length)
  double fn = 0;            // normal force at the end (P·d)
};
void WriteSlidingTable(const std::string& path, const std::vector<SlidingRecord>& records);
// The parts of that table, for writers that assemble it from pieces (a campaign's, task by
// task): the header line, and the lines of `records` (`out` at precision 17, as the stream
// of WriteTextAtomically).
void WriteSlidingHeader(std::ostream& out);
void WriteSlidingRows(std::ostream& out, const std::vector<SlidingRecord>& records);
// Reads a table written by WriteSlidingTable (InputError naming the file and line otherwise).
std::vector<SlidingRecord> ReadSlidingTable(const std::string& path);
// The same rows one at a time, in table order, without holding the table: a campaign's table
// has a row per contact that slid at each amplitude (1.25 M rows, 99 MB of CSV, for the paper
// preset's 5600-disk sample). `row` may throw; InputError as ReadSlidingTable.
void ForEachSlidingRow(const std::string& path, const std::function<void(const SlidingRecord&)>& row);

// δε⃗ᴱ = C⁻¹·δσ⃗ and δε⃗ᴾ = δε⃗ − δε⃗ᴱ.
inline void DecomposeStrain(const Mat3& c, ProbeRecord& r) {
  r.deps_e = c.lu().solve(r.dsig);
  r.deps_p = r.deps - r.deps_e;
}

}  // namespace granprobe
