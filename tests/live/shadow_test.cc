// Shadow mode (live/shadow.h) on a scripted LiveSource, no network: the same
// decisions as a replay of the same (float32-quantised) record, missed
// periods held and counted, the stop flag, the rolling snapshot against a
// direct KPI computation, and every would-be command finite and inside the
// valve's range under source faults.
#include "live/shadow.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "scenarios/scenario.h"
#include "supervisor/kpis.h"
#include "supervisor/log_reader.h"
#include "supervisor/replay.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::live {
namespace {

namespace fs = std::filesystem;
using test_support::Csv;
using test_support::ReadCsv;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// 300 s on the truth plant with a 0.25 kg/s leak from 120 s: the alarm,
/// f_hat and the learning tuners all move.
scenarios::Scenario ShortLeak() {
  return scenarios::ParseScenario(R"(
name = "shadow-short"
duration_s = 300.0
dt_s = 1.0
seed = 11
[signals]
setpoint_c = [[0, 515.0], [150, 515.0], [151, 518.0]]
exhaust_temp_c = [[0, 530.0], [60, 530.0], [200, 550.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 120.0
size_kg_s = 0.25
[kpi]
from_s = 0.0
)",
                                  "shadow-short.toml");
}

fs::path TestDir(const std::string& leaf) {
  const fs::path d = fs::temp_directory_path() / ("hrsg_shadow_test_" + std::to_string(::getpid())) / leaf;
  fs::remove_all(d);
  return d;
}

/// One period's values as a float32 tag map delivers them.
struct Row {
  double r, y, x2, t_in, tgt, flow, u;
};
double F32(double v) { return static_cast<double>(static_cast<float>(v)); }

/// The recorded run (once), its measured columns quantised to float32.
const std::vector<Row>& Record() {
  static const std::vector<Row> rows = [] {
    const fs::path d = TestDir("record");
    supervisor::RunOptions o;
    o.policy = "fixed:pi";
    o.out_dir = d.string();
    supervisor::RunScenario(ShortLeak(), o);
    const Csv c = ReadCsv(d / "timeseries.csv");
    const auto r = c.Numbers("r_c"), y = c.Numbers("y_meas_c"), x2 = c.Numbers("x2_meas_c"),
               tin = c.Numbers("t_in_meas_c"), tgt = c.Numbers("tgt_meas_c"), fl = c.Numbers("steam_flow_meas_kg_s"),
               u = c.Numbers("u_cmd_kg_s");
    std::vector<Row> out;
    for (size_t i = 0; i < r.size(); ++i)
      out.push_back({F32(r[i]), F32(y[i]), F32(x2[i]), F32(tin[i]), F32(tgt[i]), F32(fl[i]), F32(u[i])});
    return out;
  }();
  return rows;
}

/// The quantised record as a replay reads it: t = k s, the default column names.
fs::path WriteQuantisedRecord(const fs::path& p) {
  fs::create_directories(p.parent_path());
  std::ofstream out(p);
  out << "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s\n" << std::setprecision(17);
  const auto& rec = Record();
  for (size_t k = 0; k < rec.size(); ++k) {
    const Row& w = rec[k];
    out << k << "," << w.r << "," << w.y << "," << w.x2 << "," << w.t_in << "," << w.tgt << "," << w.flow << ","
        << w.u << "\n";
  }
  return p;
}

Tag MakeTag(const std::string& role, int address, const std::string& unit, double lo, double hi) {
  Tag t;
  t.role = role;
  t.address = address;
  t.type = ValueType::kFloat32;
  t.unit = unit;
  t.min = lo;
  t.max = hi;
  t.line = address + 1;
  return t;
}

/// A float32 map of every role with the loop's own plausible ranges.
TagMap TestMap() {
  TagMap m;
  m.origin = "test-tags.toml";
  int a = 0;
  for (auto [role, unit, lo, hi] : {std::tuple{"y", "degC", 250.0, 650.0}, std::tuple{"x2", "degC", 200.0, 650.0},
                                    std::tuple{"t_in", "degC", 0.0, 700.0}, std::tuple{"tgt", "degC", 0.0, 800.0},
                                    std::tuple{"steam_flow", "kg/s", 0.0, 200.0}, std::tuple{"u", "kg/s", 0.0, 2.0},
                                    std::tuple{"r", "degC", 300.0, 600.0}}) {
    m.tags[role] = MakeTag(role, a, unit, lo, hi);
    a += 2;
  }
  return m;
}

/// Serves the record one row per poll (the last row again past its end), as
/// a lock-step unit would; `fault` may change a poll's sample and add
/// events, `before` runs first (a stall, the stop flag).
class ScriptedSource : public LiveSource {
 public:
  std::function<void(long, LiveSample&, std::vector<SourceEvent>&)> fault;
  std::function<void(long, double)> before;  ///< (poll index, loop time)

  LiveSample Poll(double t_s, Clock::time_point) override {
    const long i = static_cast<long>(counters_.polls++);
    if (before) before(i, t_s);
    const auto& rec = Record();
    const Row& w = rec[std::min(static_cast<size_t>(i), rec.size() - 1)];
    LiveSample s;
    s.m.t_s = t_s;
    s.m.y_c = w.y;
    s.m.x2_c = w.x2;
    s.m.t_in_c = w.t_in;
    s.m.t_gt_c = w.tgt;
    s.m.steam_flow_kg_s = w.flow;
    s.u_kg_s = w.u;
    s.r_c = w.r;
    s.present.fill(true);
    s.connected = true;
    if (fault) fault(i, s, events_);
    if (std::all_of(s.present.begin(), s.present.end(), [](bool b) { return b; })) ++counters_.polls_ok;
    return s;
  }
  std::vector<SourceEvent> TakeEvents() override { return std::exchange(events_, {}); }
  const SourceCounters& counters() const override { return counters_; }

 private:
  SourceCounters counters_;
  std::vector<SourceEvent> events_;
};

ShadowOptions Options(const fs::path& out, long steps) {
  ShadowOptions o;
  o.out_dir = out.string();
  o.speed = 0.0;  // unpaced: the scripted source answers at once
  o.duration_s = static_cast<double>(steps);
  o.status_interval_s = 0.0;
  o.snapshot_interval_s = 0.0;
  return o;
}

long Steps() { return static_cast<long>(Record().size()); }

/// Every would-be command (each tuner's, and the recorded/held u) finite and in [0, 2] kg/s.
void ExpectCommandsFiniteInBounds(const Csv& ts) {
  int checked = 0;
  for (size_t c = 0; c < ts.header.size(); ++c) {
    const std::string& h = ts.header[c];
    if (!(h.size() > 7 && h.ends_with("_u_kg_s")) && h != "u_cmd_kg_s") continue;
    for (double v : ts.Numbers(h)) {
      ASSERT_TRUE(std::isfinite(v)) << h;
      ASSERT_GE(v, 0.0) << h;
      ASSERT_LE(v, 2.0) << h;
      ++checked;
    }
  }
  EXPECT_GT(checked, 0);
}

TEST(Shadow, SameRowsAsTheReplayOfTheQuantisedRecordBitForBit) {
  const fs::path out = TestDir("same"), rep = TestDir("same_replay");
  ScriptedSource src;
  ShadowOptions o = Options(out, Steps());
  o.policy = "transient:pinn+lstm";  // a policy that switches on the tuners' history
  const ShadowResult r = RunShadow(src, TestMap(), o);
  EXPECT_EQ(r.stats.steps, Steps());
  EXPECT_EQ(r.stats.waiting_periods, 0);
  EXPECT_EQ(r.stats.missed_periods, 0);

  supervisor::ReplayOptions ro;
  ro.policy = o.policy;
  ro.out_dir = rep.string();
  ro.kpi_window = "option";
  supervisor::ReplayRecording(WriteQuantisedRecord(TestDir("q") / "record.csv").string(), ro);

  const Csv a = ReadCsv(out / "timeseries.csv"), b = ReadCsv(rep / "timeseries.csv");
  ASSERT_EQ(a.header, b.header);
  ASSERT_EQ(a.rows.size(), static_cast<size_t>(Steps()));
  ASSERT_EQ(a.rows.size(), b.rows.size());
  // Every column: the decisions (active, alarm, f_hat, each tuner's would-be
  // command) and everything else the loop logs.
  for (size_t k = 0; k < a.rows.size(); ++k) ASSERT_EQ(a.rows[k], b.rows[k]) << "data row " << k;
  // The run is not trivial: the detector alarmed and the policy switched.
  const auto alarm = a.Numbers("alarm");
  EXPECT_GT(std::count(alarm.begin(), alarm.end(), 1.0), 10);
  EXPECT_GE(r.run.switch_count, 1);
  EXPECT_EQ(ReadCsv(out / "events.csv").rows, ReadCsv(rep / "events.csv").rows);
  // kpis.json: the loop's KPIs, and the live object.
  std::ifstream in(out / "kpis.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("live").at("steps").get<long>(), Steps());
  EXPECT_EQ(j.at("live").at("stopped").get<std::string>(), "duration");
  EXPECT_EQ(j.at("fault").at("ground_truth").get<bool>(), false);
  EXPECT_EQ(j.at("switch_count").get<int>(), r.run.switch_count);
  std::ifstream rin(rep / "kpis.json");
  const auto jr = nlohmann::json::parse(rin);
  EXPECT_EQ(j.at("iae_c_s"), jr.at("iae_c_s"));
  EXPECT_EQ(j.at("switch_count"), jr.at("switch_count"));
  // Events are not kept in memory: only the last period's remain.
  EXPECT_LT(r.run.events.size(), 5u);
  ExpectCommandsFiniteInBounds(a);
}

TEST(Shadow, MissedPeriodsAreSteppedAsHeldRowsAndCounted) {
  // 200 ms periods (dt 1 s at speed 5); the first poll at or after t = 10 s
  // stalls 700 ms: the two periods after it end before it returns (missed),
  // the poll is late, and the run goes on at the period then running. The
  // machine may make other periods late too (a loaded CI): each is counted
  // and held the same way, so the rules are checked on every episode.
  const fs::path out = TestDir("late");
  ScriptedSource src;
  double stalled_t = -1.0;
  src.before = [&stalled_t](long, double t_s) {
    if (t_s >= 10.0 && stalled_t < 0.0) {
      stalled_t = t_s;
      std::this_thread::sleep_for(std::chrono::milliseconds(700));
    }
  };
  ShadowOptions o = Options(out, 30);
  o.speed = 5.0;
  const ShadowResult r = RunShadow(src, TestMap(), o);
  ASSERT_GE(stalled_t, 10.0);
  EXPECT_EQ(r.stats.periods, 30);
  EXPECT_EQ(r.stats.steps, 30);  // a row per period
  EXPECT_GE(r.stats.late_periods, 1);
  EXPECT_GE(r.stats.missed_periods, 2);
  EXPECT_EQ(static_cast<long>(src.counters().polls), 30 - r.stats.missed_periods);
  const Csv ts = ReadCsv(out / "timeseries.csv");
  ASSERT_EQ(ts.rows.size(), 30u);
  const auto t = ts.Numbers("t_s");
  for (size_t k = 0; k < t.size(); ++k) ASSERT_EQ(t[k], static_cast<double>(k));  // the nominal grid
  // Each episode is an event; the stall's names 2 (or, loaded, 3) missed
  // periods, stepped with no sample: every channel GAP.
  const Csv ev = ReadCsv(out / "events.csv");
  long late = 0, missed_in_events = 0, stall_missed = -1;
  for (const auto& row : ev.rows) {
    if (row[static_cast<size_t>(ev.Col("reason"))] != kShadowLate) continue;
    ++late;
    const auto e = nlohmann::json::parse(row[static_cast<size_t>(ev.Col("evidence"))]);
    missed_in_events += e.at("missed_periods").get<long>();
    if (std::stod(row[static_cast<size_t>(ev.Col("t_s"))]) == stalled_t) stall_missed = e.at("missed_periods").get<long>();
  }
  EXPECT_EQ(late, r.stats.late_episodes);
  EXPECT_GE(stall_missed, 2);
  EXPECT_LE(stall_missed, 3);
  const auto qy = ts.Column("q_y"), qu = ts.Column("q_u");
  for (long k = 1; k <= stall_missed; ++k) {
    EXPECT_EQ(qy[static_cast<size_t>(stalled_t) + static_cast<size_t>(k)], "gap") << k;
    EXPECT_EQ(qu[static_cast<size_t>(stalled_t) + static_cast<size_t>(k)], "gap") << k;
  }
  EXPECT_LE(missed_in_events, r.stats.missed_periods);  // an episode's later late polls add to the count only
  const auto rep = supervisor::ReadLogFile(out / "timeseries.csv");
  EXPECT_EQ(rep.records, 30u);
  ExpectCommandsFiniteInBounds(ts);
}

TEST(Shadow, TheStopFlagFinishesThePeriodAndCommitsLogsAndKpis) {
  const fs::path out = TestDir("stop");
  std::atomic<bool> stop{false};
  ScriptedSource src;
  src.before = [&stop](long i, double) {
    if (i == 40) stop = true;  // as the SIGINT handler does, mid-period
  };
  ShadowOptions o = Options(out, 0);  // no duration: until stopped
  o.stop = &stop;
  std::vector<std::string> status;
  o.status_interval_s = 10.0;
  o.status = [&status](const std::string& line) { status.push_back(line); };
  o.snapshot_interval_s = 10.0;
  o.snapshot_window_s = 10.0;
  const ShadowResult r = RunShadow(src, TestMap(), o);
  EXPECT_TRUE(r.stats.stopped);
  EXPECT_EQ(r.stats.steps, 41);  // the period of the signal is finished
  // A status line every 10 s of unit time: at the ends of the periods 9, 19, 29, 39.
  ASSERT_EQ(status.size(), 4u);
  EXPECT_EQ(status[0].rfind("hrsg shadow: t=9 s ", 0), 0u) << status[0];
  EXPECT_EQ(status[3].rfind("hrsg shadow: t=39 s ", 0), 0u) << status[3];
  for (const auto& line : status) {
    EXPECT_EQ(line.find('\n'), std::string::npos);
    EXPECT_NE(line.find("active "), std::string::npos) << line;
    EXPECT_NE(line.find("; quality good; late 0, missed 0; reconnects 0; polls "), std::string::npos) << line;
  }
  EXPECT_TRUE(fs::exists(out / "timeseries.csv"));
  EXPECT_TRUE(fs::exists(out / "events.csv"));
  EXPECT_FALSE(fs::exists(out / "timeseries.csv.partial"));
  EXPECT_TRUE(fs::exists(out / "manifest.json"));
  EXPECT_EQ(ReadCsv(out / "timeseries.csv").rows.size(), 41u);
  std::ifstream in(out / "kpis.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("live").at("stopped").get<std::string>(), "signal");
  EXPECT_EQ(j.at("live").at("source").at("polls").get<long>(), 41);
  std::ifstream mi(out / "manifest.json");
  EXPECT_EQ(nlohmann::json::parse(mi).at("kind").get<std::string>(), "shadow");
}

/// The file layer with every open of a kpis.snapshot.json.partial failing (ENOSPC).
int OpenFailingSnapshots(const char* path, int flags, int mode) {
  if (std::strstr(path, "kpis.snapshot.json.partial") != nullptr) {
    errno = ENOSPC;
    return -1;
  }
  return supervisor::PosixFileOps().open(path, flags, mode);
}

TEST(Shadow, AFailedSnapshotWriteIsALogErrorAndTheRunAndItsLogsGoOn) {
  const fs::path out = TestDir("snapfail");
  ShadowOptions o = Options(out, 40);
  o.snapshot_interval_s = 10.0;
  o.snapshot_window_s = 10.0;
  supervisor::FileOps ops = supervisor::PosixFileOps();
  ops.open = &OpenFailingSnapshots;
  supervisor::SetFileOpsForTesting(&ops);
  ScriptedSource src;
  ShadowResult r;
  try {
    r = RunShadow(src, TestMap(), o);
  } catch (...) {
    supervisor::SetFileOpsForTesting(nullptr);
    throw;
  }
  supervisor::SetFileOpsForTesting(nullptr);
  EXPECT_EQ(r.stats.steps, 40);
  EXPECT_EQ(r.stats.snapshots, 0);
  EXPECT_EQ(r.stats.snapshot_failures, 5);  // at 10, 20, 30, 40 s of unit time and at the end
  EXPECT_FALSE(fs::exists(out / "kpis.snapshot.json"));
  EXPECT_EQ(ReadCsv(out / "timeseries.csv").rows.size(), 40u);
  const Csv ev = ReadCsv(out / "events.csv");
  long failures = 0;
  for (const auto& row : ev.rows) failures += row[static_cast<size_t>(ev.Col("reason"))] == "LOG_SNAPSHOT_ERROR";
  EXPECT_EQ(failures, 5);
  std::ifstream in(out / "kpis.json");
  EXPECT_EQ(nlohmann::json::parse(in).at("live").at("snapshot_failures").get<long>(), 5);
}

TEST(Shadow, ASnapshotWindowOfMoreThanThirtyDaysAt1sIsRefusedBeforeAnythingIsAllocated) {
  const fs::path out = TestDir("bigwindow");
  ShadowOptions o = Options(out, 10);
  o.snapshot_interval_s = 600.0;
  o.snapshot_window_s = 30.0 * 86400.0;
  o.dt_s = 0.01;  // 2.6e8 samples: 10 GB of ring
  ScriptedSource src;
  try {
    RunShadow(src, TestMap(), o);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--snapshot-window-minutes"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  o.dt_s = 1.0;  // exactly the bound: accepted
  o.duration_s = 5.0;
  EXPECT_EQ(RunShadow(src, TestMap(), o).stats.steps, 5);
}

TEST(Shadow, ABadPolicyIsRefusedBeforeAManifestIsWritten) {
  const fs::path out = TestDir("badpolicy");
  ShadowOptions o = Options(out, 10);
  o.policy = "no-such-policy";
  ScriptedSource src;
  EXPECT_THROW(RunShadow(src, TestMap(), o), std::exception);
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  EXPECT_EQ(src.counters().polls, 0u);
}

TEST(Shadow, TheSnapshotHoldsTheKpisOfTheLastWindowAsComputedFromTheLog) {
  const fs::path out = TestDir("snap");
  ScriptedSource src;
  ShadowOptions o = Options(out, Steps());
  o.policy = "transient:pinn+lstm";
  o.snapshot_interval_s = 50.0;
  o.snapshot_window_s = 80.0;
  const ShadowResult r = RunShadow(src, TestMap(), o);
  EXPECT_EQ(r.stats.snapshots, Steps() / 50 + 1);  // every 50 s, and the final one
  std::ifstream in(out / "kpis.snapshot.json");
  const auto j = nlohmann::json::parse(in);
  const long n = Steps();
  EXPECT_EQ(j.at("t_s").get<double>(), static_cast<double>(n - 1));
  const auto& w = j.at("window");
  EXPECT_EQ(w.at("from_s").get<double>(), static_cast<double>(n - 80));
  // The same window computed directly from timeseries.csv's last 80 rows.
  const Csv ts = ReadCsv(out / "timeseries.csv");
  auto tail = [&](const char* col) {
    const auto v = ts.Numbers(col);
    return std::vector<double>(v.end() - 80, v.end());
  };
  const auto t = tail("t_s"), rr = tail("r_c"), y = tail("y_meas_c"), u = tail("u_cmd_kg_s");
  const supervisor::ControlKpis k = supervisor::ComputeControlKpis(t, rr, y, u, t.front(), 1.0, 1.0);
  EXPECT_EQ(w.at("kpis").at("iae_c_s").get<double>(), k.iae_c_s);
  EXPECT_EQ(w.at("kpis").at("max_overshoot_c").get<double>(), k.max_overshoot_c);
  EXPECT_EQ(w.at("kpis").at("max_undershoot_c").get<double>(), k.max_undershoot_c);
  EXPECT_EQ(w.at("kpis").at("control_effort_variance").get<double>(), k.control_effort_variance);
  EXPECT_EQ(w.at("kpis").at("samples").get<long>(), 80);
  // Counts in the window from the logs: time active per tuner, switches, alarms.
  std::map<std::string, double> active;
  const auto act = ts.Column("active");
  for (auto it = act.end() - 80; it != act.end(); ++it) active[*it] += 1.0;
  for (const auto& [id, s] : active) EXPECT_EQ(w.at("counts").at("time_active_s").at(id).get<double>(), s) << id;
  const Csv ev = ReadCsv(out / "events.csv");
  long switches = 0, alarms = 0;
  for (const auto& row : ev.rows) {
    const double te = std::stod(row[static_cast<size_t>(ev.Col("t_s"))]);
    if (te <= t.front() - 0.5) continue;
    switches += row[static_cast<size_t>(ev.Col("kind"))] == "switch";
    alarms += row[static_cast<size_t>(ev.Col("kind"))] == "alarm_raise";
  }
  EXPECT_EQ(w.at("counts").at("switch_count").get<long>(), switches);
  EXPECT_EQ(w.at("counts").at("alarms").get<long>(), alarms);
  // The totals since the start are kpis.json's.
  std::ifstream kin(out / "kpis.json");
  const auto kj = nlohmann::json::parse(kin);
  EXPECT_EQ(j.at("total").at("kpis").at("iae_c_s"), kj.at("iae_c_s"));
  EXPECT_EQ(j.at("total").at("counts").at("switch_count"), kj.at("switch_count"));
}

TEST(Shadow, EveryWouldBeCommandIsFiniteAndInBoundsUnderSourceFaults) {
  // NaN values, a disconnection, out-of-range and absurd values, a NaN
  // command, a frozen outlet: the loop holds, nothing invalid is proposed.
  const fs::path out = TestDir("faults");
  ScriptedSource src;
  src.fault = [](long i, LiveSample& s, std::vector<SourceEvent>& ev) {
    const double t = static_cast<double>(i);
    if (i >= 30 && i < 35) s.m.y_c = kNaN;
    if (i >= 60 && i < 90) {  // disconnected: nothing present
      s.present.fill(false);
      s.connected = false;
      s.m.y_c = s.m.x2_c = s.m.t_in_c = s.m.t_gt_c = s.m.steam_flow_kg_s = s.u_kg_s = kNaN;
      s.r_c.reset();
      if (i == 60) ev.push_back({t, "connection", source_cause::kDisconnected, "{}"});
      if (i == 89) ev.push_back({t, "connection", source_cause::kConnected, "{}"});
    }
    if (i >= 120 && i < 140) {
      s.m.y_c = 900.0;  // out of the tag's range
      s.m.t_gt_c = 1e30;
      if (i == 120) ev.push_back({t, "y", source_cause::kOutOfRange, "{\"value\":900}"});
    }
    if (i >= 150 && i < 160) s.u_kg_s = kNaN;
    if (i >= 170 && i < 175) s.u_kg_s = 5.0;  // a command outside the valve's range
    if (i >= 200 && i < 260) s.m.y_c = 515.0;  // frozen
  };
  ShadowOptions o = Options(out, Steps());
  o.policy = "transient:pinn+lstm";
  const ShadowResult r = RunShadow(src, TestMap(), o);
  EXPECT_EQ(r.stats.steps, Steps());
  const Csv ts = ReadCsv(out / "timeseries.csv");
  ASSERT_EQ(ts.rows.size(), static_cast<size_t>(Steps()));
  ExpectCommandsFiniteInBounds(ts);
  const auto qy = ts.Column("q_y"), qtgt = ts.Column("q_tgt");
  EXPECT_EQ(qy[32], "bad");
  EXPECT_EQ(qy[70], "gap");
  EXPECT_EQ(qy[130], "bad");
  EXPECT_EQ(qtgt[130], "bad");
  EXPECT_EQ(qy[240], "frozen");
  // The source's events are in events.csv with their channel and cause.
  const Csv ev = ReadCsv(out / "events.csv");
  std::vector<std::string> causes;
  for (const auto& row : ev.rows)
    if (row[static_cast<size_t>(ev.Col("kind"))] == "source")
      causes.push_back(row[static_cast<size_t>(ev.Col("from"))] + ":" + row[static_cast<size_t>(ev.Col("reason"))]);
  EXPECT_EQ(causes, (std::vector<std::string>{"connection:SOURCE_DISCONNECTED", "connection:SOURCE_CONNECTED",
                                              "y:SOURCE_OUT_OF_RANGE"}));
  EXPECT_EQ(r.stats.incomplete_steps, 30);
}

TEST(Shadow, TheInputRangesAreTheTagMapsIntersectedWithTheDefaults) {
  TagMap m = TestMap();
  m.tags["y"].min = 400.0;   // narrower than the default 250
  m.tags["y"].max = 1000.0;  // wider than the default 650: the default stays
  const auto q = ShadowInputQuality(m);
  const auto& y = q.channels[static_cast<size_t>(estimators::Channel::kY)];
  EXPECT_EQ(y.min, 400.0);
  EXPECT_EQ(y.max, 650.0);
  m.tags["y"].min = 700.0;  // no overlap: refused, naming the map, the line and the role
  try {
    ShadowInputQuality(m);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("test-tags.toml:1: y:"), std::string::npos) << e.what();
  }
}

/// The process's resident set [KiB] (/proc/self/status VmRSS).
long RssKiB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

TEST(ShadowLong, SevenDaysOfUnitTimeInFlatMemory) {
  // 7 days at a 10 s period (60,480 steps; the estimator adapted to 10 s),
  // unpaced, every tuner in shadow under a switching policy, the record
  // played forwards and backwards so the signals stay continuous. RSS is
  // sampled every unit day: after the first day it may not grow by more
  // than 2 MiB (the logs stream, the events are dropped once written, the
  // snapshot window is a fixed ring, the KPIs accumulate).
  const fs::path out = TestDir("long");
  ScriptedSource src;
  const long n = static_cast<long>(Record().size());
  std::vector<long> rss;
  src.before = [&rss](long i, double t_s) {
    if (i % 8640 == 0) rss.push_back(RssKiB());  // each unit day at 10 s
    (void)t_s;
  };
  src.fault = [n](long i, LiveSample& s, std::vector<SourceEvent>&) {
    const long j = i % (2 * n - 2);
    const Row& w = Record()[static_cast<size_t>(j < n ? j : 2 * n - 2 - j)];
    s.m.y_c = w.y;
    s.m.x2_c = w.x2;
    s.m.t_in_c = w.t_in;
    s.m.t_gt_c = w.tgt;
    s.m.steam_flow_kg_s = w.flow;
    s.u_kg_s = w.u;
    s.r_c = w.r;
  };
  ShadowOptions o = Options(out, 7 * 86400);
  o.dt_s = 10.0;
  o.policy = "transient:pinn+lstm";
  o.snapshot_interval_s = 3600.0;
  o.snapshot_window_s = 3600.0;
  o.rotate_interval_s = 86400.0;  // a file a unit day
  o.rotate_bytes = 8u << 20;      // and none above 8 MiB (+ one row)
  const ShadowResult r = RunShadow(src, TestMap(), o);
  EXPECT_EQ(r.stats.steps, 7 * 8640);
  ASSERT_GE(rss.size(), 7u);
  const long peak = *std::max_element(rss.begin() + 1, rss.end());
  std::cout << "RSS by unit day [KiB]:";
  for (long v : rss) std::cout << " " << v;
  std::cout << "\n";
  EXPECT_LE(peak - rss[1], 2048) << "RSS grew by " << (peak - rss[1]) << " KiB from day 1 to day 7";
  EXPECT_LT(r.run.events.size(), 5u);
  EXPECT_EQ(r.stats.snapshots, 7 * 24 + 1);
  EXPECT_EQ(r.stats.rotations, 7);
  // The rotated set: every row once, seq contiguous over the files, none
  // above the size limit by more than a row.
  const supervisor::LogChainReport chain = supervisor::ReadLogChain(out, "timeseries.csv");
  EXPECT_EQ(chain.records, static_cast<std::uint64_t>(7 * 8640));
  EXPECT_EQ(chain.first_seq, 1u);
  EXPECT_EQ(chain.last_seq, static_cast<std::uint64_t>(7 * 8640));
  EXPECT_TRUE(chain.gaps.empty());
  EXPECT_EQ(chain.repeated, 0u);
  EXPECT_TRUE(chain.Consistent());
  EXPECT_GE(chain.files.size(), 8u);  // 7 rotations by time, more by size
  for (const auto& f : fs::directory_iterator(out)) {
    if (f.path().filename().string().rfind("timeseries", 0) == 0) {
      EXPECT_LE(f.file_size(), (8u << 20) + 4096) << f.path();
    }
  }
  EXPECT_FALSE(fs::exists(out / "timeseries.csv.partial"));
  EXPECT_EQ(supervisor::ReadLogChain(out, "events.csv").gaps.size(), 0u);
}

}  // namespace
}  // namespace hrsg::live
