// The quasistatic engine (DESIGN.md §4–§5, docs/quasistatic.md): from an equilibrated state,
// apply a load step (per component a stress target or a strain increment) and find the new
// equilibrium directly, sub-step by sub-step: the frozen-threshold incremental potential and
// Newton on the exact residual (residual.h), with the Coulomb law integrated by an implicit
// return mapping over each sub-step (variational_substep.h).
//
//   SolveStep        one step, adaptively sub-stepped (the friction history is path dependent:
//                    sub-steps follow the load linearly from the input state to the target),
//   FollowStressPath the proportional path σ₀ + t·δσ⃗ with a record at each requested amplitude,
//   SolveStepIpopt   the same step as a constrained optimisation solved by Ipopt (cross-check).
//
// QuasistaticSolver keeps the factorization of the input state's sticking tangent and reuses
// it across iterations, steps and directions (probe batches on one state: build one solver and
// call FollowStressPath per direction).
//
// Units as DESIGN §1 (P, d, K_N); 3-vectors (x11, x22, √2·x12); strains compressive positive,
// relative to the cell of the input state unless stated otherwise.
#pragma once
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "solvers/quasistatic/residual.h"
#include "src/model/observables.h"
#include "src/model/state.h"

namespace granprobe {

// The control of one step: per component (11, 22, 12) a stress target σ⃗ (P) or an imposed
// strain increment ε⃗ relative to the input state's cell. Same struct as the residual's.
using StepControl = StepLoad;
// All three components stress-controlled at `target` (P).
StepControl StressStep(const Vec3& target);
// Mixed: components with stress_controlled[a] get target[a], the others strain increment[a].
StepControl MixedStep(const std::array<bool, 3>& stress_controlled, const Vec3& target, const Vec3& increment);

// What to do with an input state that is not in equilibrium to `tol`.
enum class InputPolicy {
  kPolish,  // polish it at its own stress targets (a warning in the summary) if its residual
            // is below `max_input_residual`, otherwise InputError
  kRefuse,  // InputError unless its residual is below `tol`
};

// The sub-step formulation named by the CLI's --qs-method and the library's qs_method:
// "variational", the only one since the semismooth sub-step was removed (issue 12,
// docs/quasistatic.md). InputError naming the text otherwise.
void CheckSubstepMethod(const std::string& name);

struct QuasistaticOptions {
  double tol = 1e-9;             // equilibrium: max|F| (P·d), max|Γ| (P·d²), max|σ−σ_t| (P); > 0
  int max_iterations = 40;       // Newton iterations per sub-step (> 0)
  int initial_substeps = 1;      // sub-steps a step starts with (≥ 1)
  int max_halvings = 14;         // a sub-step is halved at most this many times (≥ 0)
  int max_substeps = 100000;     // total sub-steps of one step before kNoConvergence (> 0)
  // A step whose sub-step fails at the smallest length (2^−max_halvings) is tried once more
  // from its start, with sub-steps of 1/restart_substeps of it: near the peak the sub-step
  // sequence decides where Newton lands (docs/quasistatic.md), and another sequence gets
  // through where the first was stopped; it may halve max_halvings times below its new
  // length. Only then is the step reported failed. 0: off.
  int restart_substeps = 64;     // ≥ 0
  // Halve a sub-step when more than this fraction of the contacts change status (stick/slide,
  // open/closed) in it; grow (×2) after `grow_after` easy sub-steps. In [0, 1].
  double max_status_change_fraction = 0.3;
  // Status-change halvings stop at 2^−max_status_halvings of the step (a lattice where a whole
  // family of contacts slides at once cannot be resolved by halving). In [0, max_halvings].
  int max_status_halvings = 4;
  int grow_after = 2;            // (≥ 1)
  int easy_iterations = 6;       // a converged sub-step with at most this many iterations is easy
  // Predictor: each sub-step's Newton starts from the previous sub-step's increment (of the
  // same step, or of the previous amplitude of a path), scaled to the load increment, when
  // the load moves in the same direction and the prediction has a lower max residual than x = 0.
  bool predictor = true;
  // GMRES iterations of one Newton system, preconditioned by the kept factor (in [1, 500]).
  int max_krylov_iterations = 30;
  // GMRES is preconditioned with a single-precision copy of the factor
  // (CholeskySolver::PreconditionVector) when nnz(L) exceeds this, with the factor itself
  // below (≥ 0; 0: always). The copy halves the bytes each preconditioner solve moves: 1.9×
  // faster on a 22 400-disk Hessian (nnz(L) 4.6 M), where L no longer fits in the cache, and
  // no measurable gain on a 5 600-disk one (0.93 M), whose tables stay bit-identical below the
  // default (docs/performance.md, fifteenth session).
  double single_precision_factor_nonzeros = 2e6;
  bool geometric = true;         // geometric (prestress) terms in the tangent (exact Newton)
  // Rattlers (out of the system) rejoin it when they are wedged or stuck between
  // non-rattlers at a converged iterate (docs/quasistatic.md, "Rattlers"); false: never. No
  // disk is taken out during a step.
  bool remove_rattlers = true;
  // Load limit: a step whose strain |ε⃗| from the input grows beyond this (absolute, e.g. a
  // sliding mechanism that carries no more load) is reported kLoadLimit. (> 0)
  double max_strain = 0.05;
  // Variational sub-step. Curvature floor of every disk's diagonal block of the Hessian
  // (units of K_N, K_N·R² for the rotation; > 0): the shift of zero- or negative-curvature
  // directions (rattlers, disks whose contacts all slide).
  double shift_floor = 1e-2;
  // Disks whose Hessian block has a smallest eigenvalue below this (units as shift_floor;
  // ≥ 0, 0: never) are relaxed locally after each global step (near-mechanisms).
  double relax_floor = 1e-2;
  // Contacts whose trial force exceeds the Coulomb limit by at most this fraction take the
  // sticking element of the tangent (≥ 0).
  double kink_margin = 1e-6;
  // Newton on the exact (non-associated) residual by GMRES preconditioned by the factor of
  // the frozen-threshold Hessian; false: the frozen-threshold direction only (fixed point).
  bool variational_newton = true;
  // Pairs closer than this gap (d; ≥ 0) at the start of a sub-step join it as open contacts
  // (they close without a rebuild, their tangential spring counting from the sub-step's
  // start); 0 (the default): every contact that closes is found at a converged iterate and
  // its spring starts there.
  double contact_skin = 0;
  // The line search keeps every disk's move per iteration below this (d; > 0), and the step
  // below max_step times the direction (≥ 1).
  double max_displacement = 0.05;
  double max_step = 16;
  // The Newton direction is used only if no disk moves more than this times its largest move
  // along the frozen-threshold direction (≥ 1).
  double newton_length_ratio = 1e4;
  // The factor of the frozen-threshold Hessian is kept (GMRES preconditioned by it) while at
  // most max(refactor_changes_min, refactor_changes_fraction × contacts) contact elements
  // changed since it was computed and GMRES converges with it in at most
  // refactor_krylov_iterations (then the next iteration refactors: a stale preconditioner
  // costs more GMRES iterations than a factorization, and its unconverged directions cost
  // Newton iterations).
  int refactor_changes_min = 50;
  double refactor_changes_fraction = 0.05;
  int refactor_krylov_iterations = 20;  // in [1, max_krylov_iterations]
  // The second Newton iteration of a sub-step refactors when the factor it holds is of
  // another system (the previous sub-step's, kept for the first iteration) and needed more
  // than one GMRES iteration for the first Newton system; false: that factor is kept under
  // the rules above (docs/performance.md, ninth session).
  bool refactor_second_iteration = true;
  // A line search that takes less than this of its direction, and moves the disks by less
  // than this times the frozen-threshold direction, shifts every disk by shift_floor
  // (tenfold each time it repeats, up to 10⁶·shift_floor; a tenth back after each step of at
  // least 0.1) and refactors: a trust region against a collective soft mode of H + Λ; 0: off.
  double collective_shift_step = 1e-4;
  // A slow iteration (its max residual above stall_relax_ratio of its value 4 iterations
  // back, counted from the last rebuild of the contact set) first relaxes the disks that
  // carry the residual (those above a tenth of its max, at most 16) by Gauss–Seidel sweeps
  // on their own motion, neighbours and cell held, the thresholds updated between sweeps:
  // at most stall_relax_sweeps sweeps (≥ 0; 0: off), kept if it halves the max residual and
  // moves or turns no disk more than max_displacement. At most once in 4 iterations.
  int stall_relax_sweeps = 30;
  double stall_relax_ratio = 0.5;  // in (0, 1]
  // Once per system (after each rebuild), at the first iterate whose max residual is below
  // this multiple of tol, the contacts that formed (overlapping pairs not in the system)
  // join it, with δ = 0 there, and Newton goes on: the 2–3 iterations that converge again
  // with them overlap the last ones instead of following the converged iterate. Rattlers
  // rejoin at converged iterates only. 0: off; otherwise ≥ 1.
  double early_contact_check = 100;
  // The system's contacts are those of the sub-step's start and those found since: a disk
  // that moves far within a sub-step (a local rearrangement) would pass through disks it
  // does not see, rattlers included (they are not in the system). When some disk has moved
  // by more than contact_search_move (d) since the last contact search, the contacts are
  // searched again at that iterate: pairs that overlap join the system, and so do the
  // rattlers that a disk overlaps (they are then pushed, not passed through). 0: off; ≥ 0.
  double contact_search_move = 0.02;
  // The forcing term (GMRES's relative tolerance) of the first Newton system after a rebuild
  // of the contact set (contacts formed, rattlers rejoined): its residual is the new
  // contacts' forces and the step their elastic response, which a tight solve gets in one
  // step instead of two or three loose ones. 0: the Eisenstat–Walker term, as elsewhere;
  // otherwise in (0, 0.1].
  double rebuild_forcing = 1e-3;
  // Variational: solve a sub-step's frozen-threshold problem only — thresholds s_c = μF_N of
  // the start, kept, no contact joining (the convex problem of docs/quasistatic.md; the
  // cross-check against Ipopt in tests/variational_test.cpp). Not a Coulomb equilibrium.
  bool frozen_thresholds = false;
  InputPolicy input_policy = InputPolicy::kPolish;
  double max_input_residual = 1e-2;  // kPolish accepts inputs up to this residual (≥ tol)
  bool keep_states = true;       // FollowStressPath: keep the state of each record
  int verbosity = 0;             // 0 silent, 1 per sub-step, 2 per iteration, 3 line search,
                                 // 4 the largest residual and its disk's contacts (stderr)
  void Validate() const;         // InputError naming the field
};

// Per-contact plastic (sliding) tangential displacement accumulated over a step:
// slip = Σ over sub-steps of (δ_trial − δ) (length, signed along t), for contacts that slid.
struct ContactSlip {
  int i = 0, j = 0;
  Int2 k = Int2::Zero();
  Vec2 normal = Vec2::Zero();  // unit normal i→j at the end of the step
  double slip = 0;
};

struct StepSummary {
  enum class Status {
    kConverged,
    kNoConvergence,  // Newton did not reach tol within the iteration / sub-step budgets
    kUnstable,       // singular or indefinite tangent: no nearby equilibrium (regime II)
    kLoadLimit,      // the load exceeds what the packing can carry (strain runs away)
    kFailure,        // linear solver error, non-finite numbers, …
  };
  Status status = Status::kFailure;
  std::string message;
  std::vector<std::string> warnings;     // e.g. the input was polished first
  int iterations = 0;                    // Newton iterations, all sub-steps
  int linear_solves = 0;
  int factorizations = 0;                // numeric (Cholesky) factorizations
  int krylov_iterations = 0;             // GMRES iterations
  int symbolic_analyses = 0;
  std::vector<double> residual_history;  // max residual (P·d) after each iteration, all sub-steps
  int n_substeps = 0;                    // accepted sub-steps
  int n_rejected_substeps = 0;           // halved sub-steps
  int n_sliding = 0;                     // sliding contacts at the end
  int n_slid = 0;                        // contacts that slid at some sub-step
  int n_opened = 0;                      // contacts of the input that opened
  int n_created = 0;                     // contacts formed during the step (and still closed)
  int n_rattlers_removed = 0;            // disks taken out during the step
  int n_rattlers_rejoined = 0;
  int n_stall_relaxations = 0;           // stalled iterations relaxed (stall_relax_sweeps), all sub-steps
  int n_early_rebuilds = 0;              // rebuilds for contacts found before tol (early_contact_check)
  int n_moved_searches = 0;              // rebuilds by the contact search after a far move (contact_search_move)
  Residuals residuals;                   // final equilibrium residuals (DESIGN §2)
  double seconds = 0;
  bool ok() const { return status == Status::kConverged; }
  std::string BriefReport() const;
  std::string FullReport() const;
};
const char* ToString(StepSummary::Status status);

struct StepResult {
  State state;                     // the new equilibrium (valid only if summary.ok())
  StepSummary summary;
  Vec3 strain = Vec3::Zero();      // δε⃗ of the step, relative to the input cell
  Vec3 stress = Vec3::Zero();      // σ⃗ at the end (P)
  std::vector<ContactSlip> slips;  // contacts that slid during the step
};

// One record of a path: the equilibrium at σ₀ + amplitude·base·d̂.
struct PathRecord {
  double amplitude = 0;            // k (multiple of the base)
  Vec3 dsig = Vec3::Zero();        // δσ⃗ applied (P)
  Vec3 deps = Vec3::Zero();        // δε⃗ measured from the input state
  StepSummary summary;             // of the path segment that reached this record
  std::vector<ContactSlip> slips;  // cumulated from σ₀
  State state;                     // if options.keep_states
};

struct PathResult {
  std::vector<PathRecord> records;  // one per requested amplitude reached (in order)
  StepSummary summary;              // overall; status of the first failure, if any
  bool ok() const { return summary.ok(); }
};

class QuasistaticSolver {
 public:
  // Takes the input state (polished or refused according to options.input_policy; throws
  // InputError on bad input or options).
  QuasistaticSolver(const State& state, const QuasistaticOptions& options);
  ~QuasistaticSolver();
  QuasistaticSolver(const QuasistaticSolver&) = delete;
  QuasistaticSolver& operator=(const QuasistaticSolver&) = delete;

  // The (possibly polished) input state and its stress σ⃗₀ (P).
  const State& state() const;
  Vec3 stress() const;
  const std::vector<std::string>& warnings() const;  // from polishing the input

  StepResult SolveStep(const StepControl& control);
  // Proportional path σ₀ + t·base·d̂ (d̂ = dsig_direction/|dsig_direction|, base in P),
  // all components stress-controlled; records at each amplitude (increasing, > 0).
  PathResult FollowStressPath(const Vec3& dsig_direction, double base, const std::vector<double>& amplitudes);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  friend StepResult Polish(const State& state, const QuasistaticOptions& options);
};

// Convenience wrappers over QuasistaticSolver.
StepResult SolveStep(const State& state, const StepControl& control, const QuasistaticOptions& options);
PathResult FollowStressPath(const State& state, const Vec3& dsig_direction, double base,
                            const std::vector<double>& amplitudes, const QuasistaticOptions& options);

// Polishes `state` to options.tol at its own control (stress targets of the stress-controlled
// components, the strain-controlled ones held fixed); a failure is a status, not an exception.
StepResult Polish(const State& state, const QuasistaticOptions& options);

// The same step as a constrained optimisation solved by Ipopt (small systems, a few hundred
// disks; cross-check of SolveStep): slip variables per contact, equilibrium equalities, Coulomb
// cone inequalities, complementarity-gap objective (docs/quasistatic.md, "Ipopt cross-check").
// options.initial_substeps equal sub-steps, no adaptation; converged only if the residual of
// the Coulomb formulation and the complementarity residual are both below tol.
StepResult SolveStepIpopt(const State& state, const StepControl& control, const QuasistaticOptions& options);

}  // namespace granprobe
