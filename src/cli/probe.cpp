// `granprobe probe STATE --set inplane|outofplane|shear|neutral|custom [--directions FILE]
//  [--amplitudes 1:12] [--base 2.828e-3] [--solver quasistatic|dem|ipopt] [--tol T] [--polish]
//  -o probes.csv` (DESIGN.md §4, §9; docs/probes.md). Writes the probe table and its companion
// probes.sliding.csv. Exit 0: every direction converged; 1: the table is written but some
// direction failed (its status is in the table); 2: bad input, nothing written.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/io/probe_table.h"
#include "src/io/output_path.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/protocols/probe.h"

namespace granprobe::cli {

namespace {

struct ProbeArgs {
  std::string state;
  std::string set;
  std::string directions;
  std::string amplitudes = "1:12";
  std::string solver = "quasistatic";
  std::string qs_method = "variational";
  std::string output;
  std::string sliding;
  ProbeOptions options;
  bool json = false;
  bool quiet = false;
};

// probes.csv → probes.sliding.csv (or FILE.sliding.csv).
std::string SlidingPath(const std::string& output) {
  const std::string ext = ".csv";
  if (output.size() > ext.size() && output.compare(output.size() - ext.size(), ext.size(), ext) == 0)
    return output.substr(0, output.size() - ext.size()) + ".sliding.csv";
  return output + ".sliding.csv";
}

nlohmann::json ToJson(const Vec3& v) { return {v[0], v[1], v[2]}; }

void RunProbeCommand(ProbeArgs& a) {
  // Everything that can be bad input is checked before anything is computed or written.
  Require(!a.output.empty(), "-o: an output file is required");
  a.options.solver = ParseProbeSolver(a.solver);
  CheckSubstepMethod(a.qs_method);
  a.options.amplitudes = ParseAmplitudes(a.amplitudes);
  a.options.state_id = std::filesystem::path(a.state).stem().string();
  a.options.Validate();
  const std::string sliding = a.sliding.empty() ? SlidingPath(a.output) : a.sliding;
  CheckOutputFile(a.output, "-o");
  CheckOutputFile(sliding, "--sliding");
  const State state = ReadState(a.state);
  const std::vector<ProbeDirection> dirs = MakeProbeSet(a.set, StressVec3(state), a.directions);

  ProbeProgress progress;
  if (!a.quiet)
    progress = [&](int d, const std::vector<ProbeRecord>& rows) {
      int ok = 0;
      double seconds = 0;
      for (const auto& r : rows) {
        ok += r.status == "converged";
        seconds += r.seconds;
      }
      std::cerr << "probe: direction " << d + 1 << "/" << dirs.size() << " (" << rows.front().label << "): " << ok
                << "/" << rows.size() << " amplitudes converged, " << seconds << " s\n";
    };
  const ProbeRunSummary s = RunProbes(state, dirs, a.options, progress);
  for (const auto& w : s.warnings) std::cerr << "probe: warning: " << w << "\n";
  WriteProbeTable(a.output, s.records);
  WriteSlidingTable(sliding, s.sliding);

  if (a.json) {
    nlohmann::json j;
    j["output"] = a.output;
    j["sliding"] = sliding;
    j["state"] = a.options.state_id;
    j["solver"] = ToString(a.options.solver);
    j["qs_method"] = a.qs_method;
    j["tol"] = a.options.Tolerance();
    j["n_directions"] = s.n_directions;
    j["n_records"] = s.records.size();
    j["n_failed"] = s.n_failed;
    j["input_residual"] = s.input_residual;
    j["stress0"] = ToJson(s.stress0);
    j["C"] = {ToJson(s.moduli.row(0)), ToJson(s.moduli.row(1)), ToJson(s.moduli.row(2))};
    j["warnings"] = s.warnings;
    j["seconds"] = s.seconds;
    PrintJson(j);
  } else {
    std::cout << "probe: " << s.BriefReport() << " -> " << a.output << ", " << sliding << "\n";
  }
  if (!s.ok())
    throw SolverFailure(std::to_string(s.n_failed) + " of " + std::to_string(s.n_directions) +
                        " directions failed (table written; see its status column)");
}

}  // namespace

void RegisterProbe(CLI::App& app) {
  auto args = std::make_shared<ProbeArgs>();
  CLI::App* cmd = app.add_subcommand("probe", "stress probes from an equilibrated state (DESIGN.md 4)");
  cmd->add_option("state", args->state, "equilibrated state file (HDF5)")->required();
  cmd->add_option("--set", args->set, "inplane | outofplane | shear | neutral | custom")->required();
  cmd->add_option("--directions", args->directions, "CSV of directions dsig1,dsig2,dsig3[,label] (--set custom)");
  cmd->add_option("--amplitudes", args->amplitudes, "multipliers of the base: a:b[:step] or k1,k2,...")
      ->capture_default_str();
  cmd->add_option("--base", args->options.base, "base amplitude |dsig| (P)")->capture_default_str();
  cmd->add_option("--solver", args->solver, "quasistatic | dem | ipopt")->capture_default_str();
  cmd->add_option("--tol", args->options.tol,
                  "equilibrium tolerance of every record (0: 1e-9 quasistatic/ipopt, 1e-4 dem)")
      ->capture_default_str();
  cmd->add_flag("--polish", args->options.polish,
                "polish an input that is not in equilibrium to --tol (with a warning) instead of refusing it");
  cmd->add_option("--polish-substeps", args->options.polish_substeps,
                  "quasistatic, ipopt: sub-step budget of the direct quasistatic polish; 0 = a DEM relaxation first")
      ->capture_default_str();
  cmd->add_option("-o,--output", args->output, "probe table (CSV)")->required();
  cmd->add_option("--sliding", args->sliding, "per-contact sliding table (default: OUTPUT stem + .sliding.csv)");
  cmd->add_option("--slip-threshold", args->options.slip_threshold,
                  "a contact slides when |slip| > this * |deps| * d")
      ->capture_default_str();
  // Explicit engine (--solver dem): ramp and relaxation (docs/probes.md).
  cmd->add_option("--ramp-steps", args->options.dem.ramp_steps,
                  "dem: steps over which the target moves by one base amplitude (0: jump)")
      ->capture_default_str();
  cmd->add_option("--drag", args->options.dem.dem.drag, "dem: drag rate, units of sqrt(K_N/m_d)")
      ->capture_default_str();
  cmd->add_option("--max-steps", args->options.dem.max_steps, "dem: step budget per amplitude")
      ->capture_default_str();
  // Quasistatic engine.
  cmd->add_option("--qs-method", args->qs_method,
                  "quasistatic: sub-step formulation: variational, the only one since the semismooth sub-step was removed (docs/quasistatic.md)")
      ->capture_default_str();
  cmd->add_option("--qs-contact-skin", args->options.quasistatic.contact_skin,
                  "quasistatic, variational: pairs within this gap (d) join each sub-step as open contacts")
      ->capture_default_str();
  cmd->add_option("--qs-verbosity", args->options.quasistatic.verbosity,
                  "quasistatic: solver trace on stderr (0 none, 1 sub-steps, 2 iterations, 3 details)")
      ->capture_default_str();
  cmd->add_option("--max-iterations", args->options.quasistatic.max_iterations,
                  "quasistatic: Newton iterations per sub-step")
      ->capture_default_str();
  cmd->add_option("--substeps", args->options.quasistatic.initial_substeps,
                  "quasistatic: sub-steps a path segment starts with")
      ->capture_default_str();
  cmd->add_option("--qs-restart-substeps", args->options.quasistatic.restart_substeps,
                  "quasistatic: a segment that fails at the smallest sub-step is tried once more from its start "
                  "with sub-steps of 1/N of it (0: off)")
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "machine-readable summary");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  cmd->callback([args] { RunProbeCommand(*args); });
}

}  // namespace granprobe::cli
