#include "src/io/export.h"

#include <array>
#include <cmath>
#include <ostream>
#include <vector>

#include "src/io/atomic_file.h"
#include "src/model/error.h"

namespace granprobe {

namespace {

std::vector<Vec2> WrappedPositions(const State& state) {
  std::vector<Vec2> r(state.NumDisks());
  for (int i = 0; i < state.NumDisks(); ++i) r[i] = state.cell.ToReal(Cell::Wrap(state.s[i]));
  return r;
}

}  // namespace

ExportFormat ParseExportFormat(const std::string& name) {
  if (name == "csv") return ExportFormat::kCsv;
  if (name == "vtk") return ExportFormat::kVtk;
  if (name == "lammps") return ExportFormat::kLammps;
  throw InputError("--format '" + name + "': must be one of csv, vtk, lammps");
}

void ExportCsv(const State& state, const std::string& path) {
  const auto r = WrappedPositions(state);
  WriteTextAtomically(path, [&](std::ostream& out) {
    out << "x,y,r,theta,vx,vy,omega\n";
    for (int i = 0; i < state.NumDisks(); ++i)
      out << r[i][0] << ',' << r[i][1] << ',' << state.radius[i] << ',' << state.theta[i] << ','
          << state.v[i][0] << ',' << state.v[i][1] << ',' << state.omega[i] << '\n';
  });
}

void ExportVtk(const State& state, const std::string& path) {
  const int n = state.NumDisks();
  const int m = static_cast<int>(state.contacts.size());
  std::vector<Vec2> points = WrappedPositions(state);
  std::vector<int> owner(n);
  for (int i = 0; i < n; ++i) owner[i] = i;
  // Line endpoints: the wrapped disk j if the branch vector lands on it, else an image point.
  const double tol = 1e-9 * std::sqrt(state.cell.Area());
  std::vector<std::array<int, 2>> lines(m);
  for (int c = 0; c < m; ++c) {
    const Contact& ct = state.contacts[c];
    const Vec2 end = points[ct.i] + state.Branch(ct);
    int e = ct.j;
    if ((end - points[ct.j]).norm() > tol) {
      e = static_cast<int>(points.size());
      points.push_back(end);
      owner.push_back(ct.j);
    }
    lines[c] = {ct.i, e};
  }
  const int np = static_cast<int>(points.size());
  WriteTextAtomically(path, [&](std::ostream& out) {
    out << "# vtk DataFile Version 3.0\n"
        << "granprobe state: " << n << " disks, " << m << " contacts\n"
        << "ASCII\nDATASET POLYDATA\n";
    const Mat2& h = state.cell.h();
    out << "FIELD FieldData 1\ncell_h 1 4 double\n"
        << h(0, 0) << ' ' << h(0, 1) << ' ' << h(1, 0) << ' ' << h(1, 1) << '\n';
    out << "POINTS " << np << " double\n";
    for (const Vec2& p : points) out << p[0] << ' ' << p[1] << " 0\n";
    out << "VERTICES " << n << ' ' << 2 * n << '\n';
    for (int i = 0; i < n; ++i) out << "1 " << i << '\n';
    if (m > 0) {
      out << "LINES " << m << ' ' << 3 * m << '\n';
      for (const auto& l : lines) out << "2 " << l[0] << ' ' << l[1] << '\n';
    }
    out << "POINT_DATA " << np << '\n';
    out << "SCALARS radius double 1\nLOOKUP_TABLE default\n";
    for (int p = 0; p < np; ++p) out << state.radius[owner[p]] << '\n';
    out << "VECTORS velocity double\n";
    for (int p = 0; p < np; ++p)
      out << state.v[owner[p]][0] << ' ' << state.v[owner[p]][1] << " 0\n";
    out << "SCALARS omega double 1\nLOOKUP_TABLE default\n";
    for (int p = 0; p < np; ++p) out << state.omega[owner[p]] << '\n';
    out << "SCALARS disk_id int 1\nLOOKUP_TABLE default\n";
    for (int p = 0; p < np; ++p) out << owner[p] << '\n';
    out << "SCALARS is_image int 1\nLOOKUP_TABLE default\n";
    for (int p = 0; p < np; ++p) out << (p >= n ? 1 : 0) << '\n';
    out << "CELL_DATA " << n + m << '\n';
    out << "SCALARS normal_force double 1\nLOOKUP_TABLE default\n";
    for (int i = 0; i < n; ++i) out << "0\n";
    for (const Contact& ct : state.contacts) out << ct.fn << '\n';
    out << "SCALARS tangential_force double 1\nLOOKUP_TABLE default\n";
    for (int i = 0; i < n; ++i) out << "0\n";
    for (const Contact& ct : state.contacts) out << ct.ft << '\n';
    out << "SCALARS sliding int 1\nLOOKUP_TABLE default\n";
    for (int i = 0; i < n; ++i) out << "0\n";
    for (const Contact& ct : state.contacts) out << (ct.sliding ? 1 : 0) << '\n';
    out << "SCALARS cell_kind int 1\nLOOKUP_TABLE default\n";
    for (int i = 0; i < n; ++i) out << "0\n";
    for (int c = 0; c < m; ++c) out << "1\n";
  });
}

void ExportLammpsData(const State& state, const std::string& path) {
  const Mat2& h = state.cell.h();
  // Rotation into the LAMMPS frame (first cell vector along +x); identity when already there.
  Mat2 rot = Mat2::Identity();
  if (!(h(1, 0) == 0.0 && h(0, 0) > 0.0)) {
    const double phi = std::atan2(h(1, 0), h(0, 0));
    rot << std::cos(phi), std::sin(phi), -std::sin(phi), std::cos(phi);
  }
  Mat2 box = rot * h;
  box(1, 0) = 0.0;
  // Same lattice, tilt reduced into [−lx/2, lx/2] as LAMMPS requires.
  const double shift = std::round(box(0, 1) / box(0, 0));
  box(0, 1) -= shift * box(0, 0);
  const Cell lammps_cell(box);
  const double lx = box(0, 0), ly = box(1, 1), xy = box(0, 1);
  WriteTextAtomically(path, [&](std::ostream& out) {
    out << "LAMMPS data file from granprobe (atom_style sphere, 2d; " << state.NumDisks()
        << " disks)\n\n"
        << state.NumDisks() << " atoms\n1 atom types\n\n"
        << "0 " << lx << " xlo xhi\n0 " << ly << " ylo yhi\n-0.5 0.5 zlo zhi\n";
    if (xy != 0.0) out << xy << " 0 0 xy xz yz\n";
    out << "\nAtoms # sphere\n\n";
    std::vector<Vec2> vel(state.NumDisks());
    for (int i = 0; i < state.NumDisks(); ++i) {
      const Vec2 r = state.cell.ToReal(state.s[i]);
      const Vec2 rl = lammps_cell.ToReal(Cell::Wrap(lammps_cell.ToReduced(rot * r)));
      // Total velocity with the affine field at the position inside the LAMMPS box.
      vel[i] = rot * (state.v[i] + state.cell_rate * (rot.transpose() * rl));
      const double density = 0.75 * state.params.density / state.radius[i];
      out << i + 1 << " 1 " << 2 * state.radius[i] << ' ' << density << ' ' << rl[0] << ' ' << rl[1]
          << " 0\n";
    }
    out << "\nVelocities\n\n";
    for (int i = 0; i < state.NumDisks(); ++i)
      out << i + 1 << ' ' << vel[i][0] << ' ' << vel[i][1] << " 0 0 0 " << state.omega[i] << '\n';
  });
}

void ExportState(const State& state, ExportFormat format, const std::string& path) {
  switch (format) {
    case ExportFormat::kCsv:
      return ExportCsv(state, path);
    case ExportFormat::kVtk:
      return ExportVtk(state, path);
    case ExportFormat::kLammps:
      return ExportLammpsData(state, path);
  }
}

}  // namespace granprobe
