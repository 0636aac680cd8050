// Replay streams its record (supervisor/record_reader): the peak resident
// memory of `hrsg replay -` fed a generated record on standard input (no
// file of gigabytes: the rows are written into the pipe as it reads them)
// stays below the bound docs/cli.md states. The 30-day record is `slow`
// (minutes of CPU); the 2-hour one runs in the ordinary suite and would
// catch a replay that holds its rows again (433 MB per day at 1 Hz before).
// Standard input and a named pipe replay as the file does.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>

#include <cerrno>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::Slurp;

/// What one replay from standard input left.
struct PipedReplay {
  int exit_code{-1};
  long max_rss_kib{0};  ///< the largest peak RSS of any child waited for so far (ru_maxrss)
  std::string out, err;
};

/// Other tags of the export beside the 7 the replay reads: a historian
/// export carries many, and a replay holding its rows again would hold these
/// too: the replay that held them peaked at 48 MiB on these 2 hours (5 KiB
/// a row), the streamed one at 10 MiB.
constexpr int kOtherTags = 100;

/// Runs `hrsg replay -` with the cheap fixed:pi_paper policy and writes
/// `rows` rows at 1 Hz into its standard input.
PipedReplay ReplayPipe(long rows, const fs::path& dir) {
  const std::string cmd = test_support::ShellQuoted(HRSG_CLI_PATH) +
                          " replay - --policy fixed:pi_paper --no-report --out " +
                          test_support::ShellQuoted(dir / "out") + " > " + test_support::ShellQuoted(dir / "stdout.txt") +
                          " 2> " + test_support::ShellQuoted(dir / "stderr.txt");
  // A replay that fails early closes the pipe: report that, do not die of SIGPIPE.
  std::signal(SIGPIPE, SIG_IGN);
  FILE* p = ::popen(cmd.c_str(), "w");
  PipedReplay r;
  if (p == nullptr) return r;
  std::string header = "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s";
  std::string tags;
  for (int i = 0; i < kOtherTags; ++i) {
    header += ",tag_" + std::to_string(i);
    tags += ",20.5";
  }
  tags += '\n';
  std::fputs((header + "\n").c_str(), p);
  for (long k = 0; k < rows; ++k) {
    const double x = static_cast<double>(k);
    if (std::fprintf(p, "%ld,515,%.3f,%.3f,560,%.3f,65,%.4f", k, 515 + 2 * std::sin(x / 50), 420 + std::sin(x / 40),
                     530 + 5 * std::sin(x / 300), 0.5 + 0.05 * std::sin(x / 60)) < 0 ||
        std::fputs(tags.c_str(), p) < 0)
      break;
  }
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  rusage ru{};
  ::getrusage(RUSAGE_CHILDREN, &ru);  // the shell's and hrsg's: the shell waited for hrsg
  r.max_rss_kib = ru.ru_maxrss;
  r.out = Slurp(dir / "stdout.txt");
  r.err = Slurp(dir / "stderr.txt");
  return r;
}

/// The bounds docs/cli.md states ("Replay: input"), measured in Release:
/// 2 hours peaked at 13.0 MiB, 30 days at 14.4 MiB (14,712 KiB): nothing
/// grows with the record's length (the record is streamed, the loop's KPIs
/// accumulated, supervisor::KpiAccumulator), so one bound holds for both.
/// Before the KPIs were accumulated 30 days took 92 MiB.
constexpr long kTwoHoursBoundKib = 32 * 1024;
constexpr long kThirtyDaysBoundKib = 32 * 1024;

void CheckReplay(long rows, long bound_kib) {
  const test_support::ScratchDir dir("hrsg_replay_memory_test",
                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
  const PipedReplay r = ReplayPipe(rows, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string n = std::to_string(rows);
  EXPECT_NE(r.out.find("replayed " + n + " rows as " + n + " steps: 0 rejected rows, 0 gaps"), std::string::npos)
      << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "timeseries.csv"));
  std::printf("FIGURE replay from stdin, %ld rows at 1 Hz: peak RSS %ld KiB (bound %ld KiB)\n", rows, r.max_rss_kib,
              bound_kib);
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer's shadow memory and quarantine are not the program's:
  // the bound is for the Release build.
  GTEST_SKIP() << "peak RSS under AddressSanitizer is not the program's (" << r.max_rss_kib << " KiB)";
#else
  EXPECT_GT(r.max_rss_kib, 1024);  // the measurement is real (a running hrsg is several MiB)
  EXPECT_LT(r.max_rss_kib, bound_kib);
#endif
}

/// `hrsg replay` of standard input or a named pipe: the rows are replayed as
/// from the file, the manifest does not hash them (that would consume the
/// stream) and `hrsg rerun` refuses the replay, naming why.
TEST(ReplayStream, StandardInputAndANamedPipeReplayAsTheFileAndRerunRefusesThem) {
  const test_support::ScratchDir dir("hrsg_replay_memory_test", "stream");
  std::string rec = "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s\n";
  char buf[160];
  for (int k = 0; k < 300; ++k) {
    std::snprintf(buf, sizeof buf, "%d,515,%.3f,%.3f,560,%.3f,65,%.4f\n", k, 515 + 2 * std::sin(k / 50.0),
                  420 + std::sin(k / 40.0), 530 + 5 * std::sin(k / 300.0), 0.5 + 0.05 * std::sin(k / 60.0));
    rec += buf;
  }
  test_support::WriteFile(dir / "rec.csv", rec);
  const std::string hrsg = test_support::ShellQuoted(HRSG_CLI_PATH);
  const std::string opts = " --policy fixed:pi_paper --no-report --out ";
  auto q = [](const fs::path& p) { return test_support::ShellQuoted(p); };
  const auto file = test_support::RunCli("replay " + q(dir / "rec.csv") + opts + q(dir / "file"), dir.path());
  ASSERT_EQ(file.exit_code, 0) << file.err;
  const auto in = test_support::RunProgram("cat", q(dir / "rec.csv") + " | " + hrsg + " replay -" + opts + q(dir / "stdin"),
                                           dir.path());
  ASSERT_EQ(in.exit_code, 0) << in.err;
  const auto fifo = test_support::RunProgram(
      "mkfifo", q(dir / "pipe") + " && { cat " + q(dir / "rec.csv") + " > " + q(dir / "pipe") + " & } && " + hrsg +
                    " replay " + q(dir / "pipe") + opts + q(dir / "fifo"),
      dir.path());
  ASSERT_EQ(fifo.exit_code, 0) << fifo.err;
  for (const char* leaf : {"stdin", "fifo"}) {
    SCOPED_TRACE(leaf);
    EXPECT_EQ(Slurp(dir / leaf / "timeseries.csv"), Slurp(dir / "file" / "timeseries.csv"));
    EXPECT_EQ(Slurp(dir / leaf / "events.csv"), Slurp(dir / "file" / "events.csv"));
    EXPECT_NE(Slurp(dir / leaf / "manifest.json").find("\"sha256\": \"none (standard input or a pipe)\""),
              std::string::npos);
    const auto rerun = test_support::RunCli("rerun " + q(dir / leaf), dir.path());
    EXPECT_EQ(rerun.exit_code, 1);
    EXPECT_NE(rerun.err.find("a stream that was not kept; rerun refused"), std::string::npos) << rerun.err;
  }
  EXPECT_EQ(Slurp(dir / "file" / "manifest.json").find("\"sha256\": \"none"), std::string::npos);  // a file is hashed
}

TEST(ReplayMemory, TwoHoursFromStandardInputStayUnderTheBound) { CheckReplay(2 * 3600, kTwoHoursBoundKib); }

TEST(ReplayMemory, ThirtyDaysFromStandardInputStayUnderTheBound) { CheckReplay(30L * 86400, kThirtyDaysBoundKib); }

}  // namespace
}  // namespace hrsg::apps
