// The report of `granprobe analyze` (docs/analysis.md, docs/file-formats.md): analysis.json
// (DESIGN.md §9 keys per investigation point) and the CSV tables the figures are drawn from.
// Output is deterministic: no times, no paths, keys in sorted order.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "src/analysis/point_analysis.h"

namespace granprobe {

// The whole analysis.json document (points sorted as given, then the C_P table).
nlohmann::json AnalysisJson(const ProbeData& data, const std::vector<PointAnalysis>& points);

// The CSV tables, each written atomically into `dir` (which must exist): records.csv,
// amplitudes.csv, points.csv, cp_table.csv, superposition.csv, fabric.csv. Returns their names.
std::vector<std::string> WriteAnalysisTables(const std::string& dir, const ProbeData& data,
                                             const std::vector<PointAnalysis>& points);

}  // namespace granprobe
