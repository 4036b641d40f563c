// FIRE (Bitzek et al., PRL 97, 170201, 2006) in the FIRE 2.0 form of Guénolé et al.,
// Comput. Mater. Sci. 175, 109584 (2020): semi-implicit Euler with unit masses, velocity
// mixing towards the force, half-step back-off and velocity reset when P = F·v ≤ 0, and a
// speed limit (largest move per step; keeps a collapsing gas from storing kinetic energy).
// Bounds are enforced by projection (a variable that hits a bound loses its velocity).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "solvers/minimize/minimizer.h"

namespace granprobe {

namespace {

class FireMinimizer : public Minimizer {
 public:
  std::string Name() const override { return "fire"; }

  MinimizerResult Minimize(MinimizationProblem& problem, std::vector<double>& x,
                           const MinimizerOptions& options) override {
    options.Validate();
    constexpr int kDelay = 20;
    constexpr double kIncrease = 1.1, kDecrease = 0.5, kAlpha0 = 0.25, kAlphaShrink = 0.99;
    const int n = problem.Size();
    std::vector<double> lower, upper;
    problem.Bounds(lower, upper);
    const double dt_max = options.fire_dt_max, dt_min = 0.02 * dt_max;
    double dt = 0.1 * dt_max, alpha = kAlpha0;
    int positive = 0;
    std::vector<double> v(n, 0.0), g(n);
    MinimizerResult result;
    double f = problem.Evaluate(x, g);
    long evaluations = 1, steps = 0;
    auto project = [&]() {
      for (int a = 0; a < n; ++a) {
        if (x[a] < lower[a]) x[a] = lower[a], v[a] = 0;
        if (x[a] > upper[a]) x[a] = upper[a], v[a] = 0;
      }
    };
    while (!problem.Converged() && evaluations < options.max_evaluations) {
      ++steps;
      double power = 0;
      for (int a = 0; a < n; ++a) power -= g[a] * v[a];
      if (power > 0) {
        if (++positive > kDelay) {
          dt = std::min(dt * kIncrease, dt_max);
          alpha *= kAlphaShrink;
        }
      } else {
        positive = 0;
        dt = std::max(dt * kDecrease, dt_min);
        alpha = kAlpha0;
        for (int a = 0; a < n; ++a) x[a] -= 0.5 * dt * v[a];
        std::fill(v.begin(), v.end(), 0.0);
        project();
        f = problem.Evaluate(x, g);
        ++evaluations;
      }
      double vnorm = 0, fnorm = 0;
      for (int a = 0; a < n; ++a) {
        v[a] -= dt * g[a];
        vnorm += v[a] * v[a];
        fnorm += g[a] * g[a];
      }
      vnorm = std::sqrt(vnorm);
      fnorm = std::sqrt(fnorm);
      const double mix = fnorm > 0 ? alpha * vnorm / fnorm : 0.0;
      double largest = 0;
      for (int a = 0; a < n; ++a) {
        v[a] = (1 - alpha) * v[a] - mix * g[a];
        largest = std::max(largest, std::abs(dt * v[a]));
      }
      // A speed limit rather than a step limit: the velocity is scaled too, so that a long
      // run at the cap (a gas collapsing under P) does not store kinetic energy.
      if (largest > options.fire_max_step) {
        const double scale = options.fire_max_step / largest;
        for (double& va : v) va *= scale;
      }
      for (int a = 0; a < n; ++a) x[a] += dt * v[a];
      project();
      f = problem.Evaluate(x, g);
      ++evaluations;
      if (options.verbose && steps % 2000 == 0)
        std::fprintf(stderr, "  fire step %ld: f = %.15g, residual %.3g, dt = %.3g\n", steps, f,
                     problem.Residual(), dt);
    }
    result.f = f;
    result.evaluations = evaluations;
    result.iterations = steps;
    result.residual = problem.Residual();
    result.status = problem.Converged() ? MinimizerResult::Status::kConverged
                                        : MinimizerResult::Status::kNoConvergence;
    result.message = problem.Converged() ? "converged" : "evaluation budget exhausted";
    return result;
  }
};

}  // namespace

std::unique_ptr<Minimizer> MakeFireMinimizer() { return std::make_unique<FireMinimizer>(); }

}  // namespace granprobe
