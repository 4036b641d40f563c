// Cost of the elastic moduli (issue 3): assembly of the sticking tangent, CHOLMOD supernodal
// factorization of K_uu, condensation onto the 3 cell strains. Packings: random gas (seed 1)
// jammed by enthalpy minimization at μ = 0, κ = 10⁴ (issue 4), then μ = 0.3 with δ = 0 —
// the frictional equilibrium the biaxial test starts from — for N = 1400 and 5600; N = 22400
// and 89600 are 2×2 and 4×4 periodic tilings of the 5600 packing (an exact equilibrium of the
// larger cell, with the same moduli). Generated once and cached as HDF5 state files in
// $GRANPROBE_BENCH_DIR (default: the system temporary directory).
//
//   build-*/bench/moduli_bench --benchmark_filter=Moduli/5600
// Counters: seconds per phase, nnz(L), CHOLMOD peak memory (MB), dofs.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

#include "solvers/minimize/enthalpy_assembly.h"
#include "src/analysis/moduli.h"
#include "src/io/state_file.h"
#include "src/model/tiling.h"
#include "src/model/contacts.h"
#include "src/protocols/random_gas.h"

namespace {

using namespace granprobe;


const State& Packing(int n) {
  static std::map<int, State> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  if (n == 22400 || n == 89600) {
    const int m = n == 22400 ? 2 : 4;
    State tiled = TileState(Packing(5600), m, m);
    return cache.emplace(n, std::move(tiled)).first->second;
  }
  const char* env = std::getenv("GRANPROBE_BENCH_DIR");
  const std::filesystem::path dir = env ? env : std::filesystem::temp_directory_path();
  const std::filesystem::path file = dir / ("granprobe_moduli_bench_" + std::to_string(n) + ".h5");
  State st;
  if (std::filesystem::exists(file)) {
    st = ReadState(file.string());
  } else {
    Parameters p;
    p.kn = p.kt = 1e4;
    p.mu = 0.0;
    RandomGasOptions go;
    go.n = n;
    go.seed = 1;
    st = MakeRandomGas(go, p);
    const MinimizeAssemblySummary sum = AssembleByMinimization(st, MinimizeAssemblyOptions{});
    std::fprintf(stderr, "packing N = %d: %s\n", n, sum.BriefReport().c_str());
    st.params.mu = 0.3;
    for (Contact& c : st.contacts) c.delta = 0.0;
    EvaluateContacts(st);
    WriteState(st, file.string());
  }
  return cache.emplace(n, std::move(st)).first->second;
}

void BM_Moduli(benchmark::State& bs) {
  const State& st = Packing(static_cast<int>(bs.range(0)));
  ModuliOptions options;
  options.ordering = static_cast<CholeskySolver::Ordering>(bs.range(1));
  ModuliSummary s;
  for (auto _ : bs) {
    s = ComputeModuli(st, options);
    benchmark::DoNotOptimize(s.C);
  }
  if (!s.ok()) bs.SkipWithError(s.message.c_str());
  bs.counters["assemble_s"] = s.assemble_seconds;
  bs.counters["analyze_s"] = s.analyze_seconds;
  bs.counters["factor_s"] = s.factor_seconds;
  bs.counters["solve_s"] = s.solve_seconds;
  bs.counters["dofs"] = s.n_dofs;
  bs.counters["nnzL"] = static_cast<double>(s.factor_nonzeros);
  bs.counters["peak_MB"] = s.peak_memory_bytes / 1e6;
  bs.counters["C11"] = s.c11;
  bs.counters["C33"] = s.c33;
  bs.counters["z_bb"] = s.z_backbone;
}
// Second argument: ordering (0 CHOLMOD default, 1 AMD, 2 METIS, 3 CHOLMOD nested dissection).
BENCHMARK(BM_Moduli)
    ->Name("Moduli")
    ->ArgNames({"N", "ordering"})
    ->ArgsProduct({{1400, 5600, 22400, 89600}, {0, 1, 2, 3}})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
