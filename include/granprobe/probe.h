// Stress probes (docs/api.md, docs/probes.md; `granprobe probe`): from an equilibrated state
// σ₀, follow σ₀ + k·base·d̂ for each direction d̂ and amplitude k on either engine, and tabulate
// δσ⃗, δε⃗ and its split δε⃗ᴱ = C⁻¹δσ⃗, δε⃗ᴾ = δε⃗ − δε⃗ᴱ. A direction that fails is recorded with
// its status (never an exception); bad options or an input out of equilibrium throw InputError.
#pragma once
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <granprobe/state.h>

namespace granprobe::api {

struct ProbeDirection {
  std::string label;  // e.g. "a030", "shear+"
  Vec3 unit{};        // |unit| = 1 (normalised by ProbeSet / MakeDirection)
};
// Named sets: inplane (12), outofplane (16), shear (2), neutral (±σ⃗₀/|σ⃗₀|) for `state`.
std::vector<ProbeDirection> ProbeSet(const std::string& name, const State& state);
// A direction from a vector (normalised; InputError when zero or not finite).
ProbeDirection MakeDirection(const Vec3& dsig, const std::string& label = "custom");

struct ProbeOptions {
  std::string solver = "quasistatic";   // quasistatic | dem | ipopt
  double base = 2.8284271247461903e-3;  // base amplitude |δσ⃗| (P), > 0 (2√2·10⁻³)
  std::vector<double> amplitudes{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};  // multipliers (> 0, increasing)
  double tol = 0;                       // equilibrium tolerance; 0: the solver's (1e-9; dem 1e-4)
  bool polish = false;                  // polish an input out of equilibrium instead of refusing it
  double slip_threshold = 1e-3;         // sliding when |slip| > this·|δε⃗|·d, ≥ 0
  std::string state_id = "state";       // the `state` column
  std::string qs_method = "variational";  // quasistatic sub-steps: "variational", the only one
  std::optional<int> dem_ramp_steps;        // dem: steps per base amplitude of the ramp (unset: default)
  std::optional<double> dem_drag;           // dem: relaxation drag / √(K_N/m_d) (unset: default)
  std::optional<long long> dem_max_steps;   // dem: step budget per amplitude (unset: default)
  void Validate() const;                // InputError naming the field
};

// One row of the probe table (DESIGN.md §9; docs/file-formats.md).
struct ProbeRecord {
  std::string state;
  int direction = 0;
  std::string label;
  double alpha = 0;  // in-plane angle of δσ⃗ (degrees; NaN for pure shear)
  double k = 0;
  Vec3 dsig{}, deps{}, deps_e{}, deps_p{};
  std::string solver, status;  // status: converged | no_convergence | unstable | failure | not_reached …
  int iterations = 0;
  double residual = 0;
  int n_sliding = 0, n_opened = 0, n_created = 0, n_rattlers_removed = 0;
  double seconds = 0;
};

struct SlidingRecord {  // one contact that slid, per (direction, k)
  std::string state;
  int direction = 0;
  double k = 0;
  int i = 0, j = 0;
  double normal_angle = 0;  // degrees in [0, 180)
  double slip = 0;          // along t (d)
  double fn = 0;            // P·d
};

struct ProbeSummary {
  std::string status = "failure";  // converged | failures (some direction failed; see the records)
  std::vector<ProbeRecord> records;    // direction-major, amplitudes in order
  std::vector<SlidingRecord> sliding;
  std::vector<std::string> warnings;
  Vec3 stress0{};   // σ⃗₀ (P)
  Mat3 moduli{};    // C used for δε⃗ᴱ (P), row-major
  double input_residual = 0;
  int n_directions = 0, n_failed = 0;
  double seconds = 0;
  bool ok() const { return n_failed == 0; }
  std::string BriefReport() const;
};

// Called after each direction with its index and records.
using ProbeProgressCallback = std::function<void(int direction, const std::vector<ProbeRecord>& records)>;

ProbeSummary RunProbes(const State& state, const std::vector<ProbeDirection>& directions,
                       const ProbeOptions& options = {}, const ProbeProgressCallback& progress = {});

// The probe table as CSV (the CLI's format), atomically.
void WriteProbeTable(const std::string& path, const std::vector<ProbeRecord>& records);
std::vector<ProbeRecord> ReadProbeTable(const std::string& path);

}  // namespace granprobe::api
