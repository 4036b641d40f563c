// Atomic output: write to a temporary file beside the target, then rename over it, so that a
// crash or an error never leaves a half-written file and never clobbers the previous one.
#pragma once
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

namespace granprobe {

// Temporary path next to `target` (same directory, so rename is atomic).
std::filesystem::path TemporaryPathFor(const std::filesystem::path& target);

// Calls write(tmp_path) and renames tmp_path to target; on any exception the temporary is
// removed and the exception rethrown (target untouched).
void WriteAtomically(const std::filesystem::path& target,
                     const std::function<void(const std::filesystem::path&)>& write);

// Text convenience: the callback fills the stream.
void WriteTextAtomically(const std::filesystem::path& target,
                         const std::function<void(std::ostream&)>& write);

}  // namespace granprobe
