// Studies over MPI (issue 24 items 1-4, studies/distributed.h), on the real
// `hrsg` under the real `mpirun`: the summaries of N = 1, 2 and 3 ranks are
// byte-identical to the single process's (no mpirun) on a small seed sweep
// (2 policies x 2 seeds), a small fdi-eval grid and a small campaign; a
// campaign whose every rank is killed with SIGKILL once cell files appear,
// then resumed, ends with the bytes of an uninterrupted run; one worker rank
// killed mid-cell: Open MPI aborts the job, the cells that were running
// are named in the abort output (rank 0, on SIGTERM) and by --resume, and the resumed study has the same bytes; a resume of
// other options or beside a foreign cell file is refused naming the file.
// mpirun must exist (openmpi-bin; CI installs it): the test fails, not
// skips, without it. Short work only: 60 s scenarios, 600 s scripts on the
// reduced plant under cheap policies.
//
// campaign.csv's rss_mib column, campaign.json's rss_mib_warm and
// rss_mib_final, soak.json's rss_mib and the last line of campaign.md and
// soak.md (resident set, wall time) measure the process, not the study: they
// differ between two single-process runs too, and are masked here.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::CliResult;
using test_support::Has;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }

// mpirun as the tests use it: as root in CI containers, more ranks than the
// 2 cores (--oversubscribe), no binding (a rank's threads and rank 0's
// scheduler are not pinned to one core).
constexpr const char* kMpirunFlags = "--allow-run-as-root --oversubscribe --bind-to none";
const std::string kMpirun = std::string("mpirun ") + kMpirunFlags;

std::string Hrsg() { return Quote(HRSG_CLI_PATH); }

// The files under `dir` (relative, sorted) that are a study's summaries:
// everything but the cells, the run folders' manifest.json (the wall clock)
// and accounting.json (the ranks).
std::vector<fs::path> SummaryFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = e.path().lexically_relative(dir);
    const std::string name = rel.filename().string();
    if (name == "manifest.json" || name == "accounting.json" || name == "cells.manifest") continue;
    if (*rel.begin() == "cells") continue;
    files.push_back(rel);
  }
  std::sort(files.begin(), files.end());
  return files;
}

// `text` without what measures the process (file comment).
std::string Masked(const fs::path& name, const std::string& text) {
  const std::string n = name.filename().string();
  if (n == "campaign.csv") {  // the 12th of 13 columns
    std::istringstream is(text);
    std::string line, out;
    while (std::getline(is, line)) {
      size_t pos = 0;
      for (int k = 0; k < 11 && pos != std::string::npos; ++k) pos = line.find(',', pos) + 1;
      const size_t end = line.find(',', pos);
      out += line.substr(0, pos) + "RSS" + (end == std::string::npos ? "" : line.substr(end)) + "\n";
    }
    return out;
  }
  if (n == "campaign.json" || n == "soak.json") {
    nlohmann::ordered_json j = nlohmann::ordered_json::parse(text);
    for (const char* k : {"rss_mib_warm", "rss_mib_final", "rss_mib"}) j.erase(k);
    return j.dump(2);
  }
  if (n == "campaign.md" || n == "soak.md") return text.substr(0, text.rfind("Resident set"));
  return text;
}

void ExpectSameSummaries(const fs::path& want, const fs::path& got) {
  const std::vector<fs::path> files = SummaryFiles(want);
  ASSERT_FALSE(files.empty()) << want;
  EXPECT_EQ(SummaryFiles(got), files) << got;
  for (const auto& f : files)
    EXPECT_EQ(Masked(f, test_support::Slurp(got / f)), Masked(f, test_support::Slurp(want / f))) << got / f;
  // The cells too: each is the same bytes whichever rank ran it.
  for (const auto& e : fs::directory_iterator(want / "cells"))
    EXPECT_EQ(test_support::Slurp(got / "cells" / e.path().filename()), test_support::Slurp(e.path()))
        << e.path().filename();
}

// How often `part` occurs in `text`.
int Count(const std::string& text, const std::string& part) {
  int n = 0;
  for (size_t pos = text.find(part); pos != std::string::npos; pos = text.find(part, pos + part.size())) ++n;
  return n;
}

// The short campaign: 600 s scripts on the reduced plant, two cheap policies.
std::string CampaignArgs(long scripts, const fs::path& out) {
  return "campaign --scripts " + std::to_string(scripts) +
         " --script-s 600 --plant reduced --policies fixed:pi_paper,fixed:pi --stall-ms 0 --threads 1 --out " +
         Quote(out);
}

class MpiStudy : public ::testing::Test {
 protected:
  MpiStudy() : scratch_("hrsg_mpi_study_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    test_support::WriteFile(scratch_ / "short.toml", test_support::kShortScenarioToml);
    EXPECT_EQ(std::system("command -v mpirun >/dev/null 2>&1"), 0)
        << "mpirun is not installed (Debian: openmpi-bin, scripts/install-deps.sh)";
  }
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  CliResult Mpi(int ranks, const std::string& args) {
    return test_support::RunProgram("mpirun", std::string(kMpirunFlags) + " -n " + std::to_string(ranks) + " " + Hrsg() + " " + args,
                                    scratch_.path());
  }
  // `args` (with --out DIR appended) alone, then under mpirun -n 1, 2, 3:
  // the same summaries each time.
  void ExpectSameForOneTwoThreeRanks(const std::string& args, const std::string& tag = "") {
    const fs::path alone = scratch_ / (tag + "alone");
    const CliResult a = Run(args + " --quiet --out " + Quote(alone));
    ASSERT_EQ(a.exit_code, 0) << a.err;
    for (int n : {1, 2, 3}) {
      const fs::path out = scratch_ / (tag + "n" + std::to_string(n));
      const CliResult m = Mpi(n, args + " --threads 1 --out " + Quote(out));
      ASSERT_EQ(m.exit_code, 0) << "mpirun -n " << n << ": " << m.err;
      ExpectSameSummaries(alone, out);
      // Rank 0 prints the result once; the workers are silent (the text
      // itself holds wall times and resident sets).
      EXPECT_EQ(Count(m.out, "wrote "), Count(a.out, "wrote ")) << "mpirun -n " << n << ":\n" << m.out;
      EXPECT_EQ(Count(m.out, "\n"), Count(a.out, "\n")) << "mpirun -n " << n << ":\n" << m.out;
      // The accounting names every rank.
      const nlohmann::json acc = nlohmann::json::parse(test_support::Slurp(out / "accounting.json"));
      EXPECT_EQ(acc.at("ranks"), n);
      EXPECT_EQ(acc.at("busy_s").size(), static_cast<size_t>(n));
      EXPECT_TRUE(Has(m.err, std::to_string(n) + (n == 1 ? " rank x" : " ranks x"))) << m.err;
    }
  }
  test_support::ScratchDir scratch_;
};

TEST_F(MpiStudy, SeedSweepSummariesAreByteIdenticalForOneTwoAndThreeRanks) {
  ExpectSameForOneTwoThreeRanks("compare " + Quote(scratch_ / "short.toml") +
                                " --policies fixed:pi_paper,fixed:pi --seeds 1-2 --plant reduced --no-report");
}

TEST_F(MpiStudy, FdiEvalSummariesAreByteIdenticalForOneTwoAndThreeRanks) {
  ExpectSameForOneTwoThreeRanks(
      "fdi-eval --sizes 0.1,0.4 --onsets steady --profiles step --fault-free-days 0.01 --onset-s 300 "
      "--plant reduced --policy fixed:pi_paper --no-figure");
}

TEST_F(MpiStudy, CampaignAndSoakSummariesAreByteIdenticalForOneTwoAndThreeRanks) {
  ExpectSameForOneTwoThreeRanks(
      "campaign --scripts 5 --script-s 600 --plant reduced --policies fixed:pi_paper,fixed:pi --stall-ms 0",
      "campaign_");
  ExpectSameForOneTwoThreeRanks("soak --days 0.02 --plant reduced --policy fixed:pi_paper", "soak_");
}

// Starts `cmd` (shell text) in its own process group; returns its pid.
pid_t Spawn(const std::string& cmd) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);
    ::execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::setpgid(pid, pid);
  return pid;
}

// Waits (a bound on how long a broken build may hang the test, not a
// timing assertion) until DIR/cells holds `n` cell files; true if it did.
bool WaitForCells(const fs::path& dir, int n) {
  for (int i = 0; i < 6000; ++i) {
    int count = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir / "cells", ec))
      if (e.path().extension() == ".json") ++count;
    if (count >= n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// The pid of the hrsg process of rank `rank` among mpirun's children.
pid_t RankPid(pid_t mpirun, int rank) {
  for (int i = 0; i < 500; ++i) {
    for (const auto& e : fs::directory_iterator("/proc")) {
      const std::string name = e.path().filename().string();
      if (name.find_first_not_of("0123456789") != std::string::npos) continue;
      std::ifstream stat(e.path() / "stat");
      std::string line;
      std::getline(stat, line);
      const size_t close = line.rfind(')');
      if (close == std::string::npos) continue;
      std::istringstream is(line.substr(close + 2));
      char state = 0;
      pid_t ppid = 0;
      is >> state >> ppid;
      if (ppid != mpirun) continue;
      std::ifstream env(e.path() / "environ", std::ios::binary);
      std::string var;
      while (std::getline(env, var, '\0'))
        if (var == "OMPI_COMM_WORLD_RANK=" + std::to_string(rank)) return static_cast<pid_t>(std::stol(name));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

TEST_F(MpiStudy, EveryRankKilledThenResumeGivesTheBytesOfAnUninterruptedRun) {
  const fs::path whole = scratch_ / "whole", killed = scratch_ / "killed";
  const CliResult w = Run(CampaignArgs(30, whole) + " --quiet");
  ASSERT_EQ(w.exit_code, 0) << w.err;
  const pid_t pid = Spawn(kMpirun + " -n 3 " + Hrsg() + " " + CampaignArgs(30, killed) +
                          " >/dev/null 2>&1");
  ASSERT_GT(pid, 0);
  const bool seen = WaitForCells(killed, 2);
  ::kill(-pid, SIGKILL);  // mpirun and every rank at once
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(seen) << "no cell file appeared";
  ASSERT_FALSE(fs::exists(killed / "campaign.json")) << "the campaign ended before the kill";
  ASSERT_TRUE(fs::exists(killed / "cells.running"));
  const CliResult r = Mpi(2, CampaignArgs(30, killed) + " --resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.err, "running when the study stopped and")) << r.err;
  ExpectSameSummaries(whole, killed);
  EXPECT_FALSE(fs::exists(killed / "cells.running"));
  const nlohmann::json acc = nlohmann::json::parse(test_support::Slurp(killed / "accounting.json"));
  EXPECT_GE(acc.at("cells_resumed").get<long>(), 2);
  EXPECT_EQ(acc.at("cells_resumed").get<long>() + acc.at("cells_run").get<long>(), 30);
}

TEST_F(MpiStudy, AWorkerKilledMidCellLosesOnlyItsCellsWhichResumeNamesAndRuns) {
  const fs::path whole = scratch_ / "whole", out = scratch_ / "w";
  const CliResult w = Run(CampaignArgs(30, whole) + " --quiet");
  ASSERT_EQ(w.exit_code, 0) << w.err;
  // Open MPI ends the other ranks with SIGTERM, then SIGKILL after
  // odls_base_sigkill_timeout (1 s by default): on a loaded machine rank 0's
  // message was not always forwarded within it. 10 s gives it the time.
  const pid_t pid = Spawn(kMpirun + " --mca odls_base_sigkill_timeout 10 -n 3 " + Hrsg() + " " +
                          CampaignArgs(30, out) + " >" +
                          Quote(scratch_ / "killed_out.txt") + " 2>" + Quote(scratch_ / "killed_err.txt"));
  ASSERT_GT(pid, 0);
  const bool seen = WaitForCells(out, 2);
  const pid_t rank2 = RankPid(pid, 2);
  if (rank2 > 0) ::kill(rank2, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);  // Open MPI aborts the job
  ASSERT_TRUE(seen) << "no cell file appeared";
  ASSERT_GT(rank2, 0) << "rank 2 not found";
  ASSERT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the job did not notice the lost rank";
  ASSERT_FALSE(fs::exists(out / "campaign.json"));
  // What was running when the job ended, rank 2's cell among it.
  const std::string running = test_support::Slurp(out / "cells.running");
  EXPECT_TRUE(Has(running, " 2\n")) << running;
  // Open MPI ends the other ranks with SIGTERM: rank 0 names the lost cells
  // in the job's abort output.
  const std::string abort_err = test_support::Slurp(scratch_ / "killed_err.txt");
  EXPECT_TRUE(Has(abort_err, "campaign: stopped with ")) << abort_err;
  const CliResult r = Mpi(2, CampaignArgs(30, out) + " --resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream is(running);
  std::string stem;
  int rank = 0;
  while (is >> stem >> rank) {
    EXPECT_TRUE(Has(r.err, stem + " (rank " + std::to_string(rank) + ")")) << r.err;
    EXPECT_TRUE(Has(abort_err, stem + " (rank " + std::to_string(rank) + ")")) << abort_err;
  }
  ExpectSameSummaries(whole, out);
}

TEST_F(MpiStudy, ACommandThatIsNotAStudyIsRefusedUnderMpirunBeforeItWritesAnything) {
  const fs::path out = scratch_ / "run_under_mpi";
  const CliResult r = Mpi(2, "run " + Quote(scratch_ / "short.toml") + " --no-report --quiet --out " + Quote(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(Count(r.err, "hrsg run: runs in one process"), 1) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(MpiStudy, AResumeOfOtherOptionsOrBesideAForeignCellIsRefusedNamingTheFile) {
  const fs::path out = scratch_ / "camp";
  ASSERT_EQ(Run(CampaignArgs(2, out) + " --quiet").exit_code, 0);
  const CliResult other = Run(CampaignArgs(3, out) + " --quiet --resume");
  EXPECT_NE(other.exit_code, 0);
  EXPECT_TRUE(Has(other.err, (out / "cells.manifest").string())) << other.err;
  EXPECT_TRUE(Has(other.err, "config_sha256")) << other.err;
  test_support::WriteFile(out / "cells" / "script_9.json", "{}\n");
  const CliResult foreign = Run(CampaignArgs(2, out) + " --quiet --resume");
  EXPECT_NE(foreign.exit_code, 0);
  EXPECT_TRUE(Has(foreign.err, (out / "cells" / "script_9.json").string() + " is not a cell of this study"))
      << foreign.err;
  fs::remove(out / "cells" / "script_9.json");
  // Nothing to resume where no study ran.
  const CliResult none = Run(CampaignArgs(2, scratch_ / "empty") + " --quiet --resume");
  EXPECT_NE(none.exit_code, 0);
  EXPECT_TRUE(Has(none.err, "cells.manifest")) << none.err;
  // A complete study resumed runs nothing and writes the same summaries.
  const std::string before = test_support::Slurp(out / "campaign.csv");
  const CliResult again = Run(CampaignArgs(2, out) + " --resume");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_TRUE(Has(again.err, "0 cells run, 2 resumed")) << again.err;
  EXPECT_EQ(Masked("campaign.csv", test_support::Slurp(out / "campaign.csv")), Masked("campaign.csv", before));
}

}  // namespace
}  // namespace hrsg::apps
