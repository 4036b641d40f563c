// Public probes (include/granprobe/probe.h) over src/protocols/probe.h: the same options and
// records as `granprobe probe`.
#include <granprobe/probe.h>

#include <cmath>
#include <cstdio>

#include "src/api/convert.h"
#include "src/model/error.h"
#include "src/protocols/probe.h"

namespace granprobe::api {

namespace {

granprobe::ProbeOptions FromApi(const ProbeOptions& o) {
  granprobe::ProbeOptions p;
  p.solver = ParseProbeSolver(o.solver);
  CheckSubstepMethod(o.qs_method);
  p.base = o.base;
  p.amplitudes = o.amplitudes;
  p.tol = o.tol;
  p.polish = o.polish;
  p.slip_threshold = o.slip_threshold;
  p.state_id = o.state_id;
  if (o.dem_ramp_steps) p.dem.ramp_steps = *o.dem_ramp_steps;
  if (o.dem_drag) p.dem.dem.drag = *o.dem_drag;
  if (o.dem_max_steps) p.dem.max_steps = *o.dem_max_steps;
  return p;
}

SlidingRecord ToApi(const granprobe::SlidingRecord& r) {
  return SlidingRecord{r.state, r.direction, r.k, r.i, r.j, r.normal_angle, r.slip, r.fn};
}

}  // namespace

granprobe::ProbeOptions ToInternal(const ProbeOptions& o) { return FromApi(o); }

namespace {

// The 3-vectors of a record, either way (the overloads pick the direction).
Vec3 Converted(const granprobe::Vec3& v) { return api::ToApi(v); }
granprobe::Vec3 Converted(const Vec3& v) { return api::FromApi(v); }

// A probe record's fields, public to internal or back: one list for both directions.
template <class To, class From>
To ConvertedRecord(const From& r) {
  To o;
  o.state = r.state;
  o.direction = r.direction;
  o.label = r.label;
  o.alpha = r.alpha;
  o.k = r.k;
  o.dsig = Converted(r.dsig);
  o.deps = Converted(r.deps);
  o.deps_e = Converted(r.deps_e);
  o.deps_p = Converted(r.deps_p);
  o.solver = r.solver;
  o.status = r.status;
  o.iterations = r.iterations;
  o.residual = r.residual;
  o.n_sliding = r.n_sliding;
  o.n_opened = r.n_opened;
  o.n_created = r.n_created;
  o.n_rattlers_removed = r.n_rattlers_removed;
  o.seconds = r.seconds;
  return o;
}

}  // namespace

ProbeRecord ToApi(const granprobe::ProbeRecord& r) { return ConvertedRecord<ProbeRecord>(r); }
granprobe::ProbeRecord FromApi(const ProbeRecord& r) { return ConvertedRecord<granprobe::ProbeRecord>(r); }

void ProbeOptions::Validate() const { FromApi(*this).Validate(); }

std::vector<ProbeDirection> ProbeSet(const std::string& name, const State& state) {
  Require(name != "custom", "set 'custom': build the directions with MakeDirection");
  std::vector<ProbeDirection> out;
  for (const auto& d : MakeProbeSet(name, StressVec3(state.internal()))) out.push_back({d.label, ToApi(d.unit)});
  return out;
}

ProbeDirection MakeDirection(const Vec3& dsig, const std::string& label) {
  const granprobe::Vec3 v = FromApi(dsig);
  Require(v.allFinite(), "direction '" + label + "': not finite");
  Require(v.norm() > 0, "direction '" + label + "': zero vector");
  return ProbeDirection{label, ToApi(granprobe::Vec3(v.normalized()))};  // as a directions file
}

std::string ProbeSummary::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%d directions, %zu records, %d failed, %.3g s", n_directions, records.size(),
                n_failed, seconds);
  return buf;
}

ProbeSummary RunProbes(const State& state, const std::vector<ProbeDirection>& directions,
                       const ProbeOptions& options, const ProbeProgressCallback& progress) {
  RequireDisks(state, "RunProbes");
  const granprobe::ProbeOptions o = FromApi(options);
  std::vector<granprobe::ProbeDirection> dirs;
  for (const auto& d : directions) dirs.push_back(granprobe::ProbeDirection{d.label, FromApi(d.unit)});
  ProbeProgress internal_progress;
  if (progress)
    internal_progress = [&progress](int d, const std::vector<granprobe::ProbeRecord>& rows) {
      std::vector<ProbeRecord> out;
      for (const auto& r : rows) out.push_back(ToApi(r));
      progress(d, out);
    };
  const ProbeRunSummary s = granprobe::RunProbes(state.internal(), dirs, o, internal_progress);
  ProbeSummary out;
  out.status = s.ok() ? "converged" : "failures";
  for (const auto& r : s.records) out.records.push_back(ToApi(r));
  for (const auto& r : s.sliding) out.sliding.push_back(ToApi(r));
  out.warnings = s.warnings;
  out.stress0 = ToApi(s.stress0);
  out.moduli = ToApi(s.moduli);
  out.input_residual = s.input_residual;
  out.n_directions = s.n_directions;
  out.n_failed = s.n_failed;
  out.seconds = s.seconds;
  return out;
}

void WriteProbeTable(const std::string& path, const std::vector<ProbeRecord>& records) {
  std::vector<granprobe::ProbeRecord> rows;
  for (const auto& r : records) rows.push_back(FromApi(r));
  granprobe::WriteProbeTable(path, rows);
}

std::vector<ProbeRecord> ReadProbeTable(const std::string& path) {
  std::vector<ProbeRecord> out;
  for (const auto& r : granprobe::ReadProbeTable(path)) out.push_back(ToApi(r));
  return out;
}

}  // namespace granprobe::api
