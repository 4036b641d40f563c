// One small interface for the unconstrained (box-bounded) minimizers used by the enthalpy
// assembly: L-BFGS (NLopt), Ipopt with a limited-memory Hessian, and FIRE. A problem supplies
// f(x), ∇f(x), optional bounds and its own stopping test (evaluated on the last gradient), so
// every backend stops on the same physical criterion instead of its own f- or x-tolerances.
#pragma once
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace granprobe {

class MinimizationProblem {
 public:
  virtual ~MinimizationProblem() = default;
  virtual int Size() const = 0;
  // Box bounds (±infinity where free), each of length Size().
  virtual void Bounds(std::vector<double>& lower, std::vector<double>& upper) const = 0;
  // f(x) and ∇f(x) (grad has Size() entries).
  virtual double Evaluate(const std::vector<double>& x, std::vector<double>& grad) = 0;
  // True if the point of the last Evaluate meets the problem's stopping criterion.
  virtual bool Converged() const = 0;
  // The problem's residual at the last Evaluate (for reports; same units as its criterion).
  virtual double Residual() const = 0;
};

struct MinimizerOptions {
  long max_evaluations = 200000;  // f/∇f evaluations per call
  int lbfgs_memory = 10;          // correction pairs (L-BFGS and Ipopt's limited-memory Hessian)
  double fire_dt_max = 0.05;      // FIRE: largest time step (units of x/√curvature)
  double fire_max_step = 0.1;     // FIRE: largest move of any variable per step (units of x)
  bool verbose = false;           // backend progress on stderr
  void Validate() const;
};

struct MinimizerResult {
  enum class Status { kConverged, kNoConvergence, kFailure } status = Status::kFailure;
  std::string message;  // backend's termination reason
  long evaluations = 0;
  long iterations = 0;
  double f = std::numeric_limits<double>::quiet_NaN();
  double residual = std::numeric_limits<double>::quiet_NaN();  // problem.Residual() at x
};

class Minimizer {
 public:
  virtual ~Minimizer() = default;
  virtual std::string Name() const = 0;
  // Minimizes from x (in/out). On return x is the point where the problem's criterion held
  // (status kConverged) or the best point found.
  virtual MinimizerResult Minimize(MinimizationProblem& problem, std::vector<double>& x,
                                   const MinimizerOptions& options) = 0;
};

// "lbfgs" (NLopt NLOPT_LD_LBFGS), "ipopt" (limited-memory quasi-Newton interior point), "fire".
// Throws InputError naming the minimizer if unknown.
std::unique_ptr<Minimizer> MakeMinimizer(const std::string& name);

// Backends (one file each).
std::unique_ptr<Minimizer> MakeLbfgsMinimizer();
std::unique_ptr<Minimizer> MakeIpoptMinimizer();
std::unique_ptr<Minimizer> MakeFireMinimizer();

}  // namespace granprobe
