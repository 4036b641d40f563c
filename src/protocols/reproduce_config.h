// The configuration of `granprobe reproduce` (issue 15, docs/reproduction.md): every parameter
// of the reference study (Froiio & Roux) in one value, with two embedded presets and TOML
// overrides. Each stage of the study hashes the part of the configuration it depends on
// (StageInputs), so a changed parameter redoes exactly the stages downstream of it.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace granprobe {

struct ReproduceConfig {
  std::string preset = "quick";  // the preset the values started from (quick | paper)
  struct Assembly {
    int n = 1400;                       // disks (> 0)
    double kappa = 1e4;                 // κ = K_N/P (> 0), K_T = K_N
    std::uint64_t seed = 1;             // random gas
    std::string method = "minimize";    // dem | minimize (enthalpy minimization, docs/minimize.md)
    double tol = 1e-4;                  // DEM assembly tolerance (P·d); minimize polishes to 1e-9
  } assembly;
  struct Biaxial {
    double mu = 0.3;                                // friction (≥ 0)
    std::vector<double> stops{1.2, 1.4, 1.6, 1.8};  // σ22/σ11 investigation points
    double inertia = 1e-5;                          // inertia number of the loading (> 0)
    double tol = 1e-4;                              // DEM equilibrium at the stops (P·d)
  } biaxial;
  struct Probes {
    std::vector<std::string> sets{"inplane", "outofplane", "shear", "neutral"};
    std::vector<double> amplitudes{1, 2, 3, 4, 6, 8};  // multipliers k of the base
    double base = 2.8284271247461903e-3;             // |δσ⃗| of k = 1 (P)
    double tol = 1e-9;   // equilibrium of every record and of the polished points (P·d)
    int workers = 0;     // worker processes (0: all cores)
  } probes;
  struct Crossval {
    std::vector<double> points{1.4};            // stops cross-validated with the DEM (empty: none)
    std::vector<std::string> sets{"inplane"};   // probe sets of the cross-validation
    std::vector<double> amplitudes{1, 2, 4};    // multipliers k (each engine at its default
                                                // tolerance: 1e-9 quasistatic, 1e-4 DEM)
  } crossval;
  struct Report {
    bool figures = true;   // draw the figures and pictures (needs matplotlib)
    int fabric_bins = 18;  // bins of the fabrics over [0°, 180°)
  } report;
  std::vector<double> kappa_scan;  // extra studies at these κ (same seed), κδε collapse

  void Validate() const;  // InputError naming the key, e.g. "probes.base = -1: must be > 0"
};

// The embedded presets: "quick" (≈1400 disks, 6 amplitudes) and "paper" (5600 disks,
// amplitudes 1–12, docs/reproduction.md). InputError for another name.
ReproduceConfig PresetConfig(const std::string& name);

// Applies the TOML file `path` over `config`: tables [assembly], [biaxial], [probes],
// [crossval], [report] and the top-level keys preset (applied first) and kappa_scan. Unknown
// keys, wrong types and unreadable files are InputError naming the file and the key.
void ApplyConfigFile(ReproduceConfig& config, const std::string& path);

// The effective configuration as a TOML document (what --print-config prints; parsing it
// back gives the same configuration).
std::string ConfigToToml(const ReproduceConfig& config);

// The configuration as JSON (the report's record and the stages' hashed inputs).
nlohmann::json ConfigJson(const ReproduceConfig& config);

// "1e3,1e4" → numbers > 0; InputError naming `what` otherwise.
std::vector<double> ParsePositiveList(const std::string& text, const std::string& what);

}  // namespace granprobe
