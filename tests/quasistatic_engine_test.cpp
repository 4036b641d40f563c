// The quasistatic engine behind the protocols and the CLI (issue 5): `equilibrate --engine
// quasistatic` polishes a DEM state to 10⁻⁹, `biaxial --engine quasistatic` reaches its stops.
#include "src/protocols/quasistatic_engine.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

using testing::RunCli;

// A DEM-assembled state (equilibrium only to the DEM tolerance 10⁻⁴).
const std::string& DemState() {
  static const std::string path = [] {
    const std::string dir = testing::TempDir("qs_engine");
    const std::string p = dir + "/iso.h5";
    const auto r = RunCli("assemble -o " + p + " --n 150 --kappa 1e3 --seed 4 --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return p;
  }();
  return path;
}

// The larger of the stored forces' residual and that of the forces re-evaluated from the
// stored positions (as `probe` reads the state).
double InfoResidual(const std::string& path) {
  const auto r = RunCli("info " + path + " --json");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto& re = j["reevaluated_residuals"];
  return std::max({j["max_force_residual"].get<double>(), j["max_moment_residual"].get<double>(),
                   re["max_force"].get<double>(), re["max_moment"].get<double>()});
}

TEST(QuasistaticEngine, EquilibratePolishesADemStateTo1e9) {
  const std::string in = DemState();
  const double before = InfoResidual(in);
  const std::string out = std::filesystem::path(in).parent_path() / "eq.h5";
  const auto r = RunCli("equilibrate " + in + " -o " + out + " --engine quasistatic --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const double after = InfoResidual(out);
  std::printf("residual: DEM %.3g -> quasistatic %.3g\n", before, after);
  EXPECT_GT(before, 1e-8);
  EXPECT_LT(after, 1e-9);
  const State st = ReadState(out);
  const Vec3 s = StressVec3(st);
  EXPECT_NEAR(s[0], 1.0, 1e-9);
  EXPECT_NEAR(s[1], 1.0, 1e-9);
}

TEST(QuasistaticEngine, BiaxialReachesItsStopsInEquilibrium) {
  const std::string dir = std::filesystem::path(DemState()).parent_path() / "biaxial";
  const auto r = RunCli("biaxial " + DemState() + " -o " + dir + " --engine quasistatic --stops 1.2,1.3 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"q1.20.h5", "q1.30.h5"}) {
    const State st = ReadState(dir + "/" + name);
    const Vec3 s = StressVec3(st);
    const Residuals res = ComputeResiduals(st, FindRattlers(st));
    std::printf("%s: sigma = (%.12f %.12f %.3g), residual %.3g\n", name, s[0], s[1], s[2], res.Max());
    EXPECT_LT(res.Max(), 1e-9);
    EXPECT_NEAR(s[0], 1.0, 1e-9);
    EXPECT_NEAR(s[2], 0.0, 1e-9);
  }
  EXPECT_NEAR(StressVec3(ReadState(dir + "/q1.30.h5"))[1], 1.3, 1e-9);
  std::ifstream curve(dir + "/curve.csv");
  std::string header;
  std::getline(curve, header);
  EXPECT_EQ(header.rfind("step,time,eps11,eps22", 0), 0u);
}

// --qs-method on the engine: variational polishes the state; the removed semismooth method
// and an unknown one are bad input (exit 2, nothing written).
TEST(QuasistaticEngine, EquilibrateQsMethod) {
  const std::string in = DemState();
  const std::string dir = std::filesystem::path(in).parent_path();
  const auto r = RunCli("equilibrate " + in + " -o " + dir + "/eq_variational.h5 --engine quasistatic --qs-method variational --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_LT(InfoResidual(dir + "/eq_variational.h5"), 1e-9);
  for (const std::string m : {"semismooth", "newton"}) {
    const auto bad = RunCli("equilibrate " + in + " -o " + dir + "/eq_bad.h5 --engine quasistatic --qs-method " + m + " --quiet");
    EXPECT_EQ(bad.exit_code, 2);
    EXPECT_NE(bad.err.find("--qs-method " + m), std::string::npos) << bad.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/eq_bad.h5"));
  }
}

// A state relaxed further than its stored positions can hold (issue 12): `equilibrate` reads
// its output back as `probe` will (contacts re-evaluated from the positions), relaxes once
// more when that is above the tolerance, and warns with what remains: the rounding floor. Its
// JSON and `info` give that residual; below the tolerance nothing is said.
TEST(QuasistaticEngine, EquilibrateReportsTheResidualOfItsStoredPositions) {
  const std::string in = DemState();
  const std::string dir = std::filesystem::path(in).parent_path();
  struct Case {
    std::string name, input, tol;
    bool warned;
    std::optional<bool> relaxed_again;  // at the floor, a rounding outcome either way
  };
  // eq_moved: an equilibrated state with one disk (not a rattler) moved by 4·10⁻¹⁰ d and its
  // stored forces left as they were: they pass the tolerance (their normals turned by less),
  // its positions do not (K_N times the move). The quasistatic polish tests the forces of the
  // positions, so the engine itself takes it below the tolerance.
  const std::string moved = dir + "/moved.h5";
  {
    const auto r = RunCli("equilibrate " + in + " -o " + dir + "/eq_start.h5 --engine quasistatic --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    State st = ReadState(dir + "/eq_start.h5");
    const std::vector<bool> rattler = FindRattlers(st);
    const int i = static_cast<int>(std::find(rattler.begin(), rattler.end(), false) - rattler.begin());
    st.s[i][0] += 4e-10 / st.cell.h()(0, 0);
    WriteState(st, moved);
    const State m = ReadState(moved);
    ASSERT_LT(ComputeResiduals(m, FindRattlers(m)).Max(), 1e-9);  // the stored forces'
    ASSERT_GT(ResidualsOfPositions(m).Max(), 1e-7);                // the positions'
  }
  for (const Case& c : {Case{"eq_held", in, "1e-9", false, false}, Case{"eq_floor", in, "2e-12", true, std::nullopt},
                        Case{"eq_moved", moved, "1e-9", false, false}}) {
    SCOPED_TRACE(c.name);
    const std::string out = dir + "/" + c.name + ".h5";
    const auto r = RunCli("equilibrate " + c.input + " -o " + out + " --engine quasistatic --tol " + c.tol + " --json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    const State st = ReadState(out);
    const double stored = ResidualsOfPositions(st).Max();
    const double solver = std::max(j["max_force_residual"].get<double>(), j["max_moment_residual"].get<double>());
    std::printf("%s: solver %.3g, stored positions %.3g, rounding floor %.3g, relaxed again %d\n", c.name.c_str(),
                solver, stored, RoundingFloor(st), j["relaxed_again"].get<bool>());
    EXPECT_EQ(j["stored_max_residual"].get<double>(), stored);
    if (c.relaxed_again) {
      EXPECT_EQ(j["relaxed_again"].get<bool>(), *c.relaxed_again);
    }
    const auto info = nlohmann::json::parse(RunCli("info " + out + " --json").out);
    EXPECT_EQ(std::max(info["reevaluated_residuals"]["max_force"].get<double>(),
                       info["reevaluated_residuals"]["max_moment"].get<double>()),
              std::max(ResidualsOfPositions(st).max_force, ResidualsOfPositions(st).max_moment));
    const double tol = std::stod(c.tol);
    EXPECT_LT(solver, tol);
    EXPECT_EQ(stored >= tol, c.warned);
    EXPECT_EQ(r.err.find("reads back at") != std::string::npos, c.warned) << r.err;
    if (c.warned) {
      EXPECT_NE(r.err.find("the rounding floor of its stored positions"), std::string::npos) << r.err;
      EXPECT_LT(stored, kRoundingFloorFactor * RoundingFloor(st));
    }
  }
}

// A tolerance below what double precision resolves in the solver's unknowns
// (kIncrementFloorFactor·IncrementRoundingFloor) is refused at once, by name, with nothing
// written; before, every sub-step stalled at 1.8–3 K_N·ε·d/P and was halved until the step
// failed (20 s on 1400 disks at 10⁻¹², κ = 10⁴). Twice the bound is reached.
TEST(QuasistaticEngine, RefusesAToleranceBelowTheRoundingOfItsUnknowns) {
  const std::string in = DemState();
  const std::string dir = std::filesystem::path(in).parent_path();
  const State st = ReadState(in);
  const double bound = ReachableToleranceBound(st);
  char below[32];
  std::snprintf(below, sizeof below, "%.3g", 0.5 * bound);
  const std::string eq_out = dir + "/eq_unreachable.h5";
  const auto eq = RunCli("equilibrate " + in + " -o " + eq_out + " --engine quasistatic --quiet --tol " + below);
  EXPECT_EQ(eq.exit_code, 2) << eq.err;
  EXPECT_NE(eq.err.find("tol " + std::string(below) + " is below what double precision resolves on this state"),
            std::string::npos)
      << eq.err;
  EXPECT_FALSE(std::filesystem::exists(eq_out));
  const std::string pr_out = dir + "/pr_unreachable.csv";
  const auto pr = RunCli("probe " + in + " --set neutral --amplitudes 1 --polish --quiet --tol " + below + " -o " + pr_out);
  EXPECT_EQ(pr.exit_code, 2) << pr.err;
  EXPECT_NE(pr.err.find("is below what double precision resolves on this state"), std::string::npos) << pr.err;
  EXPECT_FALSE(std::filesystem::exists(pr_out));

  QuasistaticOptions o;
  o.tol = 0.5 * bound;
  EXPECT_THROW(Polish(st, o), InputError);
  EXPECT_THROW(QuasistaticSolver(st, o), InputError);
  o.tol = 2 * bound;
  const StepResult r = Polish(st, o);  // from the DEM's 10⁻⁴
  EXPECT_TRUE(r.summary.ok()) << r.summary.BriefReport();
  EXPECT_LT(r.summary.residuals.Max(), 2 * bound);
}

TEST(QuasistaticEngine, BadOptions) {
  QuasistaticEngineOptions o;
  o.strain_increment = -1;
  EXPECT_THROW({ QuasistaticEngine e(o); }, InputError);
}

}  // namespace
}  // namespace granprobe
