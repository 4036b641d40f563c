// Subcommands of the `granprobe` CLI, one file each (src/cli/<name>.cpp).
#pragma once
#include <CLI/CLI.hpp>

namespace granprobe::cli {

// void RegisterName(CLI::App& app);  — one declaration per subcommand file

}  // namespace granprobe::cli
