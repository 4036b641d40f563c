// Failure injection (issue 17, docs/reliability.md): each solver failure ends as its status
// with its record — exit code 1 on the command line — and nothing is written as a result.
//   - DEM: a diverging integration (one disk given an exploding velocity) and an exhausted
//     step budget;
//   - enthalpy minimizer: an exhausted evaluation budget;
//   - quasistatic engine, through its public options only: a Newton iteration budget of 1;
//   - linear solvers: a singular matrix (status, never numbers).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "solvers/dem/dem_solver.h"
#include "solvers/minimize/enthalpy_assembly.h"
#include "solvers/quasistatic/sparse_solver.h"
#include "src/io/probe_table.h"
#include "src/io/state_file.h"
#include "src/model/observables.h"
#include "src/protocols/assembly.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace fs = std::filesystem;
using testing::RunCli;

const std::string& Packing() {  // 120 disks, κ = 10³, frictionless, minimized (max|F| 5.9e-12)
  static const std::string path = [] {
    const std::string p = testing::TempDir("inject") + "/iso.h5";
    const auto r = RunCli("assemble -o " + p + " --n 120 --kappa 1e3 --seed 11 --method minimize --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return p;
  }();
  return path;
}

TEST(FailureInjection, DivergingDemIsAFailureAndLeavesTheStateAsGiven) {
  State st = ReadState(Packing());
  st.v[5] = Vec2(1e200, 0.0);  // finite, but its kinetic energy is not
  const State given = st;
  DemSolver solver{DemSolverOptions{}};
  StopRule rule;
  // Below the input's residual (5.9·10⁻¹², 2.4 K_N·ε·L/P), so the engine must step, and at
  // twice the smallest tolerance it accepts (DemToleranceBound).
  rule.equilibrium_tol = RoundingFloor(st);
  ASSERT_LT(rule.equilibrium_tol, ComputeResiduals(st, FindRattlers(st)).Max());
  AdvanceOptions ao;
  ao.max_steps = 5000;
  const AdvanceSummary s = solver.Advance(st, rule, ao);
  std::printf("  %s\n", s.BriefReport().c_str());
  EXPECT_EQ(s.status, AdvanceSummary::Status::kFailure);
  EXPECT_NE(s.message.find("diverged"), std::string::npos);
  EXPECT_LE(s.steps, 1000);  // detected at the first check
  EXPECT_EQ(testing::DifferentBits(given, st), "");
  // The same through the command line: exit 1, the record on stderr, no output file.
  char tol[32];
  std::snprintf(tol, sizeof tol, "%.17g", rule.equilibrium_tol);
  const std::string dir = testing::TempDir("inject_dem");
  WriteState(given, dir + "/exploding.h5");
  const auto r = RunCli("equilibrate " + dir + "/exploding.h5 -o " + dir + "/out.h5 --quiet --tol " + tol);
  std::printf("  cli: exit %d: %s", r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("diverged"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/out.h5"));
}

TEST(FailureInjection, ExhaustedDemBudgetIsNoConvergenceWithItsRecord) {
  const std::string dir = testing::TempDir("inject_budget");
  const auto r = RunCli("assemble -o " + dir + "/iso.h5 --n 100 --kappa 1e3 --max-steps 50 --checkpoint-every 0 --quiet");
  std::printf("  exit %d: %s", r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("NO_CONVERGENCE"), std::string::npos);
  EXPECT_NE(r.err.find("step budget of 50 exhausted"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/iso.h5"));
  // The failure state is kept for inspection next to the output, never as the result.
  EXPECT_TRUE(fs::exists(dir + "/iso.h5.checkpoint.h5"));
}

TEST(FailureInjection, ExhaustedMinimizerBudgetIsAStatus) {
  AssemblyOptions ao;
  ao.n = 100;
  ao.kappa = 1e3;
  State st = MakeAssemblyGas(ao);
  MinimizeAssemblyOptions mo;
  mo.max_evaluations = 5;
  const MinimizeAssemblySummary s = AssembleByMinimization(st, mo);
  std::printf("  %s\n", s.BriefReport().c_str());
  EXPECT_NE(s.status, MinimizeAssemblySummary::Status::kConverged);
  EXPECT_GT(s.stress_residual, mo.tol);  // stopped far from equilibrium (|σ − P| ~ 0.27 P)
}

TEST(FailureInjection, QuasistaticIterationBudgetOfOneFailsTheDirectionWithItsRecord) {
  const std::string dir = testing::TempDir("inject_qs");
  const auto r = RunCli("probe " + Packing() + " --set shear --amplitudes 1:4 --max-iterations 1 --substeps 1 -o " +
                        dir + "/p.csv --quiet");
  std::printf("  exit %d: %s", r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("directions failed"), std::string::npos);
  // The table is the record (docs/probes.md): the failed amplitude has its status, the later
  // ones not_reached, none has a strain.
  const auto rows = ReadProbeTable(dir + "/p.csv");
  int failed = 0;
  for (const ProbeRecord& row : rows) {
    if (row.status == "converged") continue;
    ++failed;
    EXPECT_FALSE(std::isfinite(row.deps[0]));
  }
  std::printf("  %zu rows, %d not converged\n", rows.size(), failed);
  EXPECT_GT(failed, 0);
}

// Probe time (issue 17): with 3 Newton iterations per sub-step some directions converge at
// their first amplitudes and fail at a later one. Each row carries its own amplitude's time,
// so the rows add up to at most the run's wall time; the failed rows used to carry their whole
// path's time as well (up to twice the real total).
TEST(FailureInjection, ProbeRowTimesAddUpToTheRunTime) {
  const std::string dir = testing::TempDir("inject_time");
  const auto r = RunCli("probe " + Packing() + " --set inplane --amplitudes 1:6 --max-iterations 3 --substeps 1 -o " +
                        dir + "/p.csv --json --quiet");
  ASSERT_EQ(r.exit_code, 1) << r.err;
  const double run_seconds = nlohmann::json::parse(r.out)["seconds"];
  const auto rows = ReadProbeTable(dir + "/p.csv");
  double sum = 0, failed_after_converged = 0;
  for (size_t a = 0; a < rows.size(); ++a) {
    sum += rows[a].seconds;
    if (rows[a].status != "converged" && rows[a].status != "not_reached" && a > 0 &&
        rows[a - 1].direction == rows[a].direction && rows[a - 1].status == "converged")
      ++failed_after_converged;
  }
  std::printf("  %zu rows, %g directions failing after converged amplitudes; sum of row seconds %.4f s, run %.4f s\n",
              rows.size(), failed_after_converged, sum, run_seconds);
  EXPECT_GT(failed_after_converged, 0);  // the case the fix is about is present
  EXPECT_LE(sum, run_seconds);
}

TEST(FailureInjection, LinearSolversReportSingularMatrices) {
  SparseMatrix a(3, 3);
  a.insert(0, 0) = 1;
  a.insert(1, 1) = 1;  // a(2, 2) = 0: singular
  a.makeCompressed();
  CholeskySolver chol;
  const FactorInfo fc = chol.Factorize(a);
  std::printf("  Cholesky of a singular matrix: %s (%s)\n", ToString(fc.status), fc.message.c_str());
  EXPECT_FALSE(fc.ok());
  Eigen::MatrixXd x;
  EXPECT_FALSE(chol.Solve(Eigen::MatrixXd::Ones(3, 1), &x));
  LuSolver lu;
  EXPECT_EQ(lu.Factorize(a).status, FactorStatus::kSingular);
  // (A NaN on the diagonal is factored "ok" by the CHOLMOD wrapper: states are validated
  // before any matrix is assembled, so none reaches it; docs/reliability.md.)
}

}  // namespace
}  // namespace granprobe
