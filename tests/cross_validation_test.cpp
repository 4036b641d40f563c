// Quasistatic against explicit DEM on the same states (300 disks, κ = 10³, μ = 0.3, the biaxial
// stops σ22/σ11 = 1.2 and 1.4 polished to 10⁻¹¹; tests/probe_fixture.h), docs/validation.md:
// - in-plane, out-of-plane and shear probes (12 amplitudes each) agree within kAgreement of
//   |δε⃗| when the DEM relaxes to 10⁻⁹ at every amplitude;
// - the explicit result moves towards the quasistatic one as its ramp is slowed, for any drag;
// - Newton against Ipopt within 10⁻⁶;
// - neutral probes: no sliding at the first amplitude in either engine, little plastic strain.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/protocols/dem_probe.h"
#include "src/protocols/probe.h"
#include "tests/probe_fixture.h"

namespace granprobe {
namespace {

using testing::ProbeTestState;

// The bound on |δε⃗_dem − δε⃗_qs| / |δε⃗_qs| (per record) established in docs/validation.md.
constexpr double kAgreement = 0.01;

ProbeRunSummary RunSet(const State& st, const std::string& set, ProbeSolver solver, double tol,
                    const std::vector<double>& amplitudes, std::int64_t ramp = 200, double drag = 0.2) {
  ProbeOptions o;
  o.solver = solver;
  o.tol = tol;
  o.amplitudes = amplitudes;
  o.dem.ramp_steps = ramp;
  o.dem.dem.drag = drag;
  return RunProbes(st, MakeProbeSet(set, StressVec3(st)), o);
}

std::vector<double> Range(int a, int b) {
  std::vector<double> v;
  for (int k = a; k <= b; ++k) v.push_back(k);
  return v;
}

struct Agreement {
  double max_rel = 0, median_rel = 0, max_plastic_rel = 0;
  int n = 0, sliding_qs = 0, sliding_dem = 0;
};

// Per record: |Δδε⃗|/|δε⃗_qs|; and, where the quasistatic plastic part is at least 5 % of |δε⃗|,
// |Δδε⃗ᴾ|/|δε⃗ᴾ_qs|.
Agreement Compare(const ProbeRunSummary& qs, const ProbeRunSummary& dem) {
  Agreement a;
  std::vector<double> rel;
  EXPECT_EQ(qs.records.size(), dem.records.size());
  for (size_t r = 0; r < std::min(qs.records.size(), dem.records.size()); ++r) {
    const ProbeRecord& q = qs.records[r];
    const ProbeRecord& d = dem.records[r];
    EXPECT_EQ(q.status, "converged") << q.label << " k " << q.k;
    EXPECT_EQ(d.status, "converged") << d.label << " k " << d.k;
    const double e = (d.deps - q.deps).norm() / q.deps.norm();
    rel.push_back(e);
    if (q.deps_p.norm() > 0.05 * q.deps.norm())
      a.max_plastic_rel = std::max(a.max_plastic_rel, (d.deps_p - q.deps_p).norm() / q.deps_p.norm());
    a.sliding_qs += q.n_sliding;
    a.sliding_dem += d.n_sliding;
  }
  a.n = static_cast<int>(rel.size());
  if (rel.empty()) return a;
  a.max_rel = *std::max_element(rel.begin(), rel.end());
  std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
  a.median_rel = rel[rel.size() / 2];
  return a;
}

struct SetCase {
  const char* set;
  double ratio;
};

class QuasistaticVsDem : public ::testing::TestWithParam<SetCase> {};

TEST_P(QuasistaticVsDem, AgreeWithinBound) {
  const SetCase c = GetParam();
  const State& st = ProbeTestState(c.ratio);
  const ProbeRunSummary qs = RunSet(st, c.set, ProbeSolver::kQuasistatic, 1e-10, Range(1, 12));
  const ProbeRunSummary dem = RunSet(st, c.set, ProbeSolver::kDem, 1e-9, Range(1, 12));
  ASSERT_TRUE(qs.ok()) << qs.BriefReport();
  ASSERT_TRUE(dem.ok()) << dem.BriefReport();
  const Agreement a = Compare(qs, dem);
  std::printf("  %s at %.1f: %d records, |d deps|/|deps| max %.3e median %.3e; plastic part max %.3e; "
              "sliding contacts (sum over records) qs %d dem %d; qs %.2f s, dem %.2f s\n",
              c.set, c.ratio, a.n, a.max_rel, a.median_rel, a.max_plastic_rel, a.sliding_qs, a.sliding_dem,
              qs.seconds, dem.seconds);
  EXPECT_LT(a.max_rel, kAgreement);
  EXPECT_GT(a.sliding_qs, 0);  // the comparison covers sliding, not only the elastic response
}

INSTANTIATE_TEST_SUITE_P(Sets, QuasistaticVsDem,
                         ::testing::Values(SetCase{"inplane", 1.4}, SetCase{"outofplane", 1.4},
                                           SetCase{"shear", 1.4}, SetCase{"inplane", 1.2}),
                         [](const auto& info) {
                           return std::string(info.param.set) + (info.param.ratio < 1.3 ? "_q12" : "_q14");
                         });

// The explicit path is quasistatic only in the limit of a slow ramp: its deviation from the
// quasistatic path must shrink as the ramp is slowed, whatever the drag.
TEST(CrossValidation, ExplicitConvergesToQuasistaticAsRampSlows) {
  const State& st = ProbeTestState(1.4);
  const Vec3 dir = Vec3(std::cos(2.0944), std::sin(2.0944), 0.0);  // α = 120°: unloading σ11, loading σ22
  const double base = 2.0 * std::sqrt(2.0) * 1e-3;
  const std::vector<double> amps = {4, 8, 12};
  QuasistaticOptions q;
  q.tol = 1e-10;
  const PathResult ref = FollowStressPath(st, dir, base, amps, q);
  ASSERT_TRUE(ref.ok()) << ref.summary.BriefReport();
  const double e_ref = ref.records.back().deps.norm();
  std::printf("  quasistatic: |deps| %.6e at k = 12, %zu contacts slid\n", e_ref, ref.records.back().slips.size());
  for (double drag : {0.05, 0.2, 1.0}) {
    std::vector<double> err;
    for (std::int64_t ramp : {0, 100, 1000, 10000}) {
      DemProbeOptions o;
      o.tol = 1e-9;
      o.ramp_steps = ramp;
      o.dem.drag = drag;
      o.keep_states = false;
      const PathResult p = FollowStressPathDem(st, dir, base, amps, o);
      ASSERT_TRUE(p.ok()) << p.summary.message;
      double e = 0;
      for (size_t r = 0; r < amps.size(); ++r)
        e = std::max(e, (p.records[r].deps - ref.records[r].deps).norm() / ref.records[r].deps.norm());
      err.push_back(e);
      std::printf("  drag %.2f ramp %6lld steps/base: max |d deps|/|deps| = %.3e (%d steps)\n", drag,
                  static_cast<long long>(ramp), e, p.summary.iterations);
    }
    EXPECT_LT(err.back(), err.front()) << "drag " << drag;
    EXPECT_LT(err.back(), 0.5 * kAgreement) << "drag " << drag;
  }
}

// Newton and the independent Ipopt formulation of the same step agree within 10⁻⁶ (relative).
TEST(CrossValidation, NewtonAgreesWithIpopt) {
  const State& st = ProbeTestState(1.2);
  const Vec3 sigma0 = StressVec3(st);
  const double base = 2.0 * std::sqrt(2.0) * 1e-3;
  QuasistaticOptions q;
  q.tol = 1e-10;
  for (const Vec3& dir : {Vec3(1, 0, 0), Vec3(-0.5, 0.8660254, 0), Vec3(0, 0, 1), Vec3(0.7071, 0, 0.7071)}) {
    const StepControl c = StressStep(sigma0 + 2.0 * base * dir.normalized());
    const StepResult n = SolveStep(st, c, q);
    const StepResult i = SolveStepIpopt(st, c, q);
    ASSERT_TRUE(n.summary.ok()) << n.summary.BriefReport();
    ASSERT_TRUE(i.summary.ok()) << i.summary.BriefReport();
    const double rel = (i.strain - n.strain).norm() / n.strain.norm();
    std::printf("  dir (%.3f, %.3f, %.3f): |deps| %.6e, Newton vs Ipopt %.3e\n", dir[0], dir[1], dir[2],
                n.strain.norm(), rel);
    EXPECT_LT(rel, 1e-6);
  }
}

// δσ⃗ ∝ σ⃗₀ (neutral): no contact slides at the first amplitude in either engine, while a
// loading direction (α = 120°) of the same amplitude already slides; over the 12 amplitudes the
// neutral plastic strain stays a small fraction of |δε⃗| (the force increments of a packing
// with a friction history are not exactly proportional to its forces, so a few contacts near
// the Coulomb limit do slide at the larger amplitudes: docs/validation.md).
TEST(CrossValidation, NeutralProbesDoNotSlide) {
  const State& st = ProbeTestState(1.4);
  const auto amps = Range(1, 12);
  const ProbeRunSummary qs = RunSet(st, "neutral", ProbeSolver::kQuasistatic, 1e-10, amps);
  const ProbeRunSummary dem = RunSet(st, "neutral", ProbeSolver::kDem, 1e-9, amps);
  ProbeOptions o;
  o.tol = 1e-10;
  o.amplitudes = amps;
  const ProbeRunSummary loading = RunProbes(st, {{"a120", Vec3(-0.5, std::sqrt(0.75), 0)}}, o);
  ASSERT_TRUE(qs.ok() && dem.ok() && loading.ok());
  ASSERT_EQ(qs.records.size(), 24u);
  ASSERT_EQ(dem.records.size(), 24u);
  double neutral_plastic = 0;
  for (size_t r = 0; r < qs.records.size(); ++r) {
    const ProbeRecord& q = qs.records[r];
    const ProbeRecord& d = dem.records[r];
    if (q.k == 1 || q.k == 12)
      std::printf("  %s k %2.0f: sliding qs %d dem %d, |deps_p|/|deps| qs %.2e dem %.2e\n", q.label.c_str(), q.k,
                  q.n_sliding, d.n_sliding, q.deps_p.norm() / q.deps.norm(), d.deps_p.norm() / d.deps.norm());
    if (q.k == 1) {
      EXPECT_EQ(q.n_sliding, 0) << q.label;
      EXPECT_EQ(d.n_sliding, 0) << d.label;
    }
    EXPECT_EQ(q.n_sliding, d.n_sliding) << q.label << " k " << q.k;  // the same contacts slide in both
    neutral_plastic = std::max(neutral_plastic, q.deps_p.norm() / q.deps.norm());
  }
  const ProbeRecord& l1 = loading.records.front();
  const ProbeRecord& l12 = loading.records.back();
  std::printf("  a120 k 1: sliding %d; k 12: sliding %d, |deps_p|/|deps| %.2e; neutral max |deps_p|/|deps| %.2e\n",
              l1.n_sliding, l12.n_sliding, l12.deps_p.norm() / l12.deps.norm(), neutral_plastic);
  EXPECT_GT(l1.n_sliding, 0);
  EXPECT_LT(neutral_plastic, 0.03);
  EXPECT_GT(l12.deps_p.norm() / l12.deps.norm(), 10 * neutral_plastic);
}

}  // namespace
}  // namespace granprobe
