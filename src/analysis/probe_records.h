// Probe records as the analysis reads them (docs/analysis.md): probe tables read by column
// name (so that tables with extra columns, e.g. a campaign's, are accepted), each record
// classified (in-plane, out-of-plane, shear, neutral), grouped into probe paths, and the
// per-contact sliding rows attached to their records.
//
// A path is one direction followed from one state: key (table, state, solver, set, direction,
// label). The `set` is the table's `set` column when it has one, else inferred from the label
// and the stress increment; so direction indices that repeat across sets of one state are
// distinct paths. Within a path each amplitude k appears once.
#pragma once
#include <string>
#include <vector>

#include "src/io/probe_table.h"

namespace granprobe {

enum class ProbeKind { kInPlane, kOutOfPlane, kShear, kNeutral };
const char* ToString(ProbeKind kind);

struct AnalysisRecord {
  ProbeRecord probe;  // as read; deps_e / deps_p NaN when the table lacks them
  std::string set;    // `set` column, or the inferred kind's name
  ProbeKind kind = ProbeKind::kInPlane;
  int table = 0;          // index of the input table
  int path = -1;          // index into ProbeData::paths
  bool converged = true;  // status "converged" (or no status column) and finite strains
};

struct ProbePath {
  int table = 0;
  std::string state, solver, set, label;
  int direction = 0;
  ProbeKind kind = ProbeKind::kInPlane;
  std::vector<int> records;  // indices into ProbeData::records, increasing k
};

struct ProbeData {
  std::vector<AnalysisRecord> records;
  std::vector<ProbePath> paths;
  std::vector<SlidingRecord> sliding;  // rows attached to a record
  std::vector<int> sliding_record;     // record index of each sliding row
  std::vector<std::string> warnings;
};

// Reads a probe table by its header: required columns state, direction, k, dsig1–3,
// deps1–3; optional label, alpha, set, solver, status, deps_e1–3, deps_p1–3, n_sliding,
// seconds. InputError naming the file and the missing column, or the file and line.
std::vector<AnalysisRecord> ReadProbeRecords(const std::string& path, int table);

// Kind of a record: from `set` when it names one (inplane, outofplane, shear, neutral), else
// from the label (shear±, neutral±), else from δσ⃗ (δσ3 = 0: in-plane; δσ1 = δσ2 = 0: shear;
// otherwise out-of-plane).
ProbeKind ClassifyProbe(const std::string& set, const std::string& label, const Vec3& dsig);

// Groups records into paths (sorted by k); InputError on a repeated (path, k).
void AssignPaths(ProbeData& data);

// Which sliding rows are kept when they are attached to their records.
enum class SlidingRows {
  kAll,     // every row that matches a record
  kFabric,  // only the rows of each path's largest converged amplitude, the ones the sliding
            // fabric uses (point_analysis.h); the others are matched and checked as with
            // kAll, then dropped without a warning
};

// Attaches the rows of a sliding table read for input table `table` to their records
// (state, direction, k). When several paths of that table share (state, direction), the
// table's contiguous blocks of rows are given to them in table order, and every block is
// checked against the records' n_sliding; rows that cannot be attached are dropped with a
// warning. Call after AssignPaths.
void AttachSliding(ProbeData& data, int table, const std::vector<SlidingRecord>& rows,
                   SlidingRows keep = SlidingRows::kAll);
// The same for the table at `path`, streamed (ForEachSlidingRow): only one block of rows is
// held at a time, besides the rows kept.
void AttachSlidingTable(ProbeData& data, int table, const std::string& path, SlidingRows keep);

// The record whose sliding rows make `path`'s sliding fabric: its largest converged amplitude
// (-1 when none converged). SlidingRows::kFabric keeps these rows, and the point analysis
// draws the fabric from them.
int FabricRecord(const ProbeData& data, const ProbePath& path);

}  // namespace granprobe
