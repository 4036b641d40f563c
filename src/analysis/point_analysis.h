// The incremental-response analysis of one investigation point (DESIGN.md §7,
// docs/analysis.md): every estimator of src/analysis applied to the probe records of one
// state. The CLI (`granprobe analyze`) only reads inputs, calls AnalyzePoint per state and
// writes the report; research codes can call it on their own records.
#pragma once
#include <string>
#include <vector>

#include "src/analysis/fabric.h"
#include "src/analysis/flow_rule.h"
#include "src/analysis/plastic_modulus.h"
#include "src/analysis/probe_records.h"
#include "src/analysis/superposition.h"
#include "src/analysis/yield_fit.h"
#include "src/model/observables.h"

namespace granprobe {

struct PointAnalysisOptions {
  int min_directions = 4;  // distinct in-plane directions needed at every amplitude (≥ 3)
  double flow_min_fraction = 0.05;  // flow rule: increments below this × the largest are left out
  int fabric_bins = 18;             // bins over [0°, 180°)
  double elastic_check_tolerance = 1e-6;  // warn when the table's δε⃗ᴱ differs more (relative)
  void Validate() const;
};

// What the analysis needs to know about the state of the point.
struct PointInput {
  std::string state_id;
  std::string solver;            // the records' solver (a point is a state and a solver)
  Vec3 stress0 = Vec3::Zero();   // σ⃗₀ (P)
  double kappa = 0;              // K_N / P
  Mat3 C = Mat3::Zero();         // elastic moduli, units of P (δσ⃗ = C·δε⃗ᴱ)
  const State* state = nullptr;  // for the contact fabric and sliding fractions (optional)
};

struct AmplitudeResult {
  double k = 0;
  double dsig = 0;       // |δσ⃗| (P)
  YieldFit yield;        // this amplitude alone (amplitude[0] = δε_MAX)
  OriginFit cp;          // C_P from this amplitude alone
  int n_directions = 0;  // in-plane directions converged at this amplitude
};

struct ShearBranch {
  bool present = false;
  OriginFit fit;                         // δε3ᴾ = δσ3 / C_S (modulus in K_N; sign folded in)
  std::vector<double> dsig3;             // |δσ3| (P), increasing
  std::vector<double> deps_p3;           // sign·δε3ᴾ
  std::vector<Eigen::Vector2d> inplane;  // (δε1ᴾ, δε2ᴾ)
  double inplane_ratio = 0;  // |in-plane δε⃗ᴾ| / |δε3ᴾ| at the largest amplitude
};

struct RecordResult {  // per record of the point, recomputed
  Vec3 deps_e = Vec3::Zero();
  Vec3 deps_p = Vec3::Zero();
  double dsig_hat = 0;          // N_C·δσ⃗ (P)
  double sliding_fraction = 0;  // n_sliding / force-carrying contacts (NaN without a state)
};

struct PathFabric {  // sliding fabric of one path at its largest converged amplitude
  int path = -1;
  int record = -1;
  AngularDistribution sliding;  // orientation of the contacts that slid (average: 2·n/N)
  AngularDistribution slip;     // weighted by |slip|/(|δε⃗ᴾ|·d)
};

struct SuperpositionResult {
  bool present = false;
  std::string skipped;  // why not, when !present
  std::vector<int> records;
  std::vector<SuperpositionTerms> terms;
  SuperpositionStats stats;
};

struct PointAnalysis {
  std::string state;
  std::string solver;
  Vec3 stress0 = Vec3::Zero();
  double stress_ratio = 0;  // σ22/σ11
  double kappa = 0;
  Mat3 C = Mat3::Zero();  // K_N
  double alpha_ld = 0;    // degrees
  FlowRuleEstimate flow;
  YieldFit yield;  // all amplitudes, one A per amplitude
  std::vector<AmplitudeResult> amplitudes;
  double deps_max = 0;     // δε_MAX at the largest amplitude (raw strain)
  OriginFit cp;            // all in-plane records
  double cp_exponent = 0;  // δε_MAX ∝ |δσ⃗|^exponent over the amplitudes (1: linear)
  // When some in-plane directions failed (e.g. unstable near failure), the overall fits lack
  // their largest records; C_P is then also fitted over the amplitudes up to the last one at
  // which every in-plane direction converged (k_complete; 0 if none).
  int n_inplane_directions = 0;  // in-plane paths of the point (converged or not)
  double k_complete = 0;
  OriginFit cp_complete;
  ShearBranch shear_positive, shear_negative;
  CouplingEstimate coupling_outofplane, coupling_shear;
  SuperpositionResult superposition;
  ContactFabric contact_fabric;  // empty without a state
  std::vector<PathFabric> fabrics;
  std::vector<int> records;           // indices into ProbeData::records (this point)
  std::vector<RecordResult> results;  // parallel to records
  double elastic_check = 0;  // max |δε⃗ᴱ(table) − C⁻¹δσ⃗| / max |C⁻¹δσ⃗| (0 without table columns)
  int n_failed = 0;  // records not converged (left out)
  std::vector<std::string> warnings;
};

// Analyses the records `records` (indices into data.records, all of input.state_id).
// InputError for records that cannot support the estimates (no in-plane probe, fewer than
// min_directions directions at an amplitude, no loading record, …), naming the state.
PointAnalysis AnalyzePoint(const ProbeData& data, const std::vector<int>& records,
                           const PointInput& input, const PointAnalysisOptions& options = {});

}  // namespace granprobe
