// Export of a state for other tools (docs/file-formats.md): a per-disk CSV table, a VTK
// legacy PolyData file for ParaView (disks as points, contacts as lines) and a LAMMPS data file
// (atom_style sphere, 2D). Every writer is atomic (temporary file + rename).
#pragma once
#include <string>

#include "src/model/state.h"

namespace granprobe {

enum class ExportFormat { kCsv, kVtk, kLammps };

// "csv" | "vtk" | "lammps" → format; anything else throws InputError naming the choices.
ExportFormat ParseExportFormat(const std::string& name);

// CSV with header x,y,r,theta,vx,vy,omega: real positions wrapped into the cell (d), radius,
// rotation (rad), fluctuating velocity v and spin ω, one disk per line in index order.
void ExportCsv(const State& state, const std::string& path);

// VTK legacy ASCII PolyData. Points: the N disks (wrapped real positions, z = 0) followed by
// one image point per contact that crosses the periodic boundary. Point data: radius,
// velocity (v, 0), omega, disk_id (index of the disk, image points carry their disk's index),
// is_image. Cells: N vertices (the disks), then M lines i → image of j along the branch
// vector. Cell data: normal_force, tangential_force, sliding, cell_kind (0 disk, 1 contact;
// disk cells carry zero forces). Field data: cell_h (h11 h12 h21 h22).
void ExportVtk(const State& state, const std::string& path);

// LAMMPS data file, atom_style sphere, 2D (z = 0, zlo/zhi = ∓0.5): triclinic box from h
// rotated so that its first vector lies along x (LAMMPS frame), tilt reduced to |xy| ≤ lx/2;
// Atoms "id type diameter density x y z" with density = 3ρ/(4R) so that LAMMPS's spherical
// volume gives the disk mass ρπR²; Velocities "id vx vy vz wx wy wz" with the total velocity
// v + L·r.
void ExportLammpsData(const State& state, const std::string& path);

void ExportState(const State& state, ExportFormat format, const std::string& path);

}  // namespace granprobe
