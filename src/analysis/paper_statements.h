// The statements of Froiio & Roux, "Incremental response of granular materials: DEM results",
// checked against a measured analysis (issue 15, docs/reproduction.md). Each statement has a
// criterion fixed in advance (stated in the report and in paper_statements.cpp, chosen from
// the physics and the estimators' resolution, not from the measured values), the measured
// value at every investigation point and a verdict.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace granprobe {

struct PaperStatement {
  std::string id;         // short key, e.g. "flow_rule"
  std::string paper;      // what the paper says
  std::string criterion;  // what counts as reproduced
  std::string measured;   // the measured values (per point)
  enum class Verdict { kReproduced, kNotReproduced, kNotEvaluated } verdict = Verdict::kNotEvaluated;
  std::string note;       // why not evaluated, or what failed
};
const char* ToString(PaperStatement::Verdict v);  // "reproduced" | "not reproduced" | "not evaluated"

// Evaluates every statement from the output folder of `granprobe analyze` (analysis.json,
// records.csv, superposition.csv), quasistatic points only. InputError if analysis.json or
// records.csv cannot be read.
std::vector<PaperStatement> EvaluatePaperStatements(const std::string& analysis_dir);

}  // namespace granprobe
