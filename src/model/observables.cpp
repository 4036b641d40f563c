#include "src/model/observables.h"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <numbers>

#include "src/model/contact_law.h"
#include "src/model/contacts.h"
#include "src/model/error.h"

namespace granprobe {

Mat2 LoveStress(const State& state) {
  Mat2 sum = Mat2::Zero();
  for (const Contact& c : state.contacts) {
    if (c.fn == 0.0 && c.ft == 0.0) continue;
    const Vec2 b = state.Branch(c);
    const ContactGeometry g = ComputeGeometry(b, state.radius[c.i], state.radius[c.j]);
    sum += (c.fn * g.n + c.ft * g.t) * b.transpose();
  }
  return sum / state.cell.Area();
}

Vec3 StrainVec3(const Cell& cell, const Cell& reference) {
  const Mat2 f = cell.h() * reference.h_inverse() - Mat2::Identity();
  return -ToVec3(0.5 * (f + f.transpose()));
}

double SolidFraction(const State& state) {
  double area = 0;
  for (double r : state.radius) area += std::numbers::pi * r * r;
  return area / state.cell.Area();
}

std::vector<bool> FindRattlers(const State& state) {
  const int n = state.NumDisks();
  const int min_contacts = state.params.mu > 0 ? 2 : 3;
  std::vector<bool> rattler(n, false);
  std::vector<int> count(n, 0);
  for (const Contact& c : state.contacts)
    if (c.fn > 0) ++count[c.i], ++count[c.j];
  // Peel disks off until every remaining disk has enough force-carrying contacts.
  std::vector<int> stack;
  for (int i = 0; i < n; ++i)
    if (count[i] < min_contacts) rattler[i] = true, stack.push_back(i);
  if (!stack.empty()) {
    std::vector<std::vector<int>> adj(n);
    for (const Contact& c : state.contacts)
      if (c.fn > 0) adj[c.i].push_back(c.j), adj[c.j].push_back(c.i);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      for (int j : adj[i]) {
        if (rattler[j]) continue;
        if (--count[j] < min_contacts) rattler[j] = true, stack.push_back(j);
      }
    }
  }
  return rattler;
}

Coordination ComputeCoordination(const State& state, const std::vector<bool>& rattler) {
  Coordination z;
  const int n = state.NumDisks();
  z.n_contacts = static_cast<int>(state.contacts.size());
  z.n_rattlers = static_cast<int>(std::count(rattler.begin(), rattler.end(), true));
  for (const Contact& c : state.contacts)
    if (c.fn > 0 && !rattler[c.i] && !rattler[c.j]) ++z.n_backbone_contacts;
  z.z = n > 0 ? 2.0 * z.n_contacts / n : 0.0;
  const int nb = n - z.n_rattlers;
  z.z_backbone = nb > 0 ? 2.0 * z.n_backbone_contacts / nb : 0.0;
  return z;
}

Residuals ComputeResiduals(const State& state, const std::vector<bool>& rattler) {
  Residuals r;
  const DiskLoads loads = ComputeDiskLoads(state);
  const double p = state.params.pressure;
  for (int i = 0; i < state.NumDisks(); ++i) {
    if (rattler[i]) continue;
    const double f = loads.force[i].norm() / p;  // P·d with d = 1
    if (f > r.max_force) r.max_force = f, r.worst_disk = i;
    r.max_moment = std::max(r.max_moment, std::abs(loads.moment[i]) / p);
  }
  const Vec3 sigma = StressVec3(state);
  for (int a = 0; a < 3; ++a)
    if (state.control.IsStressControlled(a))
      r.max_stress_error = std::max(r.max_stress_error, std::abs(sigma[a] - state.control.value[a]) / p);
  return r;
}

Residuals ResidualsOfPositions(const State& state) {
  State st = state;
  EvaluateContacts(st);
  return ComputeResiduals(st, FindRattlers(st));
}

double IncrementRoundingFloor(const State& state) {
  double r = 0;
  for (double x : state.radius) r = std::max(r, x);
  return state.params.kn * std::numeric_limits<double>::epsilon() * 2 * r / state.params.pressure;
}

void RequireResolvableTolerance(double tol, double bound, const char* engine, const char* where,
                                const std::function<std::string()>& floor) {
  if (tol >= bound) return;
  char head[160], tail[96];
  std::snprintf(head, sizeof head, "%s: tol %.3g is below what double precision resolves %s: ", engine, tol, where);
  std::snprintf(tail, sizeof tail, "; the smallest tolerance accepted is %.3g P.d", bound);
  throw InputError(head + floor() + tail);
}

double RoundingFloor(const State& state) {
  return state.params.kn * std::numeric_limits<double>::epsilon() * state.cell.h().cwiseAbs().maxCoeff() /
         state.params.pressure;
}

double SlidingFraction(const State& state) {
  int carrying = 0, sliding = 0;
  for (const Contact& c : state.contacts) {
    if (c.fn <= 0) continue;
    ++carrying;
    if (c.sliding) ++sliding;
  }
  return carrying ? static_cast<double>(sliding) / carrying : 0.0;
}

}  // namespace granprobe
