#include "src/analysis/analysis_report.h"

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>

#include "src/io/atomic_file.h"

namespace granprobe {

namespace {

using nlohmann::json;

json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json Matrix(const Mat3& m) {
  json j = json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

json FitJson(const OriginFit& f) {
  return {{"value", Number(f.modulus)},
          {"uncertainty", Number(f.modulus_uncertainty)},
          {"residual", Number(f.relative_residual)},
          {"rms_residual", Number(f.rms_residual)},
          {"n_records", f.n_records},
          {"n_loading", f.n_loading}};
}

json DistributionJson(const AngularDistribution& d) {
  return {{"theta", d.center},
          {"value", d.value},
          {"average", d.average},
          {"a2", d.a2},
          {"theta2", d.theta2}};
}

// The in-plane path whose direction is closest to α_NYC (the most plastic one).
int MostLoadedFabric(const ProbeData& data, const PointAnalysis& p) {
  int best = -1;
  double best_d = 1e9;
  for (size_t f = 0; f < p.fabrics.size(); ++f) {
    const ProbePath& path = data.paths[p.fabrics[f].path];
    if (path.kind != ProbeKind::kInPlane) continue;
    const Vec3& s = data.records[p.records[p.fabrics[f].record]].probe.dsig;
    const double d =
        std::abs(DegreesDifference(std::atan2(s[1], s[0]) * 180 / M_PI, p.yield.alpha_nyc));
    if (d < best_d) best_d = d, best = static_cast<int>(f);
  }
  return best;
}

json PointJson(const ProbeData& data, const PointAnalysis& p) {
  json j;
  j["state"] = p.state;
  j["solver"] = p.solver;
  j["stress0"] = {p.stress0[0], p.stress0[1], p.stress0[2]};
  j["stress_ratio"] = p.stress_ratio;
  j["kappa"] = p.kappa;
  j["C"] = Matrix(p.C);
  j["n_records"] = p.records.size();
  j["n_failed"] = p.n_failed;
  j["elastic_check"] = p.elastic_check;
  j["alpha_LD"] = {
      {"value", p.alpha_ld}, {"residual", 0.0}, {"n_records", 0}, {"from", "state stress"}};
  j["alpha_PFD"] = {{"value", p.flow.alpha_pfd},
                    {"spread", p.flow.spread},
                    {"max_deviation", p.flow.max_deviation},
                    {"collinearity", p.flow.collinearity},
                    {"residual", p.flow.spread},
                    {"n_records", p.flow.n_records}};
  json per = json::array(), cp_per = json::array();
  for (size_t a = 0; a < p.amplitudes.size(); ++a) {
    const AmplitudeResult& r = p.amplitudes[a];
    per.push_back({{"k", r.k},
                   {"dsig", r.dsig},
                   {"value", r.yield.alpha_nyc},
                   {"uncertainty", r.yield.alpha_uncertainty},
                   {"residual", r.yield.relative_residual},
                   {"deps_max", r.yield.amplitude[0]},
                   {"deps_max_overall_fit", p.yield.amplitude[a]},
                   {"n_records", r.yield.n_records}});
    json c = FitJson(r.cp);
    c["k"] = r.k;
    c["dsig"] = r.dsig;
    c["n_directions"] = r.n_directions;
    cp_per.push_back(c);
  }
  j["alpha_NYC"] = {{"value", p.yield.alpha_nyc},
                    {"uncertainty", p.yield.alpha_uncertainty},
                    {"residual", p.yield.relative_residual},
                    {"rms_residual", p.yield.rms_residual},
                    {"n_records", p.yield.n_records},
                    {"per_amplitude", per}};
  j["deps_max"] = {{"value", p.deps_max},
                   {"kappa_value", p.deps_max * p.kappa},
                   {"k", p.amplitudes.back().k},
                   {"residual", p.yield.relative_residual},
                   {"n_records", p.yield.n_records}};
  j["NYC_minus_LD"] = DegreesDifference(p.yield.alpha_nyc, p.alpha_ld);
  j["PFD_minus_NYC"] = DegreesDifference(p.flow.alpha_pfd, p.yield.alpha_nyc);
  json cp = FitJson(p.cp);
  cp["exponent"] = Number(p.cp_exponent);
  cp["smallest_over_overall"] = Number(p.amplitudes.front().cp.modulus / p.cp.modulus);
  cp["per_amplitude"] = cp_per;
  cp["complete"] = FitJson(p.cp_complete);
  cp["complete"]["k_max"] = p.k_complete;
  cp["complete"]["n_directions"] = p.n_inplane_directions;
  j["C_P"] = cp;
  auto shear = [&](const ShearBranch& b) -> json {
    if (!b.present) return nullptr;
    json s = FitJson(b.fit);
    s["inplane_ratio"] = b.inplane_ratio;
    return s;
  };
  j["shear_moduli"] = {{"positive", shear(p.shear_positive)},
                       {"negative", shear(p.shear_negative)}};
  auto coupling = [](const CouplingEstimate& c) -> json {
    if (c.n_records == 0) return nullptr;
    return {{"mean_deviation", c.mean_deviation},
            {"rms_deviation", c.rms_deviation},
            {"max_deviation", c.max_deviation},
            {"n_records", c.n_records}};
  };
  j["coupling"] = {{"outofplane", coupling(p.coupling_outofplane)},
                   {"shear", coupling(p.coupling_shear)}};
  const SuperpositionResult& s = p.superposition;
  if (s.present)
    j["superposition"] = {{"n_records", s.stats.n_records},
                          {"rms_error", s.stats.rms_error},
                          {"relative_error", s.stats.relative_error},
                          {"max_abs_error", s.stats.max_abs_error},
                          {"plastic_relative_error", s.stats.plastic_relative_error}};
  else
    j["superposition"] = {{"skipped", s.skipped}, {"n_records", 0}};
  if (p.contact_fabric.n_disks > 0) {
    json f;
    f["contact"] = DistributionJson(p.contact_fabric.fabric);
    f["contact"]["n_contacts"] = p.contact_fabric.n_contacts;
    f["contact"]["n_disks"] = p.contact_fabric.n_disks;
    const int m = MostLoadedFabric(data, p);
    if (m >= 0) {
      const PathFabric& pf = p.fabrics[m];
      const ProbeRecord& r = data.records[p.records[pf.record]].probe;
      f["sliding"] = DistributionJson(pf.sliding);
      f["slip"] = DistributionJson(pf.slip);
      for (json* x : {&f["sliding"], &f["slip"]}) {
        (*x)["label"] = r.label;
        (*x)["direction"] = r.direction;
        (*x)["k"] = r.k;
      }
    }
    json frac = json::array();
    for (const PathFabric& pf : p.fabrics) {
      const ProbePath& path = data.paths[pf.path];
      const ProbeRecord& r = data.records[p.records[pf.record]].probe;
      frac.push_back({{"set", path.set},
                      {"direction", path.direction},
                      {"label", path.label},
                      {"k", r.k},
                      {"n_sliding", r.n_sliding},
                      {"fraction", Number(p.results[pf.record].sliding_fraction)}});
    }
    j["sliding_fraction"] = frac;
    j["fabric"] = f;
  }
  j["warnings"] = p.warnings;
  return j;
}

// One CSV table, atomically, with 12 significant digits.
void Table(const std::string& dir, const std::string& name, std::vector<std::string>& written,
           const std::function<void(std::ostream&)>& fill) {
  WriteTextAtomically(std::filesystem::path(dir) / name, [&](std::ostream& out) {
    out << std::setprecision(12);
    fill(out);
  });
  written.push_back(name);
}

void Put3(std::ostream& o, const Vec3& v) { o << ',' << v[0] << ',' << v[1] << ',' << v[2]; }

double AlphaOf(const Vec3& s) {
  return std::hypot(s[0], s[1]) > 0 ? WrapDegrees(std::atan2(s[1], s[0]) * 180 / M_PI)
                                    : std::numeric_limits<double>::quiet_NaN();
}

void RecordsTable(std::ostream& o, const ProbeData& data,
                  const std::vector<PointAnalysis>& points) {
  o << "state,solver,set,direction,label,alpha,k,dsig1,dsig2,dsig3,deps1,deps2,deps3,deps_e1,deps_"
       "e2,deps_e3,"
       "deps_p1,deps_p2,deps_p3,deps_p_norm,dsig_hat,n_sliding,sliding_fraction\n";
  for (const PointAnalysis& p : points)
    for (size_t i = 0; i < p.records.size(); ++i) {
      const AnalysisRecord& a = data.records[p.records[i]];
      const RecordResult& r = p.results[i];
      const Vec3& s = a.probe.dsig;
      const double alpha = AlphaOf(s);
      o << a.probe.state << ',' << a.probe.solver << ',' << a.set << ',' << a.probe.direction << ','
        << a.probe.label << ',' << alpha << ',' << a.probe.k;
      Put3(o, s);
      Put3(o, a.probe.deps);
      Put3(o, r.deps_e);
      Put3(o, r.deps_p);
      o << ',' << r.deps_p.norm() << ',' << r.dsig_hat << ',' << a.probe.n_sliding << ','
        << r.sliding_fraction << '\n';
    }
}

void AmplitudesTable(std::ostream& o, const ProbeData& data,
                     const std::vector<PointAnalysis>& points) {
  o << "state,solver,k,dsig,alpha_NYC,alpha_NYC_uncertainty,deps_max,deps_max_overall_fit,yield_"
       "residual,C_P,"
       "C_P_uncertainty,C_P_residual,n_records\n";
  for (const PointAnalysis& p : points)
    for (size_t a = 0; a < p.amplitudes.size(); ++a) {
      const AmplitudeResult& r = p.amplitudes[a];
      o << p.state << ',' << p.solver << ',' << r.k << ',' << r.dsig << ',' << r.yield.alpha_nyc
        << ',' << r.yield.alpha_uncertainty << ',' << r.yield.amplitude[0] << ','
        << p.yield.amplitude[a] << ',' << r.yield.relative_residual << ',' << r.cp.modulus << ','
        << r.cp.modulus_uncertainty << ',' << r.cp.relative_residual << ',' << r.cp.n_records
        << '\n';
    }
}

void PointsTable(std::ostream& o, const ProbeData& data, const std::vector<PointAnalysis>& points) {
  o << "state,solver,stress_ratio,kappa,alpha_LD,alpha_NYC,alpha_NYC_uncertainty,alpha_PFD,alpha_"
       "PFD_spread,NYC_minus_LD,"
       "PFD_minus_NYC,deps_max,C_P,C_P_uncertainty,C_P_residual,C_P_exponent,shear_positive,shear_"
       "negative\n";
  for (const PointAnalysis& p : points) {
    auto shear = [](const ShearBranch& b) { return b.present ? b.fit.modulus : std::nan(""); };
    o << p.state << ',' << p.solver << ',' << p.stress_ratio << ',' << p.kappa << ',' << p.alpha_ld
      << ',' << p.yield.alpha_nyc << ',' << p.yield.alpha_uncertainty << ',' << p.flow.alpha_pfd
      << ',' << p.flow.spread << ',' << DegreesDifference(p.yield.alpha_nyc, p.alpha_ld) << ','
      << DegreesDifference(p.flow.alpha_pfd, p.yield.alpha_nyc) << ',' << p.deps_max << ','
      << p.cp.modulus << ',' << p.cp.modulus_uncertainty << ',' << p.cp.relative_residual << ','
      << p.cp_exponent << ',' << shear(p.shear_positive) << ',' << shear(p.shear_negative) << '\n';
  }
}

void CpTable(std::ostream& o, const ProbeData& data, const std::vector<PointAnalysis>& points) {
  o << "stress_ratio,state,solver,C_P,C_P_uncertainty,C_P_residual,n_records,C_P_smallest_"
       "amplitude,C_P_largest_amplitude,k_complete,C_P_complete,C_P_complete_uncertainty\n";
  for (const PointAnalysis& p : points)
    o << p.stress_ratio << ',' << p.state << ',' << p.solver << ',' << p.cp.modulus << ','
      << p.cp.modulus_uncertainty << ',' << p.cp.relative_residual << ',' << p.cp.n_records << ','
      << p.amplitudes.front().cp.modulus << ',' << p.amplitudes.back().cp.modulus << ','
      << p.k_complete << ',' << p.cp_complete.modulus << ',' << p.cp_complete.modulus_uncertainty
      << '\n';
}

void SuperpositionTable(std::ostream& o, const ProbeData& data,
                        const std::vector<PointAnalysis>& points) {
  o << "state,solver,set,direction,label,k,dsig1,dsig2,dsig3,deps2,deps2_elastic,deps2_inplane,"
       "deps2_shear,"
       "deps2_predicted,deps_p2\n";
  for (const PointAnalysis& p : points)
    for (size_t s = 0; s < p.superposition.records.size(); ++s) {
      const int i = p.superposition.records[s];
      const AnalysisRecord& a = data.records[p.records[i]];
      const SuperpositionTerms& t = p.superposition.terms[s];
      o << p.state << ',' << p.solver << ',' << a.set << ',' << a.probe.direction << ','
        << a.probe.label << ',' << a.probe.k;
      Put3(o, a.probe.dsig);
      o << ',' << a.probe.deps[1] << ',' << t.elastic << ',' << t.inplane << ',' << t.shear << ','
        << t.Predicted() << ',' << p.results[i].deps_p[1] << '\n';
    }
}

void FabricTable(std::ostream& o, const ProbeData& data, const std::vector<PointAnalysis>& points) {
  o << "state,solver,kind,set,direction,label,alpha,k,theta,value\n";
  for (const PointAnalysis& p : points) {
    if (p.contact_fabric.n_disks == 0) continue;
    const AngularDistribution& c = p.contact_fabric.fabric;
    for (size_t b = 0; b < c.center.size(); ++b)
      o << p.state << ',' << p.solver << ",contact,,,,,," << c.center[b] << ',' << c.value[b]
        << '\n';
    for (const PathFabric& f : p.fabrics) {
      const AnalysisRecord& a = data.records[p.records[f.record]];
      const Vec3& s = a.probe.dsig;
      const double alpha = AlphaOf(s);
      for (const auto* d : {&f.sliding, &f.slip})
        for (size_t b = 0; b < d->center.size(); ++b)
          o << p.state << ',' << p.solver << ',' << (d == &f.sliding ? "sliding" : "slip") << ','
            << a.set << ',' << a.probe.direction << ',' << a.probe.label << ',' << alpha << ','
            << a.probe.k << ',' << d->center[b] << ',' << d->value[b] << '\n';
    }
  }
}

}  // namespace

json AnalysisJson(const ProbeData& data, const std::vector<PointAnalysis>& points) {
  json j;
  j["format"] = "granprobe-analysis";
  j["version"] = 1;
  j["units"] = {{"angles", "degrees"},
                {"moduli", "K_N"},
                {"stress", "P"},
                {"strain", "raw (multiply by kappa)"}};
  j["points"] = json::array();
  json table = json::array();
  for (const PointAnalysis& p : points) {
    j["points"].push_back(PointJson(data, p));
    table.push_back({{"state", p.state},
                     {"solver", p.solver},
                     {"stress_ratio", p.stress_ratio},
                     {"C_P", Number(p.cp.modulus)},
                     {"uncertainty", Number(p.cp.modulus_uncertainty)},
                     {"residual", p.cp.relative_residual},
                     {"n_records", p.cp.n_records},
                     {"k_complete", p.k_complete},
                     {"C_P_complete", Number(p.cp_complete.modulus)}});
  }
  j["cp_table"] = table;
  j["warnings"] = data.warnings;
  return j;
}

std::vector<std::string> WriteAnalysisTables(const std::string& dir, const ProbeData& data,
                                             const std::vector<PointAnalysis>& points) {
  std::vector<std::string> w;
  Table(dir, "records.csv", w, [&](std::ostream& o) { RecordsTable(o, data, points); });
  Table(dir, "amplitudes.csv", w, [&](std::ostream& o) { AmplitudesTable(o, data, points); });
  Table(dir, "points.csv", w, [&](std::ostream& o) { PointsTable(o, data, points); });
  Table(dir, "cp_table.csv", w, [&](std::ostream& o) { CpTable(o, data, points); });
  Table(dir, "superposition.csv", w, [&](std::ostream& o) { SuperpositionTable(o, data, points); });
  Table(dir, "fabric.csv", w, [&](std::ostream& o) { FabricTable(o, data, points); });
  return w;
}

}  // namespace granprobe
