// `granprobe equilibrate STATE -o OUT [--stress s11,s22,s12] [--fixed-cell] [--tol 1e-4]
//  [--engine dem]`: relax a state to static equilibrium (DESIGN.md §2).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/cli/dem_run.h"
#include "src/io/output_path.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "src/protocols/equilibrate.h"

namespace granprobe::cli {

namespace {

struct EquilibrateArgs {
  std::string input;
  std::string output;
  std::string stress;
  EquilibrateOptions options;
  bool json = false;
  EngineArgs engine;
};

// The output as `probe` will read it: contacts re-evaluated from the stored positions. A state
// relaxed to the tolerance in its engine's unknowns can read back above it, by the forces of
// its positions' rounding (RoundingFloor). Then it is relaxed once more, and kept if it reads
// back lower. That relaxation aims at a tenth of the
// tolerance, but not below twice the residual the engine reached (`reached`, its own rounding
// floor when the tolerance is near it: a polish aiming below that fails slowly) nor below
// the engine's SmallestTolerance, nor above half the tolerance.
struct ReadBack {
  Residuals residuals;
  bool relaxed_again = false;
};

ReadBack RelaxAsRead(State& st, Engine& engine, const EquilibrateOptions& options, double reached, int check_every) {
  ReadBack out{ResidualsOfPositions(st)};
  if (out.residuals.Below(options.tol)) return out;
  EquilibrateOptions again = options;
  again.tol = std::max(0.1 * options.tol, std::min(0.5 * options.tol, 2 * reached));
  // Nor below what the engine resolves (it refuses such a tolerance).
  again.tol = std::max(again.tol, engine.SmallestTolerance(st));
  if (again.tol >= options.tol) return out;
  AdvanceOptions adv;
  adv.check_every = check_every;
  State next = st;
  if (!Equilibrate(next, engine, again, adv).ok()) return out;
  const Residuals r = ResidualsOfPositions(next);
  if (r.Max() < out.residuals.Max()) st = std::move(next), out = {r, true};
  return out;
}

// One warning line: the residual the file reads back at, and whether that is its rounding floor.
void WarnAboveTolerance(const State& st, const Residuals& stored, const std::string& output, double tol) {
  char what[512];
  std::snprintf(what, sizeof what,
                "equilibrate: warning: %s reads back at max|F| %.3g P.d, max|M| %.3g P.d^2, stress error %.3g P "
                "(contacts re-evaluated from its stored positions), above --tol %.3g",
                output.c_str(), stored.max_force, stored.max_moment, stored.max_stress_error, tol);
  char floor[256] = "";
  if (const double f = kRoundingFloorFactor * RoundingFloor(st); stored.Max() < f)
    std::snprintf(floor, sizeof floor,
                  ": within %g K_N.eps.L = %.3g P.d, the rounding floor of its stored positions (probe --polish "
                  "starts from it)",
                  kRoundingFloorFactor, f);
  std::cerr << what << floor << "\n";
}

void RunEquilibrate(EquilibrateArgs& a) {
  if (!a.stress.empty()) a.options.stress = ParseTriple(a.stress, "--stress");
  a.options.Validate();
  std::unique_ptr<Engine> engine = MakeEngine(a.engine, /*allow_quasistatic=*/true);
  const std::string ckpt = a.engine.checkpoint.empty() ? a.output + ".checkpoint.h5" : a.engine.checkpoint;
  CheckOutputFile(a.output, "-o");
  CheckOutputFile(ckpt, "--checkpoint");
  const bool resume = !a.engine.resume.empty();
  State st = ReadState(resume ? a.engine.resume : a.input);
  AdvanceOptions adv;
  adv.check_every = a.engine.dem.check_every;
  adv.observe_every = 100;
  adv.observer = MakeProgressObserver("equilibrate", a.options.tol, a.engine.quiet);
  adv.checkpoint_every = a.engine.checkpoint_every;
  auto written = std::make_shared<bool>(false);
  adv.checkpoint = MakeCheckpointWriter(ckpt, written);
  const std::int64_t step0 = st.step;
  const AdvanceSummary s = Equilibrate(st, *engine, a.options, adv, resume);
  if (!s.ok()) {
    const std::string note = SaveFailureState(st, ckpt, *written);
    throw SolverFailure("equilibrate: " + s.BriefReport() + " (" + note + ")");
  }
  const ReadBack back = RelaxAsRead(st, *engine, a.options, s.residuals.Max(), adv.check_every);
  const Residuals& stored = back.residuals;
  const bool relaxed_again = back.relaxed_again;
  if (!stored.Below(a.options.tol)) WarnAboveTolerance(st, stored, a.output, a.options.tol);
  st.provenance = MakeProvenance(st.provenance.seed);
  WriteState(st, a.output);
  std::filesystem::remove(ckpt);
  const Vec3 sigma = StressVec3(st);
  if (a.json) {
    nlohmann::json j;
    j["output"] = a.output;
    j["steps"] = s.steps;
    j["total_steps"] = st.step - step0;
    j["seconds"] = s.seconds;
    j["max_force_residual"] = s.residuals.max_force;
    j["max_moment_residual"] = s.residuals.max_moment;
    j["max_stress_residual"] = s.residuals.max_stress_error;
    j["stored_max_residual"] = stored.Max();
    j["relaxed_again"] = relaxed_again;
    j["stress"] = {sigma[0], sigma[1], sigma[2]};
    j["status"] = "converged";
    PrintJson(j);
  } else {
    char tail[96];
    std::snprintf(tail, sizeof tail, " (reads back at %.3g%s)", stored.Max(), relaxed_again ? ", relaxed again" : "");
    std::cout << "equilibrated: " << s.BriefReport() << " -> " << a.output << tail << "\n";
  }
}

}  // namespace

void RegisterEquilibrate(CLI::App& app) {
  auto args = std::make_shared<EquilibrateArgs>();
  CLI::App* cmd = app.add_subcommand("equilibrate", "relax a state to static equilibrium (damped DEM)");
  cmd->add_option("state", args->input, "input state file")->required();
  cmd->add_option("-o,--output", args->output, "output state file")->required();
  cmd->add_option("--stress", args->stress, "stress targets s11,s22,sqrt2*s12 (P) on all three components");
  cmd->add_flag("--fixed-cell", args->options.fixed_cell, "hold the cell fixed");
  cmd->add_option("--tol", args->options.tol, "equilibrium tolerance")->capture_default_str();
  cmd->add_option("--max-steps", args->options.max_steps, "step budget")->capture_default_str();
  cmd->add_flag("--json", args->json, "machine-readable summary");
  AddEngineOptions(*cmd, args->engine);
  cmd->callback([args] { RunEquilibrate(*args); });
}

}  // namespace granprobe::cli
