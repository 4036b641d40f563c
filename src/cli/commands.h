// Subcommands of the `granprobe` CLI, one file each (src/cli/<name>.cpp).
#pragma once
#include <CLI/CLI.hpp>

namespace granprobe::cli {

// void RegisterName(CLI::App& app);  — one declaration per subcommand file
void RegisterInfo(CLI::App& app);
void RegisterImport(CLI::App& app);
void RegisterExport(CLI::App& app);
void RegisterModuli(CLI::App& app);
void RegisterAssemble(CLI::App& app);
void RegisterBiaxial(CLI::App& app);
void RegisterEquilibrate(CLI::App& app);
void RegisterProbe(CLI::App& app);
void RegisterCampaign(CLI::App& app);
void RegisterAnalyze(CLI::App& app);
void RegisterReproduce(CLI::App& app);

}  // namespace granprobe::cli
