#include "src/cli/common.h"

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "src/io/parse.h"
#include "src/model/error.h"

namespace granprobe::cli {

namespace {
std::string& CommandLineStorage() {
  static std::string line;
  return line;
}
}  // namespace

std::vector<double> ParseList(const std::string& text, const std::string& what) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(ParseNumber(item, what));
  Require(!out.empty(), what + ": empty list");
  return out;
}

std::array<double, 3> ParseTriple(const std::string& text, const std::string& what) {
  const auto v = ParseList(text, what);
  Require(v.size() == 3, what + ": expected three comma-separated numbers, got '" + text + "'");
  return {v[0], v[1], v[2]};
}

const std::string& CommandLine() { return CommandLineStorage(); }

void SetCommandLine(int argc, char** argv) {
  std::string line = "granprobe";
  for (int i = 1; i < argc; ++i) line += std::string(" ") + argv[i];
  CommandLineStorage() = line;
}

Provenance MakeProvenance(std::uint64_t seed) { return NewProvenance(CommandLine(), seed); }

void PrintJson(const nlohmann::json& j) { std::cout << j.dump(2) << std::endl; }

}  // namespace granprobe::cli
