#include "src/analysis/moduli.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

#include "solvers/quasistatic/residual.h"
#include "src/io/atomic_file.h"
#include "src/model/error.h"

namespace granprobe {

namespace {
double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

void ModuliOptions::Validate() const {
  Require(refinement_tolerance > 0 && refinement_tolerance < 1,
          "ModuliOptions::refinement_tolerance = " + std::to_string(refinement_tolerance) + ": must be in (0, 1)");
  Require(max_refinement > 0, "ModuliOptions::max_refinement = " + std::to_string(max_refinement) + ": must be > 0");
  Require(zero_pivot_tolerance > 0 && zero_pivot_tolerance < 1,
          "ModuliOptions::zero_pivot_tolerance = " + std::to_string(zero_pivot_tolerance) + ": must be in (0, 1)");
}

const char* ToString(ModuliSummary::Status status) {
  switch (status) {
    case ModuliSummary::Status::kOk: return "ok";
    case ModuliSummary::Status::kSingular: return "singular";
    case ModuliSummary::Status::kIndefinite: return "indefinite";
    case ModuliSummary::Status::kFailure: return "failure";
  }
  return "unknown";
}

std::string ModuliSummary::BriefReport() const {
  std::ostringstream os;
  os << "moduli " << ToString(status) << ": ";
  if (ok()) {
    os << "C11 = " << c11 << ", C12 = " << c12 << ", C22 = " << c22 << ", C33 = " << c33 << " K_N";
  } else {
    os << message;
  }
  os << " (N = " << n_disks << ", rattlers = " << n_rattlers << ", dofs = " << n_dofs << ", " << total_seconds
     << " s)";
  return os.str();
}

ModuliSummary ComputeModuli(const State& state, const ModuliOptions& options, SparseMatrix* stiffness) {
  options.Validate();
  state.Validate();
  state.params.Validate();
  const auto t_start = std::chrono::steady_clock::now();
  ModuliSummary s;
  const std::vector<bool> rattler = FindRattlers(state);
  const Coordination zc = ComputeCoordination(state, rattler);
  s.n_disks = state.NumDisks();
  s.n_rattlers = zc.n_rattlers;
  s.n_contacts = zc.n_contacts;
  s.z = zc.z;
  s.z_backbone = zc.z_backbone;

  // Assembly: all three strains free, σ_target = σ₀ so that (1/A)·Schur complement = dσ⃗/dε⃗.
  auto t0 = std::chrono::steady_clock::now();
  StepLoad load;
  ResidualSystem system(state, load, rattler);
  ResidualOptions ro;
  ro.geometric = options.geometric;
  ro.tangential = TangentialLaw::kStick;
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(system.num_dofs());
  Evaluation ev;
  system.Evaluate(x0, ro, &ev, nullptr);
  load.stress_target = ev.stress;
  system.SetLoad(load);
  SparseMatrix jac;
  system.Evaluate(x0, ro, &ev, &jac);
  const int nu = system.num_disk_dofs();
  s.n_dofs = nu;
  const SparseMatrix kuu_exact = jac.topLeftCorner(nu, nu);
  SparseMatrix kuu = 0.5 * (kuu_exact + SparseMatrix(kuu_exact.transpose()));
  kuu.makeCompressed();
  const Eigen::MatrixXd kue = jac.topRightCorner(nu, 3);
  const Eigen::MatrixXd keu = jac.bottomLeftCorner(3, nu);
  const Mat3 kee = jac.bottomRightCorner(3, 3);
  const double area = ev.area;
  const double kn = state.params.kn;
  s.C_affine = kee / (area * kn);
  s.assemble_seconds = Seconds(t0);
  if (stiffness) *stiffness = jac;

  // Factorization of the symmetric part; a failure is diagnosed, never turned into numbers.
  CholeskySolver chol(options.ordering);
  const FactorInfo fi = chol.Factorize(kuu);
  s.analyze_seconds = fi.analyze_seconds;
  s.factor_seconds = fi.factor_seconds;
  s.factor_nonzeros = chol.factor_nonzeros();
  s.peak_memory_bytes = chol.peak_memory_bytes();
  auto finish = [&](ModuliSummary::Status status, const std::string& message) {
    s.status = status;
    s.message = message;
    s.total_seconds = Seconds(t_start);
    return s;
  };
  // A mechanism can also show up as a tiny positive pivot from rounding: judged by rcond.
  const bool near_singular = fi.ok() && chol.rcond() <= options.zero_pivot_tolerance;
  if (fi.status == FactorStatus::kNotPositiveDefinite || near_singular) {
    const Inertia in = ComputeInertia(kuu, options.zero_pivot_tolerance);
    std::vector<int> dof_disk(nu, -1);
    for (int i = 0; i < s.n_disks; ++i)
      for (int c = 0; c < 3; ++c)
        if (system.DiskDof(i, c) >= 0) dof_disk[system.DiskDof(i, c)] = i;
    std::set<int> disks;
    for (int col : in.columns) disks.insert(dof_disk[col]);
    if (in.columns.empty() && fi.column >= 0) disks.insert(dof_disk[fi.column]);
    s.unstable_disks.assign(disks.begin(), disks.end());
    s.negative_pivots = in.negative;
    s.zero_pivots = in.zero;
    std::ostringstream os;
    os << "the grain stiffness K_uu is not positive definite ("
       << (near_singular ? "rcond " + std::to_string(chol.rcond()) : fi.message) << "); LDL' pivots: " << in.message
       << "; disks involved (" << s.unstable_disks.size() << "):";
    for (size_t k = 0; k < std::min<size_t>(20, s.unstable_disks.size()); ++k) os << " " << s.unstable_disks[k];
    if (s.unstable_disks.size() > 20) os << " ...";
    const auto status = in.ok && in.negative > 0 ? ModuliSummary::Status::kIndefinite : ModuliSummary::Status::kSingular;
    return finish(status, os.str());
  }
  if (!fi.ok()) return finish(ModuliSummary::Status::kFailure, fi.message);

  // X = K_uu⁻¹ K_uε with the exact (possibly slightly unsymmetric) K_uu by iterative
  // refinement on the factor of its symmetric part.
  t0 = std::chrono::steady_clock::now();
  Eigen::MatrixXd xsol, corr;
  if (!chol.Solve(kue, &xsol)) return finish(ModuliSummary::Status::kFailure, "CHOLMOD solve failed");
  const double scale = std::max(kue.cwiseAbs().maxCoeff(), 1e-300);
  bool converged = false;
  for (int it = 0; it < options.max_refinement; ++it) {
    const Eigen::MatrixXd res = kue - kuu_exact * xsol;
    if (res.cwiseAbs().maxCoeff() <= options.refinement_tolerance * scale) {
      converged = true;
      break;
    }
    if (!chol.Solve(res, &corr)) return finish(ModuliSummary::Status::kFailure, "CHOLMOD solve failed");
    xsol += corr;
    ++s.refinement_iterations;
  }
  if (!converged) {
    const Eigen::MatrixXd res = kue - kuu_exact * xsol;
    converged = res.cwiseAbs().maxCoeff() <= options.refinement_tolerance * scale;
  }
  s.solve_seconds = Seconds(t0);
  if (!converged)
    return finish(ModuliSummary::Status::kFailure,
                  "iterative refinement of the K_uu solves did not converge (the tangent is far from symmetric)");

  const Mat3 c = (kee - keu * xsol) / area;
  s.C = c / kn;
  s.asymmetry = (s.C - s.C.transpose()).cwiseAbs().maxCoeff() / std::max(s.C.cwiseAbs().maxCoeff(), 1e-300);
  s.c11 = s.C(0, 0);
  s.c22 = s.C(1, 1);
  s.c12 = 0.5 * (s.C(0, 1) + s.C(1, 0));
  s.c33 = 0.5 * s.C(2, 2);
  s.c11_affine = s.C_affine(0, 0);
  s.c22_affine = s.C_affine(1, 1);
  s.c12_affine = 0.5 * (s.C_affine(0, 1) + s.C_affine(1, 0));
  s.c33_affine = 0.5 * s.C_affine(2, 2);
  if (!s.C.allFinite()) return finish(ModuliSummary::Status::kFailure, "non-finite moduli");
  return finish(ModuliSummary::Status::kOk, "ok");
}

void WriteMatrixMarket(const SparseMatrix& a, const std::string& path, const std::string& comment) {
  WriteTextAtomically(path, [&](std::ostream& os) {
    os << "%%MatrixMarket matrix coordinate real general\n";
    std::istringstream lines(comment);
    for (std::string line; std::getline(lines, line);) os << "% " << line << "\n";
    os << a.rows() << " " << a.cols() << " " << a.nonZeros() << "\n";
    char buf[64];
    for (int col = 0; col < a.outerSize(); ++col)
      for (SparseMatrix::InnerIterator it(a, col); it; ++it) {
        std::snprintf(buf, sizeof buf, "%.17g", it.value());
        os << it.row() + 1 << " " << col + 1 << " " << buf << "\n";
      }
  });
}

}  // namespace granprobe
