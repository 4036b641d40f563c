// `granprobe analyze campaign/ | probes.csv… [--state STATE.h5…] -o analysis/ [--json] [--pdf]
//  [--python PATH] [--dem probes_dem.csv] [--curve curve.csv]` (DESIGN.md §7, §9;
// docs/analysis.md). Reads probe tables (a campaign folder: probes.csv, sliding.csv,
// campaign.json), the states they were run from, analyses each investigation point (one per
// state and solver) and writes analysis.json, the CSV tables and the figures. Every input is
// read and every estimate computed before anything is written: bad input exits 2 with
// nothing written.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <tuple>

#include "src/analysis/analysis_report.h"
#include "src/analysis/moduli.h"
#include "src/analysis/point_analysis.h"
#include "src/cli/analyze.h"
#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/io/atomic_file.h"
#include "src/io/output_path.h"
#include "src/io/state_file.h"
#include "src/model/error.h"

extern char** environ;

namespace granprobe::cli {

namespace fs = std::filesystem;

std::string RunPlotScript(const std::string& python, const fs::path& script, const std::vector<std::string>& args,
                          const fs::path& log) {
  if (!fs::is_regular_file(script)) return "no plot script " + script.filename().string();
  std::vector<std::string> argv{python, script.string()};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> cargv;
  for (std::string& s : argv) cargv.push_back(s.data());
  cargv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, python.c_str(), &actions, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return "cannot run " + python + " (" + std::strerror(rc) + ")";
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
  std::ifstream f(log);
  std::string line, last;
  while (std::getline(f, line))
    if (!line.empty()) last = line;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 3) return python + " has no matplotlib (" + last + ")";
  return script.filename().string() + " failed: " + last;
}

namespace {

struct Inputs {
  std::vector<std::string> tables;   // probe tables, in order
  std::vector<std::string> sliding;  // companion sliding table per probe table ("" if none)
  std::map<std::string, std::string> states;  // id → file
};

// probes.csv → probes.sliding.csv, if it exists.
std::string CompanionSliding(const fs::path& table) {
  fs::path s = table;
  s.replace_extension();
  s += ".sliding.csv";
  return fs::exists(s) ? s.string() : std::string();
}

void AddCampaign(const fs::path& dir, Inputs& in) {
  const fs::path probes = dir / "probes.csv", json = dir / "campaign.json",
                 sliding = dir / "sliding.csv";
  Require(fs::is_regular_file(probes), "campaign folder " + dir.string() + ": no probes.csv");
  Require(fs::is_regular_file(json), "campaign folder " + dir.string() + ": no campaign.json");
  in.tables.push_back(probes.string());
  in.sliding.push_back(fs::is_regular_file(sliding) ? sliding.string() : std::string());
  nlohmann::json j;
  try {
    std::ifstream f(json);
    j = nlohmann::json::parse(f);
  } catch (const std::exception& e) {
    throw InputError(json.string() + ": not valid JSON (" + e.what() + ")");
  }
  Require(j.is_object() && j.contains("states") && j["states"].is_array(),
          json.string() + ": no \"states\" array");
  for (const auto& s : j["states"]) {
    Require(s.is_object() && s.contains("id") && s["id"].is_string() && s.contains("path") &&
                s["path"].is_string(),
            json.string() + ": every entry of \"states\" needs string \"id\" and \"path\"");
    // A relative path is taken from the campaign folder, else from the working directory.
    fs::path p = s["path"].get<std::string>();
    if (p.is_relative() && fs::exists(dir / p)) p = dir / p;
    in.states.emplace(s["id"].get<std::string>(), p.string());
  }
}

Inputs ResolveInputs(const AnalyzeArgs& a) {
  Inputs in;
  for (const std::string& x : a.inputs) {
    Require(fs::exists(x), "input " + x + ": no such file or folder");
    if (fs::is_directory(x)) {
      AddCampaign(x, in);
    } else {
      in.tables.push_back(x);
      in.sliding.push_back(CompanionSliding(x));
    }
  }
  if (!a.dem.empty()) {
    Require(fs::is_regular_file(a.dem), "--dem " + a.dem + ": no such file");
    in.tables.push_back(a.dem);
    in.sliding.push_back(CompanionSliding(a.dem));
  }
  for (const std::string& s : a.states) in.states[fs::path(s).stem().string()] = s;  // --state wins
  return in;
}

void CheckCurve(const std::string& path) {
  std::ifstream f(path);
  Require(static_cast<bool>(f), "--curve " + path + ": cannot open");
  std::string header;
  std::getline(f, header);
  Require(
      header.find("eps22") != std::string::npos && header.find("stress_ratio") != std::string::npos,
      "--curve " + path + ": not a biaxial curve table (needs columns eps22 and stress_ratio)");
}

struct PointKey {
  double ratio;
  std::string state, solver;
  bool operator<(const PointKey& o) const {
    return std::tie(ratio, state, solver) < std::tie(o.ratio, o.state, o.solver);
  }
};

// Runs `python plot_all.py …`; returns "" on success or why the figures were not drawn.
std::string DrawFigures(const AnalyzeArgs& a, const std::string& python,
                        std::vector<std::string>& figures) {
  const fs::path script = fs::path(a.plots) / "plot_all.py";
  if (!fs::is_regular_file(script)) return "no plot scripts at " + script.string();
  const fs::path staging = fs::path(a.output) / ".figures.tmp";
  fs::remove_all(staging);
  fs::create_directories(staging);
  std::vector<std::string> args{"--data", a.output, "--out", staging.string()};
  if (a.pdf) args.push_back("--pdf");
  if (!a.curve.empty()) args.insert(args.end(), {"--curve", a.curve});
  const std::string reason = RunPlotScript(python, script, args, staging / "plot.log");
  if (reason.empty()) {
    std::vector<fs::path> made;
    for (const auto& e : fs::directory_iterator(staging))
      if (e.path().extension() == ".png" || e.path().extension() == ".pdf")
        made.push_back(e.path());
    std::sort(made.begin(), made.end());
    for (const fs::path& p : made) {
      fs::rename(p, fs::path(a.output) / p.filename());
      figures.push_back(p.filename().string());
    }
  }
  fs::remove_all(staging);
  return reason;
}

}  // namespace

void RunAnalyze(AnalyzeArgs& a) {
  // Bad input first: options, outputs, inputs, states; then every estimate; then the files.
  a.options.Validate();
  CheckOutputDirectory(a.output, "-o");
  const std::string python = a.python.empty() ? GRANPROBE_PLOT_PYTHON : a.python;
  if (!a.python.empty())
    Require(access(a.python.c_str(), X_OK) == 0, "--python " + a.python + ": not an executable");
  if (!a.curve.empty()) CheckCurve(a.curve);
  const Inputs in = ResolveInputs(a);
  ProbeData data;
  for (size_t t = 0; t < in.tables.size(); ++t) {
    std::vector<AnalysisRecord> r = ReadProbeRecords(in.tables[t], static_cast<int>(t));
    data.records.insert(data.records.end(), r.begin(), r.end());
  }
  AssignPaths(data);
  for (size_t t = 0; t < in.sliding.size(); ++t)
    if (!in.sliding[t].empty())
      AttachSlidingTable(data, static_cast<int>(t), in.sliding[t], SlidingRows::kFabric);
  // Points: (state, solver); every state must be given.
  std::map<std::pair<std::string, std::string>, std::vector<int>> groups;
  for (int i = 0; i < static_cast<int>(data.records.size()); ++i) {
    const AnalysisRecord& r = data.records[i];
    Require(in.states.count(r.probe.state),
            in.tables[r.table] + ": records of state '" + r.probe.state +
                "' but no state file was given for it (--state " + r.probe.state +
                ".h5, or the campaign's campaign.json)");
    groups[{r.probe.state, r.probe.solver}].push_back(i);
  }
  std::map<std::string, State> states;
  std::map<std::string, Mat3> moduli;
  for (const auto& [key, list] : groups) {
    const std::string& id = key.first;
    if (states.count(id)) continue;
    states.emplace(id, ReadState(in.states.at(id)));
    const ModuliSummary m = ComputeModuli(states.at(id), ModuliOptions{});
    if (!m.ok()) throw SolverFailure("moduli of state " + id + ": " + m.BriefReport());
    moduli[id] = m.C * states.at(id).params.Kappa();
  }
  for (const auto& [id, path] : in.states)
    if (!states.count(id))
      data.warnings.push_back("state " + id + " (" + fs::path(path).filename().string() +
                              ") has no probe record");
  std::map<PointKey, PointAnalysis> sorted;
  for (const auto& [key, list] : groups) {
    const State& s = states.at(key.first);
    PointInput pi;
    pi.state_id = key.first;
    pi.solver = key.second;
    pi.stress0 = StressVec3(s);
    pi.kappa = s.params.Kappa();
    pi.C = moduli.at(key.first);
    pi.state = &s;
    PointAnalysis p = AnalyzePoint(data, list, pi, a.options);
    sorted.emplace(PointKey{p.stress_ratio, key.first, key.second}, std::move(p));
  }
  std::vector<PointAnalysis> points;
  for (auto& [k, p] : sorted) points.push_back(std::move(p));

  // Outputs.
  fs::create_directories(a.output);
  std::vector<std::string> files = WriteAnalysisTables(a.output, data, points);
  std::vector<std::string> figures;
  std::string skipped = a.no_figures ? "--no-figures" : DrawFigures(a, python, figures);
  nlohmann::json j = AnalysisJson(data, points);
  j["figures"] = figures;
  if (!skipped.empty()) j["figures_skipped"] = skipped;
  WriteTextAtomically(fs::path(a.output) / "analysis.json",
                      [&](std::ostream& o) { o << j.dump(2) << '\n'; });
  files.insert(files.begin(), "analysis.json");

  if (a.quiet) return;
  for (const std::string& w : data.warnings) std::cerr << "analyze: warning: " << w << "\n";
  for (const PointAnalysis& p : points)
    for (const std::string& w : p.warnings) std::cerr << "analyze: warning: " << w << "\n";
  if (a.json) {
    j["output"] = a.output;
    j["files"] = files;
    PrintJson(j);
    return;
  }
  std::cout << std::setprecision(4);
  for (const PointAnalysis& p : points)
    std::cout << "analyze: " << p.state << " (" << p.solver << ", s2/s1 = " << p.stress_ratio
              << ", " << p.records.size() << " records): alpha_LD " << p.alpha_ld << ", alpha_NYC "
              << p.yield.alpha_nyc << " +- " << p.yield.alpha_uncertainty << ", alpha_PFD "
              << p.flow.alpha_pfd << " (spread " << p.flow.spread << "), C_P " << p.cp.modulus
              << " K_N (residual " << p.cp.relative_residual << ")\n";
  std::cout << "analyze: " << files.size() << " files, " << figures.size() << " figures -> "
            << a.output << "\n";
  if (!skipped.empty()) std::cout << "analyze: figures skipped: " << skipped << "\n";
}

void RegisterAnalyze(CLI::App& app) {
  auto args = std::make_shared<AnalyzeArgs>();
  CLI::App* cmd =
      app.add_subcommand("analyze", "incremental-response analysis of probe tables (DESIGN.md 7)");
  cmd->add_option("inputs", args->inputs,
                  "campaign folders (probes.csv, sliding.csv, campaign.json) or probe tables")
      ->required();
  cmd->add_option("--state", args->states,
                  "state files (HDF5) the probes were run from; id = file stem");
  cmd->add_option("-o,--output", args->output, "output folder")->required();
  cmd->add_option("--dem", args->dem,
                  "a probe table of the explicit engine, analysed as its own points");
  cmd->add_option("--curve", args->curve, "the biaxial curve.csv (figure 1)");
  cmd->add_option("--python", args->python, "Python with matplotlib for the figures")
      ->default_str(GRANPROBE_PLOT_PYTHON);
  cmd->add_option("--plots", args->plots, "folder of the plot scripts")->capture_default_str();
  cmd->add_flag("--pdf", args->pdf, "figures also as PDF");
  cmd->add_flag("--no-figures", args->no_figures, "tables and JSON only");
  cmd->add_option("--min-directions", args->options.min_directions,
                  "in-plane directions needed at every amplitude")
      ->capture_default_str();
  cmd->add_option("--fabric-bins", args->options.fabric_bins,
                  "bins of the fabrics over [0, 180) degrees")
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "machine-readable summary (the analysis.json document)");
  cmd->callback([args] { RunAnalyze(*args); });
}

}  // namespace granprobe::cli
