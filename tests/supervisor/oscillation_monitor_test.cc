// Tests of supervisor/oscillation_monitor (Hagglund's detector) and of the
// supervisor's use of it (docs/supervisor.md, "Oscillation monitor"):
//   - a sine above the acceptable amplitude is detected after `count` large
//     half-waves, each half-wave's IAE is the filtered sine's A_f T / pi;
//   - a sine below it, a slow wander, one well-damped disturbance and 24 h
//     of the shipped thermocouple noise are not;
//   - in the supervisor: an arbitrating policy's tuner under which the loop
//     oscillates is latched out with cause OSCILLATION and PI drives from
//     that step, for the hold, doubled on a repeat; a fixed policy and the
//     PI baseline are never latched for it.
#include "supervisor/oscillation_monitor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "supervisor/policy.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {
namespace {

constexpr double kPi = std::numbers::pi;

/// Time of the first detection over n_s one-second samples of e(t), or -1.
template <class F>
double FirstDetection(OscillationMonitor& m, F e, int n_s) {
  for (int k = 0; k < n_s; ++k)
    if (m.Update(k, e(static_cast<double>(k)), 1.0)) return k;
  return -1.0;
}

TEST(OscillationMonitor, DetectsASustainedOscillationAfterCountLargeHalfWaves) {
  OscillationMonitor m;  // 10 s filter, a = 0.03 degC, T = 100 s, 6 half-waves
  EXPECT_NEAR(m.iae_limit_c_s(), 0.03 * 100.0 / kPi, 1e-12);
  EXPECT_DOUBLE_EQ(m.window_s(), 600.0);
  const double amp = 0.1, period = 100.0;
  const double t_det = FirstDetection(m, [&](double t) { return amp * std::sin(2 * kPi * t / period); }, 5000);
  // Crossings of the filtered sine lag the sine's by atan(w tau)/w ~ 8.9 s:
  // ~59, 109, ... s; the sixth ends at ~309 s.
  ASSERT_GT(t_det, 0.0);
  EXPECT_NEAR(t_det, 309.0, 3.0);
  ASSERT_EQ(m.large_half_waves().size(), 6u);
  // Every full half-wave: the filtered amplitude A / sqrt(1 + (w tau)^2)
  // times T / pi (the discrete filter and the 1 s sum within 2 %).
  const double w = 2 * kPi / period;
  const double a_f = amp / std::sqrt(1.0 + w * w * 100.0);
  for (size_t i = 1; i < 6; ++i) {
    EXPECT_NEAR(m.large_half_waves()[i].iae_c_s, a_f * period / kPi, 0.02 * a_f * period / kPi) << i;
    EXPECT_NEAR(m.large_half_waves()[i].duration_s, period / 2, 1.0) << i;
  }
}

TEST(OscillationMonitor, DetectsItThroughTheThermocoupleNoise) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.05);
  OscillationMonitor m;
  const double t_det =
      FirstDetection(m, [&](double t) { return 0.06 * std::sin(2 * kPi * t / 100.0) + noise(rng); }, 5000);
  EXPECT_GT(t_det, 250.0);
  EXPECT_LT(t_det, 700.0);
}

TEST(OscillationMonitor, IgnoresSmallOscillationsSlowWanderAndOneDisturbance) {
  {
    OscillationMonitor m;  // half-wave IAE 0.017 x 100 / pi = 0.54 < 0.95
    EXPECT_LT(FirstDetection(m, [](double t) { return 0.02 * std::sin(2 * kPi * t / 100.0); }, 20000), 0.0);
  }
  {
    OscillationMonitor m;  // large half-waves, but one per 500 s: 2 in the window
    EXPECT_LT(FirstDetection(m, [](double t) { return 0.05 * std::sin(2 * kPi * t / 1000.0); }, 20000), 0.0);
  }
  {
    // A leak-like dip of 1 degC recovered with a 30 % overshoot and a small
    // third lobe (damping ~0.36): three large half-waves at most.
    OscillationMonitor m;
    auto e = [](double t) {
      return t < 100 ? 0.0 : 1.0 * std::exp(-(t - 100) / 90.0) * std::sin(2 * kPi * (t - 100) / 200.0 + 0.3);
    };
    EXPECT_LT(FirstDetection(m, e, 5000), 0.0);
  }
}

TEST(OscillationMonitor, NoFalseDetectionIn24HoursOfThermocoupleNoise) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.05);
  OscillationMonitor m;
  size_t most = 0;
  for (int k = 0; k < 86400; ++k) {
    ASSERT_FALSE(m.Update(k, noise(rng), 1.0)) << "t " << k;
    most = std::max(most, m.large_half_waves().size());
  }
  EXPECT_LT(most, 3u);  // far from the 6 it takes
}

TEST(OscillationMonitor, NonFiniteSamplesAreSkippedAndResetStartsAgain) {
  auto e = [](double t) { return 0.1 * std::sin(2 * kPi * t / 100.0); };
  {
    // NaN samples and steps in the middle of the oscillation: skipped (no
    // crossing, no IAE, the filter keeps its value), so the detection comes
    // when it would have without them (309 +- 3 s).
    OscillationMonitor m;
    int k = 0;
    for (; k < 250; ++k) ASSERT_FALSE(m.Update(k, e(k), 1.0));
    const size_t before = m.large_half_waves().size();
    EXPECT_GE(before, 4u);
    EXPECT_FALSE(m.Update(k, std::nan(""), 1.0));
    EXPECT_FALSE(m.Update(k, std::numeric_limits<double>::infinity(), 1.0));
    EXPECT_FALSE(m.Update(k, 0.1, std::nan("")));
    EXPECT_FALSE(m.Update(k, 0.1, -1.0));
    EXPECT_FALSE(m.Update(std::nan(""), 0.1, 1.0));
    EXPECT_EQ(m.large_half_waves().size(), before);
    while (!m.Update(k, e(k), 1.0)) ASSERT_LT(++k, 2000);
    EXPECT_NEAR(k, 309, 3);
  }
  {
    OscillationMonitor m;
    for (int k = 0; k < 250; ++k) m.Update(k, e(k), 1.0);
    m.Reset();
    EXPECT_TRUE(m.large_half_waves().empty());
    // After a reset the count starts again: six more half-waves.
    int k = 250;
    while (!m.Update(k, e(k), 1.0)) ++k;
    EXPECT_GT(k, 250 + 5 * 50 - 10);
  }
}

TEST(OscillationMonitor, InvalidParametersAreNamed) {
  OscillationMonitorParams p;
  p.amplitude_c = 0.0;
  EXPECT_NE(p.Validate().find("amplitude_c"), std::string::npos);
  EXPECT_THROW(OscillationMonitor{p}, std::invalid_argument);
  p = {};
  p.count = 1;
  EXPECT_NE(p.Validate().find("count"), std::string::npos);
  p = {};
  p.period_s = std::nan("");
  EXPECT_NE(p.Validate().find("period_s"), std::string::npos);
  SupervisorConfig c;
  c.oscillation_hold_steps = 0;
  EXPECT_NE(c.Validate().find("oscillation_hold_steps"), std::string::npos);
  c = {};
  c.oscillation.filter_s = -1.0;
  EXPECT_NE(c.Validate().find("oscillation.filter_s"), std::string::npos);
}

// ---------------------------------------------------------------- supervisor

/// Always picks tuner 1 (an arbitrating policy: it monitors oscillation).
class AlwaysOne final : public ArbitrationPolicy {
 public:
  std::string name() const override { return "test:always-one"; }
  Decision Decide(const Scoreboard&, const estimators::LeakEstimate&, const SupervisorState&) const override {
    return {1, "policy", "always one"};
  }
};

std::vector<TunerEntry> PiAndOther() {
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pinn", tuners::Gains{0.5, 3e-3, 0.02}),
               tuners::GainEnvelope{}});
  return v;
}

/// The oscillation monitor alone: the observations below are a made-up
/// oscillation, not a plant's operating point, so the stability check (tested
/// in supervisor_stability_test) is off.
SupervisorConfig MonitorAlone() {
  SupervisorConfig c;
  c.stability_check = false;
  return c;
}

struct LoopRun {
  std::vector<int> active;
  std::vector<Event> events;
};

/// Step k of a loop whose measured error oscillates (0.1 degC, 100 s)
/// whoever drives: the supervisor only sees the observations.
tuners::Observation OscillatingObs(int k) {
  tuners::Observation o;
  o.t_s = k;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.e_c = 0.1 * std::sin(2 * kPi * k / 100.0);
  o.y_c = o.r_c - o.e_c;
  o.x2_c = 430.0;
  o.t_in_c = 470.0;
  o.t_gt_c = 540.0;
  o.steam_flow_kg_s = 65.0;
  o.u_applied_kg_s = 1.0;
  return o;
}

LoopRun Drive(Supervisor& sup, int n) {
  LoopRun r;
  auto obs = OscillatingObs;
  sup.Initialize(obs(0), 1.0);
  double u = 1.0;
  for (int k = 0; k < n; ++k) {
    tuners::Observation o = obs(k);
    o.u_applied_kg_s = u;
    const StepOutput out = sup.Step(o, {}, r.events);
    u = out.u_kg_s;
    r.active.push_back(out.active);
  }
  return r;
}

std::vector<const Event*> Latches(const LoopRun& r, const std::string& cause) {
  std::vector<const Event*> v;
  for (const auto& e : r.events)
    if (e.kind == "tuner_latch" && e.reason == cause) v.push_back(&e);
  return v;
}

TEST(SupervisorOscillation, TheDrivingTunerIsLatchedOutAndPiDrivesFromThatStepForTheHold) {
  SupervisorConfig cfg = MonitorAlone();
  cfg.oscillation_hold_steps = 600;    // shorter than shipped, to see the repeats
  cfg.oscillation_max_doublings = 3;   // the shipped default is 0 (a flat hold)
  Supervisor sup(PiAndOther(), std::make_unique<AlwaysOne>(), {}, cfg);
  const LoopRun r = Drive(sup, 12000);
  const auto latches = Latches(r, cause::kOscillation);
  ASSERT_GE(latches.size(), 5u);
  const int t1 = static_cast<int>(latches[0]->t_s);
  EXPECT_NEAR(t1, 309, 3);
  EXPECT_EQ(latches[0]->from, "pinn");
  // PI from the step of the detection (the policy's pick falls back at
  // once, with cause OSCILLATION) for exactly the hold.
  for (int k = 0; k < t1; ++k) ASSERT_EQ(r.active[k], 1) << k;
  for (int k = t1; k < t1 + 600; ++k) ASSERT_EQ(r.active[k], 0) << k;
  int fallbacks = 0;
  for (const auto& e : r.events) fallbacks += e.kind == "fallback" && e.reason == cause::kOscillation;
  EXPECT_GE(fallbacks, 1);
  // Evidence: the six half-waves, the limit, the gains, the steps required.
  const auto ev = nlohmann::json::parse(latches[0]->evidence);
  EXPECT_EQ(ev.at("half_waves").size(), 6u);
  EXPECT_NEAR(ev.at("iae_limit_c_s").get<double>(), 0.03 * 100.0 / kPi, 1e-9);
  EXPECT_EQ(ev.at("clear_steps_required").get<int>(), 600);
  EXPECT_EQ(ev.at("repeat_level").get<int>(), 0);
  EXPECT_DOUBLE_EQ(ev.at("gains").at("kp").get<double>(), 0.5);
  // Released after the hold and tripped again by the same oscillation (the
  // count starts afresh when it drives again) within the 2 h window after
  // each clear: the hold doubles up to 2^3.
  std::vector<int> clears;
  for (const auto& e : r.events)
    if (e.kind == "tuner_clear") clears.push_back(static_cast<int>(e.t_s));
  ASSERT_GE(clears.size(), 4u);
  EXPECT_EQ(clears[0], t1 + 600);
  EXPECT_EQ(r.active[clears[0]], 1);  // cleared before the policy decides
  std::vector<int> required;
  for (const Event* l : latches) required.push_back(nlohmann::json::parse(l->evidence).at("clear_steps_required"));
  EXPECT_EQ(required[1], 1200);
  EXPECT_EQ(required[2], 2400);
  EXPECT_EQ(required[3], 4800);
  EXPECT_EQ(required[4], 4800);  // capped at 2^3
  // With the shipped default (no doubling) every hold is the base one.
  SupervisorConfig flat = MonitorAlone();
  flat.oscillation_hold_steps = 600;
  Supervisor sup_flat(PiAndOther(), std::make_unique<AlwaysOne>(), {}, flat);
  const LoopRun rf = Drive(sup_flat, 4000);
  const auto lf = Latches(rf, cause::kOscillation);
  ASSERT_GE(lf.size(), 3u);
  for (const Event* l : lf) EXPECT_EQ(nlohmann::json::parse(l->evidence).at("clear_steps_required").get<int>(), 600);
  for (size_t i = 1; i < 4; ++i) {
    EXPECT_EQ(clears[i] - static_cast<int>(latches[i]->t_s), required[i]) << i;
    EXPECT_GT(latches[i]->t_s, clears[i - 1] + 250) << i;  // six half-waves after re-admission
  }
}

TEST(SupervisorOscillation, ARealFaultDuringTheHoldIsLatchedAsItselfAndKeepsTheHold) {
  // pinn's gains turn NaN ~110 s into its oscillation hold.
  class NaNAfter final : public tuners::GainTuner {
   public:
    std::string_view name() const override { return "pinn"; }
    tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }
    std::string health_detail() const override { return {}; }

   protected:
    tuners::Gains DoPropose(const tuners::Observation& o) override {
      if (o.t_s >= 420 && o.t_s < 423) return {std::nan(""), 3e-3, 0.02};
      return {0.5, 3e-3, 0.02};
    }
  };
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  v.push_back({std::make_unique<NaNAfter>(), tuners::GainEnvelope{}});
  SupervisorConfig cfg = MonitorAlone();
  cfg.oscillation_hold_steps = 600;
  Supervisor sup(std::move(v), std::make_unique<AlwaysOne>(), {}, cfg);
  const LoopRun r = Drive(sup, 1150);  // before a second oscillation trip (~300 s after re-admission)
  const auto osc = Latches(r, cause::kOscillation);
  const auto nan = Latches(r, cause::kGainNonfinite);
  ASSERT_EQ(osc.size(), 1u);
  ASSERT_EQ(nan.size(), 1u);
  EXPECT_EQ(nan[0]->t_s, 420);
  // Out for max(the fault's 60, what was left of the 600-step hold) clean
  // steps, counted from the first clean one after the fault (as T19).
  const int t1 = static_cast<int>(osc[0]->t_s);
  const int left = 600 - (420 - t1 - 1);  // clean steps t1+1 .. 419 were counted
  ASSERT_GT(left, 60);
  const auto ev = nlohmann::json::parse(nan[0]->evidence);
  EXPECT_EQ(ev.at("clear_steps_required").get<int>(), left);
  for (int k = t1; k < 423 + left - 1; ++k) ASSERT_EQ(r.active[k], 0) << k;
  EXPECT_EQ(r.active[423 + left - 1], 1);
}

/// An arbitrating policy that always picks the PI baseline.
class AlwaysZero final : public ArbitrationPolicy {
 public:
  std::string name() const override { return "test:always-zero"; }
  Decision Decide(const Scoreboard&, const estimators::LeakEstimate&, const SupervisorState&) const override {
    return {0, "policy", "always PI"};
  }
};

TEST(SupervisorOscillation, FixedPolicyAndThePiBaselineAreNeverLatchedForIt) {
  {
    Supervisor sup(PiAndOther(), std::make_unique<FixedPolicy>("pinn", 1), {});
    const LoopRun r = Drive(sup, 3000);
    EXPECT_TRUE(Latches(r, cause::kOscillation).empty());
    for (int a : r.active) ASSERT_EQ(a, 1);
  }
  {
    // An arbitrating policy (the monitor runs) with PI driving the
    // oscillating loop: nothing to latch.
    Supervisor sup(PiAndOther(), std::make_unique<AlwaysZero>(), {});
    ASSERT_TRUE(sup.policy().monitors_oscillation());
    const LoopRun r = Drive(sup, 3000);
    EXPECT_TRUE(Latches(r, cause::kOscillation).empty());
    for (int a : r.active) ASSERT_EQ(a, 0);
  }
}

TEST(SupervisorOscillation, ReplayJudgesOnlyTheLoopTheRecordedCommandsAreTheActiveTunersOf) {
  auto drive = [](bool own_record) {
    Supervisor sup(PiAndOther(), std::make_unique<AlwaysOne>(), {}, MonitorAlone());
    std::vector<Event> events;
    double would = 1.0;
    for (int k = 0; k < 3000; ++k) {
      tuners::Observation o = OscillatingObs(k);
      // A run's own record applied the active law's command; another
      // controller's record did not (here: a constant command).
      const double recorded = own_record ? would : 1.0;
      o.u_applied_kg_s = recorded;
      if (k == 0) sup.Initialize(o, 1.0);
      would = sup.Step(o, {}, events, recorded).u_kg_s;
    }
    int n = 0;
    for (const auto& e : events) n += e.kind == "tuner_latch" && e.reason == cause::kOscillation;
    return n;
  };
  EXPECT_GE(drive(true), 1);
  EXPECT_EQ(drive(false), 0);
}

}  // namespace
}  // namespace hrsg::supervisor
