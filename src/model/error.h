// Errors at the API boundary. Bad input (a wrong option, a corrupt file, NaN) throws
// InputError naming the field or file; the CLI turns it into one line and exit code 2.
#pragma once
#include <stdexcept>
#include <string>

namespace granprobe {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

// Throws InputError(message) unless `condition` holds.
inline void Require(bool condition, const std::string& message) {
  if (!condition) throw InputError(message);
}

}  // namespace granprobe
