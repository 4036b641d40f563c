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
// The same for a literal: no std::string is made unless the check fails (checks run in loops
// over disks, degrees of freedom and contacts, on every sub-step's system).
inline void Require(bool condition, const char* message) {
  if (!condition) throw InputError(message);
}
// The same with a message composed only when `condition` fails (`message()` returns it), for
// checks in loops over disks, contacts or table rows whose message names the element.
template <class Message>
inline void RequireElse(bool condition, Message&& message) {
  if (!condition) throw InputError(message());
}

// A number for a message: 6 significant digits, exponent when small or large (unlike
// std::to_string, which prints 1e-12 as 0.000000).
inline std::string FormatNumber(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

}  // namespace granprobe
