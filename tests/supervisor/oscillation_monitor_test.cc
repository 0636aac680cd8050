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

TEST(OscillationMonitor, ResetAndNonFiniteSamples) {
  OscillationMonitor m;
  auto e = [](double t) { return 0.1 * std::sin(2 * kPi * t / 100.0); };
  for (int k = 0; k < 250; ++k) m.Update(k, e(k), 1.0);
  EXPECT_GE(m.large_half_waves().size(), 4u);
  const size_t before = m.large_half_waves().size();
  // NaN samples and steps are skipped, not counted and not crossings.
  EXPECT_FALSE(m.Update(250, std::nan(""), 1.0));
  EXPECT_FALSE(m.Update(250, 0.1, std::nan("")));
  EXPECT_FALSE(m.Update(250, 0.1, -1.0));
  EXPECT_EQ(m.large_half_waves().size(), before);
  m.Reset();
  EXPECT_TRUE(m.large_half_waves().empty());
  // After a reset the count starts again: 6 more half-waves.
  int k = 250;
  while (!m.Update(k, e(k), 1.0)) ++k;
  EXPECT_GT(k, 250 + 5 * 50 - 10);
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

struct LoopRun {
  std::vector<int> active;
  std::vector<Event> events;
};

/// The measured error oscillates (0.1 degC, 100 s) whoever drives: the
/// supervisor only sees the observations.
LoopRun Drive(Supervisor& sup, int n) {
  LoopRun r;
  auto obs = [](int k) {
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
  };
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

TEST(SupervisorOscillation, TheDrivingTunerIsLatchedOutAndPiDrivesFromThatStep) {
  SupervisorConfig cfg;
  cfg.oscillation_hold_steps = 600;  // shorter than shipped, to see the repeat
  Supervisor sup(PiAndOther(), std::make_unique<AlwaysOne>(), {}, cfg);
  const LoopRun r = Drive(sup, 2500);
  const auto latches = Latches(r, cause::kOscillation);
  ASSERT_GE(latches.size(), 2u);
  const int t1 = static_cast<int>(latches[0]->t_s);
  EXPECT_NEAR(t1, 309, 3);
  EXPECT_EQ(latches[0]->from, "pinn");
  // PI from the step of the detection (the policy's pick falls back at once).
  for (int k = 0; k < t1; ++k) ASSERT_EQ(r.active[k], 1) << k;
  for (int k = t1; k < t1 + 599; ++k) ASSERT_EQ(r.active[k], 0) << k;
  // Evidence: the six half-waves, the limit, the gains, the steps required.
  const auto ev = nlohmann::json::parse(latches[0]->evidence);
  EXPECT_EQ(ev.at("half_waves").size(), 6u);
  EXPECT_NEAR(ev.at("iae_limit_c_s").get<double>(), 0.03 * 100.0 / kPi, 1e-5);
  EXPECT_EQ(ev.at("clear_steps_required").get<int>(), 600);
  EXPECT_DOUBLE_EQ(ev.at("gains").at("kp").get<double>(), 0.5);
  // Released after the hold, tripped again by the same oscillation (the
  // count starts afresh when it drives again), now for twice the hold.
  int clear_t = -1;
  for (const auto& e : r.events)
    if (e.kind == "tuner_clear" && e.t_s > t1) {
      clear_t = static_cast<int>(e.t_s);
      break;
    }
  EXPECT_EQ(clear_t, t1 + 599);
  EXPECT_EQ(r.active[clear_t], 1);  // cleared before the policy decides
  const auto ev2 = nlohmann::json::parse(latches[1]->evidence);
  EXPECT_EQ(ev2.at("clear_steps_required").get<int>(), 1200);
  EXPECT_EQ(ev2.at("trips_in_window").get<int>(), 2);
  EXPECT_GT(latches[1]->t_s, clear_t + 250);
}

TEST(SupervisorOscillation, FixedPolicyAndThePiBaselineAreNeverLatchedForIt) {
  {
    Supervisor sup(PiAndOther(), std::make_unique<FixedPolicy>("pinn", 1), {});
    const LoopRun r = Drive(sup, 3000);
    EXPECT_TRUE(Latches(r, cause::kOscillation).empty());
    for (int a : r.active) ASSERT_EQ(a, 1);
  }
  {
    Supervisor sup(PiAndOther(), std::make_unique<FixedPolicy>("pi", 0), {});
    const LoopRun r = Drive(sup, 3000);
    EXPECT_TRUE(Latches(r, cause::kOscillation).empty());
  }
}

}  // namespace
}  // namespace hrsg::supervisor
