// Progress on stderr for long runs: a bar with rate and ETA when stderr is a terminal,
// a log line every `log_seconds` otherwise.
#pragma once
#include <chrono>
#include <string>

namespace granprobe::cli {

class Progress {
 public:
  explicit Progress(std::string label, double log_seconds = 10.0);
  // fraction in [0, 1] (negative: unknown); `steps` counts work units for the rate; `info` is
  // a short status text (e.g. the current residual).
  void Update(double fraction, long long steps, const std::string& info);
  void Finish(const std::string& info);

 private:
  std::string label_;
  double log_seconds_;
  bool tty_;
  std::chrono::steady_clock::time_point start_, last_;
  long long first_steps_ = -1;
};

}  // namespace granprobe::cli
