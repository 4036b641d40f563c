// Protocols on small systems: assembly reaches the tolerance with the expected solid fraction
// and coordination; the same seed gives the same bits; a short biaxial run reaches its stop
// and equilibrates there; equilibrate resumed from a checkpoint ends bit-identical; bad input
// to assemble / biaxial / equilibrate exits with code 2 and leaves no output.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "solvers/dem/dem_solver.h"
#include "src/io/state_file.h"
#include "src/model/observables.h"
#include "src/protocols/assembly.h"
#include "src/protocols/biaxial.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace fs = std::filesystem;
using testing::RunCli;

// One small assembled packing shared by the tests (κ = 10³, 300 disks).
const std::string& SmallPacking() {
  static const std::string path = [] {
    const std::string dir = testing::TempDir("protocols");
    const std::string p = dir + "/iso.h5";
    const auto r = RunCli("assemble -o " + p + " --n 300 --kappa 1e3 --seed 3 --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return p;
  }();
  return path;
}

TEST(Assembly, ReachesToleranceWithExpectedPacking) {
  const State st = ReadState(SmallPacking());
  const auto rattler = FindRattlers(st);
  const Coordination z = ComputeCoordination(st, rattler);
  const Residuals r = ComputeResiduals(st, rattler);
  const double phi = SolidFraction(st);
  std::printf("300 disks, kappa 1e3: phi %.4f, z %.3f, z_backbone %.3f, rattlers %d, max|F| %.2e, stress err %.2e\n",
              phi, z.z, z.z_backbone, z.n_rattlers, r.max_force, r.max_stress_error);
  EXPECT_LT(r.max_force, 1e-4);
  EXPECT_LT(r.max_stress_error, 1e-4);
  EXPECT_EQ(st.params.mu, 0.0);
  EXPECT_GT(phi, 0.82);
  EXPECT_LT(phi, 0.88);
  // Frictionless backbone: isostatic z = 4 (+ O(1/N) and overlap corrections at κ = 10³).
  EXPECT_GE(z.z_backbone, 3.95);
  EXPECT_LT(z.z_backbone, 4.4);
  EXPECT_LT(z.n_rattlers, 0.1 * st.NumDisks());
}

TEST(Assembly, SameSeedGivesSameBits) {
  const std::string dir = testing::TempDir("assembly_bits");
  for (const char* name : {"/a.h5", "/b.h5"}) {
    const auto r = RunCli("assemble -o " + dir + name + " --n 120 --kappa 1e3 --seed 5 --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  const State a = ReadState(dir + "/a.h5"), b = ReadState(dir + "/b.h5");
  ASSERT_EQ(a.NumDisks(), b.NumDisks());
  const size_t n = a.NumDisks();
  EXPECT_EQ(std::memcmp(a.s.data(), b.s.data(), n * sizeof(Vec2)), 0);
  EXPECT_EQ(std::memcmp(a.v.data(), b.v.data(), n * sizeof(Vec2)), 0);
  EXPECT_EQ(std::memcmp(a.radius.data(), b.radius.data(), n * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(a.cell.h().data(), b.cell.h().data(), 4 * sizeof(double)), 0);
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  EXPECT_EQ(a.step, b.step);
  std::printf("two runs: %d disks, %zu contacts, %lld steps, identical arrays\n", a.NumDisks(), a.contacts.size(),
              static_cast<long long>(a.step));
}

TEST(Biaxial, ShortRunReachesStopAndEquilibrates) {
  State st = ReadState(SmallPacking());
  BiaxialOptions o;
  o.stops = {1.2};
  o.inertia = 1e-3;
  o.tol = 1e-4;
  DemSolver solver;
  std::vector<State> stops;
  BiaxialCallbacks cb;
  cb.on_stop = [&](const State& s, int, double) { stops.push_back(s); };
  const BiaxialSummary s = RunBiaxial(st, solver, o, cb);
  ASSERT_TRUE(s.ok()) << s.BriefReport();
  ASSERT_EQ(stops.size(), 1u);
  const State& q = stops[0];
  const Vec3 sigma = StressVec3(q);
  const Residuals r = ComputeResiduals(q, FindRattlers(q));
  std::printf("stop 1.2: sigma %.6f %.6f %.2e, ratio %.6f, max|F| %.2e, loading %lld + relaxation %lld steps, "
              "eps22 %.3e, %zu curve rows\n",
              sigma[0], sigma[1], sigma[2], sigma[1] / sigma[0], r.max_force,
              static_cast<long long>(s.stops[0].loading_steps), static_cast<long long>(s.stops[0].relaxation_steps),
              StrainVec3(q.cell, q.reference_cell)[1], s.curve.size());
  EXPECT_NEAR(sigma[1] / sigma[0], 1.2, 3e-4);
  EXPECT_NEAR(sigma[0], 1.0, 1e-4);
  EXPECT_LT(std::abs(sigma[2]), 1e-4);
  EXPECT_LT(r.max_force, 1e-4);
  EXPECT_DOUBLE_EQ(q.params.mu, 0.3);
  EXPECT_GT(StrainVec3(q.cell, q.reference_cell)[1], 0.0);  // compressed along 2
  EXPECT_GT(s.curve.size(), 3u);
}

TEST(Biaxial, CliWritesStatesAndCurve) {
  const std::string dir = testing::TempDir("biaxial_cli");
  const auto r = RunCli("biaxial " + SmallPacking() + " -o " + dir + "/states --stops 1.1,1.2 --inertia 1e-3 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir + "/states/q1.10.h5"));
  EXPECT_TRUE(fs::exists(dir + "/states/q1.20.h5"));
  EXPECT_FALSE(fs::exists(dir + "/states/checkpoint.h5"));
  std::ifstream in(dir + "/states/curve.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("step,time,eps11,eps22", 0), 0u) << header;
  const State q = ReadState(dir + "/states/q1.20.h5");
  const Vec3 sigma = StressVec3(q);
  std::printf("q1.20: ratio %.6f\n", sigma[1] / sigma[0]);
  EXPECT_NEAR(sigma[1] / sigma[0], 1.2, 3e-4);
}

TEST(Equilibrate, ResumeFromCheckpointIsBitIdentical) {
  const std::string dir = testing::TempDir("equil_resume");
  // Start from an unequilibrated state: the packing at a higher stress target.
  const std::string common = " --stress 1.5,1.5,0 --checkpoint-every 200 --quiet";
  const auto full = RunCli("equilibrate " + SmallPacking() + " -o " + dir + "/full.h5" + common);
  ASSERT_EQ(full.exit_code, 0) << full.err;
  const auto cut = RunCli("equilibrate " + SmallPacking() + " -o " + dir + "/cut.h5 --max-steps 400" + common);
  ASSERT_EQ(cut.exit_code, 1) << cut.err;  // budget exhausted: solver failure, record on stderr
  EXPECT_NE(cut.err.find("NO_CONVERGENCE"), std::string::npos) << cut.err;
  EXPECT_FALSE(fs::exists(dir + "/cut.h5"));
  ASSERT_TRUE(fs::exists(dir + "/cut.h5.checkpoint.h5"));
  const auto resumed = RunCli("equilibrate " + SmallPacking() + " -o " + dir + "/cut.h5 --resume " + dir +
                              "/cut.h5.checkpoint.h5" + common);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  const State a = ReadState(dir + "/full.h5"), b = ReadState(dir + "/cut.h5");
  const size_t n = a.NumDisks();
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(std::memcmp(a.s.data(), b.s.data(), n * sizeof(Vec2)), 0);
  EXPECT_EQ(std::memcmp(a.v.data(), b.v.data(), n * sizeof(Vec2)), 0);
  EXPECT_EQ(std::memcmp(a.omega.data(), b.omega.data(), n * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(a.cell.h().data(), b.cell.h().data(), 4 * sizeof(double)), 0);
  std::printf("uninterrupted and resumed runs end at step %lld with identical arrays\n",
              static_cast<long long>(a.step));
}

struct BadCase {
  std::string args;
  std::string expect;  // part of the message
};

TEST(ProtocolsCli, BadInputExitsWithCode2AndNoOutput) {
  const std::string dir = testing::TempDir("bad_input");
  const std::string iso = SmallPacking();
  const std::vector<BadCase> cases = {
      {"assemble -o " + dir + "/x.h5 --n 0", "n = 0"},
      {"assemble -o " + dir + "/x.h5 --n -5", "n = -5"},
      {"assemble -o " + dir + "/x.h5 --kappa 0", "kappa"},
      {"assemble -o " + dir + "/x.h5 --kappa -1e4", "kappa"},
      {"assemble -o " + dir + "/x.h5 --tol 0", "tol"},
      {"assemble -o " + dir + "/x.h5 --method magic", "--method"},
      {"assemble -o " + dir + "/x.h5 --drag -1", "drag"},
      {"assemble -o " + dir + "/x.h5 --engine warp", "--engine"},
      {"biaxial " + iso + " -o " + dir + "/x --mu -0.1", "mu"},
      {"biaxial " + iso + " -o " + dir + "/x --stops 1.4,1.2", "increasing"},
      {"biaxial " + iso + " -o " + dir + "/x --stops 0.9", "must be > 1"},
      {"biaxial " + iso + " -o " + dir + "/x --stops 1.2,abc", "--stops"},
      {"biaxial " + iso + " -o " + dir + "/x --inertia 0", "inertia"},
      {"biaxial " + iso + " -o " + dir + "/x --tol -1", "tol"},
      {"biaxial " + dir + "/missing.h5 -o " + dir + "/x", "missing.h5"},
      {"equilibrate " + iso + " -o " + dir + "/x.h5 --tol 0", "tol"},
      {"equilibrate " + iso + " -o " + dir + "/x.h5 --stress 1,1", "--stress"},
      {"equilibrate " + iso + " -o " + dir + "/x.h5 --stress -1,1,0", "stress"},
      {"equilibrate " + dir + "/missing.h5 -o " + dir + "/x.h5", "missing.h5"},
  };
  for (const BadCase& c : cases) {
    const auto r = RunCli(c.args + " --quiet");
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << "\nstderr: " << r.err;
    std::printf("%-60s -> %d: %s", c.args.substr(c.args.find(' ')).c_str(), r.exit_code, r.err.c_str());
  }
  EXPECT_FALSE(fs::exists(dir + "/x.h5"));
  EXPECT_FALSE(fs::exists(dir + "/x/curve.csv"));
  EXPECT_TRUE(fs::is_empty(dir) || !fs::exists(dir + "/x.h5"));
}

}  // namespace
}  // namespace granprobe
