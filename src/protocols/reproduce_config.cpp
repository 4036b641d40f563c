#include "src/protocols/reproduce_config.h"

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <set>
#include <sstream>

#include <toml.hpp>

#include "src/model/error.h"

namespace granprobe {

namespace {

const std::set<std::string> kSets{"inplane", "outofplane", "shear", "neutral"};

std::string Num(double x) {
  // The shortest text that reads back to the same double.
  char buf[40];
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  std::string s = buf;
  // TOML floats need a '.', an 'e' or inf/nan.
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string List(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + Num(v[i]);
  return s + "]";
}

std::string List(const std::vector<std::string>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
  return s + "]";
}

void CheckPositive(double x, const std::string& key) {
  Require(std::isfinite(x) && x > 0, key + " = " + Num(x) + ": must be > 0");
}

void CheckIncreasingPositive(const std::vector<double>& v, const std::string& key, bool allow_empty) {
  Require(allow_empty || !v.empty(), key + ": must not be empty");
  for (size_t i = 0; i < v.size(); ++i) {
    CheckPositive(v[i], key + "[" + std::to_string(i) + "]");
    Require(i == 0 || v[i] > v[i - 1], key + " = " + List(v) + ": must be strictly increasing");
  }
}

void CheckSets(const std::vector<std::string>& sets, const std::string& key) {
  Require(!sets.empty(), key + ": must not be empty");
  for (const std::string& s : sets)
    Require(kSets.count(s), key + ": unknown probe set '" + s + "' (inplane, outofplane, shear, neutral)");
}

// Reading one TOML table into a struct, refusing unknown keys and wrong types.
class TableReader {
 public:
  TableReader(const toml::value& table, std::string file, std::string name)
      : table_(table), file_(std::move(file)), name_(std::move(name)) {
    Require(table.is_table(), Where("") + "must be a table");
  }
  ~TableReader() = default;

  void Number(const std::string& key, double& out) {
    if (const toml::value* v = Find(key)) out = AsNumber(*v, key);
  }
  void Integer(const std::string& key, long long& out) {
    if (const toml::value* v = Find(key)) {
      Require(v->is_integer(), Where(key) + "expected an integer");
      out = v->as_integer();
    }
  }
  void Text(const std::string& key, std::string& out) {
    if (const toml::value* v = Find(key)) {
      Require(v->is_string(), Where(key) + "expected a string");
      out = v->as_string().str;
    }
  }
  void Flag(const std::string& key, bool& out) {
    if (const toml::value* v = Find(key)) {
      Require(v->is_boolean(), Where(key) + "expected true or false");
      out = v->as_boolean();
    }
  }
  void Numbers(const std::string& key, std::vector<double>& out) {
    if (const toml::value* v = Find(key)) {
      Require(v->is_array(), Where(key) + "expected an array of numbers");
      out.clear();
      for (const toml::value& x : v->as_array()) out.push_back(AsNumber(x, key));
    }
  }
  void Texts(const std::string& key, std::vector<std::string>& out) {
    if (const toml::value* v = Find(key)) {
      Require(v->is_array(), Where(key) + "expected an array of strings");
      out.clear();
      for (const toml::value& x : v->as_array()) {
        Require(x.is_string(), Where(key) + "expected an array of strings");
        out.push_back(x.as_string().str);
      }
    }
  }
  void Known(const std::string& key) { seen_.insert(key); }  // read elsewhere
  // Every key of the table must have been asked for.
  void Finish() const {
    for (const auto& [key, value] : table_.as_table())
      Require(seen_.count(key), Where(key) + "unknown key");
  }

 private:
  std::string Where(const std::string& key) const {
    return "config " + file_ + ": " + (name_.empty() ? "" : name_ + ".") + key + ": ";
  }
  const toml::value* Find(const std::string& key) {
    seen_.insert(key);
    const auto& t = table_.as_table();
    const auto it = t.find(key);
    return it == t.end() ? nullptr : &it->second;
  }
  double AsNumber(const toml::value& v, const std::string& key) const {
    if (v.is_integer()) return static_cast<double>(v.as_integer());
    Require(v.is_floating(), Where(key) + "expected a number");
    return v.as_floating();
  }

  const toml::value& table_;
  std::string file_, name_;
  std::set<std::string> seen_;
};

void ReadSections(ReproduceConfig& c, const toml::value& root, const std::string& path) {
  const auto& t = root.as_table();
  auto section = [&](const std::string& name, const std::function<void(TableReader&)>& read) {
    const auto it = t.find(name);
    if (it == t.end()) return;
    TableReader r(it->second, path, name);
    read(r);
    r.Finish();
  };
  section("assembly", [&](TableReader& r) {
    long long n = c.assembly.n, seed = static_cast<long long>(c.assembly.seed);
    r.Integer("n", n);
    r.Number("kappa", c.assembly.kappa);
    r.Integer("seed", seed);
    r.Text("method", c.assembly.method);
    r.Number("tol", c.assembly.tol);
    Require(n > 0 && n < (1LL << 31), "config " + path + ": assembly.n = " + std::to_string(n) + ": must be > 0");
    Require(seed >= 0, "config " + path + ": assembly.seed = " + std::to_string(seed) + ": must be >= 0");
    c.assembly.n = static_cast<int>(n);
    c.assembly.seed = static_cast<std::uint64_t>(seed);
  });
  section("biaxial", [&](TableReader& r) {
    r.Number("mu", c.biaxial.mu);
    r.Numbers("stops", c.biaxial.stops);
    r.Number("inertia", c.biaxial.inertia);
    r.Number("tol", c.biaxial.tol);
  });
  section("probes", [&](TableReader& r) {
    long long w = c.probes.workers;
    r.Texts("sets", c.probes.sets);
    r.Numbers("amplitudes", c.probes.amplitudes);
    r.Number("base", c.probes.base);
    r.Number("tol", c.probes.tol);
    r.Integer("workers", w);
    Require(w >= 0 && w < 4096, "config " + path + ": probes.workers = " + std::to_string(w) + ": must be >= 0");
    c.probes.workers = static_cast<int>(w);
  });
  section("crossval", [&](TableReader& r) {
    r.Numbers("points", c.crossval.points);
    r.Texts("sets", c.crossval.sets);
    r.Numbers("amplitudes", c.crossval.amplitudes);
  });
  section("report", [&](TableReader& r) {
    long long bins = c.report.fabric_bins;
    r.Flag("figures", c.report.figures);
    r.Integer("fabric_bins", bins);
    Require(bins >= 2 && bins <= 3600,
            "config " + path + ": report.fabric_bins = " + std::to_string(bins) + ": must be in [2, 3600]");
    c.report.fabric_bins = static_cast<int>(bins);
  });
}

}  // namespace

void ReproduceConfig::Validate() const {
  Require(preset == "quick" || preset == "paper", "preset = " + preset + ": expected quick or paper");
  Require(assembly.n > 0, "assembly.n = " + std::to_string(assembly.n) + ": must be > 0");
  CheckPositive(assembly.kappa, "assembly.kappa");
  Require(assembly.method == "dem" || assembly.method == "minimize",
          "assembly.method = " + assembly.method + ": expected dem or minimize");
  CheckPositive(assembly.tol, "assembly.tol");
  Require(std::isfinite(biaxial.mu) && biaxial.mu >= 0, "biaxial.mu = " + Num(biaxial.mu) + ": must be >= 0");
  CheckIncreasingPositive(biaxial.stops, "biaxial.stops", false);
  Require(biaxial.stops.front() > 1, "biaxial.stops = " + List(biaxial.stops) + ": every stop must be > 1");
  CheckPositive(biaxial.inertia, "biaxial.inertia");
  CheckPositive(biaxial.tol, "biaxial.tol");
  CheckSets(probes.sets, "probes.sets");
  Require(std::count(probes.sets.begin(), probes.sets.end(), "inplane") > 0,
          "probes.sets: must contain inplane (the flow rule and yield fit need it)");
  CheckIncreasingPositive(probes.amplitudes, "probes.amplitudes", false);
  CheckPositive(probes.base, "probes.base");
  CheckPositive(probes.tol, "probes.tol");
  Require(probes.workers >= 0, "probes.workers = " + std::to_string(probes.workers) + ": must be >= 0");
  for (double p : crossval.points) {
    bool found = false;
    for (double s : biaxial.stops) found = found || std::abs(s - p) < 1e-9;
    Require(found, "crossval.points: " + Num(p) + " is not one of biaxial.stops " + List(biaxial.stops));
  }
  if (!crossval.points.empty()) {
    CheckSets(crossval.sets, "crossval.sets");
    CheckIncreasingPositive(crossval.amplitudes, "crossval.amplitudes", false);
  }
  Require(report.fabric_bins >= 2, "report.fabric_bins = " + std::to_string(report.fabric_bins) + ": must be >= 2");
  CheckIncreasingPositive(kappa_scan, "kappa_scan", true);
}

ReproduceConfig PresetConfig(const std::string& name) {
  ReproduceConfig c;
  if (name == "quick") return c;
  Require(name == "paper", "--preset " + name + ": expected quick or paper");
  c.preset = "paper";
  c.assembly.n = 5600;
  c.probes.amplitudes = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  c.crossval.amplitudes = {1, 2, 4, 8, 12};
  return c;
}

void ApplyConfigFile(ReproduceConfig& config, const std::string& path) {
  toml::value root;
  try {
    root = toml::parse(path);
  } catch (const std::exception& e) {
    std::string what = e.what();
    if (const auto nl = what.find('\n'); nl != std::string::npos) what = what.substr(0, nl);
    throw InputError("config " + path + ": " + what);
  }
  Require(root.is_table(), "config " + path + ": not a TOML table");
  TableReader top(root, path, "");
  std::string preset = config.preset;
  top.Text("preset", preset);
  if (preset != config.preset) config = PresetConfig(preset);
  top.Numbers("kappa_scan", config.kappa_scan);
  for (const char* s : {"assembly", "biaxial", "probes", "crossval", "report"}) top.Known(s);
  top.Finish();
  ReadSections(config, root, path);
}

std::string ConfigToToml(const ReproduceConfig& c) {
  std::ostringstream o;
  o << "# granprobe reproduce: effective configuration\n"
    << "preset = \"" << c.preset << "\"\n"
    << "kappa_scan = " << List(c.kappa_scan) << "\n\n"
    << "[assembly]\n"
    << "n = " << c.assembly.n << "\n"
    << "kappa = " << Num(c.assembly.kappa) << "\n"
    << "seed = " << c.assembly.seed << "\n"
    << "method = \"" << c.assembly.method << "\"\n"
    << "tol = " << Num(c.assembly.tol) << "\n\n"
    << "[biaxial]\n"
    << "mu = " << Num(c.biaxial.mu) << "\n"
    << "stops = " << List(c.biaxial.stops) << "\n"
    << "inertia = " << Num(c.biaxial.inertia) << "\n"
    << "tol = " << Num(c.biaxial.tol) << "\n\n"
    << "[probes]\n"
    << "sets = " << List(c.probes.sets) << "\n"
    << "amplitudes = " << List(c.probes.amplitudes) << "\n"
    << "base = " << Num(c.probes.base) << "\n"
    << "tol = " << Num(c.probes.tol) << "\n"
    << "workers = " << c.probes.workers << "\n\n"
    << "[crossval]\n"
    << "points = " << List(c.crossval.points) << "\n"
    << "sets = " << List(c.crossval.sets) << "\n"
    << "amplitudes = " << List(c.crossval.amplitudes) << "\n\n"
    << "[report]\n"
    << "figures = " << (c.report.figures ? "true" : "false") << "\n"
    << "fabric_bins = " << c.report.fabric_bins << "\n";
  return o.str();
}

nlohmann::json ConfigJson(const ReproduceConfig& c) {
  using nlohmann::json;
  return json{{"preset", c.preset},
              {"kappa_scan", c.kappa_scan},
              {"assembly",
               {{"n", c.assembly.n},
                {"kappa", c.assembly.kappa},
                {"seed", c.assembly.seed},
                {"method", c.assembly.method},
                {"tol", c.assembly.tol}}},
              {"biaxial",
               {{"mu", c.biaxial.mu},
                {"stops", c.biaxial.stops},
                {"inertia", c.biaxial.inertia},
                {"tol", c.biaxial.tol}}},
              {"probes",
               {{"sets", c.probes.sets},
                {"amplitudes", c.probes.amplitudes},
                {"base", c.probes.base},
                {"tol", c.probes.tol},
                {"workers", c.probes.workers}}},
              {"crossval",
               {{"points", c.crossval.points},
                {"sets", c.crossval.sets},
                {"amplitudes", c.crossval.amplitudes}}},
              {"report", {{"figures", c.report.figures}, {"fabric_bins", c.report.fabric_bins}}}};
}

std::vector<double> ParsePositiveList(const std::string& text, const std::string& what) {
  std::vector<double> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    Require(!item.empty() && end && *end == '\0' && std::isfinite(x) && x > 0,
            what + " " + text + ": '" + item + "' is not a number > 0");
    out.push_back(x);
  }
  Require(!out.empty(), what + ": expected a comma-separated list of numbers");
  return out;
}

}  // namespace granprobe
