// The one process path of studies/distributed.h and the cell records the
// summaries are built from (issue 24 items 2-3), without mpirun (so it runs
// under the sanitizers too): a closed-loop run's record reads back to the
// same bytes (its kpis.json and its sizing trace, non-finite values
// included), and so does a campaign script's; RunCells runs the cells
// longest first, commits each as its file and never a failed one, and on
// --resume runs only the missing cells, refusing other options or a foreign
// cell file naming the file. One 1500 s fdi-eval cell on the reduced plant
// (about a second in Release); the rest is arithmetic.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "studies/campaign.h"
#include "studies/cells.h"
#include "studies/distributed.h"
#include "studies/fdi_eval.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

namespace fs = std::filesystem;

TEST(MpiCells, ARunsRecordReadsBackToTheSameBytesTraceAndNonFiniteValuesIncluded) {
  supervisor::RunOptions ro;
  ro.policy = "fixed:pi_paper";
  ro.plant = "reduced";
  scenarios::Scenario sc = FdiCellScenario(0.4, FdiOnset::kSteady, 0.0, 7, 0.05, 300.0);
  sc.duration_s = 1500.0;
  const supervisor::RunResult r = supervisor::RunScenario(sc, ro);
  ASSERT_TRUE(r.fault.alarm_time_s.has_value()) << "a 0.4 kg/s leak is detected: the trace is not empty";
  ASSERT_FALSE(r.fault.sizing_error_since_alarm_kg_s.empty());
  const std::string text = RunCellJson(r, true);
  const supervisor::RunResult back = RunResultFromCell(text, "cell");
  EXPECT_EQ(RunCellJson(back, true), text);
  EXPECT_EQ(supervisor::KpisJson(back), supervisor::KpisJson(r));
  EXPECT_EQ(back.fault.sizing_error_since_alarm_kg_s, r.fault.sizing_error_since_alarm_kg_s);  // bit for bit
  EXPECT_EQ(back.fault.f_true_at_alarm_kg_s, r.fault.f_true_at_alarm_kg_s);
  // Without the trace: exactly kpis.json (a compare cell, the run's entry of summary.json).
  EXPECT_EQ(RunCellJson(r, false), supervisor::KpisJson(r));

  supervisor::RunResult odd = r;
  odd.kpis.iae_c_s = std::numeric_limits<double>::quiet_NaN();
  odd.kpis.max_overshoot_c = std::numeric_limits<double>::infinity();
  odd.fault.f_true_kg_s = -std::numeric_limits<double>::infinity();
  odd.kpis.settling_time_s.reset();
  odd.fault.sizing_error_since_alarm_kg_s.push_back(std::numeric_limits<double>::quiet_NaN());
  const std::string odd_text = RunCellJson(odd, true);
  const supervisor::RunResult odd_back = RunResultFromCell(odd_text, "cell");
  EXPECT_EQ(RunCellJson(odd_back, true), odd_text);
  EXPECT_TRUE(std::isnan(odd_back.kpis.iae_c_s));
  EXPECT_EQ(odd_back.kpis.max_overshoot_c, std::numeric_limits<double>::infinity());
  EXPECT_FALSE(odd_back.kpis.settling_time_s.has_value());

  try {
    RunResultFromCell("{\"scenario\": \"x\"}", "OUT/cells/x.json");
    ADD_FAILURE() << "accepted a record without its keys";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("OUT/cells/x.json: key 'policy'"), std::string::npos) << e.what();
  }
}

TEST(MpiCells, ACampaignScriptsRecordReadsBackToTheSameBytes) {
  CampaignScriptResult r;
  r.index = 3;
  r.policy = "simplex:pinn";
  r.labels = {"leak_step@300", "tuner_nan:lstm@900"};
  r.invariants = {600, 1, 2, 3, 4};
  r.alarms = ComputeAlarmRates({{10.0, "alarm_raise", "", "", "", {}}, {20.0, "switch", "", "", "x", {}}}, 600.0);
  r.iae_c_s = std::numeric_limits<double>::quiet_NaN();
  r.error = "a \"quoted\" message";
  const std::string text = CampaignScriptJson(r);
  const CampaignScriptResult back = CampaignScriptFromJson(text, "cell");
  EXPECT_EQ(CampaignScriptJson(back), text);
  EXPECT_EQ(back.alarms.per_day, r.alarms.per_day);
  EXPECT_EQ(back.alarms.switches_per_hour, r.alarms.switches_per_hour);
  EXPECT_EQ(back.invariants.violations(), 10);
}

class MpiCellsRun : public ::testing::Test {
 protected:
  MpiCellsRun() : scratch_("hrsg_mpi_cells_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    cells_ = {{"a", 10.0}, {"b", 1000.0}, {"c", 100.0}, {"d", 1000.0}};
    opt_.study = "test";
    opt_.out_dir = scratch_ / "out";
    opt_.config = "options 1\n";
    opt_.threads = 1;
  }
  // Runs the cells; records the order they ran in; cell "c" fails when `fail_c`.
  std::vector<CellOutcome> Run(bool fail_c) {
    ran_.clear();
    return RunCells(
        cells_,
        [&](size_t i) -> std::string {
          {
            std::lock_guard<std::mutex> lock(mu_);
            ran_.push_back(cells_[i].stem);
          }
          if (fail_c && cells_[i].stem == "c") throw std::runtime_error("c failed");
          return "{\"cell\": \"" + cells_[i].stem + "\"}";
        },
        opt_);
  }
  test_support::ScratchDir scratch_;
  /// A Run(false) that must throw, its message containing `what`.
  void ExpectRefused(const std::string& what, const char* case_name) {
    try {
      Run(false);
      ADD_FAILURE() << case_name;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << case_name << ": " << e.what();
    }
  }

  std::vector<CellSpec> cells_;
  CellRunOptions opt_;
  std::vector<std::string> ran_;
  std::mutex mu_;
};

// The load imbalance is the busiest rank's time over the mean: 1 when all
// ranks were equally busy, NaN when nothing ran.
TEST(MpiCells, LoadImbalanceIsTheBusiestRankOverTheMean) {
  CellAccounting a;
  EXPECT_TRUE(std::isnan(a.imbalance()));
  a.busy_s = {2.0, 1.0, 3.0};
  EXPECT_DOUBLE_EQ(a.imbalance(), 1.5);
  a.busy_s = {4.0, 4.0};
  EXPECT_EQ(a.imbalance(), 1.0);
  a.busy_s = {0.0, 0.0};
  EXPECT_TRUE(std::isnan(a.imbalance()));
}

TEST_F(MpiCellsRun, LongestFirstEachCommittedAFailedOneNotAndResumeRunsOnlyTheMissing) {
  const std::vector<CellOutcome> first = Run(true);
  EXPECT_EQ(ran_, (std::vector<std::string>{"b", "d", "c", "a"})) << "longest first, ties in cell order";
  ASSERT_EQ(first.size(), 4u);
  EXPECT_EQ(first[0].text, "{\"cell\": \"a\"}");
  EXPECT_EQ(first[2].error, "c failed");
  EXPECT_TRUE(first[2].text.empty());
  for (const char* stem : {"a", "b", "d"})
    EXPECT_EQ(test_support::Slurp(opt_.out_dir / "cells" / (std::string(stem) + ".json")),
              "{\"cell\": \"" + std::string(stem) + "\"}\n");
  EXPECT_FALSE(fs::exists(opt_.out_dir / "cells" / "c.json")) << "a failed cell is not committed";
  EXPECT_FALSE(fs::exists(opt_.out_dir / kRunningCells)) << "nothing runs at the end";
  const CellAccounting acc = LastAccounting();
  EXPECT_EQ(acc.cells, std::vector<long>{4});
  EXPECT_NEAR(acc.sim_days, 2110.0 / 86400.0, 1e-15);
  // One process: its busy time is the cells' (measured, > 0), so max / mean is 1.
  ASSERT_EQ(acc.busy_s.size(), 1u);
  EXPECT_GT(acc.busy_s[0], 0.0);
  EXPECT_EQ(acc.imbalance(), 1.0);

  opt_.resume = true;
  const std::vector<CellOutcome> second = Run(false);
  EXPECT_EQ(ran_, std::vector<std::string>{"c"});
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(second[i].text, "{\"cell\": \"" + cells_[i].stem + "\"}") << i;
  EXPECT_EQ(LastAccounting().resumed, 3);
  EXPECT_TRUE(std::isnan(second[0].rss_mib)) << "a resumed cell was measured by no process";
  EXPECT_TRUE(fs::exists(opt_.out_dir / kAccountingFile));
}

TEST_F(MpiCellsRun, AResumeOfOtherOptionsOrBesideAForeignCellIsRefusedNamingTheFile) {
  Run(false);
  opt_.resume = true;
  opt_.config = "options 2\n";
  ExpectRefused((opt_.out_dir / kStudyManifest).string() + ":2: key 'config_sha256'", "resumed other options");
  EXPECT_TRUE(ran_.empty());
  opt_.config = "options 1\n";
  test_support::WriteFile(opt_.out_dir / "cells" / "e.json", "{}\n");
  ExpectRefused((opt_.out_dir / "cells" / "e.json").string() + " is not a cell of this study",
                "resumed beside a foreign cell");
  fs::remove(opt_.out_dir / "cells" / "e.json");
  // A cell file that is JSON but not a whole cell: refused by the study's
  // reader before any cell runs, naming the file and the key.
  opt_.check = [](const std::string& text, const std::string& where) {
    if (text.find("\"cell\"") == std::string::npos) throw std::runtime_error(where + ": key 'cell' is missing");
  };
  fs::remove(opt_.out_dir / "cells" / "c.json");
  test_support::WriteFile(opt_.out_dir / "cells" / "d.json", "{}\n");
  ExpectRefused((opt_.out_dir / "cells" / "d.json").string() + ": key 'cell' is missing",
                "resumed beside a cell that is not whole");
  EXPECT_TRUE(ran_.empty()) << "nothing runs before every cell file is read";
  test_support::WriteFile(opt_.out_dir / "cells" / "d.json", "{\"cell\": \"d\"}\n");
  Run(false);
  EXPECT_EQ(ran_, std::vector<std::string>{"c"});
  // A cell killed mid-write leaves only its .partial file: it is run again.
  fs::remove(opt_.out_dir / "cells" / "b.json");
  test_support::WriteFile(opt_.out_dir / "cells" / "b.json.partial", "{\"ce");
  Run(false);
  EXPECT_EQ(ran_, std::vector<std::string>{"b"});
  // Two cells of one name are refused before anything runs.
  cells_.push_back({"a", 1.0});
  EXPECT_THROW(Run(false), std::invalid_argument);
}

}  // namespace
}  // namespace hrsg::studies
