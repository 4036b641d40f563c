#include "src/analysis/probe_records.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>
#include <utility>

#include "src/model/error.h"

namespace granprobe {

const char* ToString(ProbeKind kind) {
  switch (kind) {
    case ProbeKind::kInPlane:
      return "inplane";
    case ProbeKind::kOutOfPlane:
      return "outofplane";
    case ProbeKind::kShear:
      return "shear";
    case ProbeKind::kNeutral:
      return "neutral";
  }
  return "?";
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) f.push_back(item);
  if (!line.empty() && line.back() == ',') f.emplace_back();
  for (auto& s : f)
    if (!s.empty() && s.back() == '\r') s.pop_back();
  return f;
}

double ToNumber(const std::string& text, const std::string& where, const std::string& column) {
  try {
    size_t pos = 0;
    const double x = std::stod(text, &pos);
    if (pos == text.size()) return x;
  } catch (...) {
  }
  // Failed records carry NaN strains: "nan" parses above; anything else is malformed.
  throw InputError(where + ": column '" + column + "': '" + text + "' is not a number");
}

}  // namespace

ProbeKind ClassifyProbe(const std::string& set, const std::string& label, const Vec3& dsig) {
  if (set == "inplane") return ProbeKind::kInPlane;
  if (set == "outofplane") return ProbeKind::kOutOfPlane;
  if (set == "shear") return ProbeKind::kShear;
  if (set == "neutral") return ProbeKind::kNeutral;
  if (label.rfind("neutral", 0) == 0) return ProbeKind::kNeutral;
  if (label.rfind("shear", 0) == 0) return ProbeKind::kShear;
  const double n = dsig.norm();
  if (std::hypot(dsig[0], dsig[1]) <= 1e-12 * n) return ProbeKind::kShear;
  if (std::abs(dsig[2]) <= 1e-12 * n) return ProbeKind::kInPlane;
  return ProbeKind::kOutOfPlane;
}

std::vector<AnalysisRecord> ReadProbeRecords(const std::string& path, int table) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), "cannot open probe table: " + path);
  std::string line;
  Require(static_cast<bool>(std::getline(in, line)), path + ": empty file (no header line)");
  const std::vector<std::string> header = Split(line);
  std::map<std::string, int> col;
  for (int c = 0; c < static_cast<int>(header.size()); ++c) col[header[c]] = c;
  for (const char* required :
       {"state", "direction", "k", "dsig1", "dsig2", "dsig3", "deps1", "deps2", "deps3"})
    Require(col.count(required), path + ":1: missing column '" + required + "'");
  auto has = [&](const std::string& name) { return col.count(name) > 0; };
  const bool has_e = has("deps_e1") && has("deps_e2") && has("deps_e3");
  const bool has_p = has("deps_p1") && has("deps_p2") && has("deps_p3");
  std::vector<AnalysisRecord> out;
  for (int lineno = 2; std::getline(in, line); ++lineno) {
    if (line.empty() || line == "\r") continue;
    const std::vector<std::string> f = Split(line);
    const std::string where = path + ":" + std::to_string(lineno);
    Require(f.size() == header.size(), where + ": " + std::to_string(f.size()) +
                                           " fields, the header has " +
                                           std::to_string(header.size()));
    auto text = [&](const std::string& name) {
      return has(name) ? f[col.at(name)] : std::string();
    };
    auto num = [&](const std::string& name) { return ToNumber(f[col.at(name)], where, name); };
    AnalysisRecord a;
    a.table = table;
    ProbeRecord& r = a.probe;
    r.state = text("state");
    Require(!r.state.empty(), where + ": empty state id");
    const double d = num("direction");
    Require(std::isfinite(d) && d >= 0 && d == std::floor(d),
            where + ": column 'direction' must be an index >= 0");
    r.direction = static_cast<int>(d);
    r.k = num("k");
    Require(std::isfinite(r.k) && r.k > 0, where + ": column 'k' must be > 0");
    r.label = text("label");
    r.alpha = has("alpha") ? num("alpha") : kNaN;
    r.solver = has("solver") ? text("solver") : "unknown";
    r.status = has("status") ? text("status") : "converged";
    r.n_sliding = has("n_sliding") ? static_cast<int>(num("n_sliding")) : 0;
    r.seconds = has("seconds") ? num("seconds") : 0;
    for (int c = 0; c < 3; ++c) {
      const std::string s = std::to_string(c + 1);
      r.dsig[c] = num("dsig" + s);
      r.deps[c] = num("deps" + s);
      r.deps_e[c] = has_e ? num("deps_e" + s) : kNaN;
      r.deps_p[c] = has_p ? num("deps_p" + s) : kNaN;
    }
    Require(r.dsig.allFinite() && r.dsig.norm() > 0,
            where + ": the stress increment must be finite and non-zero");
    a.converged = r.status == "converged" && r.deps.allFinite();
    a.set = text("set");
    a.kind = ClassifyProbe(a.set, r.label, r.dsig);
    if (a.set.empty()) a.set = ToString(a.kind);
    out.push_back(std::move(a));
  }
  Require(!out.empty(), path + ": no records");
  return out;
}

void AssignPaths(ProbeData& data) {
  using Key = std::tuple<int, std::string, std::string, std::string, int, std::string>;
  std::map<Key, int> index;
  data.paths.clear();
  for (int i = 0; i < static_cast<int>(data.records.size()); ++i) {
    AnalysisRecord& a = data.records[i];
    const Key key{a.table, a.probe.state, a.probe.solver, a.set, a.probe.direction, a.probe.label};
    auto [it, added] = index.emplace(key, static_cast<int>(data.paths.size()));
    if (added) {
      ProbePath p;
      p.table = a.table;
      p.state = a.probe.state;
      p.solver = a.probe.solver;
      p.set = a.set;
      p.label = a.probe.label;
      p.direction = a.probe.direction;
      p.kind = a.kind;
      data.paths.push_back(p);
    }
    a.path = it->second;
    data.paths[a.path].records.push_back(i);
  }
  for (ProbePath& p : data.paths) {
    std::stable_sort(p.records.begin(), p.records.end(), [&](int x, int y) {
      return data.records[x].probe.k < data.records[y].probe.k;
    });
    for (size_t j = 1; j < p.records.size(); ++j)
      Require(data.records[p.records[j]].probe.k != data.records[p.records[j - 1]].probe.k,
              "probe table " + std::to_string(p.table + 1) + ": state " + p.state + ", set " +
                  p.set + ", direction " + std::to_string(p.direction) + ": amplitude k = " +
                  std::to_string(data.records[p.records[j]].probe.k) + " appears twice");
  }
}

int FabricRecord(const ProbeData& data, const ProbePath& path) {
  // The records are in increasing k (AssignPaths).
  for (auto r = path.records.rbegin(); r != path.records.rend(); ++r)
    if (data.records[*r].converged) return *r;
  return -1;
}

namespace {

// What AttachSliding and AttachSlidingTable run on: rows given one at a time in table order
// (Add), one contiguous block of (state, direction) buffered; Finish attaches the last block
// and adds the warnings.
class SlidingAttacher {
 public:
  SlidingAttacher(ProbeData& data, int table, SlidingRows keep);
  void Add(const SlidingRecord& row);
  void Finish();

 private:
  void AttachBlock();
  ProbeData& data_;
  int table_;
  std::map<std::pair<std::string, int>, std::vector<int>> candidates_;  // paths per (state, direction), in order
  std::map<std::pair<std::string, int>, int> blocks_seen_;
  std::vector<char> kept_;  // per record: its rows are kept
  std::vector<SlidingRecord> block_;
  int dropped_ = 0, mismatched_ = 0;
};

SlidingAttacher::SlidingAttacher(ProbeData& data, int table, SlidingRows keep)
    : data_(data), table_(table), kept_(data.records.size(), keep == SlidingRows::kAll) {
  for (int p = 0; p < static_cast<int>(data.paths.size()); ++p) {
    const ProbePath& path = data.paths[p];
    if (path.table != table) continue;
    candidates_[{path.state, path.direction}].push_back(p);
    if (keep == SlidingRows::kFabric)
      if (const int r = FabricRecord(data, path); r >= 0) kept_[r] = 1;
  }
}

void SlidingAttacher::Add(const SlidingRecord& row) {
  if (!block_.empty() && (row.state != block_.front().state || row.direction != block_.front().direction))
    AttachBlock();
  block_.push_back(row);
}

void SlidingAttacher::Finish() {
  if (!block_.empty()) AttachBlock();
  if (dropped_ > 0)
    data_.warnings.push_back(std::to_string(dropped_) + " sliding rows of table " + std::to_string(table_ + 1) +
                             " match no probe record and were ignored");
  if (mismatched_ > 0)
    data_.warnings.push_back(
        std::to_string(mismatched_) + " sliding rows of table " + std::to_string(table_ + 1) +
        " could not be attached unambiguously (direction index shared by several sets, counts "
        "differ from n_sliding) and were ignored");
}

void SlidingAttacher::AttachBlock() {
  const std::pair<std::string, int> key{block_.front().state, block_.front().direction};
  const int block = blocks_seen_[key]++;
  auto c = candidates_.find(key);
  // Paths with sliding contacts, in order: the block-th of them owns this block.
  int owner = -1;
  if (c != candidates_.end()) {
    if (c->second.size() == 1) {
      owner = block == 0 ? c->second[0] : -1;
    } else {
      int seen = 0;
      for (int p : c->second) {
        bool any = false;
        for (int r : data_.paths[p].records) any |= data_.records[r].probe.n_sliding > 0;
        if (any && seen++ == block) {
          owner = p;
          break;
        }
      }
    }
  }
  if (owner < 0) {
    dropped_ += static_cast<int>(block_.size());
    block_.clear();
    return;
  }
  std::map<double, int> by_k;
  for (int r : data_.paths[owner].records) by_k[data_.records[r].probe.k] = r;
  std::map<int, int> count;
  std::vector<std::pair<size_t, int>> attach;
  for (size_t s = 0; s < block_.size(); ++s) {
    auto r = by_k.find(block_[s].k);
    if (r == by_k.end()) {
      ++dropped_;
      continue;
    }
    attach.emplace_back(s, r->second);
    ++count[r->second];
  }
  bool consistent = true;
  for (auto [r, n] : count) consistent &= data_.records[r].probe.n_sliding == n;
  if (!consistent && c->second.size() > 1) {
    mismatched_ += static_cast<int>(block_.size());
  } else {
    for (auto [s, r] : attach) {
      if (!kept_[r]) continue;
      data_.sliding.push_back(block_[s]);
      data_.sliding_record.push_back(r);
    }
  }
  block_.clear();
}

}  // namespace

void AttachSliding(ProbeData& data, int table, const std::vector<SlidingRecord>& rows, SlidingRows keep) {
  SlidingAttacher attacher(data, table, keep);
  for (const SlidingRecord& r : rows) attacher.Add(r);
  attacher.Finish();
}

void AttachSlidingTable(ProbeData& data, int table, const std::string& path, SlidingRows keep) {
  SlidingAttacher attacher(data, table, keep);
  ForEachSlidingRow(path, [&attacher](const SlidingRecord& r) { attacher.Add(r); });
  attacher.Finish();
}

}  // namespace granprobe
