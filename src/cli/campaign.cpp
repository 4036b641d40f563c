// `granprobe campaign STATE.h5… --sets inplane,outofplane,shear,neutral [--engine
//  quasistatic|dem|both] [--amplitudes 1:12] [--base …] [--tol T] [--threads N] [--mpi auto|on|off]
//  [--quiet] [--json] -o campaign/` (issue 13; docs/cli.md, docs/file-formats.md "Campaign
// folder"). Every set on every state as (state, engine, direction) tasks on a thread pool, or
// over MPI ranks under mpirun; resumable from the folder's journal. Exit 0: every direction
// converged; 1: the tables are written but some direction failed; 2: bad input, nothing written.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/model/error.h"
#include "src/protocols/campaign.h"
#include "src/protocols/campaign_mpi.h"
#include "src/protocols/campaign_workers.h"

namespace granprobe::cli {

namespace {

struct CampaignArgs {
  CampaignOptions options;
  std::string sets = "inplane,outofplane,shear,neutral";
  std::string engine = "quasistatic";
  std::string amplitudes = "1:12";
  std::string mpi = "auto";
  std::string qs_method = "variational";
  int threads = 0;
  bool json = false;
  bool quiet = false;
};

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string Duration(double s) {
  char buf[32];
  if (s < 0) return "?";
  if (s < 120) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 7200) std::snprintf(buf, sizeof buf, "%.1fmin", s / 60);
  else std::snprintf(buf, sizeof buf, "%.1fh", s / 3600);
  return buf;
}

// At most one line every 5 s (and the last one): a campaign may have thousands of tasks.
void Report(const CampaignProgressInfo& p) {
  static double last = -1e9;
  if (p.done < p.total && p.elapsed - last < 5.0) return;
  last = p.elapsed;
  std::fprintf(stderr, "campaign: %d/%d tasks done (%d resumed), %d failed, %s elapsed, ETA %s\n", p.done, p.total,
               p.resumed, p.failed, Duration(p.elapsed).c_str(), Duration(p.eta).c_str());
}

bool UseMpi(const std::string& mode) {
  Require(mode == "auto" || mode == "on" || mode == "off", "--mpi " + mode + ": expected auto, on or off");
  if (mode == "off") return false;
  if (mode == "on") {
    Require(BuiltWithMpi(), "--mpi on: this granprobe was built without MPI (install libopenmpi-dev, rebuild)");
    return true;
  }
  // auto: MPI when started by mpirun. A build without MPI under mpirun would run the whole
  // campaign once per rank, all writing the same folder: refuse.
  if (!LaunchedByMpirun()) return false;
  Require(BuiltWithMpi(), "started by mpirun, but this granprobe was built without MPI (install libopenmpi-dev, "
                          "rebuild; or pass --mpi off to run each rank alone)");
  return true;
}

void RunCampaignCommand(CampaignArgs& a) {
  const bool use_mpi = UseMpi(a.mpi);
  Require(a.threads >= 0, "--threads " + std::to_string(a.threads) + ": must be >= 0 (0: all cores)");
  // Over MPI ranks each rank is one worker (its main thread does the MPI calls, one thread
  // computes: the serial OpenBLAS is not thread-safe, see campaign_workers.h).
  Require(!use_mpi || a.threads <= 1, "--threads " + std::to_string(a.threads) +
                                          ": under MPI each rank runs one worker (use mpirun -np for more)");
  MpiSession mpi(use_mpi);
  const int threads = use_mpi ? 1 : (a.threads > 0 ? a.threads : DefaultThreads());

  // Every input is checked on every rank before anything is written; ranks agree on the
  // outcome so that none is left waiting.
  std::unique_ptr<Campaign> campaign;
  std::string error;
  try {
    a.options.sets = SplitCommas(a.sets);
    a.options.engine = ParseCampaignEngine(a.engine);
    a.options.probe.amplitudes = ParseAmplitudes(a.amplitudes);
    CheckSubstepMethod(a.qs_method);
    campaign = std::make_unique<Campaign>(a.options, mpi.rank() == 0);
  } catch (const InputError& e) {
    if (!mpi.active()) throw;
    error = e.what();
  }
  if (mpi.active()) {
    const int root_failed = mpi.BroadcastFromRoot(error.empty() ? 0 : 1);
    const int any_failed = mpi.AllreduceMax(error.empty() ? 0 : 1);
    if (any_failed) {
      // Rank 0's message, or the other ranks' if rank 0 had none; exit code 2 everywhere. The
      // message is written before the ranks agree to stop: a rank that exits first makes
      // mpiexec kill the others, which must not lose it.
      if (!error.empty() && (mpi.rank() == 0 || !root_failed)) std::cerr << "granprobe: error: " << error << std::endl;
      mpi.AllreduceMax(0);
      mpi.Finalize();
      std::exit(kExitBadInput);
    }
  }

  if (mpi.rank() != 0) {
    ServeCampaignTasks(mpi, *campaign, threads);
    return;
  }
  nlohmann::json run;
  run["command"] = CommandLine();
  run["workers_per_rank"] = threads;
  run["ranks"] = mpi.size();
  CampaignSummary s;
  try {
    std::unique_ptr<TaskScheduler> scheduler;
    if (mpi.active())
      scheduler = std::make_unique<MpiScheduler>(mpi, threads);
    else
      scheduler = std::make_unique<ProcessScheduler>(threads);
    if (!a.quiet)
      std::fprintf(stderr, "campaign: %zu states, %zu tasks (%zu to run), %s\n", campaign->states().size(),
                   campaign->tasks().size(), campaign->PendingTasks().size(), scheduler->Describe().c_str());
    s = campaign->Run(*scheduler, a.quiet ? CampaignProgress{} : CampaignProgress(Report), run);
  } catch (...) {
    if (mpi.active() && mpi.size() > 1) {
      std::cerr << "granprobe: error: the campaign stopped; aborting the other ranks" << std::endl;
      mpi.Abort(kExitSolverFailure);
      std::exit(kExitSolverFailure);
    }
    throw;
  }
  if (a.json) {
    nlohmann::json j;
    j["output"] = a.options.output;
    j["files"] = s.files;
    j["n_states"] = campaign->states().size();
    j["n_tasks"] = s.n_tasks;
    j["n_resumed"] = s.n_resumed;
    j["n_failed"] = s.n_failed;
    j["n_records"] = s.n_records;
    j["status"] = s.ok() ? "success" : "failures";
    j["seconds"] = s.seconds;
    PrintJson(j);
  } else {
    std::cout << "campaign: " << s.BriefReport() << " -> " << a.options.output << "\n";
  }
  if (!s.ok()) throw SolverFailure(s.message);
}

}  // namespace

void RegisterCampaign(CLI::App& app) {
  auto args = std::make_shared<CampaignArgs>();
  CLI::App* cmd = app.add_subcommand("campaign", "probe sets over many states, on worker processes or MPI ranks, resumable");
  cmd->add_option("states", args->options.states, "equilibrated state files (HDF5); ids = file stems")->required();
  cmd->add_option("--sets", args->sets, "comma-separated probe sets: inplane, outofplane, shear, neutral")
      ->capture_default_str();
  cmd->add_option("--engine", args->engine, "quasistatic | dem | both (cross-validation)")->capture_default_str();
  cmd->add_option("--amplitudes", args->amplitudes, "multipliers of the base: a:b[:step] or k1,k2,...")
      ->capture_default_str();
  cmd->add_option("--base", args->options.probe.base, "base amplitude |dsig| (P)")->capture_default_str();
  cmd->add_option("--tol", args->options.probe.tol,
                  "equilibrium tolerance of every record (0: 1e-9 quasistatic, 1e-4 dem)")
      ->capture_default_str();
  cmd->add_option("--slip-threshold", args->options.probe.slip_threshold,
                  "a contact slides when |slip| > this * |deps| * d")
      ->capture_default_str();
  cmd->add_option("--qs-method", args->qs_method,
                  "quasistatic: sub-step formulation: variational, the only one since the semismooth sub-step was removed (docs/quasistatic.md)")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "worker processes (0: all cores); under MPI one per rank")
      ->capture_default_str();
  cmd->add_option("--mpi", args->mpi,
                  BuiltWithMpi() ? "auto (MPI when started by mpirun) | on | off"
                                 : "auto | on | off (this granprobe was built without MPI: only off works)")
      ->capture_default_str();
  cmd->add_flag("--mixed-parameters", args->options.mixed_parameters,
                "accept states with different parameters (K_N, K_T, mu, P, rho)");
  cmd->add_option("-o,--output", args->options.output, "campaign folder (created; resumed if it holds a journal)")
      ->required();
  cmd->add_flag("--json", args->json, "machine-readable summary");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  cmd->callback([args] { RunCampaignCommand(*args); });
}

}  // namespace granprobe::cli
