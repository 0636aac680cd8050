// Golden traces (tests/data/golden/README.md): short closed-loop runs of two
// shipped scenarios under two arbitrating policies, through
// supervisor::RunScenario (the truth plant, as `hrsg run`), whose decision
// log must not change without a stated reason:
//   <run>.events.csv      events.csv as written, byte for byte;
//   <run>.timeseries.csv  every 10th row of timeseries.csv (t_s = 0, 10, ...),
//                         the columns of the decision: t_s, active tuner,
//                         u_cmd, the applied gains, the alarm and the input
//                         quality, cells as written.
// A difference fails with the first differing line. HRSG_UPDATE_GOLDEN=1
// rewrites the files instead (and says so); the commit that does must state
// why the trace changed.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"
#include "tests/support/fixtures.h"
#include "tests/support/golden.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
namespace ts = ::hrsg::test_support;

struct GoldenRun {
  std::string name;      ///< file stem under tests/data/golden and the test's name
  std::string scenario;  ///< under scenarios/
  std::string policy;
  double duration_s;     ///< the shipped scenario cut to this (its first events)
};

// leak_step: steady until the 0.25 kg/s leak at 1000 s; 1300 s hold the
// alarm and the arbitration's answer to it. sensor_faults_load_change: the
// exhaust ramp over 1000-1300 s and back over 2000-2300 s, and every one of
// its six sensor faults (y NaN, spike, frozen; T_gt dropout; x2 out of
// range; steam flow -Inf at 3300-3310 s) with its recovery: 3400 s.
const std::vector<GoldenRun>& Runs() {
  static const std::vector<GoldenRun> runs{
      {"leak_step__simplex_pinn", "leak_step.toml", "simplex:pinn", 1300.0},
      {"leak_step__transient_pinn_lstm", "leak_step.toml", "transient:pinn+lstm", 1300.0},
      {"sensor_faults_load_change__simplex_pinn", "sensor_faults_load_change.toml", "simplex:pinn", 3400.0},
      {"sensor_faults_load_change__transient_pinn_lstm", "sensor_faults_load_change.toml", "transient:pinn+lstm",
       3400.0},
  };
  return runs;
}

constexpr int kDecimation = 10;
const std::vector<std::string> kColumns{"t_s", "active", "u_cmd_kg_s", "kp", "ki", "kff", "alarm", "quality"};

/// Every kDecimation-th data row of timeseries.csv, the kColumns only.
std::string DecimatedTimeseries(const fs::path& file) {
  const ts::Csv csv = ts::ReadCsv(file);
  std::vector<int> cols;
  for (const auto& c : kColumns) {
    cols.push_back(csv.Col(c));
    if (cols.back() < 0) ADD_FAILURE() << file << " has no column " << c;
  }
  std::string out;
  for (size_t i = 0; i < kColumns.size(); ++i) out += (i ? "," : "") + kColumns[i];
  out += '\n';
  for (size_t r = 0; r < csv.rows.size(); r += kDecimation) {
    for (size_t i = 0; i < cols.size(); ++i) {
      if (i) out += ',';
      if (cols[i] >= 0) out += csv.rows[r].at(static_cast<size_t>(cols[i]));
    }
    out += '\n';
  }
  return out;
}

void PrintTo(const GoldenRun& r, std::ostream* os) { *os << r.name << " (" << r.scenario << ", " << r.policy << ")"; }

class GoldenTrace : public ::testing::TestWithParam<GoldenRun> {};

TEST_P(GoldenTrace, DecisionLogIsUnchanged) {
  const GoldenRun& run = GetParam();
  const ts::ScratchDir dir("hrsg_golden_trace_test", run.name);
  scenarios::Scenario sc = ts::LoadShippedScenario(run.scenario);
  sc.duration_s = run.duration_s;
  RunOptions opt;
  opt.policy = run.policy;
  opt.out_dir = dir.path().string();
  const RunResult res = RunScenario(sc, opt);
  ASSERT_EQ(res.steps, static_cast<long>(run.duration_s / sc.dt_s));
  ASSERT_TRUE(fs::exists(dir / "kpis.json")) << "the run did not complete";

  const std::pair<std::string, std::string> outputs[] = {
      {run.name + ".events.csv", ts::Slurp(dir / "events.csv")},
      {run.name + ".timeseries.csv", DecimatedTimeseries(dir / "timeseries.csv")},
  };
  for (const auto& [file, actual] : outputs) {
    ASSERT_FALSE(actual.empty()) << file;
    const ts::GoldenCheck c = ts::CheckGolden(ts::GoldenDir() / file, actual);
    if (c.rewritten) {
      std::printf("[golden] %s\n", c.message.c_str());
      RecordProperty("rewritten_" + file, c.message);
    }
    EXPECT_TRUE(c.ok) << c.message;
  }
}

INSTANTIATE_TEST_SUITE_P(Shipped, GoldenTrace, ::testing::ValuesIn(Runs()),
                         [](const ::testing::TestParamInfo<GoldenRun>& p) { return p.param.name; });

}  // namespace
}  // namespace hrsg::supervisor
