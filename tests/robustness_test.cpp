// Robustness corpus of the quasistatic engine (issue 12; docs/quasistatic.md): five small
// packings from different seeds and preparations — explicit DEM with a biaxial friction
// history, the same packing without its history (as an imported one has none), enthalpy
// minimization (isotropic, no history), minimization followed by a DEM biaxial test at
// κ = 10⁴, and a DEM assembly (isotropic) — probed along every in-plane, out-of-plane and
// shear direction with amplitudes up to 0.2 P. The quasistatic engine must converge on
// every record (to 10⁻⁹); a direction where it does not must be one where the DEM (to 10⁻⁹)
// fails too. Where both converge, one direction in three of each set is compared with the
// DEM.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "solvers/dem/dem_solver.h"
#include "solvers/minimize/minimize_enthalpy.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/contacts.h"
#include "src/model/observables.h"
#include "src/protocols/assembly.h"
#include "src/protocols/biaxial.h"
#include "src/protocols/probe.h"
#include "src/protocols/probe_set.h"
#include "tests/probe_fixture.h"
#include "tests/quasistatic_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

// The state polished to 10⁻¹¹ at its own stress (both engines start from one equilibrium).
State Polished(State s) {
  const Vec3 sig = StressVec3(s);
  s.control = s.control.WithStress({sig[0], sig[1], sig[2]});
  QuasistaticOptions q;
  q.tol = 1e-11;
  const StepResult p = Polish(s, q);
  if (!p.summary.ok()) throw std::runtime_error("robustness corpus: polish failed: " + p.summary.BriefReport());
  State out = p.state;
  const Vec3 sig1 = StressVec3(out);
  out.control = out.control.WithStress({sig1[0], sig1[1], sig1[2]});
  return out;
}

State Minimized(int n, std::uint64_t seed, double kn) {
  State s = testing::RandomGas(n, 0.4, seed, testing::QsParams(kn, 0.0));
  EnthalpyMinimizationOptions o;
  o.tol = 1e-11;
  MinimizeEnthalpy(s, o);
  return s;
}

State Biaxial(State st, double stop) {
  BiaxialOptions bo;
  bo.stops = {stop};
  bo.inertia = 1e-3;
  bo.tol = 1e-6;
  DemSolver dem;
  State out;
  BiaxialCallbacks cb;
  cb.on_stop = [&](const State& s, int, double) { out = s; };
  const BiaxialSummary b = RunBiaxial(st, dem, bo, cb);
  if (!b.ok()) throw std::runtime_error("robustness corpus: biaxial failed: " + b.BriefReport());
  return out;
}

State WithFriction(State s) {
  s.params.mu = 0.3;
  for (Contact& c : s.contacts) c.delta = 0.0;
  EvaluateContacts(s);
  return s;
}

State DemIsotropic(int n, std::uint64_t seed) {
  AssemblyOptions ao;
  ao.n = n;
  ao.kappa = 1e3;
  ao.seed = seed;
  State st = MakeAssemblyGas(ao);
  DemSolverOptions dso;
  dso.relaxation.drag = 0.01;
  DemSolver assembler(dso);
  const AdvanceSummary a = Assemble(st, assembler, ao);
  if (!a.ok()) throw std::runtime_error("robustness corpus: assembly failed: " + a.BriefReport());
  return st;
}

// The packing of that name (each test process builds only the one it probes).
State Packing(const std::string& name) {
  State s;
  if (name == "dem_biaxial_q14") s = testing::ProbeTestState(1.4);
  if (name == "no_history_q14") s = Polished(WithFriction(testing::ProbeTestState(1.4)));
  if (name == "minimized_iso") s = Polished(WithFriction(Minimized(250, 11, 1e3)));
  if (name == "minimized_biaxial_k1e4") s = Polished(Biaxial(Minimized(200, 12, 1e4), 1.3));
  if (name == "dem_iso") s = Polished(WithFriction(DemIsotropic(250, 13)));
  if (s.NumDisks() == 0) throw std::runtime_error("robustness corpus: no packing " + name);
  std::printf("  packing %s: %d disks, kappa %.0e, sigma (%.4f, %.4f, %.1e), sliding fraction %.3f\n", name.c_str(),
              s.NumDisks(), s.params.kn / s.params.pressure, StressVec3(s)[0], StressVec3(s)[1], StressVec3(s)[2],
              SlidingFraction(s));
  return s;
}

ProbeRunSummary RunCorpusProbes(const State& st, const std::vector<ProbeDirection>& dirs, ProbeSolver solver) {
  ProbeOptions o;
  o.solver = solver;
  o.tol = 1e-9;
  o.base = 0.02;
  o.amplitudes = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};  // up to 0.2 P
  o.dem.ramp_steps = 2000;
  return RunProbes(st, dirs, o);
}

struct CorpusCase {
  const char* packing;
  const char* set;
};

class RobustnessCorpus : public ::testing::TestWithParam<CorpusCase> {};

TEST_P(RobustnessCorpus, QuasistaticConvergesWhereTheDemDoesAndAgrees) {
  const CorpusCase c = GetParam();
  const State st = Packing(c.packing);
  const std::vector<ProbeDirection> dirs = MakeProbeSet(c.set, StressVec3(st));
  const ProbeRunSummary qs = RunCorpusProbes(st, dirs, ProbeSolver::kQuasistatic);
  const size_t na = 10;
  ASSERT_EQ(qs.records.size(), dirs.size() * na);
  int iterations = 0, sliding = 0;
  std::vector<ProbeDirection> compare, failed;
  for (size_t d = 0; d < dirs.size(); ++d) {
    bool ok = true;
    for (size_t k = 0; k < na; ++k) {
      const ProbeRecord& r = qs.records[d * na + k];
      ok = ok && r.status == "converged";
      iterations += r.iterations;
      sliding = std::max(sliding, r.n_sliding);
    }
    if (!ok) {
      for (size_t k = 0; k < na; ++k)
        if (qs.records[d * na + k].status != "converged") {
          std::printf("  %s: %s at k = %g\n", dirs[d].label.c_str(), qs.records[d * na + k].status.c_str(),
                      qs.records[d * na + k].k);
          break;
        }
      failed.push_back(dirs[d]);
    } else if (d % 3 == 0) {
      compare.push_back(dirs[d]);
    }
  }
  for (const std::string& w : qs.warnings) std::printf("  warning: %s\n", w.c_str());
  std::printf("  %s %s: %zu directions, %zu not converged, %d iterations, up to %d sliding, %.2f s\n", c.packing,
              c.set, dirs.size(), failed.size(), iterations, sliding, qs.seconds);
  // Where the quasistatic engine fails, the DEM must fail too.
  if (!failed.empty()) {
    const ProbeRunSummary dem = RunCorpusProbes(st, failed, ProbeSolver::kDem);
    for (size_t d = 0; d < failed.size(); ++d) {
      bool dem_ok = true;
      for (size_t k = 0; k < na; ++k) dem_ok = dem_ok && dem.records[d * na + k].status == "converged";
      EXPECT_FALSE(dem_ok) << failed[d].label << ": the DEM converges where the quasistatic engine does not";
    }
  }
  EXPECT_GT(sliding, 0);
  // Agreement with the DEM where both converge (one direction in three).
  const ProbeRunSummary dem = RunCorpusProbes(st, compare, ProbeSolver::kDem);
  double worst = 0;
  int compared = 0;
  for (size_t d = 0; d < compare.size(); ++d) {
    size_t qd = 0;
    while (dirs[qd].label != compare[d].label) ++qd;
    for (size_t k = 0; k < na; ++k) {
      const ProbeRecord& q = qs.records[qd * na + k];
      const ProbeRecord& e = dem.records[d * na + k];
      if (e.status != "converged") continue;
      worst = std::max(worst, (e.deps - q.deps).norm() / q.deps.norm());
      ++compared;
    }
  }
  std::printf("  DEM on %zu directions: %d records compared, max |d deps|/|deps| %.3e, %.2f s\n", compare.size(),
              compared, worst, dem.seconds);
  EXPECT_EQ(compared, static_cast<int>(compare.size() * na));
  // Amplitudes up to 0.2 P: the explicit answer depends on its loading rate (ramp 2000 steps
  // per 0.02 P); measured up to 3.0 % (dem_iso, out-of-plane).
  EXPECT_LT(worst, 0.05);
}

// A stalled iteration is typically two or three weak disks whose global Newton steps overshoot
// into each other's kinks in turn (docs/performance.md, tenth session): when the residual has
// not halved in 4 iterations (stall_relax_ratio) the disks that carry it are relaxed by
// local Gauss–Seidel sweeps (stall_relax_sweeps). On the
// minimized packing's α = 210° path to 0.3 P (contacts found at converged iterates only),
// sub-steps stall: without the relaxation two of them are rejected and halved (148 Newton
// iterations); with it, none is (81). Both end at the same response up to friction's path dependence.
// Which sub-step stalls depends on the rounding of the whole path (the eleventh session's
// pattern reuse moved the stall of the α = 120° path to 0.2 P, the tenth session's case):
// over 4 corpus packings × 24 directions × bases 0.01 and 0.03 P, the relaxation was kept in
// 32 of 178 paths, with fewer iterations in 21 and more in 9 (docs/performance.md).
TEST(StallRelaxation, AStalledSubstepConvergesWhenItsResidualClusterIsRelaxed) {
  const State st = Packing("minimized_iso");
  const double a = 210 * M_PI / 180;
  const Vec3 dir(std::cos(a), std::sin(a), 0);
  const std::vector<double> amplitudes = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  auto run = [&](int sweeps) {
    QuasistaticOptions o;
    o.stall_relax_sweeps = sweeps;
    o.early_contact_check = 0;  // with it, the contacts of this path join earlier and it does not stall
    o.rebuild_forcing = 0;      // with the tight solve after rebuilds the path goes elsewhere
    const PathResult p = FollowStressPath(st, dir, 0.03, amplitudes, o);
    std::printf("  stall_relax_sweeps %d: %s; %d relaxations kept, %d Newton iterations, %d sub-steps rejected\n",
                sweeps, ToString(p.summary.status), p.summary.n_stall_relaxations, p.summary.iterations,
                p.summary.n_rejected_substeps);
    return p;
  };
  ASSERT_GT(QuasistaticOptions{}.stall_relax_sweeps, 0);
  const PathResult with = run(QuasistaticOptions{}.stall_relax_sweeps), without = run(0);
  ASSERT_TRUE(with.ok()) << with.summary.FullReport();
  ASSERT_TRUE(without.ok()) << without.summary.FullReport();
  EXPECT_GE(with.summary.n_stall_relaxations, 1);
  EXPECT_EQ(without.summary.n_stall_relaxations, 0);
  EXPECT_GE(without.summary.n_rejected_substeps, 1);
  EXPECT_EQ(with.summary.n_rejected_substeps, 0);
  EXPECT_LT(with.summary.iterations, without.summary.iterations);
  ASSERT_EQ(with.records.size(), without.records.size());
  double worst = 0;
  for (size_t k = 0; k < with.records.size(); ++k)
    worst = std::max(worst, (with.records[k].deps - without.records[k].deps).norm() / without.records[k].deps.norm());
  std::printf("  max |deps_with - deps_without| / |deps| = %.3e\n", worst);
  EXPECT_LT(worst, 1e-3);
}

std::vector<CorpusCase> Cases() {
  std::vector<CorpusCase> out;
  for (const char* p : {"dem_biaxial_q14", "no_history_q14", "minimized_iso", "minimized_biaxial_k1e4", "dem_iso"})
    for (const char* s : {"inplane", "outofplane", "shear"}) out.push_back({p, s});
  return out;
}

INSTANTIATE_TEST_SUITE_P(Packings, RobustnessCorpus, ::testing::ValuesIn(Cases()),
                         [](const auto& info) { return std::string(info.param.packing) + "_" + info.param.set; });

}  // namespace
}  // namespace granprobe
