// Campaigns over MPI ranks (issue 13, docs/cli.md "campaign"). Built when CMake finds MPI
// (GRANPROBE_HAVE_MPI); otherwise every function here says so.
//
// Scheduling is dynamic: rank 0's main thread serves task indices, one at a time, to every
// worker slot of every rank (its own compute threads included) and receives the serialized
// results, which it journals; rank 0 alone writes. On every rank the main thread does all the
// MPI calls (MPI_THREAD_FUNNELED) and polls with short sleeps rather than spinning in a
// blocking receive, so that R ranks × T threads use R×T cores for computing.
#pragma once
#include <string>

#include "src/protocols/campaign.h"

namespace granprobe {

bool BuiltWithMpi();
// True when this process was started by mpirun/mpiexec (OpenMPI or PMI environment).
bool LaunchedByMpirun();

// MPI_Init_thread / MPI_Finalize. Inactive (rank 0 of 1) when not `use`.
class MpiSession {
 public:
  explicit MpiSession(bool use);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  bool active() const { return active_; }
  int rank() const { return rank_; }
  int size() const { return size_; }
  int AllreduceMax(int value) const;  // value itself when inactive
  int BroadcastFromRoot(int value) const;
  // MPI_Abort of every rank when active (it does not return); the library never exits the
  // process itself: the caller (the CLI) does.
  void Abort(int code) const;
  void Finalize();  // MPI_Finalize now (idempotent; the destructor calls it otherwise)

 private:
  bool active_ = false;
  int rank_ = 0, size_ = 1;
};

// Rank 0 of an active session: serves `pending` to `threads` local compute threads and to
// `threads` slots on every other rank (which run ServeCampaignTasks).
class MpiScheduler : public TaskScheduler {
 public:
  MpiScheduler(const MpiSession& session, int threads);
  void Run(const std::vector<int>& pending, const std::function<std::string(int)>& work,
           const std::function<void(int, const std::string&)>& done) override;
  std::string Describe() const override;

 private:
  const MpiSession& session_;
  int threads_;
};

// Ranks other than 0: computes the tasks rank 0 hands out until it says stop.
void ServeCampaignTasks(const MpiSession& session, const Campaign& campaign, int threads);

}  // namespace granprobe
