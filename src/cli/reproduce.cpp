// `granprobe reproduce [--preset quick|paper] [--config FILE.toml] [--print-config] [-o report/]
//  [--kappa-scan 1e3,1e4,1e5]` (issue 15, docs/reproduction.md): the reference study end to end
// (assembly, biaxial test with its stops, equilibration, moduli, every probe set at every point,
// a DEM cross-validation subset, the analysis, figures and pictures) and its report,
// report/index.html and index.md. Stages are reused when their hashed inputs did not change.
// Exit 0: the report is written (probe directions that did not converge are reported in it);
// 1: a stage's solver failed (finished stages stay); 2: bad input, nothing written.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/cli/reproduce.h"
#include "src/io/atomic_file.h"
#include "src/io/output_path.h"
#include "src/model/error.h"

namespace granprobe::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct ReproduceArgs {
  std::string preset = "quick";
  std::string config;
  std::string output = "report";
  std::string kappa_scan;
  std::string python;
  bool print_config = false;
  bool quiet = false;
};

constexpr const char* kMarker = "reproduce.json";

// An existing output folder must be empty or a report of this command (never clobber others' files).
void CheckReportFolder(const std::string& out) {
  CheckOutputDirectory(out, "-o");
  if (!fs::exists(out)) return;
  if (fs::is_empty(out)) return;
  Require(fs::exists(fs::path(out) / kMarker),
          "-o " + out + ": folder holds files that are not a granprobe reproduce report (no " + kMarker +
              "); use an empty or new folder");
}

std::string KappaName(double kappa) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "kappa-%.0e", kappa);
  return buf;
}

void RunReproduce(ReproduceArgs& a) {
  ReproduceConfig config = PresetConfig(a.preset);
  if (!a.config.empty()) ApplyConfigFile(config, a.config);
  if (!a.kappa_scan.empty()) config.kappa_scan = ParsePositiveList(a.kappa_scan, "--kappa-scan");
  config.Validate();
  if (a.print_config) {
    std::cout << ConfigToToml(config);
    return;
  }
  const std::string python = a.python.empty() ? GRANPROBE_PLOT_PYTHON : a.python;
  if (!a.python.empty())
    Require(access(a.python.c_str(), X_OK) == 0, "--python " + a.python + ": not an executable");
  CheckReportFolder(a.output);
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = ProcessCpuSeconds();
  const fs::path out = fs::absolute(a.output);
  fs::create_directories(out);
  json marker{{"command", CommandLine()}, {"version", GRANPROBE_VERSION}, {"config", ConfigJson(config)},
              {"status", "running"}};
  WriteTextAtomically(out / kMarker, [&](std::ostream& f) { f << marker.dump(2) << "\n"; });
  WriteTextAtomically(out / "config.toml", [&](std::ostream& f) { f << ConfigToToml(config); });

  StudyOptions so;
  so.quiet = a.quiet;
  so.python = python;
  const StudyResult main = RunStudy(config, out / "stages", so);
  std::vector<StudyResult> scan;
  for (double kappa : config.kappa_scan) {
    if (std::abs(kappa / config.assembly.kappa - 1) < 1e-12) {
      scan.push_back(main);
      continue;
    }
    ReproduceConfig k = config;
    k.assembly.kappa = kappa;
    // The residual floor of a state read back from its file grows with K_N (forces K_N·δ with
    // δ at the roundoff of the positions): 1.3e-9 P·d at κ = 10⁵. Above the configured κ the
    // probe tolerance is scaled by κ/κ_config so that it stays the same distance above it.
    if (kappa > config.assembly.kappa) k.probes.tol = config.probes.tol * kappa / config.assembly.kappa;
    k.kappa_scan.clear();
    k.crossval.points.clear();
    k.report.figures = false;
    StudyOptions ko = so;
    ko.pictures = false;
    if (!a.quiet) std::cerr << "reproduce: kappa scan: study at kappa = " << kappa << std::endl;
    scan.push_back(RunStudy(k, out / "stages" / KappaName(kappa), ko));
  }
  const std::vector<std::string> files = WriteReproductionReport(out, config, main, scan, python, a.quiet);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  json stages = json::array();
  for (const StudyResult* s : [&] {
         std::vector<const StudyResult*> v{&main};
         for (const StudyResult& x : scan)
           if (x.root != main.root) v.push_back(&x);
         return v;
       }())
    for (const StageRecord& r : s->records) {
      json j{{"stage", r.name}, {"study", fs::relative(s->root, out).generic_string()}, {"hash", r.hash},
             {"reused", r.reused}, {"wall_seconds", r.wall_seconds}, {"cpu_seconds", r.cpu_seconds}};
      stages.push_back(j);
    }
  marker["status"] = "done";
  marker["stages"] = stages;
  marker["files"] = files;
  marker["run"] = {{"wall_seconds", wall}, {"cpu_seconds", ProcessCpuSeconds() - cpu0}};
  WriteTextAtomically(out / kMarker, [&](std::ostream& f) { f << marker.dump(2) << "\n"; });
  int ran = 0, reused = 0;
  for (const json& s : stages) (s["reused"].get<bool>() ? reused : ran)++;
  std::cout << "reproduce: " << ran << " stages run, " << reused << " reused, " << wall << " s wall -> "
            << (fs::path(a.output) / "index.html").string() << "\n";
}

}  // namespace

void RegisterReproduce(CLI::App& app) {
  auto args = std::make_shared<ReproduceArgs>();
  CLI::App* cmd = app.add_subcommand("reproduce", "the reference study (Froiio & Roux) end to end, with its report");
  cmd->add_option("--preset", args->preset, "quick (~1400 disks) | paper (5600 disks, amplitudes 1-12)")
      ->capture_default_str();
  cmd->add_option("--config", args->config, "TOML file overriding any parameter (see --print-config)");
  cmd->add_flag("--print-config", args->print_config, "print the effective configuration (TOML) and exit");
  cmd->add_option("-o,--output", args->output, "report folder (stages kept there; a re-run reuses them)")
      ->capture_default_str();
  cmd->add_option("--kappa-scan", args->kappa_scan, "repeat the study at these kappa (e.g. 1e3,1e4,1e5)");
  cmd->add_option("--python", args->python, "Python with matplotlib for the figures")
      ->default_str(GRANPROBE_PLOT_PYTHON);
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  cmd->callback([args] { RunReproduce(*args); });
}

}  // namespace granprobe::cli
