// Progress and cell files of the long commands (issue 22 item 1), on the
// real `hrsg`: progress lines go to stderr (plain lines: the tests' stderr is
// a file, not a terminal) and never to stdout; --quiet silences them; each
// finished cell is a complete file in OUT/cells/, so a campaign killed with
// SIGKILL part-way keeps files equal to those of an uninterrupted run. Short
// work only: 60 s scenarios, 600 s campaign scripts on the reduced plant
// with one cheap policy (a few seconds in all in Release).
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::CliResult;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }
using test_support::Has;

// The names of the files in `dir`, sorted.
std::vector<std::string> FileNames(const fs::path& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// The short campaign of these tests: 600 s scripts (the shortest allowed) on
// the reduced plant under fixed:pi_paper, no stall wait, one thread.
std::string CampaignArgs(long scripts, const fs::path& out) {
  return "campaign --scripts " + std::to_string(scripts) +
         " --script-s 600 --plant reduced --policies fixed:pi_paper --stall-ms 0 --threads 1 --out " + Quote(out);
}

class ProgressCli : public ::testing::Test {
 protected:
  ProgressCli() : scratch_("hrsg_progress_cli_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    test_support::WriteFile(scratch_ / "short.toml", test_support::kShortScenarioToml);
  }
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  test_support::ScratchDir scratch_;
};

TEST_F(ProgressCli, CompareReportsOnStderrOnlyAndWritesACellPerRun) {
  const fs::path out = scratch_ / "cmp";
  const CliResult c = Run("compare " + Quote(scratch_ / "short.toml") +
                          " --policies fixed:pi_paper,fixed:pi --threads 1 --no-report --out " + Quote(out));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  // The plain form: a first and a last line with done/total.
  EXPECT_TRUE(Has(c.err, "compare: 0/2 runs (0.0 %)")) << c.err;
  EXPECT_TRUE(Has(c.err, "compare: 2/2 runs (100.0 %)")) << c.err;
  EXPECT_FALSE(Has(c.err, "\r")) << "stderr is a file here: no terminal redraws";
  EXPECT_FALSE(Has(c.out, "runs (")) << c.out;
  EXPECT_FALSE(Has(c.out, "compare:")) << c.out;
  // One cell per run, each the run's entry of summary.json.
  EXPECT_EQ(FileNames(out / "cells"), (std::vector<std::string>{"short__fixed_pi.json", "short__fixed_pi_paper.json"}));
  const nlohmann::json summary = nlohmann::json::parse(test_support::Slurp(out / "summary.json"));
  ASSERT_EQ(summary.size(), 2u);
  for (const auto& entry : summary) {
    const std::string policy = entry.at("policy");
    const std::string folder = policy == "fixed:pi" ? "fixed_pi" : "fixed_pi_paper";
    EXPECT_EQ(nlohmann::json::parse(test_support::Slurp(out / "cells" / ("short__" + folder + ".json"))), entry)
        << policy;
  }
}

TEST_F(ProgressCli, QuietSilencesProgressButNotTheResult) {
  const fs::path out = scratch_ / "cmp";
  const CliResult loud = Run("compare " + Quote(scratch_ / "short.toml") +
                             " --policies fixed:pi_paper --threads 1 --no-report --out " + Quote(out));
  const CliResult quiet = Run("compare " + Quote(scratch_ / "short.toml") +
                              " --policies fixed:pi_paper --threads 1 --no-report --quiet --out " + Quote(out));
  ASSERT_EQ(loud.exit_code, 0) << loud.err;
  ASSERT_EQ(quiet.exit_code, 0) << quiet.err;
  EXPECT_TRUE(Has(loud.err, "compare: 1/1 runs")) << loud.err;
  EXPECT_FALSE(Has(quiet.err, "compare:")) << quiet.err;
  EXPECT_EQ(quiet.out, loud.out) << "stdout does not depend on --quiet";
  EXPECT_FALSE(fs::is_empty(out / "cells"));

  const CliResult soak = Run("soak --days 0.01 --policy fixed:pi_paper --plant reduced --threads 1 --quiet --out " +
                             Quote(scratch_ / "soak"));
  ASSERT_EQ(soak.exit_code, 0) << soak.err;
  EXPECT_FALSE(Has(soak.err, "soak:")) << soak.err;
  EXPECT_EQ(FileNames(scratch_ / "soak" / "cells"), std::vector<std::string>{"day_0.json"});
}

TEST_F(ProgressCli, CampaignCountsItsScriptsOnStderr) {
  const CliResult c = Run(CampaignArgs(2, scratch_ / "camp"));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_TRUE(Has(c.err, "campaign: 0/2 scripts")) << c.err;
  EXPECT_TRUE(Has(c.err, "campaign: 2/2 scripts (100.0 %)")) << c.err;
  EXPECT_FALSE(Has(c.out, "scripts (")) << c.out;
  EXPECT_EQ(FileNames(scratch_ / "camp" / "cells"), (std::vector<std::string>{"script_0.json", "script_1.json"}));
}

// run counts its steps against the scenario's (60 here), replay its rows
// (a stream's length is not known ahead: no total); --quiet silences both.
TEST_F(ProgressCli, RunAndReplayCountTheirStepsOnStderr) {
  const fs::path run = scratch_ / "run";
  const CliResult r = Run("run " + Quote(scratch_ / "short.toml") + " --policy fixed:pi_paper --plant reduced --no-report --out " +
                          Quote(run));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.err, "run: 60/60 steps (100.0 %)")) << r.err;
  EXPECT_FALSE(Has(r.out, "steps (")) << r.out;
  const CliResult rp = Run("replay " + Quote(run / "timeseries.csv") + " --policy fixed:pi_paper --no-report --out " +
                           Quote(scratch_ / "replay"));
  ASSERT_EQ(rp.exit_code, 0) << rp.err;
  EXPECT_TRUE(Has(rp.err, "replay: 60 rows, elapsed")) << rp.err;
  EXPECT_FALSE(Has(rp.out, "replay: 60 rows")) << rp.out;
  const CliResult quiet = Run("run " + Quote(scratch_ / "short.toml") +
                              " --policy fixed:pi_paper --plant reduced --no-report --quiet --out " + Quote(run));
  ASSERT_EQ(quiet.exit_code, 0) << quiet.err;
  EXPECT_FALSE(Has(quiet.err, "run:")) << quiet.err;
}

// tune-pi counts its evaluations against their cap (2 default starts x
// --max-evaluations 5), on stderr beside its per-evaluation lines.
TEST_F(ProgressCli, TunePiCountsItsEvaluationsAgainstTheCap) {
  const CliResult c = Run("tune-pi " + Quote(scratch_ / "short.toml") + " --max-evaluations 5 --out " +
                          Quote(scratch_ / "tune"));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_TRUE(Has(c.err, "tune-pi: 0/10 evaluations (0.0 %)")) << c.err;
  EXPECT_TRUE(Has(c.err, "/10 evaluations (")) << c.err;
  EXPECT_FALSE(Has(c.out, "evaluations (")) << c.out;
  const CliResult quiet = Run("tune-pi " + Quote(scratch_ / "short.toml") + " --max-evaluations 5 --quiet --out " +
                              Quote(scratch_ / "tune"));
  ASSERT_EQ(quiet.exit_code, 0) << quiet.err;
  EXPECT_FALSE(Has(quiet.err, "tune-pi:")) << quiet.err;
}

TEST_F(ProgressCli, FdiEvalAndTheLstmDatasetReportOnStderrAndQuietSilencesThem) {
  // One 1500 s cell on the reduced plant, no fault-free days.
  const std::string fdi = "fdi-eval --sizes 0.2 --onsets steady --profiles step --fault-free-days 0 --onset-s 300 "
                          "--policy fixed:pi_paper --plant reduced --threads 1 --no-figure --out " +
                          Quote(scratch_ / "fdi");
  const CliResult loud = Run(fdi), quiet = Run(fdi + " --quiet");
  ASSERT_EQ(loud.exit_code, 0) << loud.err;
  ASSERT_EQ(quiet.exit_code, 0) << quiet.err;
  EXPECT_TRUE(Has(loud.err, "fdi-eval: 1/1 runs (100.0 %)")) << loud.err;
  EXPECT_FALSE(Has(loud.out, "fdi-eval: ")) << loud.out;
  EXPECT_FALSE(Has(quiet.err, "fdi-eval:")) << quiet.err;
  const std::vector<std::string> cells = FileNames(scratch_ / "fdi" / "cells");
  ASSERT_EQ(cells.size(), 1u);
  EXPECT_EQ(nlohmann::json::parse(test_support::Slurp(scratch_ / "fdi" / "cells" / cells[0])).at("policy"),
            "fixed:pi_paper");

  // Six 60 s segments: the counter that used to be a line per block.
  const std::string ds = "lstm dataset --hours 0.1 --threads 1 --out " + Quote(scratch_ / "ds");
  const CliResult ds_loud = Run(ds), ds_quiet = Run(ds + " --quiet");
  ASSERT_EQ(ds_loud.exit_code, 0) << ds_loud.err;
  ASSERT_EQ(ds_quiet.exit_code, 0) << ds_quiet.err;
  EXPECT_TRUE(Has(ds_loud.err, "lstm dataset: 6/6 segments (100.0 %)")) << ds_loud.err;
  EXPECT_FALSE(Has(ds_loud.out, "segments (")) << ds_loud.out;
  EXPECT_FALSE(Has(ds_quiet.err, "lstm dataset:")) << ds_quiet.err;
}

TEST_F(ProgressCli, AKilledCampaignKeepsItsFinishedScriptsAsAnUninterruptedRunWritesThem) {
  const fs::path killed = scratch_ / "killed", cells = killed / "cells";
  // 200 scripts on one thread take far longer than the wait for the first
  // cell file: the kill lands part-way (checked below: no campaign.json).
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string cmd = std::string("exec ") + Quote(HRSG_CLI_PATH) + " " + CampaignArgs(200, killed) +
                            " --quiet >/dev/null 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Wait for the first finished script (not a timing assertion: a bound on
  // how long a broken build may hang the test).
  bool seen = false;
  for (int i = 0; i < 6000 && !seen; ++i) {
    for (const auto& n : FileNames(cells))
      if (n.ends_with(".json")) seen = true;
    if (!seen) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(seen) << "no cell file appeared";
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the campaign ended before the kill";
  EXPECT_FALSE(fs::exists(killed / "campaign.json")) << "killed part-way: no summary";

  // What is there: complete files named script_<i>.json (a .partial file is
  // the one being written at the kill, and only that).
  std::vector<long> kept;
  for (const auto& n : FileNames(cells)) {
    if (n.ends_with(".partial")) continue;
    ASSERT_TRUE(n.starts_with("script_") && n.ends_with(".json")) << n;
    kept.push_back(std::stol(n.substr(7, n.size() - 12)));
  }
  ASSERT_FALSE(kept.empty());
  // Script i depends only on the seed, i and the policies, not on the count:
  // an uninterrupted campaign of max(i) + 1 scripts has the same cells.
  const long n = *std::max_element(kept.begin(), kept.end()) + 1;
  const fs::path whole = scratch_ / "whole";
  const CliResult c = Run(CampaignArgs(n, whole) + " --quiet");
  ASSERT_EQ(c.exit_code, 0) << c.err;
  for (long i : kept) {
    const std::string name = "script_" + std::to_string(i) + ".json";
    const std::string a = test_support::Slurp(cells / name), b = test_support::Slurp(whole / "cells" / name);
    EXPECT_FALSE(a.empty()) << name;
    EXPECT_EQ(a, b) << name;
    const nlohmann::json j = nlohmann::json::parse(a);  // parseable
    EXPECT_EQ(j.at("index"), i);
    EXPECT_EQ(j.at("policy"), "fixed:pi_paper");
  }
}

}  // namespace
}  // namespace hrsg::apps
