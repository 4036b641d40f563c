// `granprobe reproduce` (issue 15, docs/reproduction.md): the configuration (presets, TOML
// overrides, --print-config round trip, bad input), the stage records (hash, reuse, partial
// folders), and the whole study end to end at a reduced size (300 disks, κ = 10³, two points,
// three amplitudes): the report has every section, a second run reuses every stage, and a
// changed parameter redoes exactly the stages downstream of it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "src/model/error.h"
#include "src/protocols/reproduce_config.h"
#include "src/protocols/reproduce_stage.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::RunCli;
using testing::Slurp;

void Write(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
}

TEST(ReproduceConfig, PresetsAndTomlOverrides) {
  const ReproduceConfig q = PresetConfig("quick"), p = PresetConfig("paper");
  EXPECT_EQ(q.assembly.n, 1400);
  EXPECT_EQ(p.assembly.n, 5600);
  EXPECT_EQ(p.assembly.kappa, 1e4);
  EXPECT_EQ(p.biaxial.mu, 0.3);
  EXPECT_EQ(p.probes.amplitudes.size(), 12u);
  EXPECT_LT(q.probes.amplitudes.size(), p.probes.amplitudes.size());
  EXPECT_THROW(PresetConfig("slow"), InputError);

  const fs::path dir = testing::TempDir("reproduce_config");
  Write(dir / "c.toml", "preset = \"paper\"\n[assembly]\nn = 300\nkappa = 1000\n[probes]\namplitudes = [1, 2]\n");
  ReproduceConfig c = PresetConfig("quick");
  ApplyConfigFile(c, (dir / "c.toml").string());
  EXPECT_EQ(c.preset, "paper");
  EXPECT_EQ(c.assembly.n, 300);
  EXPECT_EQ(c.assembly.kappa, 1e3);  // an integer is accepted where a number is expected
  EXPECT_EQ(c.probes.amplitudes, (std::vector<double>{1, 2}));
  EXPECT_EQ(c.crossval.amplitudes, PresetConfig("paper").crossval.amplitudes);  // from the preset

  // --print-config's text parses back to the same configuration.
  Write(dir / "round.toml", ConfigToToml(c));
  ReproduceConfig back = PresetConfig("quick");
  ApplyConfigFile(back, (dir / "round.toml").string());
  EXPECT_EQ(ConfigJson(back).dump(), ConfigJson(c).dump());

  Write(dir / "bad.toml", "[probes]\namplitude = [1]\n");
  try {
    ApplyConfigFile(c, (dir / "bad.toml").string());
    FAIL() << "unknown key accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("probes.amplitude: unknown key"), std::string::npos) << e.what();
  }
  Write(dir / "type.toml", "[assembly]\nn = \"many\"\n");
  EXPECT_THROW(ApplyConfigFile(c, (dir / "type.toml").string()), InputError);
  c = PresetConfig("quick");
  c.probes.amplitudes = {2, 1};
  EXPECT_THROW(c.Validate(), InputError);
  c = PresetConfig("quick");
  c.crossval.points = {1.3};  // not a stop
  EXPECT_THROW(c.Validate(), InputError);
}

TEST(ReproduceStage, HashReuseAndPartialFolders) {
  const fs::path root = fs::path(testing::TempDir("reproduce_stage")) / "stages";
  int runs = 0;
  auto work = [&](const fs::path& d) {
    ++runs;
    Write(d / "out.txt", "x");
    return StageOutput{{"out.txt"}, json{{"n", runs}}};
  };
  {
    StageRunner r(root);
    const StageRecord s = r.Run("a", json{{"x", 1}}, work);
    EXPECT_FALSE(s.reused);
    EXPECT_TRUE(fs::exists(root / "a" / "out.txt"));
    EXPECT_FALSE(fs::exists(root / "a.partial"));
    // The running executable is part of the key: a stage made by another build is redone.
    EXPECT_EQ(BuildIdentity().size(), 16u);
    EXPECT_NE(BuildIdentity(), std::string(GRANPROBE_VERSION));
    EXPECT_EQ(s.hash, HashJson(json{{"stage", "a"}, {"version", GRANPROBE_VERSION}, {"build", BuildIdentity()},
                                    {"inputs", json{{"x", 1}}}}));
    EXPECT_NE(s.hash, HashJson(json{{"stage", "a"}, {"version", GRANPROBE_VERSION}, {"inputs", json{{"x", 1}}}}));
  }
  {
    StageRunner r(root);
    const StageRecord s = r.Run("a", json{{"x", 1}}, work);
    EXPECT_TRUE(s.reused);
    EXPECT_EQ(s.summary["n"], 1);
    EXPECT_EQ(runs, 1);
    EXPECT_FALSE(r.Run("a", json{{"x", 2}}, work).reused);  // changed input
    EXPECT_EQ(runs, 2);
  }
  fs::remove(root / "a" / "out.txt");  // a missing output redoes the stage
  {
    StageRunner r(root);
    EXPECT_FALSE(r.Run("a", json{{"x", 2}}, work).reused);
  }
  // A failing stage leaves the finished one untouched.
  {
    StageRunner r(root);
    EXPECT_THROW(r.Run("a", json{{"x", 3}}, [](const fs::path&) -> StageOutput { throw InputError("boom"); }),
                 InputError);
    EXPECT_TRUE(fs::exists(root / "a" / "out.txt"));
    EXPECT_TRUE(StageRunner(root).Run("a", json{{"x", 2}}, work).reused);
  }
}

// The reduced study: 300 disks, κ = 10³, stops 1.2 and 1.6, amplitudes 1–3, cross-validation
// at 1.2 with amplitudes 1–2.
constexpr const char* kSmall =
    "[assembly]\nn = 300\nkappa = 1000\n"
    "[biaxial]\nstops = [1.2, 1.6]\n"
    "[probes]\namplitudes = [1, 2, 3]\nworkers = 2\n"
    "[crossval]\npoints = [1.2]\namplitudes = [1, 2]\n";

std::map<std::string, bool> Reused(const fs::path& out) {
  const json j = json::parse(Slurp(out / "reproduce.json"));
  std::map<std::string, bool> m;
  for (const json& s : j["stages"]) m[s["stage"]] = s["reused"];
  return m;
}

TEST(Reproduce, EndToEndReuseAndInvalidation) {
  const fs::path dir = testing::TempDir("reproduce_cli");
  Write(dir / "small.toml", kSmall);
  const fs::path out = dir / "report";
  const std::string cmd = "reproduce --config " + (dir / "small.toml").string() + " --quiet -o " + out.string();
  const auto r1 = RunCli(cmd);
  ASSERT_EQ(r1.exit_code, 0) << r1.err << r1.out;
  EXPECT_NE(r1.out.find("8 stages run, 0 reused"), std::string::npos) << r1.out;

  const std::string md = Slurp(out / "index.md");
  for (const char* section :
       {"## Stages", "## Investigation points and elastic moduli", "## Flow rule and yield-criterion normal",
        "## Plastic modulus C_P", "## Shear plastic moduli", "## Coupling, superposition and sliding",
        "## The paper's statements", "## Figures", "## The packing at each point",
        "## Cross-validation: quasistatic engine against the DEM", "## Configuration"})
    EXPECT_NE(md.find(section), std::string::npos) << section;
  for (const char* row : {"No sliding along the neutral direction", "Superposition", "flow rule is non-associated",
                          "Shear plastic moduli close to 3 K_N"})
    EXPECT_NE(md.find(row), std::string::npos) << row;
  EXPECT_NE(md.find("| q1.20 | 1 |"), std::string::npos) << "cross-validation rows";
  // Every statement has a verdict.
  size_t verdicts = 0;
  for (const char* v : {"| reproduced |", "| not reproduced |", "| not evaluated |"})
    for (size_t p = md.find(v); p != std::string::npos; p = md.find(v, p + 1)) ++verdicts;
  EXPECT_EQ(verdicts, 12u);
  const json a = json::parse(Slurp(out / "stages" / "analysis" / "analysis.json"));
  ASSERT_EQ(a["points"].size(), 2u);
  EXPECT_GT(a["points"][0]["C_P"]["value"].get<double>(), 0);
  const std::string html = Slurp(out / "index.html");
  EXPECT_NE(html.find("<h2>The paper's statements</h2>"), std::string::npos);
  if (a["figures"].size() > 0) {
    // Figures and pictures drawn: the HTML embeds them and refers to no file.
    EXPECT_NE(html.find("data:image/png;base64,iVBOR"), std::string::npos);
    EXPECT_EQ(html.find("src=\"stages/"), std::string::npos);
    EXPECT_TRUE(fs::exists(out / "stages" / "pictures" / "q1.20.png"));
  }
  const std::string contacts = Slurp(out / "stages" / "pictures" / "q1.60.contacts.csv");
  EXPECT_NE(contacts.find(",1\n"), std::string::npos) << "no sliding contact under the loading probe at 1.6";

  // A second run reuses every stage and writes the same report tables.
  const auto r2 = RunCli(cmd);
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  EXPECT_NE(r2.out.find("0 stages run, 8 reused"), std::string::npos) << r2.out;

  // Changed amplitudes of the probes: probes, analysis and pictures are redone; the assembly,
  // biaxial test, equilibration, moduli and cross-validation are reused.
  std::string changed = kSmall;
  changed.replace(changed.find("amplitudes = [1, 2, 3]"), 22, "amplitudes = [1, 2, 4]");
  Write(dir / "small.toml", changed);
  const auto r3 = RunCli(cmd);
  ASSERT_EQ(r3.exit_code, 0) << r3.err;
  const auto m = Reused(out);
  const std::map<std::string, bool> expected{{"assembly", true}, {"biaxial", true}, {"equilibrate", true},
                                             {"moduli", true},   {"probes", false}, {"crossval", true},
                                             {"analysis", false}, {"pictures", false}};
  EXPECT_EQ(m, expected);
  const json a3 = json::parse(Slurp(out / "stages" / "analysis" / "analysis.json"));
  EXPECT_EQ(a3["points"][0]["deps_max"]["k"].get<double>(), 4.0);
}

TEST(Reproduce, BadInputExitsTwoAndWritesNothing) {
  const fs::path dir = testing::TempDir("reproduce_bad");
  const auto p = RunCli("reproduce --preset paper --print-config");
  ASSERT_EQ(p.exit_code, 0) << p.err;
  EXPECT_NE(p.out.find("n = 5600"), std::string::npos);
  const auto r = RunCli("reproduce --preset medium -o " + (dir / "r").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--preset medium"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "r"));
  Write(dir / "c.toml", "[biaxial]\nstops = [1.4, 1.2]\n");
  const auto c = RunCli("reproduce --config " + (dir / "c.toml").string() + " -o " + (dir / "r").string());
  EXPECT_EQ(c.exit_code, 2);
  EXPECT_NE(c.err.find("biaxial.stops"), std::string::npos) << c.err;
  EXPECT_FALSE(fs::exists(dir / "r"));
  // A folder holding other files is refused, untouched.
  fs::create_directories(dir / "other");
  Write(dir / "other" / "notes.txt", "mine");
  const auto o = RunCli("reproduce -o " + (dir / "other").string());
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_NE(o.err.find("not a granprobe reproduce report"), std::string::npos) << o.err;
  EXPECT_EQ(Slurp(dir / "other" / "notes.txt"), "mine");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir / "other"), fs::directory_iterator()), 1);
}

}  // namespace
}  // namespace granprobe
