// Crash safety (issue 17, docs/reliability.md): a long DEM run (assemble) and a biaxial run
// are SIGKILLed at random moments, several times in a row, each time resumed from the last
// checkpoint (or started again when none was written yet); the final files hold the same bits
// as those of an uninterrupted run. A checkpoint with a silently flipped byte is refused by
// name (checksum), and a killed run never leaves a half-written output or checkpoint.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "src/io/state_file.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

using testing::Slurp;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::vector<std::string> Words(const std::string& args) {
  std::vector<std::string> out;
  std::stringstream ss(args);
  for (std::string w; ss >> w;) out.push_back(w);
  return out;
}

pid_t Spawn(const std::string& args) {
  const std::vector<std::string> words = Words(args);
  std::fflush(stdout);  // the child must not flush the parent's buffered output
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv{const_cast<char*>(GRANPROBE_CLI)};
    for (const auto& w : words) argv.push_back(const_cast<char*>(w.c_str()));
    argv.push_back(nullptr);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execv(GRANPROBE_CLI, argv.data());
    ::_exit(127);
  }
  return pid;
}

// Waits up to `seconds`; kills the process with SIGKILL if it is still running then.
// Returns −1 when it was killed, else its exit code.
int KillAfter(pid_t pid, double seconds) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  int status = 0;
  while (Clock::now() < deadline) {
    if (::waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : -2;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL ? -1 : (WIFEXITED(status) ? WEXITSTATUS(status) : -2);
}

double TimedRun(const std::string& args) {
  const auto t0 = Clock::now();
  const pid_t pid = Spawn(args);
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << args;
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct KillReport {
  int kills = 0;
  int resumes = 0;  // restarts from a checkpoint
};

// Runs `fresh` (and `fresh + resume` once `checkpoint` exists) to completion, killing it at
// random moments in [0.1, 0.6]·`reference_seconds` `kills` times.
KillReport RunWithKills(const std::string& fresh, const std::string& resume, const std::string& checkpoint,
                        double reference_seconds, int kills, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> when(0.1, 0.6);
  KillReport rep;
  for (int attempt = 0;; ++attempt) {
    const bool from_checkpoint = fs::exists(checkpoint);
    rep.resumes += from_checkpoint && attempt > 0;
    const std::string args = from_checkpoint && attempt > 0 ? fresh + resume : fresh;
    const pid_t pid = Spawn(args);
    if (rep.kills < kills) {
      const double delay = when(rng) * reference_seconds;
      const int code = KillAfter(pid, delay);
      if (code == -1) {
        ++rep.kills;
        std::printf("  killed after %.3f s (%s)\n", delay, from_checkpoint && attempt > 0 ? "a resumed run" : "a fresh run");
        continue;
      }
      EXPECT_EQ(code, 0) << args;
      return rep;
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << args;
    return rep;
  }
}

TEST(CrashSafety, KilledDemAssemblyResumesToTheSameBits) {
  const std::string dir = testing::TempDir("crash_dem");
  const std::string opts = " --n 200 --kappa 1e3 --seed 7 --checkpoint-every 400 --quiet";
  const double t = TimedRun("assemble -o " + dir + "/ref.h5" + opts);
  std::printf("uninterrupted assembly: %.2f s\n", t);
  const State ref = ReadState(dir + "/ref.h5");
  for (std::uint64_t seed : {1, 2}) {
    const std::string out = dir + "/cut" + std::to_string(seed) + ".h5";
    const KillReport r =
        RunWithKills("assemble -o " + out + opts, " --resume " + out + ".checkpoint.h5", out + ".checkpoint.h5", t, 3, seed);
    std::printf("seed %llu: %d kills, %d resumes from a checkpoint\n", static_cast<unsigned long long>(seed), r.kills,
                r.resumes);
    EXPECT_GE(r.resumes, 1) << "no kill landed after a checkpoint: the test did not test resuming";
    const State cut = ReadState(out);
    const std::string diff = testing::DifferentBits(ref, cut);
    EXPECT_TRUE(diff.empty()) << "differ: " << diff;
    std::printf("  final step %lld vs %lld, differing fields: %s\n", static_cast<long long>(ref.step),
                static_cast<long long>(cut.step), diff.empty() ? "none" : diff.c_str());
    EXPECT_FALSE(fs::exists(out + ".checkpoint.h5"));  // removed on success
  }
}

TEST(CrashSafety, KilledBiaxialRunResumesToTheSameBits) {
  const std::string dir = testing::TempDir("crash_biaxial");
  const std::string iso = dir + "/iso.h5";
  ASSERT_EQ(testing::RunCli("assemble -o " + iso + " --n 200 --kappa 1e3 --seed 8 --quiet").exit_code, 0);
  const std::string opts = " --stops 1.2,1.5 --inertia 1e-5 --checkpoint-every 500 --quiet";
  const double t = TimedRun("biaxial " + iso + " -o " + dir + "/ref" + opts);
  std::printf("uninterrupted biaxial run: %.2f s\n", t);
  for (std::uint64_t seed : {3, 4}) {
    const std::string out = dir + "/cut" + std::to_string(seed);
    const KillReport r = RunWithKills("biaxial " + iso + " -o " + out + opts, " --resume " + out + "/checkpoint.h5",
                                      out + "/checkpoint.h5", t, 3, seed);
    std::printf("seed %llu: %d kills, %d resumes from a checkpoint\n", static_cast<unsigned long long>(seed), r.kills,
                r.resumes);
    EXPECT_GE(r.resumes, 1) << "no kill landed after a checkpoint: the test did not test resuming";
    for (const char* stop : {"/q1.20.h5", "/q1.50.h5"}) {
      const std::string diff = testing::DifferentBits(ReadState(dir + "/ref" + stop), ReadState(out + stop));
      EXPECT_TRUE(diff.empty()) << stop << " differs: " << diff;
      std::printf("  %s: differing fields: %s\n", stop, diff.empty() ? "none" : diff.c_str());
    }
    const bool same_curve = Slurp(dir + "/ref/curve.csv") == Slurp(out + "/curve.csv");
    EXPECT_TRUE(same_curve);
    std::printf("  curve.csv identical: %s\n", same_curve ? "yes" : "no");
  }
}

TEST(CrashSafety, CorruptedCheckpointIsRefusedByName) {
  const std::string dir = testing::TempDir("crash_corrupt");
  const std::string out = dir + "/iso.h5", ckpt = out + ".checkpoint.h5";
  const std::string opts = " --n 100 --kappa 1e3 --seed 9 --checkpoint-every 200 --max-steps 600 --quiet";
  const auto cut = testing::RunCli("assemble -o " + out + opts);  // budget exhausted: exit 1, checkpoint kept
  ASSERT_EQ(cut.exit_code, 1) << cut.err;
  ASSERT_TRUE(fs::exists(ckpt));
  testing::FlipByteInDataset(ckpt, "/disks/v", 40);
  const std::string before = Slurp(ckpt);
  const auto r = testing::RunCli("assemble -o " + out + opts + " --resume " + ckpt);
  std::printf("resume from a corrupted checkpoint: exit %d: %s", r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(ckpt), std::string::npos);
  EXPECT_NE(r.err.find("checksum mismatch"), std::string::npos);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(Slurp(ckpt), before);  // the evidence is left as it was
}

}  // namespace
}  // namespace granprobe
