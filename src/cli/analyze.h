// `granprobe analyze` as a function, for the commands that run it in-process (reproduce).
#pragma once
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

}  // namespace granprobe::cli
