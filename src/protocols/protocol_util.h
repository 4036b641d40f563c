// Bookkeeping shared by the protocols: the step at which the current phase began (stored in
// State::extra so that a resumed run knows how much of its step budget is left).
#pragma once
#include <cstdint>

#include "src/model/state.h"

namespace granprobe {

inline constexpr const char* kPhaseStartKey = "protocol.phase_start";

inline void MarkPhaseStart(State& state) {
  state.extra[kPhaseStartKey] = {static_cast<double>(state.step)};
}

// Steps left of `budget` in the current phase (budget if no phase was marked).
inline std::int64_t RemainingBudget(const State& state, std::int64_t budget) {
  const auto it = state.extra.find(kPhaseStartKey);
  if (it == state.extra.end() || it->second.size() != 1) return budget;
  const std::int64_t used = state.step - static_cast<std::int64_t>(it->second[0]);
  return budget - used > 0 ? budget - used : 1;
}

}  // namespace granprobe
