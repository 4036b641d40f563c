#include "src/protocols/campaign.h"

#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "src/io/atomic_file.h"
#include "src/io/output_path.h"
#include "src/io/probe_table.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/protocols/campaign_journal.h"

namespace granprobe {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kJournal = "journal";
// Scratch file of the sliding rows while the campaign runs (SlidingSpill; removed at its end).
constexpr const char* kSlidingSpill = "sliding.spill.tmp";

double Since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string Hex(std::uint64_t x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, x);
  return buf;
}

std::vector<ProbeSolver> Engines(CampaignEngine e) {
  switch (e) {
    case CampaignEngine::kQuasistatic: return {ProbeSolver::kQuasistatic};
    case CampaignEngine::kDem: return {ProbeSolver::kDem};
    case CampaignEngine::kBoth: return {ProbeSolver::kQuasistatic, ProbeSolver::kDem};
  }
  return {};
}

// The first parameter that differs between two states, or empty.
std::string ParameterDifference(const Parameters& a, const Parameters& b) {
  const std::pair<const char*, std::pair<double, double>> fields[] = {
      {"kn", {a.kn, b.kn}}, {"kt", {a.kt, b.kt}}, {"mu", {a.mu, b.mu}},
      {"pressure", {a.pressure, b.pressure}}, {"density", {a.density, b.density}}};
  for (const auto& [name, v] : fields)
    if (v.first != v.second) return std::string(name) + " " + FormatNumber(v.first) + " vs " + FormatNumber(v.second);
  return "";
}

// One line of text (warnings and messages are stored one per line).
std::string OneLine(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

// A direction whose solver threw: the first amplitude carries the failure, later ones
// "not_reached" (as RunProbeDirection records a failure).
ProbeDirectionResult ThrownDirection(const ProbeStart& start, const ProbeDirection& dir, int index,
                                     const ProbeOptions& o, const std::string& what) {
  ProbeDirectionResult out;
  const Vec3 unit = dir.unit.normalized();
  for (std::size_t a = 0; a < o.amplitudes.size(); ++a) {
    ProbeRecord r;
    r.state = o.state_id;
    r.direction = index;
    r.label = dir.label;
    r.alpha = dir.AlphaDegrees();
    r.k = o.amplitudes[a];
    r.dsig = r.k * o.base * unit;
    r.deps = Vec3::Constant(kNaN);
    r.deps_e = start.moduli_ok ? Vec3(start.moduli.lu().solve(r.dsig)) : Vec3::Constant(kNaN);
    r.deps_p = Vec3::Constant(kNaN);
    r.solver = ToString(o.solver);
    r.status = a == 0 ? "failure" : "not_reached";
    r.residual = kNaN;
    out.records.push_back(r);
  }
  out.failed = true;
  out.failure = "failure: " + OneLine(what);
  out.warnings.push_back("direction " + std::to_string(index) + " (" + dir.label + "): " + out.failure);
  return out;
}

nlohmann::json Vec(const Vec3& v) { return {v[0], v[1], v[2]}; }

}  // namespace

const char* ToString(CampaignEngine engine) {
  switch (engine) {
    case CampaignEngine::kQuasistatic: return "quasistatic";
    case CampaignEngine::kDem: return "dem";
    case CampaignEngine::kBoth: return "both";
  }
  return "unknown";
}

CampaignEngine ParseCampaignEngine(const std::string& name) {
  if (name == "quasistatic") return CampaignEngine::kQuasistatic;
  if (name == "dem") return CampaignEngine::kDem;
  if (name == "both") return CampaignEngine::kBoth;
  throw InputError("--engine " + name + ": unknown engine (quasistatic, dem or both)");
}

void CampaignOptions::Validate() const {
  Require(!states.empty(), "CampaignOptions::states: no state files");
  Require(!sets.empty(), "CampaignOptions::sets: no probe sets");
  std::set<std::string> seen;
  for (const std::string& s : sets) {
    Require(s == "inplane" || s == "outofplane" || s == "shear" || s == "neutral",
            "--sets: unknown probe set '" + s + "' (expected inplane, outofplane, shear or neutral)");
    Require(seen.insert(s).second, "--sets: '" + s + "' is given twice");
  }
  Require(!output.empty(), "-o: an output folder is required");
  for (ProbeSolver e : Engines(engine)) {
    ProbeOptions p = probe;
    p.solver = e;
    p.Validate();
  }
}

std::string CampaignSummary::BriefReport() const {
  std::ostringstream os;
  os << n_tasks << " tasks (" << n_resumed << " resumed), " << n_failed << " failed, " << n_records << " records, "
     << seconds << " s";
  return os.str();
}

// ---- scheduling ----

int DefaultThreads() { return std::max(1u, std::thread::hardware_concurrency()); }

// ---- the plan ----

Campaign::~Campaign() = default;

Campaign::Campaign(const CampaignOptions& options, bool writer) : options_(options), writer_(writer) {
  options_.Validate();
  const std::vector<ProbeSolver> engines = Engines(options_.engine);
  // The equilibrium check uses the strictest tolerance of the engines run.
  ProbeOptions check = EngineOptions(-1, engines.front());
  for (ProbeSolver e : engines) {
    ProbeOptions p = EngineOptions(-1, e);
    if (p.Tolerance() < check.Tolerance()) check = p;
  }
  std::set<std::string> ids;
  for (const std::string& path : options_.states) {
    CampaignState cs;
    cs.path = path;
    cs.id = fs::path(path).stem().string();
    Require(!cs.id.empty() && cs.id.find_first_of(",\n\r") == std::string::npos,
            "state " + path + ": its file name cannot serve as a table id (empty, or a comma)");
    Require(ids.insert(cs.id).second, "state " + path + ": another state has the same id '" + cs.id +
                                          "' (the file stem); rename one of them");
    State st = ReadState(path);
    cs.checksum = StateChecksum(st);
    if (!states_.empty() && !options_.mixed_parameters) {
      const std::string diff = ParameterDifference(states_.front().start.s0.params, st.params);
      Require(diff.empty(), "states " + states_.front().path + " and " + path + " have different parameters (" + diff +
                                "); pass --mixed-parameters to run them in one campaign");
    }
    check.state_id = cs.id;
    check.polish_offered = false;  // the campaign has no --polish
    try {
      cs.start = PrepareProbeStart(st, check, /*compute_moduli=*/false);
    } catch (const InputError& e) {
      throw InputError(path + ": " + e.what());
    }
    for (const std::string& set : options_.sets) {
      std::vector<ProbeDirection> d = MakeProbeSet(set, cs.start.stress0);
      if (states_.empty()) sets_.push_back({set, static_cast<int>(cs.directions.size()), static_cast<int>(d.size())});
      cs.directions.insert(cs.directions.end(), d.begin(), d.end());
    }
    states_.push_back(std::move(cs));
    moduli_once_.push_back(std::make_unique<std::once_flag>());
  }
  for (int s = 0; s < static_cast<int>(states_.size()); ++s)
    for (ProbeSolver e : engines)
      for (int d = 0; d < static_cast<int>(states_[s].directions.size()); ++d) tasks_.push_back({s, e, d});

  // What must match to resume (threads and ranks need not).
  const ProbeOptions& p = options_.probe;
  fingerprint_ = {{"format", "granprobe-campaign-journal"},
                  {"build", GRANPROBE_VERSION},
                  {"sets", options_.sets},
                  {"engine", ToString(options_.engine)},
                  {"amplitudes", p.amplitudes},
                  {"base", p.base},
                  {"tol", p.tol},
                  {"slip_threshold", p.slip_threshold},
                  {"mixed_parameters", options_.mixed_parameters},
                  {"quasistatic", {{"method", "variational"},
                                   {"max_iterations", p.quasistatic.max_iterations},
                                   {"substeps", p.quasistatic.initial_substeps}}},
                  {"dem", {{"ramp_steps", p.dem.ramp_steps}, {"drag", p.dem.dem.drag}, {"max_steps", p.dem.max_steps}}}};
  nlohmann::json sts = nlohmann::json::array();
  for (const CampaignState& s : states_) sts.push_back({{"id", s.id}, {"path", s.path}, {"checksum", Hex(s.checksum)}});
  fingerprint_["states"] = sts;

  if (!writer_) return;
  CheckOutputDirectory(options_.output, "-o");
  const fs::path journal = fs::path(options_.output) / kJournal;
  if (!fs::exists(journal)) return;
  std::set<int> seen;
  // One record at a time: a resume keeps where each task's record lies, not its text. A
  // record that does not parse is reported after the fingerprint check, as another
  // campaign's journal is.
  std::string bad_record;
  const JournalContents jc = ScanJournal(journal.string(), [&](const std::string& body, const JournalSpan& span) {
    if (!bad_record.empty()) return;
    int task = -1;
    try {
      task = ParseTaskResult(body).task;
    } catch (const InputError& e) {
      bad_record = e.what();
      return;
    }
    if (task < 0 || task >= static_cast<int>(tasks_.size())) {
      bad_record = journal.string() + ": a task out of range";
    } else if (seen.insert(task).second) {
      journaled_.push_back(span);
      journaled_tasks_.push_back(task);
    }
  });
  const std::string changes = FingerprintChanges(jc.fingerprint, fingerprint_);
  Require(changes.empty(), "-o " + options_.output + ": holds a campaign that cannot be resumed with these inputs (" +
                               changes + "); rerun it as it was, or use another folder");
  Require(bad_record.empty(), bad_record);
  journal_valid_bytes_ = jc.valid_bytes;
  journal_file_bytes_ = jc.file_bytes;
}

ProbeOptions Campaign::EngineOptions(int state, ProbeSolver engine) const {
  ProbeOptions p = options_.probe;
  p.solver = engine;
  p.polish = false;
  if (state >= 0) p.state_id = states_[state].id;
  return p;
}

const ProbeStart& Campaign::StartWithModuli(int state) const {
  // The moduli are computed once per state, by the first task of the state (any thread).
  auto& start = const_cast<ProbeStart&>(states_[state].start);
  std::call_once(*moduli_once_[state], [&] { ComputeProbeModuli(start); });
  return start;
}

std::vector<int> Campaign::PendingTasks() const {
  std::vector<bool> done(tasks_.size(), false);
  for (int t : journaled_tasks_) done[t] = true;
  std::vector<int> out;
  for (int t = 0; t < static_cast<int>(tasks_.size()); ++t)
    if (!done[t]) out.push_back(t);
  return out;
}

std::string Campaign::RunTask(int task) const {
  const CampaignTask& t = tasks_.at(task);
  const ProbeStart& start = StartWithModuli(t.state);
  const ProbeOptions o = EngineOptions(t.state, t.engine);
  const ProbeDirection& dir = states_[t.state].directions[t.direction];
  CampaignTaskResult r;
  r.task = task;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    r.result = RunProbeDirection(start, dir, t.direction, o);
  } catch (const std::exception& e) {
    r.result = ThrownDirection(start, dir, t.direction, o, e.what());
  }
  r.seconds = Since(t0);
  return SerializeTaskResult(r);
}

// ---- the run ----

nlohmann::json Campaign::SummaryJson(const std::vector<CampaignTaskResult>& results, const CampaignSummary& out,
                                    const nlohmann::json& run) const {
  nlohmann::json j;
  j["format"] = "granprobe-campaign";
  j["version"] = 1;
  j["build"] = {{"version", GRANPROBE_VERSION}};
  j["options"] = fingerprint_;
  j["options"].erase("states");
  j["options"].erase("format");
  j["options"].erase("build");
  nlohmann::json sets = nlohmann::json::array();
  for (const CampaignSet& s : sets_)
    sets.push_back({{"name", s.name}, {"first_direction", s.first_direction}, {"n_directions", s.n_directions}});
  j["sets"] = sets;
  nlohmann::json sts = nlohmann::json::array(), failures = nlohmann::json::array();
  for (int s = 0; s < static_cast<int>(states_.size()); ++s) {
    const CampaignState& cs = states_[s];
    nlohmann::json seconds = nlohmann::json::object(), warnings = nlohmann::json::array();
    int n_failed = 0, n_tasks = 0;
    for (std::size_t t = 0; t < tasks_.size(); ++t) {
      if (tasks_[t].state != s) continue;
      const CampaignTaskResult& r = results[t];
      const std::string engine = ToString(tasks_[t].engine);
      seconds[engine] = seconds.value(engine, 0.0) + r.seconds;
      ++n_tasks;
      n_failed += r.result.failed;
      for (const std::string& w : r.result.warnings) warnings.push_back(engine + ": " + w);
      if (r.result.failed)
        failures.push_back({{"state", cs.id}, {"engine", engine}, {"direction", tasks_[t].direction},
                            {"label", cs.directions[tasks_[t].direction].label}, {"message", r.result.failure}});
    }
    // The absolute path: `granprobe analyze` reads the states from any working directory.
    sts.push_back({{"id", cs.id},
                   {"path", fs::absolute(cs.path).lexically_normal().string()},
                   {"checksum", Hex(cs.checksum)},
                   {"n_disks", cs.start.s0.NumDisks()},
                   {"kappa", cs.start.s0.params.Kappa()},
                   {"mu", cs.start.s0.params.mu},
                   {"stress0", Vec(cs.start.stress0)},
                   {"input_residual", cs.start.input_residual},
                   {"n_directions", cs.directions.size()},
                   {"n_tasks", n_tasks},
                   {"n_failed", n_failed},
                   {"warnings", warnings},
                   {"seconds", seconds}});
  }
  j["states"] = sts;
  j["failures"] = failures;
  j["tables"] = out.files;
  j["n_tasks"] = out.n_tasks;
  j["n_failed"] = out.n_failed;
  j["status"] = out.n_failed == 0 ? "success" : "failures";
  j["run"] = run;
  return j;
}


CampaignSummary Campaign::Run(TaskScheduler& scheduler, const CampaignProgress& progress,
                              const nlohmann::json& run_info) {
  Require(writer_, "Campaign::Run: only the writer runs the campaign");
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path dir(options_.output);
  fs::create_directories(dir);
  const std::string journal_path = (dir / kJournal).string();
  JournalWriter journal(journal_path, fingerprint_, journal_valid_bytes_, journal_file_bytes_);

  std::vector<CampaignTaskResult> results(tasks_.size());
  std::vector<bool> have(tasks_.size(), false);
  // The sliding rows go to disk as they come (SlidingSpill): the writer holds the records only.
  SlidingSpill sliding((dir / kSlidingSpill).string(), tasks_.size());
  auto keep = [&](CampaignTaskResult&& r) {
    sliding.Add(r.task, r.result.sliding);
    std::vector<SlidingRecord>().swap(r.result.sliding);
    have[r.task] = true;
    results[r.task] = std::move(r);
  };
  for (const JournalSpan& span : journaled_) keep(ParseTaskResult(ReadJournalRecord(journal_path, span)));
  CampaignProgressInfo info;
  info.total = static_cast<int>(tasks_.size());
  info.resumed = info.done = static_cast<int>(journaled_.size());
  for (std::size_t t = 0; t < tasks_.size(); ++t) info.failed += have[t] && results[t].result.failed;
  const std::vector<int> pending = PendingTasks();
  int finished_now = 0;
  scheduler.Run(
      pending, [this](int task) { return RunTask(task); },
      [&](int task, const std::string& payload) {
        journal.Append(payload);
        // The result the tables use is the one read back from its text, as after a resume.
        CampaignTaskResult r = ParseTaskResult(payload);
        Require(r.task == task, "campaign: a result for the wrong task");
        info.failed += r.result.failed;
        keep(std::move(r));
        ++info.done;
        ++finished_now;
        info.elapsed = Since(t0);
        const int left = info.total - info.done;
        info.eta = left == 0 ? 0.0 : info.elapsed / finished_now * left;
        if (progress) progress(info);
      });
  for (std::size_t t = 0; t < tasks_.size(); ++t)
    Require(have[t], "campaign: task " + std::to_string(t) + " has no result");

  CampaignSummary out;
  out.n_tasks = info.total;
  out.n_resumed = info.resumed;
  out.n_failed = info.failed;
  out.files = WriteCampaignTables(*this, results, sliding);
  for (std::size_t t = 0; t < tasks_.size(); ++t)
    out.n_records += static_cast<int>(results[t].result.records.size());

  out.seconds = Since(t0);
  nlohmann::json run = run_info;
  run["seconds"] = out.seconds;
  run["n_resumed"] = out.n_resumed;
  run["scheduler"] = scheduler.Describe();
  if (const std::vector<long> rss = scheduler.WorkerPeakRssKb(); !rss.empty()) run["worker_peak_rss_kb"] = rss;
  // campaign.json, last: its presence says the folder is complete.
  const nlohmann::json j = SummaryJson(results, out, run);
  WriteTextAtomically(dir / "campaign.json", [&](std::ostream& os) { os << j.dump(2) << '\n'; });
  out.files.push_back("campaign.json");
  out.files.push_back(kJournal);
  if (out.n_failed > 0) {
    out.status = CampaignSummary::Status::kFailures;
    out.message = std::to_string(out.n_failed) + " of " + std::to_string(out.n_tasks) +
                  " tasks failed (tables written; see their status column and campaign.json failures)";
  }
  return out;
}

}  // namespace granprobe
