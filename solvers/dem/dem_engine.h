// The explicit DEM integrator (DESIGN.md §6): velocity Verlet on disks in a periodic,
// deformable cell with per-component mixed control of the cell, Lees–Edwards images through h,
// velocities split into the affine field L·r and the fluctuation v (the State stores v).
//
// Internally a flat structure of arrays (reduced positions kept unwrapped between Verlet-list
// rebuilds) and one pair list that carries the tangential history δ of every pair; the step
// allocates nothing and calls no virtual function. Contact forces come from the shared contact
// law (src/model/contact_law.h); the tangential increment is the relative velocity at the
// contact (affine part L·r_ij of the image included) times dt.
//
// Splitting per step: [drag ½, kick ½] drift [rebuild?] forces [kick ½, drag ½]; the cell rate
// L follows the same pattern (cell_dynamics.h). Forces of the last evaluation are kept (and
// stored in State::extra) so a run continued from an exported state at a rebuild step is
// bit-identical (ExportState after ForceRebuild).
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "solvers/dem/cell_dynamics.h"
#include "solvers/dem/dem_options.h"
#include "src/model/observables.h"
#include "src/model/state.h"

namespace granprobe {

// Light-weight observables of the current step (no allocation).
struct DemObservation {
  std::int64_t step = 0;
  double time = 0;
  Vec3 stress = Vec3::Zero();  // elastic Love stress (3-vector, P units)
  Vec3 strain = Vec3::Zero();  // relative to the reference cell (3-vector)
  int n_contacts = 0;          // pairs with h_c > 0
  int n_sliding = 0;           // of which at the Coulomb limit
  double kinetic_energy = 0;   // of the fluctuations (translation + rotation)
};

class DemEngine {
 public:
  // Copies the state (its control, parameters, cell rate). If state.extra holds the data of a
  // previous DemEngine (ExportState), the stored forces are reused, otherwise they are computed.
  DemEngine(const State& state, const DemOptions& options);

  void Step();                      // one time step
  void Run(std::int64_t steps);     // `steps` time steps

  // Wraps positions and rebuilds the pair list now (deterministic: used at checkpoint steps).
  void ForceRebuild();
  // The current state (positions wrapped, contacts with fn, ft from the stored δ), with the
  // integrator data in extra["dem.*"].
  State ExportState() const;

  // Static equilibrium residuals (elastic contact forces of the current configuration only,
  // rattlers excluded; DESIGN.md §2), computed on the pair list without allocation.
  Residuals StaticResiduals();

  DemObservation Observe() const;
  void SetControl(const Control& control);
  const Control& control() const { return control_; }
  double dt() const { return dt_; }
  std::int64_t step() const { return step_; }
  double time() const { return time_; }
  int rebuilds() const { return rebuilds_; }
  int num_pairs() const { return static_cast<int>(pairs_.size()); }
  // Total energy of the fluctuations (kinetic + elastic springs), for NVE tests.
  double KineticEnergy() const;
  double ElasticEnergy() const;
  Vec2 Momentum() const;  // Σ m v

 private:
  struct Pair {
    int i, j;
    double kx, ky;   // image shift
    double delta;    // tangential elastic displacement (0 when open)
    double gamma;    // normal damping coefficient γ_n
  };
  void BuildPairs(const std::vector<Contact>* contacts);
  void Rebuild();
  void ComputeForces();
  void Kick(double half_dt);

  DemOptions options_;
  Parameters params_;
  Cell reference_cell_;
  Provenance provenance_;
  std::map<std::string, std::vector<double>> other_extra_;  // protocol data, passed through
  Control control_;
  CellDynamics cell_dyn_;
  Mat2 h_, h_ref_inv_, rate_;
  Mat2 h_build_inv_;
  double dt_ = 0, time_ = 0, drag_rate_ = 0, max_radius_ = 0;
  std::int64_t step_ = 0;
  int n_ = 0, rebuilds_ = 0;
  double max_disp2_ = 0;  // max |h·(s − s_build)|² since the last rebuild
  // Per-disk arrays (structure of arrays).
  std::vector<double> sx_, sy_, vx_, vy_, w_, theta_, rad_, inv_m_, inv_i_, m_, fx_, fy_, tq_;
  std::vector<double> sx0_, sy0_;  // positions at the last rebuild
  // Compensated drift: the drift adds each step's increment to sx_ by an error-free sum and
  // keeps the remainder in lx_ (|lx_| ≤ ½ ulp(sx_)), so that increments below the spacing of
  // doubles near 1 add up and sx_ moves by whole ulps at the right average rate. (Near
  // equilibrium they are ~10⁻¹⁵ d per step; rounded away, they held the relaxation at a
  // residual of ~10⁻⁹ balanced by the contact damping.) Forces use sx_, the positions the
  // state exports.
  std::vector<double> lx_, ly_;
  std::vector<Pair> pairs_;
  Mat2 sigma_ = Mat2::Zero();  // elastic Love stress (non-symmetrised) of the last evaluation
  int n_contacts_ = 0, n_sliding_ = 0;
  // Scratch for StaticResiduals.
  std::vector<double> ex_, ey_, et_;
  std::vector<int> count_;
  std::vector<char> rattler_;
};

}  // namespace granprobe
