#include "src/io/probe_table.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "src/io/atomic_file.h"
#include "src/model/error.h"

namespace granprobe {

namespace {
const char* kHeader =
    "state,direction,label,alpha,k,dsig1,dsig2,dsig3,deps1,deps2,deps3,deps_e1,deps_e2,deps_e3,"
    "deps_p1,deps_p2,deps_p3,solver,status,iterations,residual,n_sliding,n_opened,n_created,"
    "n_rattlers_removed,seconds";

const char* kSlidingHeader = "state,direction,k,i,j,normal_angle,slip,fn";

void Put(std::ostream& out, const Vec3& v) { out << ',' << v[0] << ',' << v[1] << ',' << v[2]; }

// The comma-separated fields of one line.
std::vector<std::string> Fields(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) f.push_back(item);
  if (!line.empty() && line.back() == ',') f.emplace_back();
  return f;
}

// Field c of a line as a number; InputError naming `where` and the column otherwise.
double Number(const std::vector<std::string>& f, int c, const std::string& where) {
  try {
    size_t pos = 0;
    const double x = std::stod(f[c], &pos);
    if (pos != f[c].size()) throw 0;
    return x;
  } catch (...) {
    throw InputError(where + ": column " + std::to_string(c + 1) + " is not a number");
  }
}
}  // namespace

void WriteProbeTable(const std::string& path, const std::vector<ProbeRecord>& records) {
  WriteTextAtomically(path, [&](std::ostream& out) {
    out << kHeader << '\n';
    for (const ProbeRecord& r : records) {
      out << r.state << ',' << r.direction << ',' << r.label << ',' << r.alpha << ',' << r.k;
      Put(out, r.dsig);
      Put(out, r.deps);
      Put(out, r.deps_e);
      Put(out, r.deps_p);
      out << ',' << r.solver << ',' << r.status << ',' << r.iterations << ',' << r.residual << ','
          << r.n_sliding << ',' << r.n_opened << ',' << r.n_created << ',' << r.n_rattlers_removed
          << ',' << r.seconds << '\n';
    }
  });
}

std::vector<ProbeRecord> ReadProbeTable(const std::string& path) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), "cannot open probe table: " + path);
  std::string line;
  Require(std::getline(in, line) && line == kHeader, path + ":1: not a granprobe probe table header");
  std::vector<ProbeRecord> out;
  for (int lineno = 2; std::getline(in, line); ++lineno) {
    if (line.empty()) continue;
    const std::vector<std::string> f = Fields(line);
    const std::string where = path + ":" + std::to_string(lineno);
    Require(f.size() == 26, where + ": expected 26 columns");
    auto num = [&](int c) { return Number(f, c, where); };
    ProbeRecord r;
    r.state = f[0];
    r.direction = static_cast<int>(num(1));
    r.label = f[2];
    r.alpha = num(3);
    r.k = num(4);
    for (int a = 0; a < 3; ++a) {
      r.dsig[a] = num(5 + a);
      r.deps[a] = num(8 + a);
      r.deps_e[a] = num(11 + a);
      r.deps_p[a] = num(14 + a);
    }
    r.solver = f[17];
    r.status = f[18];
    r.iterations = static_cast<int>(num(19));
    r.residual = num(20);
    r.n_sliding = static_cast<int>(num(21));
    r.n_opened = static_cast<int>(num(22));
    r.n_created = static_cast<int>(num(23));
    r.n_rattlers_removed = static_cast<int>(num(24));
    r.seconds = num(25);
    out.push_back(r);
  }
  return out;
}

void WriteSlidingHeader(std::ostream& out) { out << kSlidingHeader << '\n'; }

void WriteSlidingRows(std::ostream& out, const std::vector<SlidingRecord>& records) {
  for (const SlidingRecord& r : records)
    out << r.state << ',' << r.direction << ',' << r.k << ',' << r.i << ',' << r.j << ',' << r.normal_angle << ','
        << r.slip << ',' << r.fn << '\n';
}

void WriteSlidingTable(const std::string& path, const std::vector<SlidingRecord>& records) {
  WriteTextAtomically(path, [&](std::ostream& out) {
    WriteSlidingHeader(out);
    WriteSlidingRows(out, records);
  });
}

void ForEachSlidingRow(const std::string& path, const std::function<void(const SlidingRecord&)>& row) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), "cannot open sliding table: " + path);
  std::string line;
  Require(std::getline(in, line) && line == kSlidingHeader, path + ":1: not a granprobe sliding table header");
  SlidingRecord r;
  for (int lineno = 2; std::getline(in, line); ++lineno) {
    if (line.empty()) continue;
    const std::vector<std::string> f = Fields(line);
    const std::string where = path + ":" + std::to_string(lineno);
    Require(f.size() == 8, where + ": expected 8 columns");
    r.state = f[0];
    r.direction = static_cast<int>(Number(f, 1, where));
    r.k = Number(f, 2, where);
    r.i = static_cast<int>(Number(f, 3, where));
    r.j = static_cast<int>(Number(f, 4, where));
    r.normal_angle = Number(f, 5, where);
    r.slip = Number(f, 6, where);
    r.fn = Number(f, 7, where);
    row(r);
  }
}

std::vector<SlidingRecord> ReadSlidingTable(const std::string& path) {
  std::vector<SlidingRecord> out;
  ForEachSlidingRow(path, [&out](const SlidingRecord& r) { out.push_back(r); });
  return out;
}

}  // namespace granprobe
