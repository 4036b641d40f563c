// The probe driver (DESIGN.md §4, docs/probes.md): for each direction d̂ of a probe set, follow
// the proportional stress path σ₀ + t·base·d̂ over the requested amplitudes with the chosen
// solver, and fill the probe table (one ProbeRecord per direction × amplitude: δσ⃗, δε⃗,
// δε⃗ᴱ = C⁻¹δσ⃗ with C the elastic moduli of σ₀, δε⃗ᴾ = δε⃗ − δε⃗ᴱ) and the per-contact sliding
// increments.
//
// Solvers: quasistatic (QuasistaticSolver::FollowStressPath, one solver per state reused over
// the directions), dem (FollowStressPathDem: ramp + tuned relaxation at every amplitude), ipopt
// (SolveStepIpopt, each amplitude as one step from σ₀; small systems only).
//
// A direction that fails (no convergence, unstable tangent, load limit, …) is recorded with its
// status: the record of the amplitude that failed carries that status, later amplitudes of the
// direction "not_reached"; their strains are NaN. Never an exception, never a number.
#pragma once
#include <functional>
#include <numbers>
#include <string>
#include <vector>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/io/probe_table.h"
#include "src/protocols/dem_probe.h"
#include "src/protocols/probe_set.h"

namespace granprobe {

enum class ProbeSolver { kQuasistatic, kDem, kIpopt };
const char* ToString(ProbeSolver solver);
// "quasistatic" | "dem" | "ipopt"; InputError naming the text otherwise.
ProbeSolver ParseProbeSolver(const std::string& name);

struct ProbeOptions {
  ProbeSolver solver = ProbeSolver::kQuasistatic;
  double base = 2.0 * std::numbers::sqrt2 * 1e-3;      // base amplitude |δσ⃗| (P), > 0
  std::vector<double> amplitudes{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};  // multipliers k (> 0, increasing)
  // Equilibrium tolerance of every record (P·d, P·d², P); 0: the solver's default
  // (quasistatic / ipopt 1e-9, dem 1e-4). ≥ 0.
  double tol = 0;
  // The input state must be in equilibrium to the probe tolerance. If it is not: polish it
  // first (polish = true; a warning) or refuse (InputError naming the residual). The polish
  // is a DEM relaxation for dem; for quasistatic/ipopt, the quasistatic Polish to tol within
  // polish_substeps sub-steps, and if that fails a DEM relaxation to max(tol, 10⁻⁸), then the
  // quasistatic Polish to tol.
  bool polish = false;
  // Whether the caller offers the polish (probe's --polish): the refusal's advice names it,
  // or, for a caller without it (campaign), says what to run or change instead.
  bool polish_offered = true;
  // Sub-step budget of the direct quasistatic polish (quasistatic/ipopt); 0: the DEM
  // relaxation first. ≥ 0.
  int polish_substeps = 64;
  QuasistaticOptions quasistatic;  // tol, input_policy overridden
  DemProbeOptions dem;             // tol overridden
  // A contact counts as sliding (n_sliding, sliding table) when |slip| exceeds this fraction
  // of |δε⃗|·d, the scale of the affine relative displacement (the same rule for every solver:
  // the explicit engine's kinematic slips have a noise floor). ≥ 0.
  double slip_threshold = 1e-3;
  std::string state_id = "state";  // the `state` column
  double Tolerance() const;        // the effective tolerance
  void Validate() const;           // InputError naming the field
};

struct ProbeRunSummary {
  std::vector<ProbeRecord> records;   // direction-major, amplitudes in order
  std::vector<SlidingRecord> sliding;  // per (direction, k, contact that slid), cumulated from σ₀
  std::vector<std::string> warnings;  // e.g. the input was polished, the moduli failed
  Vec3 stress0 = Vec3::Zero();        // σ⃗₀ (P) of the (polished) input
  Mat3 moduli = Mat3::Zero();         // C used for δε⃗ᴱ, units of P (δσ⃗ = C·δε⃗)
  double input_residual = 0;          // max residual of the input state (before polishing)
  int n_directions = 0;
  int n_failed = 0;                   // directions with at least one failed amplitude
  double seconds = 0;                 // wall time of the whole run (moduli and polish included)
  bool ok() const { return n_failed == 0; }
  std::string BriefReport() const;
};

// The starting point shared by every direction of a state: σ₀ checked (or polished), its
// stress, and the moduli C that split δε⃗ into δε⃗ᴱ + δε⃗ᴾ.
struct ProbeStart {
  State s0;                           // the input (polished if asked), stress-controlled at σ⃗₀
  Vec3 stress0 = Vec3::Zero();        // σ⃗₀ (P)
  Mat3 moduli = Mat3::Zero();         // C, units of P (δσ⃗ = C·δε⃗); NaN if the moduli failed
  bool moduli_ok = false;
  double input_residual = 0;          // max residual of the input state (before polishing)
  std::vector<std::string> warnings;  // the polish, the moduli
};

// Checks `state` (backbone, equilibrium to options.Tolerance(); polishes it if
// options.polish) and computes its moduli (unless compute_moduli = false: then call
// ComputeProbeModuli before RunProbeDirection). Throws InputError as RunProbes.
ProbeStart PrepareProbeStart(const State& state, const ProbeOptions& options, bool compute_moduli = true);
void ComputeProbeModuli(ProbeStart& start);

// The quasistatic options of a probe run (tolerance, states kept, input refused if off).
QuasistaticOptions ProbeQuasistaticOptions(const ProbeOptions& options);

struct ProbeDirectionResult {
  std::vector<ProbeRecord> records;    // one per amplitude, in order
  std::vector<SlidingRecord> sliding;  // per (k, contact that slid)
  std::vector<std::string> warnings;
  bool failed = false;                 // some amplitude did not converge
  std::string failure;                 // its status and message
};

// One direction (its `direction` column = index) from `start` with options.solver. `solver`:
// a quasistatic solver built on start.s0 to reuse (its symbolic analyses carry over from
// earlier directions), or null for a fresh one (the result then depends on nothing but the
// arguments, as a campaign needs). Shares no state between calls, but CHOLMOD calls BLAS, and
// the serial OpenBLAS is not thread-safe: run concurrent calls in separate processes
// (campaign_workers.h).
ProbeDirectionResult RunProbeDirection(const ProbeStart& start, const ProbeDirection& direction, int index,
                                       const ProbeOptions& options, QuasistaticSolver* solver = nullptr);

// Called after each direction (index, its records) — progress reports.
using ProbeProgress = std::function<void(int direction, const std::vector<ProbeRecord>& records)>;

// Runs every direction of `directions` from `state`. Throws InputError for bad options,
// directions (zero / non-finite) or an input state that is not in equilibrium (polish = false).
ProbeRunSummary RunProbes(const State& state, const std::vector<ProbeDirection>& directions,
                          const ProbeOptions& options, const ProbeProgress& progress = {});

}  // namespace granprobe
