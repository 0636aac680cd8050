// docs/reliability.md R3's fourth level in closed loop (truth plant): the outlet
// thermocouple is lost from 900 s to 2400 s through the paper's load ramp
// and leak (scenarios/reliability/r3_y_loss_substitute.toml). With the
// engineer-defined substitute (estimators/outlet_substitute.h) the loop
// holds for t_hold, then closes on the model estimate of y with PI forced,
// and hands back to y and to the policy when y is usable again; without it
// (the default) the command stays held and the operator is alarmed. Every
// step's command is checked finite and in range; the test prints the figure
// table docs/reliability.md quotes ("Substitute for y").
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <string>
#include <vector>

#include "estimators/input_quality.h"
#include "plant/csv_table.h"
#include "scenarios/scenario.h"
#include "supervisor/replay.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

constexpr double kLossS = 900.0;   // y lost (the scenario's sensor_nan start)
constexpr double kBackS = 2400.0;  // and back (its end)

struct YLossRun {
  RunResult run;
  std::string dir;
  int bad_commands{0};           ///< steps with u not finite or outside [u_min, u_max]
  double max_dev_loss_c{0.0};    ///< max |y - r| of the true outlet while y is lost
  double max_dev_after_c{0.0};   ///< max |y - r| from y's return + 300 s to the end
  double max_sub_err_c{0.0};     ///< max |substitute - true y| on the substitute level
  int substitute_steps{0};
  bool pi_on_substitute{true};   ///< PI drove every step on the substitute level
  double u_loss_min{0.0}, u_loss_max{0.0};  ///< the command's range while y is lost
  std::vector<double> u;                    ///< the applied command, one per step (t = index)
};

/// The command is held at u(from_s - 1) on every step of [from_s, to_s).
void ExpectHeld(const YLossRun& r, double from_s, double to_s) {
  ASSERT_GE(from_s, 1.0);
  ASSERT_LE(to_s, static_cast<double>(r.u.size()));
  const double held = r.u[static_cast<size_t>(from_s) - 1];
  int moved = 0;
  for (auto k = static_cast<size_t>(from_s); k < static_cast<size_t>(to_s); ++k) moved += r.u[k] != held;
  EXPECT_EQ(moved, 0) << "steps of [" << from_s << ", " << to_s << ") s off the held " << held << " kg/s";
}

fs::path Root() { return fs::temp_directory_path() / ("hrsg_substitute_test_" + std::to_string(::getpid())); }

scenarios::Scenario Shipped() {
  return scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/reliability/r3_y_loss_substitute.toml");
}

/// `back_s`: when y is back (the end of the scenario's y fault).
YLossRun RunYLoss(const scenarios::Scenario& sc, const std::string& policy, const std::string& tag,
                  double back_s = kBackS) {
  RunOptions o;
  o.policy = policy;
  o.out_dir = (Root() / tag).string();
  YLossRun r;
  r.dir = o.out_dir;
  o.on_step = [&](const StepTrace& s) {
    const double u = s.out->u_kg_s;
    r.bad_commands += !(std::isfinite(u) && u >= s.u_min_kg_s && u <= s.u_max_kg_s);
  };
  r.run = RunScenario(sc, o);
  const auto ts = plant::CsvTable::Read(o.out_dir + "/timeseries.csv");
  const auto t = ts.Numeric("t_s"), y = ts.Numeric("y_c"), rr = ts.Numeric("r_c"), u = ts.Numeric("u_cmd_kg_s");
  const size_t cq = ts.Column("quality"), ce = ts.Column("e_c"), ca = ts.Column("active");
  r.u = u;
  r.u_loss_min = r.u_loss_max = u[static_cast<size_t>(kLossS)];
  for (size_t k = 0; k < t.size(); ++k) {
    const double dev = std::abs(y[k] - rr[k]);
    if (t[k] >= kLossS && t[k] < back_s) {
      r.max_dev_loss_c = std::max(r.max_dev_loss_c, dev);
      r.u_loss_min = std::min(r.u_loss_min, u[k]);
      r.u_loss_max = std::max(r.u_loss_max, u[k]);
    }
    if (t[k] >= back_s + 300.0) r.max_dev_after_c = std::max(r.max_dev_after_c, dev);
    if (ts.Cell(k, cq) == "substitute") {
      ++r.substitute_steps;
      const double substitute = rr[k] - std::stod(ts.Cell(k, ce));  // e_c = r - substitute
      r.max_sub_err_c = std::max(r.max_sub_err_c, std::abs(substitute - y[k]));
      r.pi_on_substitute = r.pi_on_substitute && ts.Cell(k, ca) == "pi";
    }
  }
  return r;
}

/// Adds a NaN episode on `channel` over [start_s, end_s) to `sc`.
void AddNaN(scenarios::Scenario& sc, scenarios::SensorChannel channel, double start_s, double end_s) {
  scenarios::FaultSpec f;
  f.kind = scenarios::FaultKind::kSensorNaN;
  f.channel = channel;
  f.start_s = start_s;
  f.end_s = end_s;
  sc.faults.push_back(f);
}

/// The shipped scenario with x2 also lost (NaN) for 10 s at 1500 s, while
/// the loop is on the substitute: its input gone, the operator level follows.
scenarios::Scenario ShippedWithX2LostOnTheSubstitute() {
  scenarios::Scenario sc = Shipped();
  AddNaN(sc, scenarios::SensorChannel::kX2, 1500.0, 1510.0);
  return sc;
}

std::vector<const Event*> Fallbacks(const RunResult& run) {
  std::vector<const Event*> out;
  for (const auto& e : run.events)
    if (e.kind == "input_fallback") out.push_back(&e);
  return out;
}

TEST(SubstituteForY, KeepsTheLoopClosedThroughTheRampAndTheLeakWhereTheHoldDoesNot) {
  const scenarios::Scenario sc = Shipped();
  ASSERT_EQ(sc.fallback.values.count("substitute"), 1u);
  ASSERT_EQ(sc.fallback.values.at("substitute"), 1.0) << "the shipped scenario switches the substitute on";
  scenarios::Scenario off = sc;
  off.fallback.values["substitute"] = 0.0;
  const YLossRun sub = RunYLoss(sc, "fixed:pi", "substitute");
  const YLossRun hold = RunYLoss(off, "fixed:pi", "hold");
  const double t_hold = estimators::FallbackConfig{}.t_hold_s;

  for (const YLossRun* r : {&sub, &hold}) EXPECT_EQ(r->bad_commands, 0) << r->dir;
  // The ladder with the substitute: hold at the loss, substitute at t_hold
  // on the hold's timeout, normal when y is back; never the operator.
  const auto fs_sub = Fallbacks(sub.run);
  ASSERT_EQ(fs_sub.size(), 3u);
  EXPECT_EQ(fs_sub[0]->t_s, kLossS);
  EXPECT_EQ(fs_sub[0]->to, "hold_last_good");
  EXPECT_EQ(fs_sub[1]->t_s, kLossS + t_hold);
  EXPECT_EQ(fs_sub[1]->to, "substitute");
  EXPECT_EQ(fs_sub[1]->reason, "HOLD_TIMEOUT");
  EXPECT_GE(fs_sub[2]->t_s, kBackS);
  EXPECT_LE(fs_sub[2]->t_s, kBackS + 60.0);  // y's n_good accepted samples
  EXPECT_EQ(fs_sub[2]->to, "normal");
  EXPECT_EQ(fs_sub[2]->reason, "CLEAR_CONDITION");
  EXPECT_EQ(sub.substitute_steps, static_cast<int>(fs_sub[2]->t_s - fs_sub[1]->t_s));
  // Without it: the operator at the same instant, and the command held flat
  // through the whole loss.
  const auto fs_hold = Fallbacks(hold.run);
  ASSERT_GE(fs_hold.size(), 2u);
  EXPECT_EQ(fs_hold[1]->t_s, kLossS + t_hold);
  EXPECT_EQ(fs_hold[1]->to, "operator");
  EXPECT_EQ(hold.substitute_steps, 0);
  EXPECT_EQ(hold.u_loss_min, hold.u_loss_max);

  // The substitute tracks the true outlet within 0.3 degC through the ramp
  // and the leak (measured 0.20), PI drove every substitute step, and the
  // outlet stays near the setpoint: within 1.6 degC (measured 1.34, fixed:pi
  // dips 1.37 on the paper scenario with y), against the held valve's
  // several degC (measured 4.95) and a third of it at most.
  EXPECT_LE(sub.max_sub_err_c, 0.3);
  EXPECT_TRUE(sub.pi_on_substitute);
  EXPECT_LE(sub.max_dev_loss_c, 1.6);
  EXPECT_LE(sub.max_dev_loss_c, hold.max_dev_loss_c / 3.0);
  // Back on y, the loop is settled 300 s later with the substitute (measured
  // 0.01 degC); the held run is still working off the ramp it did not
  // follow (0.70 degC).
  EXPECT_LE(sub.max_dev_after_c, 0.1);
  EXPECT_GT(hold.max_dev_after_c, 0.3);
  // No false leak alarm either way, and the leak is still found (its inputs
  // are x2, t_in, the flow and u, not y).
  for (const YLossRun* r : {&sub, &hold}) {
    EXPECT_EQ(r->run.fault.false_alarms, 0) << r->dir;
    EXPECT_TRUE(r->run.fault.detected) << r->dir;
  }

  // The table docs/reliability.md quotes (scripts/reliability-figures.sh collects the FIGURE lines).
  std::cout << std::fixed << std::setprecision(2) << "FIGURE | fallback | max abs(y - r) while y is lost [C] | "
            << "max abs(y - r) from 2700 s [C] | max abs(substitute - y) [C] | IAE from 900 s [C s] |\n"
            << "FIGURE |---|---:|---:|---:|---:|\n"
            << "FIGURE | substitute | " << sub.max_dev_loss_c << " | " << sub.max_dev_after_c << " | "
            << sub.max_sub_err_c << " | " << std::setprecision(1) << sub.run.kpis.iae_c_s << " |\n"
            << std::setprecision(2) << "FIGURE | hold, then operator | " << hold.max_dev_loss_c << " | "
            << hold.max_dev_after_c << " | - | " << std::setprecision(1) << hold.run.kpis.iae_c_s << " |\n";
}

TEST(SubstituteForY, ALearningTunerIsForcedOffInTheSameStepAndGetsTheValveBack) {
  const YLossRun r = RunYLoss(Shipped(), "fixed:pinn", "pinn");
  EXPECT_EQ(r.bad_commands, 0);
  EXPECT_TRUE(r.pi_on_substitute);
  const auto fb = Fallbacks(r.run);
  ASSERT_EQ(fb.size(), 3u);
  std::vector<const Event*> switches;
  for (const auto& e : r.run.events)
    if (e.kind == "switch") switches.push_back(&e);
  ASSERT_EQ(switches.size(), 2u);
  EXPECT_EQ(switches[0]->t_s, fb[1]->t_s);  // the step the substitute is entered
  EXPECT_EQ(switches[0]->from, "pinn");
  EXPECT_EQ(switches[0]->to, "pi");
  EXPECT_EQ(switches[0]->reason, "FORCED");
  EXPECT_EQ(switches[1]->t_s, fb[2]->t_s);  // the step y is back
  EXPECT_EQ(switches[1]->to, "pinn");
  EXPECT_EQ(r.run.time_active_s.at("pi"), static_cast<double>(r.substitute_steps));
}

TEST(SubstituteForY, LosingX2OnTheSubstituteGoesToTheOperatorAndHolds) {
  const scenarios::Scenario sc = ShippedWithX2LostOnTheSubstitute();
  const YLossRun r = RunYLoss(sc, "fixed:pi", "x2_lost");
  EXPECT_EQ(r.bad_commands, 0);
  const auto fb = Fallbacks(r.run);
  ASSERT_GE(fb.size(), 3u);
  EXPECT_EQ(fb[1]->to, "substitute");
  // x2 lost at 1500 s: the substitute coasts over it on the last x2 for
  // max_coast_s (5 s), then gives up.
  const double lost_s = 1500.0 + estimators::OutletSubstituteConfig{}.max_coast_s;
  EXPECT_EQ(fb[2]->t_s, lost_s);
  EXPECT_EQ(fb[2]->from, "substitute");
  EXPECT_EQ(fb[2]->to, "operator");
  EXPECT_EQ(fb[2]->reason, "SUBSTITUTE_UNAVAILABLE");
  // Never back to the substitute while y is lost, though x2 returns at 1510.
  for (size_t i = 3; i < fb.size(); ++i) EXPECT_NE(fb[i]->to, "substitute") << fb[i]->t_s;
  EXPECT_EQ(r.substitute_steps, static_cast<int>(lost_s) - static_cast<int>(fb[1]->t_s));
  // The operator level holds the last command computed on the substitute
  // until it clears (y usable for operator_clear_steps after 2400 s).
  ASSERT_EQ(fb.size(), 4u);
  EXPECT_EQ(fb[3]->from, "operator");
  EXPECT_EQ(fb[3]->to, "normal");
  EXPECT_GT(fb[3]->t_s, kBackS);
  ExpectHeld(r, lost_s, fb[3]->t_s);
  // And the release is bumpless: every law tracked the held command.
  const auto k = static_cast<size_t>(fb[3]->t_s);
  EXPECT_LE(std::abs(r.u[k] - r.u[k - 1]), 0.05);
}

TEST(SubstituteForY, ItsErrorOverItsLongestUseOnTheShippedScenarios) {
  // y lost at 900 s for the hold plus the longest substitute (1860 s): the
  // documented bound of FallbackConfig::t_substitute_max_s. Through load,
  // leak and flow transients at one operating point the substitute stays
  // within 0.3 degC of the true outlet; across setpoint moves of 5-10 degC
  // (the exhaust-heat map is linearised about one point, and the bias was
  // learnt at another) it drifts by up to 2 degC, which is why the time on
  // it is bounded and why it is the engineer's choice.
  const estimators::FallbackConfig fb;
  const double loss_end_s = 900.0 + fb.t_hold_s + fb.t_substitute_max_s;
  std::cout << "FIGURE\nFIGURE | scenario | max abs(substitute - y) [C] | max abs(y - r) while y is lost [C] |\n"
            << "FIGURE |---|---:|---:|\n";
  for (const char* file : {"paper_load_ramp_leak", "load_ramp", "leak_step", "steam_flow_change", "setpoint_steps"}) {
    scenarios::Scenario sc =
        scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/" + file + ".toml");
    sc.fallback.values["substitute"] = 1.0;
    AddNaN(sc, scenarios::SensorChannel::kY, 900.0, loss_end_s);
    const YLossRun r = RunYLoss(sc, "fixed:pi", std::string("longest_") + file, loss_end_s);
    EXPECT_EQ(r.bad_commands, 0) << file;
    // On the substitute from the end of the hold to the end of the loss.
    EXPECT_EQ(r.substitute_steps, static_cast<int>(fb.t_substitute_max_s)) << file;
    // Then the operator, on the substitute's timeout, holding its last command.
    std::vector<const Event*> to_operator;
    for (const Event* e : Fallbacks(r.run))
      if (e->to == "operator") to_operator.push_back(e);
    ASSERT_EQ(to_operator.size(), 1u) << file;
    EXPECT_EQ(to_operator[0]->t_s, loss_end_s) << file;
    EXPECT_EQ(to_operator[0]->reason, "SUBSTITUTE_TIMEOUT") << file;
    ExpectHeld(r, loss_end_s, loss_end_s + 60.0);
    const bool setpoint_moves = std::string(file) == "setpoint_steps";
    EXPECT_LE(r.max_sub_err_c, setpoint_moves ? 2.0 : 0.3) << file;
    std::cout << std::fixed << std::setprecision(2) << "FIGURE | " << sc.name << " | " << r.max_sub_err_c << " | "
              << r.max_dev_loss_c << " |\n";
  }
}

TEST(SubstituteForY, AReplayOfTheRunWithTheSubstituteReproducesItsCommandsBitForBit) {
  // The recorded run's y cells are NaN while y is lost; the replay rebuilds
  // the substitute from the recorded x2, T_gt, flow and command, so its
  // would-be commands, errors and levels are the live run's exactly.
  const YLossRun live = RunYLoss(Shipped(), "fixed:pi", "replay_source");
  ReplayOptions ro;
  ro.policy = "fixed:pi";
  ro.seed = Shipped().seed;
  ro.fallback.values["substitute"] = 1.0;
  ro.out_dir = (Root() / "replay").string();
  ReplayRecording(live.dir + "/timeseries.csv", ro);
  const auto a = plant::CsvTable::Read(live.dir + "/timeseries.csv");
  const auto b = plant::CsvTable::Read(ro.out_dir + "/timeseries.csv");
  ASSERT_EQ(a.rows(), b.rows());
  // (u_cmd_kg_s is the recorded command in a replay: equal by construction.
  // The would-be command of the active PI is pi_u_kg_s.)
  for (const char* col : {"pi_u_kg_s", "e_c", "quality", "active"}) {
    const size_t ca = a.Column(col), cb = b.Column(col);
    ASSERT_NE(ca, plant::CsvTable::npos) << col;
    int differ = 0;
    for (size_t r = 0; r < a.rows(); ++r) differ += a.Cell(r, ca) != b.Cell(r, cb);
    EXPECT_EQ(differ, 0) << col;
  }
  // Without --substitute the same data replays onto the operator level.
  ReplayOptions plain = ro;
  plain.fallback = {};
  plain.out_dir = (Root() / "replay_plain").string();
  const RunResult held = ReplayRecording(live.dir + "/timeseries.csv", plain);
  bool operator_seen = false;
  for (const auto& e : held.events) operator_seen = operator_seen || (e.kind == "input_fallback" && e.to == "operator");
  EXPECT_TRUE(operator_seen);
}

TEST(SubstituteForY, LeavingTheModelsEnvelopeGoesToTheOperatorSayingWhy) {
  // The steam flow falls 65 -> 40 kg/s over 1200-1500 s while y is lost:
  // below 52 kg/s (the calibration's 58 less 6) the substitute is not
  // trusted (at 45 kg/s its error was 0.29 degC, at 15 kg/s 2 degC).
  scenarios::Scenario sc = Shipped();
  sc.steam_flow_kg_s = scenarios::Schedule({{0.0, 65.0}, {1200.0, 65.0}, {1500.0, 40.0}});
  const YLossRun r = RunYLoss(sc, "fixed:pi", "low_flow");
  EXPECT_EQ(r.bad_commands, 0);
  const auto fb = Fallbacks(r.run);
  ASSERT_GE(fb.size(), 3u);
  EXPECT_EQ(fb[1]->to, "substitute");
  EXPECT_EQ(fb[2]->from, "substitute");
  EXPECT_EQ(fb[2]->to, "operator");
  EXPECT_EQ(fb[2]->reason, "SUBSTITUTE_UNAVAILABLE");
  EXPECT_NE(fb[2]->evidence.find("steam flow"), std::string::npos) << fb[2]->evidence;
  // The measured flow (0.1 kg/s noise) crosses 52 kg/s at about 1356 s.
  EXPECT_GT(fb[2]->t_s, 1340.0);
  EXPECT_LT(fb[2]->t_s, 1375.0);
  EXPECT_LE(r.max_sub_err_c, 0.3) << "inside the envelope";
}

TEST(SubstituteForY, AReplayThroughTheOperatorLevelUnderALearningPolicyReproducesTheLiveRun) {
  // The operator level with y usable again (the laws tracking the held
  // command on a finite error), under a policy whose tuner drives at the
  // release and is watched by the Simplex look-ahead and the oscillation
  // monitor: the replay must give the live run's shadow commands, levels,
  // switches and latches, step for step. (The monitor's one-sample
  // difference at the release that supervisor.cc now avoids changes a
  // decision only when a latch is marginal, which this run's is not.)
  const scenarios::Scenario sc = ShippedWithX2LostOnTheSubstitute();
  const YLossRun live = RunYLoss(sc, "simplex:pinn", "replay_operator_source");
  ReplayOptions ro;
  ro.policy = "simplex:pinn";
  ro.seed = sc.seed;
  ro.fallback.values["substitute"] = 1.0;
  ro.out_dir = (Root() / "replay_operator").string();
  const RunResult rep = ReplayRecording(live.dir + "/timeseries.csv", ro);
  const auto a = plant::CsvTable::Read(live.dir + "/timeseries.csv");
  const auto b = plant::CsvTable::Read(ro.out_dir + "/timeseries.csv");
  ASSERT_EQ(a.rows(), b.rows());
  for (const char* col : {"pi_u_kg_s", "pinn_u_kg_s", "pinn_kp", "lstm_u_kg_s", "e_c", "quality", "active"}) {
    const size_t ca = a.Column(col), cb = b.Column(col);
    ASSERT_NE(ca, plant::CsvTable::npos) << col;
    int differ = 0;
    for (size_t r = 0; r < a.rows(); ++r) differ += a.Cell(r, ca) != b.Cell(r, cb);
    EXPECT_EQ(differ, 0) << col;
  }
  // The supervisor's decisions: the same events (the replay adds its own
  // data_invalid records for the NaN cells, and nothing else).
  auto decisions = [](const std::vector<Event>& ev) {
    std::vector<std::string> out;
    for (const auto& e : ev)
      if (e.kind == "switch" || e.kind == "fallback" || e.kind == "tuner_latch" || e.kind == "tuner_clear" ||
          e.kind == "input_fallback" || e.kind == "simplex_reject")
        out.push_back(std::to_string(e.t_s) + " " + e.kind + " " + e.from + " " + e.to + " " + e.reason);
    return out;
  };
  EXPECT_EQ(decisions(live.run.events), decisions(rep.events));
  bool operator_seen = false;
  for (const auto& e : live.run.events) operator_seen = operator_seen || (e.kind == "input_fallback" && e.to == "operator");
  EXPECT_TRUE(operator_seen);
}

TEST(SubstituteForY, AtTheEdgesOfItsEnvelopeItHoldsAndBeyondThemItWouldNot) {
  // The envelope's defaults (52-78 kg/s, 520-590 degC) against the shipped
  // calibration's 58-72 kg/s and 530-575 degC: a ramp from the nominal point
  // to each edge while y is lost for the substitute's longest use, then two
  // ramps beyond it with the envelope widened, to show what the gate keeps
  // out. The figures are docs/reliability.md's ("Envelope").
  struct Case {
    const char* what;
    double exhaust_from_c, exhaust_to_c, flow_to_kg_s;
    bool widened;
  };
  const estimators::FallbackConfig fb;
  const double loss_end_s = 900.0 + fb.t_hold_s + fb.t_substitute_max_s;
  double edge_max = 0.0;
  std::vector<double> beyond;
  std::cout << "FIGURE\nFIGURE | ramp from 1000 s while y is lost | max abs(substitute - y) [C] |\nFIGURE |---|---:|\n";
  // To 1 kg/s and 1 degC inside each edge: the measured flow's 0.1 kg/s and
  // the exhaust's 0.2 degC of noise must not cross it.
  for (const Case& c : {Case{"flow 65 -> 53 kg/s", 530.0, 530.0, 53.0, false},
                        Case{"flow 65 -> 77 kg/s", 530.0, 530.0, 77.0, false},
                        Case{"exhaust 530 -> 589 C", 530.0, 589.0, 65.0, false},
                        Case{"exhaust 545 -> 521 C", 545.0, 521.0, 65.0, false},
                        Case{"flow 65 -> 45 kg/s (envelope widened)", 530.0, 530.0, 45.0, true},
                        Case{"flow 65 -> 15 kg/s (envelope widened)", 530.0, 530.0, 15.0, true}}) {
    scenarios::Scenario sc = Shipped();
    sc.faults.clear();
    AddNaN(sc, scenarios::SensorChannel::kY, 900.0, loss_end_s);
    sc.duration_s = 3000.0;
    sc.exhaust_temp_c = scenarios::Schedule({{0.0, c.exhaust_from_c}, {1000.0, c.exhaust_from_c}, {1600.0, c.exhaust_to_c}});
    sc.steam_flow_kg_s = scenarios::Schedule({{0.0, 65.0}, {1000.0, 65.0}, {1300.0, c.flow_to_kg_s}});
    if (c.widened) sc.fallback.values["substitute_min_flow_kg_s"] = 10.0;
    const YLossRun r = RunYLoss(sc, "fixed:pi", "edge", loss_end_s);
    EXPECT_EQ(r.bad_commands, 0) << c.what;
    EXPECT_EQ(r.substitute_steps, static_cast<int>(fb.t_substitute_max_s)) << c.what << ": on it all along";
    if (c.widened) beyond.push_back(r.max_sub_err_c);
    else edge_max = std::max(edge_max, r.max_sub_err_c);
    std::cout << std::fixed << std::setprecision(2) << "FIGURE | " << c.what << " | " << r.max_sub_err_c << " |\n";
  }
  EXPECT_LE(edge_max, 0.22) << "inside the envelope: the shipped scenarios' bound";
  ASSERT_EQ(beyond.size(), 2u);
  EXPECT_GT(beyond[0], edge_max);
  EXPECT_GT(beyond[1], 4.0 * edge_max) << "far outside, the estimate is not worth closing on";
}

}  // namespace
}  // namespace hrsg::supervisor
