// The probe driver (src/protocols/probe.h, dem_probe.h) and `granprobe probe`:
// - KinematicSlips against slips imposed by hand (rotation + translation, δ changed);
// - hexagonal lattice, K_T = K_N: in-plane and shear probes below the Coulomb limit are purely
//   elastic, δε⃗ = C⁻¹δσ⃗, with C within O(P/K_N) of the analytic affine moduli;
// - the table's decomposition δε⃗ᴾ = δε⃗ − C⁻¹δσ⃗ and the sliding table are consistent;
// - bad input (state not in equilibrium, zero / non-finite directions, amplitudes, solver names)
//   exits 2 with one message and writes nothing; --polish polishes with a warning (the
//   quasistatic solver directly, the DEM first with --polish-substeps 0 or when that fails);
// - a failed direction is recorded with its status and NaN strains, and the command exits 1.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "src/io/probe_table.h"
#include "src/io/state_file.h"
#include "src/model/contacts.h"
#include "src/protocols/dem_probe.h"
#include "src/protocols/probe.h"
#include "tests/probe_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace fs = std::filesystem;
using testing::RunCli;

Parameters LatticeParams() {
  Parameters p;
  p.kn = 1e3;
  p.kt = 1e3;
  p.mu = 0.3;
  return p;
}

// ---------------------------------------------------------------- kinematic slips

TEST(KinematicSlips, MatchImposedSlip) {
  const State a = testing::HexagonalLattice(6, 6, 0.5, 1e-3, LatticeParams());
  State b = a;
  // Disk 7 rotates by dθ and translates by u; every contact of disk 7 gets δ' = δ + Δu_t − s
  // with s = 3e-6 (the slip it should report); the other contacts keep δ (no slip).
  const int m = 7;
  const double dtheta = 2e-5;
  const Vec2 u(1.5e-5, -0.7e-5);
  b.theta[m] += dtheta;
  b.s[m] = Cell::Wrap(b.s[m] + b.cell.ToReduced(u));
  const double imposed = 3e-6;
  int touched = 0;
  for (size_t c = 0; c < b.contacts.size(); ++c) {
    Contact& k = b.contacts[c];
    if (k.i != m && k.j != m) continue;
    const Vec2 n = a.Branch(a.contacts[c]).normalized();
    const Vec2 t(-n[1], n[0]);
    const Vec2 dr = (k.j == m ? u : Vec2(-u));  // Δ(r_j − r_i)
    const double du_t = dr.dot(t) - 0.5 * dtheta;  // R = 0.5, only disk m rotates
    k.delta = a.contacts[c].delta + du_t - imposed;
    ++touched;
  }
  ASSERT_EQ(touched, 6);
  const KinematicSlipResult r = KinematicSlips(a, b);
  EXPECT_EQ(r.n_opened, 0);
  EXPECT_EQ(r.n_created, 0);
  ASSERT_EQ(r.slips.size(), a.contacts.size());
  double worst_m = 0, worst_other = 0;
  for (const ContactSlip& s : r.slips) {
    if (s.i == m || s.j == m)
      worst_m = std::max(worst_m, std::abs(s.slip - imposed));
    else
      worst_other = std::max(worst_other, std::abs(s.slip));
  }
  // Second-order terms: |u|·(rotation of n) ~ 1e-5 · 3e-5.
  std::printf("  imposed slip %.3e: worst error on disk %d's contacts %.2e, others %.2e\n", imposed, m, worst_m,
              worst_other);
  EXPECT_LT(worst_m, 1e-9);
  EXPECT_LT(worst_other, 1e-15);
}

TEST(KinematicSlips, CountsOpenedAndCreated) {
  const State a = testing::HexagonalLattice(6, 6, 0.5, 1e-3, LatticeParams());
  State b = a;
  b.contacts.erase(b.contacts.begin());  // "opened"
  Contact extra = a.contacts[3];
  extra.k = Int2(extra.k[0] + 5, extra.k[1]);  // an image far away: a new contact
  b.contacts.push_back(extra);
  const KinematicSlipResult r = KinematicSlips(a, b);
  std::printf("  opened %d created %d persistent %zu\n", r.n_opened, r.n_created, r.slips.size());
  EXPECT_EQ(r.n_opened, 1);
  EXPECT_EQ(r.n_created, 1);
  EXPECT_EQ(r.slips.size(), a.contacts.size() - 1);
}

// ---------------------------------------------------------------- analytic lattice

TEST(Probe, HexagonalLatticeBelowCoulombIsElastic) {
  const State st = testing::HexagonalLattice(8, 8, 0.5, 1e-3, LatticeParams());
  const Vec3 sigma0 = StressVec3(st);
  ProbeOptions o;
  o.amplitudes = {1, 4, 12};  // |δσ⃗| ≤ 0.034 P ≪ μ·P
  std::vector<ProbeDirection> dirs = MakeProbeSet("inplane", sigma0);
  for (const auto& d : MakeProbeSet("shear", sigma0)) dirs.push_back(d);
  const ProbeRunSummary s = RunProbes(st, dirs, o);
  ASSERT_TRUE(s.ok()) << s.BriefReport();
  // Analytic affine moduli (K_T = K_N = kn): C11 = C22 = (√3/4)(3K_N + K_T), C12 = (√3/4)(K_N − K_T),
  // C33 = (√3/4)(K_N + K_T) (DESIGN §3), prestress neglected: O(P/K_N) corrections.
  const double kn = st.params.kn, q = std::sqrt(3.0) / 4;
  Mat3 c;
  c << q * 4 * kn, 0, 0, 0, q * 4 * kn, 0, 0, 0, 2 * q * 2 * kn;
  // Elastic: δε⃗ᴾ is only the finite-strain (second-order) part, |δε⃗ᴾ|/|δε⃗| = O(|δε⃗|).
  double worst_plastic = 0, worst_analytic = 0;
  int sliding = 0;
  for (const ProbeRecord& r : s.records) {
    ASSERT_EQ(r.status, "converged") << r.label;
    worst_plastic = std::max(worst_plastic, r.deps_p.norm() / r.deps.norm() / r.deps.norm());
    const Vec3 analytic = c.lu().solve(r.dsig);
    worst_analytic = std::max(worst_analytic, (r.deps - analytic).norm() / analytic.norm());
    sliding += r.n_sliding;
  }
  std::printf("  sigma0 %.4f: %zu records, max |deps_p|/|deps|^2 %.2f, max |deps - analytic|/|analytic| %.2e, sliding %d\n",
              sigma0[0], s.records.size(), worst_plastic, worst_analytic, sliding);
  EXPECT_EQ(sliding, 0);
  EXPECT_LT(worst_plastic, 3.0);  // a slip would give |δε⃗ᴾ|/|δε⃗| ~ 10⁻², i.e. ~10³ here
  EXPECT_LT(worst_analytic, 10 * sigma0[0] / kn);
  // Shear: δε3 = δσ3/(2C33).
  const ProbeRecord& sh = s.records[12 * 3 + 2];
  ASSERT_EQ(sh.label, "shear+");
  std::printf("  shear+ k %.0f: deps3 %.6e, dsig3/(2 C33) %.6e\n", sh.k, sh.deps[2], sh.dsig[2] / (2 * q * 2 * kn));
  EXPECT_NEAR(sh.deps[2] / (sh.dsig[2] / (2 * q * 2 * kn)), 1.0, 10 * sigma0[0] / kn);
}

// ---------------------------------------------------------------- table consistency

TEST(Probe, TableDecompositionAndSlidingAreConsistent) {
  const State& st = testing::ProbeTestState(1.4);
  ProbeOptions o;
  o.amplitudes = {3, 6};
  const ProbeRunSummary s = RunProbes(st, MakeProbeSet("inplane", StressVec3(st)), o);
  ASSERT_TRUE(s.ok()) << s.BriefReport();
  int sliding = 0;
  double worst = 0;
  for (const ProbeRecord& r : s.records) {
    const Vec3 e = s.moduli.lu().solve(r.dsig);
    worst = std::max(worst, (r.deps_e - e).norm() / e.norm() + (r.deps_p - (r.deps - e)).norm() / e.norm());
    EXPECT_NEAR(r.dsig.norm(), r.k * o.base, 1e-15);
    EXPECT_LT(r.residual, 1e-9);
    sliding += r.n_sliding;
  }
  std::printf("  %zu records, decomposition error %.2e, sliding rows %zu = sum n_sliding %d\n", s.records.size(),
              worst, s.sliding.size(), sliding);
  EXPECT_LT(worst, 1e-12);
  EXPECT_EQ(static_cast<int>(s.sliding.size()), sliding);
  EXPECT_GT(sliding, 0);
  for (const SlidingRecord& r : s.sliding) {
    EXPECT_GE(r.normal_angle, 0.0);
    EXPECT_LT(r.normal_angle, 180.0);
    EXPECT_GE(r.fn, 0.0);
  }
}

// ---------------------------------------------------------------- bad input and failures

struct Files {
  std::string dir, good, rough;
};
const Files& StateFiles() {
  static const Files f = [] {
    Files f;
    f.dir = testing::TempDir("probe_cli");
    f.good = f.dir + "/q14.h5";
    WriteState(testing::ProbeTestState(1.4), f.good);
    State rough = testing::PerturbedHexagonalLattice(6, 6, 1, LatticeParams());
    EvaluateContacts(rough);
    f.rough = f.dir + "/rough.h5";
    WriteState(rough, f.rough);
    return f;
  }();
  return f;
}

void WriteFile(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

struct BadCase {
  const char* name;
  std::string args;    // after "probe "
  const char* expect;  // in stderr
};

TEST(ProbeCli, BadInputExitsTwoAndWritesNothing) {
  const Files& f = StateFiles();
  WriteFile(f.dir + "/zero.csv", "dsig1,dsig2,dsig3\n1,0,0\n0,0,0\n");
  WriteFile(f.dir + "/nan.csv", "dsig1,dsig2,dsig3\n1,nan,0\n");
  const std::string out = f.dir + "/bad.csv";
  const std::vector<BadCase> cases = {
      {"not in equilibrium", f.rough + " --set inplane", "not in equilibrium to --tol 1e-09"},
      {"equilibrate first", f.rough + " --set inplane", "(equilibrate it first, or pass --polish)"},
      // Equilibrated to about 10⁻¹¹: below 30 K_N·ε·L, where equilibrating again cannot help.
      {"rounding floor", f.good + " --set inplane --tol 1e-15", "pass --polish: this is within 30 K_N.eps.L"},
      {"zero direction", f.good + " --set custom --directions " + f.dir + "/zero.csv", "zero direction"},
      {"non-finite direction", f.good + " --set custom --directions " + f.dir + "/nan.csv", "not finite"},
      {"custom without file", f.good + " --set custom", "--directions"},
      {"unknown set", f.good + " --set diagonal", "unknown probe set"},
      {"amplitudes", f.good + " --set inplane --amplitudes 1:x", "amplitudes"},
      {"decreasing amplitudes", f.good + " --set inplane --amplitudes 3,2", "increase"},
      {"solver", f.good + " --set inplane --solver newton", "unknown solver"},
      {"base", f.good + " --set inplane --base -1", "base"},
      {"polish budget", f.rough + " --set inplane --polish --polish-substeps -1", "polish_substeps = -1"},
      {"missing state", f.dir + "/none.h5 --set inplane", "none.h5"},
      {"quasistatic method", f.good + " --set inplane --qs-method newton", "--qs-method newton"},
  };
  for (const BadCase& c : cases) {
    const auto r = RunCli("probe " + c.args + " -o " + out + " --quiet");
    std::printf("  %-22s exit %d: %s", c.name, r.exit_code, r.err.c_str());
    EXPECT_EQ(r.exit_code, 2) << c.name;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.name << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.name << ": one line";
    EXPECT_FALSE(fs::exists(out)) << c.name;
    EXPECT_FALSE(fs::exists(f.dir + "/bad.sliding.csv")) << c.name;
  }
}

TEST(ProbeCli, PolishWarnsAndProbes) {
  const Files& f = StateFiles();
  // The default: the quasistatic polish of the input, without the DEM.
  const std::string out = f.dir + "/polished.csv";
  const auto r = RunCli("probe " + f.rough + " --set shear --amplitudes 1:2 --polish --quiet -o " + out);
  std::printf("  exit %d: %s", r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning"), std::string::npos);
  EXPECT_NE(r.err.find("polished to"), std::string::npos);
  EXPECT_NE(r.err.find(": by the quasistatic solver ("), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("DEM"), std::string::npos) << r.err;
  const auto rows = ReadProbeTable(out);
  ASSERT_EQ(rows.size(), 4u);
  for (const auto& row : rows) EXPECT_EQ(row.status, "converged");
  EXPECT_TRUE(fs::exists(f.dir + "/polished.sliding.csv"));

  // --polish-substeps 0: a DEM relaxation to 10⁻⁸ first, then Newton.
  const std::string out0 = f.dir + "/polished0.csv";
  const auto r0 =
      RunCli("probe " + f.rough + " --set shear --amplitudes 1:2 --polish --polish-substeps 0 --quiet -o " + out0);
  std::printf("  exit %d: %s", r0.exit_code, r0.err.c_str());
  EXPECT_EQ(r0.exit_code, 0) << r0.err;
  EXPECT_NE(r0.err.find(": relaxed by the DEM to"), std::string::npos) << r0.err;
  EXPECT_NE(r0.err.find("then by the quasistatic solver"), std::string::npos) << r0.err;
  const auto rows0 = ReadProbeTable(out0);
  ASSERT_EQ(rows0.size(), 4u);
  for (const auto& row : rows0) EXPECT_EQ(row.status, "converged");

  // A direct polish that fails (one sub-step of one Newton iteration: the rough lattice needs
  // two) falls back to the DEM relaxation, and says so.
  const std::string out1 = f.dir + "/polished1.csv";
  const auto r1 = RunCli("probe " + f.rough +
                         " --set shear --amplitudes 1:2 --polish --polish-substeps 1 --max-iterations 1 --quiet -o " + out1);
  std::printf("  exit %d: %s", r1.exit_code, r1.err.c_str());
  EXPECT_EQ(r1.exit_code, 0) << r1.err;
  EXPECT_NE(r1.err.find(": the quasistatic polish of the input failed (no_convergence"), std::string::npos) << r1.err;
  EXPECT_NE(r1.err.find("); relaxed by the DEM to"), std::string::npos) << r1.err;
  EXPECT_EQ(ReadProbeTable(out1).size(), 4u);
}

TEST(ProbeCli, WritesTableAndSlidingCompanion) {
  const Files& f = StateFiles();
  const std::string out = f.dir + "/probes.csv";
  const auto r = RunCli("probe " + f.good + " --set inplane --amplitudes 2,6 --json -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["n_directions"], 12);
  EXPECT_EQ(j["n_failed"], 0);
  const auto rows = ReadProbeTable(out);
  ASSERT_EQ(rows.size(), 24u);
  EXPECT_EQ(rows[0].state, "q14");
  EXPECT_EQ(rows[0].solver, "quasistatic");
  const auto sliding = ReadSlidingTable(f.dir + "/probes.sliding.csv");
  ASSERT_FALSE(sliding.empty());
  int max_direction = 0;
  for (const SlidingRecord& s : sliding) {
    EXPECT_EQ(s.state, "q14");
    EXPECT_TRUE(s.k == 2 || s.k == 6) << s.k;
    EXPECT_GE(s.normal_angle, 0.0);
    EXPECT_LT(s.normal_angle, 180.0);
    EXPECT_GT(s.fn, 0.0);
    max_direction = std::max(max_direction, s.direction);
  }
  EXPECT_LT(max_direction, 12);
}

// --qs-method: variational (the default, reported in the JSON summary); the removed
// semismooth sub-step is bad input that names its removal, and writes nothing.
TEST(ProbeCli, QsMethodIsVariational) {
  const Files& f = StateFiles();
  const std::string out = f.dir + "/method_variational.csv";
  const auto r = RunCli("probe " + f.good + " --set inplane --amplitudes 1 --json --qs-method variational -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["qs_method"], "variational");
  EXPECT_EQ(ReadProbeTable(out).size(), 12u);
  const std::string gone = f.dir + "/method_semismooth.csv";
  const auto bad = RunCli("probe " + f.good + " --set inplane --amplitudes 1 --qs-method semismooth -o " + gone);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("semismooth sub-step was removed"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(gone));
}

// Same inputs, same bits, whatever the heap layout: the output name's length and the
// progress output change the allocations. (The variational sub-step once keyed its kept
// factor by the system's address: a reused address changed the preconditioner, and the
// same probe's table changed with the output name when run from another folder. These two
// names did not happen to trigger it; the check guards the property, not that instance.)
TEST(ProbeCli, TableDoesNotDependOnTheHeapLayout) {
  const Files& f = StateFiles();
  const std::string a = f.dir + "/h.csv", b = f.dir + "/heap_layout_" + std::string(60, 'x') + ".csv";
  const std::string args = "probe " + f.good + " --set outofplane --base 0.02 --amplitudes 1:10";
  ASSERT_EQ(RunCli(args + " --quiet -o " + a).exit_code, 0);
  ASSERT_EQ(RunCli(args + " -o " + b).exit_code, 0);
  const std::vector<ProbeRecord> ra = ReadProbeTable(a), rb = ReadProbeTable(b);
  ASSERT_EQ(ra.size(), rb.size());
  for (size_t k = 0; k < ra.size(); ++k) {
    EXPECT_EQ(ra[k].status, rb[k].status) << k;
    EXPECT_EQ(ra[k].iterations, rb[k].iterations) << k;
    for (int c = 0; c < 3; ++c) EXPECT_EQ(ra[k].deps[c], rb[k].deps[c]) << k;  // bit for bit
  }
}

// A DEM budget far too small: the first amplitude of every direction fails. The table is
// written with the status, the strains are NaN, later amplitudes "not_reached", exit code 1.
TEST(ProbeCli, FailedDirectionIsRecordedAndExitsOne) {
  const Files& f = StateFiles();
  const std::string out = f.dir + "/failed.csv";
  const auto r = RunCli("probe " + f.good + " --set shear --amplitudes 1:3 --solver dem --tol 1e-9 --max-steps 20 "
                        "--quiet -o " + out);
  std::printf("  exit %d: %s", r.exit_code, r.err.substr(r.err.rfind("granprobe:")).c_str());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("2 of 2 directions failed"), std::string::npos) << r.err;
  const auto rows = ReadProbeTable(out);
  ASSERT_EQ(rows.size(), 6u);
  for (const auto& row : rows) {
    EXPECT_EQ(row.status, row.k == 1 ? "no_convergence" : "not_reached");
    EXPECT_TRUE(std::isnan(row.deps[0]) && std::isnan(row.deps_p[2])) << row.deps.transpose();
    EXPECT_FALSE(std::isnan(row.deps_e[0]));  // C⁻¹δσ⃗ is known
  }
}

}  // namespace
}  // namespace granprobe
