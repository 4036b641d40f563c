// Probe campaigns (issue 13, docs/cli.md "campaign", docs/file-formats.md "Campaign folder"):
// every probe set over many states in one run, with one or both engines, as independent
// (state, engine, direction) tasks executed by a TaskScheduler (worker processes:
// campaign_workers.h, or MPI ranks: campaign_mpi.h), recorded one by one in a journal so that an interrupted campaign resumes.
//
// Determinism: a task's result depends only on its state, direction and the options (each
// task builds its own quasistatic solver; nothing carries over between tasks), every result
// goes through the same text serialization whether it was computed now or read back from the
// journal, and the tables are assembled in the plan's fixed order. The probe table's
// `seconds` column (the measured wall time of each row) is the one field that differs between
// runs; campaign.json keeps its timings under `run` and `states[].seconds`.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "src/protocols/campaign_journal.h"
#include "src/protocols/probe.h"

namespace granprobe {

enum class CampaignEngine { kQuasistatic, kDem, kBoth };
const char* ToString(CampaignEngine engine);
// "quasistatic" | "dem" | "both"; InputError naming the text otherwise.
CampaignEngine ParseCampaignEngine(const std::string& name);

struct CampaignOptions {
  std::vector<std::string> states;  // state files (HDF5); ids = file stems (must be distinct)
  // Named probe sets (inplane, outofplane, shear, neutral), run in this order; a state's
  // directions are numbered across them (inplane 0–11, then outofplane 12–27, … for the default).
  std::vector<std::string> sets{"inplane", "outofplane", "shear", "neutral"};
  CampaignEngine engine = CampaignEngine::kQuasistatic;
  // base, amplitudes, tol (0: each engine's default), slip_threshold and the engines' own
  // options; `solver`, `state_id` and `polish` are set per task (the campaign never polishes:
  // a state out of equilibrium is refused).
  ProbeOptions probe;
  bool mixed_parameters = false;  // accept states whose Parameters (K_N, K_T, μ, P, ρ) differ
  std::string output;             // the campaign folder (created if missing)
  void Validate() const;          // InputError naming the field
};

// The fixed plan: states in the order given, then (engine, direction) in set order.
struct CampaignSet {
  std::string name;
  int first_direction = 0;  // index of its first direction in a state's numbering
  int n_directions = 0;
};

struct CampaignState {
  std::string id;                      // file stem: the tables' `state` column
  std::string path;                    // as given
  std::uint64_t checksum = 0;          // StateChecksum of the file's contents
  std::vector<ProbeDirection> directions;  // across the sets (neutral depends on σ⃗₀)
  ProbeStart start;                    // σ₀ checked; moduli computed by the first task that needs them
};

struct CampaignTask {
  int state = 0;      // index in CampaignPlan::states
  ProbeSolver engine = ProbeSolver::kQuasistatic;
  int direction = 0;  // index in the state's numbering
};

struct CampaignTaskResult {
  int task = 0;
  double seconds = 0;                  // wall time of the task (moduli excluded)
  ProbeDirectionResult result;
};

// Progress after each finished task: done (including the tasks resumed from the journal),
// total, failures so far, elapsed seconds of this run, ETA in seconds (< 0: unknown).
struct CampaignProgressInfo {
  int done = 0, total = 0, resumed = 0, failed = 0;
  double elapsed = 0, eta = -1;
};
using CampaignProgress = std::function<void(const CampaignProgressInfo&)>;

// Executes tasks. Run calls `work(task)` for every task of `pending` (any order, any thread
// or process) and `done(task, payload)` with its serialized result on the calling process,
// one call at a time. Implementations: ProcessScheduler (campaign_workers.h), MpiScheduler
// (campaign_mpi.h).
class TaskScheduler {
 public:
  virtual ~TaskScheduler() = default;
  virtual void Run(const std::vector<int>& pending, const std::function<std::string(int)>& work,
                   const std::function<void(int, const std::string&)>& done) = 0;
  virtual std::string Describe() const = 0;  // e.g. "2 worker processes", "2 ranks x 1 thread"
  // Peak resident set of each worker (kB), known after Run; empty if not measured.
  virtual std::vector<long> WorkerPeakRssKb() const { return {}; }
};

int DefaultThreads();  // std::thread::hardware_concurrency(), at least 1 (the default worker count)

struct CampaignSummary {
  enum class Status { kSuccess, kFailures };  // kFailures: some direction failed (in the tables)
  Status status = Status::kSuccess;
  std::string message;
  int n_tasks = 0;
  int n_resumed = 0;        // taken from the journal
  int n_failed = 0;         // tasks with a failed amplitude
  int n_records = 0;        // rows of probes.csv (+ probes_dem.csv)
  double seconds = 0;       // wall time of this run
  std::vector<std::string> files;  // written, in the folder
  bool ok() const { return status == Status::kSuccess; }
  std::string BriefReport() const;
};

class Campaign {
 public:
  // Reads and checks every input before anything is written: options, sets, the states
  // (readable, checksums, ids distinct, one parameter set unless mixed_parameters, each in
  // equilibrium to the probe tolerance — named otherwise), and, when `writer`, the output
  // folder and an existing journal (a changed option or state refuses to resume, naming what
  // changed). Throws InputError. Writes nothing.
  Campaign(const CampaignOptions& options, bool writer);
  ~Campaign();

  const CampaignOptions& options() const { return options_; }
  const std::vector<CampaignState>& states() const { return states_; }
  const std::vector<CampaignSet>& sets() const { return sets_; }
  const std::vector<CampaignTask>& tasks() const { return tasks_; }
  std::vector<int> PendingTasks() const;  // tasks not in the journal, in plan order

  // Runs one task and serializes its result (thread-safe; never throws for a solver failure:
  // an exception inside the solver becomes a failed direction).
  std::string RunTask(int task) const;

  // The writer's whole run: creates the folder and journal, executes the pending tasks with
  // `scheduler` (journaling each result as it arrives), then writes the tables and
  // campaign.json atomically. `run_info` is stored under campaign.json's `run` (threads,
  // ranks, command line …).
  CampaignSummary Run(TaskScheduler& scheduler, const CampaignProgress& progress,
                      const nlohmann::json& run_info);

 private:
  ProbeOptions EngineOptions(int state, ProbeSolver engine) const;
  const ProbeStart& StartWithModuli(int state) const;
  nlohmann::json SummaryJson(const std::vector<CampaignTaskResult>& results, const CampaignSummary& out,
                             const nlohmann::json& run) const;  // campaign.json

  CampaignOptions options_;
  bool writer_;
  std::vector<CampaignState> states_;
  std::vector<CampaignSet> sets_;
  std::vector<CampaignTask> tasks_;
  nlohmann::json fingerprint_;                 // what must match to resume
  std::vector<JournalSpan> journaled_;         // the tasks' records in the journal (first of each task)
  std::vector<int> journaled_tasks_;
  std::size_t journal_valid_bytes_ = 0, journal_file_bytes_ = 0;  // its intact prefix, its size
  mutable std::vector<std::unique_ptr<std::once_flag>> moduli_once_;
};

// The sliding rows of the finished tasks, kept on disk until the tables are written: they are
// a campaign's bulk (1.25 M rows, 99 MB of table, for the paper preset's 5600-disk sample),
// and the writer would otherwise hold them all. Each task's rows are formatted as the
// sliding table's lines and appended to a scratch file (`path`, removed by the destructor);
// CopyTo writes them back in any order. Not thread-safe.
class SlidingSpill {
 public:
  SlidingSpill(const std::string& path, std::size_t n_tasks);  // creates or truncates `path`
  ~SlidingSpill();
  SlidingSpill(const SlidingSpill&) = delete;
  SlidingSpill& operator=(const SlidingSpill&) = delete;
  void Add(int task, const std::vector<SlidingRecord>& rows);  // a task's rows (again: the later ones count)
  void CopyTo(std::ostream& out, int task) const;               // its lines, as formatted by Add
  std::uint64_t bytes() const { return end_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::vector<std::pair<std::uint64_t, std::uint64_t>> spans_;  // per task: offset, bytes
  std::uint64_t end_ = 0;
};

// Writes the campaign's tables into its folder atomically (probes.csv, sliding.csv; with both
// engines also probes_dem.csv, sliding_dem.csv, crossval.csv), rows in the plan's order;
// returns the file names. `results` indexed by task, their sliding rows in `sliding`.
std::vector<std::string> WriteCampaignTables(const Campaign& campaign, const std::vector<CampaignTaskResult>& results,
                                             const SlidingSpill& sliding);

// Serialization of a task result (the journal's and the MPI messages' payload); exact for
// every double (%.17g). ParseTaskResult throws InputError on a malformed payload.
std::string SerializeTaskResult(const CampaignTaskResult& r);
CampaignTaskResult ParseTaskResult(const std::string& payload);

}  // namespace granprobe
