#include "solvers/quasistatic/ipopt_step_nlp.h"

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

#include "src/model/contact_law.h"
#include "src/model/error.h"

namespace granprobe::quasistatic {

namespace {

using Ipopt::Index;
using Ipopt::Number;
using Row9 = Eigen::Matrix<double, 1, 9>;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat29 = Eigen::Matrix<double, 2, 9>;

constexpr double kInf = 2e19;  // beyond Ipopt's nlp_*_bound_inf (1e19)

// Derivatives of one contact at (x, s) with respect to its local dofs q = (u_i, Δθ_i, u_j,
// Δθ_j, ε⃗) and its slip: F_N, F_T and the residual rows (∂r/∂s = K_T·(t, R_i, −t, R_j, t·M_a b)).
struct ContactDerivatives {
  bool active = false;
  int dofs[9];
  double fn = 0, ft = 0;
  Row9 dfn = Row9::Zero(), dft = Row9::Zero();  // ∂/∂q (∂F_T/∂s = +K_T)
  Vec9 drds = Vec9::Zero();                     // ∂r_local/∂s
};

void SetSlips(ResidualSystem& sys, const std::vector<double>& delta0, const std::vector<double>& slip) {
  auto& cs = sys.mutable_contacts();
  for (size_t k = 0; k < cs.size(); ++k) cs[k].delta0 = delta0[k] - slip[k];
}

void Derivatives(const ResidualSystem& sys, const Eigen::VectorXd& x, const Evaluation& ev,
                 std::vector<ContactDerivatives>* out) {
  const State& ref = sys.reference();
  const Parameters& p = ref.params;
  const auto& cs = sys.contacts();
  out->resize(cs.size());
  std::array<Mat2, 3> basis;
  for (int a = 0; a < 3; ++a) basis[a] = FromVec3(Vec3::Unit(a));
  for (size_t k = 0; k < cs.size(); ++k) {
    const ResidualContact& c = cs[k];
    ContactDerivatives& d = (*out)[k];
    const int dofs[9] = {sys.DiskDof(c.i, 0), sys.DiskDof(c.i, 1), sys.DiskDof(c.i, 2),
                         sys.DiskDof(c.j, 0), sys.DiskDof(c.j, 1), sys.DiskDof(c.j, 2),
                         sys.StrainDof(0),    sys.StrainDof(1),    sys.StrainDof(2)};
    std::copy(dofs, dofs + 9, d.dofs);
    d.active = ev.contacts[k].active;
    d.fn = ev.contacts[k].fn;
    d.ft = ev.contacts[k].ft;
    d.dfn.setZero();
    d.dft.setZero();
    d.drds.setZero();
    if (!d.active) continue;
    const double ri = ref.radius[c.i], rj = ref.radius[c.j];
    const Vec2 b = sys.Branch(x, c);
    const ContactGeometry g = ComputeGeometry(b, ri, rj);
    Mat29 db = Mat29::Zero();
    db.block<2, 2>(0, 0) = -Mat2::Identity();
    db.block<2, 2>(0, 3) = Mat2::Identity();
    for (int a = 0; a < 3; ++a) db.col(6 + a) = -basis[a] * c.branch_ref;
    Row9 drho = Row9::Zero();
    drho[2] = ri;
    drho[5] = rj;
    const Vec2 w = b - c.branch0;
    const double stretch = 1.0 - w.dot(g.n) / g.distance;  // d(w·t)/db = (1 − w·n/d) tᵀ
    d.dfn = -p.kn * g.n.transpose() * db;
    d.dft = -p.kt * (stretch * g.t.transpose() * db - drho);
    d.drds.segment<2>(0) = p.kt * g.t;
    d.drds[2] = p.kt * ri;
    d.drds.segment<2>(3) = -p.kt * g.t;
    d.drds[5] = p.kt * rj;
    for (int a = 0; a < 3; ++a) d.drds[6 + a] = p.kt * g.t.dot(basis[a] * b);
  }
}

class StepNlp : public Ipopt::TNLP {
 public:
  StepNlp(ResidualSystem& sys, const std::vector<double>& delta0, const std::vector<SlipMode>& modes,
          const Eigen::VectorXd& x0, const std::vector<double>& s0, const StepNlpSettings& settings)
      : sys_(sys), delta0_(delta0), modes_(modes), settings_(settings) {
    const Parameters& p = sys.reference().params;
    n_ = sys.num_dofs();
    m_ = static_cast<int>(sys.contacts().size());
    pressure_ = p.pressure;
    length_ = p.pressure / p.kn;
    mu_ = p.mu;
    kt_ = p.kt;
    if (settings.thresholds)
      Require(settings.thresholds->size() == static_cast<size_t>(m_), "SolveStepNlp: thresholds do not match the contacts");
    slope_ = settings.thresholds ? 0.0 : mu_;
    row_scale_.assign(n_, 1.0 / pressure_);
    for (int a = 0; a < 3; ++a)
      if (sys.StrainDof(a) >= 0) row_scale_[sys.StrainDof(a)] = 1.0 / (sys.reference().cell.Area() * pressure_);
    z0_.assign(n_ + 2 * m_, 0.0);
    for (int q = 0; q < n_; ++q) z0_[q] = x0[q] / length_;
    for (int k = 0; k < m_; ++k) {
      z0_[n_ + k] = std::max(s0[k], 0.0) / length_;
      z0_[n_ + m_ + k] = std::max(-s0[k], 0.0) / length_;
    }
    BuildStructure();
    result_.x = x0;
    result_.slip = s0;
  }

  StepNlpResult& result() { return result_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
    n = n_ + 2 * m_;
    m = n_ + 2 * m_;
    nnz_jac_g = static_cast<Index>(rows_.size());
    nnz_h_lag = 0;
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index, Number* x_l, Number* x_u, Index, Number* g_l, Number* g_u) override {
    for (int q = 0; q < n_; ++q) x_l[q] = -kInf, x_u[q] = kInf;
    for (int q = 0; q < n_; ++q) g_l[q] = g_u[q] = 0.0;
    const double relax = settings_.cone_relaxation / pressure_;
    for (int k = 0; k < m_; ++k) {
      const int sp = n_ + k, sm = n_ + m_ + k;  // variables s⁺, s⁻; rows g1 = μF_N − F_T, g2 = μF_N + F_T
      const int g1 = n_ + k, g2 = n_ + m_ + k;
      x_l[sp] = x_l[sm] = 0.0;
      x_u[sp] = x_u[sm] = kInf;
      g_l[g1] = g_l[g2] = -relax;
      g_u[g1] = g_u[g2] = kInf;
      switch (modes_[k]) {
        case SlipMode::kFree: break;
        case SlipMode::kStick: x_u[sp] = x_u[sm] = 0.0; break;
        case SlipMode::kSlidePositive: x_u[sm] = 0.0, g_l[g2] = g_u[g2] = 0.0; break;
        case SlipMode::kSlideNegative: x_u[sp] = 0.0, g_l[g1] = g_u[g1] = 0.0; break;
        case SlipMode::kOpen:
          x_u[sp] = x_u[sm] = 0.0;
          g_l[g1] = g_l[g2] = -kInf;
          break;
      }
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool, Number*, Number*, Index, bool, Number*) override {
    if (init_x) std::copy(z0_.begin(), z0_.begin() + n, x);
    for (int k = 0; k < m_; ++k) {  // fixed variables start at their value
      if (modes_[k] == SlipMode::kStick || modes_[k] == SlipMode::kOpen) x[n_ + k] = x[n_ + m_ + k] = 0.0;
      if (modes_[k] == SlipMode::kSlidePositive) x[n_ + m_ + k] = 0.0;
      if (modes_[k] == SlipMode::kSlideNegative) x[n_ + k] = 0.0;
    }
    return true;
  }

  bool eval_f(Index, const Number* z, bool new_x, Number& f) override {
    if (!Update(z, new_x)) return false;
    f = 0;
    const double eps = settings_.regularization;
    for (int k = 0; k < m_; ++k) f += z[n_ + k] * (g2_[k] + eps) + z[n_ + m_ + k] * (g1_[k] + eps);
    return true;
  }

  bool eval_grad_f(Index n, const Number* z, bool new_x, Number* grad) override {
    if (!Update(z, new_x)) return false;
    std::fill(grad, grad + n, 0.0);
    const double eps = settings_.regularization;
    const double fs = length_ / pressure_;
    for (int k = 0; k < m_; ++k) {
      const double zp = z[n_ + k], zm = z[n_ + m_ + k];
      grad[n_ + k] += g2_[k] + eps;
      grad[n_ + m_ + k] += g1_[k] + eps;
      const ContactDerivatives& d = deriv_[k];
      if (!d.active) continue;
      // ∇g1 = (μ∇F_N − ∇F_T)·L/P, ∇g2 = (μ∇F_N + ∇F_T)·L/P; ∂F_T/∂s⁺ = K_T, ∂F_T/∂s⁻ = −K_T.
      for (int q = 0; q < 9; ++q) {
        if (d.dofs[q] < 0) continue;
        grad[d.dofs[q]] += fs * (zp * (slope_ * d.dfn[q] + d.dft[q]) + zm * (slope_ * d.dfn[q] - d.dft[q]));
      }
      grad[n_ + k] += fs * kt_ * (zp - zm);
      grad[n_ + m_ + k] += fs * kt_ * (zm - zp);
    }
    return true;
  }

  bool eval_g(Index, const Number* z, bool new_x, Index, Number* g) override {
    if (!Update(z, new_x)) return false;
    for (int q = 0; q < n_; ++q) g[q] = ev_.residual[q] * row_scale_[q];
    for (int k = 0; k < m_; ++k) g[n_ + k] = g1_[k], g[n_ + m_ + k] = g2_[k];
    return true;
  }

  bool eval_jac_g(Index, const Number* z, bool new_x, Index, Index nele, Index* irow, Index* jcol,
                  Number* values) override {
    if (!values) {
      std::copy(rows_.begin(), rows_.end(), irow);
      std::copy(cols_.begin(), cols_.end(), jcol);
      return true;
    }
    if (!Update(z, new_x)) return false;
    std::fill(values, values + nele, 0.0);
    auto add = [&](int row, int col, double v) {
      const auto it = index_.find(Key(row, col));
      if (it != index_.end()) values[it->second] += v;
      else missing_ = true;
    };
    const double l = length_;
    for (int col = 0; col < jac_.outerSize(); ++col)
      for (SparseMatrix::InnerIterator it(jac_, col); it; ++it) add(it.row(), col, it.value() * l * row_scale_[it.row()]);
    const double fs = l / pressure_;
    for (int k = 0; k < m_; ++k) {
      const ContactDerivatives& d = deriv_[k];
      if (!d.active) continue;
      const int sp = n_ + k, sm = n_ + m_ + k, g1 = n_ + k, g2 = n_ + m_ + k;
      for (int q = 0; q < 9; ++q) {
        if (d.dofs[q] < 0) continue;
        const double v = d.drds[q] * l * row_scale_[d.dofs[q]];
        add(d.dofs[q], sp, v);
        add(d.dofs[q], sm, -v);
        add(g1, d.dofs[q], fs * (slope_ * d.dfn[q] - d.dft[q]));
        add(g2, d.dofs[q], fs * (slope_ * d.dfn[q] + d.dft[q]));
      }
      add(g1, sp, -fs * kt_);
      add(g1, sm, fs * kt_);
      add(g2, sp, fs * kt_);
      add(g2, sm, -fs * kt_);
    }
    return !missing_;
  }

  bool eval_h(Index, const Number*, bool, Number, Index, const Number*, bool, Index, Index*, Index*,
              Number*) override {
    return false;  // limited-memory quasi-Newton
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Index iter, Number, Number inf_pr, Number, Number, Number,
                             Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    result_.iterations = iter;
    result_.violation_history.push_back(inf_pr);
    feasible_stop_ = settings_.stop_at_feasibility && iter > 0 && inf_pr < settings_.constraint_tol;
    return !feasible_stop_;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index, const Number* z, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    result_.ok = status == Ipopt::SUCCESS || status == Ipopt::STOP_AT_ACCEPTABLE_POINT ||
                 (status == Ipopt::USER_REQUESTED_STOP && feasible_stop_);
    result_.status = feasible_stop_ && status == Ipopt::USER_REQUESTED_STOP ? "feasible" : StatusName(status);
    result_.x.resize(n_);
    for (int q = 0; q < n_; ++q) result_.x[q] = length_ * z[q];
    result_.slip.assign(m_, 0.0);
    for (int k = 0; k < m_; ++k) result_.slip[k] = length_ * (z[n_ + k] - z[n_ + m_ + k]);
  }

 private:
  static std::int64_t Key(int row, int col) { return (static_cast<std::int64_t>(row) << 32) | static_cast<std::uint32_t>(col); }

  static std::string StatusName(Ipopt::SolverReturn s) {
    switch (s) {
      case Ipopt::SUCCESS: return "success";
      case Ipopt::MAXITER_EXCEEDED: return "max_iter";
      case Ipopt::STOP_AT_ACCEPTABLE_POINT: return "acceptable";
      case Ipopt::LOCAL_INFEASIBILITY: return "local_infeasibility";
      case Ipopt::RESTORATION_FAILURE: return "restoration_failure";
      case Ipopt::ERROR_IN_STEP_COMPUTATION: return "error_in_step";
      case Ipopt::USER_REQUESTED_STOP: return "user_stop";
      default: return "ipopt_status_" + std::to_string(static_cast<int>(s));
    }
  }

  void Entry(int row, int col) {
    if (index_.emplace(Key(row, col), static_cast<int>(rows_.size())).second) {
      rows_.push_back(row);
      cols_.push_back(col);
    }
  }

  void BuildStructure() {
    const auto& cs = sys_.contacts();
    for (int k = 0; k < m_; ++k) {
      const ResidualContact& c = cs[k];
      const int dofs[9] = {sys_.DiskDof(c.i, 0), sys_.DiskDof(c.i, 1), sys_.DiskDof(c.i, 2),
                           sys_.DiskDof(c.j, 0), sys_.DiskDof(c.j, 1), sys_.DiskDof(c.j, 2),
                           sys_.StrainDof(0),    sys_.StrainDof(1),    sys_.StrainDof(2)};
      for (int q = 0; q < 9; ++q) {
        if (dofs[q] < 0) continue;
        for (int s = 0; s < 9; ++s)
          if (dofs[s] >= 0) Entry(dofs[q], dofs[s]);
        Entry(dofs[q], n_ + k);
        Entry(dofs[q], n_ + m_ + k);
        Entry(n_ + k, dofs[q]);
        Entry(n_ + m_ + k, dofs[q]);
      }
      Entry(n_ + k, n_ + k);
      Entry(n_ + k, n_ + m_ + k);
      Entry(n_ + m_ + k, n_ + k);
      Entry(n_ + m_ + k, n_ + m_ + k);
    }
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (sys_.StrainDof(a) >= 0 && sys_.StrainDof(b) >= 0) Entry(sys_.StrainDof(a), sys_.StrainDof(b));
  }

  bool Update(const Number* z, bool new_x) {
    if (!new_x && evaluated_) return valid_;
    evaluated_ = true;
    x_.resize(n_);
    for (int q = 0; q < n_; ++q) x_[q] = length_ * z[q];
    slip_.assign(m_, 0.0);
    for (int k = 0; k < m_; ++k) slip_[k] = length_ * (z[n_ + k] - z[n_ + m_ + k]);
    SetSlips(sys_, delta0_, slip_);
    ResidualOptions ro;
    ro.geometric = true;  // the exact derivative
    ro.tangential = TangentialLaw::kStick;
    sys_.Evaluate(x_, ro, &ev_, &jac_);
    Derivatives(sys_, x_, ev_, &deriv_);
    g1_.assign(m_, 0.0);
    g2_.assign(m_, 0.0);
    for (int k = 0; k < m_; ++k) {
      const double limit = settings_.thresholds ? (*settings_.thresholds)[k] : mu_ * deriv_[k].fn;
      g1_[k] = (limit - deriv_[k].ft) / pressure_;
      g2_[k] = (limit + deriv_[k].ft) / pressure_;
    }
    valid_ = ev_.residual.allFinite();
    return valid_;
  }

  ResidualSystem& sys_;
  const std::vector<double>& delta0_;
  const std::vector<SlipMode>& modes_;
  StepNlpSettings settings_;
  int n_ = 0, m_ = 0;
  double pressure_ = 1, length_ = 1, mu_ = 0, kt_ = 0;
  double slope_ = 0;  // d(limit)/dF_N: μ, or 0 for frozen thresholds
  std::vector<double> row_scale_, z0_;
  std::vector<Index> rows_, cols_;
  std::unordered_map<std::int64_t, int> index_;
  bool missing_ = false, evaluated_ = false, valid_ = false, feasible_stop_ = false;
  Eigen::VectorXd x_;
  std::vector<double> slip_, g1_, g2_;
  Evaluation ev_;
  SparseMatrix jac_;
  std::vector<ContactDerivatives> deriv_;
  StepNlpResult result_;
};

}  // namespace

std::vector<ContactForces> EvaluateShifted(ResidualSystem& sys, const std::vector<double>& delta0,
                                           const Eigen::VectorXd& x, const std::vector<double>& slip,
                                           Evaluation* ev) {
  SetSlips(sys, delta0, slip);
  ResidualOptions ro;
  ro.tangential = TangentialLaw::kStick;
  sys.Evaluate(x, ro, ev, nullptr);
  std::vector<double> zero(slip.size(), 0.0);
  SetSlips(sys, delta0, zero);
  std::vector<ContactForces> out(ev->contacts.size());
  for (size_t k = 0; k < out.size(); ++k) out[k] = {ev->contacts[k].active, ev->contacts[k].fn, ev->contacts[k].ft};
  return out;
}

StepNlpResult SolveStepNlp(ResidualSystem& sys, const std::vector<double>& delta0, const std::vector<SlipMode>& modes,
                           const Eigen::VectorXd& x0, const std::vector<double>& s0, const StepNlpSettings& s) {
  Ipopt::SmartPtr<StepNlp> nlp = new StepNlp(sys, delta0, modes, x0, s0, s);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  auto& o = *app->Options();
  o.SetIntegerValue("print_level", s.verbose ? 5 : 0);
  o.SetStringValue("sb", "yes");
  o.SetStringValue("hessian_approximation", "limited-memory");
  o.SetStringValue("nlp_scaling_method", "none");  // scaled by hand (L, P, A·P)
  o.SetNumericValue("tol", s.tol);
  o.SetNumericValue("constr_viol_tol", s.constraint_tol);
  o.SetNumericValue("acceptable_tol", 1e4 * s.tol);
  o.SetIntegerValue("acceptable_iter", 5);
  o.SetNumericValue("acceptable_constr_viol_tol", s.constraint_tol);
  o.SetNumericValue("mu_init", s.mu_init);
  o.SetNumericValue("bound_push", s.bound_push);
  o.SetNumericValue("bound_frac", s.bound_push);
  o.SetIntegerValue("max_iter", s.max_iterations);
  if (const char* v = std::getenv("GRANPROBE_IPOPT_DERIVATIVE_TEST")) {
    o.SetStringValue("derivative_test", v);
    o.SetIntegerValue("print_level", 5);
  }
  StepNlpResult failed;
  failed.x = x0;
  failed.slip = s0;
  if (app->Initialize() != Ipopt::Solve_Succeeded) {
    failed.status = "ipopt initialization failed";
    return failed;
  }
  app->OptimizeTNLP(nlp);
  std::vector<double> zero(s0.size(), 0.0);
  SetSlips(sys, delta0, zero);  // restore delta0
  return nlp->result();
}

}  // namespace granprobe::quasistatic
