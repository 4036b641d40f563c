// Local parallelism of a campaign: worker *processes* forked from the process that holds the
// campaign, each computing the tasks it is sent and returning their serialized results
// through a pipe. Processes, not threads: the serial OpenBLAS that Debian's setup installs
// (scripts/setup-deps.sh) is not safe to call from several threads at once — CHOLMOD's
// supernodal factorization then returns results that differ in the last digits from run to
// run (measured, docs/performance.md "Campaigns") — and forked workers share nothing mutable
// by construction, whatever the BLAS. Each worker owns its solvers and factorizations; the
// states are shared copy-on-write.
#pragma once
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "src/protocols/campaign.h"

namespace granprobe {

class WorkerProcesses {
 public:
  // Forks `n` workers (n ≥ 1) that run `work(task)`; call before the process starts threads.
  WorkerProcesses(int n, const std::function<std::string(int)>& work);
  ~WorkerProcesses();  // tells the workers to exit and reaps them
  WorkerProcesses(const WorkerProcesses&) = delete;
  WorkerProcesses& operator=(const WorkerProcesses&) = delete;

  int size() const { return static_cast<int>(workers_.size()); }
  bool busy(int w) const { return workers_[w].task >= 0; }
  void Send(int w, int task);  // w must be idle
  // Waits up to timeout_ms (−1: until one) for finished tasks: (task, payload) pairs, their
  // workers idle again. Throws std::runtime_error if a worker died.
  std::vector<std::pair<int, std::string>> Poll(int timeout_ms);
  // Tells the workers to exit, reaps them; peak resident set of each worker (kB).
  std::vector<long> Stop();

 private:
  struct Worker {
    int pid = -1;
    int to = -1, from = -1;  // task pipe (write end), result pipe (read end)
    int task = -1;           // running task, −1: idle
  };
  std::vector<Worker> workers_;
  std::vector<long> peak_rss_kb_;
  bool stopped_ = false;
};

// The campaign's local pool: `workers` processes (0: all cores), tasks handed out one at a
// time in the order given to whichever worker is free (dynamic scheduling).
class ProcessScheduler : public TaskScheduler {
 public:
  explicit ProcessScheduler(int workers);
  void Run(const std::vector<int>& pending, const std::function<std::string(int)>& work,
           const std::function<void(int, const std::string&)>& done) override;
  std::string Describe() const override;
  std::vector<long> WorkerPeakRssKb() const override { return peak_rss_kb_; }

 private:
  int workers_;
  std::vector<long> peak_rss_kb_;
};

}  // namespace granprobe
