// Shared by the DEM-driven subcommands (assemble, biaxial, equilibrate): engine options on the
// command line, progress reporting, checkpoint files.
#pragma once
#include <cstdint>
#include <filesystem>
#include <vector>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "solvers/dem/dem_options.h"
#include "src/protocols/engine.h"

namespace granprobe::cli {

struct EngineArgs {
  std::string engine = "dem";
  std::string qs_method = "variational";  // --engine quasistatic: the sub-step formulation
  DemSolverOptions dem;
  std::int64_t checkpoint_every = 1'000'000;  // steps (0 = never)
  std::string checkpoint;                      // path ("" = default next to the output)
  std::string resume;                          // checkpoint to continue from
  bool quiet = false;
};

// Adds --engine, --drag, --cell-damping, --cell-mass, --dt-fraction, --skin, --checkpoint,
// --checkpoint-every, --resume, --quiet.
void AddEngineOptions(CLI::App& cmd, EngineArgs& args);

// Validates the options and builds the engine (InputError on an unknown engine).
// The engine named by --engine: dem, or quasistatic where the command allows it.
std::unique_ptr<Engine> MakeEngine(const EngineArgs& args, bool allow_quasistatic = false);

// Observer printing progress: the fraction is (σ22/σ11 − 1)/(final_ratio − 1) when
// final_ratio > 1 (biaxial), else the log-progress of the residual towards tol.
std::function<void(const Observation&)> MakeProgressObserver(const std::string& label, double tol,
                                                             bool quiet, double final_ratio = 0);

// Atomic checkpoint writer to `path`; *written is set once it has written.
std::function<void(const State&)> MakeCheckpointWriter(const std::string& path, std::shared_ptr<bool> written);

// After a failed run: keeps the last periodic checkpoint (the bit-exact resume point) or, if
// none was written, saves the final state there. Returns a note for the failure message.
std::string SaveFailureState(const State& state, const std::string& path, bool checkpoint_written);

// The biaxial test's outputs (biaxial and reproduce): the stop file name "q1.20.h5" and the
// curve table (BiaxialCurveColumns, written atomically).
std::string BiaxialStopName(double ratio);
void WriteBiaxialCurve(const std::filesystem::path& path, const std::vector<std::vector<double>>& rows);

}  // namespace granprobe::cli
