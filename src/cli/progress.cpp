#include "src/cli/progress.h"

#include <algorithm>
#include <cstdio>
#include <unistd.h>

namespace granprobe::cli {

Progress::Progress(std::string label, double log_seconds)
    : label_(std::move(label)), log_seconds_(log_seconds), tty_(::isatty(STDERR_FILENO) != 0) {
  start_ = last_ = std::chrono::steady_clock::now();
}

void Progress::Update(double fraction, long long steps, const std::string& info) {
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  if (first_steps_ < 0) first_steps_ = steps;
  if (since < (tty_ ? 0.2 : log_seconds_)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? (steps - first_steps_) / elapsed : 0.0;
  char eta[32] = "?";
  if (fraction > 0 && fraction < 1) std::snprintf(eta, sizeof eta, "%.0fs", elapsed * (1 - fraction) / fraction);
  if (tty_) {
    const int width = 30;
    const int filled = fraction >= 0 ? static_cast<int>(std::clamp(fraction, 0.0, 1.0) * width) : 0;
    std::string bar(filled, '#');
    bar.resize(width, fraction >= 0 ? '.' : '?');
    std::fprintf(stderr, "\r%s [%s] %5.1f%% %.0f steps/s ETA %s %s\033[K", label_.c_str(), bar.c_str(),
                 fraction >= 0 ? 100 * fraction : 0.0, rate, eta, info.c_str());
  } else {
    std::fprintf(stderr, "%s: %.0fs elapsed, step %lld, %.0f steps/s, %s%s ETA %s\n", label_.c_str(), elapsed,
                 steps, rate, fraction >= 0 ? (std::to_string(static_cast<int>(100 * fraction)) + "% ").c_str() : "",
                 info.c_str(), eta);
  }
  std::fflush(stderr);
}

void Progress::Finish(const std::string& info) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (tty_) std::fprintf(stderr, "\r\033[K");
  std::fprintf(stderr, "%s: done in %.1fs: %s\n", label_.c_str(), elapsed, info.c_str());
}

}  // namespace granprobe::cli
