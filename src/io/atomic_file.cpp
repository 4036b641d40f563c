#include "src/io/atomic_file.h"

#include <atomic>
#include <unistd.h>

#include "src/model/error.h"

namespace granprobe {

std::filesystem::path TemporaryPathFor(const std::filesystem::path& target) {
  static std::atomic<int> counter{0};
  std::filesystem::path tmp = target;
  tmp += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  return tmp;
}

void WriteAtomically(const std::filesystem::path& target,
                     const std::function<void(const std::filesystem::path&)>& write) {
  const auto parent = target.parent_path();
  Require(parent.empty() || std::filesystem::is_directory(parent),
          "output directory does not exist: " + parent.string());
  const auto tmp = TemporaryPathFor(target);
  try {
    write(tmp);
    std::filesystem::rename(tmp, target);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

void WriteTextAtomically(const std::filesystem::path& target,
                         const std::function<void(std::ostream&)>& write) {
  WriteAtomically(target, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    Require(static_cast<bool>(out), "cannot open for writing: " + tmp.string());
    out.precision(17);
    write(out);
    out.flush();
    Require(static_cast<bool>(out), "write failed: " + target.string());
  });
}

}  // namespace granprobe
