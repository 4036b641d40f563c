// Probe paths, quasistatic against the tuned explicit engine (issue 5 "What it must reach";
// docs/performance.md "Probes"). Input: a biaxial stop, $GRANPROBE_PROBE_STATE (e.g. the
// 5600-disk q1.80.h5 of `granprobe assemble` + `granprobe biaxial`), polished once by the
// quasistatic solver to 10⁻¹⁰ so that every engine starts from the same exact equilibrium.
//
//   Path/quasistatic      one direction (α = $GRANPROBE_PROBE_ALPHA, default 90°: σ22 up),
//                         12 amplitudes, tol 10⁻⁹, sliding included
//   Path/dem_tol1e-4      the same path, tuned explicit engine (target jump + overdamped cell,
//   Path/dem_tol1e-8/-9   drag 0.2), equilibrium to 10⁻⁴ / 10⁻⁸ / 10⁻⁹ at every amplitude
//   Point/quasistatic     a whole investigation point: inplane + outofplane + shear + neutral
//   Scaling/N             the quasistatic path on 2×2 and 4×4 periodic tilings of the state
//                         (an exact equilibrium of the larger cell), and DEM to 10⁻⁴ and 10⁻⁹ on 2×2
//
// One iteration each (a path is seconds to minutes); counters: wall seconds, amplitudes
// reached, iterations (Newton) or steps (DEM). A failure is reported, not hidden.
//   build-NAME/bench/probe_bench --benchmark_filter=Path
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <string>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "src/io/state_file.h"
#include "src/model/tiling.h"
#include "src/model/contacts.h"
#include "src/model/observables.h"
#include "src/protocols/dem_probe.h"
#include "src/protocols/probe.h"

namespace {

using namespace granprobe;

const double kBase = 2.0 * std::numbers::sqrt2 * 1e-3;
const std::vector<double> kAmplitudes = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}


// The polished input (nullptr + message if unavailable).
const State* Input(std::string* why) {
  static std::string message;
  static const std::unique_ptr<State> st = []() -> std::unique_ptr<State> {
    const char* path = std::getenv("GRANPROBE_PROBE_STATE");
    if (!path) {
      message = "set GRANPROBE_PROBE_STATE to a biaxial stop (e.g. states/q1.80.h5)";
      return nullptr;
    }
    State s = ReadState(path);
    EvaluateContacts(s);
    const Vec3 sig = StressVec3(s);
    s.control = s.control.WithStress({sig[0], sig[1], sig[2]});
    QuasistaticOptions q;
    q.tol = 1e-10;
    const double t0 = Now();
    const StepResult p = Polish(s, q);
    if (!p.summary.ok()) {
      message = "quasistatic polish failed: " + p.summary.BriefReport();
      return nullptr;
    }
    auto out = std::make_unique<State>(p.state);
    const Vec3 sig1 = StressVec3(*out);
    out->control = out->control.WithStress({sig1[0], sig1[1], sig1[2]});
    std::fprintf(stderr, "input %s: %d disks, sigma (%.5f, %.5f, %.1e), polished in %.2f s (%d iterations)\n", path,
                 out->NumDisks(), sig1[0], sig1[1], sig1[2], Now() - t0, p.summary.iterations);
    return out;
  }();
  *why = message;
  return st.get();
}

Vec3 Direction() {
  const char* a = std::getenv("GRANPROBE_PROBE_ALPHA");
  const double deg = a ? std::atof(a) : 90.0;
  return Vec3(std::cos(deg * std::numbers::pi / 180), std::sin(deg * std::numbers::pi / 180), 0.0);
}

void Report(benchmark::State& bs, const PathResult& p, double seconds) {
  bs.counters["seconds"] = seconds;
  bs.counters["amplitudes"] = static_cast<double>(p.records.size());
  bs.counters["iterations"] = p.summary.iterations;
  // Contacts that slid by k = 12 (the probe driver's rule: |slip| > 10⁻³·|δε⃗|·d).
  double sliding = -1;
  if (p.records.size() == kAmplitudes.size()) {
    const PathRecord& r = p.records.back();
    sliding = 0;
    for (const ContactSlip& c : r.slips) sliding += std::abs(c.slip) > 1e-3 * r.deps.norm();
  }
  bs.counters["sliding_k12"] = sliding;
  if (!p.ok()) {
    // The residual history of the failed segment (DEM: every 10 steps), log-sampled.
    const auto& h = p.summary.residual_history;
    for (size_t i = 1; i <= h.size(); i *= 2) std::fprintf(stderr, "  check %zu: residual %.3e\n", i, h[i - 1]);
    if (!h.empty()) std::fprintf(stderr, "  check %zu: residual %.3e\n", h.size(), h.back());
    bs.SkipWithError(("path failed: " + p.summary.message).c_str());
  }
}

void BM_PathQuasistatic(benchmark::State& bs, const State& st, int tile) {
  const State big = tile > 1 ? TileState(st, tile, tile) : st;
  for (auto _ : bs) {
    QuasistaticOptions q;
    q.tol = 1e-9;
    q.keep_states = false;
    const double t0 = Now();
    QuasistaticSolver solver(big, q);
    const PathResult p = solver.FollowStressPath(Direction(), kBase, kAmplitudes);
    Report(bs, p, Now() - t0);
    bs.counters["n"] = big.NumDisks();
    bs.counters["factorizations"] = p.summary.factorizations;
  }
}

void BM_PathDem(benchmark::State& bs, const State& st, int tile, double tol) {
  const State big = tile > 1 ? TileState(st, tile, tile) : st;
  for (auto _ : bs) {
    DemProbeOptions o;
    o.tol = tol;
    o.ramp_steps = 0;  // tuned: the target jumps, the overdamped cell ramps the strain
    o.keep_states = false;
    if (const char* m = std::getenv("GRANPROBE_PROBE_DEM_MAX_STEPS")) o.max_steps = std::atoll(m);
    const double t0 = Now();
    const PathResult p = FollowStressPathDem(big, Direction(), kBase, kAmplitudes, o);
    Report(bs, p, Now() - t0);
    bs.counters["n"] = big.NumDisks();
    bs.counters["steps"] = p.summary.iterations;
  }
}

void BM_Point(benchmark::State& bs, const State& st) {
  std::vector<ProbeDirection> dirs;
  for (const char* set : {"inplane", "outofplane", "shear", "neutral"})
    for (const auto& d : MakeProbeSet(set, StressVec3(st))) dirs.push_back(d);
  for (auto _ : bs) {
    ProbeOptions o;
    o.tol = 1e-9;
    const double t0 = Now();
    const ProbeRunSummary s = RunProbes(st, dirs, o);
    bs.counters["seconds"] = Now() - t0;
    bs.counters["directions"] = s.n_directions;
    bs.counters["failed"] = s.n_failed;
    int ok = 0;
    for (const auto& r : s.records) {
      ok += r.status == "converged";
      if (r.status != "converged") std::fprintf(stderr, "  %s k = %g: %s\n", r.label.c_str(), r.k, r.status.c_str());
    }
    bs.counters["records_converged"] = ok;
    bs.counters["records"] = static_cast<double>(s.records.size());
  }
}

void Register() {
  std::string why;
  const State* st = Input(&why);
  if (!st) {
    std::fprintf(stderr, "probe_bench: %s\n", why.c_str());
    benchmark::RegisterBenchmark("Path/unavailable", [why](benchmark::State& bs) {
      for (auto _ : bs) bs.SkipWithError(why.c_str());
    })->Iterations(1);
    return;
  }
  auto reg = [](const std::string& name, auto fn) {
    benchmark::RegisterBenchmark(name.c_str(), fn)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
  };
  reg("Path/quasistatic", [st](benchmark::State& bs) { BM_PathQuasistatic(bs, *st, 1); });
  reg("Path/dem_tol1e-4", [st](benchmark::State& bs) { BM_PathDem(bs, *st, 1, 1e-4); });
  reg("Path/dem_tol1e-8", [st](benchmark::State& bs) { BM_PathDem(bs, *st, 1, 1e-8); });
  reg("Path/dem_tol1e-9", [st](benchmark::State& bs) { BM_PathDem(bs, *st, 1, 1e-9); });
  reg("Point/quasistatic", [st](benchmark::State& bs) { BM_Point(bs, *st); });
  for (int tile : {2, 4}) {
    const std::string n = std::to_string(st->NumDisks() * tile * tile);
    reg("Scaling/quasistatic/" + n, [st, tile](benchmark::State& bs) { BM_PathQuasistatic(bs, *st, tile); });
  }
  reg("Scaling/dem_tol1e-4/" + std::to_string(st->NumDisks() * 4),
      [st](benchmark::State& bs) { BM_PathDem(bs, *st, 2, 1e-4); });
  reg("Scaling/dem_tol1e-9/" + std::to_string(st->NumDisks() * 4),
      [st](benchmark::State& bs) { BM_PathDem(bs, *st, 2, 1e-9); });
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  Register();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
