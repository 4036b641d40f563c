// States shared by the quasistatic tests (Newton and Ipopt): built once per test binary.
#pragma once
#include <cstdio>
#include <memory>

#include "solvers/minimize/minimize_enthalpy.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/contacts.h"
#include "src/model/observables.h"
#include "tests/test_util.h"

namespace granprobe::testing {

inline Parameters QsParams(double kn, double mu) {
  Parameters p;
  p.kn = p.kt = kn;
  p.mu = mu;
  return p;
}

// Hexagonal lattice of equal disks (R = 0.5, K_T = K_N = kn, μ = 0.3) stress-controlled at
// its own (isotropic) stress: an exact equilibrium.
inline State QsLattice(double kn, double overlap, int nx = 6, int ny = 6) {
  State st = HexagonalLattice(nx, ny, 0.5, overlap, QsParams(kn, 0.3));
  EvaluateContacts(st);
  const Vec3 s = StressVec3(st);
  st.control = st.control.WithStress({s[0], s[1], s[2]});
  return st;
}

// A frictionless packing by enthalpy minimization (250 disks, κ = 10³), polished by Newton to
// 10⁻¹², then μ = 0.3 with δ = 0.
inline const State& QsPacking() {
  static const std::unique_ptr<State> st = [] {
    auto s = std::make_unique<State>(RandomGas(250, 0.4, 7, QsParams(1e3, 0.0)));
    EnthalpyMinimizationOptions o;
    o.tol = 1e-11;
    const EnthalpyMinimizationSummary sum = MinimizeEnthalpy(*s, o);
    std::printf("  packing: %s\n", sum.BriefReport().c_str());
    // The minimizer may stop short of 10⁻¹¹: polish the frictionless equilibrium by Newton.
    QuasistaticOptions po;
    po.tol = 1e-12;
    const StepResult polished = Polish(*s, po);
    std::printf("  polished: %s\n", polished.summary.BriefReport().c_str());
    if (polished.summary.ok()) *s = polished.state;
    s->params.mu = 0.3;
    for (Contact& c : s->contacts) c.delta = 0.0;
    EvaluateContacts(*s);
    return s;
  }();
  return *st;
}

}  // namespace granprobe::testing
