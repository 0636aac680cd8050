// A subset of `hrsg fdi-eval` on the truth plant under the baseline PI, with
// the targets as assertions: steady-load steps of 0.1 and 0.2 kg/s
// detected within 60 s and 30 s, sizing within max(10 %, 0.02 kg/s) 300 s
// after the leak reached its size (steps and an incipient leak), no alarm
// before any onset, and a fault-free stretch with load moves that stays quiet;
// the delay spread's quantiles by hand, several seeds per cell as separate
// runs summed up per cell, and T26's figure.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "studies/fdi_eval.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

const FdiCell& Find(const FdiReport& rep, double size, FdiOnset onset, double ramp) {
  for (const auto& c : rep.cells)
    if (c.size_kg_s == size && c.onset == onset && c.ramp_s == ramp) return c;
  throw std::runtime_error("cell not in report");
}

TEST(FdiEval, SteadyStepsMeetTheDelayAndSizingTargets) {
  FdiEvalOptions opt;
  opt.sizes_kg_s = {0.1, 0.2};
  opt.onsets = {FdiOnset::kSteady};
  opt.ramps_s = {0.0};
  opt.fault_free_days = 0.0;
  const FdiReport rep = RunFdiEval(opt);
  ASSERT_EQ(rep.cells.size(), 2u);
  for (auto [size, limit] : {std::pair{0.1, 60.0}, std::pair{0.2, 30.0}}) {
    const FdiCellRun& c = Find(rep, size, FdiOnset::kSteady, 0.0).runs.at(0);
    ASSERT_TRUE(c.delay_s) << size;
    EXPECT_GE(*c.delay_s, 0.0) << size;
    EXPECT_LE(*c.delay_s, limit) << size;
    EXPECT_FALSE(c.missed) << size;
    ASSERT_TRUE(c.sizing_error_kg_s) << size;
    EXPECT_TRUE(c.sizing_ok) << size << ": error " << *c.sizing_error_kg_s;
    EXPECT_EQ(c.false_alarms, 0) << size;
  }
}

TEST(FdiEval, TransientOnsetsAndIncipientLeaksAreDetectedAndSized) {
  FdiEvalOptions opt;
  opt.sizes_kg_s = {0.4};
  opt.onsets = {FdiOnset::kLoadRamp, FdiOnset::kFlowChange};
  opt.ramps_s = {0.0, 600.0};
  opt.fault_free_days = 0.0;
  const FdiReport rep = RunFdiEval(opt);
  ASSERT_EQ(rep.cells.size(), 4u);
  for (const auto& cell : rep.cells) {
    ASSERT_EQ(cell.runs.size(), 1u);
    const FdiCellRun& c = cell.runs[0];
    EXPECT_FALSE(c.missed) << cell.scenario;
    EXPECT_TRUE(c.sizing_ok) << cell.scenario << ": error " << (c.sizing_error_kg_s ? *c.sizing_error_kg_s : NAN);
    EXPECT_EQ(c.false_alarms, 0) << cell.scenario;
  }
}

// A quarter of a generated fault-free day (load ramps, flow changes,
// setpoint steps), and the files of the command.
TEST(FdiEval, FaultFreeStretchIsQuietAndFilesAreWritten) {
  const auto dir = std::filesystem::temp_directory_path() / ("hrsg_fdi_eval_test_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  FdiEvalOptions opt;
  opt.sizes_kg_s = {0.2};
  opt.onsets = {FdiOnset::kSteady};
  opt.ramps_s = {0.0};
  opt.fault_free_days = 0.25;
  opt.out_dir = dir.string();
  const FdiReport rep = RunFdiEval(opt);
  EXPECT_EQ(rep.fault_free.runs, 1);
  EXPECT_NEAR(rep.fault_free.days, 0.25, 1e-12);
  EXPECT_EQ(rep.fault_free.false_alarms, 0);
  for (const char* f : {"fdi.csv", "fdi.json", "fdi.md"}) EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
  std::ifstream in(dir / "fdi.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["cells"].size(), 1u);
  EXPECT_EQ(j["fault_free"]["false_alarms"], 0);
  std::filesystem::remove_all(dir);
}

// The generated scenarios: the leak where and how the grid says, the moves
// of a fault-free day inside their ranges, and the thread count irrelevant.
TEST(FdiEval, GeneratedScenariosAreWhatTheGridSays) {
  const auto step = FdiCellScenario(0.1, FdiOnset::kLoadRamp, 0.0, 3, 0.05);
  EXPECT_EQ(step.LeakAt(999.0), 0.0);
  EXPECT_EQ(step.LeakAt(1000.5), 0.1);
  EXPECT_GT(step.exhaust_temp_c.At(1000.0), 530.0);
  EXPECT_LT(step.exhaust_temp_c.At(1000.0), 560.0);
  const auto inc = FdiCellScenario(0.4, FdiOnset::kFlowChange, 600.0, 3, 0.05);
  EXPECT_NEAR(inc.LeakAt(1300.0), 0.2, 1e-12);
  EXPECT_LT(inc.steam_flow_kg_s.At(1000.0), 65.0);
  const auto day = FdiFaultFreeScenario(1000, 86400.0, 0.05);
  EXPECT_TRUE(day.faults.empty());
  for (double t = 0.0; t <= 86400.0; t += 10.0) {
    EXPECT_GE(day.exhaust_temp_c.At(t), 530.0 - 1e-9);
    EXPECT_LE(day.exhaust_temp_c.At(t), 575.0 + 1e-9);
    EXPECT_GE(day.steam_flow_kg_s.At(t), 56.0 - 1e-9);
    EXPECT_LE(day.steam_flow_kg_s.At(t), 72.0 + 1e-9);
  }
  EXPECT_GT(day.exhaust_temp_c.points().size(), 10u);
}

TEST(FdiEval, ResultsDoNotDependOnTheThreadCount) {
  FdiEvalOptions opt;
  opt.sizes_kg_s = {0.05, 0.2};
  opt.onsets = {FdiOnset::kSteady};
  opt.ramps_s = {0.0};
  opt.fault_free_days = 0.0;
  opt.threads = 1;
  const FdiReport a = RunFdiEval(opt);
  opt.threads = 2;
  const FdiReport b = RunFdiEval(opt);
  ASSERT_EQ(a.cells.size(), b.cells.size());
  for (size_t i = 0; i < a.cells.size(); ++i) {
    EXPECT_EQ(a.cells[i].runs.at(0).delay_s, b.cells[i].runs.at(0).delay_s);
    EXPECT_EQ(a.cells[i].runs.at(0).f_hat_sizing_kg_s, b.cells[i].runs.at(0).f_hat_sizing_kg_s);
  }
}

TEST(FdiEval, RefusesBadOptions) {
  FdiEvalOptions opt;
  opt.sizes_kg_s = {-0.1};
  EXPECT_THROW(RunFdiEval(opt), std::invalid_argument);
  opt = {};
  opt.policy = "no-such-policy";
  EXPECT_THROW(RunFdiEval(opt), std::invalid_argument);
  opt = {};
  opt.plant = "no-such-plant";
  EXPECT_THROW(RunFdiEval(opt), std::invalid_argument);
  opt = {};
  opt.seeds_per_cell = 0;
  EXPECT_NE(opt.Validate().find("seeds_per_cell: 0"), std::string::npos) << opt.Validate();
  opt = {};
  opt.onset_s = 100.0;
  EXPECT_NE(opt.Validate().find("onset_s: 100"), std::string::npos) << opt.Validate();
}

// Type-7 quantiles by hand: for 1..10, h = 9 p, so q05 = 1.45, q25 = 3.25,
// median 5.5, q75 = 7.75, q95 = 9.55; sd sqrt(82.5 / 9).
TEST(FdiEval, DelaySpreadIsTheType7QuantilesAndTheSampleSd) {
  const FdiSpread d = FdiSpreadOf({7, 3, 10, 1, 5, 2, 9, 4, 8, 6});
  EXPECT_EQ(d.n, 10);
  EXPECT_DOUBLE_EQ(d.mean, 5.5);
  EXPECT_NEAR(d.sd, std::sqrt(82.5 / 9.0), 1e-12);
  EXPECT_NEAR(d.q05, 1.45, 1e-12);
  EXPECT_NEAR(d.q25, 3.25, 1e-12);
  EXPECT_NEAR(d.median, 5.5, 1e-12);
  EXPECT_NEAR(d.q75, 7.75, 1e-12);
  EXPECT_NEAR(d.q95, 9.55, 1e-12);
  EXPECT_EQ(d.max, 10.0);
  const FdiSpread one = FdiSpreadOf({4.0});
  EXPECT_EQ(one.q05, 4.0);
  EXPECT_EQ(one.q95, 4.0);
  EXPECT_TRUE(std::isnan(one.sd));
  const FdiSpread none = FdiSpreadOf({});
  EXPECT_EQ(none.n, 0);
  EXPECT_TRUE(std::isnan(none.median));
  const FdiSpread with_nan = FdiSpreadOf({2.0, std::nan(""), 4.0});  // non-finite values left out
  EXPECT_EQ(with_nan.n, 2);
  EXPECT_EQ(with_nan.median, 3.0);
}

// Several seeds per cell: run k of cell i has seed base + i N + k and is the
// plain run of that cell's scenario with that seed; the cell's figures are
// its runs' (counts, spread); the files hold every run.
TEST(FdiEval, SeedsPerCellAreSeparateRunsSummedUpPerCell) {
  const auto dir = std::filesystem::temp_directory_path() / ("hrsg_fdi_eval_seeds_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  FdiEvalOptions opt;
  opt.sizes_kg_s = {0.05, 0.2};
  opt.onsets = {FdiOnset::kSteady};
  opt.ramps_s = {0.0};
  opt.fault_free_days = 0.0;
  opt.seeds_per_cell = 3;
  opt.onset_s = 600.0;
  opt.seed = 40;
  opt.out_dir = dir.string();
  const FdiReport rep = RunFdiEval(opt);
  ASSERT_EQ(rep.cells.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const FdiCell& c = rep.cells[i];
    ASSERT_EQ(c.runs.size(), 3u);
    EXPECT_EQ(c.onset_s, 600.0);
    std::vector<double> delays;
    for (size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(c.runs[k].seed, 40 + 3 * i + k);
      ASSERT_TRUE(c.runs[k].delay_s);
      delays.push_back(*c.runs[k].delay_s);
    }
    EXPECT_EQ(c.detected_runs, 3);
    EXPECT_EQ(c.missed_runs, 0);
    const FdiSpread d = FdiSpreadOf(delays);
    EXPECT_EQ(c.delay.mean, d.mean);
    EXPECT_EQ(c.delay.median, d.median);
    EXPECT_GT(c.iid_arl1_s, 0.0);
    EXPECT_FALSE(c.noise_free_delay_s);  // not asked for
  }
  // The larger leak is found sooner; the i.i.d. ARL1 is shorter too.
  EXPECT_LT(rep.cells[1].delay.mean, rep.cells[0].delay.mean);
  EXPECT_LT(rep.cells[1].iid_arl1_s, rep.cells[0].iid_arl1_s);
  // Run 2 of cell 1 is the plain run of its scenario and seed.
  RunOptions ro;
  const RunResult alone = RunScenario(FdiCellScenario(0.2, FdiOnset::kSteady, 0.0, 45, 0.05, 600.0), ro);
  EXPECT_EQ(alone.fault.detection_delay_s, rep.cells[1].runs[2].delay_s);
  EXPECT_EQ(alone.fault.f_hat_sizing_kg_s, rep.cells[1].runs[2].f_hat_sizing_kg_s);
  // fdi.json: per cell its summary and every run; fdi.csv: a row per run.
  std::ifstream in(dir / "fdi.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["seeds_per_cell"], 3);
  EXPECT_EQ(j["cells"][1]["run_results"].size(), 3u);
  EXPECT_EQ(j["cells"][1]["run_results"][2]["seed"], 45);
  EXPECT_EQ(j["cells"][1]["delay_s"]["mean"].get<double>(), rep.cells[1].delay.mean);
  int rows = 0;
  for (const auto& line : ::hrsg::test_support::ReadLines(dir / "fdi.csv")) rows += line.rfind("cell,", 0) == 0;
  EXPECT_EQ(rows, 6);
  // The markdown is the spread table.
  EXPECT_NE(FdiMarkdown(rep).find("| 0.2 | steady | step | 3 | 0 |"), std::string::npos) << FdiMarkdown(rep);

  // T27's trace: the error at the alarm and every 10 s after it for 900 s
  // (the runs last 900 s after the onset), its spread over the runs.
  for (const FdiCell& c : rep.cells) {
    for (const FdiCellRun& r : c.runs) {
      ASSERT_TRUE(r.f_at_alarm_kg_s);
      EXPECT_EQ(*r.f_at_alarm_kg_s, c.size_kg_s);  // a step: the full leak at the alarm
      EXPECT_GE(r.sizing_error_since_alarm_kg_s.size(), 88u);
    }
    // T_settle: every sample from it on within the tolerance, the one before it not.
    const double tol = std::max(0.1 * c.size_kg_s, 0.02);
    for (const FdiCellRun& r : c.runs) {
      ASSERT_TRUE(r.sizing_settle_s);
      const auto& e = r.sizing_error_since_alarm_kg_s;
      const size_t k0 = static_cast<size_t>(*r.sizing_settle_s / 10.0);
      for (size_t k = k0; k < e.size(); ++k) EXPECT_LE(std::abs(e[k]), tol) << k;
      if (k0 > 0) {
        EXPECT_GT(std::abs(e[k0 - 1]), tol);
      }
    }
    EXPECT_EQ(c.sizing_settle.n, 3);
    ASSERT_FALSE(c.sizing_error_since_alarm.empty());
    EXPECT_EQ(c.sizing_error_since_alarm.front().n, 3);
    // 300 s after the alarm every run is sized within the tolerance floor.
    EXPECT_LE(std::abs(c.sizing_error_since_alarm.at(30).q95), 0.02) << c.size_kg_s;
    EXPECT_LE(std::abs(c.sizing_error_since_alarm.at(30).q05), 0.02) << c.size_kg_s;
  }
  // T26's and T27's figures: every series named; one with nothing to draw is skipped with a note.
  std::vector<std::string> notes;
  const auto svgs = WriteFdiFigures(rep, dir, notes);
  EXPECT_TRUE(notes.empty());
  ASSERT_EQ(svgs.size(), 2u);
  EXPECT_EQ(svgs[0], dir / "delay_vs_size.svg");
  EXPECT_EQ(svgs[1], dir / "sizing_since_alarm.svg");
  const std::string text = ::hrsg::test_support::Slurp(svgs[0]);
  EXPECT_NE(text.find("steady, step"), std::string::npos);
  EXPECT_NE(text.find("f_design"), std::string::npos);
  EXPECT_NE(::hrsg::test_support::Slurp(svgs[1]).find("0.2 kg/s, steady, step"), std::string::npos);
  FdiReport none = rep;
  for (auto& c : none.cells) c.delay = FdiSpreadOf({});
  std::filesystem::remove(dir / "delay_vs_size.svg");
  const auto only_sizing = WriteFdiFigures(none, dir, notes);
  ASSERT_EQ(only_sizing.size(), 1u);
  EXPECT_EQ(only_sizing[0], dir / "sizing_since_alarm.svg");
  EXPECT_FALSE(std::filesystem::exists(dir / "delay_vs_size.svg"));
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("no cell raised an alarm"), std::string::npos) << notes[0];
  try {
    WriteFdiFigures(rep, dir, notes, "/nonexistent/gnuplot");
    ADD_FAILURE() << "no error without gnuplot";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--no-figure"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace hrsg::studies
