// Tests of what a replay means (issue 22 item 7): the KPI window of a
// replayed run is the run's (from its manifest), so the replay of a run's
// timeseries.csv gives the run's KPIs; without ground truth the fault
// verdict says "alarm at T s, no ground truth", never "not detected"; a
// record sampled every 5 s (a 1 s run decimated) replays with the estimator
// at 5 s, finds the leak and raises no false alarm on a fault-free record;
// an estimator that rejects every sample (a 20 s record, outside the periods
// it can be adapted to) is an event and a warning, never silent.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "plant/csv_table.h"
#include "scenarios/scenario.h"
#include "supervisor/replay.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
using test_support::ReadLines;
using test_support::ScratchDir;

/// leak_step shortened: a 0.25 kg/s leak at 600 s at steady load, KPIs from
/// 500 s (a window that is not the record's start, so a replay that scores
/// from t = 0 differs).
scenarios::Scenario ShortLeakStep(bool leak) {
  std::string text = R"(
name = "replay-semantics"
duration_s = 1500.0
dt_s = 1.0
seed = 44
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [900, 530.0], [1100, 545.0]]
steam_flow_kg_s = [[0, 65.0]]
[sensors]
temperature_noise_sd_c = 0.05
[kpi]
from_s = 500.0
band_c = 1.0
)";
  if (leak) text += "[[faults]]\nkind = \"valve_leak\"\nstart_s = 600.0\nsize_kg_s = 0.25\n";
  return scenarios::ParseScenario(text, "replay-semantics.toml");
}

/// The run of ShortLeakStep under fixed:pi into `dir` (one fixed policy: no
/// policy logic; its command is smooth, so the 5 s record's held command
/// stays close to the 1 s one, see docs/estimator.md).
RunResult RunInto(const fs::path& dir, bool leak) {
  RunOptions o;
  o.policy = "fixed:pi";
  o.out_dir = dir.string();
  return RunScenario(ShortLeakStep(leak), o);
}

/// The scratch folder and the two runs, each made once, when first asked
/// for (every test runs in its own process: only the runs it needs).
struct Runs {
  ScratchDir scratch{"hrsg_replay_semantics_test"};
  fs::path leak_dir = scratch / "leak_run";
  fs::path quiet_dir = scratch / "quiet_run";
  const RunResult& Leak() const {
    static const RunResult r = RunInto(leak_dir, true);
    return r;
  }
  const RunResult& Quiet() const {
    static const RunResult r = RunInto(quiet_dir, false);
    return r;
  }
};
/// The runs, their folders made on first use.
const Runs& TheRuns() {
  static const Runs runs;
  return runs;
}

ReplayOptions Options(const fs::path& out = {}) {
  ReplayOptions o;
  o.policy = "fixed:pi";
  o.seed = 44;
  o.out_dir = out.string();
  return o;
}

/// The header and every `k`-th data row of `in` (rows 0, k, 2k, ...): a
/// historian keeping one sample every k s of a 1 s run.
fs::path Decimated(const fs::path& in, int k, const fs::path& out) {
  const std::vector<std::string> lines = ReadLines(in);
  std::ofstream o(out);
  o << lines.at(0) << '\n';
  for (size_t i = 1; i < lines.size(); i += static_cast<size_t>(k)) o << lines[i] << '\n';
  return out;
}

size_t CountEvents(const RunResult& r, const std::string& kind) {
  size_t n = 0;
  for (const auto& e : r.events) n += e.kind == kind;
  return n;
}

// ---- 1. The KPI window.

TEST(ReplaySemantics, TheKpiWindowOfAReplayedRunIsTheRunsFromItsManifest) {
  const Runs& runs = TheRuns();
  runs.Leak();
  const fs::path data = runs.leak_dir / "timeseries.csv";
  const ReplayKpiWindow w = ResolveReplayKpiWindow(data.string(), "", std::nullopt, std::nullopt);
  EXPECT_EQ(w.source, "manifest");
  EXPECT_EQ(w.manifest_path, (runs.leak_dir / "manifest.json").string());
  EXPECT_EQ(w.kpi.from_s, 500.0);
  EXPECT_EQ(w.kpi.band_c, 1.0);

  ReplayOptions o = Options();
  o.kpi = w.kpi;
  o.kpi_window = w.source;
  const RunResult rep = ReplayRecording(data.string(), o);
  const ControlKpis& a = runs.Leak().kpis;
  const ControlKpis& b = rep.kpis;
  // The replay scores the recorded true y and the recorded command on the
  // run's own samples: equal to the CSV's shortest round-trip digits.
  ASSERT_GT(a.iae_c_s, 1.0);  // a window with something to score
  EXPECT_EQ(b.samples, a.samples);
  EXPECT_NEAR(b.iae_c_s, a.iae_c_s, 1e-9 * a.iae_c_s);
  EXPECT_NEAR(b.max_overshoot_c, a.max_overshoot_c, 1e-9);
  EXPECT_NEAR(b.max_undershoot_c, a.max_undershoot_c, 1e-9);
  EXPECT_NEAR(b.control_effort_variance, a.control_effort_variance, 1e-9 * a.control_effort_variance + 1e-15);
  EXPECT_NEAR(b.time_outside_5c_s, a.time_outside_5c_s, 1e-9);
  ASSERT_EQ(b.settling_time_s.has_value(), a.settling_time_s.has_value());
  if (a.settling_time_s) {
    EXPECT_NEAR(*b.settling_time_s, *a.settling_time_s, 1e-9);
  }
  ASSERT_TRUE(rep.replay);
  EXPECT_EQ(rep.replay->kpi_window, "manifest");
  EXPECT_TRUE(rep.replay->warnings.empty()) << rep.replay->warnings.front();

  // From t = 0 (the old behaviour) the replay scores the start-up too: not the run's.
  ReplayOptions from0 = Options();
  const RunResult rep0 = ReplayRecording(data.string(), from0);
  EXPECT_GT(rep0.kpis.samples, a.samples);
  ASSERT_TRUE(rep0.replay);
  EXPECT_EQ(rep0.replay->kpi_window, "guessed");
  ASSERT_EQ(rep0.replay->warnings.size(), 1u);
  EXPECT_NE(rep0.replay->warnings[0].find("KPI window guessed"), std::string::npos);
}

TEST(ReplaySemantics, TheKpiWindowOptionWinsAndAStrayRecordIsGuessed) {
  const Runs& runs = TheRuns();
  runs.Leak();
  const fs::path data = runs.leak_dir / "timeseries.csv";
  const ReplayKpiWindow opt = ResolveReplayKpiWindow(data.string(), "", 700.0, std::nullopt);
  EXPECT_EQ(opt.source, "option");
  EXPECT_EQ(opt.kpi.from_s, 700.0);
  EXPECT_EQ(opt.kpi.band_c, 1.0);  // the manifest's

  // A copy under another name has no manifest beside it that counts...
  const fs::path stray = runs.scratch / "export.csv";
  fs::copy_file(data, stray, fs::copy_options::overwrite_existing);
  const ReplayKpiWindow guessed = ResolveReplayKpiWindow(stray.string(), "", std::nullopt, 2.0);
  EXPECT_EQ(guessed.source, "guessed");
  EXPECT_EQ(guessed.kpi.from_s, 0.0);
  EXPECT_EQ(guessed.kpi.band_c, 2.0);
  // ... unless it is named.
  const ReplayKpiWindow named =
      ResolveReplayKpiWindow(stray.string(), (runs.leak_dir / "manifest.json").string(), std::nullopt, std::nullopt);
  EXPECT_EQ(named.source, "manifest");
  EXPECT_EQ(named.kpi.from_s, 500.0);

  // A manifest without the window is refused, naming the file and the key.
  const fs::path bad = runs.scratch / "bad_manifest.json";
  std::ofstream(bad) << R"({"kind": "run", "config": {"scenario": {"loaded": {"kpi": {"band_c": 1.0}}}}})";
  try {
    ResolveReplayKpiWindow(stray.string(), bad.string(), std::nullopt, std::nullopt);
    ADD_FAILURE() << "a manifest without kpi.from_s was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("config.scenario.loaded.kpi.from_s"), std::string::npos) << e.what();
  }
}

// ---- 2. No ground truth.

TEST(ReplaySemantics, WithoutGroundTruthTheVerdictSaysAlarmAtTNoGroundTruth) {
  const Runs& runs = TheRuns();
  runs.Leak();
  const fs::path data = runs.leak_dir / "timeseries.csv";
  ReplayOptions o = Options();
  o.columns["leak_true"] = "no_such_column";  // a historian export: no true leak
  const RunResult r = ReplayRecording(data.string(), o);
  EXPECT_FALSE(r.fault.ground_truth);
  ASSERT_TRUE(r.fault.first_alarm_s);
  EXPECT_GT(*r.fault.first_alarm_s, 600.0);
  EXPECT_LT(*r.fault.first_alarm_s, 700.0);
  std::ostringstream want;
  want << "alarm at " << *r.fault.first_alarm_s << " s, no ground truth";
  EXPECT_EQ(FaultVerdict(r.fault), want.str());

  const std::string table = KpiTable({r});
  EXPECT_NE(table.find("| " + want.str() + " | - | - |"), std::string::npos) << table;
  EXPECT_NE(table.find("| unknown |"), std::string::npos) << table;
  EXPECT_EQ(table.find("| no |"), std::string::npos) << table;
  EXPECT_EQ(table.find("nan"), std::string::npos) << table;

  const auto j = nlohmann::json::parse(KpisJson(r));
  EXPECT_EQ(j.at("fault").at("ground_truth"), false);
  EXPECT_EQ(j.at("fault").at("first_alarm_s"), *r.fault.first_alarm_s);
  EXPECT_EQ(j.at("fault").at("verdict"), want.str());

  // With the record's true leak: the usual verdict, the same alarm.
  const RunResult t = ReplayRecording(data.string(), Options());
  EXPECT_TRUE(t.fault.ground_truth);
  ASSERT_TRUE(t.fault.alarm_time_s);
  EXPECT_EQ(*t.fault.alarm_time_s, *r.fault.first_alarm_s);
  EXPECT_EQ(FaultVerdict(t.fault).rfind("detected at ", 0), 0u) << FaultVerdict(t.fault);
  EXPECT_NE(KpiTable({t}).find("| yes |"), std::string::npos);
}

TEST(ReplaySemantics, VerdictWordsOfSimulatedRuns) {
  FaultKpis f;
  EXPECT_EQ(FaultVerdict(f), "no leak, no alarm");
  f.false_alarms = 2;
  EXPECT_EQ(FaultVerdict(f), "no leak, 2 false alarms");
  f.false_alarms = 0;
  f.onset_s = 1000.0;
  EXPECT_EQ(FaultVerdict(f), "missed (leak from 1000 s)");
  f.detected = true;
  f.alarm_time_s = 1008.0;
  f.detection_delay_s = 8.0;
  EXPECT_EQ(FaultVerdict(f), "detected at 1008 s, delay 8 s");
  f.ground_truth = false;
  f.first_alarm_s = 1008.0;
  EXPECT_EQ(FaultVerdict(f), "alarm at 1008 s, no ground truth");
  f.first_alarm_s.reset();
  EXPECT_EQ(FaultVerdict(f), "no alarm, no ground truth");
}

// ---- 3. Records sampled every 5 s.

TEST(ReplaySemantics, ALeakInARecordSampledEvery5sIsDetected) {
  const Runs& runs = TheRuns();
  runs.Leak();
  const fs::path data = Decimated(runs.leak_dir / "timeseries.csv", 5, runs.scratch / "leak_5s.csv");
  const RunResult r = ReplayRecording(data.string(), Options());
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->estimator_period_s, 5.0);
  EXPECT_EQ(r.replay->rows, 300);
  EXPECT_EQ(r.replay->gaps, 0);
  // Nothing rejected but the warm-up's and the step after it (none are "input_invalid").
  EXPECT_EQ(r.replay->estimator_rejected_steps, 0);
  EXPECT_EQ(CountEvents(r, "estimator_rejecting"), 0u);
  EXPECT_TRUE(r.fault.detected) << FaultVerdict(r.fault);
  EXPECT_EQ(r.fault.false_alarms, 0);
  ASSERT_TRUE(r.fault.detection_delay_s);
  // docs/estimator.md "Records sampled slower than the control step": 15 s
  // (three samples) for 0.25 kg/s, against 7 s at 1 s.
  EXPECT_LE(*r.fault.detection_delay_s, 30.0);
  // Sized within 10 % after the transient (the 1 s run's tolerance band).
  EXPECT_NEAR(r.fault.f_hat_final_kg_s, 0.25, 0.025);
}

TEST(ReplaySemantics, AFaultFreeRecordSampledEvery5sRaisesNoAlarm) {
  const Runs& runs = TheRuns();
  ASSERT_EQ(runs.Quiet().fault.alarms, 0);  // nor did the 1 s run
  const fs::path data = Decimated(runs.quiet_dir / "timeseries.csv", 5, runs.scratch / "quiet_5s.csv");
  const fs::path out = runs.scratch / "replay_quiet_5s";
  const RunResult r = ReplayRecording(data.string(), Options(out));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->estimator_period_s, 5.0);
  EXPECT_EQ(r.replay->estimator_rejected_steps, 0);
  EXPECT_TRUE(r.fault.ground_truth);
  EXPECT_EQ(r.fault.alarms, 0) << FaultVerdict(r.fault);
  EXPECT_FALSE(r.fault.first_alarm_s);
  EXPECT_EQ(FaultVerdict(r.fault), "no leak, no alarm");
  // Under the 1 s design the detector would not have looked at all; here it
  // was fed on every row after the warm-up, through the exhaust step
  // (900..1100 s), and its statistic stayed below h and its size near 0.
  const auto t = plant::CsvTable::Read((out / "timeseries.csv").string());
  const size_t cs = t.Column("statistic"), ch = t.Column("threshold"), cst = t.Column("estimator_status");
  ASSERT_NE(cs, plant::CsvTable::npos);
  double max_ratio = 0.0;
  long ok = 0;
  for (size_t row = 0; row < t.rows(); ++row) {
    if (t.Cell(row, cst) != "ok") continue;
    ++ok;
    max_ratio = std::max(max_ratio, std::stod(t.Cell(row, cs)) / std::stod(t.Cell(row, ch)));
  }
  EXPECT_GT(ok, 250);  // of 300 rows: all but the warm-up (80 s, 16 rows, and the whitening's 24)
  EXPECT_LT(max_ratio, 1.0);
  EXPECT_LT(r.fault.f_hat_final_kg_s, 0.025);  // below the clear level
}

// ---- 4. A detector rejecting every sample.

TEST(ReplaySemantics, AnEstimatorRejectingEverySampleIsAnEventAndAWarning) {
  const Runs& runs = TheRuns();
  runs.Leak();
  const fs::path data = Decimated(runs.leak_dir / "timeseries.csv", 20, runs.scratch / "leak_20s.csv");
  const fs::path out = runs.scratch / "replay_20s";
  const RunResult r = ReplayRecording(data.string(), Options(out));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->estimator_period_s, 1.0);  // 20 s: not adapted, its 1 s design
  EXPECT_EQ(r.replay->estimator_offered_steps, 75);
  EXPECT_EQ(r.replay->estimator_rejected_steps, 75);
  EXPECT_FALSE(r.fault.detected);
  ASSERT_EQ(CountEvents(r, "estimator_rejecting"), 1u);
  for (const auto& e : r.events)
    if (e.kind == "estimator_rejecting") {
      EXPECT_EQ(e.reason, "period_not_adapted");
      EXPECT_NE(e.evidence.find("\"rejected_steps\":75"), std::string::npos) << e.evidence;
    }
  // In events.csv too, and the warning.
  bool in_csv = false;
  for (const auto& line : ReadLines(out / "events.csv"))
    in_csv |= line.find("estimator_rejecting") != std::string::npos;
  EXPECT_TRUE(in_csv);
  ASSERT_FALSE(r.replay->warnings.empty());
  bool warned = false;
  for (const auto& w : r.replay->warnings) warned |= w.find("rejected 75 of 75") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(ReplaySemantics, TheCliWarnsOnStderrAndSaysTheWindowAndTheVerdict) {
  const Runs& runs = TheRuns();
  runs.Leak();
  const fs::path data = runs.scratch / "leak_20s.csv";
  if (!fs::exists(data)) Decimated(runs.leak_dir / "timeseries.csv", 20, data);
  const fs::path out = runs.scratch / "cli_20s";
  const auto res = test_support::RunCli("replay " + test_support::ShellQuoted(data) +
                                            " --policy fixed:pi --no-report --column leak_true=none --out " +
                                            test_support::ShellQuoted(out),
                                        runs.scratch.path());
  EXPECT_EQ(res.exit_code, 0) << res.err;
  EXPECT_NE(res.err.find("hrsg: warning: KPI window guessed"), std::string::npos) << res.err;
  EXPECT_NE(res.err.find("hrsg: warning: the leak estimator rejected 75 of 75"), std::string::npos) << res.err;
  EXPECT_NE(res.out.find("no alarm, no ground truth"), std::string::npos) << res.out;

  // The run's own folder: the manifest's window, no warning (--quiet: no
  // progress lines either, so stderr is empty).
  const auto run = test_support::RunCli("replay " + test_support::ShellQuoted(runs.leak_dir / "timeseries.csv") +
                                            " --policy fixed:pi --seed 44 --no-report --quiet --out " +
                                            test_support::ShellQuoted(runs.scratch / "cli_1s"),
                                        runs.scratch.path());
  EXPECT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(run.err, "");
  EXPECT_NE(run.out.find("KPIs from t = 500 s (manifest "), std::string::npos) << run.out;
  const auto j = nlohmann::json::parse(test_support::Slurp(runs.scratch / "cli_1s" / "kpis.json"));
  EXPECT_NEAR(j.at("iae_c_s").get<double>(), runs.Leak().kpis.iae_c_s, 1e-9 * runs.Leak().kpis.iae_c_s);
  EXPECT_EQ(j.at("replay").at("kpi_window"), "manifest");
}

}  // namespace
}  // namespace hrsg::supervisor
