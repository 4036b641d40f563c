// Probe campaigns (issue 13): the tables do not depend on the thread count or the number of
// MPI ranks; a campaign SIGKILLed in the middle and re-run ends with the same files as one
// never interrupted; a changed option refuses to resume; bad input exits 2 and writes nothing.
// States: the probe fixture's two stops (300 disks, κ = 10³), a few directions, 3 amplitudes.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "src/io/probe_table.h"
#include "src/io/state_file.h"
#include "src/model/error.h"
#include "src/protocols/campaign.h"
#include "src/protocols/campaign_journal.h"
#include "src/protocols/campaign_mpi.h"
#include "tests/probe_fixture.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

using testing::Slurp;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// probes.csv without its last column (`seconds`, the measured wall time of each row: the one
// field that differs between runs).
std::string WithoutSeconds(const std::string& path) {
  std::istringstream in(Slurp(path));
  std::string out;
  for (std::string line; std::getline(in, line);) out += line.substr(0, line.rfind(',')) + "\n";
  return out;
}

// campaign.json without what differs between runs (timings, thread and rank counts, resumes).
nlohmann::json Deterministic(const std::string& path) {
  nlohmann::json j = nlohmann::json::parse(Slurp(path));
  j.erase("run");
  for (auto& s : j["states"]) s.erase("seconds");
  return j;
}

// The two fixture stops written as files in `dir`: q12.h5, q14.h5.
std::vector<std::string> WriteFixtureStates(const std::string& dir) {
  std::vector<std::string> out;
  for (double r : {1.2, 1.4}) {
    const std::string path = dir + (r == 1.2 ? "/q12.h5" : "/q14.h5");
    WriteState(testing::ProbeTestState(r), path);
    out.push_back(path);
  }
  return out;
}

// Asserts that folder `b` holds the same campaign as `a`.
void ExpectSameCampaign(const std::string& a, const std::string& b, const std::vector<std::string>& tables) {
  for (const std::string& t : tables) {
    const bool probes = t.rfind("probes", 0) == 0;
    const std::string x = probes ? WithoutSeconds(a + "/" + t) : Slurp(a + "/" + t);
    const std::string y = probes ? WithoutSeconds(b + "/" + t) : Slurp(b + "/" + t);
    EXPECT_GT(x.size(), 100u) << a << "/" << t;
    EXPECT_TRUE(x == y) << t << " differs between " << a << " and " << b;
  }
  EXPECT_EQ(Deterministic(a + "/campaign.json"), Deterministic(b + "/campaign.json")) << a << " vs " << b;
}

pid_t Spawn(const std::string& args) {
  std::vector<std::string> words;
  std::stringstream ss(args);
  for (std::string w; ss >> w;) words.push_back(w);
  std::fflush(stdout);
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv{const_cast<char*>(GRANPROBE_CLI)};
    for (auto& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execv(GRANPROBE_CLI, argv.data());
    ::_exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The number of task records in a journal.
int JournalTasks(const std::string& folder) {
  if (!fs::exists(folder + "/journal")) return 0;
  int n = 0;
  ScanJournal(folder + "/journal", [&n](const std::string&, const JournalSpan&) { ++n; });
  return n;
}

// The campaign folder is the analysis's input: a campaign given a state by a path relative
// to the working directory records it so that `granprobe analyze FOLDER` finds it.
TEST(Campaign, AnalyzeReadsTheCampaignFolder) {
  const std::string dir = testing::TempDir("campaign_analyze");
  const std::vector<std::string> st = WriteFixtureStates(dir);
  const std::string relative = std::filesystem::relative(st[1]).string();
  ASSERT_FALSE(std::filesystem::path(relative).is_absolute());
  const auto r = testing::RunCli("campaign " + relative + " --sets inplane,shear --amplitudes 1:3 --quiet -o " + dir + "/c");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(Slurp(dir + "/c/campaign.json"));
  EXPECT_TRUE(std::filesystem::path(j["states"][0]["path"].get<std::string>()).is_absolute());
  const auto a = testing::RunCli("analyze " + dir + "/c --no-figures --json -o " + dir + "/a");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const nlohmann::json an = nlohmann::json::parse(Slurp(dir + "/a/analysis.json"));
  ASSERT_EQ(an["points"].size(), 1u);
  std::printf("  analysis of the campaign: %s\n", an["points"][0].dump().substr(0, 200).c_str());
}

TEST(Campaign, ThreadCountsAndMpiRanksGiveIdenticalTables) {
  const std::string dir = testing::TempDir("campaign_threads");
  const std::vector<std::string> st = WriteFixtureStates(dir);
  const std::string common = st[0] + " " + st[1] + " --sets shear,neutral,inplane --amplitudes 1:3 --quiet";
  const std::vector<std::string> tables{"probes.csv", "sliding.csv"};
  for (int threads : {1, 2, 3}) {
    const std::string out = dir + "/t" + std::to_string(threads);
    const auto t0 = Clock::now();
    const auto r = testing::RunCli("campaign " + common + " --threads " + std::to_string(threads) + " -o " + out);
    std::printf("%d threads: exit %d, %.2f s\n", threads, r.exit_code,
                std::chrono::duration<double>(Clock::now() - t0).count());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    if (threads > 1) ExpectSameCampaign(dir + "/t1", out, tables);
  }
  // Directions are numbered across the sets within a state: shear 0–1, neutral 2–3, inplane 4–15.
  const std::vector<ProbeRecord> rows = ReadProbeTable(dir + "/t1/probes.csv");
  ASSERT_EQ(rows.size(), 2u * 16 * 3);
  EXPECT_EQ(rows.front().state, "q12");
  EXPECT_EQ(rows.front().label, "shear+");
  EXPECT_EQ(rows[2 * 3].label, "neutral+");
  EXPECT_EQ(rows[4 * 3].direction, 4);
  EXPECT_EQ(rows.back().state, "q14");
  EXPECT_EQ(rows.back().direction, 15);
  for (const ProbeRecord& p : rows) EXPECT_EQ(p.status, "converged") << p.state << " " << p.label << " k=" << p.k;
  const nlohmann::json j = nlohmann::json::parse(Slurp(dir + "/t1/campaign.json"));
  EXPECT_EQ(j["states"][1]["id"], "q14");
  EXPECT_EQ(j["states"][1]["path"], st[1]);
  EXPECT_EQ(j["sets"][2]["first_direction"], 4);

#ifdef GRANPROBE_HAVE_MPI
  // Under `make sanitize` the ranks' leak check is off: OpenMPI leaves its own allocations
  // (in components it has dlopened and closed, which LeakSanitizer cannot name or suppress)
  // at MPI_Finalize. Address and undefined-behaviour checks stay on; the one-process runs
  // above check the campaign's own memory.
  const std::string mpiexec = std::string(GRANPROBE_MPIEXEC) + " --allow-run-as-root --oversubscribe" +
                              (std::getenv("ASAN_OPTIONS") ? " -x ASAN_OPTIONS=detect_leaks=0:abort_on_error=1" : "");
  for (int ranks : {1, 2}) {
    const std::string out = dir + "/mpi" + std::to_string(ranks);
    const std::string cmd = mpiexec + " -np " +
                            std::to_string(ranks) + " " + GRANPROBE_CLI + " campaign " + common + " -o " + out +
                            " > " + out + ".log 2>&1";
    const auto t0 = Clock::now();
    const int code = std::system(cmd.c_str());
    std::printf("%d MPI ranks: exit %d, %.2f s\n", ranks, code, std::chrono::duration<double>(Clock::now() - t0).count());
    ASSERT_EQ(code, 0) << Slurp(out + ".log");
    ExpectSameCampaign(dir + "/t1", out, tables);
    EXPECT_EQ(nlohmann::json::parse(Slurp(out + "/campaign.json"))["run"]["ranks"], ranks);
  }
  // Bad input under MPI: every rank checks, one message, exit 2, nothing written.
  const std::string bad = dir + "/mpibad";
  const int code = std::system((mpiexec + " -np 2 " +
                                GRANPROBE_CLI + " campaign " + st[0] + " --sets shear,sideways -o " + bad + " > " +
                                bad + ".log 2>&1").c_str());
  const std::string log = Slurp(bad + ".log");
  std::printf("bad input on 2 ranks: exit %d: %s", WEXITSTATUS(code), log.substr(0, log.find('\n') + 1).c_str());
  EXPECT_EQ(WEXITSTATUS(code), 2) << log;
  EXPECT_EQ(log.find("granprobe: error:"), log.rfind("granprobe: error:")) << "one message: " << log;
  EXPECT_NE(log.find("unknown probe set 'sideways'"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(bad));
#else
  std::printf("built without MPI: the MPI runs are not tested\n");
#endif
}

TEST(Campaign, BothEnginesWriteTheCrossValidation) {
  const std::string dir = testing::TempDir("campaign_both");
  WriteState(testing::ProbeTestState(1.2), dir + "/q12.h5");
  const auto r = testing::RunCli("campaign " + dir + "/q12.h5 --sets shear --engine both --amplitudes 1:2 --quiet -o " +
                                 dir + "/out");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto qs = ReadProbeTable(dir + "/out/probes.csv");
  const auto dem = ReadProbeTable(dir + "/out/probes_dem.csv");
  ASSERT_EQ(qs.size(), 4u);
  ASSERT_EQ(dem.size(), 4u);
  EXPECT_EQ(qs[0].solver, "quasistatic");
  EXPECT_EQ(dem[0].solver, "dem");
  EXPECT_TRUE(fs::exists(dir + "/out/sliding_dem.csv"));
  std::istringstream in(Slurp(dir + "/out/crossval.csv"));
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.substr(0, 22), "state,direction,label,");
  int n = 0;
  for (; std::getline(in, line); ++n) {
    // ddeps1 (column 14) is the DEM strain less the quasistatic one.
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 20u) << line;
    const double d1 = std::stod(f[13]), qs1 = std::stod(f[7]), dem1 = std::stod(f[10]);
    EXPECT_NEAR(d1, dem1 - qs1, 1e-5 * std::abs(qs1) + 1e-12) << line;
    // The two engines agree on the shear strain to a few per cent at these amplitudes.
    const double rel = std::stod(f[16]);
    std::printf("crossval %s k=%s: rel_deps %.3g\n", f[2].c_str(), f[4].c_str(), rel);
    EXPECT_LT(rel, 0.1) << line;
  }
  EXPECT_EQ(n, 4);
}

TEST(Campaign, KilledCampaignResumesToTheSameFilesAndRefusesChangedOptions) {
  const std::string dir = testing::TempDir("campaign_kill");
  const std::vector<std::string> st = WriteFixtureStates(dir);
  const std::string args = "campaign " + st[0] + " " + st[1] + " --sets inplane --amplitudes 1:3 --threads 2 --quiet";
  const auto t0 = Clock::now();
  ASSERT_EQ(Wait(Spawn(args + " -o " + dir + "/ref")), 0);
  const double t_ref = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("uninterrupted: %.2f s\n", t_ref);

  // Kill when the journal holds a third of the tasks (24 in all), then re-run to the end.
  const std::string cut = dir + "/cut";
  const pid_t pid = Spawn(args + " -o " + cut);
  const auto deadline = Clock::now() + std::chrono::duration<double>(10 * t_ref + 10);
  while (JournalTasks(cut) < 8 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the campaign ended before it could be killed";
  const int journaled = JournalTasks(cut);
  std::printf("killed with %d of 24 tasks journaled\n", journaled);
  ASSERT_GE(journaled, 8);
  ASSERT_LT(journaled, 24);
  EXPECT_FALSE(fs::exists(cut + "/campaign.json"));
  const auto r = testing::RunCli(args + " -o " + cut + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["n_resumed"], journaled);
  ExpectSameCampaign(dir + "/ref", cut, {"probes.csv", "sliding.csv"});

  // A changed option (or state) refuses to resume, naming it; nothing is touched.
  const std::string journal = Slurp(cut + "/journal"), summary = Slurp(cut + "/campaign.json");
  const auto changed = testing::RunCli("campaign " + st[0] + " " + st[1] +
                                       " --sets inplane --amplitudes 1:4 --quiet -o " + cut);
  std::printf("changed amplitudes: exit %d: %s", changed.exit_code, changed.err.c_str());
  EXPECT_EQ(changed.exit_code, 2);
  EXPECT_NE(changed.err.find("amplitudes: 1,2,3 in the journal, 1,2,3,4 now"), std::string::npos);
  const auto fewer = testing::RunCli("campaign " + st[0] + " --sets inplane --amplitudes 1:3 --quiet -o " + cut);
  EXPECT_EQ(fewer.exit_code, 2);
  EXPECT_NE(fewer.err.find("states: q12,q14 in the journal, q12 now"), std::string::npos) << fewer.err;
  EXPECT_EQ(Slurp(cut + "/journal"), journal);
  EXPECT_EQ(Slurp(cut + "/campaign.json"), summary);
}

TEST(Campaign, BadInputExitsTwoAndWritesNothing) {
  const std::string dir = testing::TempDir("campaign_bad");
  const std::vector<std::string> st = WriteFixtureStates(dir);
  // A state out of equilibrium: every fifth disk moved by 10⁻⁴ of the cell width.
  State moved = testing::ProbeTestState(1.2);
  for (std::size_t i = 0; i < moved.s.size(); i += 5) moved.s[i][0] += 1e-4;
  WriteState(moved, dir + "/moved.h5");
  // Another parameter set: μ = 0.5.
  State other = testing::ProbeTestState(1.4);
  other.params.mu = 0.5;
  WriteState(other, dir + "/mu05.h5");
  std::ofstream(dir + "/plain.txt") << "a file, not a folder\n";
  struct Case {
    std::string args, expect;
  };
  const std::string out = dir + "/out";
  const std::vector<Case> cases{
      {st[0] + " " + dir + "/moved.h5 --sets shear -o " + out, "moved.h5: state moved is not in equilibrium"},
      // The campaign has no --polish: its advice names what to run, or change, instead.
      {st[0] + " " + dir + "/moved.h5 --sets shear -o " + out, "(equilibrate it first: granprobe equilibrate)"},
      {st[0] + " --sets shear --tol 1e-15 -o " + out, "the rounding floor of its stored positions, which "
                                                      "equilibrating again may not lower: use a --tol above its residual)"},
      {st[0] + " " + dir + "/mu05.h5 --sets shear -o " + out, "have different parameters (mu 0.3 vs 0.5)"},
      {st[0] + " --sets shear -o " + dir + "/plain.txt/out", "plain.txt"},
      {st[0] + " --sets inplane,sideways -o " + out, "unknown probe set 'sideways'"},
      {st[0] + " " + st[0] + " --sets shear -o " + out, "same id 'q12'"},
      {st[0] + " --sets shear --engine both,dem -o " + out, "--engine both,dem: unknown engine"},
  };
  for (const Case& c : cases) {
    const auto r = testing::RunCli("campaign " + c.args);
    std::printf("exit %d: %s", r.exit_code, r.err.c_str());
    EXPECT_EQ(r.exit_code, 2) << c.args;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("--polish"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line: " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.args;
    EXPECT_FALSE(fs::exists(dir + "/plain.txt/out"));
  }
  // Mixed parameters are accepted when asked for (the μ = 0.5 state is in equilibrium: its
  // contact forces are unchanged and μ only widens the Coulomb cone).
  const auto mixed = testing::RunCli("campaign " + st[0] + " " + dir + "/mu05.h5 --sets shear --amplitudes 1 "
                                     "--mixed-parameters --quiet -o " + out);
  EXPECT_EQ(mixed.exit_code, 0) << mixed.err;
  EXPECT_TRUE(fs::exists(out + "/campaign.json"));
}

// The writer keeps the tasks' sliding rows on disk (SlidingSpill): added in any order, read
// back in the plan's order as the table's lines, a task added again counting once with its
// later rows, the scratch file gone with the spill.
TEST(Campaign, SlidingSpillGivesBackEachTasksLines) {
  const std::string path = testing::TempDir("campaign_spill") + "/sliding.spill.tmp";
  auto rows = [](int task, int n) {
    std::vector<SlidingRecord> out;
    for (int c = 0; c < n; ++c)
      out.push_back({"q1." + std::to_string(task), task, 1.0 + c, c, c + 7, 10.0 / 3 * c, -1.25e-7 * task, 0.1 * c});
    return out;
  };
  std::ostringstream want, got;
  want.precision(17);
  got.precision(17);
  {
    SlidingSpill spill(path, 4);
    spill.Add(2, rows(2, 3));
    spill.Add(0, rows(0, 2));
    spill.Add(3, rows(3, 0));
    spill.Add(1, rows(1, 5));
    spill.Add(0, rows(0, 4));  // again: the later rows
    EXPECT_TRUE(std::filesystem::exists(path));
    for (int t = 0; t < 4; ++t) {
      WriteSlidingRows(want, rows(t, t == 0 ? 4 : t == 1 ? 5 : t == 2 ? 3 : 0));
      spill.CopyTo(got, t);
    }
  }
  EXPECT_EQ(got.str(), want.str());
  EXPECT_NE(got.str().find("q1.1,1,5,4,11,13.333333333333334,-1.2499999999999999e-07,0.40000000000000002\n"), std::string::npos)
      << got.str();
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Campaign, TaskRecordsRoundTripExactlyAndATornJournalTailIsDropped) {
  CampaignTaskResult r;
  r.task = 17;
  r.seconds = 0.1 + 0.2;
  ProbeRecord p;
  p.state = "q12";
  p.direction = 3;
  p.label = "a030";
  p.alpha = 30;
  p.k = 2;
  p.dsig = Vec3(1.0 / 3.0, -2e-300, std::nan(""));
  p.deps = Vec3(-std::nan(""), 1e-17, 3.0);
  p.deps_e = Vec3(std::sqrt(2.0), std::numbers::pi, -0.0);
  p.deps_p = Vec3(1, 2, 3);
  p.solver = "quasistatic";
  p.status = "converged";
  p.iterations = 12;
  p.residual = 3.5e-12;
  p.n_sliding = 4;
  p.seconds = 0.125;
  r.result.records = {p, p};
  r.result.sliding.push_back({"q12", 3, 2, 10, 11, 45.5, -1.25e-7, 0.75});
  r.result.failed = true;
  r.result.failure = "unstable: amplitude 3: negative curvature";
  r.result.warnings = {"direction 3 (a030): something, with a comma"};
  const std::string text = SerializeTaskResult(r);
  const CampaignTaskResult back = ParseTaskResult(text);
  EXPECT_EQ(SerializeTaskResult(back), text);
  EXPECT_EQ(back.task, 17);
  EXPECT_EQ(back.seconds, r.seconds);
  EXPECT_EQ(back.result.records[1].dsig[0], p.dsig[0]);
  EXPECT_EQ(back.result.records[1].dsig[1], p.dsig[1]);
  EXPECT_TRUE(std::isnan(back.result.records[1].dsig[2]));
  EXPECT_TRUE(std::signbit(back.result.records[1].deps_e[2]));
  EXPECT_EQ(back.result.sliding[0].slip, -1.25e-7);
  EXPECT_EQ(back.result.warnings, r.result.warnings);
  EXPECT_EQ(back.result.failure, r.result.failure);

  const std::string dir = testing::TempDir("campaign_journal");
  const std::string path = dir + "/journal";
  const nlohmann::json fp = {{"format", "granprobe-campaign-journal"}, {"states", nlohmann::json::array()}};
  {
    JournalWriter w(path, fp, 0, 0);
    w.Append(text);
    w.Append(text + "more");
  }
  const std::string whole = Slurp(path);
  // A run killed while appending: the last record is cut short.
  std::ofstream(path, std::ios::binary | std::ios::trunc) << whole.substr(0, whole.size() - 3);
  // Scanned one record at a time (a resume keeps only the spans), each read again by its span.
  auto scan = [&path](std::vector<std::string>* bodies, std::vector<JournalSpan>* spans) {
    return ScanJournal(path, [&](const std::string& body, const JournalSpan& span) {
      bodies->push_back(body);
      spans->push_back(span);
    });
  };
  std::vector<std::string> bodies;
  std::vector<JournalSpan> spans;
  const JournalContents jc = scan(&bodies, &spans);
  ASSERT_EQ(bodies.size(), 1u);
  EXPECT_EQ(bodies[0], text);
  EXPECT_EQ(jc.fingerprint, fp);
  EXPECT_LT(jc.valid_bytes, jc.file_bytes);
  {
    JournalWriter w(path, fp, jc.valid_bytes, jc.file_bytes);  // cuts the torn tail, appends after it
    w.Append(text);
  }
  bodies.clear();
  spans.clear();
  const JournalContents again = scan(&bodies, &spans);
  EXPECT_EQ(bodies, (std::vector<std::string>{text, text}));
  EXPECT_EQ(again.valid_bytes, again.file_bytes);
  EXPECT_EQ(again.fingerprint, fp);
  EXPECT_TRUE(FingerprintChanges(fp, fp).empty());
  ASSERT_EQ(spans.size(), 2u);
  EXPECT_EQ(spans[1].offset + spans[1].bytes, again.valid_bytes);
  for (std::size_t r = 0; r < spans.size(); ++r) EXPECT_EQ(ReadJournalRecord(path, spans[r]), bodies[r]);
  // A record changed after the scan is refused, naming its place.
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(static_cast<std::streamoff>(spans[1].offset + spans[1].bytes - 2));
    f.put('#');
  }
  try {
    ReadJournalRecord(path, spans[1]);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("changed since it was read"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace granprobe
