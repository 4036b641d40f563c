#include "src/analysis/point_analysis.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include "src/model/error.h"

namespace granprobe {

namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Eigen::Vector2d InPlane(const Vec3& v) { return {v[0], v[1]}; }

// Local indices (into PointAnalysis::records) of the converged records of one kind.
std::vector<int> OfKind(const ProbeData& data, const PointAnalysis& pa, ProbeKind kind) {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(pa.records.size()); ++i) {
    const AnalysisRecord& a = data.records[pa.records[i]];
    if (a.kind == kind && a.converged) out.push_back(i);
  }
  return out;
}

// δε⃗ᴱ = C⁻¹δσ⃗ from the state's moduli, δε⃗ᴾ = δε⃗ − δε⃗ᴱ, checked against the table.
void Decompose(const ProbeData& data, const Mat3& c_p_units, PointAnalysis& pa) {
  const auto lu = c_p_units.lu();
  double worst = 0, scale = 0;
  pa.results.resize(pa.records.size());
  for (size_t i = 0; i < pa.records.size(); ++i) {
    const ProbeRecord& r = data.records[pa.records[i]].probe;
    RecordResult& out = pa.results[i];
    out.deps_e = lu.solve(r.dsig);
    out.deps_p = r.deps - out.deps_e;
    scale = std::max(scale, out.deps_e.cwiseAbs().maxCoeff());
    if (r.deps_e.allFinite())
      worst = std::max(worst, (r.deps_e - out.deps_e).cwiseAbs().maxCoeff());
  }
  pa.elastic_check = scale > 0 ? worst / scale : 0;
}

void FitInPlane(const ProbeData& data, const PointAnalysisOptions& o, PointAnalysis& pa) {
  const std::vector<int> in = OfKind(data, pa, ProbeKind::kInPlane);
  Require(!in.empty(), "state " + pa.state +
                           ": no converged in-plane probe record; the flow rule, yield normal "
                           "and C_P need the inplane set");
  // Amplitude groups by k.
  std::map<double, std::vector<int>> by_k;
  for (int i : in) by_k[data.records[pa.records[i]].probe.k].push_back(i);
  for (const auto& [k, list] : by_k) {
    std::set<long> dirs;
    for (int i : list) {
      const Vec3& s = data.records[pa.records[i]].probe.dsig;
      dirs.insert(std::lround(WrapDegrees(std::atan2(s[1], s[0]) * kDeg) * 1e3));
    }
    Require(static_cast<int>(dirs.size()) >= o.min_directions,
            "state " + pa.state + ": the in-plane probes at k = " + std::to_string(k) + " cover " +
                std::to_string(dirs.size()) + " directions; the yield-normal fit needs at least " +
                std::to_string(o.min_directions));
  }
  // Flow rule from every in-plane plastic increment.
  std::vector<Eigen::Vector2d> plastic;
  for (int i : in) plastic.push_back(InPlane(pa.results[i].deps_p));
  pa.flow = EstimateFlowRule(plastic, o.flow_min_fraction);
  // Yield normal: overall (one A per amplitude) and per amplitude.
  std::vector<YieldSample> all;
  int g = 0;
  for (const auto& [k, list] : by_k) {
    std::vector<YieldSample> one;
    for (int i : list) {
      const Vec3& s = data.records[pa.records[i]].probe.dsig;
      const YieldSample y{std::atan2(s[1], s[0]) * kDeg, pa.results[i].deps_p.norm(), g};
      all.push_back(y);
      one.push_back({y.alpha, y.magnitude, 0});
    }
    AmplitudeResult a;
    a.k = k;
    a.dsig = data.records[pa.records[list.front()]].probe.dsig.norm();
    a.yield = FitYieldNormal(one);
    pa.amplitudes.push_back(a);
    ++g;
  }
  pa.yield = FitYieldNormal(all);
  pa.deps_max = pa.yield.amplitude.back();
  // C_P with N_C = (cos α_NYC, sin α_NYC, 0).
  const double a = pa.yield.alpha_nyc / kDeg;
  const Vec3 nc(std::cos(a), std::sin(a), 0.0);
  for (size_t i = 0; i < pa.records.size(); ++i)
    pa.results[i].dsig_hat = nc.dot(data.records[pa.records[i]].probe.dsig);
  std::vector<double> x, y;
  for (int i : in) x.push_back(pa.results[i].dsig_hat), y.push_back(pa.results[i].deps_p.norm());
  pa.cp = FitThroughOrigin(x, y, pa.kappa);
  g = 0;
  for (const auto& [k, list] : by_k) {
    std::vector<double> xk, yk;
    for (int i : list)
      xk.push_back(pa.results[i].dsig_hat), yk.push_back(pa.results[i].deps_p.norm());
    pa.amplitudes[g++].cp = FitThroughOrigin(xk, yk, pa.kappa);
  }
  // δε_MAX(|δσ⃗|) ∝ |δσ⃗|^exponent: least squares in log–log.
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t j = 0; j < pa.amplitudes.size(); ++j) {
    const double am = pa.yield.amplitude[j];
    if (!(am > 0)) continue;
    const double lx = std::log(pa.amplitudes[j].dsig), ly = std::log(am);
    n += 1, sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly;
  }
  pa.cp_exponent =
      n >= 2 && n * sxx - sx * sx > 0 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : kNaN;
  // Amplitudes at which every in-plane direction converged, from the smallest on.
  for (AmplitudeResult& r : pa.amplitudes) r.n_directions = static_cast<int>(by_k[r.k].size());
  for (const AmplitudeResult& r : pa.amplitudes) {
    if (r.n_directions < pa.n_inplane_directions) break;
    pa.k_complete = r.k;
  }
  if (pa.k_complete > 0) {
    std::vector<double> xc, yc;
    for (int i : in)
      if (data.records[pa.records[i]].probe.k <= pa.k_complete)
        xc.push_back(pa.results[i].dsig_hat), yc.push_back(pa.results[i].deps_p.norm());
    pa.cp_complete = FitThroughOrigin(xc, yc, pa.kappa);
  }
}

void FitShear(const ProbeData& data, PointAnalysis& pa) {
  const std::vector<int> sh = OfKind(data, pa, ProbeKind::kShear);
  for (int sign : {+1, -1}) {
    ShearBranch& b = sign > 0 ? pa.shear_positive : pa.shear_negative;
    std::vector<std::pair<double, int>> list;
    for (int i : sh) {
      const double s3 = data.records[pa.records[i]].probe.dsig[2];
      if (s3 * sign > 0) list.emplace_back(std::abs(s3), i);
    }
    if (list.empty()) continue;
    std::sort(list.begin(), list.end());
    b.present = true;
    for (auto [s3, i] : list) {
      b.dsig3.push_back(s3);
      b.deps_p3.push_back(sign * pa.results[i].deps_p[2]);
      b.inplane.push_back(InPlane(pa.results[i].deps_p));
    }
    b.fit = FitThroughOrigin(b.dsig3, b.deps_p3, pa.kappa);
    const double last = std::abs(b.deps_p3.back());
    b.inplane_ratio = last > 0 ? b.inplane.back().norm() / last : 0;
  }
  std::vector<Eigen::Vector2d> v;
  for (int i : sh) v.push_back(InPlane(pa.results[i].deps_p));
  pa.coupling_shear = EstimateCoupling(v, pa.flow.alpha_pfd);
  v.clear();
  for (int i : OfKind(data, pa, ProbeKind::kOutOfPlane)) v.push_back(InPlane(pa.results[i].deps_p));
  pa.coupling_outofplane = EstimateCoupling(v, pa.flow.alpha_pfd);
}

void Superpose(const ProbeData& data, PointAnalysis& pa) {
  SuperpositionResult& s = pa.superposition;
  const std::vector<int> out = OfKind(data, pa, ProbeKind::kOutOfPlane);
  if (out.empty()) {
    s.skipped = "no out-of-plane probe";
    return;
  }
  if (!pa.shear_positive.present || !pa.shear_negative.present) {
    s.skipped = "the shear set (both signs) is needed";
    return;
  }
  std::vector<double> amp, compliance;
  for (const AmplitudeResult& a : pa.amplitudes)
    amp.push_back(a.dsig), compliance.push_back(a.cp.slope);
  const double sin_pfd = std::sin(pa.flow.alpha_pfd / kDeg);
  std::vector<double> measured, measured_plastic;
  for (int i : out) {
    const Vec3& d = data.records[pa.records[i]].probe.dsig;
    const ShearBranch& b = d[2] > 0 ? pa.shear_positive : pa.shear_negative;
    std::vector<double> e2;
    for (const auto& v : b.inplane) e2.push_back(v.y());
    SuperpositionTerms t;
    t.elastic = pa.results[i].deps_e[1];
    t.inplane = sin_pfd * std::max(pa.results[i].dsig_hat, 0.0) *
                std::max(0.0, InterpolateClamped(amp, compliance, std::hypot(d[0], d[1])));
    t.shear = InterpolateThroughOrigin(b.dsig3, e2, std::abs(d[2]));
    s.records.push_back(i);
    s.terms.push_back(t);
    measured.push_back(data.records[pa.records[i]].probe.deps[1]);
    measured_plastic.push_back(pa.results[i].deps_p[1]);
  }
  s.stats = CompareSuperposition(s.terms, measured, measured_plastic);
  s.present = true;
}

// Sliding fractions per record and the sliding fabric of every path at its largest amplitude.
void Micromechanics(const ProbeData& data, const PointInput& in, const PointAnalysisOptions& o,
                    PointAnalysis& pa) {
  if (in.state == nullptr) {
    for (RecordResult& r : pa.results) r.sliding_fraction = kNaN;
    return;
  }
  pa.contact_fabric = ComputeContactFabric(*in.state, o.fabric_bins);
  const double contacts = pa.contact_fabric.n_contacts;
  std::map<int, int> local;  // record → local index
  for (size_t i = 0; i < pa.records.size(); ++i) {
    local[pa.records[i]] = static_cast<int>(i);
    pa.results[i].sliding_fraction =
        contacts > 0 ? data.records[pa.records[i]].probe.n_sliding / contacts : kNaN;
  }
  // path → largest converged record (local): FabricRecord when `records` holds the whole
  // point, as `analyze` gives it (whose tables keep only those rows, SlidingRows::kFabric).
  std::map<int, int> last;
  for (size_t i = 0; i < pa.records.size(); ++i) {
    const AnalysisRecord& a = data.records[pa.records[i]];
    auto it = last.find(a.path);
    if (it == last.end() || data.records[pa.records[it->second]].probe.k < a.probe.k)
      last[a.path] = static_cast<int>(i);
  }
  std::map<int, std::pair<std::vector<double>, std::vector<double>>>
      rows;  // local record → angles, weights
  for (size_t s = 0; s < data.sliding.size(); ++s) {
    auto it = local.find(data.sliding_record[s]);
    if (it == local.end()) continue;
    auto& [angles, weights] = rows[it->second];
    angles.push_back(data.sliding[s].normal_angle);
    weights.push_back(std::abs(data.sliding[s].slip));
  }
  for (const auto& [path, i] : last) {
    PathFabric f;
    f.path = path;
    f.record = i;
    const auto& r = rows[i];
    f.sliding = OrientationDistribution(r.first, {}, pa.contact_fabric.n_disks, o.fabric_bins);
    const double ep = pa.results[i].deps_p.norm();
    std::vector<double> w;
    for (double x : r.second) w.push_back(ep > 0 ? x / ep : 0.0);
    f.slip = OrientationDistribution(r.first, w, pa.contact_fabric.n_disks, o.fabric_bins);
    pa.fabrics.push_back(f);
  }
}

}  // namespace

void PointAnalysisOptions::Validate() const {
  Require(min_directions >= 3, "PointAnalysisOptions::min_directions = " +
                                   std::to_string(min_directions) + ": must be >= 3");
  Require(flow_min_fraction >= 0 && flow_min_fraction < 1,
          "PointAnalysisOptions::flow_min_fraction = " + std::to_string(flow_min_fraction) +
              ": must be in [0, 1)");
  Require(fabric_bins >= 2,
          "PointAnalysisOptions::fabric_bins = " + std::to_string(fabric_bins) + ": must be >= 2");
  Require(elastic_check_tolerance > 0, "PointAnalysisOptions::elastic_check_tolerance must be > 0");
}

PointAnalysis AnalyzePoint(const ProbeData& data, const std::vector<int>& records,
                           const PointInput& input, const PointAnalysisOptions& options) {
  options.Validate();
  Require(input.kappa > 0, "state " + input.state_id + ": kappa must be > 0");
  Require(input.C.allFinite() && std::abs(input.C.determinant()) > 0,
          "state " + input.state_id + ": the elastic moduli are singular");
  PointAnalysis pa;
  pa.state = input.state_id;
  pa.solver = input.solver;
  pa.stress0 = input.stress0;
  pa.stress_ratio = input.stress0[1] / input.stress0[0];
  pa.kappa = input.kappa;
  pa.C = input.C / input.kappa;
  pa.alpha_ld = std::atan2(input.stress0[1], input.stress0[0]) * kDeg;
  std::set<int> inplane_paths;
  for (int r : records) {
    Require(data.records[r].probe.state == input.state_id,
            "AnalyzePoint: a record of another state");
    if (data.records[r].kind == ProbeKind::kInPlane) inplane_paths.insert(data.records[r].path);
    if (data.records[r].converged)
      pa.records.push_back(r);
    else
      ++pa.n_failed;
  }
  pa.n_inplane_directions = static_cast<int>(inplane_paths.size());
  if (pa.n_failed > 0)
    pa.warnings.push_back("state " + pa.state + ": " + std::to_string(pa.n_failed) +
                          " records not converged were left out");
  Decompose(data, input.C, pa);
  if (pa.elastic_check > options.elastic_check_tolerance) {
    std::ostringstream w;
    w << std::setprecision(3) << "state " << pa.state
      << ": the table's elastic strains differ from C^-1 dsig of the state by " << pa.elastic_check
      << " (relative); the state's moduli are used";
    pa.warnings.push_back(w.str());
  }
  FitInPlane(data, options, pa);
  FitShear(data, pa);
  Superpose(data, pa);
  Micromechanics(data, input, options, pa);
  return pa;
}

}  // namespace granprobe
