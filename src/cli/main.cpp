// granprobe: incremental response of 2D granular packings. One subcommand per file.
#include <iostream>

#include <malloc.h>

#include <CLI/CLI.hpp>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "src/cli/commands.h"
#include "src/cli/common.h"
#include "src/model/error.h"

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
  // 5600-disk alpha = 90 probe. Kept in the heap instead (docs/performance.md, issue 12).
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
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
