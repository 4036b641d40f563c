// Ipopt as a bound-constrained minimizer: no constraints, the limited-memory (L-BFGS)
// Hessian approximation, the problem's own stopping test checked in intermediate_callback
// (Ipopt's tolerances are set far below it so that they do not stop it first).
#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include <algorithm>
#include <cmath>
#include <exception>

#include "solvers/minimize/minimizer.h"

namespace granprobe {

namespace {

using Ipopt::Index;
using Ipopt::Number;

class ProblemAdapter : public Ipopt::TNLP {
 public:
  ProblemAdapter(MinimizationProblem& problem, std::vector<double>& x)
      : problem_(problem), x_(x), n_(problem.Size()), grad_(n_) {
    problem_.Bounds(lower_, upper_);
    for (int a = 0; a < n_; ++a) {  // Ipopt's infinity
      lower_[a] = std::max(lower_[a], -1e20);
      upper_[a] = std::min(upper_[a], 1e20);
    }
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = n_;
    m = 0;
    nnz_jac_g = 0;
    nnz_h_lag = 0;
    index_style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index, Number*, Number*) override {
    std::copy(lower_.begin(), lower_.end(), x_l);
    std::copy(upper_.begin(), upper_.end(), x_u);
    return true;
  }
  bool get_starting_point(Index n, bool init_x, Number* x, bool, Number*, Number*, Index, bool,
                          Number*) override {
    if (init_x) std::copy(x_.begin(), x_.end(), x);
    return true;
  }
  bool eval_f(Index n, const Number* x, bool new_x, Number& obj_value) override {
    if (!Update(x, new_x)) return false;
    obj_value = f_;
    return true;
  }
  bool eval_grad_f(Index n, const Number* x, bool new_x, Number* grad_f) override {
    if (!Update(x, new_x)) return false;
    std::copy(grad_.begin(), grad_.end(), grad_f);
    return true;
  }
  bool eval_g(Index, const Number*, bool, Index, Number*) override { return true; }
  bool eval_jac_g(Index, const Number*, bool, Index, Index, Index*, Index*, Number*) override {
    return true;
  }
  bool intermediate_callback(Ipopt::AlgorithmMode, Index iter, Number, Number, Number, Number,
                             Number, Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    iterations_ = iter;
    return !converged_ && !error_;
  }
  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x, const Number*,
                         const Number*, Index, const Number*, const Number*, Number obj_value,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    if (converged_) {
      x_ = x_converged_;
    } else {
      x_.assign(x, x + n);
    }
  }

  bool converged() const { return converged_; }
  long evaluations() const { return evaluations_; }
  long iterations() const { return iterations_; }
  std::exception_ptr error() const { return error_; }
  Ipopt::SolverReturn status() const { return status_; }

 private:
  bool Update(const Number* x, bool new_x) {
    if (!new_x && evaluated_) return true;
    try {
      point_.assign(x, x + n_);
      f_ = problem_.Evaluate(point_, grad_);
      ++evaluations_;
      evaluated_ = true;
      if (!converged_ && problem_.Converged()) {
        converged_ = true;
        x_converged_ = point_;
      }
      return std::isfinite(f_);
    } catch (...) {
      error_ = std::current_exception();
      return false;
    }
  }

  MinimizationProblem& problem_;
  std::vector<double>& x_;
  int n_;
  std::vector<double> lower_, upper_, point_, grad_, x_converged_;
  double f_ = 0;
  bool evaluated_ = false, converged_ = false;
  long evaluations_ = 0, iterations_ = 0;
  std::exception_ptr error_;
  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
};

class IpoptMinimizer : public Minimizer {
 public:
  std::string Name() const override { return "ipopt"; }

  MinimizerResult Minimize(MinimizationProblem& problem, std::vector<double>& x,
                           const MinimizerOptions& options) override {
    options.Validate();
    Ipopt::SmartPtr<ProblemAdapter> nlp = new ProblemAdapter(problem, x);
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    app->Options()->SetIntegerValue("print_level", options.verbose ? 3 : 0);
    app->Options()->SetStringValue("sb", "yes");  // no banner
    app->Options()->SetStringValue("hessian_approximation", "limited-memory");
    app->Options()->SetIntegerValue("limited_memory_max_history", options.lbfgs_memory);
    app->Options()->SetStringValue("nlp_scaling_method", "none");
    app->Options()->SetStringValue("mu_strategy", "monotone");  // faster here than adaptive
    app->Options()->SetNumericValue("tol", 1e-30);
    app->Options()->SetNumericValue("acceptable_tol", 1e-30);
    app->Options()->SetIntegerValue("acceptable_iter", 0);
    app->Options()->SetIntegerValue("max_iter", static_cast<int>(std::min<long>(options.max_evaluations, 1L << 30)));
    MinimizerResult result;
    if (app->Initialize() != Ipopt::Solve_Succeeded) {
      result.message = "Ipopt initialisation failed";
      return result;
    }
    const Ipopt::ApplicationReturnStatus status = app->OptimizeTNLP(nlp);
    if (nlp->error()) std::rethrow_exception(nlp->error());
    result.evaluations = nlp->evaluations();
    result.iterations = nlp->iterations();
    result.message = "Ipopt status " + std::to_string(static_cast<int>(status));
    result.status = nlp->converged() ? MinimizerResult::Status::kConverged
                                     : MinimizerResult::Status::kNoConvergence;
    std::vector<double> g(problem.Size());
    result.f = problem.Evaluate(x, g);  // leave the problem at the returned point
    result.residual = problem.Residual();
    return result;
  }
};

}  // namespace

std::unique_ptr<Minimizer> MakeIpoptMinimizer() { return std::make_unique<IpoptMinimizer>(); }

}  // namespace granprobe
