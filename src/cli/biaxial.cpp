// `granprobe biaxial iso.h5 -o states/ [--mu 0.3] [--stops 1.2,1.4,1.6,1.8] [--inertia 1e-5]
//  [--tol 1e-4] [--engine dem]` (DESIGN.md §2): writes states/q1.20.h5 … and states/curve.csv.
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/cli/dem_run.h"
#include "src/io/atomic_file.h"
#include "src/io/output_path.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/protocols/biaxial.h"

namespace granprobe::cli {

namespace {

struct BiaxialArgs {
  std::string input;
  std::string output;
  std::string stops = "1.2,1.4,1.6,1.8";
  BiaxialOptions options;
  bool json = false;
  EngineArgs engine;
};

void RunBiaxialCommand(BiaxialArgs& a) {
  a.options.stops = ParseList(a.stops, "--stops");
  a.options.Validate();
  std::unique_ptr<Engine> engine = MakeEngine(a.engine, /*allow_quasistatic=*/true);
  CheckOutputDirectory(a.output, "-o");
  if (!a.engine.checkpoint.empty()) CheckOutputFile(a.engine.checkpoint, "--checkpoint");
  const bool resume = !a.engine.resume.empty();
  State st = ReadState(resume ? a.engine.resume : a.input);
  const std::filesystem::path dir(a.output);
  std::filesystem::create_directories(dir);
  const std::string ckpt = a.engine.checkpoint.empty() ? (dir / "checkpoint.h5").string() : a.engine.checkpoint;
  AdvanceOptions adv;
  adv.check_every = a.engine.dem.check_every;
  adv.observe_every = 100;
  adv.observer = MakeProgressObserver("biaxial", a.options.tol, a.engine.quiet, a.options.stops.back());
  adv.checkpoint_every = a.engine.checkpoint_every;
  auto ckpt_written = std::make_shared<bool>(false);
  adv.checkpoint = MakeCheckpointWriter(ckpt, ckpt_written);
  BiaxialCallbacks cb;
  std::vector<std::string> written;
  cb.on_stop = [&](const State& s, int, double ratio) {
    State out = s;
    out.provenance = MakeProvenance(s.provenance.seed);
    const auto path = dir / BiaxialStopName(ratio);
    WriteState(out, path.string());
    written.push_back(path.string());
    if (!a.engine.quiet) std::cerr << "biaxial: stop " << ratio << " equilibrated -> " << path.string() << "\n";
  };
  cb.on_curve = [&](const std::vector<std::vector<double>>& rows) { WriteBiaxialCurve(dir / "curve.csv", rows); };
  const BiaxialSummary s = RunBiaxial(st, *engine, a.options, cb, adv);
  if (!s.ok()) {
    WriteBiaxialCurve(dir / "curve.csv", s.curve);
    const std::string note = SaveFailureState(st, ckpt, *ckpt_written);
    throw SolverFailure("biaxial: " + s.BriefReport() + " (" + note + ")");
  }
  WriteBiaxialCurve(dir / "curve.csv", s.curve);
  std::filesystem::remove(ckpt);
  if (a.json) {
    nlohmann::json j;
    j["output"] = a.output;
    j["seconds"] = s.seconds;
    j["states"] = written;
    nlohmann::json stops = nlohmann::json::array();
    for (const auto& r : s.stops)
      stops.push_back({{"stress_ratio", r.ratio},
                       {"loading_steps", r.loading_steps},
                       {"relaxation_steps", r.relaxation_steps},
                       {"max_force_residual", r.relaxation.residuals.max_force},
                       {"max_stress_residual", r.relaxation.residuals.max_stress_error}});
    j["stops"] = stops;
    PrintJson(j);
  } else {
    std::cout << "biaxial: " << s.BriefReport() << "\n";
    for (const auto& r : s.stops)
      std::cout << "  stop " << r.ratio << ": " << r.loading_steps << " loading steps, " << r.relaxation_steps
                << " relaxation steps, max|F| " << r.relaxation.residuals.max_force << "\n";
    std::cout << "  curve: " << (dir / "curve.csv").string() << "\n";
  }
}

}  // namespace

void RegisterBiaxial(CLI::App& app) {
  auto args = std::make_shared<BiaxialArgs>();
  CLI::App* cmd = app.add_subcommand("biaxial", "biaxial compression with equilibrated stops (DESIGN.md 2)");
  cmd->add_option("state", args->input, "assembled state file")->required();
  cmd->add_option("-o,--output", args->output, "output directory")->required();
  cmd->add_option("--mu", args->options.mu, "friction coefficient")->capture_default_str();
  cmd->add_option("--stops", args->stops, "stress ratios sigma22/sigma11 to stop at")->capture_default_str();
  cmd->add_option("--inertia", args->options.inertia, "inertia number of the loading")->capture_default_str();
  cmd->add_option("--tol", args->options.tol, "equilibrium tolerance at the stops")->capture_default_str();
  cmd->add_option("--max-loading-steps", args->options.max_loading_steps, "step budget per loading segment")
      ->capture_default_str();
  cmd->add_option("--max-stop-steps", args->options.max_stop_steps, "step budget per stop")->capture_default_str();
  cmd->add_flag("--json", args->json, "machine-readable summary");
  AddEngineOptions(*cmd, args->engine);
  cmd->callback([args] { RunBiaxialCommand(*args); });
}

}  // namespace granprobe::cli
