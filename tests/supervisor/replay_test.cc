// Tests of supervisor/replay: a live run's own timeseries.csv, replayed with
// the run's seed, reproduces every shadow proposal column and f_hat exactly;
// gaps, duplicate and backward timestamps and bad cells are counted equal to
// what was injected, never computed on, and refused with the line when asked;
// missing columns are named; role mapping works on a renamed header.
#include "supervisor/replay.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "plant/csv_table.h"
#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "supervisor/tuner_registry.h"
#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

fs::path TestDir(const std::string& leaf) {
  const fs::path d = fs::temp_directory_path() / ("hrsg_replay_test_" + std::to_string(::getpid())) / leaf;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// A short leak run (the alarm, f_hat and the learning tuner all move).
scenarios::Scenario ShortLeak() {
  return scenarios::ParseScenario(R"(
name = "replay-short"
duration_s = 700.0
dt_s = 1.0
seed = 11
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [100, 530.0], [300, 550.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 200.0
size_kg_s = 0.25
[sensors]
temperature_noise_sd_c = 0.05
[kpi]
from_s = 0.0
)",
                                  "replay-short.toml");
}

/// The live run, made once for every test.
const fs::path& LiveRun() {
  static const fs::path dir = [] {
    const fs::path d = TestDir("live");
    RunOptions o;
    o.policy = "fixed:pi";
    o.plant = "reduced";
    o.out_dir = d.string();
    RunScenario(ShortLeak(), o);
    return d;
  }();
  return dir;
}

using test_support::ReadLines;

void WriteLines(const fs::path& p, const std::vector<std::string>& lines) {
  std::ofstream out(p);
  for (const auto& l : lines) out << l << '\n';
}

/// timeseries.csv has no quoted fields: its cells as they are.
std::vector<std::string> Split(const std::string& line) { return test_support::SplitCsvLine(line); }

std::string Join(const std::vector<std::string>& f) {
  std::string s;
  for (size_t i = 0; i < f.size(); ++i) {
    if (i) s += ',';
    s += f[i];
  }
  return s;
}

/// Index of the column `name` in the header line.
size_t ColumnIndex(const std::vector<std::string>& lines, const std::string& name) {
  const auto header = Split(lines[0]);
  size_t c = 0;
  while (c < header.size() && header[c] != name) ++c;
  return c;
}

/// Sets the cell (data row `row`, column `name`) in a copy of the lines.
void SetCell(std::vector<std::string>& lines, size_t row, const std::string& name, const std::string& value) {
  const auto header = Split(lines[0]);
  size_t c = 0;
  while (c < header.size() && header[c] != name) ++c;
  ASSERT_LT(c, header.size()) << name;
  auto f = Split(lines[row + 1]);
  f[c] = value;
  lines[row + 1] = Join(f);
}

ReplayOptions Options(const std::string& out = "") {
  ReplayOptions o;
  o.policy = "fixed:pi";
  o.estimator_model = "reduced";
  o.seed = 11;  // the run's seed (kpis.json)
  o.out_dir = out;
  return o;
}

std::vector<std::string> ShadowColumns() {
  std::vector<std::string> cols{"f_hat_kg_s"};
  for (const auto& id : TunerIds())
    for (const char* suffix : {"_kp", "_ki", "_kff", "_u_kg_s"}) {
      std::string c = id;
      c += suffix;
      cols.push_back(c);
    }
  return cols;
}

TEST(Replay, ReproducesEveryShadowProposalOfTheLiveRunExactly) {
  const fs::path out = TestDir("same");
  const RunResult r = ReplayRecording((LiveRun() / "timeseries.csv").string(), Options(out.string()));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->gaps, 0);
  EXPECT_EQ(r.replay->rejected_rows, 0);
  EXPECT_EQ(r.replay->invalid_cells, 0);
  EXPECT_EQ(r.steps, 700);
  const auto live = plant::CsvTable::Read((LiveRun() / "timeseries.csv").string());
  const auto again = plant::CsvTable::Read((out / "timeseries.csv").string());
  ASSERT_EQ(live.rows(), again.rows());
  int moving = 0;
  for (const auto& col : ShadowColumns()) {
    const size_t a = live.Column(col), b = again.Column(col);
    ASSERT_NE(a, plant::CsvTable::npos) << col;
    ASSERT_NE(b, plant::CsvTable::npos) << col;
    for (size_t row = 0; row < live.rows(); ++row)
      ASSERT_EQ(live.Cell(row, a), again.Cell(row, b)) << col << " at data row " << row;
    moving += live.Cell(0, a) != live.Cell(live.rows() - 1, a);
  }
  EXPECT_GE(moving, 3) << "f_hat, the commands and the learning tuner's gains should move";
  // The alarm was raised in the replay as in the live run.
  EXPECT_TRUE(r.fault.detected);
}

TEST(Replay, ACoverPolicysChoicesAreReproducedExactly) {
  // transient:pinn+lstm decides on each tuner's gain motion over 30 s, a
  // history the supervisor keeps: the replay must rebuild it from the same
  // proposals and choose the same tuner on every row.
  const fs::path live_dir = TestDir("cover_live"), out = TestDir("cover_replay");
  RunOptions ro;
  ro.policy = "transient:pinn+lstm";
  ro.plant = "reduced";
  ro.out_dir = live_dir.string();
  const RunResult live_run = RunScenario(ShortLeak(), ro);
  ReplayOptions o = Options(out.string());
  o.policy = "transient:pinn+lstm";
  ReplayRecording((live_dir / "timeseries.csv").string(), o);
  const auto live = plant::CsvTable::Read((live_dir / "timeseries.csv").string());
  const auto again = plant::CsvTable::Read((out / "timeseries.csv").string());
  ASSERT_EQ(live.rows(), again.rows());
  std::vector<std::string> cols = ShadowColumns();
  cols.push_back("active");
  for (const auto& col : cols) {
    const size_t a = live.Column(col), b = again.Column(col);
    ASSERT_NE(a, plant::CsvTable::npos) << col;
    ASSERT_NE(b, plant::CsvTable::npos) << col;
    for (size_t row = 0; row < live.rows(); ++row)
      ASSERT_EQ(live.Cell(row, a), again.Cell(row, b)) << col << " at data row " << row;
  }
  // The run used the cover: the LSTM and the PINN both drove.
  int lstm = 0, pinn = 0;
  const size_t act = live.Column("active");
  for (size_t row = 0; row < live.rows(); ++row) {
    lstm += live.Cell(row, act) == "lstm";
    pinn += live.Cell(row, act) == "pinn";
  }
  EXPECT_GT(lstm, 30);
  EXPECT_GT(pinn, 0);
  EXPECT_GE(live_run.switch_count, 2);
}

TEST(Replay, GapsAreCountedHeldInvalidAndRefusedWithTheLine) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  // Delete data rows 300..359 (a 60-row gap) and row 450 (a 1-row gap).
  lines.erase(lines.begin() + 1 + 450);
  lines.erase(lines.begin() + 1 + 300, lines.begin() + 1 + 360);
  const fs::path dir = TestDir("gaps");
  WriteLines(dir / "gappy.csv", lines);
  const RunResult r = ReplayRecording((dir / "gappy.csv").string(), Options((dir / "hold").string()));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->gaps, 2);
  EXPECT_EQ(r.replay->gap_steps, 61);
  EXPECT_EQ(r.replay->invalid_steps, 61);  // every held step flagged invalid
  EXPECT_EQ(r.steps, 700);                 // the held steps are evaluated, flagged
  int gap_events = 0;
  for (const auto& e : r.events) gap_events += e.kind == "data_gap";
  EXPECT_EQ(gap_events, 2);
  // No step was computed on fabricated data: in every held step the
  // measurements are invalid, the estimator did not take them and no
  // learning tuner's gains moved.
  const auto t = plant::CsvTable::Read((dir / "hold" / "timeseries.csv").string());
  const size_t ct = t.Column("t_s"), cy = t.Column("y_meas_c"), cs = t.Column("estimator_status"),
               ck = t.Column("pinn_kp");
  ASSERT_NE(cs, plant::CsvTable::npos);
  int held = 0;
  for (size_t row = 0; row < t.rows(); ++row) {
    const double ts = std::stod(t.Cell(row, ct));
    const bool in_gap = (ts >= 300.0 && ts < 360.0) || ts == 450.0;
    if (!in_gap) continue;
    ++held;
    const std::string y = t.Cell(row, cy);
    EXPECT_TRUE(y.empty() || y == "nan" || y == "NaN") << "t " << ts << ": y '" << y << "'";
    EXPECT_NE(t.Cell(row, cs), "ok") << "t " << ts;
    EXPECT_EQ(t.Cell(row, ck), t.Cell(row - 1, ck)) << "t " << ts;
  }
  EXPECT_EQ(held, 61);

  ReplayOptions refuse = Options();
  refuse.gaps = GapPolicy::kRefuse;
  try {
    ReplayRecording((dir / "gappy.csv").string(), refuse);
    ADD_FAILURE() << "refuse accepted a gap";
  } catch (const std::runtime_error& e) {
    // The first row after the 60-row gap (t = 360 s) is data row 300, file line 302.
    EXPECT_NE(std::string(e.what()).find("gappy.csv:302"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gap"), std::string::npos) << e.what();
  }
}

// A corrupt timestamp far in the future must not make "hold" fabricate steps
// without end: the gap is held for max_hold_steps, then the replay resumes.
TEST(Replay, AHugeTimestampJumpIsHeldAtMostMaxHoldStepsThenResumes) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  const size_t ct = ColumnIndex(lines, "t_s");
  for (size_t i = 1 + 500; i < lines.size(); ++i) {  // rows 500.. jump by 1e12 s
    auto cells = Split(lines[i]);
    cells[ct] = std::to_string(std::stod(cells[ct]) + 1e12);
    std::string joined;
    for (size_t c = 0; c < cells.size(); ++c) joined += (c ? "," : "") + cells[c];
    lines[i] = joined;
  }
  const fs::path dir = TestDir("jump");
  WriteLines(dir / "jump.csv", lines);
  ReplayOptions opt = Options();
  opt.max_hold_steps = 120;
  const RunResult r = ReplayRecording((dir / "jump.csv").string(), opt);
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->gaps, 1);
  EXPECT_EQ(r.replay->gap_steps, 120);
  EXPECT_EQ(r.replay->invalid_steps, 120);
  EXPECT_EQ(r.steps, 700 + 120);  // every row evaluated, plus the capped hold
  opt.max_hold_steps = -1;
  EXPECT_THROW(ReplayRecording((dir / "jump.csv").string(), opt), std::invalid_argument);
}

TEST(Replay, DuplicateAndBackwardTimestampsRejectedWithTheirLines) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  // A duplicate of data row 100 after it, and later a row 5 s back in time.
  lines.insert(lines.begin() + 1 + 101, lines[1 + 100]);  // file line 103
  const size_t ct = ColumnIndex(lines, "t_s");
  auto back = Split(lines[1 + 401]);
  back[ct] = std::to_string(std::stod(back[ct]) - 5.0);
  lines.insert(lines.begin() + 1 + 402, Join(back));  // file line 404
  const fs::path dir = TestDir("dups");
  WriteLines(dir / "dups.csv", lines);
  const RunResult r = ReplayRecording((dir / "dups.csv").string(), Options());
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->rejected_rows, 2);
  EXPECT_EQ(r.replay->gaps, 0);
  EXPECT_EQ(r.steps, 700);
  std::vector<std::string> rejected;
  for (const auto& e : r.events)
    if (e.kind == "data_rejected") rejected.push_back(e.evidence);
  ASSERT_EQ(rejected.size(), 2u);
  EXPECT_NE(rejected[0].find("dups.csv:103"), std::string::npos) << rejected[0];
  EXPECT_NE(rejected[1].find("dups.csv:404"), std::string::npos) << rejected[1];

  ReplayOptions refuse = Options();
  refuse.gaps = GapPolicy::kRefuse;
  try {
    ReplayRecording((dir / "dups.csv").string(), refuse);
    ADD_FAILURE() << "refuse accepted a duplicate timestamp";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("dups.csv:103"), std::string::npos) << e.what();
  }
}

TEST(Replay, NaNEmptyAndLocaleCommaCellsCountedInvalid) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  SetCell(lines, 200, "y_meas_c", "NaN");
  SetCell(lines, 201, "x2_meas_c", "");
  SetCell(lines, 202, "tgt_meas_c", "\"1,5\"");
  const fs::path dir = TestDir("cells");
  WriteLines(dir / "cells.csv", lines);
  const RunResult r = ReplayRecording((dir / "cells.csv").string(), Options());
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->invalid_cells, 3);
  EXPECT_EQ(r.replay->invalid_steps, 3);
  EXPECT_EQ(r.replay->gaps, 0);
  int invalid_events = 0;
  for (const auto& e : r.events) invalid_events += e.kind == "data_invalid";
  EXPECT_EQ(invalid_events, 3);

  ReplayOptions refuse = Options();
  refuse.gaps = GapPolicy::kRefuse;
  try {
    ReplayRecording((dir / "cells.csv").string(), refuse);
    ADD_FAILURE() << "refuse accepted a NaN cell";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cells.csv:202"), std::string::npos) << e.what();  // data row 200
    EXPECT_NE(std::string(e.what()).find("y_meas_c"), std::string::npos) << e.what();
  }
}

TEST(Replay, MissingColumnsAreNamed) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  lines[0].replace(lines[0].find("x2_meas_c"), 9, "x2_other");
  const fs::path dir = TestDir("missing");
  WriteLines(dir / "missing.csv", lines);
  try {
    ReplayRecording((dir / "missing.csv").string(), Options());
    ADD_FAILURE() << "accepted a file without x2_meas_c";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("missing column 'x2_meas_c'"), std::string::npos) << what;
    EXPECT_NE(what.find("x2"), std::string::npos) << what;
  }
}

TEST(Replay, RoleMappingWorksOnARenamedHeader) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  lines[0].replace(lines[0].find("y_meas_c"), 8, "TT_final_outlet");
  lines[0].replace(lines[0].find("u_cmd_kg_s"), 10, "FV_spray_cmd");
  const fs::path dir = TestDir("renamed");
  WriteLines(dir / "historian.csv", lines);
  EXPECT_THROW(ReplayRecording((dir / "historian.csv").string(), Options()), std::runtime_error);
  ReplayOptions o = Options((dir / "out").string());
  o.columns = {{"y", "TT_final_outlet"}, {"u", "FV_spray_cmd"}};
  const RunResult r = ReplayRecording((dir / "historian.csv").string(), o);
  EXPECT_EQ(r.steps, 700);
  // Same proposals as the live run.
  const auto live = plant::CsvTable::Read((LiveRun() / "timeseries.csv").string());
  const auto again = plant::CsvTable::Read((dir / "out" / "timeseries.csv").string());
  for (const char* col : {"pinn_kp", "pi_u_kg_s", "f_hat_kg_s"})
    for (size_t row = 0; row < live.rows(); ++row)
      ASSERT_EQ(live.Cell(row, live.Column(col)), again.Cell(row, again.Column(col))) << col << " row " << row;
  ReplayOptions bad = Options();
  bad.columns = {{"temperature", "TT_final_outlet"}};
  EXPECT_THROW(ReplayRecording((dir / "historian.csv").string(), bad), std::invalid_argument);
}

}  // namespace
}  // namespace hrsg::supervisor
