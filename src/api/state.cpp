// Public states (include/granprobe/state.h) over the internal State.
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include <granprobe/state.h>
#include <granprobe/version.h>
#include "src/api/convert.h"
#include "src/io/csv_import.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "src/model/state.h"

namespace granprobe::api {

const char* Version() { return GRANPROBE_VERSION_STRING; }

granprobe::Parameters FromApi(const Parameters& p) {
  granprobe::Parameters q;
  q.kn = p.kn;
  q.kt = p.kt;
  q.mu = p.mu;
  q.zeta = p.zeta;
  q.density = p.density;
  q.pressure = p.pressure;
  return q;
}

Parameters ToApi(const granprobe::Parameters& p) {
  return Parameters{p.kn, p.kt, p.mu, p.zeta, p.density, p.pressure};
}

void Parameters::Validate() const { FromApi(*this).Validate(); }

void StateArrays::Validate() const {
  Require(positions.size() % 2 == 0,
          "positions: expected N×2 values, got " + std::to_string(positions.size()));
  const std::size_t n = positions.size() / 2;
  Require(n > 0, "positions: no disks");
  Require(radii.size() == n, "radii: expected " + std::to_string(n) + " values (one per disk), got " +
                                 std::to_string(radii.size()));
  for (std::size_t i = 0; i < positions.size(); ++i)
    Require(std::isfinite(positions[i]), "positions: row " + std::to_string(i / 2) + " is not finite");
  for (std::size_t i = 0; i < n; ++i)
    Require(std::isfinite(radii[i]) && radii[i] > 0,
            "radii: radius " + std::to_string(i) + " = " + FormatNumber(radii[i]) + ": must be finite and > 0");
  for (double x : cell) Require(std::isfinite(x), "cell: not finite");
  const double det = cell[0] * cell[3] - cell[1] * cell[2];
  Require(det > 0, "cell: det h = " + FormatNumber(det) + ": must be > 0");
  parameters.Validate();
}

State::State() : state_(std::make_unique<granprobe::State>()) {}
State::State(granprobe::State&& state) : state_(std::make_unique<granprobe::State>(std::move(state))) {}
State::State(const State& other) : state_(std::make_unique<granprobe::State>(*other.state_)) {}
State::State(State&& other) noexcept = default;
State& State::operator=(const State& other) {
  if (this != &other) state_ = std::make_unique<granprobe::State>(*other.state_);
  return *this;
}
State& State::operator=(State&& other) noexcept = default;
State::~State() = default;

State State::Load(const std::string& path) { return State(ReadState(path)); }
void State::Save(const std::string& path) const { WriteState(*state_, path); }

int State::NumDisks() const { return state_->NumDisks(); }

std::vector<double> State::Positions() const {
  std::vector<double> out(2 * state_->NumDisks());
  for (int i = 0; i < state_->NumDisks(); ++i) {
    const Vec2 x = state_->Position(i);
    out[2 * i] = x[0];
    out[2 * i + 1] = x[1];
  }
  return out;
}

std::vector<double> State::Radii() const { return state_->radius; }
std::vector<double> State::Rotations() const { return state_->theta; }
Mat2 State::Cell() const { return ToApi(state_->cell.h()); }
Mat2 State::ReferenceCell() const { return ToApi(state_->reference_cell.h()); }
api::Parameters State::Parameters() const { return ToApi(state_->params); }
Vec3 State::Stress() const { return ToApi(StressVec3(*state_)); }
std::uint64_t State::Checksum() const { return StateChecksum(*state_); }

std::vector<Contact> State::Contacts() const {
  std::vector<Contact> out;
  out.reserve(state_->contacts.size());
  for (const auto& c : state_->contacts)
    out.push_back(Contact{c.i, c.j, {c.k[0], c.k[1]}, c.delta, c.fn, c.ft, c.sliding});
  return out;
}

StateResiduals State::ReevaluatedResiduals() const {
  const Residuals r = ResidualsOfPositions(*state_);
  return StateResiduals{r.max_force, r.max_moment, r.max_stress_error};
}

StateInfo State::Info() const {
  const granprobe::State& st = *state_;
  StateInfo info;
  const auto rattler = FindRattlers(st);
  const Coordination z = ComputeCoordination(st, rattler);
  const Residuals res = ComputeResiduals(st, rattler);
  const granprobe::Vec3 sigma = StressVec3(st);
  const granprobe::Vec3 strain = StrainVec3(st.cell, st.reference_cell) + granprobe::Vec3::Zero();
  const double pressure = st.params.pressure;
  const double s12 = sigma[2] / std::sqrt(2.0);
  info.n = st.NumDisks();
  info.n_rattlers = z.n_rattlers;
  info.n_contacts = z.n_contacts;
  info.n_backbone_contacts = z.n_backbone_contacts;
  info.solid_fraction = SolidFraction(st);
  info.z = z.z;
  info.z_backbone = z.z_backbone;
  info.stress = ToApi(granprobe::Vec3(sigma / pressure));
  info.stress_ratio = sigma[1] / sigma[0];
  info.p = 0.5 * (sigma[0] + sigma[1]) / pressure;
  info.q = std::hypot(0.5 * (sigma[0] - sigma[1]), s12) / pressure;
  info.strain = ToApi(strain);
  info.max_force_residual = res.max_force;
  info.max_moment_residual = res.max_moment;
  info.max_stress_residual = res.max_stress_error;
  info.sliding_fraction = SlidingFraction(st);
  info.kappa = st.params.Kappa();
  return info;
}

std::string StateInfo::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%d disks (%d rattlers), z = %.4g, solid fraction %.4g, sigma22/sigma11 = %.4g, "
                "max|F| %.3g", n, n_rattlers, z, solid_fraction, stress_ratio, max_force_residual);
  return buf;
}

void RequireDisks(const State& state, const char* function) {
  Require(state.NumDisks() > 0, std::string(function) + ": state: no disks");
}

State StateFromArrays(const StateArrays& arrays) {
  arrays.Validate();
  DiskTable disks;
  const std::size_t n = arrays.radii.size();
  disks.position.resize(n);
  for (std::size_t i = 0; i < n; ++i) disks.position[i] = Vec2(arrays.positions[2 * i], arrays.positions[2 * i + 1]);
  disks.radius = arrays.radii;
  return State(StateFromDisks(disks, granprobe::Cell(FromApi(arrays.cell)), FromApi(arrays.parameters)));
}

}  // namespace granprobe::api
