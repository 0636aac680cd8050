// Replay data quality through the loop's input-quality flags (docs/reliability.md
// T07, T08): gaps in a recorded CSV reach the loop as missing samples (GAP on
// every channel, start and end events with the duration), nothing is
// interpolated or computed on fabricated data, the command is held and then
// handed to the operator; backward and duplicate rows are rejected with their
// line numbers; a forward jump is a GAP; the laws never integrate a raw dt.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "plant/csv_table.h"
#include "scenarios/scenario.h"
#include "supervisor/replay.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

fs::path TestDir(const std::string& leaf) {
  fs::path d = fs::temp_directory_path() / ("hrsg_replay_quality_" + std::to_string(::getpid())) / leaf;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// A live run of the load change (seed 1) long enough for T07's rows 3000-3059.
const fs::path& LiveRun() {
  static const fs::path dir = [] {
    scenarios::Scenario sc =
        scenarios::LoadScenario((fs::path(HRSG_SOURCE_DIR) / "scenarios" / "load_ramp.toml").string());
    sc.seed = 1;
    sc.duration_s = 3300.0;
    const fs::path d = TestDir("live");
    RunOptions o;
    o.policy = "fixed:pi";
    o.plant = "reduced";
    o.out_dir = d.string();
    RunScenario(sc, o);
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

size_t ColumnIndex(const std::vector<std::string>& lines, const std::string& name) {
  const auto header = Split(lines[0]);
  size_t c = 0;
  while (c < header.size() && header[c] != name) ++c;
  return c;
}

ReplayOptions Options(const std::string& out = "") {
  ReplayOptions o;
  o.policy = "fixed:pi";
  o.estimator_model = "reduced";
  o.seed = 1;
  o.out_dir = out;
  return o;
}

std::vector<Event> Kind(const RunResult& r, const std::string& kind) {
  std::vector<Event> out;
  for (const auto& e : r.events)
    if (e.kind == kind) out.push_back(e);
  return out;
}

TEST(ReplayQualityT07, GapsAreGapFlagsWithStartAndDurationAndNothingIsFabricated) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  // Delete data rows 3000..3059 (60 rows) and row 3150 (1 row).
  lines.erase(lines.begin() + 1 + 3150);
  lines.erase(lines.begin() + 1 + 3000, lines.begin() + 1 + 3060);
  const fs::path dir = TestDir("t07");
  WriteLines(dir / "gappy.csv", lines);
  const RunResult r = ReplayRecording((dir / "gappy.csv").string(), Options((dir / "out").string()));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->gaps, 2);
  // Every gap reaches the loop as a GAP on y, with its start and, at the end,
  // the episode's duration.
  std::vector<Event> starts, ends;
  for (const auto& e : Kind(r, "input_quality")) {
    if (e.to == "y:gap") starts.push_back(e);
    if (e.from == "y:gap") ends.push_back(e);
  }
  ASSERT_EQ(starts.size(), 2u);
  ASSERT_EQ(ends.size(), 2u);
  EXPECT_EQ(starts[0].t_s, 3000.0);
  EXPECT_EQ(starts[0].reason, "INPUT_GAP");
  EXPECT_EQ(starts[1].t_s, 3150.0);
  EXPECT_NE(ends[0].evidence.find("\"duration_s\":"), std::string::npos) << ends[0].evidence;
  const double gaps_ratio = static_cast<double>(starts.size()) / 2.0;
  EXPECT_EQ(gaps_ratio, 1.0);

  // No step computed on fabricated data: in every gap step y is missing, the
  // estimator takes nothing, the PI's would-be command holds and the quality
  // says hold (then operator once the hold exceeds t_hold_s).
  const auto t = plant::CsvTable::Read((dir / "out" / "timeseries.csv").string());
  const size_t ct = t.Column("t_s"), cy = t.Column("y_meas_c"), cs = t.Column("estimator_status"),
               cu = t.Column("pi_u_kg_s"), cq = t.Column("quality"), cqy = t.Column("q_y");
  ASSERT_NE(cq, plant::CsvTable::npos);
  int fabricated = 0, gap_steps = 0, operator_steps = 0;
  std::string u_before;
  for (size_t row = 0; row < t.rows(); ++row) {
    const double ts = std::stod(t.Cell(row, ct));
    const bool in_gap = (ts >= 3000.0 && ts < 3060.0) || ts == 3150.0;
    if (ts == 2999.0 || ts == 3149.0) u_before = t.Cell(row, cu);
    if (!in_gap) continue;
    ++gap_steps;
    const std::string y = t.Cell(row, cy);
    const bool y_missing = y.empty() || y == "nan" || y == "NaN";
    const bool computed = t.Cell(row, cs) == "ok" || t.Cell(row, cu) != u_before || !y_missing;
    fabricated += computed;
    EXPECT_EQ(t.Cell(row, cqy), "gap") << ts;
    EXPECT_TRUE(t.Cell(row, cq) == "hold_last_good" || t.Cell(row, cq) == "operator") << ts << " " << t.Cell(row, cq);
  }
  for (size_t row = 0; row < t.rows(); ++row) operator_steps += t.Cell(row, cq) == "operator";
  EXPECT_EQ(gap_steps, 61);
  EXPECT_EQ(fabricated, 0);
  // The 60-step gap plus the n_good re-qualification exceed t_hold_s = 60 s:
  // the replay's would-be controller hands over to the operator.
  EXPECT_GT(operator_steps, 0);
  const auto fb = Kind(r, "input_fallback");
  ASSERT_GE(fb.size(), 2u);
  EXPECT_EQ(fb[0].to, "hold_last_good");
  EXPECT_EQ(fb[0].reason, "INPUT_GAP");
  EXPECT_EQ(fb[1].to, "operator");
  EXPECT_EQ(fb[1].reason, "HOLD_TIMEOUT");
  std::printf("FIGURE T07: gaps detected / injected = %.1f; control steps computed on fabricated data = %d of %d gap "
              "steps; operator steps = %d\n",
              gaps_ratio, fabricated, gap_steps, operator_steps);
}

TEST(ReplayQualityT08, BackwardDuplicateAndJumpingTimestamps) {
  auto lines = ReadLines(LiveRun() / "timeseries.csv");
  const size_t ct = ColumnIndex(lines, "t_s");
  // Rows from data row 2000 on jump by +3600 s; a duplicate of data row 1000;
  // a row 5 s back in time after data row 1500.
  for (size_t i = 1 + 2000; i < lines.size(); ++i) {
    auto f = Split(lines[i]);
    f[ct] = std::to_string(std::stod(f[ct]) + 3600.0);
    lines[i] = Join(f);
  }
  auto back = Split(lines[1 + 1500]);
  back[ct] = std::to_string(std::stod(back[ct]) - 5.0);
  lines.insert(lines.begin() + 1 + 1501, Join(back));        // file line 1503
  lines.insert(lines.begin() + 1 + 1001, lines[1 + 1000]);  // file line 1003
  const fs::path dir = TestDir("t08");
  WriteLines(dir / "times.csv", lines);
  const RunResult r = ReplayRecording((dir / "times.csv").string(), Options((dir / "out").string()));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->rejected_rows, 2);
  const auto rejected = Kind(r, "data_rejected");
  ASSERT_EQ(rejected.size(), 2u);
  EXPECT_NE(rejected[0].evidence.find("times.csv:1003"), std::string::npos) << rejected[0].evidence;
  EXPECT_NE(rejected[1].evidence.find("times.csv:1504"), std::string::npos) << rejected[1].evidence;
  // The jump is a gap, held as missing samples (at most max_hold_steps).
  EXPECT_EQ(r.replay->gaps, 1);
  bool jump_gap = false;
  for (const auto& e : Kind(r, "input_quality")) jump_gap |= e.to == "y:gap" && e.t_s == 2000.0;
  EXPECT_TRUE(jump_gap);
  // The laws only ever integrate the nominal dt: every evaluated step is one
  // dt after the previous one.
  const auto t = plant::CsvTable::Read((dir / "out" / "timeseries.csv").string());
  const size_t c = t.Column("t_s");
  long off_dt = 0;
  for (size_t row = 1; row < t.rows(); ++row)
    off_dt += std::stod(t.Cell(row, c)) - std::stod(t.Cell(row - 1, c)) != 1.0;
  EXPECT_EQ(off_dt, 0);

  // Skip: the row after the jump is evaluated on the regular time axis but
  // flagged GAP.
  ReplayOptions skip = Options((dir / "skip").string());
  skip.gaps = GapPolicy::kSkip;
  const RunResult rs = ReplayRecording((dir / "times.csv").string(), skip);
  bool skip_gap = false;
  for (const auto& e : Kind(rs, "input_quality")) skip_gap |= e.to == "y:gap" && e.reason == "INPUT_GAP";
  EXPECT_TRUE(skip_gap);

  // Refuse: the first bad row stops the replay with its line.
  ReplayOptions refuse = Options();
  refuse.gaps = GapPolicy::kRefuse;
  try {
    ReplayRecording((dir / "times.csv").string(), refuse);
    ADD_FAILURE() << "refuse accepted a duplicate timestamp";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("times.csv:1003"), std::string::npos) << e.what();
  }
  std::printf("FIGURE T08: integrator updates with dt != 1 s = %ld; rejected rows = %ld (injected 2)\n", off_dt,
              r.replay->rejected_rows);
}

}  // namespace
}  // namespace hrsg::supervisor
