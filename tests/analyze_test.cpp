// `granprobe analyze` end to end (docs/analysis.md): a real small campaign — the 300-disk,
// κ = 10³ fixture states (tests/probe_fixture.h) probed by the CLI — analysed from a campaign
// folder and from a plain probe table with --state; the JSON has every DESIGN §9 key, the
// figures are valid PNGs, the output is deterministic; bad input exits 2 with one message and
// nothing written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "src/io/state_file.h"
#include "tests/probe_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace fs = std::filesystem;
using testing::RunCli;
using testing::Slurp;

// Lines of a CSV file after the header (or with it).
std::vector<std::string> Lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// q1.20, probed in-plane (amplitudes 1–4) by the CLI: the plain table with --state.
struct Table {
  std::string dir, q12, q12_table;
};
const Table& TheTable() {
  static const Table t = [] {
    Table t;
    t.dir = testing::TempDir("analyze_cli");
    t.q12 = t.dir + "/q1.20.h5";
    WriteState(testing::ProbeTestState(1.2), t.q12);
    t.q12_table = t.dir + "/q1.20.csv";
    const auto r =
        RunCli("probe " + t.q12 + " --set inplane --amplitudes 1:4 --quiet -o " + t.q12_table);
    if (r.exit_code != 0) throw std::runtime_error("probe q1.20: " + r.err);
    return t;
  }();
  return t;
}

// q1.40, every set (amplitudes 1–4), the tables concatenated into one campaign folder as
// `granprobe campaign` writes it: direction indices repeat across the sets.
std::string TheCampaign() {
  static const std::string folder = [] {
    const std::string dir = TheTable().dir, campaign = dir + "/campaign";
    fs::create_directories(campaign + "/states");
    WriteState(testing::ProbeTestState(1.4), campaign + "/states/q1.40.h5");
    std::vector<std::string> probes, sliding;
    for (const std::string set : {"inplane", "outofplane", "shear", "neutral"}) {
      const std::string out = dir + "/" + set + ".csv";
      const auto r = RunCli("probe " + campaign + "/states/q1.40.h5 --set " + set +
                            " --amplitudes 1:4 --quiet -o " + out);
      if (r.exit_code != 0) throw std::runtime_error("probe " + set + ": " + r.err);
      for (auto [table, into] :
           {std::pair{out, &probes}, {dir + "/" + set + ".sliding.csv", &sliding}}) {
        std::vector<std::string> l = Lines(table);
        into->insert(into->end(), l.begin() + (into->empty() ? 0 : 1), l.end());
      }
    }
    for (auto [name, lines] : {std::pair{"probes.csv", &probes}, {"sliding.csv", &sliding}}) {
      std::ofstream f(campaign + "/" + name);
      for (const auto& l : *lines) f << l << "\n";
    }
    std::ofstream(campaign + "/campaign.json")
        << R"({"states": [{"id": "q1.40", "path": "states/q1.40.h5"}], "sets": ["inplane", "outofplane", "shear", "neutral"]})";
    return campaign;
  }();
  return folder;
}

TEST(AnalyzeCli, CampaignAndTableEndToEnd) {
  const Table& c = TheTable();
  const std::string campaign = TheCampaign();
  const std::string out = c.dir + "/analysis";
  const auto r =
      RunCli("analyze " + campaign + " " + c.q12_table + " --state " + c.q12 + " -o " + out);
  std::printf("%s%s", r.out.c_str(), r.err.c_str());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(Slurp(out + "/analysis.json"));
  ASSERT_EQ(j["points"].size(), 2u);
  EXPECT_EQ(j["points"][0]["state"], "q1.20");  // sorted by stress ratio
  for (const auto& p : j["points"]) {
    for (const char* key : {"alpha_LD", "alpha_NYC", "alpha_PFD", "deps_max", "C_P"}) {
      ASSERT_TRUE(p.contains(key)) << key;
      EXPECT_TRUE(p[key].contains("value") && p[key].contains("residual") &&
                  p[key].contains("n_records"))
          << key;
    }
    EXPECT_EQ(p["C_P"]["n_records"], 12 * 4);
    EXPECT_GT(p["C_P"]["value"].get<double>(), 0);
    // The flow rule: the plastic increments share one direction. "Small" spread: well below
    // the 30° between neighbouring probe directions.
    std::printf("  %s: alpha_PFD %.2f spread %.2f, alpha_NYC %.2f, C_P %.4g\n",
                p["state"].get<std::string>().c_str(), p["alpha_PFD"]["value"].get<double>(),
                p["alpha_PFD"]["spread"].get<double>(), p["alpha_NYC"]["value"].get<double>(),
                p["C_P"]["value"].get<double>());
    EXPECT_LT(p["alpha_PFD"]["spread"].get<double>(), 10.0);
  }
  const auto& q14 = j["points"][1];
  for (const char* sign : {"positive", "negative"}) {
    ASSERT_TRUE(q14["shear_moduli"][sign].is_object()) << sign;
    EXPECT_GT(q14["shear_moduli"][sign]["value"].get<double>(), 0) << sign;
    EXPECT_EQ(q14["shear_moduli"][sign]["n_records"], 4);
  }
  EXPECT_TRUE(j["points"][0]["shear_moduli"]["positive"].is_null());
  EXPECT_EQ(q14["superposition"]["n_records"], 16 * 4);
  // Sliding rows attached despite the repeated direction indices: no warning, a sliding fabric.
  EXPECT_TRUE(j["warnings"].empty()) << j["warnings"].dump();
  EXPECT_TRUE(q14["fabric"].contains("sliding"));
  EXPECT_NEAR(q14["fabric"]["contact"]["average"].get<double>(),
              2.0 * q14["fabric"]["contact"]["n_contacts"].get<double>() /
                  q14["fabric"]["contact"]["n_disks"].get<double>(),
              1e-12);
  bool neutral = false;
  for (const auto& f : q14["sliding_fraction"]) neutral |= f["set"] == "neutral";
  EXPECT_TRUE(neutral);
  ASSERT_EQ(j["cp_table"].size(), 2u);
  for (const char* t : {"records.csv", "amplitudes.csv", "points.csv", "cp_table.csv",
                        "superposition.csv", "fabric.csv"})
    EXPECT_TRUE(fs::is_regular_file(out + "/" + t)) << t;
  EXPECT_EQ(Lines(out + "/records.csv").size(), 1u + 12 * 4 * 2 + 16 * 4 + 2 * 4 + 2 * 4);
  // Figures: 2–9 (figure 1 needs --curve), valid PNGs.
  ASSERT_EQ(j["figures"].size(), 8u) << j.dump();
  for (const auto& f : j["figures"]) {
    const std::string png = Slurp(out + "/" + f.get<std::string>());
    ASSERT_GT(png.size(), 1000u) << f;
    EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << f;
  }
  // Deterministic: a second run writes the same bytes.
  const std::string again = c.dir + "/analysis2";
  ASSERT_EQ(RunCli("analyze " + campaign + " " + c.q12_table + " --state " + c.q12 + " -o " +
                   again + " --no-figures")
                .exit_code,
            0);
  for (const char* t : {"records.csv", "points.csv", "fabric.csv", "superposition.csv"})
    EXPECT_EQ(Slurp(out + "/" + t), Slurp(again + "/" + t)) << t;
}

TEST(AnalyzeCli, WithoutMatplotlibWritesTheDataAndSaysWhy) {
  const Table& c = TheTable();
  // A Python without site packages: the Debian matplotlib is not importable.
  const std::string py = c.dir + "/python-bare";
  std::ofstream(py) << "#!/bin/sh\nexec " << GRANPROBE_PLOT_PYTHON << " -S \"$@\"\n";
  fs::permissions(py, fs::perms::owner_all);
  const std::string out = c.dir + "/bare";
  const auto r =
      RunCli("analyze " + c.q12_table + " --state " + c.q12 + " --python " + py + " -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("figures skipped: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("has no matplotlib"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::is_regular_file(out + "/analysis.json"));
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_NE(e.path().extension(), ".png") << e.path();
}

// One line on stderr naming the problem, exit 2, the output folder not created.
void ExpectBadInput(const std::string& args, const std::string& out, const std::string& message) {
  const auto r = RunCli("analyze " + args + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out)) << out;
}

TEST(AnalyzeCli, BadInput) {
  const Table& c = TheTable();
  std::vector<std::string> lines = Lines(c.q12_table);
  // A table without its deps2 column.
  const std::string missing = c.dir + "/missing.csv";
  {
    std::ofstream f(missing);
    for (const std::string& l : lines) {
      std::vector<std::string> cells;
      std::stringstream ss(l);
      for (std::string x; std::getline(ss, x, ',');) cells.push_back(x);
      cells.erase(cells.begin() + 9);  // deps2
      for (size_t i = 0; i < cells.size(); ++i) f << (i ? "," : "") << cells[i];
      f << "\n";
    }
  }
  ExpectBadInput(missing + " --state " + c.q12, c.dir + "/bad1", "missing column 'deps2'");
  // Records of a state not given.
  ExpectBadInput(c.q12_table, c.dir + "/bad2", "records of state 'q1.20' but no state file");
  // Three in-plane directions only.
  const std::string few = c.dir + "/few.csv";
  {
    std::ofstream f(few);
    for (size_t i = 0; i < lines.size(); ++i)
      if (i == 0 || lines[i].find(",a000,") != std::string::npos ||
          lines[i].find(",a030,") != std::string::npos ||
          lines[i].find(",a060,") != std::string::npos)
        f << lines[i] << "\n";
  }
  ExpectBadInput(few + " --state " + c.q12, c.dir + "/bad3", "cover 3 directions");
  // A campaign folder without campaign.json; a --python that is not there.
  fs::create_directories(c.dir + "/empty_campaign");
  std::ofstream(c.dir + "/empty_campaign/probes.csv") << lines[0] << "\n";
  ExpectBadInput(c.dir + "/empty_campaign", c.dir + "/bad4", "no campaign.json");
  ExpectBadInput(c.q12_table + " --state " + c.q12 + " --python " + c.dir + "/nope",
                 c.dir + "/bad5", "not an executable");
}

}  // namespace
}  // namespace granprobe
