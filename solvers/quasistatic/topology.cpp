#include "solvers/quasistatic/topology.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <set>

#include "src/model/contact_law.h"
#include "src/model/error.h"
#include "src/model/contacts.h"
#include "src/model/neighbors.h"

namespace granprobe::quasistatic {

namespace {
struct Overlaps {
  std::vector<PairCandidate> pairs;  // overlapping pairs, k relative to the unwrapped positions
  // Rattlers overlapping non-rattlers that cannot be pushed out of them (CanSeparate).
  std::vector<int> wedged;
  std::vector<int> deep;  // rattlers overlapping a non-rattler by more than FindOverlaps' `deep` (sorted)
};

// The pushes that move rattlers out of overlap (SeparateRattlers, CanSeparate): at most
// kPushPasses passes; each pushes by the overlap plus a hair (PushGap), and after 5 full passes
// by a fraction of it, so that a disk in a tight cage settles between its neighbours instead
// of being pushed back and forth.
constexpr int kPushPasses = 200;
double PushRelax(int pass) { return pass < 5 ? 1.0 : 0.6; }
double PushGap(double overlap) { return overlap * (1 + 1e-9) + 1e-15; }
// Neighbours of rattlers are looked for within this skin (pushes are ≪ it).
double RattlerSkin(const std::vector<double>& radius) {
  return 0.5 * *std::min_element(radius.begin(), radius.end());
}

// Whether a rattler (branch vectors `b` from it to its non-rattler neighbours, sums of radii
// `reach`) can be moved alone to overlap none of them: the pushes of SeparateRattlers, on one
// disk with its neighbours held fixed.
bool CanSeparate(const std::vector<Vec2>& b, const std::vector<double>& reach) {
  Vec2 u = Vec2::Zero();
  for (int pass = 0; pass < kPushPasses; ++pass) {
    const double relax = PushRelax(pass);
    Vec2 push = Vec2::Zero();
    double worst = 0;
    for (size_t k = 0; k < b.size(); ++k) {
      const Vec2 r = b[k] - u;
      const double d = r.norm();
      const double overlap = reach[k] - d;
      if (overlap <= 0) continue;
      worst = std::max(worst, overlap / reach[k]);
      const Vec2 n = d > 0 ? Vec2(r / d) : Vec2(1, 0);
      push -= PushGap(overlap) * n;
    }
    if (worst == 0) return true;
    u += relax * push;
  }
  return false;
}

// `candidates`: the pairs kept between searches (PairCandidates), or none (a search).
Overlaps FindOverlaps(const ResidualSystem& sys, const Eigen::VectorXd& x, double deep_overlap,
                      PairCandidates* candidates) {
  Cell cell;
  const std::vector<Vec2> s = CurrentReduced(sys, x, &cell);
  std::vector<Vec2> wrapped(s.size());
  std::vector<Int2> w(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    w[i] = Int2(static_cast<int>(std::floor(s[i][0])), static_cast<int>(std::floor(s[i][1])));
    wrapped[i] = s[i] - w[i].cast<double>();
  }
  Overlaps o;
  const std::vector<double>& radius = sys.reference().radius;
  const std::vector<bool>& rattler = sys.rattler();
  // Neighbours within a skin of the rattlers that touch something: a push out of one
  // overlap must not be into another disk.
  const double skin = RattlerSkin(radius);
  std::map<int, std::vector<std::pair<Vec2, double>>> near;  // rattler → (branch, reach)
  std::set<int> touching, deep;
  std::vector<PairCandidate> searched;
  if (!candidates) searched = FindPairs(cell, wrapped, radius, skin);
  for (PairCandidate p : candidates ? candidates->Within(cell, wrapped, radius, skin) : searched) {
    const Vec2 b = cell.h() * (wrapped[p.j] - wrapped[p.i] + p.k.cast<double>());
    const double reach = radius[p.i] + radius[p.j];
    p.k = p.k - w[p.j] + w[p.i];
    if (b.norm() < reach) o.pairs.push_back(p);
    if (rattler[p.i] == rattler[p.j]) continue;
    const int r = rattler[p.i] ? p.i : p.j;
    near[r].emplace_back(r == p.i ? b : Vec2(-b), reach);
    if (b.norm() < reach) touching.insert(r);
    if (deep_overlap >= 0 && b.norm() < reach - deep_overlap) deep.insert(r);
  }
  o.deep.assign(deep.begin(), deep.end());
  for (int r : touching) {
    std::vector<Vec2> b;
    std::vector<double> reach;
    for (const auto& [bk, rk] : near[r]) b.push_back(bk), reach.push_back(rk);
    if (!CanSeparate(b, reach)) o.wedged.push_back(r);
  }
  return o;
}


}  // namespace

// The margin of PairCandidates, in units of the smallest radius: a sub-step moves disks by
// far less (10⁻³ d at κ = 10⁴), and the pairs within it cost a few per cent more to test.
constexpr double kCandidateMargin = 0.1;

bool PairCandidates::StillValid(const Cell& cell, const std::vector<Vec2>& wrapped, const std::vector<double>& radius,
                                double skin) {
  if (searches_ == 0 || skin != skin_ || wrapped.size() != wrapped_.size() || radius != radius_) return false;
  double m2 = 0;
  for (size_t i = 0; i < wrapped.size(); ++i) {
    const Vec2 ds = wrapped[i] - wrapped_[i];
    const Vec2 jump = ds.array().round().matrix();
    jump_[i] = jump.cast<int>();
    m2 = std::max(m2, (cell.h() * (ds - jump)).squaredNorm());
  }
  const double g = (h_ * cell.h_inverse() - Mat2::Identity()).norm();
  const double c = 2 * *std::max_element(radius.begin(), radius.end()) + skin;
  return g * c + 2 * std::sqrt(m2) * (1 + g) < margin_;
}

const std::vector<PairCandidate>& PairCandidates::Within(const Cell& cell, const std::vector<Vec2>& wrapped,
                                                         const std::vector<double>& radius, double skin) {
  const double margin = kCandidateMargin * *std::min_element(radius.begin(), radius.end());
  const double c = 2 * *std::max_element(radius.begin(), radius.end()) + skin;
  if (!(MinFaceSpacing(cell) > 2 * (c + margin))) {  // too small a cell to keep pairs: a search
    searches_ = 0;
    pairs_ = FindPairs(cell, wrapped, radius, skin);
    return pairs_;
  }
  if (!StillValid(cell, wrapped, radius, skin)) {
    candidates_ = FindPairs(cell, wrapped, radius, skin + margin);
    wrapped_ = wrapped;
    jump_.assign(wrapped.size(), Int2::Zero());
    radius_ = radius;
    h_ = cell.h();
    skin_ = skin;
    margin_ = margin;
    ++searches_;
  }
  pairs_.clear();
  for (const PairCandidate& p : candidates_) {
    const Int2 k = p.k - jump_[p.j] + jump_[p.i];
    const Vec2 b = cell.h() * (wrapped[p.j] - wrapped[p.i] + k.cast<double>());
    const double rc = radius[p.i] + radius[p.j] + skin;
    if (b.squaredNorm() < rc * rc) pairs_.push_back({p.i, p.j, k});
  }
  return pairs_;
}

// x of `from` transferred to the layout of `to` (same reference; new disks start affine).
Eigen::VectorXd MapUnknowns(const ResidualSystem& from, const Eigen::VectorXd& x, const ResidualSystem& to) {
  Eigen::VectorXd y = Eigen::VectorXd::Zero(to.num_dofs());
  const int n = to.reference().NumDisks();
  Vec2 shift = Vec2::Zero();  // the new pinned disk must sit at u = 0: translate everything
  if (to.pinned_disk() != from.pinned_disk()) shift = from.Displacement(x, to.pinned_disk());
  for (int i = 0; i < n; ++i) {
    if (to.rattler()[i]) continue;
    const Vec2 u = from.rattler()[i] ? Vec2::Zero() : Vec2(from.Displacement(x, i) - shift);
    for (int c = 0; c < 2; ++c)
      if (to.DiskDof(i, c) >= 0) y[to.DiskDof(i, c)] = u[c];
    if (to.DiskDof(i, 2) >= 0) y[to.DiskDof(i, 2)] = from.Rotation(x, i);
  }
  for (int a = 0; a < 3; ++a)
    if (to.StrainDof(a) >= 0 && from.StrainDof(a) >= 0) y[to.StrainDof(a)] = x[from.StrainDof(a)];
  return y;
}

DiskRows RowsOf(const ResidualSystem& sys, const Eigen::VectorXd& r, int i) {
  DiskRows d;
  const int dx = sys.DiskDof(i, 0), dy = sys.DiskDof(i, 1), dt = sys.DiskDof(i, 2);
  if (dx >= 0) d.force = Vec2(r[dx], r[dy]);
  if (dt >= 0) d.moment = r[dt];
  return d;
}

double DiskResidual(const ResidualSystem& sys, const Eigen::VectorXd& r, int i) {
  const DiskRows d = RowsOf(sys, r, i);
  return std::max(d.force.norm(), std::abs(d.moment));
}

Norms Measure(const ResidualSystem& sys, const Evaluation& ev, double pressure) {
  Norms nm;
  const Eigen::VectorXd& r = ev.residual;
  const int n = sys.reference().NumDisks();
  Vec2 pinned = Vec2::Zero();
  double m = 0;
  for (int i = 0; i < n; ++i) {
    if (sys.rattler()[i]) continue;
    pinned += RowsOf(sys, r, i).force;
    const double di = DiskResidual(sys, r, i);
    if (di > m) m = di, nm.worst_disk = i;
  }
  m = std::max(m, pinned.norm());
  for (int a = 0; a < 3; ++a)
    if (sys.StrainDof(a) >= 0) m = std::max(m, std::abs(r[sys.StrainDof(a)]) / ev.area);
  const int nd = sys.num_disk_dofs();
  nm.merit = 0.5 * r.head(nd).squaredNorm();
  for (int k = nd; k < sys.num_dofs(); ++k) nm.merit += 0.5 * std::pow(r[k] / ev.area, 2);
  nm.max = m / pressure;
  if (!std::isfinite(nm.merit)) nm.max = nm.merit = std::numeric_limits<double>::infinity();
  return nm;
}

// Current unwrapped reduced positions of every disk (rattlers affine).
std::vector<Vec2> CurrentReduced(const ResidualSystem& sys, const Eigen::VectorXd& x, Cell* cell) {
  const State& ref = sys.reference();
  const Mat2 def = Mat2::Identity() - FromVec3(sys.Strain(x));
  *cell = Cell(def * ref.cell.h());
  std::vector<Vec2> s(ref.NumDisks());
  for (int i = 0; i < ref.NumDisks(); ++i) {
    const Vec2 r = def * ref.Position(i) + (sys.rattler()[i] ? Vec2::Zero() : sys.Displacement(x, i));
    s[i] = cell->ToReduced(r);
  }
  return s;
}

// Adds the overlapping pairs of non-rattlers that are not contacts of the system yet, with
// δ = 0 at x. Returns the number added; `rejoin` receives the rattlers wedged between
// non-rattlers (overlapping them with no position of their own that overlaps none: a rattler
// left overlapping one would load it outside the system; in the system it finds its
// equilibrium, or its contacts open and the shift of its Hessian block holds it). Rattlers that only
// graze their cage stay out: SeparateRattlers moves them clear at the end of the sub-step.
namespace {

// The keys of the system's contacts, sorted (binary_search: a set of 10⁴ keys costs more to
// build than the search it serves).
std::vector<Key> SortedContactKeys(const ResidualSystem& sys) {
  std::vector<Key> keys;
  keys.reserve(sys.contacts().size());
  for (const ResidualContact& c : sys.contacts()) keys.push_back(MakeKey(c.i, c.j, c.k));
  std::sort(keys.begin(), keys.end());
  return keys;
}

}  // namespace

int AddFormedContacts(const ResidualSystem& sys, const Eigen::VectorXd& x, Builder& builder,
                      std::vector<int>* rejoin, int min_contacts, double deep_overlap) {
  const std::vector<Key> existing = SortedContactKeys(sys);
  const Overlaps o = FindOverlaps(sys, x, deep_overlap, builder.candidates());
  const auto& rattler = sys.rattler();
  const State& ref = sys.reference();
  int added = 0;
  // The pairs come in ascending key order (FindPairs' order, one image per pair): each is
  // looked for from where the last one was.
  auto from = existing.begin();
  for (const PairCandidate& p : o.pairs) {
    if (rattler[p.i] || rattler[p.j]) continue;
    const Key key = MakeKey(p.i, p.j, p.k);
    if (from != existing.begin() && key < *std::prev(from)) from = existing.begin();
    from = std::lower_bound(from, existing.end(), key);
    if (from != existing.end() && *from == key) continue;
    ResidualContact c = sys.MakeContact(p.i, p.j, p.k, 0.0);
    c.branch0 = sys.Branch(x, c);
    c.rot0 = ref.radius[p.i] * sys.Rotation(x, p.i) + ref.radius[p.j] * sys.Rotation(x, p.j);
    builder.formed().push_back(c);
    ++added;
  }
  const std::vector<int>& join = deep_overlap >= 0 ? o.deep : o.wedged;
  rejoin->insert(rejoin->end(), join.begin(), join.end());
  return added;
}

std::vector<int> StuckRattlers(const State& separated, const std::vector<bool>& rattler, double fmin) {
  std::set<int> stuck;
  for (const Contact& c : separated.contacts) {
    if (!(c.fn > fmin)) continue;
    if (rattler[c.i]) stuck.insert(c.i);
    if (rattler[c.j]) stuck.insert(c.j);
  }
  return {stuck.begin(), stuck.end()};
}

int AddNearPairs(const ResidualSystem& sys, double skin, Builder& builder) {
  if (!(skin > 0)) return 0;
  const std::vector<Key> existing = SortedContactKeys(sys);
  const State& ref = sys.reference();
  const auto& rattler = sys.rattler();
  int added = 0;
  for (const PairCandidate& p : FindPairs(ref.cell, ref.s, ref.radius, skin)) {
    if (rattler[p.i] || rattler[p.j] || std::binary_search(existing.begin(), existing.end(), MakeKey(p.i, p.j, p.k)))
      continue;
    builder.formed().push_back(sys.MakeContact(p.i, p.j, p.k, 0.0));
    ++added;
  }
  return added;
}

std::vector<int> DisksOfColumns(const ResidualSystem& sys, const std::vector<int>& columns) {
  std::vector<int> dof_disk(sys.num_dofs(), -1);
  for (int i = 0; i < sys.reference().NumDisks(); ++i)
    for (int c = 0; c < 3; ++c)
      if (sys.DiskDof(i, c) >= 0) dof_disk[sys.DiskDof(i, c)] = i;
  std::set<int> disks;
  for (int col : columns)
    if (col >= 0 && col < sys.num_dofs() && dof_disk[col] >= 0) disks.insert(dof_disk[col]);
  return {disks.begin(), disks.end()};
}

SparseMatrix Symmetric(const SparseMatrix& j) {
  SparseMatrix s = 0.5 * (j + SparseMatrix(j.transpose()));
  s.makeCompressed();
  return s;
}

int NegativePivots(const State& reference, const std::vector<bool>& rattler, const StepLoad& load,
                   const QuasistaticOptions& options) {
  ResidualSystem sys(reference, load, rattler);
  ResidualOptions ro;
  ro.geometric = options.geometric;
  Evaluation ev;
  SparseMatrix j;
  sys.Evaluate(Eigen::VectorXd::Zero(sys.num_dofs()), ro, &ev, &j);
  const Inertia in = ComputeInertia(Symmetric(j), 1e-12);
  return in.ok ? in.negative : 0;
}

std::vector<double> FrictionThresholds(const Evaluation& ev, double mu) {
  std::vector<double> s(ev.contacts.size(), 0.0);
  for (size_t k = 0; k < s.size(); ++k) s[k] = ev.contacts[k].active ? mu * ev.contacts[k].fn : 0.0;
  return s;
}

Eigen::VectorXd PredictedStart(const ResidualSystem& sys, const SubstepGuess& guess) {
  const State& ref = sys.reference();
  if (!guess.previous || static_cast<int>(guess.previous->du.size()) != ref.NumDisks()) return {};
  const SubstepResult& p = *guess.previous;
  const int pin = sys.pinned_disk();
  const Vec2 shift = pin >= 0 ? p.du[pin] : Vec2::Zero();
  Eigen::VectorXd y = Eigen::VectorXd::Zero(sys.num_dofs());
  for (int i = 0; i < ref.NumDisks(); ++i) {
    if (sys.rattler()[i]) continue;
    const Vec2 u = guess.scale * (p.du[i] - shift);
    for (int c = 0; c < 2; ++c)
      if (sys.DiskDof(i, c) >= 0) y[sys.DiskDof(i, c)] = u[c];
    if (sys.DiskDof(i, 2) >= 0) y[sys.DiskDof(i, 2)] = guess.scale * p.dtheta[i];
  }
  for (int a = 0; a < 3; ++a)
    if (sys.StrainDof(a) >= 0) y[sys.StrainDof(a)] = guess.scale * p.dstrain[a];
  return y;
}

void FinishConvergedSubstep(const ResidualSystem& sys, const Eigen::VectorXd& x, const Evaluation& ev,
                            const ResidualOptions& options, const std::vector<bool>& rattler, SubstepResult* res,
                            State* separated) {
  const State& ref = sys.reference();
  const StepLoad& load = sys.load();
  // Status changes of the reference contacts, and the slips of this sub-step.
  const auto& cs = sys.contacts();
  // The reference contacts by key, sorted (stable: of two with the same key, the last counts).
  std::vector<std::pair<Key, const Contact*>> ref_contacts;
  ref_contacts.reserve(ref.contacts.size());
  for (const Contact& c : ref.contacts) ref_contacts.emplace_back(MakeKey(c.i, c.j, c.k), &c);
  const auto by_key = [](const std::pair<Key, const Contact*>& a, const std::pair<Key, const Contact*>& b) {
    return a.first < b.first;
  };
  std::stable_sort(ref_contacts.begin(), ref_contacts.end(), by_key);
  int changes = 0;
  for (size_t k = 0; k < cs.size(); ++k) {
    const ResidualContact& c = cs[k];
    const ContactEvaluation& ce = ev.contacts[k];
    const std::pair<Key, const Contact*> probe{MakeKey(c.i, c.j, c.k), nullptr};
    const auto hi = std::upper_bound(ref_contacts.begin(), ref_contacts.end(), probe, by_key);
    if (hi == ref_contacts.begin() || (hi - 1)->first != probe.first) {
      changes += ce.active;
    } else {
      const Contact* ref_contact = (hi - 1)->second;
      const bool was_active = ref_contact->fn > 0;
      if (was_active != ce.active || (ce.active && ref_contact->sliding != ce.sliding)) ++changes;
    }
    if (ce.active && ce.sliding) {
      const Vec2 b = sys.Branch(x, c);
      const ContactGeometry g = ComputeGeometry(b, ref.radius[c.i], ref.radius[c.j]);
      const double rho = ref.radius[c.i] * sys.Rotation(x, c.i) + ref.radius[c.j] * sys.Rotation(x, c.j) - c.rot0;
      const double trial = c.delta0 + (b - c.branch0).dot(g.t) - rho;
      ContactSlip s;
      s.i = c.i;
      s.j = c.j;
      s.k = c.k;
      s.normal = g.n;
      s.slip = trial - ce.delta;
      res->slips.push_back(s);
    }
  }
  res->status_changes = changes;
  res->du.assign(ref.NumDisks(), Vec2::Zero());
  res->dtheta.assign(ref.NumDisks(), 0.0);
  for (int i = 0; i < ref.NumDisks(); ++i) {
    if (sys.rattler()[i]) continue;
    res->du[i] = sys.Displacement(x, i);
    res->dtheta[i] = sys.Rotation(x, i);
  }
  res->dstrain = sys.Strain(x);
  res->rattler = rattler;
  if (separated) {
    res->state = std::move(*separated);
  } else {
    res->state = sys.ApplySolution(x, options);
    SeparateRattlers(res->state, res->rattler);
  }
  for (int a = 0; a < 3; ++a) {
    if (load.stress_controlled[a]) {
      res->state.control.mode[a] = ControlMode::kStress;
      res->state.control.value[a] = load.stress_target[a];
    } else {
      res->state.control.mode[a] = ControlMode::kStrainRate;
      res->state.control.value[a] = 0.0;
    }
  }
  res->status = StepSummary::Status::kConverged;
}

void SeparateRattlers(State& st, const std::vector<bool>& rattler) {
  // A few passes: push each rattler away from what it overlaps (by the overlap, along n).
  // Later passes move by a fraction of the summed push, so that a rattler in a tight cage
  // settles between its neighbours instead of being pushed back and forth. The pairs with a
  // rattler are found once with a skin; pushes are bounded by the overlaps (≪ skin), and the
  // list is rebuilt should a rattler have moved by half the skin.
  const int n = st.NumDisks();
  const double skin = RattlerSkin(st.radius);
  std::vector<PairCandidate> pairs;
  std::vector<Vec2> moved_since(n, Vec2::Zero());
  auto find = [&] {
    pairs = FindPairsWith(st.cell, st.s, st.radius, skin, rattler);
    std::fill(moved_since.begin(), moved_since.end(), Vec2::Zero());
  };
  find();
  // Only rattlers are pushed: the passes visit them, not every disk.
  std::vector<int> rattlers;
  for (int i = 0; i < n; ++i)
    if (rattler[i]) rattlers.push_back(i);
  std::vector<Vec2> push(n, Vec2::Zero());
  for (int pass = 0; pass < kPushPasses && !pairs.empty(); ++pass) {
    const double relax = PushRelax(pass);
    bool moved = false;
    for (int i : rattlers) push[i] = Vec2::Zero();
    for (const PairCandidate& p : pairs) {
      const Vec2 b = st.cell.h() * (st.s[p.j] - st.s[p.i] + p.k.cast<double>());
      const double d = b.norm();
      const double overlap = st.radius[p.i] + st.radius[p.j] - d;
      if (overlap <= 0) continue;
      const Vec2 nv = d > 0 ? Vec2(b / d) : Vec2(1, 0);
      const double gap = PushGap(overlap);
      if (rattler[p.i] && rattler[p.j]) {
        push[p.i] -= 0.5 * gap * nv;
        push[p.j] += 0.5 * gap * nv;
      } else if (rattler[p.i]) {
        push[p.i] -= gap * nv;
      } else {
        push[p.j] += gap * nv;
      }
      moved = true;
    }
    if (!moved) break;
    bool refresh = false;
    for (int i : rattlers) {
      if (push[i] == Vec2::Zero()) continue;
      // Unwrapped while the pair list lives (its image shifts refer to these positions).
      st.s[i] += st.cell.ToReduced(Vec2(relax * push[i]));
      moved_since[i] += relax * push[i];
      refresh = refresh || moved_since[i].norm() > 0.5 * skin;
    }
    if (refresh) {
      for (int i = 0; i < n; ++i) st.s[i] = Cell::Wrap(st.s[i]);
      find();
    }
  }
  for (int i = 0; i < n; ++i) st.s[i] = Cell::Wrap(st.s[i]);
  // Contacts of rattlers that no longer overlap are gone; the others re-evaluated.
  std::vector<Contact> kept;
  kept.reserve(st.contacts.size());
  for (Contact c : st.contacts) {
    if (rattler[c.i] || rattler[c.j]) {
      // image shifts may have changed with the wrap: recompute the minimum image
      const Vec2 ds = st.s[c.j] - st.s[c.i];
      c.k = st.cell.MinimumImageShift(ds);
      const ContactGeometry g = ComputeGeometry(st.Branch(c), st.radius[c.i], st.radius[c.j]);
      if (g.overlap <= 0) continue;
      c.fn = NormalForce(g.overlap, st.params.kn);
      const TangentialResult tr = CoulombReturn(c.delta, c.fn, st.params.kt, st.params.mu);
      c.delta = tr.delta;
      c.ft = tr.ft;
      c.sliding = tr.sliding;
    }
    kept.push_back(c);
  }
  st.contacts = std::move(kept);
}

bool IterateIsSound(const ResidualSystem& sys, const Eigen::VectorXd& x, double max_residual, double max_strain,
                    SubstepResult* res) {
  if (!std::isfinite(max_residual)) {
    res->status = StepSummary::Status::kFailure;
    res->message = "non-finite residual";
    return false;
  }
  const double strain_norm = sys.Strain(x).norm();
  res->max_strain = std::max(res->max_strain, strain_norm);
  if (strain_norm > max_strain) {
    res->status = StepSummary::Status::kLoadLimit;
    res->message = "the cell strain runs away (|eps| = " + FormatNumber(strain_norm) + " > max_strain)";
    return false;
  }
  return true;
}

}  // namespace granprobe::quasistatic
