#include "src/model/state.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <numbers>
#include <string>

#include "src/model/error.h"

namespace granprobe {

double State::Mass(int i) const { return params.density * std::numbers::pi * radius[i] * radius[i]; }

void State::Resize(int n) {
  radius.resize(n, 0.0);
  s.resize(n, Vec2::Zero());
  theta.resize(n, 0.0);
  v.resize(n, Vec2::Zero());
  omega.resize(n, 0.0);
}

void State::EraseExtra(const std::string& prefix) {
  for (auto it = extra.begin(); it != extra.end();)
    it = it->first.rfind(prefix, 0) == 0 ? extra.erase(it) : std::next(it);
}

void State::Validate() const {
  params.Validate();
  const size_t n = radius.size();
  Require(n > 0, "state has no disks");
  Require(s.size() == n && theta.size() == n && v.size() == n && omega.size() == n,
          "state per-disk arrays have different lengths");
  // Messages composed on failure only: this runs on every state read and every sub-step's system.
  for (size_t i = 0; i < n; ++i) {
    const auto at = [i] { return " of disk " + std::to_string(i); };
    RequireElse(std::isfinite(radius[i]) && radius[i] > 0, [&] { return "radius" + at() + " must be finite and > 0"; });
    RequireElse(s[i].allFinite(), [&] { return "position" + at() + " is not finite"; });
    RequireElse(std::isfinite(theta[i]) && v[i].allFinite() && std::isfinite(omega[i]),
                [&] { return "rotation or velocity" + at() + " is not finite"; });
  }
  for (size_t c = 0; c < contacts.size(); ++c) {
    const Contact& ct = contacts[c];
    const auto at = [c] { return " of contact " + std::to_string(c); };
    RequireElse(ct.i >= 0 && ct.j >= 0 && ct.i < static_cast<int>(n) && ct.j < static_cast<int>(n) && ct.i != ct.j,
                [&] { return "disk index" + at() + " out of range"; });
    RequireElse(std::isfinite(ct.delta) && std::isfinite(ct.fn) && std::isfinite(ct.ft),
                [&] { return "history or force" + at() + " is not finite"; });
  }
  Require(cell_rate.allFinite(), "cell rate is not finite");
  for (const auto& [name, values] : extra)
    for (size_t e = 0; e < values.size(); ++e)
      RequireElse(std::isfinite(values[e]),
                  [&] { return "extra data '" + name + "' is not finite at element " + std::to_string(e); });
  for (double x : control.value) Require(std::isfinite(x), "control value is not finite");
}

Provenance NewProvenance(const std::string& command, std::uint64_t seed) {
  Provenance p;
  p.command = command;
  p.version = GRANPROBE_VERSION;
  p.seed = seed;
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  p.created = buf;
  return p;
}

}  // namespace granprobe
