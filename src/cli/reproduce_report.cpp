// index.md and index.html of `granprobe reproduce` (src/cli/reproduce.h): one list of blocks
// (headings, paragraphs, tables, images, code) rendered twice; the HTML embeds its images
// (base64) so that it is one self-contained file.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "src/analysis/paper_statements.h"
#include "src/cli/common.h"
#include "src/cli/analyze.h"
#include "src/cli/reproduce.h"
#include "src/io/atomic_file.h"
#include "src/model/error.h"

namespace granprobe::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Block {
  enum Kind { kHeading, kText, kTable, kImage, kCode } kind;
  std::string text;                         // heading / paragraph / caption / code
  std::vector<std::vector<std::string>> rows;  // table: header first
  fs::path image;                            // absolute, for embedding
  std::string link;                          // relative to the report, for index.md
  int level = 2;
};

class Doc {
 public:
  void H(const std::string& t, int level = 2) { blocks_.push_back({Block::kHeading, t, {}, {}, {}, level}); }
  void P(const std::string& t) { blocks_.push_back({Block::kText, t, {}, {}, {}}); }
  void Code(const std::string& t) { blocks_.push_back({Block::kCode, t, {}, {}, {}}); }
  void Table(std::vector<std::vector<std::string>> rows) {
    blocks_.push_back({Block::kTable, "", std::move(rows), {}, {}});
  }
  void Image(const fs::path& file, const std::string& link, const std::string& caption) {
    if (fs::is_regular_file(file)) blocks_.push_back({Block::kImage, caption, {}, file, link, 2});
  }
  std::string Markdown() const;
  std::string Html(const std::string& title) const;

 private:
  std::vector<Block> blocks_;
};

std::string MdCell(std::string s) {
  for (size_t p = 0; (p = s.find('|', p)) != std::string::npos; p += 2) s.replace(p, 1, "\\|");
  return s;
}

std::string Escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

std::string Base64(const fs::path& file) {
  std::ifstream f(file, std::ios::binary);
  const std::string in((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (unsigned char)in[i] << 16 | (unsigned char)in[i + 1] << 8 | (unsigned char)in[i + 2];
    out += {k[v >> 18], k[(v >> 12) & 63], k[(v >> 6) & 63], k[v & 63]};
  }
  if (i + 1 == in.size()) {
    const unsigned v = (unsigned char)in[i] << 16;
    out += {k[v >> 18], k[(v >> 12) & 63], '=', '='};
  } else if (i + 2 == in.size()) {
    const unsigned v = (unsigned char)in[i] << 16 | (unsigned char)in[i + 1] << 8;
    out += {k[v >> 18], k[(v >> 12) & 63], k[(v >> 6) & 63], '='};
  }
  return out;
}

std::string Doc::Markdown() const {
  std::ostringstream o;
  for (const Block& b : blocks_) {
    switch (b.kind) {
      case Block::kHeading: o << std::string(b.level, '#') << " " << b.text << "\n\n"; break;
      case Block::kText: o << b.text << "\n\n"; break;
      case Block::kCode: o << "```\n" << b.text << (b.text.back() == '\n' ? "" : "\n") << "```\n\n"; break;
      case Block::kImage: o << "![" << b.text << "](" << b.link << ")\n\n*" << b.text << "*\n\n"; break;
      case Block::kTable:
        for (size_t r = 0; r < b.rows.size(); ++r) {
          o << "|";
          for (const std::string& c : b.rows[r]) o << " " << MdCell(c) << " |";
          o << "\n";
          if (r == 0) {
            o << "|";
            for (size_t c = 0; c < b.rows[0].size(); ++c) o << "---|";
            o << "\n";
          }
        }
        o << "\n";
        break;
    }
  }
  return o.str();
}

std::string Doc::Html(const std::string& title) const {
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" << Escape(title)
    << "</title>\n<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
       "table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #bbb;padding:3px 6px}"
       "th{background:#eee}img{max-width:100%}pre{background:#f6f6f6;padding:8px;overflow-x:auto}"
       ".ok{color:#060}.no{color:#a00}</style></head><body>\n";
  for (const Block& b : blocks_) {
    switch (b.kind) {
      case Block::kHeading: o << "<h" << b.level << ">" << Escape(b.text) << "</h" << b.level << ">\n"; break;
      case Block::kText: o << "<p>" << Escape(b.text) << "</p>\n"; break;
      case Block::kCode: o << "<pre>" << Escape(b.text) << "</pre>\n"; break;
      case Block::kImage:
        o << "<figure><img alt=\"" << Escape(b.text) << "\" src=\"data:image/png;base64," << Base64(b.image)
          << "\"><figcaption>" << Escape(b.text) << "</figcaption></figure>\n";
        break;
      case Block::kTable:
        o << "<table>\n";
        for (size_t r = 0; r < b.rows.size(); ++r) {
          o << "<tr>";
          for (const std::string& c : b.rows[r]) {
            const char* cls = c == "reproduced" ? " class=\"ok\"" : c == "not reproduced" ? " class=\"no\"" : "";
            o << (r == 0 ? "<th>" : "<td") << (r == 0 ? "" : std::string(cls) + ">") << Escape(c)
              << (r == 0 ? "</th>" : "</td>");
          }
          o << "</tr>\n";
        }
        o << "</table>\n";
        break;
    }
  }
  o << "</body></html>\n";
  return o.str();
}

std::string F(double x, const char* f = "%.4g") {
  if (!std::isfinite(x)) return "—";
  char buf[48];
  std::snprintf(buf, sizeof buf, f, x);
  return buf;
}

double N(const json& j, std::initializer_list<const char*> path) {
  const json* x = &j;
  for (const char* k : path) {
    if (!x->is_object() || !x->contains(k) || (*x)[k].is_null()) return NAN;
    x = &(*x)[k];
  }
  return x->is_number() ? x->get<double>() : NAN;
}

std::vector<json> QsPoints(const StudyResult& s) {
  std::vector<json> out;
  for (const json& p : s.analysis.at("points"))
    if (p.value("solver", "") == "quasistatic") out.push_back(p);
  return out;
}

std::string Rel(const fs::path& output, const fs::path& file) { return fs::relative(file, output).generic_string(); }

void StagesSection(Doc& d, const StudyResult& s) {
  std::vector<std::vector<std::string>> t{{"stage", "this run", "wall (s)", "CPU (s)", "hash", "made"}};
  double wall = 0, cpu = 0;
  for (const StageRecord& r : s.records) {
    t.push_back({r.name, r.reused ? "reused" : "ran", F(r.wall_seconds, "%.1f"), F(r.cpu_seconds, "%.1f"), r.hash,
                 r.finished});
    wall += r.wall_seconds;
    cpu += r.cpu_seconds;
  }
  t.push_back({"total", "", F(wall, "%.1f"), F(cpu, "%.1f"), "", ""});
  d.Table(t);
  d.P("Times are those of the run that made each stage (wall clock; CPU = user + system of this process and its "
      "workers and plot scripts). A stage is reused when the hash of its inputs (its part of the configuration, the "
      "hashes of the stages it reads, the build version) matches its record in stages/NAME.json.");
}

void PackingSection(Doc& d, const fs::path& out, const StudyResult& s) {
  const StageRecord* a = s.Record("assembly");
  if (a) {
    const json& j = a->summary;
    d.P("Assembly (" + j.value("method", std::string()) + ", μ = 0): " + F(N(j, {"n"}), "%.0f") + " disks, solid fraction " +
        F(N(j, {"solid_fraction"})) + ", z_backbone " + F(N(j, {"z_backbone"})) + ", " + F(N(j, {"n_rattlers"}), "%.0f") +
        " rattlers, max|F| " + F(N(j, {"max_force_residual"}), "%.2g") + " P·d.");
  }
  std::vector<std::vector<std::string>> t{
      {"point", "σ2/σ1", "solid fraction", "z_backbone", "rattlers", "sliding fraction", "max|F| after polish (P·d)",
       "C11", "C12", "C22", "C33 (K_N)"}};
  for (const std::string& id : s.point_ids) {
    if (!s.moduli.contains(id)) continue;
    const json& m = s.moduli[id];
    t.push_back({id, F(N(m, {"stress_ratio"}), "%.4f"), F(N(m, {"solid_fraction"})), F(N(m, {"z_backbone"})),
                 F(N(m, {"n_rattlers"}), "%.0f"), F(N(m, {"sliding_fraction"}), "%.3f"),
                 F(N(m, {"max_force_residual"}), "%.2g"), F(N(m, {"C11"})), F(N(m, {"C12"})), F(N(m, {"C22"})),
                 F(N(m, {"C33"}))});
  }
  d.H("Investigation points and elastic moduli", 2);
  d.Table(t);
  d.P("Moduli: the sticking tangent stiffness condensed on the cell strains (docs/moduli.md), units of K_N, 3-vector "
      "notation, C33 the shear modulus.");
}

void ResponseSection(Doc& d, const StudyResult& s) {
  d.H("Flow rule and yield-criterion normal", 2);
  std::vector<std::vector<std::string>> t{{"σ2/σ1", "records (failed)", "α_LD", "α_NYC ± 1σ", "α_PFD (spread)",
                                           "α_NYC − α_LD", "α_PFD − α_NYC", "κδε_MAX"}};
  for (const json& p : QsPoints(s))
    t.push_back({F(N(p, {"stress_ratio"}), "%.2f"),
                 F(N(p, {"n_records"}), "%.0f") + " (" + F(N(p, {"n_failed"}), "%.0f") + ")",
                 F(N(p, {"alpha_LD", "value"}), "%.2f") + "°",
                 F(N(p, {"alpha_NYC", "value"}), "%.2f") + "° ± " + F(N(p, {"alpha_NYC", "uncertainty"}), "%.2f") + "°",
                 F(N(p, {"alpha_PFD", "value"}), "%.2f") + "° (" + F(N(p, {"alpha_PFD", "spread"}), "%.2f") + "°)",
                 F(N(p, {"NYC_minus_LD"}), "%.2f") + "°", F(N(p, {"PFD_minus_NYC"}), "%.2f") + "°",
                 F(N(p, {"deps_max", "kappa_value"}))});
  d.Table(t);
  d.P("κδε_MAX: κ times the amplitude A of the fit |δε⃗ᴾ| = A·max(0, cos(α − α_NYC)) at the largest amplitude.");

  d.H("Plastic modulus C_P (the paper's blank table)", 2);
  std::vector<std::vector<std::string>> c{{"σ2/σ1", "C_P / K_N ± 1σ", "fit residual", "β (δε_MAX ∝ |δσ⃗|^β)",
                                           "C_P per amplitude k: value"}};
  for (const json& p : QsPoints(s)) {
    std::string per;
    for (const json& a : p["C_P"].value("per_amplitude", json::array()))
      per += (per.empty() ? "" : ", ") + F(N(a, {"k"}), "%.0f") + ": " + F(N(a, {"value"}));
    c.push_back({F(N(p, {"stress_ratio"}), "%.2f"),
                 F(N(p, {"C_P", "value"})) + " ± " + F(N(p, {"C_P", "uncertainty"}), "%.2g"),
                 F(N(p, {"C_P", "residual"}), "%.3f"), F(N(p, {"C_P", "exponent"}), "%.3f"), per});
  }
  d.Table(c);

  d.H("Shear plastic moduli", 2);
  std::vector<std::vector<std::string>> sh{{"σ2/σ1", "δσ12 > 0: C / K_N (residual)", "δσ12 < 0: C / K_N (residual)",
                                            "in-plane/shear plastic strain (+, −)"}};
  for (const json& p : QsPoints(s))
    sh.push_back({F(N(p, {"stress_ratio"}), "%.2f"),
                  F(N(p, {"shear_moduli", "positive", "value"})) + " (" +
                      F(N(p, {"shear_moduli", "positive", "residual"}), "%.3f") + ")",
                  F(N(p, {"shear_moduli", "negative", "value"})) + " (" +
                      F(N(p, {"shear_moduli", "negative", "residual"}), "%.3f") + ")",
                  F(N(p, {"shear_moduli", "positive", "inplane_ratio"}), "%.3g") + ", " +
                      F(N(p, {"shear_moduli", "negative", "inplane_ratio"}), "%.3g")});
  d.Table(sh);
  d.P("Moduli δσ3/δε3ᴾ of the shear set (δσ1 = δσ2 = 0), 3-vector notation (δσ3 = √2δσ12, δε3 = √2δε12), so "
      "δσ3/δε3ᴾ = δσ12/δε12ᴾ.");

  d.H("Coupling, superposition and sliding", 2);
  std::vector<std::vector<std::string>> cs{{"σ2/σ1", "outofplane: RMS deviation from α_PFD", "shear: RMS deviation",
                                            "superposition: δε2 RMS rel. error (records)", "plastic part rel. error",
                                            "a2 contacts", "a2 sliding (loading probe)", "neutral: max sliding fraction"}};
  for (const json& p : QsPoints(s)) {
    double neutral = NAN;
    for (const json& f : p.value("sliding_fraction", json::array()))
      if (f.value("set", "") == "neutral") neutral = std::max(std::isfinite(neutral) ? neutral : 0.0, N(f, {"fraction"}));
    cs.push_back({F(N(p, {"stress_ratio"}), "%.2f"), F(N(p, {"coupling", "outofplane", "rms_deviation"}), "%.2f") + "°",
                  F(N(p, {"coupling", "shear", "rms_deviation"}), "%.2f") + "°",
                  F(100 * N(p, {"superposition", "relative_error"}), "%.1f") + " % (" +
                      F(N(p, {"superposition", "n_records"}), "%.0f") + ")",
                  F(100 * N(p, {"superposition", "plastic_relative_error"}), "%.1f") + " %",
                  F(N(p, {"fabric", "contact", "a2"}), "%.3f"), F(N(p, {"fabric", "sliding", "a2"}), "%.3f"),
                  F(neutral, "%.3g")});
  }
  d.Table(cs);
  d.P("Neutral: the sliding fraction of the ±σ⃗₀ probes at their largest converged amplitude (per amplitude in "
      "stages/analysis/records.csv). a2: second-harmonic anisotropy of the orientation distributions "
      "(docs/analysis.md).");
}

void CrossvalSection(Doc& d, const StudyResult& s) {
  d.H("Cross-validation: quasistatic engine against the DEM", 2);
  const fs::path csv = s.Folder("crossval") / "crossval.csv";
  std::ifstream f(csv);
  if (!s.Record("crossval") || !f) {
    d.P("Not run (crossval.points is empty).");
    return;
  }
  std::string line;
  std::getline(f, line);
  std::map<std::string, int> col;
  {
    std::stringstream ss(line);
    int i = 0;
    for (std::string c; std::getline(ss, c, ',');) col[c] = i++;
  }
  struct Acc {
    int n = 0, failed = 0;
    std::vector<double> rel, relp;
  };
  std::map<std::pair<std::string, double>, Acc> acc;
  while (std::getline(f, line)) {
    std::vector<std::string> v;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) v.push_back(c);
    if (v.size() < col.size()) continue;
    Acc& a = acc[{v[col["state"]], std::stod(v[col["k"]])}];
    ++a.n;
    if (v[col["status_quasistatic"]] != "converged" || v[col["status_dem"]] != "converged") {
      ++a.failed;
      continue;
    }
    a.rel.push_back(std::strtod(v[col["rel_deps"]].c_str(), nullptr));
    const double rp = std::strtod(v[col["rel_deps_p"]].c_str(), nullptr);
    if (std::isfinite(rp)) a.relp.push_back(rp);
  }
  auto median = [](std::vector<double> x) -> double {
    if (x.empty()) return NAN;
    std::sort(x.begin(), x.end());
    return x[x.size() / 2];
  };
  auto max = [](const std::vector<double>& x) -> double { return x.empty() ? NAN : *std::max_element(x.begin(), x.end()); };
  std::vector<std::vector<std::string>> t{{"point", "k", "directions (not both converged)", "|Δδε⃗|/|δε⃗| median, max",
                                           "|Δδε⃗ᴾ|/|δε⃗ᴾ| median, max"}};
  for (const auto& [key, a] : acc)
    t.push_back({key.first, F(key.second, "%.0f"), std::to_string(a.n) + " (" + std::to_string(a.failed) + ")",
                 F(100 * median(a.rel), "%.2g") + " %, " + F(100 * max(a.rel), "%.2g") + " %",
                 F(100 * median(a.relp), "%.2g") + " %, " + F(100 * max(a.relp), "%.2g") + " %"});
  d.Table(t);
  d.P("The same probes with both engines (DEM at its default tolerance 10⁻⁴ P·d, ramp 200 steps per base amplitude; "
      "quasistatic at 10⁻⁹); Δ = DEM − quasistatic. The DEM's error is largest at k = 1, where δε⃗ᴾ is smallest "
      "(docs/performance.md). Per record: stages/crossval/crossval.csv.");
}

void StatementsSection(Doc& d, const StudyResult& s) {
  d.H("The paper's statements", 2);
  const std::vector<PaperStatement> st = EvaluatePaperStatements(s.Folder("analysis").string());
  std::vector<std::vector<std::string>> t{{"statement (Froiio & Roux)", "criterion", "measured", "verdict", "note"}};
  int yes = 0;
  for (const PaperStatement& x : st) {
    t.push_back({x.paper, x.criterion, x.measured, ToString(x.verdict), x.note});
    yes += x.verdict == PaperStatement::Verdict::kReproduced;
  }
  d.P(std::to_string(yes) + " of " + std::to_string(st.size()) +
      " statements reproduced on this sample. The criteria are fixed in src/analysis/paper_statements.cpp, "
      "independently of the measured values; one sample at one size, so a verdict is about this run, not the paper.");
  d.Table(t);
}

void ScanSection(Doc& d, const fs::path& out, const std::vector<StudyResult>& scan, const std::string& python) {
  if (scan.empty()) return;
  d.H("κ-scaling (regime I: strains scale as 1/κ)", 2);
  std::vector<std::vector<std::string>> t{{"κ", "σ2/σ1", "κδε_MAX", "C_P / K_N", "α_NYC", "α_PFD", "failed records"}};
  std::map<std::string, std::vector<double>> kd;  // point → κδε_MAX over κ
  json data = json::array();
  for (const StudyResult& s : scan)
    for (const json& p : QsPoints(s)) {
      const double v = N(p, {"deps_max", "kappa_value"});
      t.push_back({F(s.kappa, "%.0e"), F(N(p, {"stress_ratio"}), "%.2f"), F(v), F(N(p, {"C_P", "value"})),
                   F(N(p, {"alpha_NYC", "value"}), "%.2f") + "°", F(N(p, {"alpha_PFD", "value"}), "%.2f") + "°",
                   F(N(p, {"n_failed"}), "%.0f")});
      kd[F(N(p, {"stress_ratio"}), "%.2f")].push_back(v);
      data.push_back({{"kappa", s.kappa}, {"point", p.at("state")}, {"records", (s.Folder("analysis") / "records.csv").string()}});
    }
  d.Table(t);
  std::vector<std::vector<std::string>> c{{"σ2/σ1", "max/min of κδε_MAX over κ", "collapse (≤ 1.5)"}};
  for (const auto& [pt, v] : kd) {
    const double mx = *std::max_element(v.begin(), v.end()), mn = *std::min_element(v.begin(), v.end());
    c.push_back({pt, F(mx / mn, "%.3f"), mx / mn <= 1.5 ? "yes" : "no"});
  }
  d.Table(c);
  d.P("Criterion: over a 100-fold range of κ, κδε_MAX (and with it C_P in units of K_N) must stay within a factor 1.5 "
      "for the strains to scale as 1/κ; each κ is its own assembly from the same seed, so sample-to-sample "
      "differences enter too.");
  const fs::path figdir = out / "stages" / "kappa-scan";
  fs::create_directories(figdir);
  WriteTextAtomically(figdir / "studies.json", [&](std::ostream& f) { f << data.dump(1) << "\n"; });
  const std::string why =
      RunPlotScript(python, fs::path(GRANPROBE_PLOTS_DIR) / "kappa_collapse.py",
                    {"--studies", (figdir / "studies.json").string(), "--out", (figdir / "kappa_collapse.png").string()},
                    figdir / "plot.log");
  if (why.empty())
    d.Image(figdir / "kappa_collapse.png", Rel(out, figdir / "kappa_collapse.png"),
            "κ|δε⃗ᴾ| against α at the largest amplitude, one panel per point, one curve per κ");
  else
    d.P("κ-collapse figure not drawn: " + why);
}

const std::map<std::string, std::string>& Captions() {
  static const std::map<std::string, std::string> c{
      {"fig1_stress_strain", "Figure 1: the biaxial test, σ2/σ1 and εv against ε2, with the investigation points"},
      {"fig2_probe_increments", "Figure 2: strain increments of the in-plane probes"},
      {"fig3_increments_plane", "Figure 3: plastic strain increments in the (δε1, δε2) plane: the flow rule"},
      {"fig4_plastic_vs_alpha", "Figure 4: |δε⃗ᴾ| against α and the fitted yield normal α_NYC"},
      {"fig5_plastic_modulus", "Figure 5: |δε⃗ᴾ| against [δσ̂]₊: the plastic modulus C_P"},
      {"fig6_shear", "Figure 6: shear probes, δε3ᴾ against δσ3, and their in-plane plastic strain"},
      {"fig7_coupling", "Figure 7: in-plane plastic strain of out-of-plane and shear probes against the flow rule"},
      {"fig8_superposition", "Figure 8: superposition: predicted against measured δε2"},
      {"fig9_fabric", "Figure 9: contact fabric, sliding fabric and sliding fractions"}};
  return c;
}

}  // namespace

std::vector<std::string> WriteReproductionReport(const fs::path& out, const ReproduceConfig& config,
                                                 const StudyResult& s, const std::vector<StudyResult>& scan,
                                                 const std::string& python, bool quiet) {
  Doc d;
  d.H("granprobe reproduce: Froiio & Roux, Incremental response of granular materials", 1);
  const StageRecord* asm_rec = s.Record("assembly");
  d.P("Preset " + config.preset + ": " + std::to_string(config.assembly.n) + " disks, κ = " + F(config.assembly.kappa, "%.0e") +
      ", μ = " + F(config.biaxial.mu) + ", K_T = K_N, stops σ2/σ1 = " +
      [&] {
        std::string x;
        for (double r : config.biaxial.stops) x += (x.empty() ? "" : ", ") + F(r, "%.2f");
        return x;
      }() +
      ". granprobe " + GRANPROBE_VERSION + (asm_rec ? ", assembly made " + asm_rec->finished : std::string()) +
      ". Command: " + CommandLine());
  if (s.n_failed_directions > 0)
    d.P(std::to_string(s.n_failed_directions) +
        " probe directions did not converge at every amplitude (status in stages/probes/probes.csv; their records are "
        "left out of the fits, see each point's warnings in stages/analysis/analysis.json).");
  d.H("Stages", 2);
  StagesSection(d, s);
  PackingSection(d, out, s);
  ResponseSection(d, s);
  StatementsSection(d, s);
  d.H("Figures", 2);
  const json figs = s.analysis.value("figures", json::array());
  if (figs.empty())
    d.P("No figures: " + s.analysis.value("figures_skipped", std::string("none drawn")));
  for (const json& fig : figs) {
    const std::string name = fig.get<std::string>();
    const std::string stem = fs::path(name).stem().string();
    const auto it = Captions().find(stem);
    d.Image(s.Folder("analysis") / name, Rel(out, s.Folder("analysis") / name),
            it == Captions().end() ? stem : it->second);
  }
  d.H("The packing at each point", 2);
  const StageRecord* pic = s.Record("pictures");
  if (pic) {
    const json& pts = pic->summary.value("points", json::object());
    if (pts.contains("skipped")) d.P("Pictures not drawn: " + pts["skipped"].get<std::string>());
    for (const std::string& id : s.point_ids) {
      if (!pts.contains(id)) continue;
      const json& p = pts[id];
      d.Image(s.Folder("pictures") / (id + ".png"), Rel(out, s.Folder("pictures") / (id + ".png")),
              id + " (σ2/σ1 = " + F(N(p, {"stress_ratio"}), "%.2f") + "): force network (line width ∝ F_N) and, in red, "
              "the " + F(N(p, {"n_sliding"}), "%.0f") + " contacts that slide under the loading probe " +
                  p.value("probe", std::string()) + " at k = " + F(N(p, {"k"}), "%.0f"));
    }
  }
  CrossvalSection(d, s);
  ScanSection(d, out, scan, python);
  d.H("Configuration", 2);
  d.Code(ConfigToToml(config));
  const std::string md = d.Markdown(), html = d.Html("granprobe reproduce");
  WriteTextAtomically(out / "index.md", [&](std::ostream& f) { f << md; });
  WriteTextAtomically(out / "index.html", [&](std::ostream& f) { f << html; });
  (void)quiet;
  return {"index.md", "index.html"};
}

}  // namespace granprobe::cli
