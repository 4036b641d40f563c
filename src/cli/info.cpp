// `granprobe info STATE [--json]`: a summary of a state file (DESIGN.md §9).
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/io/state_file.h"
#include "src/model/observables.h"

namespace granprobe::cli {

namespace {

struct InfoArgs {
  std::string state;
  bool json = false;
};

// A ratio that is undefined for a packing without stress (a gas: σ = 0) is reported as
// JSON null / "undefined", never as NaN or inf.
nlohmann::json Finite(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }
std::string Text(double x) {
  if (!std::isfinite(x)) return "undefined (no stress)";
  std::ostringstream o;
  o << std::setprecision(6) << x;
  return o.str();
}

nlohmann::json Rows(const Mat2& m) {
  return nlohmann::json::array({{m(0, 0), m(0, 1)}, {m(1, 0), m(1, 1)}});
}

void RunInfo(const InfoArgs& args) {
  const State st = ReadState(args.state);
  const int n = st.NumDisks();
  const auto rattler = FindRattlers(st);
  const Coordination z = ComputeCoordination(st, rattler);
  const Residuals res = ComputeResiduals(st, rattler);
  // As `probe` reads the state: the stored forces differ from those of the stored positions by
  // the positions' rounding (ResidualsOfPositions).
  const Residuals reread = ResidualsOfPositions(st);
  const Vec3 sigma = StressVec3(st);
  const Vec3 strain = StrainVec3(st.cell, st.reference_cell) + Vec3::Zero();  // no "-0"
  // Principal values of the symmetric stress: p = (σ1 + σ2)/2, q = (σ1 − σ2)/2.
  const double s12 = sigma[2] / std::sqrt(2.0);
  const double p = 0.5 * (sigma[0] + sigma[1]);
  const double q = std::hypot(0.5 * (sigma[0] - sigma[1]), s12);
  const double phi = SolidFraction(st);
  const double sliding = SlidingFraction(st);
  const double rattler_fraction = static_cast<double>(z.n_rattlers) / n;
  const double pressure = st.params.pressure;

  if (args.json) {
    nlohmann::json j;
    j["n"] = n;
    j["n_rattlers"] = z.n_rattlers;
    j["rattler_fraction"] = rattler_fraction;
    j["n_contacts"] = z.n_contacts;
    j["n_backbone_contacts"] = z.n_backbone_contacts;
    j["solid_fraction"] = phi;
    j["z"] = z.z;
    j["z_backbone"] = z.z_backbone;
    j["stress"] = {sigma[0] / pressure, sigma[1] / pressure, sigma[2] / pressure};
    j["stress_ratio"] = Finite(sigma[1] / sigma[0]);
    j["p"] = p / pressure;
    j["q"] = q / pressure;
    j["q_over_p"] = Finite(q / p);
    j["strain"] = {strain[0], strain[1], strain[2]};
    j["max_force_residual"] = res.max_force;
    j["max_moment_residual"] = res.max_moment;
    j["max_stress_residual"] = res.max_stress_error;
    j["reevaluated_residuals"] = {{"max_force", reread.max_force},
                                  {"max_moment", reread.max_moment},
                                  {"max_stress", reread.max_stress_error}};
    j["sliding_fraction"] = sliding;
    j["kappa"] = st.params.Kappa();
    j["mu"] = st.params.mu;
    j["kt_over_kn"] = st.params.kt / st.params.kn;
    j["parameters"] = {{"kn", st.params.kn},           {"kt", st.params.kt},
                       {"mu", st.params.mu},           {"zeta", st.params.zeta},
                       {"density", st.params.density}, {"pressure", st.params.pressure}};
    j["cell"] = Rows(st.cell.h());
    j["reference_cell"] = Rows(st.reference_cell.h());
    j["cell_rate"] = Rows(st.cell_rate);
    j["area"] = st.cell.Area();
    nlohmann::json control = nlohmann::json::array();
    for (int a = 0; a < 3; ++a)
      control.push_back({{"mode", st.control.IsStressControlled(a) ? "stress" : "strain_rate"},
                         {"value", st.control.value[a]}});
    j["control"] = control;
    j["time"] = st.time;
    j["step"] = st.step;
    j["schema_version"] = kStateSchemaVersion;
    j["provenance"] = {{"command", st.provenance.command},
                       {"version", st.provenance.version},
                       {"seed", st.provenance.seed},
                       {"created", st.provenance.created}};
    nlohmann::json extra = nlohmann::json::array();
    for (const auto& [name, values] : st.extra) extra.push_back(name);
    j["extra"] = extra;
    PrintJson(j);
    return;
  }

  std::ostringstream o;
  o << std::setprecision(6);
  const Mat2& h = st.cell.h();
  o << "state            " << args.state << " (schema " << kStateSchemaVersion << ")\n";
  o << "provenance       " << (st.provenance.command.empty() ? "-" : st.provenance.command)
    << "\n                 version "
    << (st.provenance.version.empty() ? "-" : st.provenance.version) << ", seed "
    << st.provenance.seed << ", created "
    << (st.provenance.created.empty() ? "-" : st.provenance.created) << "\n";
  o << "disks            N = " << n << ", rattlers " << z.n_rattlers << " ("
    << 100 * rattler_fraction << " %)\n";
  o << "cell             h = [[" << h(0, 0) << ", " << h(0, 1) << "], [" << h(1, 0) << ", "
    << h(1, 1) << "]], area " << st.cell.Area() << "\n";
  o << "strain           (e11, e22, sqrt2 e12) = (" << strain[0] << ", " << strain[1] << ", "
    << strain[2] << ") relative to the reference cell\n";
  o << "solid fraction   " << phi << "\n";
  o << "contacts         " << z.n_contacts << " (" << z.n_backbone_contacts
    << " in the backbone), z = " << z.z << ", z_backbone = " << z.z_backbone << "\n";
  o << "sliding fraction " << sliding << "\n";
  o << "stress / P       (s11, s22, sqrt2 s12) = (" << sigma[0] / pressure << ", "
    << sigma[1] / pressure << ", " << sigma[2] / pressure << ")\n"
    << "                 s22/s11 = " << Text(sigma[1] / sigma[0]) << ", p = " << p / pressure
    << ", q = " << q / pressure << ", q/p = " << Text(q / p) << "\n";
  o << "residuals        max |F| = " << res.max_force << " P.d, max |moment| = " << res.max_moment
    << " P.d^2, max |s - target| = " << res.max_stress_error << " P (non-rattlers)\n"
    << "                 re-evaluated from the positions (probe's check): max |F| = " << reread.max_force
    << " P.d, max |moment| = " << reread.max_moment << " P.d^2, max |s - target| = " << reread.max_stress_error
    << " P\n";
  o << "parameters       kappa = " << st.params.Kappa() << ", mu = " << st.params.mu
    << ", kt/kn = " << st.params.kt / st.params.kn << ", zeta = " << st.params.zeta
    << ", density = " << st.params.density << ", P = " << pressure << "\n";
  o << "control         ";
  const char* names[3] = {"11", "22", "12"};
  for (int a = 0; a < 3; ++a)
    o << ' ' << names[a] << (st.control.IsStressControlled(a) ? ": stress " : ": strain rate ")
      << st.control.value[a] << (a < 2 ? "," : "\n");
  o << "time, step       " << st.time << ", " << st.step << "\n";
  if (!st.extra.empty()) {
    o << "extra           ";
    for (const auto& [name, values] : st.extra) o << ' ' << name << "[" << values.size() << "]";
    o << "\n";
  }
  std::cout << o.str();
}

}  // namespace

void RegisterInfo(CLI::App& app) {
  auto args = std::make_shared<InfoArgs>();
  auto* sub = app.add_subcommand("info",
                                 "Summary of a state file: N, cell, solid fraction, "
                                 "coordination, rattlers, stress, residuals");
  sub->add_option("state", args->state, "state file (HDF5)")->required();
  sub->add_flag("--json", args->json, "machine-readable output (JSON)");
  sub->callback([args] { RunInfo(*args); });
}

}  // namespace granprobe::cli
