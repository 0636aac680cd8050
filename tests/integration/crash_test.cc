// T31, crash consistency: `hrsg run` as a child process, SIGKILLed at seeded
// random instants (a seeded fraction of the run's expected duration). After every kill, each log file the run left (the
// committed NAME or NAME.partial) is an exact byte prefix of an uninterrupted
// run's file: it parses up to at most a final partial record, no record is
// missing or altered before it (records lost beyond the final partial one =
// 0), and manifest.json is absent or complete. Runs: HRSG_CRASH_RUNS (default
// 24; 500 by the documented command in docs/logging.md).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>

#include "supervisor/log_reader.h"
#include "tests/support/files.h"

#ifndef HRSG_CLI_PATH
#error "HRSG_CLI_PATH must name the hrsg executable (tests/integration/CMakeLists.txt)"
#endif

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

using ::hrsg::test_support::Slurp;

pid_t Spawn(const fs::path& scenario, const fs::path& out) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execl(HRSG_CLI_PATH, "hrsg", "run", scenario.c_str(), "--plant", "reduced", "--out", out.c_str(), "--no-report",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}

fs::path LogOf(const fs::path& dir, const std::string& name) {
  if (fs::exists(dir / name)) return dir / name;
  return dir / (name + ".partial");
}

TEST(CrashConsistency, KilledRunsLeaveLogsThatAreExactPrefixesOfACompleteRun) {
  const fs::path root = fs::temp_directory_path() / ("hrsg_crash_test_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  std::string text = Slurp(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "leak_step.toml");
  text.replace(text.find("duration_s = 4000.0"), 19, "duration_s = 3000.0");
  const fs::path scenario = root / "crash.toml";
  std::ofstream(scenario) << text;

  // The reference: one uninterrupted run.
  const auto t0 = std::chrono::steady_clock::now();
  const int ref_status = Wait(Spawn(scenario, root / "ref"));
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(WIFEXITED(ref_status) && WEXITSTATUS(ref_status) == 0) << "the reference run failed";
  const std::string ref_ts = Slurp(root / "ref" / "timeseries.csv"), ref_ev = Slurp(root / "ref" / "events.csv");
  const std::string ref_manifest = Slurp(root / "ref" / "manifest.json");
  ASSERT_GT(ref_ts.size(), 1000u);

  int runs = 24;
  if (const char* env = std::getenv("HRSG_CRASH_RUNS")) runs = std::atoi(env);
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // Kill instants: a seeded fraction of the expected run time. The estimate
  // starts at the reference's wall time and shrinks whenever a run finishes
  // before its kill, so a loaded machine does not turn the test into
  // complete runs only.
  double expected_s = wall_s;
  int killed = 0, completed = 0, unparseable = 0, with_tail = 0;
  std::uint64_t lost_inside = 0, records_seen = 0;
  for (int i = 0; i < runs; ++i) {
    std::string run_name = "k";
    run_name += std::to_string(i);
    const fs::path out = root / run_name;
    const double delay = 1.1 * expected_s * unit(rng);
    const pid_t pid = Spawn(scenario, out);
    std::this_thread::sleep_for(std::chrono::duration<double>(delay));
    ::kill(pid, SIGKILL);
    const int st = Wait(pid);
    if (WIFSIGNALED(st)) {
      ++killed;
    } else {
      ++completed;
      expected_s = std::min(expected_s, delay);
    }
    std::ostringstream trace;
    trace << "run " << i << " killed after " << delay << " s";
    SCOPED_TRACE(trace.str());
    for (const auto& [name, ref] : {std::pair<std::string, const std::string*>{"timeseries.csv", &ref_ts},
                                    std::pair<std::string, const std::string*>{"events.csv", &ref_ev}}) {
      const fs::path p = LogOf(out, name);
      if (!fs::exists(p)) continue;  // killed before the file was opened
      const std::string got = Slurp(p);
      const LogFileReport r = ReadLogFile(p);
      records_seen += r.records;
      lost_inside += r.LostInside();
      with_tail += r.truncated_tail;
      const bool prefix = got.size() <= ref->size() && ref->compare(0, got.size(), got) == 0;
      if (!prefix || !r.bad_lines.empty() || !r.gaps.empty()) ++unparseable;
      EXPECT_TRUE(prefix) << p << " is not a prefix of the complete run's file";
      EXPECT_TRUE(r.gaps.empty() && r.bad_lines.empty()) << FormatRunLogCheck(CheckRunLogs(out));
      if (!r.header.empty() && r.has_seq && r.records > 0) {
        EXPECT_EQ(r.last_seq, r.records);
      }
    }
    if (fs::exists(out / "manifest.json")) {
      EXPECT_EQ(Slurp(out / "manifest.json"), ref_manifest);
    }
    if (fs::exists(out / "kpis.json")) {
      EXPECT_EQ(Slurp(out / "timeseries.csv"), ref_ts) << "kpis.json present, so the run completed";
    }
    fs::remove_all(out);
  }
  EXPECT_EQ(unparseable, 0);
  EXPECT_EQ(lost_inside, 0u);
  EXPECT_GT(killed, runs / 2) << "most runs must be killed mid-way for the test to mean anything";
  std::cout << "[ crash ] " << runs << " runs, " << killed << " killed, " << completed << " completed; "
            << records_seen << " records read back, " << with_tail << " files with a truncated final record, "
            << lost_inside << " records lost beyond the final partial one, " << unparseable
            << " unparseable files (reference run " << wall_s << " s)\n";
  fs::remove_all(root);
}

}  // namespace
}  // namespace hrsg::supervisor
