#include "src/model/contacts.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "src/model/contact_law.h"
#include "src/model/neighbors.h"

namespace granprobe {

void EvaluateContact(const State& state, Contact& c) {
  const Parameters& p = state.params;
  const ContactGeometry g = ComputeGeometry(state.Branch(c), state.radius[c.i], state.radius[c.j]);
  if (g.overlap <= 0) {
    c.fn = c.ft = 0.0;
    c.sliding = false;
    return;
  }
  c.fn = NormalForce(g.overlap, p.kn);
  const TangentialResult tr = CoulombReturn(c.delta, c.fn, p.kt, p.mu);
  c.delta = tr.delta;
  c.ft = tr.ft;
  c.sliding = tr.sliding || AtCoulombLimit(tr.ft, c.fn, p.mu);
}

void EvaluateContacts(State& state) {
  for (Contact& c : state.contacts) EvaluateContact(state, c);
}

void RefreshContacts(State& state) {
  std::map<std::tuple<int, int, int, int>, double> history;
  for (const Contact& c : state.contacts) {
    // Store with i < j so that lookups match FindPairs.
    if (c.i < c.j)
      history[{c.i, c.j, c.k[0], c.k[1]}] = c.delta;
    else
      // Reversing i↔j flips n and t together, so F_T (and δ) along the new t is unchanged.
      history[{c.j, c.i, -c.k[0], -c.k[1]}] = c.delta;
  }
  const auto pairs = FindPairs(state.cell, state.s, state.radius, 0.0);
  std::vector<Contact> next;
  next.reserve(pairs.size());
  for (const PairCandidate& pc : pairs) {
    Contact c;
    c.i = pc.i;
    c.j = pc.j;
    c.k = pc.k;
    if (ComputeGeometry(state.Branch(c), state.radius[c.i], state.radius[c.j]).overlap <= 0) continue;
    auto it = history.find({c.i, c.j, c.k[0], c.k[1]});
    c.delta = it == history.end() ? 0.0 : it->second;
    next.push_back(c);
  }
  state.contacts = std::move(next);
  EvaluateContacts(state);
}

void WrapPositions(State& state) {
  const int n = state.NumDisks();
  std::vector<Int2> shift(n);
  for (int i = 0; i < n; ++i) {
    for (int a = 0; a < 2; ++a) {
      double f = std::floor(state.s[i][a]);
      double x = state.s[i][a] - f;
      if (x >= 1.0) {  // floor of a tiny negative number
        x = 0.0;
        f += 1.0;
      }
      state.s[i][a] = x;
      shift[i][a] = static_cast<int>(f);
    }
  }
  // s_new = s_old − f: branch h(s_j − s_i + k) is kept with k_new = k + f_j − f_i.
  for (Contact& c : state.contacts) c.k += shift[c.j] - shift[c.i];
}

DiskLoads ComputeDiskLoads(const State& state) {
  const int n = state.NumDisks();
  DiskLoads loads{std::vector<Vec2>(n, Vec2::Zero()), std::vector<double>(n, 0.0)};
  for (const Contact& c : state.contacts) {
    if (c.fn == 0.0 && c.ft == 0.0) continue;
    const ContactGeometry g = ComputeGeometry(state.Branch(c), state.radius[c.i], state.radius[c.j]);
    const PairForce f = ContactForce(g, c.fn, c.ft, state.radius[c.i], state.radius[c.j]);
    loads.force[c.j] += f.force_on_j;
    loads.force[c.i] -= f.force_on_j;
    loads.moment[c.i] += f.moment_i;
    loads.moment[c.j] += f.moment_j;
  }
  return loads;
}

}  // namespace granprobe
