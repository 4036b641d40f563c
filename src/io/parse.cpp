#include "src/io/parse.h"

#include <cctype>
#include <cmath>
#include <sstream>

#include "src/model/error.h"

namespace granprobe {

double ParseNumber(const std::string& item, const std::string& where) {
  size_t pos = 0;
  double x = 0;
  try {
    x = std::stod(item, &pos);
  } catch (...) {
    throw InputError(where + ": cannot parse '" + item + "' as a number");
  }
  while (pos < item.size() && std::isspace(static_cast<unsigned char>(item[pos]))) ++pos;
  Require(pos == item.size(), where + ": cannot parse '" + item + "' as a number");
  Require(std::isfinite(x), where + ": '" + item + "' is not finite");
  return x;
}

std::vector<std::string> SplitFields(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, sep)) {
    const auto b = item.find_first_not_of(" \t\r");
    const auto e = item.find_last_not_of(" \t\r");
    out.push_back(b == std::string::npos ? "" : item.substr(b, e - b + 1));
  }
  return out;
}

}  // namespace granprobe
