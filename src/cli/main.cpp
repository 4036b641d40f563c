// granprobe: incremental response of 2D granular packings. One subcommand per file.
#include <iostream>

#include <malloc.h>
#include <sys/mman.h>
#include <cstdint>
#include <cstdlib>

#include <CLI/CLI.hpp>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/model/error.h"

namespace {

// The heap on transparent huge pages (2 MB), where the kernel gives them on request (THP
// "madvise", Debian's default): a 5600-disk probe touches about 80 MB of heap, 20 000 page
// faults of 4 kB, and its factor, Jacobians and Krylov basis are swept many times per
// iteration. The heap is grown once by kHeapReserve (virtual: nothing is touched), marked
// MADV_HUGEPAGE, and freed: it stays the heap's top chunk (below the trim threshold), and the
// allocations carved from it fault in 2 MB at a time: 1 700–2 100 faults instead of 21 000,
// and about 0.09 s off every 5600-disk probe (11 % of α = 90° at 1.4 at --tol 5e-3, 3 % at
// 10⁻⁹; docs/performance.md, thirteenth session). No effect on results.
// Glibc's own switch, GLIBC_TUNABLES=glibc.malloc.hugetlb=1, is read at start-up only.
void ReserveHugePageHeap() {
#if !defined(__SANITIZE_ADDRESS__)
  constexpr std::size_t kHeapReserve = std::size_t{512} << 20;  // below both thresholds
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  char* p = static_cast<char*>(std::malloc(kHeapReserve));
  if (!p) return;
  const std::uintptr_t a = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t b = (reinterpret_cast<std::uintptr_t>(p) + kHeapReserve) & ~(kHuge - 1);
  if (b > a) madvise(reinterpret_cast<void*>(a), b - a, MADV_HUGEPAGE);  // advice: failure is harmless
  std::free(p);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  using namespace granprobe;
#ifdef _OPENMP
  // CHOLMOD runs some loops of its factorization on a team of 4 OpenMP threads, whatever the
  // cores: on a loaded 2-core machine they wait on each other, and a campaign already runs one
  // process per core. No active parallel levels: every region runs on the calling thread, and
  // serial_openmp.cpp runs it there without entering libgomp at all.
  omp_set_max_active_levels(0);
#endif
  // The quasistatic engine frees and reallocates its factor, Jacobians and Krylov basis (a few
  // MB each) whenever the contact network changes; glibc would return them to the kernel
  // (mmap/munmap, heap trimming) and fault the same pages in again: 28 000 page faults on the
  // 5600-disk alpha = 90 probe. Kept in the heap instead (docs/performance.md, issue 12), on
  // huge pages where the kernel allows them.
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  ReserveHugePageHeap();
  CLI::App app{"granprobe — incremental response of dense 2D granular packings"};
  app.require_subcommand(1);
  app.set_version_flag("--version", GRANPROBE_VERSION);
  // Parse errors as one line, like every other bad input (exit code 2).
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return std::string("granprobe: error: ") + e.what() + " (see --help)\n";
  });
  // (subcommands registered here, one line each)
  cli::RegisterInfo(app);
  cli::RegisterImport(app);
  cli::RegisterExport(app);
  cli::RegisterModuli(app);
  cli::RegisterAssemble(app);
  cli::RegisterBiaxial(app);
  cli::RegisterEquilibrate(app);
  cli::RegisterProbe(app);
  cli::RegisterCampaign(app);
  cli::RegisterAnalyze(app);
  cli::RegisterReproduce(app);
  cli::SetCommandLine(argc, argv);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : cli::kExitBadInput;
  } catch (const InputError& e) {
    std::cerr << "granprobe: error: " << e.what() << std::endl;
    return cli::kExitBadInput;
  } catch (const cli::SolverFailure& e) {
    std::cerr << "granprobe: solver failure: " << e.what() << std::endl;
    return cli::kExitSolverFailure;
  } catch (const std::exception& e) {
    std::cerr << "granprobe: internal error: " << e.what() << std::endl;
    return cli::kExitSolverFailure;
  }
  return 0;
}
