// The public C++ API (include/granprobe, src/api; docs/api.md):
// - states from arrays: every bad argument (shape, NaN, radius ≤ 0, cell) is an InputError
//   naming it; a state rebuilt from a file's arrays has the same contacts; Save/Load keeps it;
// - moduli and probes through the facade are bit-identical to the internal functions the CLI
//   calls (same options, same state);
// - Options::Validate names the field; the estimators on synthetic data;
// - the version agrees with the CLI's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include <granprobe/granprobe.h>

#include "src/analysis/moduli.h"
#include "src/io/state_file.h"
#include "src/model/observables.h"
#include "src/protocols/probe.h"
#include "tests/probe_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace gp = granprobe::api;

// The message of the InputError `f` throws ("" if none).
template <class F>
std::string InputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

gp::StateArrays TwoDisks() {
  gp::StateArrays a;
  a.positions = {0.5, 0.5, 1.49, 0.5};
  a.radii = {0.5, 0.5};
  a.cell = {4, 0, 0, 4};
  return a;
}

TEST(ApiState, BadArraysAreInputErrorsNamingTheArgument) {
  EXPECT_EQ(InputErrorOf([] { gp::StateFromArrays(TwoDisks()); }), "");
  auto odd = TwoDisks();
  odd.positions.pop_back();
  EXPECT_NE(InputErrorOf([&] { gp::StateFromArrays(odd); }).find("positions"), std::string::npos);
  auto nan = TwoDisks();
  nan.positions[1] = std::nan("");
  EXPECT_NE(InputErrorOf([&] { gp::StateFromArrays(nan); }).find("positions"), std::string::npos);
  auto negative = TwoDisks();
  negative.radii[1] = -0.5;
  EXPECT_NE(InputErrorOf([&] { gp::StateFromArrays(negative); }).find("radii"), std::string::npos);
  auto count = TwoDisks();
  count.radii.push_back(0.5);
  EXPECT_NE(InputErrorOf([&] { gp::StateFromArrays(count); }).find("radii"), std::string::npos);
  auto flat = TwoDisks();
  flat.cell = {1, 0, 0, 0};
  EXPECT_NE(InputErrorOf([&] { gp::StateFromArrays(flat); }).find("cell"), std::string::npos);
  auto kn = TwoDisks();
  kn.parameters.kn = -1;
  EXPECT_NE(InputErrorOf([&] { gp::StateFromArrays(kn); }).find("kn"), std::string::npos);
}

TEST(ApiState, FromArraysFindsTheContactsAndRoundTripsThroughAFile) {
  const gp::State two = gp::StateFromArrays(TwoDisks());
  ASSERT_EQ(two.NumDisks(), 2);
  ASSERT_EQ(two.Contacts().size(), 1u);  // overlap 0.01 between the disks
  EXPECT_NEAR(two.Contacts()[0].fn, 1e4 * 0.01, 1e-9);

  // A packing rebuilt from its own arrays has the same contact network (with zero history).
  const gp::State s(State(testing::ProbeTestState(1.2)));
  gp::StateArrays a;
  a.positions = s.Positions();
  a.radii = s.Radii();
  a.cell = s.Cell();
  a.parameters = s.Parameters();
  const gp::State rebuilt = gp::StateFromArrays(a);
  EXPECT_EQ(rebuilt.NumDisks(), s.NumDisks());
  EXPECT_EQ(rebuilt.Contacts().size(), s.Contacts().size());
  for (double d : [&] {
         std::vector<double> v;
         for (const auto& c : rebuilt.Contacts()) v.push_back(c.delta);
         return v;
       }())
    EXPECT_EQ(d, 0.0);

  const std::string path = testing::TempDir("api_state") + "/s.h5";
  s.Save(path);
  const gp::State back = gp::State::Load(path);
  EXPECT_EQ(back.Checksum(), s.Checksum());
  EXPECT_EQ(back.Positions(), s.Positions());
  const gp::StateInfo info = back.Info();
  EXPECT_EQ(info.n, s.NumDisks());
  EXPECT_NEAR(info.stress_ratio, 1.2, 0.01) << info.BriefReport();
  EXPECT_NE(InputErrorOf([&] { gp::State::Load(path + ".missing"); }).find(".missing"), std::string::npos);

  // The residuals of the positions against those of the stored forces: one disk (not a
  // rattler) moved by 10⁻⁸ d, its stored forces kept.
  const gp::StateResiduals held = back.ReevaluatedResiduals();
  const Residuals held_ref = ResidualsOfPositions(back.internal());
  EXPECT_EQ(held.max_force, held_ref.max_force);
  EXPECT_EQ(held.max_moment, held_ref.max_moment);
  EXPECT_EQ(held.max_stress, held_ref.max_stress_error);
  gp::State moved = back;
  State& in = moved.internal();
  const std::vector<bool> rattler = FindRattlers(in);
  const int i = static_cast<int>(std::find(rattler.begin(), rattler.end(), false) - rattler.begin());
  in.s[i][0] += 1e-8 / in.cell.h()(0, 0);
  const gp::StateResiduals r = moved.ReevaluatedResiduals();
  EXPECT_EQ(r.max_force, ResidualsOfPositions(in).max_force);
  EXPECT_GT(r.max_force, 100 * std::max(held.max_force, info.max_force_residual));
  // The stored forces' residual moves only by their normals turning, K_N·δ·10⁻⁸ smaller.
  EXPECT_LT(moved.Info().max_force_residual, 0.01 * r.max_force);
}

TEST(ApiModuli, BitIdenticalToTheInternalFunction) {
  const State& st = testing::ProbeTestState(1.2);
  const ModuliSummary ref = ComputeModuli(st, ModuliOptions{});
  const gp::ModuliSummary m = gp::ComputeModuli(gp::State(State(st)));
  ASSERT_TRUE(ref.ok());
  ASSERT_TRUE(m.ok()) << m.BriefReport();
  EXPECT_EQ(m.c11, ref.c11);
  EXPECT_EQ(m.c12, ref.c12);
  EXPECT_EQ(m.c22, ref.c22);
  EXPECT_EQ(m.c33, ref.c33);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(m.C[3 * r + c], ref.C(r, c));
  EXPECT_EQ(m.n_rattlers, ref.n_rattlers);
}

TEST(ApiProbe, OneDirectionBitIdenticalToTheDriverOnBothEngines) {
  const State& st = testing::ProbeTestState(1.2);
  const gp::State s{State(st)};
  for (const std::string solver : {"quasistatic", "dem"}) {
    gp::ProbeOptions o;
    o.solver = solver;
    o.amplitudes = {1, 2};
    const auto dirs = gp::ProbeSet("inplane", s);
    ASSERT_EQ(dirs.size(), 12u);
    int calls = 0;
    const gp::ProbeSummary p =
        gp::RunProbes(s, {dirs[1]}, o, [&](int, const std::vector<gp::ProbeRecord>& rows) { calls += !rows.empty(); });
    EXPECT_EQ(calls, 1);

    ProbeOptions ref_options;
    ref_options.solver = ParseProbeSolver(solver);
    ref_options.amplitudes = {1, 2};
    const auto ref_dirs = MakeProbeSet("inplane", StressVec3(st));
    const ProbeRunSummary ref = RunProbes(st, {ref_dirs[1]}, ref_options);
    ASSERT_EQ(p.records.size(), ref.records.size());
    for (std::size_t i = 0; i < ref.records.size(); ++i) {
      SCOPED_TRACE(solver + " record " + std::to_string(i));
      EXPECT_EQ(p.records[i].status, ref.records[i].status);
      EXPECT_EQ(p.records[i].label, ref.records[i].label);
      for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(p.records[i].deps[c], ref.records[i].deps[c]);
        EXPECT_EQ(p.records[i].deps_p[c], ref.records[i].deps_p[c]);
        EXPECT_EQ(p.records[i].dsig[c], ref.records[i].dsig[c]);
      }
    }
    EXPECT_EQ(p.ok(), ref.ok()) << p.BriefReport();
    EXPECT_EQ(p.sliding.size(), ref.sliding.size());
  }
}

TEST(ApiOptions, ValidateNamesTheField) {
  gp::ProbeOptions p;
  p.base = -1;
  EXPECT_NE(InputErrorOf([&] { p.Validate(); }).find("base"), std::string::npos);
  gp::ProbeOptions s;
  s.solver = "newton";
  EXPECT_NE(InputErrorOf([&] { s.Validate(); }).find("newton"), std::string::npos);
  gp::AssembleOptions a;
  a.n = 0;
  EXPECT_FALSE(InputErrorOf([&] { a.Validate(); }).empty());
  gp::EquilibrateOptions e;
  e.tol = 0;
  EXPECT_NE(InputErrorOf([&] { e.Validate(); }).find("tol"), std::string::npos);
  gp::BiaxialOptions b;
  b.stops = {1.4, 1.2};
  EXPECT_FALSE(InputErrorOf([&] { b.Validate(); }).empty());
  EXPECT_NE(InputErrorOf([] { gp::MakeDirection({0, 0, 0}); }).find("zero"), std::string::npos);
  EXPECT_NE(InputErrorOf([] { gp::ParseEngine("lammps"); }).find("lammps"), std::string::npos);
}

TEST(ApiAnalysis, EstimatorsOnSyntheticData) {
  // Plastic increments along 30° (and a noise-free yield normal at 75°).
  std::vector<std::array<double, 2>> plastic;
  const double a = 30 * M_PI / 180;
  for (int i = 1; i <= 6; ++i) plastic.push_back({i * std::cos(a), i * std::sin(a)});
  const gp::FlowRule f = gp::EstimateFlowRule(plastic);
  EXPECT_NEAR(f.alpha_pfd, 30, 1e-9);
  EXPECT_EQ(f.n_records, 6);
  EXPECT_NEAR(f.collinearity, 1, 1e-12);

  std::vector<double> alpha, magnitude;
  std::vector<int> group;
  for (int g = 0; g < 2; ++g)
    for (int d = 0; d < 12; ++d) {
      alpha.push_back(30.0 * d);
      magnitude.push_back((g + 1) * std::max(0.0, std::cos((30.0 * d - 75) * M_PI / 180)));
      group.push_back(g);
    }
  const gp::YieldFit y = gp::FitYieldNormal(alpha, magnitude, group);
  EXPECT_NEAR(y.alpha_nyc, 75, 1e-3);
  ASSERT_EQ(y.amplitude.size(), 2u);
  EXPECT_NEAR(y.amplitude[1] / y.amplitude[0], 2, 1e-6);

  const gp::OriginFit c = gp::FitThroughOrigin({1, 2, -1}, {2e-3, 4e-3, 0}, 1e3);
  EXPECT_NEAR(c.slope, 2e-3, 1e-12);
  EXPECT_NEAR(c.modulus, 1 / (1e3 * 2e-3), 1e-9);
  EXPECT_FALSE(InputErrorOf([] { gp::EstimateFlowRule(std::vector<std::array<double, 2>>{{1, 0}}); }).empty());
}

TEST(ApiVersion, AgreesWithTheCli) {
  EXPECT_STREQ(gp::Version(), GRANPROBE_VERSION_STRING);
  EXPECT_STREQ(gp::Version(), GRANPROBE_VERSION);
  const auto r = testing::RunCli("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find(GRANPROBE_VERSION_STRING), std::string::npos) << r.out;
}

}  // namespace
}  // namespace granprobe
