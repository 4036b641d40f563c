// Quasistatic engine cost (issue 5, docs/performance.md): one probe direction's full path
// (12 amplitudes of 2√2·10⁻³ P on σ22, with sliding) on a frictional packing at κ = 10⁴,
// converged to 10⁻⁹, for N = 1400 and 5600. The packing is a frictionless enthalpy minimum
// (solvers/minimize) with μ = 0.3 switched on (δ = 0), built once per N outside the timing;
// or, if GRANPROBE_QS_BENCH_STATE names a state file (e.g. a DEM biaxial state of 5600 disks),
// that state for N = 5600 and its 2×2 periodic tiling (an exact equilibrium) for N = 22400.
// BM_InvestigationPoint runs every direction of the inplane, outofplane, shear and neutral
// sets (12 amplitudes each) on one solver (factor reuse across directions).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>

#include "solvers/minimize/minimize_enthalpy.h"
#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/model/tiling.h"
#include "src/model/contacts.h"
#include "src/io/state_file.h"
#include "src/protocols/probe_set.h"
#include "src/protocols/random_gas.h"

namespace granprobe {
namespace {


const State& Packing(int n) {
  static std::map<int, std::unique_ptr<State>> cache;
  auto& slot = cache[n];
  const char* file = std::getenv("GRANPROBE_QS_BENCH_STATE");
  if (!slot && file && (n == 5600 || n == 22400)) {
    slot = std::make_unique<State>(n == 5600 ? ReadState(file) : TileState(Packing(5600), 2, 2));
    return *slot;
  }
  if (!slot) {
    Parameters p;
    p.kn = p.kt = 1e4;
    p.mu = 0.0;
    RandomGasOptions g;
    g.n = n;
    g.solid_fraction = 0.4;
    g.seed = 1;
    slot = std::make_unique<State>(MakeRandomGas(g, p));
    EnthalpyMinimizationOptions o;
    o.tol = 1e-10;
    const auto s = MinimizeEnthalpy(*slot, o);
    std::fprintf(stderr, "packing N = %d: %s\n", n, s.BriefReport().c_str());
    slot->params.mu = 0.3;
    for (Contact& c : slot->contacts) c.delta = 0.0;
    EvaluateContacts(*slot);
  }
  return *slot;
}

// One direction (δσ⃗ along σ22), amplitudes 1..12, fresh solver (factorizations included).
void BM_ProbePathSigma22(benchmark::State& bs) {
  const State& st = Packing(static_cast<int>(bs.range(0)));
  QuasistaticOptions o;
  o.tol = 1e-9;
  o.keep_states = false;
  o.predictor = std::getenv("GRANPROBE_QS_BENCH_NO_PREDICTOR") == nullptr;  // A/B of the predictor
  const std::vector<double> amps{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  PathResult r;
  for (auto _ : bs) {
    try {
      r = FollowStressPath(st, Vec3(0, 1, 0), 2.828e-3, amps, o);
    } catch (const std::exception& e) {
      bs.SkipWithError(e.what());
      return;
    }
    if (!r.ok()) bs.SkipWithError(r.summary.message.c_str());
  }
  bs.counters["iterations"] = r.summary.iterations;
  bs.counters["factorizations"] = r.summary.factorizations;
  bs.counters["gmres"] = r.summary.krylov_iterations;
  bs.counters["substeps"] = r.summary.n_substeps;
  bs.counters["sliding_end"] = r.summary.n_sliding;
  bs.counters["residual"] = r.summary.residuals.Max();
}
BENCHMARK(BM_ProbePathSigma22)->Arg(1400)->Arg(5600)->Arg(22400)->Unit(benchmark::kMillisecond)->Iterations(1);

// A whole investigation point: inplane (12) + outofplane (16) + shear (2) + neutral (2)
// directions, amplitudes 1..12 each, one solver (the input polished once).
void BM_InvestigationPoint(benchmark::State& bs) {
  const State& st = Packing(static_cast<int>(bs.range(0)));
  QuasistaticOptions o;
  o.tol = 1e-9;
  o.keep_states = false;
  const std::vector<double> amps{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  int ok = 0, total = 0, factorizations = 0, iterations = 0, gmres = 0;
  for (auto _ : bs) {
    QuasistaticSolver solver(st, o);
    for (const char* set : {"inplane", "outofplane", "shear", "neutral"})
      for (const ProbeDirection& d : MakeProbeSet(set, solver.stress())) {
        const PathResult r = solver.FollowStressPath(d.unit, 2.828e-3 * st.params.pressure, amps);
        ++total;
        ok += r.ok();
        factorizations += r.summary.factorizations;
        iterations += r.summary.iterations;
        gmres += r.summary.krylov_iterations;
      }
  }
  bs.counters["directions"] = total;
  bs.counters["converged"] = ok;
  bs.counters["factorizations"] = factorizations;
  bs.counters["iterations"] = iterations;
  bs.counters["gmres"] = gmres;
}
BENCHMARK(BM_InvestigationPoint)->Arg(1400)->Arg(5600)->Unit(benchmark::kMillisecond)->Iterations(1);

// One elastic step (sticking only: a neutral probe of amplitude 1).
void BM_NeutralStep(benchmark::State& bs) {
  const State& st = Packing(static_cast<int>(bs.range(0)));
  QuasistaticOptions o;
  o.tol = 1e-9;
  const Vec3 s0 = StressVec3(st);
  StepResult r;
  for (auto _ : bs) {
    try {
      r = SolveStep(st, StressStep(s0 * (1 + 2.828e-3 / s0.norm())), o);
    } catch (const std::exception& e) {
      bs.SkipWithError(e.what());
      return;
    }
  }
  bs.counters["iterations"] = r.summary.iterations;
}
BENCHMARK(BM_NeutralStep)->Arg(1400)->Arg(5600)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace granprobe

BENCHMARK_MAIN();
