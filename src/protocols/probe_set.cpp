#include "src/protocols/probe_set.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>

#include "src/io/parse.h"
#include "src/model/error.h"

namespace granprobe {

namespace {

std::string AngleLabel(int degrees, const char* suffix) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "a%03d%s", degrees, suffix);
  return buf;
}

Vec3 InPlane(double degrees) {
  const double a = degrees * std::numbers::pi / 180.0;
  return Vec3(std::cos(a), std::sin(a), 0.0);
}

}  // namespace

double ProbeDirection::AlphaDegrees() const {
  if (std::hypot(unit[0], unit[1]) < 1e-14) return std::numeric_limits<double>::quiet_NaN();
  double a = std::atan2(unit[1], unit[0]) * 180.0 / std::numbers::pi;
  if (a < 0) a += 360.0;
  if (a >= 360.0 - 1e-12) a = 0.0;
  return a;
}

std::vector<ProbeDirection> MakeProbeSet(const std::string& set, const Vec3& stress0,
                                         const std::string& directions_file) {
  std::vector<ProbeDirection> out;
  if (set == "inplane") {
    for (int a = 0; a < 360; a += 30) out.push_back({AngleLabel(a, ""), InPlane(a)});
  } else if (set == "outofplane") {
    for (int a = 0; a < 360; a += 45)
      for (int sign : {+1, -1}) {
        Vec3 d = InPlane(a);
        d[2] = sign;  // δσ3 = ±√(δσ1² + δσ2²)
        out.push_back({AngleLabel(a, sign > 0 ? "+" : "-"), d.normalized()});
      }
  } else if (set == "shear") {
    out.push_back({"shear+", Vec3(0, 0, 1)});
    out.push_back({"shear-", Vec3(0, 0, -1)});
  } else if (set == "neutral") {
    Require(stress0.allFinite() && stress0.norm() > 0, "neutral probes need a non-zero state stress");
    out.push_back({"neutral+", stress0.normalized()});
    out.push_back({"neutral-", -stress0.normalized()});
  } else if (set == "custom") {
    Require(!directions_file.empty(), "--set custom needs --directions FILE");
    out = ReadDirectionsFile(directions_file);
  } else {
    throw InputError("unknown probe set '" + set +
                     "' (expected inplane, outofplane, shear, neutral or custom)");
  }
  return out;
}

std::vector<ProbeDirection> ReadDirectionsFile(const std::string& path) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), "cannot open directions file: " + path);
  std::string line;
  Require(static_cast<bool>(std::getline(in, line)), path + ": empty directions file");
  const auto header = SplitFields(line, ',');
  int c1 = -1, c2 = -1, c3 = -1, cl = -1;
  for (int c = 0; c < static_cast<int>(header.size()); ++c) {
    if (header[c] == "dsig1") c1 = c;
    if (header[c] == "dsig2") c2 = c;
    if (header[c] == "dsig3") c3 = c;
    if (header[c] == "label") cl = c;
  }
  Require(c1 >= 0 && c2 >= 0 && c3 >= 0, path + ":1: header must name columns dsig1,dsig2,dsig3");
  std::vector<ProbeDirection> out;
  for (int lineno = 2; std::getline(in, line); ++lineno) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(lineno);
    const auto f = SplitFields(line, ',');
    Require(f.size() == header.size(), where + ": expected " + std::to_string(header.size()) +
                                           " columns, got " + std::to_string(f.size()));
    const Vec3 d(ParseNumber(f[c1], where), ParseNumber(f[c2], where), ParseNumber(f[c3], where));
    Require(d.norm() > 0, where + ": zero direction");
    out.push_back({cl >= 0 ? f[cl] : "d" + std::to_string(out.size()), d.normalized()});
  }
  Require(!out.empty(), path + ": no directions");
  return out;
}

std::vector<double> ParseAmplitudes(const std::string& text) {
  const std::string where = "amplitudes '" + text + "'";
  std::vector<double> out;
  if (text.find(':') != std::string::npos) {
    const auto f = SplitFields(text, ':');
    Require(f.size() == 2 || f.size() == 3, where + ": expected a:b or a:b:step");
    const double a = ParseNumber(f[0], where), b = ParseNumber(f[1], where);
    const double step = f.size() == 3 ? ParseNumber(f[2], where) : 1.0;
    Require(step > 0 && a > 0 && b >= a, where + ": need 0 < a <= b and step > 0");
    Require((b - a) / step < 1e5, where + ": too many amplitudes");
    for (int i = 0; a + i * step <= b * (1 + 1e-12); ++i) out.push_back(a + i * step);
  } else {
    for (const auto& item : SplitFields(text, ',')) out.push_back(ParseNumber(item, where));
  }
  Require(!out.empty(), where + ": empty");
  for (size_t i = 0; i < out.size(); ++i) {
    Require(out[i] > 0, where + ": amplitudes must be > 0");
    Require(i == 0 || out[i] > out[i - 1], where + ": amplitudes must increase");
  }
  return out;
}

}  // namespace granprobe
