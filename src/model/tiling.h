// Periodic tiling of a state: mx × my copies in the cell h·diag(mx, my). The copies carry the
// same contacts with their history, so an equilibrium of the tile is an exact equilibrium of
// the tiling (same stress, same moduli). Used to build large test and benchmark packings.
#pragma once

#include "src/model/state.h"

namespace granprobe {

// Disk k = (b·mx + a)·N + i is disk i of copy (a, b). Cell and reference cell are scaled,
// velocities and rotations copied, contacts re-indexed with their image shifts and δ, forces
// re-evaluated; engine-specific `extra` data is dropped (it no longer matches).
State TileState(const State& state, int mx, int my);

}  // namespace granprobe
