// The campaign's task-result text (journal records, MPI messages) and its tables.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include "src/io/atomic_file.h"
#include "src/model/error.h"
#include "src/protocols/campaign.h"

namespace granprobe {

namespace {

std::string Num(double x) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> f;
  std::size_t start = 0;
  for (;;) {
    const std::size_t at = s.find(sep, start);
    f.push_back(s.substr(start, at == std::string::npos ? std::string::npos : at - start));
    if (at == std::string::npos) return f;
    start = at + 1;
  }
}

double ToDouble(const std::string& s) {
  char* end = nullptr;
  const double x = std::strtod(s.c_str(), &end);
  Require(!s.empty() && end == s.c_str() + s.size(), "campaign task record: '" + s + "' is not a number");
  return x;
}
int ToInt(const std::string& s) { return static_cast<int>(ToDouble(s)); }


}  // namespace

std::string SerializeTaskResult(const CampaignTaskResult& r) {
  const ProbeDirectionResult& d = r.result;
  // Appended piece by piece (GCC 12 warns, wrongly, on long chains of string + const char*).
  std::string out;
  auto field = [&out](const std::string& x) {
    out += x;
    out += ',';
  };
  out += "task ";
  out += std::to_string(r.task);
  out += ' ';
  out += Num(r.seconds);
  out += d.failed ? " 1\n" : " 0\n";
  if (d.failed) {
    out += "failure ";
    out += d.failure;
    out += '\n';
  }
  for (const std::string& w : d.warnings) {
    std::string line = w;
    for (char& c : line)
      if (c == '\n') c = ' ';
    out += "warning ";
    out += line;
    out += '\n';
  }
  for (const ProbeRecord& p : d.records) {
    out += "row ";
    field(p.state);
    field(std::to_string(p.direction));
    field(p.label);
    field(Num(p.alpha));
    field(Num(p.k));
    for (const Vec3* v : {&p.dsig, &p.deps, &p.deps_e, &p.deps_p})
      for (int a = 0; a < 3; ++a) field(Num((*v)[a]));
    field(p.solver);
    field(p.status);
    field(std::to_string(p.iterations));
    field(Num(p.residual));
    field(std::to_string(p.n_sliding));
    field(std::to_string(p.n_opened));
    field(std::to_string(p.n_created));
    field(std::to_string(p.n_rattlers_removed));
    out += Num(p.seconds);
    out += '\n';
  }
  for (const SlidingRecord& s : d.sliding) {
    out += "slide ";
    field(s.state);
    field(std::to_string(s.direction));
    field(Num(s.k));
    field(std::to_string(s.i));
    field(std::to_string(s.j));
    field(Num(s.normal_angle));
    field(Num(s.slip));
    out += Num(s.fn);
    out += '\n';
  }
  return out;
}

CampaignTaskResult ParseTaskResult(const std::string& payload) {
  CampaignTaskResult r;
  std::istringstream in(payload);
  std::string line;
  Require(std::getline(in, line) && line.rfind("task ", 0) == 0, "campaign task record: no task line");
  {
    const std::vector<std::string> f = Split(line, ' ');
    Require(f.size() == 4, "campaign task record: malformed task line");
    r.task = ToInt(f[1]);
    r.seconds = ToDouble(f[2]);
    r.result.failed = f[3] == "1";
  }
  while (std::getline(in, line)) {
    const std::size_t sp = line.find(' ');
    const std::string kind = line.substr(0, sp), rest = sp == std::string::npos ? "" : line.substr(sp + 1);
    if (kind == "failure") {
      r.result.failure = rest;
    } else if (kind == "warning") {
      r.result.warnings.push_back(rest);
    } else if (kind == "row") {
      const std::vector<std::string> f = Split(rest, ',');
      Require(f.size() == 26, "campaign task record: a row without 26 fields");
      ProbeRecord p;
      p.state = f[0];
      p.direction = ToInt(f[1]);
      p.label = f[2];
      p.alpha = ToDouble(f[3]);
      p.k = ToDouble(f[4]);
      for (int a = 0; a < 3; ++a) {
        p.dsig[a] = ToDouble(f[5 + a]);
        p.deps[a] = ToDouble(f[8 + a]);
        p.deps_e[a] = ToDouble(f[11 + a]);
        p.deps_p[a] = ToDouble(f[14 + a]);
      }
      p.solver = f[17];
      p.status = f[18];
      p.iterations = ToInt(f[19]);
      p.residual = ToDouble(f[20]);
      p.n_sliding = ToInt(f[21]);
      p.n_opened = ToInt(f[22]);
      p.n_created = ToInt(f[23]);
      p.n_rattlers_removed = ToInt(f[24]);
      p.seconds = ToDouble(f[25]);
      r.result.records.push_back(p);
    } else if (kind == "slide") {
      const std::vector<std::string> f = Split(rest, ',');
      Require(f.size() == 8, "campaign task record: a sliding row without 8 fields");
      SlidingRecord s;
      s.state = f[0];
      s.direction = ToInt(f[1]);
      s.k = ToDouble(f[2]);
      s.i = ToInt(f[3]);
      s.j = ToInt(f[4]);
      s.normal_angle = ToDouble(f[5]);
      s.slip = ToDouble(f[6]);
      s.fn = ToDouble(f[7]);
      r.result.sliding.push_back(s);
    } else {
      throw InputError("campaign task record: unknown line '" + kind + "'");
    }
  }
  return r;
}

namespace {

// crossval.csv: per (state, direction, k) the DEM result against the quasistatic one.
void WriteCrossval(const std::string& path, const std::vector<const ProbeRecord*>& qs,
                   const std::vector<const ProbeRecord*>& dem) {
  WriteTextAtomically(path, [&](std::ostream& out) {
    out << "state,direction,label,alpha,k,status_quasistatic,status_dem,deps1_quasistatic,deps2_quasistatic,"
           "deps3_quasistatic,deps1_dem,deps2_dem,deps3_dem,ddeps1,ddeps2,ddeps3,rel_deps,rel_deps_p,"
           "n_sliding_quasistatic,n_sliding_dem\n";
    for (std::size_t i = 0; i < qs.size(); ++i) {
      const ProbeRecord& a = *qs[i];
      const ProbeRecord& b = *dem[i];
      const Vec3 d = b.deps - a.deps;
      const double rel = d.norm() / a.deps.norm();
      const double nrm_p = a.deps_p.norm();
      const double rel_p = nrm_p > 0 ? (b.deps_p - a.deps_p).norm() / nrm_p : std::nan("");
      out << a.state << ',' << a.direction << ',' << a.label << ',' << a.alpha << ',' << a.k << ',' << a.status << ','
          << b.status << ',' << a.deps[0] << ',' << a.deps[1] << ',' << a.deps[2] << ',' << b.deps[0] << ','
          << b.deps[1] << ',' << b.deps[2] << ',' << d[0] << ',' << d[1] << ',' << d[2] << ',' << rel << ',' << rel_p
          << ',' << a.n_sliding << ',' << b.n_sliding << '\n';
    }
  });
}

}  // namespace

SlidingSpill::SlidingSpill(const std::string& path, std::size_t n_tasks) : path_(path), spans_(n_tasks, {0, 0}) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot create " + path + ": " + std::strerror(errno));
}

SlidingSpill::~SlidingSpill() {
  ::close(fd_);
  std::error_code ec;
  std::filesystem::remove(path_, ec);
}

void SlidingSpill::Add(int task, const std::vector<SlidingRecord>& rows) {
  std::ostringstream os;
  os.precision(17);
  WriteSlidingRows(os, rows);
  const std::string text = os.str();
  for (std::size_t done = 0; done < text.size();) {
    const ssize_t n = ::pwrite(fd_, text.data() + done, text.size() - done, static_cast<off_t>(end_ + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
    done += static_cast<std::size_t>(n);
  }
  spans_.at(task) = {end_, text.size()};
  end_ += text.size();
}

void SlidingSpill::CopyTo(std::ostream& out, int task) const {
  const auto [offset, bytes] = spans_.at(task);
  std::vector<char> buf(std::min<std::uint64_t>(bytes, 1 << 20));
  for (std::uint64_t done = 0; done < bytes;) {
    const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(buf.size(), bytes - done));
    const ssize_t n = ::pread(fd_, buf.data(), want, static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error("cannot read " + path_ + ": " + (n < 0 ? std::strerror(errno) : "truncated"));
    out.write(buf.data(), n);
    done += static_cast<std::uint64_t>(n);
  }
}

std::vector<std::string> WriteCampaignTables(const Campaign& campaign, const std::vector<CampaignTaskResult>& results,
                                             const SlidingSpill& sliding) {
  namespace fs = std::filesystem;
  const fs::path dir(campaign.options().output);
  std::vector<std::string> files;
  std::map<ProbeSolver, std::vector<const ProbeRecord*>> rows_by_engine;
  for (ProbeSolver e : {ProbeSolver::kQuasistatic, ProbeSolver::kDem}) {
    std::vector<ProbeRecord> rows;
    std::vector<int> tasks;
    for (std::size_t t = 0; t < campaign.tasks().size(); ++t) {
      if (campaign.tasks()[t].engine != e) continue;
      tasks.push_back(static_cast<int>(t));
      const ProbeDirectionResult& r = results[t].result;
      rows.insert(rows.end(), r.records.begin(), r.records.end());
      for (const ProbeRecord& p : r.records) rows_by_engine[e].push_back(&p);
    }
    const bool any = !tasks.empty();
    if (!any) continue;
    // The engine of a one-engine campaign writes probes.csv; with both, the DEM's are _dem.
    const bool second = e == ProbeSolver::kDem && campaign.options().engine == CampaignEngine::kBoth;
    const std::string probes = second ? "probes_dem.csv" : "probes.csv";
    const std::string slides = second ? "sliding_dem.csv" : "sliding.csv";
    WriteProbeTable((dir / probes).string(), rows);
    WriteTextAtomically(dir / slides, [&](std::ostream& out) {
      WriteSlidingHeader(out);
      for (int t : tasks) sliding.CopyTo(out, t);
    });
    files.push_back(probes);
    files.push_back(slides);
  }
  if (campaign.options().engine == CampaignEngine::kBoth) {
    const auto& qs = rows_by_engine[ProbeSolver::kQuasistatic];
    const auto& dem = rows_by_engine[ProbeSolver::kDem];
    Require(qs.size() == dem.size(), "campaign: the two engines have different numbers of rows");
    WriteCrossval((dir / "crossval.csv").string(), qs, dem);
    files.push_back("crossval.csv");
  }
  return files;
}

}  // namespace granprobe
