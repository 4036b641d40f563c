#include "src/protocols/reproduce_stage.h"

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>

#include "src/io/atomic_file.h"
#include "src/model/error.h"

namespace granprobe {

namespace fs = std::filesystem;
using nlohmann::json;

std::string HashJson(const json& j) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : j.dump()) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

const std::string& BuildIdentity() {
  // The running executable's bytes, hashed once: a rebuild that changes the code changes it
  // (a stage made by another build is redone), a re-run of the same build does not.
  static const std::string id = [] {
    std::ifstream f("/proc/self/exe", std::ios::binary);
    if (!f) return std::string(GRANPROBE_VERSION);
    std::uint64_t h = 1469598103934665603ULL;
    char buf[1 << 16];
    while (f.read(buf, sizeof buf) || f.gcount() > 0) {
      for (std::streamsize k = 0; k < f.gcount(); ++k) {
        h ^= static_cast<unsigned char>(buf[k]);
        h *= 1099511628211ULL;
      }
      if (!f) break;
    }
    char out[20];
    std::snprintf(out, sizeof out, "%016llx", static_cast<unsigned long long>(h));
    return std::string(out);
  }();
  return id;
}

double ProcessCpuSeconds() {
  double total = 0;
  for (int who : {RUSAGE_SELF, RUSAGE_CHILDREN}) {
    rusage u{};
    getrusage(who, &u);
    total += u.ru_utime.tv_sec + 1e-6 * u.ru_utime.tv_usec + u.ru_stime.tv_sec + 1e-6 * u.ru_stime.tv_usec;
  }
  return total;
}

json StageRecord::Json() const {
  return json{{"stage", name},       {"hash", hash},
              {"inputs", inputs},    {"outputs", outputs},
              {"summary", summary},  {"wall_seconds", wall_seconds},
              {"cpu_seconds", cpu_seconds}, {"finished", finished}};
}

namespace {

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// The record of an earlier run, if it is intact and matches `hash` with every output present.
bool ReadMatchingRecord(const fs::path& file, const fs::path& folder, const std::string& hash, StageRecord& out) {
  if (!fs::is_regular_file(file) || !fs::is_directory(folder)) return false;
  json j;
  try {
    std::ifstream f(file);
    j = json::parse(f);
    if (j.at("hash").get<std::string>() != hash) return false;
    out.hash = hash;
    out.inputs = j.at("inputs");
    out.outputs = j.at("outputs").get<std::vector<std::string>>();
    out.summary = j.at("summary");
    out.wall_seconds = j.at("wall_seconds").get<double>();
    out.cpu_seconds = j.at("cpu_seconds").get<double>();
    out.finished = j.at("finished").get<std::string>();
  } catch (const std::exception&) {
    return false;  // a damaged record: the stage is redone
  }
  for (const std::string& o : out.outputs)
    if (!fs::exists(folder / o)) return false;
  return true;
}

}  // namespace

StageRunner::StageRunner(fs::path root) : root_(std::move(root)) {}

StageRecord StageRunner::Run(const std::string& name, const json& inputs,
                             const std::function<StageOutput(const fs::path&)>& work) {
  StageRecord r;
  r.name = name;
  const json hashed{{"stage", name}, {"version", GRANPROBE_VERSION}, {"build", BuildIdentity()}, {"inputs", inputs}};
  r.hash = HashJson(hashed);
  r.inputs = inputs;
  const fs::path folder = root_ / name, record = root_ / (name + ".json");
  if (ReadMatchingRecord(record, folder, r.hash, r)) {
    r.name = name;
    r.reused = true;
    records_.push_back(r);
    return r;
  }
  fs::create_directories(root_);
  const fs::path partial = root_ / (name + ".partial"), partial_hash = root_ / (name + ".partial.hash");
  std::string kept;
  if (std::ifstream f(partial_hash); f) std::getline(f, kept);
  if (kept != r.hash || !fs::is_directory(partial)) {
    fs::remove_all(partial);
    fs::create_directories(partial);
    WriteTextAtomically(partial_hash, [&](std::ostream& o) { o << r.hash << "\n"; });
  }
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = ProcessCpuSeconds();
  StageOutput out = work(partial);
  r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.cpu_seconds = ProcessCpuSeconds() - cpu0;
  r.outputs = out.outputs;
  r.summary = out.summary;
  r.finished = UtcNow();
  for (const std::string& o : r.outputs)
    Require(fs::exists(partial / o), "stage " + name + ": output " + o + " was not written");
  // Install: the old record first (a crash in between leaves no record: the stage is redone).
  fs::remove(record);
  fs::remove_all(folder);
  fs::rename(partial, folder);
  fs::remove(partial_hash);
  WriteTextAtomically(record, [&](std::ostream& o) { o << r.Json().dump(2) << "\n"; });
  records_.push_back(r);
  return r;
}

}  // namespace granprobe
