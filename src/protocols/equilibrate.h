// Equilibrate: relax a state to static equilibrium (DESIGN.md §2) under a stress or fixed-cell
// control, with the engine's relaxation settings (tuned drag, docs/dem.md).
#pragma once
#include <array>
#include <cstdint>
#include <optional>

#include "src/protocols/engine.h"

namespace granprobe {

struct EquilibrateOptions {
  // Stress targets (σ11, σ22, √2σ12) in P for all three components; unset: keep the state's
  // stress-controlled components and hold the strain-controlled ones fixed (rate 0).
  std::optional<std::array<double, 3>> stress;
  bool fixed_cell = false;          // hold the whole cell fixed (overrides `stress`)
  double tol = 1e-4;                // equilibrium criterion (P·d, P·d², P), > 0
  std::int64_t max_steps = 2'000'000;  // step budget (> 0)
  void Validate() const;
};

// The control used by Equilibrate for `state`.
Control EquilibrateControl(const State& state, const EquilibrateOptions& options);

// Sets the control (unless the state is a checkpoint of this protocol) and advances to
// equilibrium; `state` holds the result. Non-convergence is reported in the status.
AdvanceSummary Equilibrate(State& state, Engine& engine, const EquilibrateOptions& options,
                           AdvanceOptions advance = {}, bool resume = false);

}  // namespace granprobe
