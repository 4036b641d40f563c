// The estimators of src/analysis on synthetic probe records generated from a known
// non-associated elastoplastic law (docs/analysis.md, "Tests"): elastic moduli C, a yield
// normal α_NYC, a flow direction α_PFD, a plastic modulus C_P, shear plastic moduli per sign,
// with and without noise and sublinearity. Each bound is derived in the test from the noise
// level and printed with the numbers it compares.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <random>

#include "src/analysis/point_analysis.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

constexpr double kRad = std::numbers::pi / 180;

// The synthetic law, stresses in P, κ = K_N/P.
struct Law {
  double kappa = 1e4;
  Mat3 C_kn = (Mat3() << 0.83, 0.10, 0, 0.10, 0.82, 0, 0, 0, 0.72).finished();  // K_N
  double alpha_nyc = 150.0, alpha_pfd = 139.0;
  double cp = 0.5;                          // K_N
  double shear_pos = 3.0, shear_neg = 2.8;  // K_N
  double shear_inplane = 0.2;  // |in-plane δε⃗ᴾ| of a shear probe / |δε3ᴾ|, along α_PFD
  double sublinear = 0;        // plastic strain × k/(k + sublinear)
  double noise = 0;            // standard deviation of each strain component (raw)
  Mat3 C() const { return C_kn * kappa; }

  Vec3 Plastic(const Vec3& dsig, double k) const {
    const Vec3 nc(std::cos(alpha_nyc * kRad), std::sin(alpha_nyc * kRad), 0);
    const Vec3 u(std::cos(alpha_pfd * kRad), std::sin(alpha_pfd * kRad), 0);
    const double f = k / (k + sublinear);
    Vec3 p = f * std::max(0.0, nc.dot(dsig)) / (cp * kappa) * u;
    const double s3 = dsig[2];
    const double e3 = s3 > 0 ? s3 / (shear_pos * kappa) : s3 / (shear_neg * kappa);
    p += f * Vec3(0, 0, e3) + f * shear_inplane * std::abs(e3) * u;
    return p;
  }
};

// Records of the inplane (12), outofplane (16) and shear (2) sets, amplitudes k = 1…12.
ProbeData MakeRecords(const Law& law, const std::vector<double>& ks, unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  ProbeData data;
  const double base = 2 * std::numbers::sqrt2 * 1e-3;
  auto add = [&](const std::string& set, const std::string& label, int dir, const Vec3& unit) {
    for (double k : ks) {
      AnalysisRecord a;
      a.set = set;
      a.kind = ClassifyProbe(set, label, unit);
      ProbeRecord& r = a.probe;
      r.state = "q";
      r.solver = "synthetic";
      r.direction = dir;
      r.label = label;
      r.k = k;
      r.status = "converged";
      r.dsig = k * base * unit;
      r.deps = law.C().lu().solve(r.dsig) + law.Plastic(r.dsig, k);
      for (int c = 0; c < 3; ++c) r.deps[c] += law.noise * gauss(rng);
      r.deps_e = r.deps_p = Vec3::Constant(std::nan(""));
      data.records.push_back(a);
    }
  };
  for (int d = 0; d < 12; ++d)
    add("inplane", "a", d, Vec3(std::cos(30 * d * kRad), std::sin(30 * d * kRad), 0));
  for (int d = 0; d < 16; ++d) {
    const double a = 45 * (d / 2) * kRad, s = d % 2 == 0 ? 1 : -1;
    add("outofplane", "o", d, Vec3(std::cos(a), std::sin(a), s) / std::numbers::sqrt2);
  }
  add("shear", "shear+", 0, Vec3(0, 0, 1));
  add("shear", "shear-", 1, Vec3(0, 0, -1));
  AssignPaths(data);
  return data;
}

PointAnalysis Analyze(const ProbeData& data, const Law& law) {
  std::vector<int> all(data.records.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  PointInput in;
  in.state_id = "q";
  in.stress0 = Vec3(1.0, 1.6, 0.0);
  in.kappa = law.kappa;
  in.C = law.C();
  return AnalyzePoint(data, all, in);
}

std::vector<double> OneToTwelve() {
  std::vector<double> k;
  for (int i = 1; i <= 12; ++i) k.push_back(i);
  return k;
}

TEST(FlowRule, CollinearIncrementsGiveTheirDirectionAndNoSpread) {
  std::vector<Eigen::Vector2d> v;
  for (double m : {0.3, 1.0, 2.0, 5.0})
    v.emplace_back(m * std::cos(139 * kRad), m * std::sin(139 * kRad));
  const FlowRuleEstimate e = EstimateFlowRule(v);
  EXPECT_NEAR(e.alpha_pfd, 139.0, 1e-9);
  EXPECT_NEAR(e.spread, 0.0, 1e-9);
  EXPECT_NEAR(e.collinearity, 1.0, 1e-12);
  EXPECT_EQ(e.n_records, 4);
}

TEST(FlowRule, SpreadIsTheWeightedRmsDeviation) {
  // Two equal increments at ±5° about 30°: axis 30°, spread 5°.
  std::vector<Eigen::Vector2d> v{{std::cos(25 * kRad), std::sin(25 * kRad)},
                                 {std::cos(35 * kRad), std::sin(35 * kRad)}};
  const FlowRuleEstimate e = EstimateFlowRule(v);
  EXPECT_NEAR(e.alpha_pfd, 30.0, 1e-9);
  EXPECT_NEAR(e.spread, 5.0, 1e-9);
  EXPECT_THROW(EstimateFlowRule({Eigen::Vector2d::Zero()}), InputError);
}

TEST(YieldFit, ExactCosineLawIsRecoveredExactly) {
  for (double alpha0 : {150.0, 359.7, 12.34}) {
    std::vector<YieldSample> s;
    for (int d = 0; d < 12; ++d) {
      const double a = 30 * d;
      s.push_back({a, 2.5e-4 * std::max(0.0, std::cos((a - alpha0) * kRad)), 0});
    }
    const YieldFit f = FitYieldNormal(s);
    std::printf("  alpha0 %.4f: fitted %.10f, A %.12g, residual %.3g\n", alpha0, f.alpha_nyc,
                f.amplitude[0], f.relative_residual);
    EXPECT_NEAR(DegreesDifference(f.alpha_nyc, alpha0), 0.0, 1e-6);
    EXPECT_NEAR(f.amplitude[0] / 2.5e-4, 1.0, 1e-9);
    EXPECT_LT(f.relative_residual, 1e-6);
  }
}

TEST(YieldFit, RefusesTooFewDirections) {
  std::vector<YieldSample> s{{0, 1, 0}, {90, 0.5, 0}};
  try {
    FitYieldNormal(s);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("at least 3"), std::string::npos) << e.what();
  }
}

TEST(PlasticModulus, ExactLinearLawAndUnloadingRecords) {
  const double kappa = 1e4, cp = 0.4;
  std::vector<double> x{-2e-3, -1e-3, 1e-3, 2e-3, 3e-3}, y;
  for (double xi : x) y.push_back(std::max(xi, 0.0) / (cp * kappa));
  const OriginFit f = FitThroughOrigin(x, y, kappa);
  EXPECT_NEAR(f.modulus / cp, 1.0, 1e-12);
  EXPECT_EQ(f.n_loading, 3);
  EXPECT_EQ(f.n_records, 5);
  EXPECT_LT(f.relative_residual, 1e-12);
  EXPECT_THROW(FitThroughOrigin({-1.0}, {0.0}, kappa), InputError);
}

TEST(Fabric, NormalizationIsTheCoordinationNumber) {
  // Any angles: the angular average is 2·count/N.
  const AngularDistribution d = OrientationDistribution({10, 20, 95, 170, 181}, {}, 4.0, 18);
  double mean = 0;
  for (double v : d.value) mean += v / d.value.size();
  EXPECT_NEAR(mean, 2.0 * 5 / 4.0, 1e-12);
  EXPECT_NEAR(d.average, 2.5, 1e-12);
  EXPECT_NEAR(d.value[0], 2.0 * 1 / 4.0 * 18, 1e-12);  // 181° is 1°: bin [0°, 10°)
  EXPECT_NEAR(d.value[1], 2.0 * 1 / 4.0 * 18, 1e-12);  // 10°: bin [10°, 20°)
  // A state: the contact fabric averages to z_backbone.
  Parameters p;
  const State hex = testing::HexagonalLattice(8, 8, 0.5, 1e-3, p);
  const ContactFabric f = ComputeContactFabric(hex, 18);
  const Coordination z = ComputeCoordination(hex, FindRattlers(hex));
  std::printf("  hexagonal lattice: fabric average %.12f, z_backbone %.12f, a2 %.3g\n",
              f.fabric.average, z.z_backbone, f.fabric.a2);
  EXPECT_NEAR(f.fabric.average, z.z_backbone, 1e-12);
  EXPECT_NEAR(f.fabric.average, 6.0, 1e-12);
  EXPECT_LT(f.fabric.a2, 1e-9);  // six-fold symmetry: no second harmonic
  // Normals at 0°, 60°, 120° (each bin edge may take them on either side).
  double peaks = 0;
  for (int b : {17, 0, 5, 6, 11, 12}) peaks += f.fabric.value[b];
  EXPECT_NEAR(peaks, 6.0 * 18, 1e-9);
}

TEST(AnalyzePoint, RecoversTheExactLaw) {
  const Law law;
  const ProbeData data = MakeRecords(law, OneToTwelve());
  const PointAnalysis p = Analyze(data, law);
  std::printf(
      "  NYC %.9f PFD %.9f (spread %.3g) C_P %.12f shear %.12f %.12f superposition %.3g coupling "
      "%.3g\n",
      p.yield.alpha_nyc, p.flow.alpha_pfd, p.flow.spread, p.cp.modulus,
      p.shear_positive.fit.modulus, p.shear_negative.fit.modulus,
      p.superposition.stats.relative_error, p.coupling_shear.rms_deviation);
  EXPECT_NEAR(DegreesDifference(p.yield.alpha_nyc, law.alpha_nyc), 0, 1e-6);
  EXPECT_NEAR(DegreesDifference(p.flow.alpha_pfd, law.alpha_pfd), 0, 1e-6);
  EXPECT_LT(p.flow.spread, 1e-6);
  EXPECT_NEAR(p.cp.modulus / law.cp, 1, 1e-9);
  EXPECT_NEAR(p.cp_exponent, 1, 1e-9);
  for (const AmplitudeResult& a : p.amplitudes)
    EXPECT_NEAR(a.cp.modulus / law.cp, 1, 1e-9) << "k = " << a.k;
  EXPECT_NEAR(p.shear_positive.fit.modulus / law.shear_pos, 1, 1e-9);
  EXPECT_NEAR(p.shear_negative.fit.modulus / law.shear_neg, 1, 1e-9);
  EXPECT_NEAR(p.shear_positive.inplane_ratio, law.shear_inplane, 1e-9);
  EXPECT_LT(p.coupling_shear.rms_deviation, 1e-6);
  // Out-of-plane probes: in-plane plastic strain from δσ̂ and from |δσ3|, both along α_PFD.
  EXPECT_LT(p.coupling_outofplane.rms_deviation, 1e-6);
  ASSERT_TRUE(p.superposition.present);
  EXPECT_EQ(p.superposition.stats.n_records, 16 * 12);
  EXPECT_LT(p.superposition.stats.relative_error, 1e-9);
  EXPECT_LT(p.superposition.stats.plastic_relative_error, 1e-9);
  EXPECT_NEAR(p.deps_max / (12 * 2 * std::numbers::sqrt2 * 1e-3 / (law.cp * law.kappa)), 1, 1e-9);
  EXPECT_NEAR(p.alpha_ld, std::atan2(1.6, 1.0) / kRad, 1e-12);
}

TEST(AnalyzePoint, SublinearityShowsInThePerAmplitudeModuli) {
  Law law;
  law.sublinear = 1.0;  // plastic strain × k/(k+1): C_P(k) = C_P·(k+1)/k
  const ProbeData data = MakeRecords(law, OneToTwelve());
  const PointAnalysis p = Analyze(data, law);
  for (const AmplitudeResult& a : p.amplitudes)
    EXPECT_NEAR(a.cp.modulus / (law.cp * (a.k + 1) / a.k), 1, 1e-9) << "k = " << a.k;
  // The overall slope is a Σx²-weighted mean of the per-amplitude compliances k/(k+1)/C_P.
  double num = 0, den = 0;
  for (int k = 1; k <= 12; ++k) num += k * k * (k / (k + 1.0)), den += k * k;
  EXPECT_NEAR(p.cp.modulus / (law.cp * den / num), 1, 1e-9);
  EXPECT_NEAR(p.amplitudes.front().cp.modulus / p.cp.modulus, 2.0 * num / den, 1e-9);
  EXPECT_GT(p.cp_exponent, 1.0);
  // Angles are unaffected by a factor common to all directions.
  EXPECT_NEAR(DegreesDifference(p.yield.alpha_nyc, law.alpha_nyc), 0, 1e-6);
  EXPECT_NEAR(DegreesDifference(p.flow.alpha_pfd, law.alpha_pfd), 0, 1e-6);
}

TEST(AnalyzePoint, NoisyRecordsWithinDerivedBounds) {
  Law law;
  // Noise: 3 % of the smallest peak plastic strain (k = 1) on every strain component.
  const double base = 2 * std::numbers::sqrt2 * 1e-3;
  const double e1 = base / (law.cp * law.kappa);
  law.noise = 0.03 * e1;
  const ProbeData data = MakeRecords(law, OneToTwelve(), 11);
  const PointAnalysis p = Analyze(data, law);
  // C_P: slope s = Σxy/Σx², σ_s = σ_y/√Σx² over the loading records; |δε⃗ᴾ| of a noisy vector
  // has σ_y ≈ noise. Bound 4σ (plus the bias noise²·n/(2|v|) of the norm, < 1 % here).
  double sxx = 0;
  for (const RecordResult& r : p.results)
    if (r.dsig_hat > 0) sxx += r.dsig_hat * r.dsig_hat;
  const double slope = 1 / (law.cp * law.kappa);
  const double bound_cp = 4 * law.noise / std::sqrt(sxx) / slope + 0.01;
  std::printf("  C_P %.6f (true %.3f, bound %.4f relative, reported uncertainty %.3g)\n",
              p.cp.modulus, law.cp, bound_cp, p.cp.modulus_uncertainty);
  EXPECT_NEAR(p.cp.modulus / law.cp, 1, bound_cp);
  EXPECT_NEAR(p.cp.modulus, law.cp, 4 * p.cp.modulus_uncertainty + 0.01 * law.cp);
  // α_NYC: the fitted uncertainty (Gauss–Newton) must cover the error at 4σ.
  std::printf("  alpha_NYC %.4f +- %.4f (true %.1f)\n", p.yield.alpha_nyc,
              p.yield.alpha_uncertainty, law.alpha_nyc);
  EXPECT_LT(std::abs(DegreesDifference(p.yield.alpha_nyc, law.alpha_nyc)),
            4 * p.yield.alpha_uncertainty + 1e-3);
  EXPECT_LT(p.yield.alpha_uncertainty, 1.0);
  // α_PFD: to first order the principal axis of Σ v·vᵀ turns by Σ L_i·n⊥_i / Σ L_i² (n⊥ the
  // noise across the axis, σ each): σ_θ = σ/√(Σ L²) over the increments used; bound 4σ_θ.
  double sll = 0;
  for (size_t i = 0; i < p.records.size(); ++i)
    if (data.records[p.records[i]].kind == ProbeKind::kInPlane) {
      const double l = p.results[i].deps_p.head<2>().norm();
      if (l > 0.05 * 12 * e1) sll += l * l;
    }
  const double bound_pfd = 4 * law.noise / std::sqrt(sll) / kRad;
  std::printf("  alpha_PFD %.4f (true %.1f, bound %.4f), spread %.3f\n", p.flow.alpha_pfd,
              law.alpha_pfd, bound_pfd, p.flow.spread);
  EXPECT_LT(std::abs(DegreesDifference(p.flow.alpha_pfd, law.alpha_pfd)), bound_pfd);
  // Shear moduli: same argument with x = |δσ3|.
  double s33 = 0;
  for (int k = 1; k <= 12; ++k) s33 += std::pow(k * base, 2);
  for (const auto& [b, truth] :
       {std::pair{&p.shear_positive, law.shear_pos}, {&p.shear_negative, law.shear_neg}}) {
    const double bound = 4 * law.noise / std::sqrt(s33) * truth * law.kappa;
    std::printf("  shear modulus %.4f (true %.2f, bound %.4f relative)\n", b->fit.modulus, truth,
                bound);
    EXPECT_NEAR(b->fit.modulus / truth, 1, bound);
  }
}

TEST(AnalyzePoint, FailedRecordsAreLeftOutAndTheCompleteAmplitudesFitted) {
  Law law;
  law.sublinear = 1.0;
  ProbeData data = MakeRecords(law, OneToTwelve());
  // Direction 5 (150°, the most plastic) fails from k = 6 on, as near failure.
  for (AnalysisRecord& a : data.records)
    if (a.kind == ProbeKind::kInPlane && a.probe.direction == 5 && a.probe.k >= 6)
      a.converged = false;
  const PointAnalysis p = Analyze(data, law);
  EXPECT_EQ(p.n_failed, 7);
  EXPECT_EQ(p.n_inplane_directions, 12);
  EXPECT_EQ(p.k_complete, 5);
  EXPECT_EQ(p.amplitudes[5].n_directions, 11);
  // The complete fit sees k = 1…5 only: Σx² weights k², compliance k/(k+1).
  double num = 0, den = 0;
  for (int k = 1; k <= 5; ++k) num += k * k * (k / (k + 1.0)), den += k * k;
  EXPECT_NEAR(p.cp_complete.modulus / (law.cp * den / num), 1, 1e-9);
  EXPECT_EQ(p.cp_complete.n_records, 12 * 5);
}

TEST(AnalyzePoint, RefusesTooFewDirections) {
  const Law law;
  ProbeData data = MakeRecords(law, {1, 2});
  // Keep in-plane directions 0, 1, 2 only.
  std::vector<int> keep;
  for (int i = 0; i < static_cast<int>(data.records.size()); ++i)
    if (data.records[i].kind != ProbeKind::kInPlane || data.records[i].probe.direction < 3)
      keep.push_back(i);
  PointInput in;
  in.state_id = "q";
  in.stress0 = Vec3(1, 1.4, 0);
  in.kappa = law.kappa;
  in.C = law.C();
  try {
    AnalyzePoint(data, keep, in);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cover 3 directions"), std::string::npos) << e.what();
  }
}

TEST(ProbeRecords, RepeatedDirectionIndicesAcrossSetsAreDistinctPaths) {
  ProbeData data;
  auto rec = [&](const std::string& label, int dir, double k, const Vec3& dsig, int n_sliding) {
    AnalysisRecord a;
    a.probe.state = "q";
    a.probe.solver = "quasistatic";
    a.probe.label = label;
    a.probe.direction = dir;
    a.probe.k = k;
    a.probe.dsig = dsig;
    a.probe.n_sliding = n_sliding;
    a.kind = ClassifyProbe("", label, dsig);
    a.set = ToString(a.kind);
    data.records.push_back(a);
  };
  rec("a000", 0, 1, {1, 0, 0}, 1);
  rec("a000", 0, 2, {2, 0, 0}, 2);
  rec("a030", 1, 1, {0.8, 0.6, 0}, 1);
  rec("shear+", 0, 1, {0, 0, 1}, 1);
  AssignPaths(data);
  ASSERT_EQ(data.paths.size(), 3u);
  EXPECT_EQ(data.paths[0].set, "inplane");
  EXPECT_EQ(data.paths[2].set, "shear");
  // Sliding rows as a table of the sets one after the other: direction 0 of the in-plane set,
  // direction 1, then direction 0 of the shear set.
  std::vector<SlidingRecord> rows(5);
  for (auto& r : rows) r.state = "q", r.direction = 0;
  rows[0].k = 1, rows[1].k = 2, rows[2].k = 2, rows[3].k = 1, rows[4].k = 1;
  rows[3].direction = 1;
  AttachSliding(data, 0, rows);
  ASSERT_EQ(data.sliding_record.size(), 5u);
  EXPECT_EQ(data.sliding_record, (std::vector<int>{0, 1, 1, 2, 3}));
  EXPECT_TRUE(data.warnings.empty());
  // A repeated amplitude within one path is refused.
  rec("a000", 0, 2, {2, 0, 0}, 0);
  EXPECT_THROW(AssignPaths(data), InputError);
}

// The analysis keeps only the sliding rows its fabric uses (each path's largest converged
// amplitude), streamed from the table; the other rows are still matched and checked.
TEST(ProbeRecords, FabricRowsAreKeptFromAStreamedTable) {
  ProbeData data;
  auto rec = [&](int dir, double k, int n_sliding, bool converged) {
    AnalysisRecord a;
    a.probe.state = "q";
    a.probe.solver = "quasistatic";
    a.probe.label = dir == 0 ? "a000" : "a090";
    a.probe.direction = dir;
    a.probe.k = k;
    a.probe.dsig = dir == 0 ? Vec3(k, 0, 0) : Vec3(0, k, 0);
    a.probe.n_sliding = n_sliding;
    a.kind = ProbeKind::kInPlane;
    a.set = "inplane";
    a.converged = converged;
    data.records.push_back(a);
  };
  rec(0, 1, 1, true);   // record 0
  rec(0, 2, 2, true);   // record 1: a000's largest converged amplitude
  rec(1, 1, 1, true);   // record 2: a090's largest converged amplitude
  rec(1, 2, 3, false);  // record 3: not converged
  AssignPaths(data);
  std::vector<SlidingRecord> rows;
  auto row = [&](int dir, double k, int i) {
    SlidingRecord r;
    r.state = "q", r.direction = dir, r.k = k, r.i = i, r.j = i + 1;
    r.normal_angle = 10.0 * i, r.slip = 1e-6 * i, r.fn = 0.5;
    rows.push_back(r);
  };
  row(0, 1, 0), row(0, 2, 1), row(0, 2, 2), row(1, 1, 3), row(1, 2, 4), row(1, 2, 5), row(1, 2, 6);
  row(1, 3, 7);  // an amplitude without a record

  ProbeData all = data;
  AttachSliding(all, 0, rows, SlidingRows::kAll);
  EXPECT_EQ(all.sliding_record, (std::vector<int>{0, 1, 1, 2, 3, 3, 3}));

  const std::string path = testing::TempDir("analysis_sliding") + "/p.sliding.csv";
  WriteSlidingTable(path, rows);
  ProbeData fabric = data;
  AttachSlidingTable(fabric, 0, path, SlidingRows::kFabric);
  EXPECT_EQ(fabric.sliding_record, (std::vector<int>{1, 1, 2}));
  ASSERT_EQ(fabric.sliding.size(), 3u);
  EXPECT_EQ(fabric.sliding[0].i, 1);
  EXPECT_EQ(fabric.sliding[2].i, 3);
  EXPECT_DOUBLE_EQ(fabric.sliding[2].normal_angle, 30.0);
  EXPECT_DOUBLE_EQ(fabric.sliding[2].slip, 3e-6);
  // The unmatched row is reported either way; the rows only left out are not.
  ASSERT_EQ(all.warnings.size(), 1u);
  EXPECT_EQ(fabric.warnings, all.warnings);
  EXPECT_NE(fabric.warnings[0].find("1 sliding rows of table 1 match no probe record"), std::string::npos)
      << fabric.warnings[0];

  // A corrupt line of the streamed table is named.
  {
    std::ofstream f(path, std::ios::app);
    f << "q,1,3,8,nine,0,0,0\n";
  }
  ProbeData bad = data;
  try {
    AttachSlidingTable(bad, 0, path, SlidingRows::kFabric);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("p.sliding.csv:10: column 5 is not a number"), std::string::npos) << e.what();
  }
}

TEST(ProbeRecords, MissingColumnIsNamed) {
  const std::string dir = testing::TempDir("analysis_records");
  const std::string path = dir + "/p.csv";
  {
    std::ofstream f(path);
    f << "state,direction,k,dsig1,dsig2,dsig3,deps1,deps3\nq,0,1,1,0,0,1e-4,0\n";
  }
  try {
    ReadProbeRecords(path, 0);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing column 'deps2'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace granprobe
