#include "src/protocols/campaign_mpi.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include "src/model/error.h"

#ifdef GRANPROBE_HAVE_MPI
// The C API only (OpenMPI would otherwise pull in its deprecated C++ bindings).
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace granprobe {

bool LaunchedByMpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMI_SIZE") != nullptr ||
         std::getenv("PMIX_RANK") != nullptr;
}

#ifndef GRANPROBE_HAVE_MPI

bool BuiltWithMpi() { return false; }

MpiSession::MpiSession(bool use) {
  Require(!use, "--mpi: this granprobe was built without MPI (install libopenmpi-dev, rebuild)");
}
MpiSession::~MpiSession() = default;
void MpiSession::Finalize() {}
int MpiSession::AllreduceMax(int value) const { return value; }
int MpiSession::BroadcastFromRoot(int value) const { return value; }
void MpiSession::Abort(int) const {}

MpiScheduler::MpiScheduler(const MpiSession& session, int threads) : session_(session), threads_(threads) {}
void MpiScheduler::Run(const std::vector<int>&, const std::function<std::string(int)>&,
                       const std::function<void(int, const std::string&)>&) {
  throw InputError("--mpi: this granprobe was built without MPI");
}
std::string MpiScheduler::Describe() const { return "no MPI"; }
void ServeCampaignTasks(const MpiSession&, const Campaign&, int) {
  throw InputError("--mpi: this granprobe was built without MPI");
}

#else

namespace {

constexpr int kTagRequest = 1;  // slot → rank 0: "<slot>\n<payload of its last task or nothing>"
constexpr int kTagTask = 2;     // rank 0 → slot: {slot, task (−1: stop)}

void Nap() { std::this_thread::sleep_for(std::chrono::milliseconds(2)); }

// The task index of a serialized result ("task <index> …").
int TaskOf(const std::string& payload) { return std::atoi(payload.c_str() + 5); }

}  // namespace

bool BuiltWithMpi() { return true; }

MpiSession::MpiSession(bool use) {
  if (!use) return;
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  active_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  if (provided < MPI_THREAD_FUNNELED) {
    if (rank_ == 0) std::fprintf(stderr, "granprobe: error: the MPI library does not support threads (FUNNELED)\n");
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
}

MpiSession::~MpiSession() { Finalize(); }

void MpiSession::Finalize() {
  int finalized = 0;
  if (active_) MPI_Finalized(&finalized);
  if (active_ && !finalized) MPI_Finalize();
}

int MpiSession::AllreduceMax(int value) const {
  if (!active_) return value;
  int out = value;
  MPI_Allreduce(&value, &out, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  return out;
}

int MpiSession::BroadcastFromRoot(int value) const {
  if (!active_) return value;
  MPI_Bcast(&value, 1, MPI_INT, 0, MPI_COMM_WORLD);
  return value;
}

void MpiSession::Abort(int code) const {
  if (active_) MPI_Abort(MPI_COMM_WORLD, code);
}

MpiScheduler::MpiScheduler(const MpiSession& session, int threads)
    : session_(session), threads_(threads > 0 ? threads : 1) {}

std::string MpiScheduler::Describe() const {
  return std::to_string(session_.size()) + " ranks x " + std::to_string(threads_) + " thread" +
         (threads_ > 1 ? "s" : "");
}

void MpiScheduler::Run(const std::vector<int>& pending, const std::function<std::string(int)>& work,
                       const std::function<void(int, const std::string&)>& done) {
  std::atomic<std::size_t> next{0};
  std::mutex mutex;
  std::exception_ptr error;
  auto deliver = [&](int task, const std::string& payload) {
    std::lock_guard<std::mutex> lock(mutex);
    if (error) return;
    try {
      done(task, payload);
    } catch (...) {  // e.g. the journal cannot be written: stop handing out tasks
      error = std::current_exception();
      next = pending.size();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads_; ++t)
    pool.emplace_back([&] {
      for (std::size_t i; (i = next.fetch_add(1)) < pending.size();) deliver(pending[i], work(pending[i]));
    });
  // The main thread serves the other ranks' slots until each has been told to stop.
  const int remote_slots = (session_.size() - 1) * threads_;
  std::string buf;
  for (int stopped = 0; stopped < remote_slots;) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &flag, &st);
    if (!flag) {
      Nap();
      continue;
    }
    int count = 0;
    MPI_Get_count(&st, MPI_CHAR, &count);
    buf.assign(static_cast<std::size_t>(count), '\0');
    MPI_Recv(buf.data(), count, MPI_CHAR, st.MPI_SOURCE, kTagRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    const std::size_t eol = buf.find('\n');
    const int slot = std::atoi(buf.c_str());
    const std::string payload = eol == std::string::npos ? "" : buf.substr(eol + 1);
    if (!payload.empty()) deliver(TaskOf(payload), payload);
    const std::size_t i = next.fetch_add(1);
    int reply[2] = {slot, i < pending.size() ? pending[i] : -1};
    if (reply[1] < 0) ++stopped;
    MPI_Send(reply, 2, MPI_INT, st.MPI_SOURCE, kTagTask, MPI_COMM_WORLD);
  }
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

void ServeCampaignTasks(const MpiSession& session, const Campaign& campaign, int threads) {
  threads = threads > 0 ? threads : 1;
  struct Slot {
    int task = -2;  // −2: nothing to do yet, −1: stop
  };
  std::vector<Slot> slots(threads);
  std::mutex mutex;
  std::condition_variable cv;
  std::deque<std::pair<int, std::string>> outbox;  // (slot, payload) to send
  std::vector<std::thread> pool;
  for (int s = 0; s < threads; ++s)
    pool.emplace_back([&, s] {
      for (;;) {
        int task;
        {
          std::unique_lock<std::mutex> lock(mutex);
          cv.wait(lock, [&] { return slots[s].task != -2; });
          task = slots[s].task;
          if (task == -1) return;
          slots[s].task = -2;
        }
        std::string payload = campaign.RunTask(task);
        std::lock_guard<std::mutex> lock(mutex);
        outbox.emplace_back(s, std::move(payload));
      }
    });
  auto send = [&](int slot, const std::string& payload) {
    const std::string msg = std::to_string(slot) + "\n" + payload;
    MPI_Send(msg.data(), static_cast<int>(msg.size()), MPI_CHAR, 0, kTagRequest, MPI_COMM_WORLD);
  };
  for (int s = 0; s < threads; ++s) send(s, "");
  for (int active = threads; active > 0;) {
    bool idle = true;
    std::deque<std::pair<int, std::string>> out;
    {
      std::lock_guard<std::mutex> lock(mutex);
      out.swap(outbox);
    }
    for (const auto& [slot, payload] : out) {
      send(slot, payload);
      idle = false;
    }
    int flag = 0;
    MPI_Iprobe(0, kTagTask, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
    if (flag) {
      int reply[2];
      MPI_Recv(reply, 2, MPI_INT, 0, kTagTask, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      {
        std::lock_guard<std::mutex> lock(mutex);
        slots[reply[0]].task = reply[1];
      }
      cv.notify_all();
      if (reply[1] == -1) --active;
      idle = false;
    }
    if (idle) Nap();
  }
  for (auto& t : pool) t.join();
  (void)session;
}

#endif

}  // namespace granprobe
