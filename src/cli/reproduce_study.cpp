// The stages of one reproduction study (src/cli/reproduce.h): each is a StageRunner stage
// whose hashed inputs are its part of the configuration and the hashes of the stages it reads.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "solvers/minimize/enthalpy_assembly.h"
#include "src/analysis/moduli.h"
#include "src/cli/analyze.h"
#include "src/cli/common.h"
#include "src/cli/dem_run.h"
#include "src/cli/reproduce.h"
#include "src/io/atomic_file.h"
#include "src/io/probe_table.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/model/observables.h"
#include "src/protocols/assembly.h"
#include "src/protocols/biaxial.h"
#include "src/protocols/campaign.h"
#include "src/protocols/campaign_workers.h"
#include "src/protocols/probe.h"

extern char** environ;

namespace granprobe::cli {

namespace fs = std::filesystem;
using nlohmann::json;

const StageRecord* StudyResult::Record(const std::string& stage) const {
  for (const StageRecord& r : records)
    if (r.name == stage) return &r;
  return nullptr;
}

namespace {

json StateSummary(const State& st) {
  const auto rattler = FindRattlers(st);
  const Coordination z = ComputeCoordination(st, rattler);
  const Residuals r = ComputeResiduals(st, rattler);
  const Vec3 s = StressVec3(st);
  return json{{"n", st.NumDisks()},
              {"n_rattlers", z.n_rattlers},
              {"solid_fraction", SolidFraction(st)},
              {"z", z.z},
              {"z_backbone", z.z_backbone},
              {"sliding_fraction", SlidingFraction(st)},
              {"stress", {s[0], s[1], s[2]}},
              {"stress_ratio", s[1] / s[0]},
              {"max_force_residual", r.max_force},
              {"max_moment_residual", r.max_moment},
              {"max_stress_residual", r.max_stress_error}};
}

void Say(const StudyOptions& o, const std::string& what) {
  if (!o.quiet) std::cerr << "reproduce: " << what << std::endl;
}

std::string Seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", s);
  return buf;
}

// Stage 1: the isotropic packing (μ = 0, P = 1).
StageOutput AssemblyStage(const ReproduceConfig& c, const fs::path& dir, const StudyOptions& o) {
  AssemblyOptions ao;
  ao.n = c.assembly.n;
  ao.kappa = c.assembly.kappa;
  ao.seed = c.assembly.seed;
  ao.tol = c.assembly.tol;
  ao.Validate();
  State st = MakeAssemblyGas(ao);
  json summary;
  if (c.assembly.method == "minimize") {
    MinimizeAssemblyOptions mo;  // polishes to 1e-9 (docs/minimize.md)
    mo.Validate();
    const MinimizeAssemblySummary s = AssembleByMinimization(st, mo);
    if (s.status != MinimizeAssemblySummary::Status::kConverged)
      throw SolverFailure("reproduce: assembly (minimize): " + s.BriefReport());
    st.reference_cell = st.cell;
    summary["evaluations"] = s.evaluations;
  } else {
    EngineArgs ea;
    ea.dem.relaxation.drag = 0.01;  // as `granprobe assemble` (docs/dem.md)
    auto engine = MakeEngine(ea);
    AdvanceOptions adv;
    adv.check_every = ea.dem.check_every;
    adv.observer = MakeProgressObserver("assemble", ao.tol, o.quiet);
    const AdvanceSummary s = Assemble(st, *engine, ao, adv);
    if (!s.ok()) throw SolverFailure("reproduce: assembly (dem): " + s.BriefReport());
    summary["steps"] = st.step;
  }
  st.provenance = MakeProvenance(c.assembly.seed);
  WriteState(st, (dir / "iso.h5").string());
  summary.update(StateSummary(st));
  summary["method"] = c.assembly.method;
  return {{"iso.h5"}, summary};
}

// Stage 2: the biaxial test with its stops (DEM, as `granprobe biaxial`).
StageOutput BiaxialStage(const ReproduceConfig& c, const fs::path& iso, const fs::path& dir, const StudyOptions& o) {
  BiaxialOptions bo;
  bo.mu = c.biaxial.mu;
  bo.stops = c.biaxial.stops;
  bo.inertia = c.biaxial.inertia;
  bo.tol = c.biaxial.tol;
  bo.Validate();
  EngineArgs ea;
  auto engine = MakeEngine(ea);
  State st = ReadState(iso.string());
  AdvanceOptions adv;
  adv.check_every = ea.dem.check_every;
  adv.observe_every = 100;
  adv.observer = MakeProgressObserver("biaxial", bo.tol, o.quiet, bo.stops.back());
  StageOutput out;
  BiaxialCallbacks cb;
  cb.on_stop = [&](const State& s, int, double ratio) {
    State stop = s;
    stop.provenance = MakeProvenance(s.provenance.seed);
    WriteState(stop, (dir / BiaxialStopName(ratio)).string());
    out.outputs.push_back(BiaxialStopName(ratio));
  };
  const BiaxialSummary s = RunBiaxial(st, *engine, bo, cb, adv);
  WriteBiaxialCurve(dir / "curve.csv", s.curve);
  if (!s.ok()) throw SolverFailure("reproduce: biaxial: " + s.BriefReport());
  out.outputs.push_back("curve.csv");
  json stops = json::array();
  for (const BiaxialStop& r : s.stops)
    stops.push_back({{"stress_ratio", r.ratio},
                     {"loading_steps", r.loading_steps},
                     {"relaxation_steps", r.relaxation_steps},
                     {"max_force_residual", r.relaxation.residuals.max_force}});
  out.summary["stops"] = stops;
  out.summary["curve_rows"] = s.curve.size();
  return out;
}

// Stage 3: each stop polished to the probe tolerance (as `probe --polish`: DEM to 1e-8, then
// the quasistatic Newton polish), stress-controlled at its own σ⃗₀, and checked as the probe
// campaign will check it: read back from its file, contacts re-evaluated. A polish that lands
// just under the tolerance can read back just above it (at κ = 10⁵: 1.3e-9 for a 1e-9 polish);
// then the stop is polished again to a tenth of the tolerance.
StageOutput EquilibrateStage(const ReproduceConfig& c, const fs::path& biaxial, const fs::path& dir,
                             const std::vector<std::string>& ids, const StudyOptions& o) {
  StageOutput out;
  ProbeOptions check;
  check.tol = c.probes.tol;
  for (const std::string& id : ids) {
    const State st = ReadState((biaxial / (id + ".h5")).string());
    const std::string file = (dir / (id + ".h5")).string();
    ProbeStart start;
    std::string retried;
    for (double tol : {c.probes.tol, 0.1 * c.probes.tol}) {
      ProbeOptions po = check;
      po.tol = tol;
      po.polish = true;
      start = PrepareProbeStart(st, po, /*compute_moduli=*/false);
      State s0 = start.s0;
      s0.provenance = MakeProvenance(st.provenance.seed);
      WriteState(s0, file);
      try {
        PrepareProbeStart(ReadState(file), check, /*compute_moduli=*/false);
        break;
      } catch (const InputError& e) {
        if (tol < c.probes.tol) throw;
        retried = e.what();
      }
    }
    out.outputs.push_back(id + ".h5");
    json p = StateSummary(ReadState(file));
    p["input_residual"] = start.input_residual;
    p["warnings"] = start.warnings;
    if (!retried.empty()) p["repolished"] = retried;
    out.summary[id] = p;
    Say(o, "  " + id + " polished: residual " + std::to_string(start.input_residual) + " -> " +
               std::to_string(p["max_force_residual"].get<double>()) + (retried.empty() ? "" : " (polished twice)"));
  }
  return out;
}

// Stage 4: the elastic moduli of every point.
StageOutput ModuliStage(const fs::path& points, const fs::path& dir, const std::vector<std::string>& ids) {
  json all;
  for (const std::string& id : ids) {
    const State st = ReadState((points / (id + ".h5")).string());
    const ModuliSummary m = ComputeModuli(st, ModuliOptions{});
    if (!m.ok()) throw SolverFailure("reproduce: moduli of " + id + ": " + m.BriefReport());
    json p = StateSummary(st);
    p.update(json{{"C11", m.c11}, {"C12", m.c12}, {"C22", m.c22}, {"C33", m.c33},
                  {"C", {{m.C(0, 0), m.C(0, 1), m.C(0, 2)}, {m.C(1, 0), m.C(1, 1), m.C(1, 2)},
                         {m.C(2, 0), m.C(2, 1), m.C(2, 2)}}},
                  {"n_mechanisms", m.n_mechanisms}});
    all[id] = p;
  }
  WriteTextAtomically(dir / "moduli.json", [&](std::ostream& f) { f << all.dump(2) << "\n"; });
  return {{"moduli.json"}, all};
}

// Stages 5 and 6: a probe campaign (quasistatic; or both engines for the cross-validation).
StageOutput CampaignStage(const std::vector<std::string>& states, const std::vector<std::string>& sets,
                          const std::vector<double>& amplitudes, double base, double tol, CampaignEngine engine,
                          int workers, const fs::path& dir, const StudyOptions& o, const std::string& label) {
  CampaignOptions co;
  co.states = states;
  co.sets = sets;
  co.engine = engine;
  co.probe.amplitudes = amplitudes;
  co.probe.base = base;
  co.probe.tol = engine == CampaignEngine::kBoth ? 0.0 : tol;  // both: each engine's default
  co.output = dir.string();
  Campaign campaign(co, true);
  ProcessScheduler scheduler(workers > 0 ? workers : DefaultThreads());
  Say(o, "  " + label + ": " + std::to_string(campaign.tasks().size()) + " tasks (" +
             std::to_string(campaign.PendingTasks().size()) + " to run), " + scheduler.Describe());
  auto last = std::make_shared<double>(-1e9);
  CampaignProgress progress;
  if (!o.quiet)
    progress = [last, label](const CampaignProgressInfo& p) {
      if (p.done < p.total && p.elapsed - *last < 10.0) return;
      *last = p.elapsed;
      std::fprintf(stderr, "reproduce:   %s %d/%d tasks, %d failed, %.0f s\n", label.c_str(), p.done, p.total,
                   p.failed, p.elapsed);
    };
  const CampaignSummary s = campaign.Run(scheduler, progress, json{{"command", CommandLine()}});
  StageOutput out;
  out.outputs = s.files;
  out.summary = json{{"n_tasks", s.n_tasks}, {"n_failed", s.n_failed}, {"n_records", s.n_records},
                     {"n_resumed", s.n_resumed}, {"status", s.ok() ? "success" : "failures"},
                     {"message", s.message}, {"workers", scheduler.Describe()}};
  return out;
}

StageOutput AnalysisStage(const ReproduceConfig& c, const fs::path& probes, const std::vector<std::string>& states,
                          const fs::path& curve, const fs::path& dir, const StudyOptions& o, bool figures) {
  AnalyzeArgs a;
  a.inputs = {probes.string()};
  a.states = states;
  a.output = dir.string();
  a.curve = curve.string();
  a.python = o.python;
  a.no_figures = !figures;
  a.options.fabric_bins = c.report.fabric_bins;
  a.quiet = true;
  RunAnalyze(a);
  std::ifstream f(dir / "analysis.json");
  const json j = json::parse(f);
  StageOutput out;
  out.outputs = {"analysis.json", "records.csv", "points.csv", "cp_table.csv"};
  for (const auto& fig : j.value("figures", json::array())) out.outputs.push_back(fig.get<std::string>());
  out.summary = json{{"figures", j.value("figures", json::array())},
                     {"figures_skipped", j.value("figures_skipped", std::string())}};
  return out;
}

// Stage 8: per point, the disks, the force network and the contacts that slid under the
// loading probe (the in-plane path closest to α_NYC at its largest converged amplitude, the
// one of the analysis' sliding fabric), as CSV, and their picture (validation/plots/packing.py).
StageOutput PicturesStage(const json& analysis, const fs::path& points, const fs::path& sliding_csv,
                          const fs::path& dir, const StudyOptions& o, bool figures) {
  StageOutput out;
  // Each point's fabric probe (direction, k), then the contacts that slid there: one pass
  // over the campaign's sliding table, which is never held whole (ForEachSlidingRow).
  struct Picked {
    int direction = -1;
    double k = 0;
    std::string label;
    std::set<std::pair<int, int>> slid;
  };
  std::map<std::string, Picked> picked;
  for (const json& p : analysis.at("points")) {
    if (p.value("solver", "") != "quasistatic") continue;
    Picked& q = picked[p.at("state").get<std::string>()];
    if (p.contains("fabric") && p["fabric"].contains("sliding")) {
      q.direction = p["fabric"]["sliding"]["direction"];
      q.k = p["fabric"]["sliding"]["k"];
      q.label = p["fabric"]["sliding"]["label"];
    }
  }
  ForEachSlidingRow(sliding_csv.string(), [&picked](const SlidingRecord& s) {
    auto q = picked.find(s.state);
    if (q != picked.end() && s.direction == q->second.direction && std::abs(s.k - q->second.k) < 1e-9)
      q->second.slid.insert({std::min(s.i, s.j), std::max(s.i, s.j)});
  });
  json summary = json::object();
  for (const json& p : analysis.at("points")) {
    const std::string id = p.at("state");
    if (p.value("solver", "") != "quasistatic") continue;
    const State st = ReadState((points / (id + ".h5")).string());
    const Picked& q = picked.at(id);
    const int direction = q.direction;
    const double k = q.k;
    const std::string& label = q.label;
    const std::set<std::pair<int, int>>& slid = q.slid;
    const auto rattler = FindRattlers(st);
    WriteTextAtomically(dir / (id + ".disks.csv"), [&](std::ostream& f) {
      f << std::setprecision(9) << "x,y,r,rattler\n";
      for (int i = 0; i < st.NumDisks(); ++i) {
        const Vec2 x = st.Position(i);
        f << x[0] << "," << x[1] << "," << st.radius[i] << "," << (rattler[i] ? 1 : 0) << "\n";
      }
    });
    int n_slid = 0;
    WriteTextAtomically(dir / (id + ".contacts.csv"), [&](std::ostream& f) {
      f << std::setprecision(9) << "x1,y1,x2,y2,fn,slides\n";
      for (const Contact& c : st.contacts) {
        if (c.fn <= 0) continue;
        const Vec2 a = st.Position(c.i), b = a + st.Branch(c);
        const bool s = slid.count({std::min(c.i, c.j), std::max(c.i, c.j)}) > 0;
        n_slid += s;
        f << a[0] << "," << a[1] << "," << b[0] << "," << b[1] << "," << c.fn << "," << (s ? 1 : 0) << "\n";
      }
    });
    WriteTextAtomically(dir / (id + ".cell.csv"), [&](std::ostream& f) {
      const Mat2 h = st.cell.h();
      f << std::setprecision(12) << "h11,h12,h21,h22\n" << h(0, 0) << "," << h(0, 1) << "," << h(1, 0) << ","
        << h(1, 1) << "\n";
    });
    for (const char* suffix : {".disks.csv", ".contacts.csv", ".cell.csv"}) out.outputs.push_back(id + suffix);
    summary[id] = json{{"probe", label}, {"direction", direction}, {"k", k}, {"n_sliding", n_slid},
                       {"stress_ratio", p.at("stress_ratio")}};
  }
  if (figures) {
    std::vector<std::string> args{"--data", dir.string(), "--out", dir.string()};
    const std::string why = RunPlotScript(o.python, fs::path(GRANPROBE_PLOTS_DIR) / "packing.py", args,
                                          dir / "packing.log");
    if (why.empty()) {
      for (const auto& [id, v] : summary.items()) {
        if (fs::exists(dir / (id + ".png"))) out.outputs.push_back(id + ".png");
      }
    } else {
      summary["skipped"] = why;
      Say(o, "  pictures skipped: " + why);
    }
  } else {
    summary["skipped"] = "figures off";
  }
  out.summary = json{{"points", summary}};
  return out;
}

// Runs a stage's work in a forked child and returns its output. Why: CHOLMOD's supernodal
// factorization opens OpenMP regions with a fixed team of 4, and libgomp is not fork-safe: a
// process that has its thread pool and then forks campaign workers sees them deadlock in
// their first factorization. With every stage in its own child, the parent never starts a
// pool, and each child forks its workers (campaign stages) before any OpenMP region of its own.
// InputError and SolverFailure cross back with their message; the child's CPU time is counted
// by the parent's RUSAGE_CHILDREN.
StageOutput RunIsolated(const std::function<StageOutput()>& work) {
  int fd[2];
  Require(pipe(fd) == 0, std::string("reproduce: pipe: ") + std::strerror(errno));
  std::fflush(nullptr);
  const pid_t pid = fork();
  Require(pid >= 0, std::string("reproduce: fork: ") + std::strerror(errno));
  if (pid == 0) {
    close(fd[0]);
    json reply;
    try {
      const StageOutput out = work();
      reply = json{{"outputs", out.outputs}, {"summary", out.summary}};
    } catch (const InputError& e) {
      reply = json{{"error", "input"}, {"message", e.what()}};
    } catch (const SolverFailure& e) {
      reply = json{{"error", "solver"}, {"message", e.what()}};
    } catch (const std::exception& e) {
      reply = json{{"error", "internal"}, {"message", e.what()}};
    }
    const std::string text = reply.dump();
    for (size_t done = 0; done < text.size();) {
      const ssize_t w = write(fd[1], text.data() + done, text.size() - done);
      if (w <= 0) _exit(1);
      done += static_cast<size_t>(w);
    }
    close(fd[1]);
    std::fflush(nullptr);
    _exit(0);
  }
  close(fd[1]);
  std::string text;
  char buf[65536];
  for (ssize_t n; (n = read(fd[0], buf, sizeof buf)) != 0;) {
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) break;
    text.append(buf, static_cast<size_t>(n));
  }
  close(fd[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  json reply;
  try {
    reply = json::parse(text);
  } catch (const std::exception&) {
    throw SolverFailure("reproduce: the stage's process died (" +
                        (WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status))
                                             : "exit " + std::to_string(WEXITSTATUS(status))) +
                        ")");
  }
  if (reply.contains("error")) {
    const std::string kind = reply["error"], message = reply["message"];
    if (kind == "input") throw InputError(message);
    if (kind == "solver") throw SolverFailure(message);
    throw std::runtime_error(message);
  }
  return StageOutput{reply["outputs"].get<std::vector<std::string>>(), reply["summary"]};
}

std::vector<std::string> PointIds(const std::vector<double>& stops) {
  std::vector<std::string> ids;
  for (double r : stops) {
    std::string n = BiaxialStopName(r);
    ids.push_back(n.substr(0, n.size() - 3));
  }
  return ids;
}

std::vector<std::string> StatePaths(const fs::path& dir, const std::vector<std::string>& ids) {
  std::vector<std::string> out;
  for (const std::string& id : ids) out.push_back(fs::absolute(dir / (id + ".h5")).string());
  return out;
}

}  // namespace

StudyResult RunStudy(const ReproduceConfig& c, const fs::path& root, const StudyOptions& o) {
  StudyResult r;
  r.kappa = c.assembly.kappa;
  r.root = root;
  r.point_ids = PointIds(c.biaxial.stops);
  StageRunner runner(root);
  const json cfg = ConfigJson(c);
  auto run = [&](const std::string& name, json inputs, const std::function<StageOutput(const fs::path&)>& work) {
    Say(o, "stage " + name + " ...");
    const StageRecord& rec =
        runner.Run(name, inputs, [&](const fs::path& d) { return RunIsolated([&] { return work(d); }); });
    Say(o, "stage " + name + (rec.reused ? ": reused (" : ": done (") + Seconds(rec.wall_seconds) + " wall, " +
               Seconds(rec.cpu_seconds) + " CPU" + (rec.reused ? " when made)" : ")"));
    return rec.hash;
  };
  const std::string h_asm =
      run("assembly", cfg["assembly"], [&](const fs::path& d) { return AssemblyStage(c, d, o); });
  const std::string h_bx = run("biaxial", json{{"biaxial", cfg["biaxial"]}, {"assembly", h_asm}},
                               [&](const fs::path& d) { return BiaxialStage(c, runner.Folder("assembly") / "iso.h5", d, o); });
  const std::string h_eq =
      run("equilibrate", json{{"tol", c.probes.tol}, {"biaxial", h_bx}},
          [&](const fs::path& d) { return EquilibrateStage(c, runner.Folder("biaxial"), d, r.point_ids, o); });
  const fs::path points = runner.Folder("equilibrate");
  const std::string h_mod = run("moduli", json{{"equilibrate", h_eq}},
                                [&](const fs::path& d) { return ModuliStage(points, d, r.point_ids); });
  const std::vector<std::string> states = StatePaths(points, r.point_ids);
  json probe_in = cfg["probes"];
  probe_in.erase("workers");  // the tables do not depend on the worker count
  const std::string h_pr = run("probes", json{{"probes", probe_in}, {"equilibrate", h_eq}}, [&](const fs::path& d) {
    return CampaignStage(states, c.probes.sets, c.probes.amplitudes, c.probes.base, c.probes.tol,
                         CampaignEngine::kQuasistatic, c.probes.workers, d, o, "probes");
  });
  std::string h_xv = "none";
  if (!c.crossval.points.empty()) {
    std::vector<std::string> xv_ids;
    for (double p : c.crossval.points) xv_ids.push_back(PointIds({p})[0]);
    h_xv = run("crossval",
               json{{"crossval", cfg["crossval"]}, {"base", c.probes.base}, {"equilibrate", h_eq}},
               [&](const fs::path& d) {
                 return CampaignStage(StatePaths(points, xv_ids), c.crossval.sets, c.crossval.amplitudes,
                                      c.probes.base, 0, CampaignEngine::kBoth, c.probes.workers, d, o, "crossval");
               });
  }
  const bool figures = c.report.figures;
  const std::string h_an =
      run("analysis", json{{"probes", h_pr}, {"biaxial", h_bx}, {"fabric_bins", c.report.fabric_bins}, {"figures", figures}},
          [&](const fs::path& d) {
            return AnalysisStage(c, runner.Folder("probes"), states, runner.Folder("biaxial") / "curve.csv", d, o,
                                 figures);
          });
  {
    std::ifstream f(runner.Folder("analysis") / "analysis.json");
    r.analysis = json::parse(f);
  }
  if (o.pictures)
    run("pictures", json{{"analysis", h_an}, {"figures", figures}}, [&](const fs::path& d) {
      return PicturesStage(r.analysis, points, runner.Folder("probes") / "sliding.csv", d, o, figures);
    });
  (void)h_mod;
  (void)h_xv;
  r.records = runner.records();
  r.moduli = r.Record("moduli")->summary;
  r.n_failed_directions = r.Record("probes")->summary.value("n_failed", 0);
  return r;
}

}  // namespace granprobe::cli
