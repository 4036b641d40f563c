// `granprobe reproduce` (issue 15, docs/reproduction.md): the reference study end to end.
// reproduce.cpp: the command; reproduce_study.cpp: the stages of one study; reproduce_report.cpp:
// index.md and index.html.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "src/protocols/reproduce_config.h"
#include "src/protocols/reproduce_stage.h"

namespace granprobe::cli {

struct StudyOptions {
  bool quiet = false;
  bool pictures = true;  // the packing pictures (the main study; not the κ-scan repeats)
  std::string python;    // interpreter for figures and pictures
};

// One study (one κ): its stages' records and where their outputs are.
struct StudyResult {
  double kappa = 0;
  std::filesystem::path root;          // the stages folder
  std::vector<StageRecord> records;    // in stage order
  std::vector<std::string> point_ids;  // q1.20, … in stop order
  nlohmann::json moduli;               // moduli stage summary (per point)
  nlohmann::json analysis;             // analysis.json
  int n_failed_directions = 0;         // probe directions that did not converge at every amplitude
  std::filesystem::path Folder(const std::string& stage) const { return root / stage; }
  const StageRecord* Record(const std::string& stage) const;
};

// Runs (or reuses) every stage of the study in `root`: assembly, biaxial, equilibrate,
// moduli, probes, crossval, analysis, pictures. InputError on bad input; SolverFailure when a
// stage's solver fails (its record is on stderr; finished stages stay).
StudyResult RunStudy(const ReproduceConfig& config, const std::filesystem::path& root, const StudyOptions& options);

// index.md and index.html in `output` (atomically): `main` is the study of the configured κ,
// `scan` the studies of --kappa-scan (may include main's κ). Returns the file names.
std::vector<std::string> WriteReproductionReport(const std::filesystem::path& output, const ReproduceConfig& config,
                                                 const StudyResult& main, const std::vector<StudyResult>& scan,
                                                 const std::string& python, bool quiet);

}  // namespace granprobe::cli
