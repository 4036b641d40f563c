// Contact bookkeeping shared by every engine: evaluating the stored contacts on the current
// geometry, refreshing the contact set (open ones deleted with their history, new ones at
// δ = 0), and wrapping positions while keeping every branch vector unchanged.
#pragma once
#include <vector>

#include "src/model/state.h"

namespace granprobe {

// Recomputes fn, ft (and the sliding flag) of every stored contact from the geometry and its
// stored δ: F_N = K_N h_c, F_T = −K_T δ, with the Coulomb return mapping applied to δ.
// Contacts that are open keep fn = ft = 0.
void EvaluateContacts(State& state);
// The same for one contact of `state`.
void EvaluateContact(const State& state, Contact& contact);

// Makes the contact list the set of overlapping pairs (h_c > 0): existing contacts keep δ,
// open ones are deleted, new ones start at δ = 0; then EvaluateContacts. Sorted by (i, j, k).
void RefreshContacts(State& state);

// Wraps every reduced position into [0,1)² and adjusts the image shifts of the contacts so
// that their branch vectors are unchanged.
void WrapPositions(State& state);

// Net contact force (N×2, P·d) and moment (N, P·d²) on every disk from the stored fn, ft.
struct DiskLoads {
  std::vector<Vec2> force;
  std::vector<double> moment;
};
DiskLoads ComputeDiskLoads(const State& state);

}  // namespace granprobe
