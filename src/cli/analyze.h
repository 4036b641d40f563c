// `granprobe analyze` as a function, for the commands that run it in-process (reproduce).
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "src/analysis/point_analysis.h"

namespace granprobe::cli {

struct AnalyzeArgs {
  std::vector<std::string> inputs;
  std::vector<std::string> states;
  std::string output;
  std::string dem;
  std::string curve;
  std::string python;
  std::string plots = GRANPROBE_PLOTS_DIR;
  bool json = false;
  bool pdf = false;
  bool no_figures = false;
  PointAnalysisOptions options;
  bool quiet = false;  // print nothing (warnings stay in analysis.json)
};

// The whole command: checks, reads, analyses, writes analysis.json, the tables and figures
// into a.output. InputError for bad input (nothing written), SolverFailure for moduli.
void RunAnalyze(AnalyzeArgs& a);

// Runs `python script args…` with stdout+stderr into `log`; "" on success, else why not
// (exit code 3 of the scripts: no matplotlib).
std::string RunPlotScript(const std::string& python, const std::filesystem::path& script,
                          const std::vector<std::string>& args, const std::filesystem::path& log);

}  // namespace granprobe::cli
