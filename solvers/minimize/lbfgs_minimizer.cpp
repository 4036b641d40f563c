// L-BFGS through NLopt (NLOPT_LD_LBFGS, bound constrained). NLopt has no gradient-norm test,
// so the objective callback asks the problem and calls nlopt_force_stop when it holds. A run
// that ends on NLopt's round-off/line-search failure is restarted from its best point while
// that still lowers f (restarts drop a stale curvature memory, which often unblocks it).
#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>

#include "solvers/minimize/minimizer.h"

namespace granprobe {

namespace {

struct Context {
  MinimizationProblem* problem = nullptr;
  nlopt_opt opt = nullptr;
  std::vector<double> x, grad, x_converged;
  bool converged = false;
  long evaluations = 0;
  double f_converged = 0;
  std::exception_ptr error;
};

double Objective(unsigned n, const double* x, double* grad, void* data) {
  auto* c = static_cast<Context*>(data);
  try {
    c->x.assign(x, x + n);
    const double f = c->problem->Evaluate(c->x, c->grad);
    ++c->evaluations;
    if (grad) std::copy(c->grad.begin(), c->grad.end(), grad);
    if (c->problem->Converged() && !c->converged) {
      c->converged = true;
      c->x_converged = c->x;
      c->f_converged = f;
      nlopt_force_stop(c->opt);
    }
    return f;
  } catch (...) {
    c->error = std::current_exception();
    nlopt_force_stop(c->opt);
    return HUGE_VAL;
  }
}

class LbfgsMinimizer : public Minimizer {
 public:
  std::string Name() const override { return "lbfgs"; }

  MinimizerResult Minimize(MinimizationProblem& problem, std::vector<double>& x,
                           const MinimizerOptions& options) override {
    options.Validate();
    const int n = problem.Size();
    std::vector<double> lower, upper;
    problem.Bounds(lower, upper);
    Context c;
    c.problem = &problem;
    c.grad.resize(n);
    MinimizerResult result;
    double f_prev = HUGE_VAL;
    for (int restart = 0;; ++restart) {
      c.opt = nlopt_create(NLOPT_LD_LBFGS, n);
      nlopt_set_lower_bounds(c.opt, lower.data());
      nlopt_set_upper_bounds(c.opt, upper.data());
      nlopt_set_min_objective(c.opt, Objective, &c);
      nlopt_set_vector_storage(c.opt, options.lbfgs_memory);
      nlopt_set_maxeval(c.opt, static_cast<int>(std::min<long>(options.max_evaluations - c.evaluations, 1L << 30)));
      double f = HUGE_VAL;
      const nlopt_result r = nlopt_optimize(c.opt, x.data(), &f);
      nlopt_destroy(c.opt);
      if (c.error) std::rethrow_exception(c.error);
      if (options.verbose)
        std::fprintf(stderr, "  lbfgs run %d: nlopt status %d, f = %.17g, %ld evaluations, residual %.3g\n",
                     restart, static_cast<int>(r), f, c.evaluations, problem.Residual());
      result.f = f;
      result.message = "nlopt status " + std::to_string(static_cast<int>(r));
      if (c.converged) break;
      // NLopt returned its best point; stop when the budget is gone or a restart did not help.
      const bool budget_left = c.evaluations < options.max_evaluations;
      const bool progressed = f < f_prev - 1e-15 * std::abs(f);
      if (!budget_left || !progressed || r == NLOPT_MAXEVAL_REACHED || restart >= 200) break;
      f_prev = f;
    }
    result.evaluations = c.evaluations;
    result.iterations = c.evaluations;
    if (c.converged) {
      x = c.x_converged;
      result.f = c.f_converged;
      result.status = MinimizerResult::Status::kConverged;
    } else {
      result.status = MinimizerResult::Status::kNoConvergence;
    }
    std::vector<double> g(n);
    problem.Evaluate(x, g);  // leave the problem at the returned point
    result.residual = problem.Residual();
    return result;
  }
};

}  // namespace

std::unique_ptr<Minimizer> MakeLbfgsMinimizer() { return std::make_unique<LbfgsMinimizer>(); }

}  // namespace granprobe
