// Text parsing shared by the CLI options and the input files: one number, one split line.
#pragma once
#include <string>
#include <vector>

namespace granprobe {

// A finite number filling `item` (surrounding blanks allowed); throws InputError
// "<where>: cannot parse 'item' as a number" or "... is not finite".
double ParseNumber(const std::string& item, const std::string& where);

// Fields of `line` separated by `sep`, each trimmed of blanks and '\r'.
std::vector<std::string> SplitFields(const std::string& line, char sep);

}  // namespace granprobe
