// HDF5 state files (schema in docs/file-formats.md): everything needed to continue a run
// bit-for-bit. Writing is atomic; reading validates the schema version, every array's shape
// and finiteness, and throws InputError naming the file and the problem.
#pragma once
#include <string>

#include "src/model/state.h"

namespace granprobe {

inline constexpr int kStateSchemaVersion = 1;

void WriteState(const State& state, const std::string& path);
State ReadState(const std::string& path);

}  // namespace granprobe
