#include "src/protocols/campaign_workers.h"

#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <stdexcept>

namespace granprobe {

namespace {

// Whole reads and writes on a pipe; false at end of file or on an error.
bool ReadAll(int fd, void* buf, std::size_t n) {
  char* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

bool WriteAll(int fd, const void* buf, std::size_t n) {
  const char* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t r = ::write(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

// The worker's loop: task indices in, "<length><payload>" out, until −1 or end of file.
[[noreturn]] void WorkerMain(int in, int out, const std::function<std::string(int)>& work) {
  for (std::int32_t task; ReadAll(in, &task, sizeof task) && task >= 0;) {
    const std::string payload = work(task);
    const std::uint64_t n = payload.size();
    if (!WriteAll(out, &n, sizeof n) || !WriteAll(out, payload.data(), payload.size())) break;
  }
  ::_exit(0);  // no atexit handlers, no flushing of the parent's buffers
}

}  // namespace

WorkerProcesses::WorkerProcesses(int n, const std::function<std::string(int)>& work) {
  std::fflush(nullptr);
  for (int w = 0; w < n; ++w) {
    int down[2], up[2];
    if (::pipe(down) != 0 || ::pipe(up) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
    const pid_t parent = ::getpid();
    const pid_t pid = ::fork();
    if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
    if (pid == 0) {
#ifdef __linux__
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // a killed campaign takes its workers with it
      if (::getppid() != parent) ::_exit(0);
#endif
      for (const Worker& o : workers_) {  // the other workers' pipe ends
        ::close(o.to);
        ::close(o.from);
      }
      ::close(down[1]);
      ::close(up[0]);
      WorkerMain(down[0], up[1], work);
    }
    ::close(down[0]);
    ::close(up[1]);
    workers_.push_back({pid, down[1], up[0], -1});
  }
}

WorkerProcesses::~WorkerProcesses() {
  if (!stopped_) Stop();
}

void WorkerProcesses::Send(int w, int task) {
  const std::int32_t t = task;
  if (!WriteAll(workers_[w].to, &t, sizeof t))
    throw std::runtime_error("campaign worker " + std::to_string(w) + " is gone (cannot send it a task)");
  workers_[w].task = task;
}

std::vector<std::pair<int, std::string>> WorkerProcesses::Poll(int timeout_ms) {
  std::vector<pollfd> fds;
  std::vector<int> which;
  for (int w = 0; w < size(); ++w)
    if (busy(w)) {
      fds.push_back({workers_[w].from, POLLIN, 0});
      which.push_back(w);
    }
  std::vector<std::pair<int, std::string>> out;
  if (fds.empty()) return out;
  int r;
  do r = ::poll(fds.data(), fds.size(), timeout_ms);
  while (r < 0 && errno == EINTR);
  for (std::size_t i = 0; i < fds.size(); ++i) {
    if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
    Worker& k = workers_[which[i]];
    std::uint64_t n = 0;
    std::string payload;
    bool ok = ReadAll(k.from, &n, sizeof n);
    if (ok) {
      payload.resize(n);
      ok = ReadAll(k.from, payload.data(), n);
    }
    if (!ok) {
      int status = 0;
      ::waitpid(k.pid, &status, 0);
      k.pid = -1;
      throw std::runtime_error("campaign worker " + std::to_string(which[i]) + " died during task " +
                               std::to_string(k.task) +
                               (WIFSIGNALED(status) ? " (signal " + std::to_string(WTERMSIG(status)) + ")" : ""));
    }
    out.emplace_back(k.task, std::move(payload));
    k.task = -1;
  }
  return out;
}

std::vector<long> WorkerProcesses::Stop() {
  stopped_ = true;
  for (Worker& k : workers_) {
    if (k.pid < 0) continue;
    const std::int32_t stop = -1;
    if (k.task >= 0) ::kill(k.pid, SIGKILL);  // abandoned mid-task (an error elsewhere)
    else WriteAll(k.to, &stop, sizeof stop);
  }
  peak_rss_kb_.clear();
  for (Worker& k : workers_) {
    ::close(k.to);
    ::close(k.from);
    if (k.pid < 0) continue;
    int status = 0;
    rusage ru{};
    while (::wait4(k.pid, &status, 0, &ru) < 0 && errno == EINTR) {}
    peak_rss_kb_.push_back(ru.ru_maxrss);
  }
  return peak_rss_kb_;
}

ProcessScheduler::ProcessScheduler(int workers) : workers_(workers > 0 ? workers : DefaultThreads()) {}

std::string ProcessScheduler::Describe() const {
  return std::to_string(workers_) + " worker process" + (workers_ > 1 ? "es" : "");
}

void ProcessScheduler::Run(const std::vector<int>& pending, const std::function<std::string(int)>& work,
                           const std::function<void(int, const std::string&)>& done) {
  if (pending.empty()) return;
  WorkerProcesses pool(static_cast<int>(std::min<std::size_t>(workers_, pending.size())), work);
  std::size_t next = 0;
  for (int w = 0; w < pool.size() && next < pending.size(); ++w) pool.Send(w, pending[next++]);
  for (std::size_t finished = 0; finished < pending.size();) {
    for (auto& [task, payload] : pool.Poll(-1)) {
      done(task, payload);
      ++finished;
    }
    for (int w = 0; w < pool.size() && next < pending.size(); ++w)
      if (!pool.busy(w)) pool.Send(w, pending[next++]);
  }
  peak_rss_kb_ = pool.Stop();
}

}  // namespace granprobe
