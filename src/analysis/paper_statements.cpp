#include "src/analysis/paper_statements.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "src/model/error.h"

namespace granprobe {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Verdict = PaperStatement::Verdict;

// A CSV table with a header line, values as text.
struct Csv {
  std::map<std::string, int> column;
  std::vector<std::vector<std::string>> rows;
  const std::string& Get(size_t row, const std::string& name) const { return rows[row][column.at(name)]; }
  double Number(size_t row, const std::string& name) const {
    const std::string& s = Get(row, name);
    return s.empty() ? NAN : std::strtod(s.c_str(), nullptr);
  }
};

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string item; std::getline(ss, item, ',');) out.push_back(item);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

Csv ReadCsv(const fs::path& path, bool required) {
  Csv t;
  std::ifstream f(path);
  if (!f) {
    Require(!required, path.string() + ": cannot open");
    return t;
  }
  std::string line;
  std::getline(f, line);
  const std::vector<std::string> head = Split(line);
  for (size_t c = 0; c < head.size(); ++c) t.column[head[c]] = static_cast<int>(c);
  while (std::getline(f, line)) {
    if (line.empty()) continue;
    std::vector<std::string> r = Split(line);
    Require(r.size() == head.size(), path.string() + ": a row with " + std::to_string(r.size()) + " fields, the header has " +
                                         std::to_string(head.size()));
    t.rows.push_back(std::move(r));
  }
  return t;
}

std::string Fmt(double x, const char* f = "%.3g") {
  if (!std::isfinite(x)) return "n/a";
  char buf[48];
  std::snprintf(buf, sizeof buf, f, x);
  return buf;
}

std::string Ratio(const json& p) { return Fmt(p.at("stress_ratio").get<double>(), "%.2f"); }

double Get(const json& j, std::initializer_list<const char*> path) {
  const json* x = &j;
  for (const char* k : path) {
    if (!x->is_object() || !x->contains(k) || (*x)[k].is_null()) return NAN;
    x = &(*x)[k];
  }
  return x->is_number() ? x->get<double>() : NAN;
}

// One statement evaluated point by point: `measure` gives the point's value text and whether
// it passes (nullopt: cannot be evaluated there, with the reason in the text).
struct PointCheck {
  std::string text;
  bool evaluated = true;
  bool pass = false;
};

struct Spec {
  std::string id, paper, criterion;
};

PaperStatement FromSpec(const Spec& spec) {
  PaperStatement s;
  s.id = spec.id;
  s.paper = spec.paper;
  s.criterion = spec.criterion;
  return s;
}

PaperStatement EveryPoint(const Spec& spec, const std::vector<json>& points,
                          const std::function<PointCheck(const json&)>& measure) {
  PaperStatement s = FromSpec(spec);
  std::string measured, failed, missing;
  int n_eval = 0, n_pass = 0;
  for (const json& p : points) {
    const PointCheck c = measure(p);
    measured += (measured.empty() ? "" : "; ") + Ratio(p) + ": " + c.text;
    if (!c.evaluated) {
      missing += (missing.empty() ? "" : ", ") + Ratio(p);
      continue;
    }
    ++n_eval;
    if (c.pass) ++n_pass;
    else failed += (failed.empty() ? "" : ", ") + Ratio(p);
  }
  s.measured = measured;
  if (n_eval == 0) {
    s.verdict = Verdict::kNotEvaluated;
    s.note = "no point has the data" + (missing.empty() ? "" : " (" + missing + ")");
  } else if (n_pass == n_eval) {
    s.verdict = Verdict::kReproduced;
    if (!missing.empty()) s.note = "not evaluated at " + missing;
  } else {
    s.verdict = Verdict::kNotReproduced;
    s.note = "fails at σ2/σ1 = " + failed;
  }
  return s;
}

// Records of one point and set from records.csv.
std::vector<size_t> Rows(const Csv& t, const std::string& state, const std::string& set) {
  std::vector<size_t> out;
  for (size_t r = 0; r < t.rows.size(); ++r)
    if (t.Get(r, "state") == state && t.Get(r, "solver") == "quasistatic" && t.Get(r, "set") == set)
      out.push_back(r);
  return out;
}

// The statements about the fits of the in-plane probes (analysis.json alone).
void InPlaneStatements(const std::vector<json>& points, std::vector<PaperStatement>& out) {
  out.push_back(EveryPoint(
      {"flow_rule", "Flow rule: the plastic strain increments of all in-plane probes are aligned (one direction α_PFD), with a small spread",
       "RMS spread of the in-plane δε⃗ᴾ directions about α_PFD ≤ 5° at every point (the yield normal is resolved to < 1°)"},
      points, [](const json& p) {
        const double s = Get(p, {"alpha_PFD", "spread"});
        return PointCheck{"spread " + Fmt(s, "%.2f") + "°", std::isfinite(s), s <= 5.0};
      }));

  out.push_back(EveryPoint(
      {"nyc_ld_90", "α_NYC − α_LD ≈ 90° at every point: a Coulomb-like yield criterion on σ2/σ1",
       "|α_NYC − α_LD − 90°| ≤ 5° at every point"},
      points, [](const json& p) {
        const double d = Get(p, {"NYC_minus_LD"});
        return PointCheck{Fmt(d, "%.1f") + "°", std::isfinite(d), std::abs(d - 90.0) <= 5.0};
      }));

  out.push_back(EveryPoint(
      {"non_associated", "α_PFD ≠ α_NYC: the flow rule is non-associated",
       "|α_PFD − α_NYC| > 2° and > 3 × its 1σ uncertainty (α_NYC's fit uncertainty and spread/√n of α_PFD) at every point"},
      points, [](const json& p) {
        const double d = Get(p, {"PFD_minus_NYC"});
        const double u1 = Get(p, {"alpha_NYC", "uncertainty"});
        const double sp = Get(p, {"alpha_PFD", "spread"}), n = Get(p, {"alpha_PFD", "n_records"});
        const double u = std::sqrt(u1 * u1 + (n > 0 ? sp * sp / n : sp * sp));
        return PointCheck{Fmt(d, "%.1f") + "° (1σ " + Fmt(u, "%.2f") + "°)", std::isfinite(d) && std::isfinite(u),
                          std::abs(d) > 2.0 && std::abs(d) > 3 * u};
      }));

  out.push_back(EveryPoint(
      {"plastic_modulus", "|δε⃗ᴾ| ∝ [δσ̂]₊ with one plastic modulus C_P per point (the paper's blank table: here filled)",
       "one-parameter fit |δε⃗ᴾ| = [δσ̂]₊/C_P over all in-plane records with relative RMS residual ≤ 0.25 at every point"},
      points, [](const json& p) {
        const double cp = Get(p, {"C_P", "value"}), r = Get(p, {"C_P", "residual"});
        return PointCheck{"C_P " + Fmt(cp, "%.4g") + " K_N (residual " + Fmt(r, "%.3f") + ")",
                          std::isfinite(cp) && std::isfinite(r), r <= 0.25};
      }));

  out.push_back(EveryPoint(
      {"sublinear", "The response is slightly nonlinear at the smallest amplitudes: the plastic strain grows faster than the load",
       "exponent β of δε_MAX ∝ |δσ⃗|^β over the amplitudes > 1, and C_P of the smallest amplitude above the overall C_P, at every point ('slightly' is not tested)"},
      points, [](const json& p) {
        const double b = Get(p, {"C_P", "exponent"}), r = Get(p, {"C_P", "smallest_over_overall"});
        return PointCheck{"β " + Fmt(b, "%.2f") + ", C_P(k_min)/C_P " + Fmt(r, "%.2f"),
                          std::isfinite(b) && std::isfinite(r), b > 1.0 && r > 1.0};
      }));

}

// The statements about the shear probes (records.csv for the first increment).
void ShearStatements(const std::vector<json>& points, const Csv& records, std::vector<PaperStatement>& out) {
  // The paper's shear probes (and the moduli below) are at σ2/σ1 = 1.8: judged there, the
  // other points listed for reference.
  auto at18 = [](const json& p) { return std::abs(p.at("stress_ratio").get<double>() - 1.8) < 0.01; };
  {
    PaperStatement s = EveryPoint(
        {"shear_first_increment", "A nonelastic shear strain from the first shear increment (σ2/σ1 = 1.8)",
         "at the 1.8 point, smallest amplitude of the shear set: |δε3ᴾ| ≥ 1 % of |δε3| for both signs of δσ12 (the "
         "solver resolves 10⁻⁹ relative); other points listed for reference"},
        points, [&](const json& p) {
          const std::vector<size_t> rows = Rows(records, p.at("state"), "shear");
          if (rows.empty()) return PointCheck{"no shear probe", false, false};
          double kmin = INFINITY;
          for (size_t r : rows) kmin = std::min(kmin, records.Number(r, "k"));
          std::string text;
          bool pass = true;
          int n = 0;
          for (size_t r : rows) {
            if (records.Number(r, "k") != kmin) continue;
            const double f = std::abs(records.Number(r, "deps_p3")) / std::abs(records.Number(r, "deps3"));
            text += (text.empty() ? "" : ", ") + records.Get(r, "label") + " " + Fmt(100 * f, "%.2g") + " %";
            pass = pass && f >= 0.01;
            ++n;
          }
          return PointCheck{text, n == 2 && at18(p), pass};
        });
    if (s.verdict == Verdict::kNotEvaluated) s.note = "no point at σ2/σ1 = 1.8 with both shear signs";
    else s.note.clear();
    out.push_back(s);
  }

  {
    PaperStatement s = FromSpec({"shear_moduli", "Shear plastic moduli close to 3 K_N (δσ12 > 0) and 2.8 K_N (δσ12 < 0) at σ2/σ1 = 1.8",
                     "both moduli δσ3/δε3ᴾ within a factor 2 of the paper's values at the 1.8 point (C_P varies by a factor 3–4 "
                     "per 0.2 of σ2/σ1, so a factor 2 is agreement in magnitude); other points listed for reference"});
    std::string measured;
    bool found = false, pass = false;
    for (const json& p : points) {
      const double cp = Get(p, {"shear_moduli", "positive", "value"}), cn = Get(p, {"shear_moduli", "negative", "value"});
      measured += (measured.empty() ? "" : "; ") + Ratio(p) + ": " + Fmt(cp, "%.3g") + ", " + Fmt(cn, "%.3g") + " K_N";
      if (at18(p) && std::isfinite(cp) && std::isfinite(cn)) {
        found = true;
        auto within = [](double x, double ref) { return x >= ref / 2 && x <= 2 * ref; };
        pass = within(cp, 3.0) && within(cn, 2.8);
      }
    }
    s.measured = measured;
    s.verdict = !found ? Verdict::kNotEvaluated : pass ? Verdict::kReproduced : Verdict::kNotReproduced;
    if (!found) s.note = "no point at σ2/σ1 = 1.8 with both shear signs";
    out.push_back(s);
  }

}

// Coupling, superposition and sliding (records.csv, superposition.csv).
void CouplingAndSlidingStatements(const std::vector<json>& points, const Csv& records, const Csv& superposition,
                                  std::vector<PaperStatement>& out) {
  out.push_back(EveryPoint(
      {"coupling", "Out-of-plane and shear probes obey the in-plane flow rule (their in-plane δε⃗ᴾ along α_PFD)",
       "RMS deviation of the in-plane δε⃗ᴾ of the outofplane and shear probes from the α_PFD axis ≤ 5° at every point"},
      points, [](const json& p) {
        const double a = Get(p, {"coupling", "outofplane", "rms_deviation"});
        const double b = Get(p, {"coupling", "shear", "rms_deviation"});
        return PointCheck{"outofplane " + Fmt(a, "%.2f") + "°, shear " + Fmt(b, "%.2f") + "°",
                          std::isfinite(a) && std::isfinite(b), a <= 5.0 && b <= 5.0};
      }));

  out.push_back(EveryPoint(
      {"superposition", "Superposition (elastic + in-plane response to δσ̂ + shear response) predicts δε2 of combined loads",
       "RMS relative error of the predicted δε2 ≤ 20 % and at most half that of the elastic prediction alone, at every point"},
      points, [&](const json& p) {
        const double e = Get(p, {"superposition", "relative_error"});
        if (!std::isfinite(e) || superposition.rows.empty()) return PointCheck{"not computed", false, false};
        double se = 0, sm = 0;
        for (size_t r = 0; r < superposition.rows.size(); ++r) {
          if (superposition.Get(r, "state") != p.at("state").get<std::string>() ||
              superposition.Get(r, "solver") != "quasistatic")
            continue;
          const double m = superposition.Number(r, "deps2"), el = superposition.Number(r, "deps2_elastic");
          se += (el - m) * (el - m);
          sm += m * m;
        }
        const double elastic = sm > 0 ? std::sqrt(se / sm) : NAN;
        return PointCheck{Fmt(100 * e, "%.1f") + " % (elastic alone " + Fmt(100 * elastic, "%.1f") + " %)",
                          std::isfinite(elastic), e <= 0.2 && e <= 0.5 * elastic};
      }));

  out.push_back(EveryPoint(
      {"sliding_fabric", "The fabric of sliding contacts is far more anisotropic than the contact fabric",
       "second-harmonic anisotropy a2 of the sliding-contact orientations under the loading probe ≥ 2 × that of the contact fabric"},
      points, [](const json& p) {
        const double s = Get(p, {"fabric", "sliding", "a2"}), c = Get(p, {"fabric", "contact", "a2"});
        return PointCheck{"a2 sliding " + Fmt(s, "%.2f") + ", contacts " + Fmt(c, "%.3f"),
                          std::isfinite(s) && std::isfinite(c), std::abs(s) >= 2 * std::abs(c)};
      }));

  out.push_back(EveryPoint(
      {"no_sliding_unloading", "Sliding is virtually absent for δσ̂ < 0 with δσ3 = 0",
       "largest sliding fraction among in-plane records with δσ̂ < 0 ≤ 10 % of the largest among those with δσ̂ > 0"},
      points, [&](const json& p) {
        const std::vector<size_t> rows = Rows(records, p.at("state"), "inplane");
        double un = 0, lo = 0;
        for (size_t r : rows) {
          const double f = records.Number(r, "sliding_fraction"), h = records.Number(r, "dsig_hat");
          if (!std::isfinite(f)) continue;
          (h < 0 ? un : lo) = std::max(h < 0 ? un : lo, f);
        }
        return PointCheck{"unloading " + Fmt(100 * un, "%.2g") + " %, loading " + Fmt(100 * lo, "%.2g") + " % of contacts",
                          !rows.empty() && lo > 0, un <= 0.1 * lo};
      }));

  out.push_back(EveryPoint(
      {"neutral", "No sliding along the neutral direction (δσ⃗ ∝ σ⃗₀)",
       "sliding fraction ≤ 0.1 % of the force-carrying contacts at every amplitude of both neutral probes (±σ⃗₀)"},
      points, [&](const json& p) {
        const std::vector<size_t> rows = Rows(records, p.at("state"), "neutral");
        if (rows.empty()) return PointCheck{"no neutral probe", false, false};
        double worst = 0;
        int n_max = 0;
        for (size_t r : rows) {
          worst = std::max(worst, records.Number(r, "sliding_fraction"));
          n_max = std::max(n_max, static_cast<int>(records.Number(r, "n_sliding")));
        }
        return PointCheck{"max " + Fmt(100 * worst, "%.2g") + " % (" + std::to_string(n_max) + " contacts)", true,
                          worst <= 1e-3};
      }));
}

}  // namespace


const char* ToString(Verdict v) {
  switch (v) {
    case Verdict::kReproduced: return "reproduced";
    case Verdict::kNotReproduced: return "not reproduced";
    case Verdict::kNotEvaluated: return "not evaluated";
  }
  return "?";
}

std::vector<PaperStatement> EvaluatePaperStatements(const std::string& analysis_dir) {
  const fs::path dir(analysis_dir);
  json analysis;
  {
    std::ifstream f(dir / "analysis.json");
    Require(static_cast<bool>(f), (dir / "analysis.json").string() + ": cannot open");
    analysis = json::parse(f);
  }
  const Csv records = ReadCsv(dir / "records.csv", true);
  const Csv superposition = ReadCsv(dir / "superposition.csv", false);
  std::vector<json> points;
  for (const json& p : analysis.at("points"))
    if (p.value("solver", "") == "quasistatic") points.push_back(p);
  std::vector<PaperStatement> out;

  InPlaneStatements(points, out);
  ShearStatements(points, records, out);
  CouplingAndSlidingStatements(points, records, superposition, out);
  return out;
}

}  // namespace granprobe
