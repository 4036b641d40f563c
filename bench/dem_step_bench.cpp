// Cost of one explicit DEM step on a dense 5600-disk packing at z ≈ 4 (one core), for the
// side-by-side comparison with LAMMPS (bench/lammps_side_by_side.sh, docs/performance.md).
//
// The packing: GRANPROBE_BENCH_STATE (a state file), else dem_bench_packing.h5 in the working
// directory, assembled once (frictionless, κ = 10⁴, seed 1) if missing. As in the LAMMPS runs,
// μ = 0.3 is switched on, the contact normal damping is on, no global drag.
//   BM_DemStepNve:    fixed cell (LAMMPS in.nve)
//   BM_DemStepDeform: ε22 at a constant rate (I = 10⁻³), σ11 = P stress-controlled
//                     (LAMMPS in.deform: fix deform + Berendsen)
// Counter time_per_disk_step = wall time per step / N (printed in ns).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <numbers>

#include "solvers/dem/dem_engine.h"
#include "solvers/dem/dem_solver.h"
#include "src/io/state_file.h"
#include "src/protocols/assembly.h"

namespace granprobe {
namespace {

const State& Packing() {
  static const State packing = [] {
    const char* env = std::getenv("GRANPROBE_BENCH_STATE");
    const std::string path = env ? env : "dem_bench_packing.h5";
    State st;
    if (std::filesystem::exists(path)) {
      st = ReadState(path);
    } else {
      std::cerr << "dem_step_bench: assembling a 5600-disk packing into " << path << " (once)\n";
      AssemblyOptions o;
      o.n = 5600;
      st = MakeAssemblyGas(o);
      DemSolverOptions so;
      so.relaxation.drag = 0.01;
      DemSolver solver(so);
      Assemble(st, solver, o);
      WriteState(st, path);
    }
    st.params.mu = 0.3;
    ClearDemData(st);
    return st;
  }();
  return packing;
}

void Run(benchmark::State& bs, const Control& control) {
  State st = Packing();
  st.control = control;
  DemOptions opt;  // contact damping on, no drag
  DemEngine engine(st, opt);
  engine.Run(200);  // warm up
  const int rebuilds0 = engine.rebuilds();
  for (auto _ : bs) engine.Step();
  const double n = st.NumDisks();
  bs.counters["time_per_disk_step"] =
      benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  bs.counters["disks"] = n;
  bs.counters["contacts"] = engine.Observe().n_contacts;
  bs.counters["pairs"] = engine.num_pairs();
  bs.counters["rebuilds"] = engine.rebuilds() - rebuilds0;
}

void BM_DemStepNve(benchmark::State& bs) {
  Control c;
  c.mode.fill(ControlMode::kStrainRate);
  c.value = {0.0, 0.0, 0.0};
  Run(bs, c);
}

void BM_DemStepDeform(benchmark::State& bs) {
  const double md = std::numbers::pi / 4.0;
  Control c;
  c.mode = {ControlMode::kStress, ControlMode::kStrainRate, ControlMode::kStrainRate};
  c.value = {1.0, 1e-3 / std::sqrt(md), 0.0};
  Run(bs, c);
}

BENCHMARK(BM_DemStepNve)->Unit(benchmark::kMicrosecond)->MinTime(5.0);
BENCHMARK(BM_DemStepDeform)->Unit(benchmark::kMicrosecond)->MinTime(5.0);

}  // namespace
}  // namespace granprobe

BENCHMARK_MAIN();
