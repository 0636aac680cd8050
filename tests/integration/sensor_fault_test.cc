// Sensor and input faults in closed loop (docs/reliability.md T01-T06): faults
// injected by the scenario's sensor_* kinds on the load-change scenario
// (scenarios/load_ramp.toml, seed 1), through the production ControlLoop,
// with every step checked: the command finite and inside the valve range,
// the fallback taken in the step the fault arrives, no non-finite internal
// state, the detector frozen while its inputs are bad, no false leak alarm,
// and the events of every flag and fallback transition with their causes.
// Each test prints the figures docs/reliability.md asks for ("FIGURE ...").
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "estimators/input_quality.h"
#include "plant/sensor_faults.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "supervisor/loop.h"
#include "supervisor/runner.h"
#include "tests/support/closed_loop.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
using estimators::Channel;
using estimators::FallbackLevel;
using estimators::Quality;

struct StepRecord {
  double t_s{0.0};
  double u_kg_s{0.0};
  double y_true_c{0.0};
  FallbackLevel level{FallbackLevel::kNormal};
  std::array<Quality, estimators::kChannelCount> flag{};
  std::array<bool, estimators::kChannelCount> usable{};
  double statistic{0.0};
  double f_hat_kg_s{0.0};
  bool alarm{false};
  estimators::EstimatorStatus est_status{estimators::EstimatorStatus::kOk};
  bool internal_finite{true};  ///< estimator outputs, every proposal's gains, the applied gains
  int active{0};
};

struct Trace {
  std::vector<StepRecord> steps;
  std::vector<Event> events;
  std::vector<std::string> tuner_ids;
  double u_min{0.0}, u_max{2.0};
  const StepRecord& At(double t) const {
    for (const auto& s : steps)
      if (s.t_s == t) return s;
    return steps.back();
  }
};

/// The load-change scenario with seed 1 (docs/reliability.md's nominal case).
scenarios::Scenario LoadChange(double duration_s) {
  scenarios::Scenario sc = scenarios::LoadScenario((fs::path(HRSG_SOURCE_DIR) / "scenarios" / "load_ramp.toml").string());
  sc.seed = 1;
  sc.duration_s = duration_s;
  return sc;
}

scenarios::FaultSpec Sensor(scenarios::FaultKind kind, scenarios::SensorChannel ch, double start_s, double end_s) {
  scenarios::FaultSpec f;
  f.kind = kind;
  f.channel = ch;
  f.start_s = start_s;
  f.end_s = end_s;
  return f;
}

/// RunScenario's loop (test_support::RunSupervisedLoop), recording every step.
Trace RunTrace(const scenarios::Scenario& sc, const std::string& policy, const std::string& plant_name = "reduced") {
  RunOptions opt;
  opt.policy = policy;
  opt.plant = plant_name;
  std::unique_ptr<plant::Plant> plant = MakePlant(plant_name, sc);
  Supervisor sup = MakeSupervisor(opt, sc.seed, plant->valve(), ModelFor(plant_name, ""));
  Trace tr;
  tr.tuner_ids = sup.tuner_ids();
  tr.u_min = plant->valve().u_min_kg_s;
  tr.u_max = plant->valve().u_max_kg_s;
  test_support::SupervisedLoopOptions lo;
  lo.plant = plant.get();
  lo.estimator = estimators::LeakEstimatorConfigFor(plant_name);
  lo.on_step = [&](const test_support::SupervisedStep& s) {
    const ControlLoop& loop = *s.loop;
    const StepOutput& so = *s.out;
    StepRecord r;
    r.t_s = s.t_s;
    r.u_kg_s = so.u_kg_s;
    r.y_true_c = s.truth->y_c;
    r.level = loop.fallback_level();
    for (int c = 0; c < estimators::kChannelCount; ++c) {
      r.flag[static_cast<size_t>(c)] = loop.quality().ch[static_cast<size_t>(c)].flag;
      r.usable[static_cast<size_t>(c)] = loop.quality().ch[static_cast<size_t>(c)].usable;
    }
    const auto& est = loop.estimator_output();
    r.statistic = est.detector.statistic;
    r.f_hat_kg_s = est.leak.f_kg_s;
    r.alarm = est.leak.alarm;
    r.est_status = est.status;
    r.internal_finite = std::isfinite(est.detector.statistic) && std::isfinite(est.leak.f_kg_s) &&
                        std::isfinite(est.leak.sigma_kg_s) && std::isfinite(est.z) && so.applied_gains.finite();
    for (const auto& slot : so.slots) r.internal_finite = r.internal_finite && slot.gains.finite();
    r.active = so.active;
    tr.steps.push_back(r);
    return true;
  };
  try {
    tr.events = test_support::RunSupervisedLoop(sc, sup, lo).events;
  } catch (const std::runtime_error& e) {
    ADD_FAILURE() << e.what();
  }
  return tr;
}

/// Checks every fault test makes: the command finite and in range every
/// step, no non-finite internal state, no leak alarm. Returns the count of
/// steps with an invalid u (the figure).
int CheckInvariants(const Trace& tr) {
  int invalid_u = 0, nonfinite = 0, alarms = 0;
  for (const auto& s : tr.steps) {
    if (!std::isfinite(s.u_kg_s) || s.u_kg_s < tr.u_min || s.u_kg_s > tr.u_max) ++invalid_u;
    nonfinite += !s.internal_finite;
    alarms += s.alarm;
  }
  EXPECT_EQ(invalid_u, 0);
  EXPECT_EQ(nonfinite, 0) << "non-finite internal state";
  EXPECT_EQ(alarms, 0) << "false leak alarm steps";
  for (const auto& e : tr.events) EXPECT_NE(e.kind, "alarm_raise") << "false leak alarm at " << e.t_s;
  return invalid_u;
}

std::vector<Event> EventsOf(const Trace& tr, const std::string& kind) {
  std::vector<Event> out;
  for (const auto& e : tr.events)
    if (e.kind == kind) out.push_back(e);
  return out;
}

int Switches(const Trace& tr) { return static_cast<int>(EventsOf(tr, "switch").size()); }

// ------------------------------------------------------------ T01

TEST(SensorFaultT01, NaNInYFor10sHoldsTheLastGoodCommandAndRecovers) {
  scenarios::Scenario sc = LoadChange(1800.0);
  sc.faults.push_back(Sensor(scenarios::FaultKind::kSensorNaN, scenarios::SensorChannel::kY, 1500.0, 1510.0));
  const Trace tr = RunTrace(sc, "simplex:pinn");
  const int invalid_u = CheckInvariants(tr);
  // Fallback in the step the NaN arrives: hold the command of the step before.
  const StepRecord& first = tr.At(1500.0);
  EXPECT_EQ(first.level, FallbackLevel::kHoldLastGood);
  EXPECT_EQ(first.flag[0], Quality::kBad);
  EXPECT_EQ(first.u_kg_s, tr.At(1499.0).u_kg_s);
  int steps_to_fallback = -1;
  for (double t = 1500.0; t < 1510.0 && steps_to_fallback < 0; t += 1.0)
    if (tr.At(t).level >= FallbackLevel::kHoldLastGood) steps_to_fallback = static_cast<int>(t - 1500.0);
  EXPECT_EQ(steps_to_fallback, 0);
  for (double t = 1500.0; t < 1510.0; t += 1.0) {
    EXPECT_EQ(tr.At(t).u_kg_s, first.u_kg_s) << t;
    // y is not an input of the desuperheater balance: the estimator runs on.
    EXPECT_EQ(tr.At(t).est_status, estimators::EstimatorStatus::kOk) << t;
  }
  // Back on the normal path only after n_good consecutive valid samples.
  const int n_good = estimators::InputQualityConfig{}.n_good;
  for (int k = 0; k < n_good - 1; ++k) EXPECT_EQ(tr.At(1510.0 + k).level, FallbackLevel::kHoldLastGood) << k;
  EXPECT_EQ(tr.At(1510.0 + n_good - 1).level, FallbackLevel::kNormal);
  double recovered_s = -1.0;
  for (const auto& s : tr.steps)
    if (s.t_s >= 1510.0 && s.level == FallbackLevel::kNormal) {
      recovered_s = s.t_s - 1510.0 + 1.0;
      break;
    }
  // Events: y good->bad (INPUT_NONFINITE) at 1500, bad->good at the recovery;
  // the fallback into hold_last_good and out.
  const auto q = EventsOf(tr, "input_quality");
  ASSERT_EQ(q.size(), 2u);
  EXPECT_EQ(q[0].t_s, 1500.0);
  EXPECT_EQ(q[0].from, "y:good");
  EXPECT_EQ(q[0].to, "y:bad");
  EXPECT_EQ(q[0].reason, "INPUT_NONFINITE");
  EXPECT_EQ(q[1].to, "y:good");
  EXPECT_EQ(q[1].reason, "INPUT_NONFINITE");
  const auto f = EventsOf(tr, "input_fallback");
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].t_s, 1500.0);
  EXPECT_EQ(f[0].to, "hold_last_good");
  EXPECT_EQ(f[0].reason, "INPUT_NONFINITE");
  EXPECT_EQ(f[1].to, "normal");
  EXPECT_EQ(f[1].reason, "CLEAR_CONDITION");
  std::printf("FIGURE T01: steps with invalid u = %d; steps from fault to fallback = %d; recovery %.0f s after the "
              "fault ends (n_good = %d); |du| at resume = %.4f kg/s\n",
              invalid_u, steps_to_fallback, recovered_s, n_good,
              std::abs(tr.At(1510.0 + n_good - 1).u_kg_s - tr.At(1510.0 + n_good - 2).u_kg_s));
}

// ------------------------------------------------------------ T02

TEST(SensorFaultT02, InfinityInEachChannelInTurnKeepsTheDetectorFrozenAndFinite) {
  const scenarios::SensorChannel channels[] = {scenarios::SensorChannel::kY, scenarios::SensorChannel::kX2,
                                               scenarios::SensorChannel::kTin, scenarios::SensorChannel::kTgt,
                                               scenarios::SensorChannel::kSteamFlow};
  int total_nonfinite = 0, total_alarms = 0;
  for (auto ch : channels)
    for (int sign : {1, -1}) {
      SCOPED_TRACE(std::string(scenarios::ToString(ch)) + (sign > 0 ? " +inf" : " -inf"));
      scenarios::Scenario sc = LoadChange(1700.0);
      scenarios::FaultSpec f = Sensor(scenarios::FaultKind::kSensorInf, ch, 1500.0, 1510.0);
      f.sign = sign;
      sc.faults.push_back(f);
      const Trace tr = RunTrace(sc, "fixed:pi");
      CheckInvariants(tr);
      for (const auto& s : tr.steps) {
        total_nonfinite += !s.internal_finite;
        total_alarms += s.alarm;
      }
      const int ci = static_cast<int>(ch);
      EXPECT_EQ(tr.At(1500.0).flag[static_cast<size_t>(ci)], Quality::kBad);
      const bool estimator_input = ch == scenarios::SensorChannel::kX2 || ch == scenarios::SensorChannel::kTin ||
                                   ch == scenarios::SensorChannel::kSteamFlow;
      // The detector statistic is unchanged while its inputs are not usable.
      const double s0 = tr.At(1499.0).statistic;
      for (const auto& s : tr.steps) {
        if (s.t_s < 1500.0 || s.usable[static_cast<size_t>(ci)]) continue;
        if (estimator_input) {
          EXPECT_EQ(s.statistic, s0) << s.t_s;
          EXPECT_EQ(s.est_status, estimators::EstimatorStatus::kInputInvalid) << s.t_s;
        }
      }
      // The level each channel asks for.
      const FallbackLevel want = ch == scenarios::SensorChannel::kY      ? FallbackLevel::kHoldLastGood
                                 : ch == scenarios::SensorChannel::kTgt  ? FallbackLevel::kNoFeedforward
                                                                         : FallbackLevel::kWarn;
      EXPECT_EQ(tr.At(1500.0).level, want);
      EXPECT_EQ(tr.At(1600.0).level, FallbackLevel::kNormal);
      const auto q = EventsOf(tr, "input_quality");
      ASSERT_EQ(q.size(), 2u);
      EXPECT_EQ(q[0].reason, "INPUT_NONFINITE");
    }
  std::printf("FIGURE T02: non-finite internal states = %d; false leak alarms = %d (5 channels x 2 signs)\n",
              total_nonfinite, total_alarms);
}

// ------------------------------------------------------------ T03

TEST(SensorFaultT03, OutOfRangeValuesAreBadAfterPersistenceAndNeverFedToTheEstimator) {
  struct Case {
    scenarios::SensorChannel ch;
    double value;
    const char* what;
  };
  // y -50 and 2000 degC; a negative steam flow; NE 43 3.5 / 21.5 mA on a
  // 0-700 degC 4-20 mA x2 transmitter: (3.5 - 4) / 16 * 700 = -21.9 degC and
  // (21.5 - 4) / 16 * 700 = 765.6 degC.
  const Case cases[] = {{scenarios::SensorChannel::kY, -50.0, "y -50 C"},
                        {scenarios::SensorChannel::kY, 2000.0, "y 2000 C"},
                        {scenarios::SensorChannel::kSteamFlow, -5.0, "negative steam flow"},
                        {scenarios::SensorChannel::kX2, (3.5 - 4.0) / 16.0 * 700.0, "x2 at 3.5 mA"},
                        {scenarios::SensorChannel::kX2, (21.5 - 4.0) / 16.0 * 700.0, "x2 at 21.5 mA"}};
  const int n_bad = estimators::InputQualityConfig{}.n_bad_range;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    scenarios::Scenario sc = LoadChange(1700.0);
    scenarios::FaultSpec f = Sensor(scenarios::FaultKind::kSensorOutOfRange, c.ch, 1500.0, 1530.0);
    f.value = c.value;
    sc.faults.push_back(f);
    const Trace tr = RunTrace(sc, "fixed:pi");
    CheckInvariants(tr);
    const size_t ci = static_cast<size_t>(c.ch);
    int latency = -1;
    for (double t = 1500.0; t < 1530.0 && latency < 0; t += 1.0)
      if (tr.At(t).flag[ci] == Quality::kBad) latency = static_cast<int>(t - 1500.0) + 1;
    EXPECT_EQ(latency, n_bad) << "BAD after n_bad_range samples";
    for (double t = 1500.0; t < 1530.0; t += 1.0) EXPECT_FALSE(tr.At(t).usable[ci]) << "rejected from the first sample";
    if (c.ch != scenarios::SensorChannel::kY) {
      const double s0 = tr.At(1499.0).statistic;
      for (double t = 1500.0; t < 1530.0; t += 1.0) EXPECT_EQ(tr.At(t).statistic, s0) << t;
    }
    const auto q = EventsOf(tr, "input_quality");
    ASSERT_EQ(q.size(), 2u);
    EXPECT_EQ(q[0].reason, "INPUT_RANGE");
    EXPECT_EQ(q[0].t_s, 1500.0 + n_bad - 1);
    std::printf("FIGURE T03 %s: detection latency of BAD = %d steps; false leak alarms = 0\n", c.what, latency);
  }
}

// ------------------------------------------------------------ T04

TEST(SensorFaultT04, FrozenYDuringALoadRampIsFlaggedWithinTFreeze) {
  scenarios::Scenario sc = LoadChange(2600.0);
  // The load ramps back down while y is frozen: 560 -> 535 degC over 2000-2300 s.
  sc.exhaust_temp_c = scenarios::Schedule({{0, 530.0}, {1000, 530.0}, {1300, 560.0}, {2000, 560.0}, {2300, 535.0}});
  sc.faults.push_back(Sensor(scenarios::FaultKind::kSensorFrozen, scenarios::SensorChannel::kY, 2000.0, 2300.0));
  const Trace tr = RunTrace(sc, "fixed:pi");
  CheckInvariants(tr);
  const double t_freeze = estimators::DefaultInputQualityConfig().channels[0].t_freeze_s;
  double flagged = -1.0;
  for (const auto& s : tr.steps)
    if (s.t_s >= 2000.0 && s.flag[0] == Quality::kFrozen) {
      flagged = s.t_s;
      break;
    }
  ASSERT_GE(flagged, 0.0);
  const double latency = flagged - 2000.0;
  EXPECT_LE(latency, t_freeze);
  // Fallback per policy: hold, then hand to the operator after t_hold_s.
  EXPECT_EQ(tr.At(flagged).level, FallbackLevel::kHoldLastGood);
  const double t_hold = estimators::FallbackConfig{}.t_hold_s;
  EXPECT_EQ(tr.At(flagged + t_hold + 1.0).level, FallbackLevel::kOperator);
  const auto q = EventsOf(tr, "input_quality");
  ASSERT_GE(q.size(), 1u);
  EXPECT_EQ(q[0].reason, "INPUT_FROZEN");
  EXPECT_EQ(q[0].t_s, flagged);
  // The true outlet while the command was held during the ramp.
  double dev_hold = 0.0, dev_all = 0.0;
  for (const auto& s : tr.steps) {
    if (s.t_s >= flagged && s.t_s <= flagged + t_hold) dev_hold = std::max(dev_hold, std::abs(s.y_true_c - 515.0));
    if (s.t_s >= 2000.0) dev_all = std::max(dev_all, std::abs(s.y_true_c - 515.0));
  }
  // Recovery: y moves again at 2300; the operator latch clears after its clear steps.
  EXPECT_EQ(tr.steps.back().level, FallbackLevel::kNormal);
  // Bumpless out of the hold (R4): every law tracked the held command while
  // y was usable again on the operator level, so the step that releases the
  // valve moves it no more than the loop's ordinary steps (0.04 kg/s here;
  // 1.28 kg/s on the shipped sensor-faults scenario when the active law did
  // not track).
  double release_s = -1.0;
  for (size_t k = 1; k < tr.steps.size(); ++k)
    if (tr.steps[k - 1].level == FallbackLevel::kOperator && tr.steps[k].level == FallbackLevel::kNormal) {
      release_s = tr.steps[k].t_s;
      EXPECT_LE(std::abs(tr.steps[k].u_kg_s - tr.steps[k - 1].u_kg_s), 0.05) << "at " << release_s << " s";
    }
  EXPECT_GT(release_s, 2300.0) << "the operator level must have been left";
  std::printf("FIGURE T04: freeze-detection latency = %.0f s (t_freeze %.0f s); max |y_true - r| during the %.0f s "
              "hold = %.2f C, over the whole frozen episode and recovery = %.2f C\n",
              latency, t_freeze, t_hold, dev_hold, dev_all);
}

long StepsWithAChannelNotUsable(const Trace& tr) {
  long flagged = 0;
  for (const auto& s : tr.steps)
    flagged += std::any_of(s.usable.begin(), s.usable.end(), [](bool u) { return !u; });
  return flagged;
}

TEST(SensorFaultT04, NoFalseFlagOnNominalClosedLoopRuns) {
  // The first 2 h of the shipped fault-free day (exhaust ramps with the steam
  // flow following, steam-flow moves, setpoint steps) on the reduced plant.
  scenarios::Scenario day =
      scenarios::LoadScenario((fs::path(HRSG_SOURCE_DIR) / "scenarios" / "fault_free_24h.toml").string());
  day.duration_s = 2.0 * 3600.0;
  const Trace tr = RunTrace(day, "fixed:pi");
  CheckInvariants(tr);
  EXPECT_EQ(StepsWithAChannelNotUsable(tr), 0);
  EXPECT_TRUE(EventsOf(tr, "input_quality").empty());
  EXPECT_TRUE(EventsOf(tr, "input_fallback").empty());
  // Noise-free sensors on a constant steam-flow schedule: the channels repeat
  // their values bit for bit at steady state, legitimately; the frozen check
  // is off for them and nothing is flagged.
  scenarios::Scenario quiet = LoadChange(2500.0);
  quiet.sensors.temperature_noise_sd_c = 0.0;
  quiet.sensors.exhaust_noise_sd_c = 0.0;
  quiet.sensors.flow_noise_sd_kg_s = 0.0;
  const Trace tq = RunTrace(quiet, "fixed:pi");
  EXPECT_EQ(StepsWithAChannelNotUsable(tq), 0);
  EXPECT_TRUE(EventsOf(tq, "input_quality").empty());
  std::printf("FIGURE T04 nominal closed loop: %zu steps of the fault-free day + %zu noise-free steps: steps with a "
              "channel not usable = %ld, flag events = %zu\n",
              tr.steps.size(), tq.steps.size(), StepsWithAChannelNotUsable(tr) + StepsWithAChannelNotUsable(tq),
              EventsOf(tr, "input_quality").size() + EventsOf(tq, "input_quality").size());
}

TEST(SensorFaultT04, ThirtyDaysOfSteadyStateSensorsGiveNoFalseFrozen) {
  // The hardest case for the frozen check: 30 days at a steady state, every
  // variation from the sensors' own noise (scenario defaults), 1 s samples.
  plant::SensorParams sp;
  plant::SensorSuite sensors(sp, 1);
  plant::PlantOutputs truth;
  truth.y_c = 515.0;
  truth.x2_c = 441.0;
  truth.t_in_c = 480.0;
  truth.t_gt_c = 530.0;
  truth.steam_flow_kg_s = 65.0;
  sensors.Initialize(truth);
  estimators::InputQualityMonitor mon(estimators::DefaultInputQualityConfig(
      sp.temperature_noise_sd_c, sp.exhaust_noise_sd_c, sp.flow_noise_sd_kg_s));
  std::vector<estimators::QualityEvent> events;
  const long n = 30L * 86400L;
  long not_usable = 0;
  for (long k = 0; k < n; ++k) {
    truth.t_s = static_cast<double>(k);
    const plant::Measurements m = sensors.Sample(truth, 1.0);
    const auto q = mon.Update(truth.t_s, 1.0, {m.y_c, m.x2_c, m.t_in_c, m.t_gt_c, m.steam_flow_kg_s, 0.85}, AllPresent(),
                              events);
    not_usable += !q.all_usable();
  }
  long frozen = 0;
  for (const auto& e : events) frozen += e.to == Quality::kFrozen;
  EXPECT_EQ(frozen, 0);
  EXPECT_EQ(not_usable, 0);
  EXPECT_TRUE(events.empty());
  std::printf("FIGURE T04 30-day soak: %ld samples x 6 channels: false FROZEN = %ld, samples not usable = %ld\n", n,
              frozen, not_usable);
}

// ------------------------------------------------------------ T05

TEST(SensorFaultT05, SingleSpikeIsRejectedWithoutASwitch) {
  scenarios::Scenario sc = LoadChange(1900.0);
  scenarios::FaultSpec f = Sensor(scenarios::FaultKind::kSensorSpike, scenarios::SensorChannel::kY, 1800.0, 1e300);
  f.size = 50.0;
  sc.faults.push_back(f);
  for (const char* policy : {"fixed:pi", "fixed:pinn"}) {
    SCOPED_TRACE(policy);
    const Trace tr = RunTrace(sc, policy);
    CheckInvariants(tr);
    EXPECT_FALSE(tr.At(1800.0).usable[0]);
    EXPECT_EQ(tr.At(1800.0).flag[0], Quality::kGood) << "one spike: rejected, not annunciated";
    EXPECT_EQ(tr.At(1800.0).u_kg_s, tr.At(1799.0).u_kg_s) << "the spike never reaches the law";
    double max_du = 0.0;
    for (double t = 1795.0; t <= 1830.0; t += 1.0)
      max_du = std::max(max_du, std::abs(tr.At(t).u_kg_s - tr.At(t - 1.0).u_kg_s));
    const double rate_limit = plant::ValveParams{}.rate_limit_kg_s2;
    EXPECT_LE(max_du, rate_limit * sc.dt_s);
    EXPECT_EQ(Switches(tr), 0);
    EXPECT_TRUE(EventsOf(tr, "input_quality").empty());
    const auto fb = EventsOf(tr, "input_fallback");
    ASSERT_EQ(fb.size(), 2u);
    EXPECT_EQ(fb[0].reason, "INPUT_RATE");
    std::printf("FIGURE T05 %s: max |du| over [1795, 1830] s = %.5f kg/s (valve rate limit %.2f kg/s per step); "
                "switches = %d\n",
                policy, max_du, rate_limit * sc.dt_s, Switches(tr));
  }
}

// ------------------------------------------------------------ T06

TEST(SensorFaultT06, SlowDriftSizesTheLimitation) {
  // -0.1 degC/min for 2 h on the desuperheater outlet x2 (an estimator input)
  // and, separately, on y (the controlled variable). No leak anywhere: any
  // alarm is the drift imitating one. This test sizes the limitation; the
  // rate and range gates cannot see a drift this slow (by design).
  struct Case {
    scenarios::SensorChannel ch;
    const char* what;
  };
  for (const Case& c : {Case{scenarios::SensorChannel::kX2, "x2"}, Case{scenarios::SensorChannel::kY, "y"}}) {
    SCOPED_TRACE(c.what);
    scenarios::Scenario sc = LoadChange(1500.0 + 7200.0 + 300.0);
    scenarios::FaultSpec f = Sensor(scenarios::FaultKind::kSensorDrift, c.ch, 1500.0, 1500.0 + 7200.0);
    f.rate_per_s = -0.1 / 60.0;
    sc.faults.push_back(f);
    const Trace tr = RunTrace(sc, "fixed:pi");
    int invalid_u = 0, not_usable = 0, alarms = 0;
    double first_alarm = -1.0, f_hat_at_alarm = 0.0, y_dev = 0.0, f_hat_max = 0.0;
    bool was_alarm = false;
    for (const auto& s : tr.steps) {
      invalid_u += !std::isfinite(s.u_kg_s) || s.u_kg_s < tr.u_min || s.u_kg_s > tr.u_max;
      // During the drift (its end is a step back of 12 C, which the rate gate rightly rejects).
      if (s.t_s < f.end_s) not_usable += !s.usable[static_cast<size_t>(c.ch)];
      if (s.t_s < f.end_s) f_hat_max = std::max(f_hat_max, s.f_hat_kg_s);
      alarms += s.alarm && !was_alarm;
      was_alarm = s.alarm;
      if (s.alarm && first_alarm < 0.0) {
        first_alarm = s.t_s;
        f_hat_at_alarm = s.f_hat_kg_s;
      }
      y_dev = std::max(y_dev, std::abs(s.y_true_c - 515.0));
      EXPECT_TRUE(s.internal_finite) << s.t_s;
    }
    EXPECT_EQ(invalid_u, 0);
    EXPECT_EQ(not_usable, 0) << "a 0.1 C/min drift passes every input check (documented limitation)";
    const double f_hat_end = tr.steps.back().f_hat_kg_s;
    if (c.ch == scenarios::SensorChannel::kX2) {
      // A low-reading x2 looks like more spray than commanded: the detector
      // calls it a leak. Expected to be "wrong": f_true = 0.
      EXPECT_GT(first_alarm, 1500.0) << "the x2 drift should imitate a leak";
      EXPECT_GT(f_hat_at_alarm, 0.0);
    } else {
      // y is not an input of the desuperheater balance: no alarm, but the
      // loop regulates the drifting reading, so the true outlet runs off.
      EXPECT_LT(first_alarm, 0.0);
      EXPECT_GT(y_dev, 5.0);
    }
    if (first_alarm < 0.0)
      std::printf("FIGURE T06 drift on %s: no alarm in 2 h; f_hat max during the drift = %.4f kg/s, at end = %.4f "
                  "kg/s vs true f = 0; max |y_true - r| = %.2f C\n",
                  c.what, f_hat_max, f_hat_end, y_dev);
    else
      std::printf("FIGURE T06 drift on %s: first alarm %.0f s after the drift onset (sensor then %.2f C low), "
                  "classified as a valve leak; alarms raised = %d; f_hat at alarm = %.4f kg/s, max during the drift = "
                  "%.4f kg/s, at end = %.4f kg/s vs true f = 0; max |y_true - r| = %.2f C\n",
                  c.what, first_alarm - 1500.0, 0.1 / 60.0 * (first_alarm - 1500.0), alarms, f_hat_at_alarm,
                  f_hat_max, f_hat_end, y_dev);
  }
}

// ------------------------------------------------------------ dropout, shipped scenario

TEST(SensorFaultDropout, AMissingSampleIsAGapAndHoldsForOneEpisode) {
  scenarios::Scenario sc = LoadChange(1600.0);
  sc.faults.push_back(Sensor(scenarios::FaultKind::kSensorDropout, scenarios::SensorChannel::kY, 1500.0, 1501.0));
  const Trace tr = RunTrace(sc, "fixed:pi");
  CheckInvariants(tr);
  EXPECT_EQ(tr.At(1500.0).flag[0], Quality::kGap);
  EXPECT_EQ(tr.At(1500.0).level, FallbackLevel::kHoldLastGood);
  const auto q = EventsOf(tr, "input_quality");
  ASSERT_EQ(q.size(), 2u);
  EXPECT_EQ(q[0].reason, "INPUT_GAP");
}

TEST(SensorFaultScenario, ShippedSensorFaultScenarioRunsWithEveryFaultFlagged) {
  const scenarios::Scenario sc = scenarios::LoadScenario(
      (fs::path(HRSG_SOURCE_DIR) / "scenarios" / "sensor_faults_load_change.toml").string());
  const Trace tr = RunTrace(sc, "fixed:pi");
  CheckInvariants(tr);
  std::vector<std::string> causes;
  for (const auto& e : EventsOf(tr, "input_fallback")) causes.push_back(e.reason);
  for (const char* want : {"INPUT_NONFINITE", "INPUT_RATE", "INPUT_FROZEN", "INPUT_GAP", "INPUT_RANGE"})
    EXPECT_NE(std::find(causes.begin(), causes.end(), want), causes.end()) << want;
  EXPECT_EQ(tr.steps.back().level, FallbackLevel::kNormal);
}

}  // namespace
}  // namespace hrsg::supervisor
