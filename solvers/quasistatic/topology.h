// Internal to the quasistatic engine: the bookkeeping of a sub-step's system that every
// sub-step method shares — the contacts formed during the sub-step, the rattler set and its
// changes (a disk taken out keeps its position), unknowns carried over a rebuild, residual
// norms, overlaps found by a neighbour search, and the separation of rattlers at the end.
#pragma once
#include <memory>
#include <tuple>
#include <vector>

#include "solvers/quasistatic/quasistatic_solver.h"
#include "solvers/quasistatic/residual.h"
#include "solvers/quasistatic/sparse_solver.h"
#include "src/model/neighbors.h"

namespace granprobe::quasistatic {

using Key = std::tuple<int, int, int, int>;  // (i, j, k0, k1) with i ≤ j

inline Key MakeKey(int i, int j, const Int2& k) {
  if (i > j || (i == j && (k[0] < 0 || (k[0] == 0 && k[1] < 0)))) return {j, i, -k[0], -k[1]};
  return {i, j, k[0], k[1]};
}

// The pairs the contact checks test (AddFormedContacts), kept along a path: those within the
// checks' cutoff plus a margin at the positions of the last neighbour search, with their
// image shifts. They stay valid while no other pair can have come within the cutoff:
// while g·c + 2m·(1 + g) < margin, with m the largest displacement of a disk since that search,
// g the Frobenius norm of h_s·h⁻¹ − I (h_s the cell then) and c the largest cutoff; a disk
// whose wrapped position has jumped by a period is followed. The pairs it returns are those
// of FindPairs, with the same image shifts, in the same order (one image per pair: the cell
// is more than twice the cutoff and margin across, or the search is done afresh).
class PairCandidates {
 public:
  // The pairs within R_i + R_j + skin at the wrapped reduced positions `wrapped` in `cell`.
  const std::vector<PairCandidate>& Within(const Cell& cell, const std::vector<Vec2>& wrapped,
                                           const std::vector<double>& radius, double skin);
  int searches() const { return searches_; }

 private:
  bool StillValid(const Cell& cell, const std::vector<Vec2>& wrapped, const std::vector<double>& radius, double skin);
  std::vector<PairCandidate> candidates_, pairs_;
  std::vector<Vec2> wrapped_;  // at the last search
  std::vector<Int2> jump_;     // periods each disk's wrapped position has jumped by since
  std::vector<double> radius_;
  Mat2 h_ = Mat2::Zero();
  double skin_ = -1, margin_ = 0;
  int searches_ = 0;
};

// The system of a sub-step: the shared residual over the current rattler set, plus the
// contacts formed during the sub-step (kept across rebuilds when the rattler set changes).
class Builder {
 public:
  // `candidates`, if given, keeps the contact checks' neighbour pairs between sub-steps.
  Builder(const State& reference, const StepLoad& load, std::vector<bool> rattler,
          PairCandidates* candidates = nullptr)
      : reference_(reference), load_(load), rattler_(std::move(rattler)), candidates_(candidates) {}

  std::unique_ptr<ResidualSystem> Build() const {
    auto sys = std::make_unique<ResidualSystem>(reference_, load_, rattler_);
    for (const ResidualContact& c : formed_)
      if (!rattler_[c.i] && !rattler_[c.j]) sys->mutable_contacts().push_back(c);
    return sys;
  }
  std::vector<bool>& rattler() { return rattler_; }
  std::vector<ResidualContact>& formed() { return formed_; }
  PairCandidates* candidates() { return candidates_; }
  // A disk taken out at an iterate keeps the position it had there (reduced coordinates,
  // moving affinely from then on), not its affine position from the reference: back at the
  // latter it would overlap the neighbours that moved meanwhile and look wedged.
  // Its contacts formed during the sub-step are dropped (their geometry refers to the old
  // position; if the disk rejoins, its overlaps are found again, with δ = 0).
  void KeepPosition(int i, const Vec2& reduced) {
    reference_.s[i] = reduced;
    formed_.erase(std::remove_if(formed_.begin(), formed_.end(),
                                 [i](const ResidualContact& c) { return c.i == i || c.j == i; }),
                  formed_.end());
  }

 private:
  State reference_;
  StepLoad load_;
  std::vector<bool> rattler_;
  std::vector<ResidualContact> formed_;
  PairCandidates* candidates_ = nullptr;
};

struct Norms {
  double max = 0;    // max residual / P (the equilibrium criterion of DESIGN §2)
  double merit = 0;  // ½|W r|², stress rows weighted by 1/A
  int worst_disk = -1;  // the disk with the largest force or moment residual
};

struct SubstepResult {
  StepSummary::Status status = StepSummary::Status::kFailure;
  std::string message;
  State state;                      // the equilibrium (converged only)
  std::vector<bool> rattler;        // the system's rattler set at the end
  int iterations = 0;
  int linear_solves = 0;
  std::vector<double> history;      // max residual / P after each evaluation
  int status_changes = 0;           // reference contacts that changed stick/slide/open, + created
  int removed = 0, rejoined = 0;
  int stall_relaxations = 0;        // stalled iterations relaxed (QuasistaticOptions::stall_relax_sweeps)
  int early_rebuilds = 0;           // rebuilds for contacts found before the tolerance (early_contact_check)
  int moved_searches = 0;           // rebuilds by the contact search after a far move (contact_search_move)
  int collective_shifts = 0;        // collective shifts raised (QuasistaticOptions::collective_shift_step)
  double max_strain = 0;            // max |ε⃗| over the iterates (load-limit diagnosis)
  std::vector<ContactSlip> slips;   // contacts sliding at the end, slip in this sub-step
  double residual = 0;              // final max residual / P
  // The solution increment of this sub-step per disk (rattlers zero) and the strain ε⃗: the
  // predictor of the next sub-step (SubstepGuess).
  std::vector<Vec2> du;
  std::vector<double> dtheta;
  Vec3 dstrain = Vec3::Zero();
};

// The friction thresholds at an evaluation: s_c = μF_N (0 for an open contact).
std::vector<double> FrictionThresholds(const Evaluation& ev, double mu);

// A predicted start for Newton: `scale` times the increment of a previous sub-step (same
// load direction). Used only if its max residual is below that of the affine start (x = 0).
struct SubstepGuess {
  const SubstepResult* previous = nullptr;
  double scale = 1.0;
};

// The start of a sub-step predicted from `guess` (its increment scaled, translated so that
// the pinned disk sits at u = 0); empty if the guess does not fit the system.
Eigen::VectorXd PredictedStart(const ResidualSystem& sys, const SubstepGuess& guess);

// Fills a converged sub-step's result at x: the status changes of the reference contacts,
// the slips of the contacts sliding at x, the increment (the predictor of the next
// sub-step), the state (rattlers separated, control set to `load`), the rattler set.
// `separated` (optional): ApplySolution(x, options) with SeparateRattlers(·, rattler) already
// done, moved into the result instead of computed again.
void FinishConvergedSubstep(const ResidualSystem& sys, const Eigen::VectorXd& x, const Evaluation& ev,
                            const ResidualOptions& options, const std::vector<bool>& rattler, SubstepResult* res,
                            State* separated = nullptr);

// The force rows (zero for the pinned disk, which has none) and the moment row of a disk.
struct DiskRows {
  Vec2 force = Vec2::Zero();
  double moment = 0;
};
DiskRows RowsOf(const ResidualSystem& sys, const Eigen::VectorXd& r, int i);
// max(|force|, |moment|) of disk i's rows: a disk's share of the max residual (Measure).
double DiskResidual(const ResidualSystem& sys, const Eigen::VectorXd& r, int i);
// The max residual / P (force and moment of every non-rattler disk, the pinned disk's force
// implied by the others, stress errors) and the merit ½|W r|².
Norms Measure(const ResidualSystem& sys, const Evaluation& ev, double pressure);

// x of `from` transferred to the layout of `to` (same reference; new disks start affine).
Eigen::VectorXd MapUnknowns(const ResidualSystem& from, const Eigen::VectorXd& x, const ResidualSystem& to);

// Current unwrapped reduced positions of every disk (rattlers affine) and the cell at x.
std::vector<Vec2> CurrentReduced(const ResidualSystem& sys, const Eigen::VectorXd& x, Cell* cell);

// Adds the overlapping pairs of non-rattlers that are not contacts of the system yet to the
// builder, with δ = 0 at x. Returns the number added; `rejoin` receives the rattlers wedged
// between non-rattlers (overlapping them with no position of their own that overlaps none),
// or, with deep_overlap ≥ 0, the rattlers that a non-rattler overlaps by more than it (d).
int AddFormedContacts(const ResidualSystem& sys, const Eigen::VectorXd& x, Builder& builder,
                      std::vector<int>* rejoin, int min_contacts, double deep_overlap = -1);

// Adds the pairs of non-rattlers closer than `skin` (gap, d) in the reference that are not
// contacts of the system yet, as open contacts with δ = 0 from the reference geometry: a
// contact that closes during the sub-step then carries its force at once, without a rebuild
// of the system. Its tangential displacement counts from the start of the sub-step, not from
// the closing (the difference is bounded by its Coulomb limit, and vanishes as the sub-step
// is refined). Returns the number added.
int AddNearPairs(const ResidualSystem& sys, double skin, Builder& builder);

// Checks an iterate: a non-finite residual is a kFailure, a cell strain |ε⃗| beyond
// max_strain a kLoadLimit (status and message set in *res, false returned); records the
// largest strain seen in res->max_strain.
bool IterateIsSound(const ResidualSystem& sys, const Eigen::VectorXd& x, double max_residual, double max_strain,
                    SubstepResult* res);

// Rattlers that SeparateRattlers could not free: in `separated` (a state after
// SeparateRattlers) they still carry a contact with a normal force above `fmin` (a pair of
// rattlers in a cavity that became too small for both, a rattler pressed into a corner).
// They must join the system; left out, their force would load the packing from outside it.
std::vector<int> StuckRattlers(const State& separated, const std::vector<bool>& rattler, double fmin);

// Disks owning the given dofs (ascending).
std::vector<int> DisksOfColumns(const ResidualSystem& sys, const std::vector<int>& columns);

// ½(J + Jᵀ), compressed.
SparseMatrix Symmetric(const SparseMatrix& j);

// Inertia diagnosis of sym(J) at the reference under `load` (Coulomb tangent): its negative
// pivots (a step that fails with some is reported unstable).
int NegativePivots(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                   const QuasistaticOptions& options);

// Rattler-contact cleanup: pushes rattler disks out of overlap with non-rattlers so that
// they carry nothing, then refreshes the contact forces of those contacts.
void SeparateRattlers(State& state, const std::vector<bool>& rattler);

}  // namespace granprobe::quasistatic
