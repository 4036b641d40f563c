// Test states for the probe tests (probe_test, cross_validation_test): a 300-disk packing at
// κ = 10³ assembled by the explicit DEM (μ = 0, seed 3), a short biaxial test (μ = 0.3, inertia
// number 10⁻³) stopped and equilibrated at σ22/σ11 = 1.2 and 1.4, each stop polished by the
// quasistatic solver to 10⁻¹¹ so that both engines start from the same exact equilibrium.
// Built once per test executable (a few seconds).
#pragma once
#include <cstdio>
#include <map>
#include <stdexcept>

#include "solvers/dem/dem_solver.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/observables.h"
#include "src/protocols/assembly.h"
#include "src/protocols/biaxial.h"

namespace granprobe::testing {

inline const State& ProbeTestState(double ratio) {
  static const std::map<double, State> states = [] {
    AssemblyOptions ao;
    ao.n = 300;
    ao.kappa = 1e3;
    ao.seed = 3;
    State st = MakeAssemblyGas(ao);
    DemSolverOptions dso;
    dso.relaxation.drag = 0.01;  // the assembly's tuned drag (docs/dem.md)
    DemSolver assembler(dso);
    const AdvanceSummary a = Assemble(st, assembler, ao);
    if (!a.ok()) throw std::runtime_error("probe fixture: assembly failed: " + a.BriefReport());
    BiaxialOptions bo;
    bo.stops = {1.2, 1.4};
    bo.inertia = 1e-3;
    bo.tol = 1e-6;
    DemSolver dem;
    std::map<double, State> out;
    BiaxialCallbacks cb;
    cb.on_stop = [&](const State& s, int, double r) { out[r] = s; };
    const BiaxialSummary b = RunBiaxial(st, dem, bo, cb);
    if (!b.ok()) throw std::runtime_error("probe fixture: biaxial failed: " + b.BriefReport());
    QuasistaticOptions q;
    q.tol = 1e-11;
    for (auto& [r, s] : out) {
      const Vec3 sig = StressVec3(s);
      s.control = s.control.WithStress({sig[0], sig[1], sig[2]});
      const StepResult p = Polish(s, q);
      if (!p.summary.ok()) throw std::runtime_error("probe fixture: polish failed: " + p.summary.BriefReport());
      s = p.state;
      const Vec3 sig1 = StressVec3(s);
      s.control = s.control.WithStress({sig1[0], sig1[1], sig1[2]});
      std::printf("  fixture q%.1f: %d disks, %zu contacts, sigma (%.6f, %.6f, %.2e), residual %.2e, sliding %.4f\n", r,
                  s.NumDisks(), s.contacts.size(), sig1[0], sig1[1], sig1[2],
                  ComputeResiduals(s, FindRattlers(s)).Max(), SlidingFraction(s));
    }
    return out;
  }();
  return states.at(ratio);
}

}  // namespace granprobe::testing
