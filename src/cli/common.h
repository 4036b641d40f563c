// Helpers shared by the subcommands: list parsing, provenance, JSON printing, exit codes.
#pragma once
#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "src/model/state.h"

namespace granprobe::cli {

// Exit codes: 0 success, 1 solver failure (did not converge, unstable), 2 bad input.
inline constexpr int kExitSolverFailure = 1;
inline constexpr int kExitBadInput = 2;

// Thrown by a subcommand whose solver did not succeed; the message carries its record.
class SolverFailure : public std::runtime_error {
 public:
  explicit SolverFailure(const std::string& what) : std::runtime_error(what) {}
};

// "a,b,c" → numbers; throws InputError naming `what` on a malformed or non-finite entry.
std::vector<double> ParseList(const std::string& text, const std::string& what);
std::array<double, 3> ParseTriple(const std::string& text, const std::string& what);

// The command line as typed (set by main) and a UTC time stamp, for provenance.
const std::string& CommandLine();
void SetCommandLine(int argc, char** argv);
Provenance MakeProvenance(std::uint64_t seed);

// Prints JSON with 17 significant digits.
void PrintJson(const nlohmann::json& j);

}  // namespace granprobe::cli
