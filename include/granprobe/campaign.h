// Probe campaigns (docs/api.md, docs/cli.md "campaign"): every probe set over many state files
// with one or both engines, in forked worker processes, journaled (an interrupted campaign
// resumes), written as tables into a folder.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <granprobe/probe.h>

namespace granprobe::api {

struct CampaignOptions {
  std::vector<std::string> states;  // state files (ids = file stems, distinct)
  std::vector<std::string> sets{"inplane", "outofplane", "shear", "neutral"};
  std::string engine = "quasistatic";  // quasistatic | dem | both
  ProbeOptions probe;                  // solver, state_id and polish are set per task
  bool mixed_parameters = false;       // accept states whose parameters differ
  std::string output;                  // the campaign folder (created if missing)
  int workers = 1;                     // worker processes (0: all cores), ≥ 0
  void Validate() const;
};

struct CampaignSummary {
  std::string status = "failures";  // success | failures
  std::string message;
  int n_tasks = 0, n_resumed = 0, n_failed = 0, n_records = 0;
  double seconds = 0;
  std::vector<std::string> files;  // written, in the folder
  bool ok() const { return status == "success"; }
  std::string BriefReport() const;
};

// Progress after each task: done, total, failed so far.
using CampaignProgressCallback = std::function<void(int done, int total, int failed)>;

// Forks the workers: call it before the process starts threads of its own and before any
// other solve — a process that has factorized a matrix carries CHOLMOD's OpenMP thread pool,
// which does not survive fork() (the workers would hang). The CLI and the Python module's
// campaign() run it in a fresh process.
CampaignSummary RunCampaign(const CampaignOptions& options, const CampaignProgressCallback& progress = {});

}  // namespace granprobe::api
