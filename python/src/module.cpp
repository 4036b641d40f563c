// granprobe._core: the pybind11 bindings of the public C++ API (include/granprobe), used
// through the package python/granprobe (docs/api.md). Arrays in and out are NumPy float64;
// every argument is checked here (shape, dtype, finiteness) so that nothing reaching the
// library can crash the interpreter: bad input raises ValueError naming the argument
// (granprobe::InputError is translated to ValueError), other library errors RuntimeError.
// Solves run with the GIL released; progress callbacks take it back, and an exception they
// raise (KeyboardInterrupt included: signals are checked at each call) ends the solve and is
// re-raised.
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <granprobe/granprobe.h>

namespace py = pybind11;
using namespace py::literals;
namespace gp = granprobe::api;

namespace {

// ---- arguments ----

// A float64 C-contiguous copy of `value`, checked: numeric dtype, `ndim`, `cols` columns when
// cols > 0, finite (and > 0 when positive). ValueError naming `name` otherwise.
py::array_t<double> RealArray(const py::handle& value, const char* name, int ndim, py::ssize_t cols = 0,
                              bool positive = false) {
  py::array a;
  try {
    a = py::array::ensure(value);
  } catch (const py::error_already_set&) {
  }
  if (!a) throw py::value_error(std::string(name) + ": expected an array of numbers");
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::value_error(std::string(name) + ": expected real numbers, got dtype " +
                          py::str(a.dtype()).cast<std::string>());
  if (a.ndim() != ndim || (cols > 0 && a.shape(ndim - 1) != cols)) {
    std::string want = ndim == 1 ? "(N,)" : "(N, " + std::to_string(cols) + ")";
    if (ndim == 2 && cols == 2 && std::string(name) == "cell") want = "(2, 2)";
    std::string got = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) got += (d ? ", " : "") + std::to_string(a.shape(d));
    got += a.ndim() == 1 ? ",)" : ")";
    throw py::value_error(std::string(name) + ": expected shape " + want + ", got " + got);
  }
  auto out = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!out) throw py::value_error(std::string(name) + ": cannot convert to float64");
  const double* p = out.data();
  for (py::ssize_t i = 0; i < out.size(); ++i) {
    if (!std::isfinite(p[i]))
      throw py::value_error(std::string(name) + ": element " + std::to_string(i) + " is not finite");
    if (positive && !(p[i] > 0))
      throw py::value_error(std::string(name) + ": element " + std::to_string(i) + " = " + std::to_string(p[i]) +
                            ": must be > 0");
  }
  return out;
}

std::vector<double> ToVector(const py::array_t<double>& a) { return std::vector<double>(a.data(), a.data() + a.size()); }

double Finite(double x, const char* name) {
  if (!std::isfinite(x)) throw py::value_error(std::string(name) + ": must be finite");
  return x;
}

// ---- results ----

py::array_t<double> Array(const std::vector<double>& v, std::vector<py::ssize_t> shape) {
  py::array_t<double> a(shape);
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}
py::array_t<double> Array3(const gp::Vec3& v) { return Array({v.begin(), v.end()}, {3}); }
py::array_t<double> Array33(const gp::Mat3& m) { return Array({m.begin(), m.end()}, {3, 3}); }
py::array_t<double> Array22(const gp::Mat2& m) { return Array({m.begin(), m.end()}, {2, 2}); }

template <class T, class F>
py::array_t<T> Column(std::size_t n, F&& f) {
  py::array_t<T> a(static_cast<py::ssize_t>(n));
  T* p = a.mutable_data();
  for (std::size_t i = 0; i < n; ++i) p[i] = f(i);
  return a;
}

// The probe table as columns (the CSV's names); the package turns it into a structured array
// or a DataFrame.
py::dict RecordColumns(const std::vector<gp::ProbeRecord>& r) {
  const std::size_t n = r.size();
  py::dict d;
  py::list state, label, solver, status;
  for (const auto& x : r) {
    state.append(x.state);
    label.append(x.label);
    solver.append(x.solver);
    status.append(x.status);
  }
  d["state"] = state;
  d["direction"] = Column<int>(n, [&](std::size_t i) { return r[i].direction; });
  d["label"] = label;
  d["alpha"] = Column<double>(n, [&](std::size_t i) { return r[i].alpha; });
  d["k"] = Column<double>(n, [&](std::size_t i) { return r[i].k; });
  const std::pair<const char*, gp::Vec3 gp::ProbeRecord::*> vecs[] = {
      {"dsig", &gp::ProbeRecord::dsig}, {"deps", &gp::ProbeRecord::deps},
      {"deps_e", &gp::ProbeRecord::deps_e}, {"deps_p", &gp::ProbeRecord::deps_p}};
  for (const auto& [name, member] : vecs)
    for (int c = 0; c < 3; ++c)
      d[py::str(std::string(name) + std::to_string(c + 1))] =
          Column<double>(n, [&](std::size_t i) { return (r[i].*member)[c]; });
  d["solver"] = solver;
  d["status"] = status;
  d["iterations"] = Column<int>(n, [&](std::size_t i) { return r[i].iterations; });
  d["residual"] = Column<double>(n, [&](std::size_t i) { return r[i].residual; });
  d["n_sliding"] = Column<int>(n, [&](std::size_t i) { return r[i].n_sliding; });
  d["n_opened"] = Column<int>(n, [&](std::size_t i) { return r[i].n_opened; });
  d["n_created"] = Column<int>(n, [&](std::size_t i) { return r[i].n_created; });
  d["n_rattlers_removed"] = Column<int>(n, [&](std::size_t i) { return r[i].n_rattlers_removed; });
  d["seconds"] = Column<double>(n, [&](std::size_t i) { return r[i].seconds; });
  return d;
}

py::dict SlidingColumns(const std::vector<gp::SlidingRecord>& r) {
  const std::size_t n = r.size();
  py::dict d;
  py::list state;
  for (const auto& x : r) state.append(x.state);
  d["state"] = state;
  d["direction"] = Column<int>(n, [&](std::size_t i) { return r[i].direction; });
  d["k"] = Column<double>(n, [&](std::size_t i) { return r[i].k; });
  d["i"] = Column<int>(n, [&](std::size_t i) { return r[i].i; });
  d["j"] = Column<int>(n, [&](std::size_t i) { return r[i].j; });
  d["normal_angle"] = Column<double>(n, [&](std::size_t i) { return r[i].normal_angle; });
  d["slip"] = Column<double>(n, [&](std::size_t i) { return r[i].slip; });
  d["fn"] = Column<double>(n, [&](std::size_t i) { return r[i].fn; });
  return d;
}

py::dict AdvanceDict(const gp::AdvanceSummary& s) {
  return py::dict("status"_a = gp::ToString(s.status), "message"_a = s.message, "steps"_a = s.steps,
                  "max_force_residual"_a = s.max_force_residual, "max_moment_residual"_a = s.max_moment_residual,
                  "max_stress_residual"_a = s.max_stress_residual, "seconds"_a = s.seconds,
                  "report"_a = s.BriefReport());
}

// ---- the GIL and callbacks ----

struct CallbackAborted {};  // not a std::exception: nothing in the library converts it

// Holds the Python exception raised by a callback while the solve unwinds.
struct CallbackError {
  std::unique_ptr<py::error_already_set> error;
  // Runs a callback body with the GIL held; a Python exception (or a pending signal) is kept
  // and the solve is ended with CallbackAborted.
  template <class F>
  void Call(F&& f) {
    py::gil_scoped_acquire gil;
    try {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      f();
    } catch (py::error_already_set& e) {
      error = std::make_unique<py::error_already_set>(std::move(e));
      throw CallbackAborted{};
    }
  }
};

// Runs `solve` with the GIL released; re-raises a callback's exception.
template <class F>
auto Solve(CallbackError& cb, F&& solve) -> decltype(solve()) {
  try {
    py::gil_scoped_release release;
    return solve();
  } catch (const CallbackAborted&) {
    if (cb.error) {
      py::error_already_set e = std::move(*cb.error);
      cb.error.reset();
      throw e;
    }
    throw std::runtime_error("granprobe: a progress callback failed");
  }
}

gp::ProgressCallback AdvanceProgress(CallbackError& cb, const std::optional<py::function>& progress) {
  if (!progress) return {};
  py::function f = *progress;
  return [&cb, f](const gp::Progress& p) {
    cb.Call([&] {
      f(py::dict("step"_a = p.step, "time"_a = p.time, "stress"_a = Array3(p.stress), "n_contacts"_a = p.n_contacts,
                 "residual"_a = p.residual));
    });
  };
}

// ---- functions ----

gp::State FromArrays(const py::handle& positions, const py::handle& radii, const py::handle& cell, double kn,
                     std::optional<double> kt, double mu, double zeta, double density, double pressure) {
  const auto pos = RealArray(positions, "positions", 2, 2);
  const auto rad = RealArray(radii, "radii", 1, 0, /*positive=*/true);
  if (rad.shape(0) != pos.shape(0))
    throw py::value_error("radii: expected " + std::to_string(pos.shape(0)) + " radii (one per row of positions), got " +
                          std::to_string(rad.shape(0)));
  const auto h = RealArray(cell, "cell", 2, 2);
  if (h.shape(0) != 2) throw py::value_error("cell: expected shape (2, 2)");
  gp::StateArrays a;
  a.positions = ToVector(pos);
  a.radii = ToVector(rad);
  std::copy(h.data(), h.data() + 4, a.cell.begin());
  a.parameters.kn = Finite(kn, "kn");
  a.parameters.kt = Finite(kt.value_or(kn), "kt");
  a.parameters.mu = Finite(mu, "mu");
  a.parameters.zeta = Finite(zeta, "zeta");
  a.parameters.density = Finite(density, "density");
  a.parameters.pressure = Finite(pressure, "pressure");
  py::gil_scoped_release release;
  return gp::StateFromArrays(a);
}

py::dict ContactsDict(const gp::State& s) {
  const auto c = s.Contacts();
  const std::size_t n = c.size();
  py::array_t<int> image({static_cast<py::ssize_t>(n), py::ssize_t{2}});
  auto im = image.mutable_unchecked<2>();
  for (std::size_t k = 0; k < n; ++k) {
    im(k, 0) = c[k].image[0];
    im(k, 1) = c[k].image[1];
  }
  return py::dict("i"_a = Column<int>(n, [&](std::size_t k) { return c[k].i; }),
                  "j"_a = Column<int>(n, [&](std::size_t k) { return c[k].j; }), "image"_a = image,
                  "delta"_a = Column<double>(n, [&](std::size_t k) { return c[k].delta; }),
                  "fn"_a = Column<double>(n, [&](std::size_t k) { return c[k].fn; }),
                  "ft"_a = Column<double>(n, [&](std::size_t k) { return c[k].ft; }),
                  "sliding"_a = Column<bool>(n, [&](std::size_t k) { return c[k].sliding; }));
}

// As `granprobe info --json`'s "reevaluated_residuals".
py::dict ReevaluatedDict(const gp::StateResiduals& r) {
  return py::dict("max_force"_a = r.max_force, "max_moment"_a = r.max_moment, "max_stress"_a = r.max_stress);
}

py::dict InfoDict(const gp::State& s) {
  const gp::StateInfo i = s.Info();
  const auto finite_or_none = [](double x) -> py::object { return std::isfinite(x) ? py::object(py::float_(x)) : py::object(py::none()); };
  return py::dict("n"_a = i.n, "n_rattlers"_a = i.n_rattlers, "n_contacts"_a = i.n_contacts,
                  "n_backbone_contacts"_a = i.n_backbone_contacts, "solid_fraction"_a = i.solid_fraction,
                  "z"_a = i.z, "z_backbone"_a = i.z_backbone, "stress"_a = Array3(i.stress),
                  "stress_ratio"_a = finite_or_none(i.stress_ratio), "p"_a = i.p, "q"_a = i.q,
                  "strain"_a = Array3(i.strain), "max_force_residual"_a = i.max_force_residual,
                  "max_moment_residual"_a = i.max_moment_residual, "max_stress_residual"_a = i.max_stress_residual,
                  "reevaluated_residuals"_a = ReevaluatedDict(s.ReevaluatedResiduals()),
                  "sliding_fraction"_a = i.sliding_fraction, "kappa"_a = i.kappa);
}

py::dict ParametersDict(const gp::Parameters& p) {
  return py::dict("kn"_a = p.kn, "kt"_a = p.kt, "mu"_a = p.mu, "zeta"_a = p.zeta, "density"_a = p.density,
                  "pressure"_a = p.pressure);
}

py::dict ModuliDict(const gp::ModuliSummary& s) {
  return py::dict("status"_a = s.status, "message"_a = s.message, "C"_a = Array33(s.C),
                  "C_affine"_a = Array33(s.C_affine), "C11"_a = s.c11, "C12"_a = s.c12, "C22"_a = s.c22,
                  "C33"_a = s.c33, "C11_affine"_a = s.c11_affine, "C12_affine"_a = s.c12_affine,
                  "C22_affine"_a = s.c22_affine, "C33_affine"_a = s.c33_affine, "asymmetry"_a = s.asymmetry,
                  "n"_a = s.n_disks, "n_rattlers"_a = s.n_rattlers, "n_contacts"_a = s.n_contacts,
                  "n_mechanisms"_a = s.n_mechanisms, "z"_a = s.z, "z_backbone"_a = s.z_backbone,
                  "unstable_disks"_a = s.unstable_disks, "warnings"_a = s.warnings, "seconds"_a = s.seconds);
}

std::vector<gp::ProbeDirection> Directions(const gp::State& state, const std::optional<std::string>& set,
                                           const std::optional<py::object>& directions,
                                           const std::optional<std::vector<std::string>>& labels) {
  if (set.has_value() == directions.has_value())
    throw py::value_error("probe: give exactly one of set= (a named probe set) and directions= (an (M, 3) array)");
  if (set) return gp::ProbeSet(*set, state);
  const auto d = RealArray(*directions, "directions", 2, 3);
  if (d.shape(0) == 0) throw py::value_error("directions: no direction");
  if (labels && static_cast<py::ssize_t>(labels->size()) != d.shape(0))
    throw py::value_error("labels: expected " + std::to_string(d.shape(0)) + " labels (one per direction), got " +
                          std::to_string(labels->size()));
  std::vector<gp::ProbeDirection> out;
  const auto u = d.unchecked<2>();
  for (py::ssize_t i = 0; i < d.shape(0); ++i) {
    const std::string label = labels ? (*labels)[i] : "d" + std::to_string(i);
    const gp::Vec3 v{u(i, 0), u(i, 1), u(i, 2)};
    if (v[0] == 0 && v[1] == 0 && v[2] == 0)
      throw py::value_error("directions: row " + std::to_string(i) + " is zero");
    out.push_back(gp::MakeDirection(v, label));
  }
  return out;
}

gp::ProbeOptions MakeProbeOptions(const py::handle& amplitudes, double base, const std::string& solver, double tol,
                                  bool polish, double slip_threshold, const std::string& state_id,
                                  const std::string& qs_method, std::optional<int> dem_ramp_steps,
                                  std::optional<double> dem_drag, std::optional<long long> dem_max_steps) {
  gp::ProbeOptions o;
  o.amplitudes = ToVector(RealArray(amplitudes, "amplitudes", 1, 0, /*positive=*/true));
  o.base = Finite(base, "base");
  o.solver = solver;
  o.tol = Finite(tol, "tol");
  o.polish = polish;
  o.slip_threshold = Finite(slip_threshold, "slip_threshold");
  o.state_id = state_id;
  o.qs_method = qs_method;
  o.dem_ramp_steps = dem_ramp_steps;
  if (dem_drag) o.dem_drag = Finite(*dem_drag, "dem_drag");
  o.dem_max_steps = dem_max_steps;
  o.Validate();
  return o;
}

py::dict Probe(const gp::State& state, const std::optional<std::string>& set,
               const std::optional<py::object>& directions, const std::optional<std::vector<std::string>>& labels,
               const py::handle& amplitudes, double base, const std::string& solver, double tol, bool polish,
               double slip_threshold, const std::string& state_id, const std::string& qs_method,
               std::optional<int> dem_ramp_steps, std::optional<double> dem_drag,
               std::optional<long long> dem_max_steps, const std::optional<py::function>& progress) {
  const gp::ProbeOptions o = MakeProbeOptions(amplitudes, base, solver, tol, polish, slip_threshold, state_id,
                                              qs_method, dem_ramp_steps, dem_drag, dem_max_steps);
  const std::vector<gp::ProbeDirection> dirs = Directions(state, set, directions, labels);
  CallbackError cb;
  gp::ProbeProgressCallback on_direction;
  if (progress) {
    py::function f = *progress;
    const int n = static_cast<int>(dirs.size());
    on_direction = [&cb, f, n](int d, const std::vector<gp::ProbeRecord>& rows) {
      int converged = 0;
      double seconds = 0;
      for (const auto& r : rows) {
        converged += r.status == "converged";
        seconds += r.seconds;
      }
      cb.Call([&] {
        f(py::dict("direction"_a = d, "n_directions"_a = n, "label"_a = rows.empty() ? "" : rows.front().label,
                   "converged"_a = converged, "amplitudes"_a = rows.size(), "seconds"_a = seconds));
      });
    };
  }
  const gp::ProbeSummary s = Solve(cb, [&] { return gp::RunProbes(state, dirs, o, on_direction); });
  return py::dict("status"_a = s.status, "records"_a = RecordColumns(s.records), "sliding"_a = SlidingColumns(s.sliding),
                  "warnings"_a = s.warnings, "stress0"_a = Array3(s.stress0), "moduli"_a = Array33(s.moduli),
                  "input_residual"_a = s.input_residual, "n_directions"_a = s.n_directions,
                  "n_failed"_a = s.n_failed, "seconds"_a = s.seconds, "report"_a = s.BriefReport());
}

// Probe records back from columns (for the estimators): the columns the estimators read.
std::vector<gp::ProbeRecord> RecordsFromColumns(const py::dict& d) {
  for (const char* key : {"alpha", "k", "deps_p1", "deps_p2", "deps_p3", "status"})
    if (!d.contains(key)) throw py::value_error(std::string("records: no column '") + key + "'");
  const auto get = [&](const char* key) {
    auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(d[key]);
    if (!a || a.ndim() != 1) throw py::value_error(std::string("records: column '") + key + "' is not a 1-D array");
    return a;
  };
  const auto alpha = get("alpha"), k = get("k"), p1 = get("deps_p1"), p2 = get("deps_p2"), p3 = get("deps_p3");
  const auto status = d["status"].cast<std::vector<std::string>>();
  const py::ssize_t n = alpha.shape(0);
  for (const auto* a : {&k, &p1, &p2, &p3})
    if (a->shape(0) != n) throw py::value_error("records: columns of different lengths");
  if (static_cast<py::ssize_t>(status.size()) != n) throw py::value_error("records: columns of different lengths");
  std::vector<gp::ProbeRecord> out(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    out[i].alpha = alpha.data()[i];
    out[i].k = k.data()[i];
    out[i].deps_p = {p1.data()[i], p2.data()[i], p3.data()[i]};
    out[i].status = status[i];
  }
  return out;
}

py::dict FlowRuleDict(const gp::FlowRule& f) {
  return py::dict("alpha_pfd"_a = f.alpha_pfd, "spread"_a = f.spread, "max_deviation"_a = f.max_deviation,
                  "collinearity"_a = f.collinearity, "n_records"_a = f.n_records);
}

py::dict YieldDict(const gp::YieldFit& y) {
  return py::dict("alpha_nyc"_a = y.alpha_nyc, "alpha_uncertainty"_a = y.alpha_uncertainty,
                  "amplitude"_a = y.amplitude, "rms_residual"_a = y.rms_residual,
                  "relative_residual"_a = y.relative_residual, "n_records"_a = y.n_records);
}

// granprobe.State.
void RegisterState(py::module_& m) {
  py::class_<gp::State>(m, "State", "A packing: disks, periodic cell, contacts with their history, parameters.")
      .def(py::init<>())
      .def_static("load", [](const std::string& path) {
            py::gil_scoped_release release;
            return gp::State::Load(path);
          }, "path"_a, "Reads an HDF5 state file (ValueError naming the file and the problem).")
      .def("save", [](const gp::State& s, const std::string& path) {
            py::gil_scoped_release release;
            s.Save(path);
          }, "path"_a, "Writes the state file atomically.")
      .def_static("from_arrays", &FromArrays, "positions"_a, "radii"_a, "cell"_a, "kn"_a = 1e4,
                  "kt"_a = py::none(), "mu"_a = 0.3, "zeta"_a = 0.98, "density"_a = 1.0, "pressure"_a = 1.0,
                  "A state from positions (N, 2) (real, d), radii (N,) > 0 and the cell h (2, 2); contacts from "
                  "the geometry with zero history; kt defaults to kn.")
      .def_property_readonly("n", &gp::State::NumDisks)
      .def_property_readonly("positions", [](const gp::State& s) {
            return Array(s.Positions(), {s.NumDisks(), 2});
          }, "(N, 2) real positions (d), a copy")
      .def_property_readonly("radii", [](const gp::State& s) { return Array(s.Radii(), {s.NumDisks()}); })
      .def_property_readonly("rotations", [](const gp::State& s) { return Array(s.Rotations(), {s.NumDisks()}); })
      .def_property_readonly("cell", [](const gp::State& s) { return Array22(s.Cell()); }, "h (2, 2), d")
      .def_property_readonly("reference_cell", [](const gp::State& s) { return Array22(s.ReferenceCell()); })
      .def_property_readonly("contacts", &ContactsDict,
                             "dict of arrays i, j, image (M, 2), delta (history, d), fn, ft (P·d), sliding")
      .def_property_readonly("parameters", [](const gp::State& s) { return ParametersDict(s.Parameters()); })
      .def_property_readonly("stress", [](const gp::State& s) { return Array3(s.Stress()); },
                             "Love stress (s11, s22, sqrt2*s12), units of P")
      .def_property_readonly("checksum", &gp::State::Checksum)
      .def("info", &InfoDict, "The summary of `granprobe info` as a dict.")
      .def("copy", [](const gp::State& s) { return gp::State(s); })
      .def("__repr__", [](const gp::State& s) {
        return "<granprobe.State " + std::to_string(s.NumDisks()) + " disks, " + std::to_string(s.Contacts().size()) +
               " contacts>";
      });

}

// moduli, assemble, equilibrate, biaxial.
void RegisterProtocols(py::module_& m) {
  m.def("moduli", [](const gp::State& s, bool geometric, double regularization, double coupling_tolerance) {
        gp::ModuliOptions o;
        o.geometric = geometric;
        o.regularization = Finite(regularization, "regularization");
        o.coupling_tolerance = Finite(coupling_tolerance, "coupling_tolerance");
        o.Validate();
        gp::ModuliSummary r;
        {
          py::gil_scoped_release release;
          r = gp::ComputeModuli(s, o);
        }
        return ModuliDict(r);
      }, "state"_a, "geometric"_a = true, "regularization"_a = 1e-8, "coupling_tolerance"_a = 1e-6,
      "Elastic moduli (units of K_N) as `granprobe moduli --json`.");

  m.def("assemble", [](int n, double kappa, std::uint64_t seed, double tol, double gas_solid_fraction,
                       std::int64_t max_steps, const std::optional<py::function>& progress) {
        gp::AssembleOptions o;
        o.n = n;
        o.kappa = Finite(kappa, "kappa");
        o.seed = seed;
        o.tol = Finite(tol, "tol");
        o.gas_solid_fraction = Finite(gas_solid_fraction, "gas_solid_fraction");
        o.max_steps = max_steps;
        o.Validate();
        CallbackError cb;
        const auto cbk = AdvanceProgress(cb, progress);
        gp::AssembleResult r = Solve(cb, [&] { return gp::Assemble(o, cbk); });
        return py::make_tuple(std::move(r.state), AdvanceDict(r.summary));
      }, "n"_a = 5600, "kappa"_a = 1e4, "seed"_a = 1, "tol"_a = 1e-4, "gas_solid_fraction"_a = 0.4,
      "max_steps"_a = 20'000'000, "progress"_a = py::none(),
      "A random gas compressed at mu = 0 under P to equilibrium (DEM): (state, summary).");

  m.def("equilibrate", [](const gp::State& s, const std::optional<py::object>& stress, bool fixed_cell, double tol,
                          std::int64_t max_steps, const std::string& engine,
                          const std::optional<py::function>& progress) {
        gp::EquilibrateOptions o;
        if (stress) {
          const auto a = RealArray(*stress, "stress", 1);
          if (a.shape(0) != 3) throw py::value_error("stress: expected 3 values (s11, s22, sqrt2*s12)");
          o.stress = gp::Vec3{a.data()[0], a.data()[1], a.data()[2]};
        }
        o.fixed_cell = fixed_cell;
        o.tol = Finite(tol, "tol");
        o.max_steps = max_steps;
        o.engine = gp::ParseEngine(engine);
        o.Validate();
        CallbackError cb;
        const auto cbk = AdvanceProgress(cb, progress);
        gp::EquilibrateResult r = Solve(cb, [&] { return gp::Equilibrate(s, o, cbk); });
        return py::make_tuple(std::move(r.state), AdvanceDict(r.summary));
      }, "state"_a, "stress"_a = py::none(), "fixed_cell"_a = false, "tol"_a = 1e-4, "max_steps"_a = 2'000'000,
      "engine"_a = "dem", "progress"_a = py::none(), "Relaxes a state to static equilibrium: (state, summary).");

  m.def("biaxial", [](const gp::State& s, double mu, const py::handle& stops, double inertia, double tol,
                      double curve_strain, std::int64_t max_loading_steps, std::int64_t max_stop_steps,
                      const std::string& engine, const std::optional<py::function>& progress) {
        gp::BiaxialOptions o;
        o.mu = Finite(mu, "mu");
        o.stops = ToVector(RealArray(stops, "stops", 1, 0, /*positive=*/true));
        o.inertia = Finite(inertia, "inertia");
        o.tol = Finite(tol, "tol");
        o.curve_strain = Finite(curve_strain, "curve_strain");
        o.max_loading_steps = max_loading_steps;
        o.max_stop_steps = max_stop_steps;
        o.engine = gp::ParseEngine(engine);
        o.Validate();
        CallbackError cb;
        const auto cbk = AdvanceProgress(cb, progress);
        gp::BiaxialResult r = Solve(cb, [&] { return gp::Biaxial(s, o, cbk); });
        std::vector<double> flat;
        for (const auto& row : r.curve) flat.insert(flat.end(), row.begin(), row.end());
        const py::ssize_t cols = static_cast<py::ssize_t>(r.curve_columns.size());
        return py::dict("status"_a = gp::ToString(r.status), "message"_a = r.message, "ratios"_a = r.ratios,
                        "states"_a = r.stops, "curve_columns"_a = r.curve_columns,
                        "curve"_a = Array(flat, {static_cast<py::ssize_t>(r.curve.size()), cols}),
                        "seconds"_a = r.seconds);
      }, "state"_a, "mu"_a = 0.3, "stops"_a = std::vector<double>{1.2, 1.4, 1.6, 1.8}, "inertia"_a = 1e-5,
      "tol"_a = 1e-4, "curve_strain"_a = 0.05, "max_loading_steps"_a = 200'000'000, "max_stop_steps"_a = 5'000'000,
      "engine"_a = "dem", "progress"_a = py::none(),
      "Biaxial compression with stops at the stress ratios `stops`: a dict with the stop states and the curve.");

}

// probe_set, probe, campaign, read_probe_table.
void RegisterProbes(py::module_& m) {
  m.def("probe_set", [](const std::string& name, const gp::State& s) {
        const auto dirs = gp::ProbeSet(name, s);
        std::vector<std::string> labels;
        std::vector<double> flat;
        for (const auto& d : dirs) {
          labels.push_back(d.label);
          flat.insert(flat.end(), d.unit.begin(), d.unit.end());
        }
        return py::make_tuple(Array(flat, {static_cast<py::ssize_t>(dirs.size()), 3}), labels);
      }, "name"_a, "state"_a, "The directions (M, 3) and labels of a named probe set.");

  m.def("probe", &Probe, "state"_a, "set"_a = py::none(), "directions"_a = py::none(), "labels"_a = py::none(),
        "amplitudes"_a = std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12},
        "base"_a = 2.8284271247461903e-3, "solver"_a = "quasistatic", "tol"_a = 0.0, "polish"_a = false,
        "slip_threshold"_a = 1e-3, "state_id"_a = "state", "qs_method"_a = "variational",
        "dem_ramp_steps"_a = py::none(), "dem_drag"_a = py::none(), "dem_max_steps"_a = py::none(),
        "progress"_a = py::none(), "Probe paths (records as columns); see granprobe.probe.");

  m.def("campaign", [](const std::vector<std::string>& states, const std::string& output,
                       const std::vector<std::string>& sets, const std::string& engine, const py::handle& amplitudes,
                       double base, double tol, double slip_threshold, const std::string& qs_method,
                       bool mixed_parameters, int workers, const std::optional<py::function>& progress) {
        gp::CampaignOptions o;
        o.states = states;
        o.output = output;
        o.sets = sets;
        o.engine = engine;
        o.probe = MakeProbeOptions(amplitudes, base, "quasistatic", tol, false, slip_threshold, "state", qs_method,
                                   std::nullopt, std::nullopt, std::nullopt);
        o.mixed_parameters = mixed_parameters;
        o.workers = workers;
        o.Validate();
        CallbackError cb;
        gp::CampaignProgressCallback on_task;
        if (progress) {
          py::function f = *progress;
          on_task = [&cb, f](int done, int total, int failed) { cb.Call([&] { f(done, total, failed); }); };
        }
        const gp::CampaignSummary s = Solve(cb, [&] { return gp::RunCampaign(o, on_task); });
        return py::dict("status"_a = s.status, "message"_a = s.message, "n_tasks"_a = s.n_tasks,
                        "n_resumed"_a = s.n_resumed, "n_failed"_a = s.n_failed, "n_records"_a = s.n_records,
                        "seconds"_a = s.seconds, "files"_a = s.files, "report"_a = s.BriefReport());
      }, "states"_a, "output"_a, "sets"_a = std::vector<std::string>{"inplane", "outofplane", "shear", "neutral"},
      "engine"_a = "quasistatic", "amplitudes"_a = std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12},
      "base"_a = 2.8284271247461903e-3, "tol"_a = 0.0, "slip_threshold"_a = 1e-3, "qs_method"_a = "variational",
      "mixed_parameters"_a = false, "workers"_a = 1, "progress"_a = py::none(),
      "A probe campaign over state files into the folder `output` (worker processes).");

  m.def("read_probe_table", [](const std::string& path) { return RecordColumns(gp::ReadProbeTable(path)); },
        "path"_a);

}

// The estimators.
void RegisterAnalysis(py::module_& m) {
  m.def("flow_rule_from_plastic", [](const py::handle& plastic, double min_fraction) {
        const auto a = RealArray(plastic, "plastic", 2, 2);
        std::vector<std::array<double, 2>> v(a.shape(0));
        for (py::ssize_t i = 0; i < a.shape(0); ++i) v[i] = {a.data()[2 * i], a.data()[2 * i + 1]};
        return FlowRuleDict(gp::EstimateFlowRule(v, Finite(min_fraction, "min_fraction")));
      }, "plastic"_a, "min_fraction"_a = 0.05);
  m.def("flow_rule_from_records", [](const py::dict& records, double min_fraction) {
        return FlowRuleDict(gp::EstimateFlowRule(RecordsFromColumns(records), Finite(min_fraction, "min_fraction")));
      }, "records"_a, "min_fraction"_a = 0.05);
  m.def("yield_normal_from_records", [](const py::dict& records) {
        return YieldDict(gp::FitYieldNormal(RecordsFromColumns(records)));
      }, "records"_a);
  m.def("yield_normal", [](const py::handle& alpha, const py::handle& magnitude, const std::vector<int>& group) {
        return YieldDict(gp::FitYieldNormal(ToVector(RealArray(alpha, "alpha", 1)),
                                            ToVector(RealArray(magnitude, "magnitude", 1)), group));
      }, "alpha"_a, "magnitude"_a, "group"_a);
  m.def("fit_through_origin", [](const py::handle& x, const py::handle& y, double kappa) {
        const gp::OriginFit f = gp::FitThroughOrigin(ToVector(RealArray(x, "x", 1)), ToVector(RealArray(y, "y", 1)),
                                                     Finite(kappa, "kappa"));
        return py::dict("modulus"_a = f.modulus, "slope"_a = f.slope, "modulus_uncertainty"_a = f.modulus_uncertainty,
                        "rms_residual"_a = f.rms_residual, "relative_residual"_a = f.relative_residual,
                        "n_records"_a = f.n_records, "n_loading"_a = f.n_loading);
      }, "x"_a, "y"_a, "kappa"_a);
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "granprobe: incremental response of 2D granular packings (bindings of <granprobe/granprobe.h>)";
  m.attr("__version__") = gp::Version();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const granprobe::InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  RegisterState(m);
  RegisterProtocols(m);
  RegisterProbes(m);
  RegisterAnalysis(m);
}
