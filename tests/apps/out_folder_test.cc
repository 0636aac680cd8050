// Output folders that cannot mislead, and calibrate's and lstm pipeline's
// guard rails (issue 22 items 3 and 8), on the real `hrsg`: a foreign --out
// is refused (exit 2) with nothing in it touched, --force writes beside the
// foreign file, a reused folder loses the older run's report and run
// folders; calibrate warns on a record with a leak and --strict fails;
// lstm pipeline refuses an impossible split before it simulates. Short
// scenarios (60 s, 1500 s) and a capped calibration: a few seconds in all.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::CliResult;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }
using test_support::Has;

/// Every entry under `dir` with its size and mtime: "nothing touched".
std::map<std::string, std::pair<std::uintmax_t, fs::file_time_type>> Snapshot(const fs::path& dir) {
  std::map<std::string, std::pair<std::uintmax_t, fs::file_time_type>> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    out[fs::relative(e.path(), dir).string()] = {e.is_regular_file() ? e.file_size() : 0, e.last_write_time()};
  return out;
}

class OutFolder : public ::testing::Test {
 protected:
  OutFolder() : scratch_("hrsg_out_folder_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    test_support::WriteFile(scratch_ / "short.toml", test_support::kShortScenarioToml);
  }
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  fs::path Out() const { return scratch_ / "out"; }
  /// A folder holding one file of the user's and one that looks like a run's.
  void Foreign() {
    test_support::WriteFile(Out() / "notes.txt", "the user's");
    test_support::WriteFile(Out() / "kpis.json", "{}");
  }
  /// `foreign`: the names the message lists (a run's kpis.json is foreign to compare and calibrate).
  void ExpectRefused(const CliResult& r, const std::string& command, const std::string& foreign,
                     const std::map<std::string, std::pair<std::uintmax_t, fs::file_time_type>>& before) {
    EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
    EXPECT_TRUE(Has(r.err, "hrsg: error: --out " + Out().string() + " holds files hrsg " + command +
                               " did not write: " + foreign + " (use an empty folder, or --force"))
        << r.err;
    EXPECT_EQ(r.out, "");
    EXPECT_EQ(Snapshot(Out()), before);
  }
  test_support::ScratchDir scratch_;
};

TEST_F(OutFolder, RunRefusesAForeignFolderUntouchedAndForceKeepsTheForeignFile) {
  Foreign();
  const auto before = Snapshot(Out());
  ExpectRefused(Run("run " + Quote(scratch_ / "short.toml") + " --no-report --out " + Quote(Out())), "run", "notes.txt", before);

  const CliResult forced = Run("run " + Quote(scratch_ / "short.toml") + " --no-report --force --out " + Quote(Out()));
  EXPECT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_EQ(test_support::Slurp(Out() / "notes.txt"), "the user's");
  EXPECT_NE(test_support::Slurp(Out() / "kpis.json"), "{}");  // this run's, not the stale one
}

TEST_F(OutFolder, EveryCommandWithAnOutputFolderRefusesAForeignOneBeforeAnyWork) {
  Foreign();
  const auto before = Snapshot(Out());
  const std::string scen = Quote(scratch_ / "short.toml"), out = " --out " + Quote(Out());
  // Each is refused before its work starts (none needs its input to exist
  // but tune-pi, which loads its scenarios first): a second at most.
  // A run's kpis.json is replay's and rerun's own (they write run folders), foreign to the others.
  const std::string both = "kpis.json, notes.txt";
  const std::vector<std::tuple<std::string, std::string, std::string>> commands = {
      {"replay", "replay " + Quote(scratch_ / "rec.csv") + out, "notes.txt"},
      {"rerun", "rerun " + Quote(scratch_ / "orig") + out, "notes.txt"},
      {"fdi-eval", "fdi-eval --no-figure" + out, both},
      {"campaign", "campaign" + out, both},
      {"soak", "soak" + out, both},
      {"tune-pi", "tune-pi " + scen + out, both},
      {"lstm dataset", "lstm dataset" + out, both},
  };
  for (const auto& [command, args, foreign] : commands) {
    SCOPED_TRACE(args);
    ExpectRefused(Run(args), command, foreign, before);
  }
  // lstm pipeline's dataset folder is --work (a run's kpis.json is foreign there too).
  const CliResult work = Run("lstm pipeline --out " + Quote(scratch_ / "m.json") + " --work " + Quote(Out()));
  EXPECT_EQ(work.exit_code, 2) << work.err;
  EXPECT_TRUE(Has(work.err, "hrsg: error: --work " + Out().string() + " holds files hrsg lstm dataset did not write: "
                            "kpis.json, notes.txt"))
      << work.err;
  EXPECT_EQ(Snapshot(Out()), before);
}

TEST_F(OutFolder, RunNoReportIntoAFolderWithAnOlderReportRemovesIt) {
  const CliResult first = Run("run " + Quote(scratch_ / "short.toml") + " --out " + Quote(Out()));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  ASSERT_TRUE(fs::exists(Out() / "report.html"));
  ASSERT_TRUE(fs::is_directory(Out() / "figures"));
  const CliResult second = Run("run " + Quote(scratch_ / "short.toml") + " --no-report --out " + Quote(Out()));
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_FALSE(fs::exists(Out() / "report.html"));
  EXPECT_FALSE(fs::exists(Out() / "figures"));
  EXPECT_TRUE(fs::exists(Out() / "kpis.json"));
}

TEST_F(OutFolder, CompareRefusesAForeignFolderAndReuseRemovesTheOlderComparisonsRunFolders) {
  Foreign();
  const auto before = Snapshot(Out());
  const std::string scen = Quote(scratch_ / "short.toml");
  ExpectRefused(Run("compare " + scen + " --policies fixed:pi --no-report --out " + Quote(Out())), "compare", "kpis.json, notes.txt", before);
  fs::remove_all(Out());

  // An older comparison under two policies, then one under one: the other
  // policy's run folder must not remain beside it.
  ASSERT_EQ(Run("compare " + scen + " --policies fixed:pi,fixed:pinn --no-report --out " + Quote(Out())).exit_code, 0);
  ASSERT_EQ(std::distance(fs::directory_iterator(Out() / "short"), fs::directory_iterator()), 2);
  const CliResult again = Run("compare " + scen + " --policies fixed:pi --no-report --out " + Quote(Out()));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(std::distance(fs::directory_iterator(Out() / "short"), fs::directory_iterator()), 1);
  EXPECT_TRUE(fs::exists(Out() / "summary.json"));
}

TEST_F(OutFolder, ReplayIntoItsOwnRunFolderKeepsItsInputAndDropsTheOlderReport) {
  ASSERT_EQ(Run("run " + Quote(scratch_ / "short.toml") + " --out " + Quote(Out())).exit_code, 0);
  ASSERT_TRUE(fs::exists(Out() / "report.html"));
  const CliResult r =
      Run("replay " + Quote(Out() / "timeseries.csv") + " --policy fixed:pi --no-report --out " + Quote(Out()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(Out() / "report.html"));
  EXPECT_FALSE(fs::exists(Out() / "figures"));
  EXPECT_TRUE(Has(test_support::Slurp(Out() / "manifest.json"), "\"kind\": \"replay\"")) << "the replay's own manifest";
}

TEST_F(OutFolder, RerunRefusesAForeignFolderUntouched) {
  ASSERT_EQ(Run("run " + Quote(scratch_ / "short.toml") + " --no-report --out " + Quote(scratch_ / "orig")).exit_code, 0);
  Foreign();
  const auto before = Snapshot(Out());
  ExpectRefused(Run("rerun " + Quote(scratch_ / "orig") + " --out " + Quote(Out())), "rerun", "notes.txt", before);
}

TEST_F(OutFolder, CalibrateRefusesAForeignFolderUntouched) {
  Foreign();
  const auto before = Snapshot(Out());
  // Refused before the data file is even read: it does not exist.
  ExpectRefused(Run("calibrate " + Quote(scratch_ / "missing.csv") + " --out " + Quote(Out())), "calibrate", "kpis.json, notes.txt", before);
}

TEST_F(OutFolder, CalibrateWarnsOnARecordWithALeakAndStrictFailsWithTheOutputsWritten) {
  // Exhaust moves (calibrate needs them) and a 0.3 kg/s leak from 700 s on.
  test_support::WriteFile(scratch_ / "leak.toml", R"(name = "leak"
duration_s = 1500.0
dt_s = 1.0
seed = 3
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [200, 530.0], [400, 545.0], [900, 545.0], [1100, 530.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 700.0
size_kg_s = 0.3
)");
  ASSERT_EQ(Run("run " + Quote(scratch_ / "leak.toml") + " --no-report --out " + Quote(scratch_ / "rec")).exit_code, 0);
  const std::string cal = "calibrate " + Quote(scratch_ / "rec" / "timeseries.csv") + " --max-evaluations 200 --out ";
  const CliResult warned = Run(cal + Quote(Out()));
  EXPECT_EQ(warned.exit_code, 0) << warned.err;
  EXPECT_TRUE(Has(warned.err, "hrsg: warning: calibrate: leak in the record")) << warned.err;

  const CliResult strict = Run(cal + Quote(scratch_ / "strict") + " --strict");
  EXPECT_EQ(strict.exit_code, 1) << strict.err;
  EXPECT_TRUE(Has(strict.err, "hrsg: warning: calibrate: leak in the record")) << strict.err;
  EXPECT_TRUE(Has(strict.err, "hrsg: error: calibrate --strict:")) << strict.err;
  EXPECT_TRUE(fs::exists(scratch_ / "strict" / "calibration.json"));
}

TEST_F(OutFolder, CalibrateOnAFaultFreeExperimentDoesNotWarn) {
  const CliResult r = Run("calibrate " + Quote(scratch_ / "exp.csv") +
                          " --write-truth-experiment --duration-s 1800 --max-evaluations 200 --strict --out " +
                          Quote(Out()));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(Has(r.err, "warning")) << r.err;
  EXPECT_TRUE(fs::exists(scratch_ / "exp.csv"));
}

TEST_F(OutFolder, LstmPipelineRefusesAnImpossibleSplitBeforeItSimulates) {
  // 2 h of 1 h segments: 2 segments cannot make train, validation and test.
  const CliResult r = Run("lstm pipeline --hours 2 --segment-s 3600 --out " + Quote(scratch_ / "model.json") +
                          " --work " + Quote(scratch_ / "ds"));
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_TRUE(Has(r.err, "hrsg: error: --hours 2 with --segment-s 3600, --window 30: 2 segments cannot make three "
                         "splits"))
      << r.err;
  EXPECT_FALSE(Has(r.err, "segments 1 /")) << r.err;  // no dataset progress: nothing simulated
  EXPECT_FALSE(fs::exists(scratch_ / "ds"));
  EXPECT_FALSE(fs::exists(scratch_ / "model.json"));

  // A model file under a file, where no folder can be created: refused
  // before the simulation too.
  const CliResult nowhere = Run("lstm pipeline --hours 2 --out " + Quote(scratch_ / "short.toml" / "model.json"));
  EXPECT_EQ(nowhere.exit_code, 1) << nowhere.err;
  EXPECT_TRUE(Has(nowhere.err, "hrsg: error: --out " + (scratch_ / "short.toml" / "model.json").string() + ": " +
                                   (scratch_ / "short.toml").string() + " is not a writable folder; nothing was simulated"))
      << nowhere.err;
  EXPECT_FALSE(Has(nowhere.err, "segments 1 /")) << nowhere.err;
}

}  // namespace
}  // namespace hrsg::apps
