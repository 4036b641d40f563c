#include "src/cli/dem_run.h"

#include <cmath>
#include <cstdio>
#include <iomanip>

#include "solvers/dem/dem_solver.h"
#include "src/cli/progress.h"
#include "src/io/atomic_file.h"
#include "src/io/state_file.h"
#include "src/protocols/biaxial.h"
#include "src/protocols/quasistatic_engine.h"
#include "src/model/error.h"

namespace granprobe::cli {

void AddEngineOptions(CLI::App& cmd, EngineArgs& a) {
  cmd.add_option("--engine", a.engine, "engine: dem or quasistatic (quasistatic: equilibrate and biaxial only)")->capture_default_str();
  cmd.add_option("--qs-method", a.qs_method,
                 "--engine quasistatic: sub-step formulation: variational, the only one since the semismooth sub-step was removed (docs/quasistatic.md)")
      ->capture_default_str();
  cmd.add_option("--drag", a.dem.relaxation.drag,
                 "relaxation drag rate on fluctuating velocities and spins, units of sqrt(K_N/m_d)")
      ->capture_default_str();
  cmd.add_option("--cell-damping", a.dem.relaxation.cell_damping,
                 "cell damping eta of stress-controlled components, units of sqrt(m_d K_N)")
      ->capture_default_str();
  cmd.add_option("--cell-mass", a.dem.relaxation.cell_mass, "cell inertia M/(A m_d); 0 = overdamped")
      ->capture_default_str();
  cmd.add_option("--dt-fraction", a.dem.relaxation.dt_fraction, "time step / sqrt(m_min/K_N)")
      ->capture_default_str();
  cmd.add_option("--skin", a.dem.relaxation.skin, "Verlet skin (d)")->capture_default_str();
  cmd.add_option("--check-every", a.dem.check_every, "steps between equilibrium checks")->capture_default_str();
  cmd.add_option("--checkpoint", a.checkpoint, "checkpoint file (default: next to the output)");
  cmd.add_option("--checkpoint-every", a.checkpoint_every, "steps between checkpoints (0 = never)")
      ->capture_default_str();
  cmd.add_option("--resume", a.resume, "continue from this checkpoint (same options as the first run)");
  cmd.add_flag("--quiet", a.quiet, "no progress on stderr");
}

std::unique_ptr<Engine> MakeEngine(const EngineArgs& a, bool allow_quasistatic) {
  CheckSubstepMethod(a.qs_method);  // whatever the engine: a removed method is always bad input
  // --engine quasistatic: Newton to equilibrium (src/protocols/quasistatic_engine.h).
  if (allow_quasistatic && a.engine == "quasistatic") {
    QuasistaticEngineOptions qo;
    return std::make_unique<QuasistaticEngine>(qo);
  }
  Require(a.engine == "dem", "--engine " + a.engine + ": unknown engine for this command (expected " +
                                 (allow_quasistatic ? "dem or quasistatic)" : "dem)"));
  Require(a.checkpoint_every >= 0, "--checkpoint-every must be >= 0");
  DemSolverOptions o = a.dem;
  // The loading phases share the numerical settings, without the relaxation drag.
  o.loading.dt_fraction = o.relaxation.dt_fraction;
  o.loading.skin = o.relaxation.skin;
  o.loading.cell_damping = o.relaxation.cell_damping;
  o.loading.cell_mass = o.relaxation.cell_mass;
  return std::make_unique<DemSolver>(o);
}

std::function<void(const Observation&)> MakeProgressObserver(const std::string& label, double tol, bool quiet,
                                                             double final_ratio) {
  if (quiet) return nullptr;
  auto progress = std::make_shared<Progress>(label);
  auto first = std::make_shared<double>(-1);
  return [progress, first, tol, final_ratio](const Observation& o) {
    double fraction = -1;
    if (final_ratio > 1) {
      const double ratio = std::isfinite(o.StressRatio()) ? o.StressRatio() : 1.0;  // no stress yet: 0 %
      fraction = std::clamp((ratio - 1.0) / (final_ratio - 1.0), 0.0, 1.0);
    } else if (o.residual > 0) {
      if (*first < 0) *first = std::max(o.residual, 10 * tol);
      fraction = std::clamp(std::log(*first / o.residual) / std::log(*first / tol), 0.0, 1.0);
    }
    char info[160], ratio[32] = "-";  // σ22/σ11 is undefined while the stress is zero (a gas)
    if (std::isfinite(o.StressRatio())) std::snprintf(ratio, sizeof ratio, "%.4f", o.StressRatio());
    std::snprintf(info, sizeof info, "p %.4f s22/s11 %s z %.3f residual %.2e", 0.5 * (o.stress[0] + o.stress[1]),
                  ratio, o.n_disks ? 2.0 * o.n_contacts / o.n_disks : 0.0, o.residual);
    progress->Update(fraction, o.step, info);
  };
}

std::function<void(const State&)> MakeCheckpointWriter(const std::string& path, std::shared_ptr<bool> written) {
  return [path, written](const State& st) {
    WriteState(st, path);
    *written = true;
  };
}

std::string SaveFailureState(const State& state, const std::string& path, bool checkpoint_written) {
  if (checkpoint_written) return "resume with --resume " + path + " (last checkpoint)";
  try {
    WriteState(state, path);
  } catch (const InputError& e) {  // a non-finite state is never written
    return std::string("no state saved: ") + e.what();
  }
  return "last state in " + path;
}

std::string BiaxialStopName(double ratio) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "q%.2f.h5", ratio);
  return buf;
}

void WriteBiaxialCurve(const std::filesystem::path& path, const std::vector<std::vector<double>>& rows) {
  WriteTextAtomically(path, [&](std::ostream& out) {
    const auto& cols = BiaxialCurveColumns();
    for (size_t c = 0; c < cols.size(); ++c) out << (c ? "," : "") << cols[c];
    out << "\n" << std::setprecision(10);
    for (const auto& r : rows) {
      for (size_t c = 0; c < r.size(); ++c) {
        out << (c ? "," : "");
        if (c == 0 || c + 1 == r.size())
          out << static_cast<long long>(r[c]);
        else
          out << r[c];
      }
      out << "\n";
    }
  });
}

}  // namespace granprobe::cli
