// Errors at the API boundary. Bad input (a wrong option, a corrupt file, NaN) throws
// InputError naming the field or file; the CLI turns it into one line and exit code 2.
#pragma once
#include <cstdio>
#include <stdexcept>
#include <string>

#include "include/granprobe/error.h"  // InputError (public: the library's users catch it)

namespace granprobe {

// Throws InputError(message) unless `condition` holds.
inline void Require(bool condition, const std::string& message) {
  if (!condition) throw InputError(message);
}

// A number for a message: 6 significant digits, exponent when small or large (unlike
// std::to_string, which prints 1e-12 as 0.000000).
inline std::string FormatNumber(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

}  // namespace granprobe
