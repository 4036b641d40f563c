// Enthalpy-minimization assembly (issue 4): 5600 disks, κ = 10⁴, residual 10⁻⁹, from the random
// assembly gas at solid fraction 0.4 (ipopt: 300 disks), for each minimizer; plus the cost of one H/∇H evaluation.
// Results: docs/performance.md, section "Enthalpy minimization".
//   build-*/bench/minimize_bench [--benchmark_filter=lbfgs]
#include <benchmark/benchmark.h>

#include <cstdio>

#include "solvers/minimize/enthalpy.h"
#include "solvers/minimize/enthalpy_assembly.h"
#include "src/protocols/assembly.h"

namespace granprobe {
namespace {

// The gas of `granprobe assemble` (MakeAssemblyGas: φ = 0.4, μ = 0, P = 1, K_T = K_N = κ).
State Gas(int n, std::uint64_t seed, double kappa) {
  AssemblyOptions o;
  o.n = n;
  o.seed = seed;
  o.kappa = kappa;
  return MakeAssemblyGas(o);
}

void BM_Assemble(benchmark::State& bs, const char* minimizer) {
  const int n = static_cast<int>(bs.range(0));
  const double kappa = static_cast<double>(bs.range(1));
  MinimizeAssemblySummary s;
  for (auto _ : bs) {
    bs.PauseTiming();
    State st = Gas(n, 1, kappa);
    bs.ResumeTiming();
    MinimizeAssemblyOptions o;
    o.minimizer = minimizer;
    s = AssembleByMinimization(st, o);
    benchmark::DoNotOptimize(st.s.data());
  }
  bs.counters["evaluations"] = static_cast<double>(s.evaluations);
  bs.counters["newton"] = s.newton_iterations;
  bs.counters["residual"] = std::max(s.max_force_residual, s.stress_residual);
  bs.counters["phi"] = s.solid_fraction;
  bs.counters["z_backbone"] = s.z_backbone;
  bs.counters["converged"] = s.status == MinimizeAssemblySummary::Status::kConverged;
  std::fprintf(stderr, "%s N=%d kappa=%g: %s\n", minimizer, n, kappa, s.BriefReport().c_str());
}

void BM_EvaluateEnthalpy(benchmark::State& bs) {
  State st = Gas(5600, 1, 1e4);
  MinimizeAssemblyOptions o;
  AssembleByMinimization(st, o);
  EnthalpyOptions eo;
  EnthalpyProblem problem(st, eo);
  std::vector<double> x = problem.InitialPoint(), g;
  for (auto _ : bs) benchmark::DoNotOptimize(problem.Evaluate(x, g));
  bs.counters["pairs"] = static_cast<double>(problem.active_pairs().size());
}

BENCHMARK_CAPTURE(BM_Assemble, lbfgs, "lbfgs")->Args({5600, 10000})->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Assemble, fire, "fire")->Args({5600, 10000})->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Assemble, ipopt, "ipopt")->Args({300, 10000})->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK(BM_EvaluateEnthalpy)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace granprobe

BENCHMARK_MAIN();
