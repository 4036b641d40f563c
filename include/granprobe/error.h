// Errors at the API boundary (docs/api.md). Bad input — a wrong option, a corrupt file, a NaN,
// an array of the wrong shape — throws InputError naming the field or the file; the CLI turns
// it into one line and exit code 2, the Python module into ValueError. A solver that does not
// converge is not an error: it is the status of the returned Summary.
#pragma once
#include <stdexcept>
#include <string>

namespace granprobe {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace granprobe
