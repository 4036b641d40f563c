// Public campaigns (include/granprobe/campaign.h) over src/protocols/campaign.h, on forked
// worker processes (campaign_workers.h), as `granprobe campaign` without MPI.
#include <granprobe/campaign.h>

#include <cstdio>

#include <nlohmann/json.hpp>

#include "src/api/convert.h"
#include "src/model/error.h"
#include "src/protocols/campaign.h"
#include "src/protocols/campaign_workers.h"

namespace granprobe::api {

namespace {

granprobe::CampaignOptions FromApi(const CampaignOptions& o) {
  granprobe::CampaignOptions c;
  c.states = o.states;
  c.sets = o.sets;
  c.engine = ParseCampaignEngine(o.engine);
  c.probe = ToInternal(o.probe);
  c.mixed_parameters = o.mixed_parameters;
  c.output = o.output;
  return c;
}

}  // namespace

void CampaignOptions::Validate() const {
  Require(workers >= 0, "CampaignOptions::workers = " + std::to_string(workers) + ": must be >= 0");
  FromApi(*this).Validate();
}

std::string CampaignSummary::BriefReport() const {
  char buf[200];
  std::snprintf(buf, sizeof buf, "%s: %d tasks (%d resumed), %d failed, %d records, %.3g s", status.c_str(),
                n_tasks, n_resumed, n_failed, n_records, seconds);
  return message.empty() ? std::string(buf) : std::string(buf) + "; " + message;
}

CampaignSummary RunCampaign(const CampaignOptions& options, const CampaignProgressCallback& progress) {
  options.Validate();
  Campaign campaign(FromApi(options), /*writer=*/true);
  ProcessScheduler scheduler(options.workers);
  CampaignProgress internal_progress;
  if (progress)
    internal_progress = [&progress](const CampaignProgressInfo& p) { progress(p.done, p.total, p.failed); };
  nlohmann::json run;
  run["command"] = "granprobe::api::RunCampaign";
  run["workers_per_rank"] = options.workers;
  run["ranks"] = 1;
  const granprobe::CampaignSummary s = campaign.Run(scheduler, internal_progress, run);
  CampaignSummary out;
  out.status = s.ok() ? "success" : "failures";
  out.message = s.message;
  out.n_tasks = s.n_tasks;
  out.n_resumed = s.n_resumed;
  out.n_failed = s.n_failed;
  out.n_records = s.n_records;
  out.seconds = s.seconds;
  out.files = s.files;
  return out;
}

}  // namespace granprobe::api
