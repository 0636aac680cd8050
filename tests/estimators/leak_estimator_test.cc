// Tests of estimators/leak_estimator.h in the closed loop of the reduced plant
// with sensor noise: detection delays and sizing against the targets,
// quiet through fault-free moves, the false-alarm rate of the real residual
// against the design, alarm logic, and bad input that freezes the statistics.
#include "estimators/leak_estimator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"
#include "scenarios/scenario.h"

namespace hrsg::estimators {
namespace {

using test_support::AddLeak;
using test_support::LoopRecord;
using test_support::RunClosedLoop;
using test_support::SteadyScenario;


double FirstRaise(const std::vector<LoopRecord>& recs, double from_s = -1.0) {
  for (const auto& r : recs)
    if (r.t_s >= from_s && r.est.event == AlarmEvent::kRaised) return r.t_s;
  return std::nan("");
}
int Count(const std::vector<LoopRecord>& recs, AlarmEvent e) {
  int n = 0;
  for (const auto& r : recs) n += r.est.event == e;
  return n;
}
const LoopRecord& At(const std::vector<LoopRecord>& recs, double t_s) {
  return recs.at(static_cast<std::size_t>(std::lround(t_s)));
}

TEST(LeakEstimatorConfig, ValidateNamesTheField) {
  LeakEstimatorConfig c;
  EXPECT_EQ(c.Validate(), "");
  c.target_arl0_samples = 1.0;
  EXPECT_NE(c.Validate().find("target_arl0_samples"), std::string::npos);
  c = {};
  c.design_shift_kg_s = -0.1;
  EXPECT_NE(c.Validate().find("design_shift_kg_s"), std::string::npos);
  c = {};
  c.residual.flow_noise_sd_kg_s = -1.0;
  EXPECT_NE(c.Validate().find("residual.flow_noise_sd_kg_s"), std::string::npos);
  c = {};
  c.sizer.time_constant_s = 0.5;
  EXPECT_NE(c.Validate().find("sizer.time_constant_s"), std::string::npos);
  EXPECT_THROW(LeakEstimator{c}, std::invalid_argument);
}

TEST(LeakEstimator, DesignFollowsTheConfig) {
  const LeakEstimator est;
  const auto& nm = est.noise_model();
  EXPECT_NEAR(est.design_shift_sigma(), 0.05 / nm.whitened_sd_kg_s, 1e-12);
  EXPECT_NEAR(est.design().kappa, 0.5 * est.design_shift_sigma(), 1e-12);
  EXPECT_NEAR(ExactArl(0.0, est.design().kappa, est.design().h) / 2.592e6, 1.0, 1e-6);
}

// Issue targets at steady load: 0.1 kg/s within 60 s, 0.2 kg/s within 30 s
// (five noise seeds each; the worst one must meet the target).
// A record sampled every dt s (issue 22 item 7): the estimator at that
// period keeps the mean time between false alarms in seconds. The exact
// zero-state ARL0 of the design made at dt, times dt, is 30 days, the 1 s
// design's; outside 0.5..10 s there is no adapted design.
TEST(LeakEstimator, ConfigForPeriodKeepsTheMeanTimeBetweenFalseAlarmsInSeconds) {
  const LeakEstimatorConfig base = LeakEstimatorConfigFor("truth");
  const LeakEstimator at1(base);
  const double arl0_1s_s = ExactArl(0.0, at1.design().kappa, at1.design().h) * base.residual.dt_s;
  EXPECT_NEAR(arl0_1s_s, 2.592e6, 1e-6 * 2.592e6);
  double h_prev = at1.design().h;
  for (const double dt : {2.0, 5.0, 10.0}) {
    const auto c = ConfigForPeriod(base, dt);
    ASSERT_TRUE(c) << dt;
    EXPECT_EQ(c->residual.dt_s, dt);
    EXPECT_EQ(c->sizer.dt_s, dt);
    EXPECT_DOUBLE_EQ(c->target_arl0_samples, 2.592e6 / dt);
    const LeakEstimator e(*c);
    const double arl0_s = ExactArl(0.0, e.design().kappa, e.design().h) * dt;
    EXPECT_NEAR(arl0_s, 2.592e6, 1e-6 * 2.592e6) << dt;
    // Fewer samples per 30 days: a lower threshold for the same hours.
    EXPECT_LT(e.design().h, h_prev) << dt;
    h_prev = e.design().h;
    // The noise model is the one of the new period, not the 1 s one's.
    EXPECT_NE(e.noise_model().dc_sd_kg_s, at1.noise_model().dc_sd_kg_s) << dt;
  }
  EXPECT_TRUE(ConfigForPeriod(base, 1.0));
  EXPECT_TRUE(ConfigForPeriod(base, kMinAdaptedPeriodS));
  EXPECT_FALSE(ConfigForPeriod(base, 0.4));
  EXPECT_FALSE(ConfigForPeriod(base, 10.5));
  EXPECT_FALSE(ConfigForPeriod(base, 20.0));
  EXPECT_FALSE(ConfigForPeriod(base, std::nan("")));
}

TEST(LeakEstimator, DetectsStepLeaksWithinTargetDelay) {
  for (auto [f, limit_s] : {std::pair{0.1, 60.0}, std::pair{0.2, 30.0}}) {
    double worst = 0.0;
    for (std::uint64_t seed = 1; seed <= 5; ++seed) {
      auto sc = SteadyScenario(1600, seed);
      AddLeak(sc, 1000, f);
      const auto recs = RunClosedLoop(sc, {.estimator = LeakEstimatorConfig{}});
      EXPECT_EQ(Count(recs, AlarmEvent::kRaised), 1) << f << " seed " << seed;
      const double t = FirstRaise(recs);
      ASSERT_TRUE(std::isfinite(t)) << f << " seed " << seed;
      EXPECT_GE(t, 1000.0);  // no alarm before the onset
      worst = std::max(worst, t - 1000.0);
    }
    EXPECT_LE(worst, limit_s) << f;
    RecordProperty("worst_delay_s_" + std::to_string(f), std::to_string(worst));
  }
}

// |f_hat - f| <= max(10 % f, 0.02 kg/s) 300 s after onset (steps), and 300 s
// after an incipient leak has grown (600 s ramp), across the grid's sizes.
TEST(LeakEstimator, SizesStepAndIncipientLeaks) {
  for (double f : {0.05, 0.1, 0.2, 0.4, 0.8}) {
    for (double ramp : {0.0, 600.0}) {
      auto sc = SteadyScenario(2000, 3);
      AddLeak(sc, 600, f, ramp);
      const auto recs = RunClosedLoop(sc, {.estimator = LeakEstimatorConfig{}});
      const LoopRecord& r = At(recs, 600 + ramp + 300);
      EXPECT_NEAR(r.est.leak.f_kg_s, f, std::max(0.1 * f, 0.02)) << f << " ramp " << ramp;
      EXPECT_TRUE(r.est.leak.alarm);
      EXPECT_TRUE(r.est.leak.converged);
      EXPECT_LT(r.est.leak.sigma_kg_s, 0.01);
      EXPECT_EQ(Count(recs, AlarmEvent::kRaised), 1);
    }
  }
}

// Onset during a load ramp and during a steam-flow change still detects and sizes.
TEST(LeakEstimator, DetectsDuringLoadRampAndFlowChange) {
  scenarios::Scenario ramp = test_support::LoadShippedScenario("load_ramp.toml");
  scenarios::Scenario flow = test_support::LoadShippedScenario("steam_flow_change.toml");
  for (auto* sc : {&ramp, &flow}) {
    const double onset = sc->exhaust_temp_c.points().size() > 1 ? sc->exhaust_temp_c.points()[1].t_s + 60.0
                                                                 : sc->steam_flow_kg_s.points()[1].t_s + 30.0;
    AddLeak(*sc, onset, 0.1);
    const auto recs = RunClosedLoop(*sc, {.estimator = LeakEstimatorConfig{}});
    const double t = FirstRaise(recs);
    ASSERT_TRUE(std::isfinite(t)) << sc->name;
    EXPECT_GE(t, onset) << sc->name;
    EXPECT_LE(t - onset, 60.0) << sc->name;
    EXPECT_NEAR(At(recs, onset + 300).est.leak.f_kg_s, 0.1, 0.02) << sc->name;
  }
}

TEST(LeakEstimator, QuietThroughFaultFreeMoves) {
  for (const char* file : {"load_ramp.toml", "setpoint_steps.toml", "steam_flow_change.toml"}) {
    const auto recs = RunClosedLoop(test_support::LoadShippedScenario(file), {.estimator = LeakEstimatorConfig{}});
    EXPECT_EQ(Count(recs, AlarmEvent::kRaised), 0) << file;
    double max_ratio = 0.0, max_f = 0.0;
    for (const auto& r : recs) {
      max_ratio = std::max(max_ratio, r.est.detector.test_ratio);
      max_f = std::max(max_f, r.est.leak.f_kg_s);
    }
    EXPECT_LT(max_ratio, 0.5) << file;  // far from the gate, not just under it
    EXPECT_LT(max_f, 0.02) << file;
  }
}

TEST(LeakEstimator, AlarmClearsAfterTheLeakStopsAndHolds) {
  auto sc = SteadyScenario(3000, 8);
  AddLeak(sc, 600, 0.2);
  sc.faults.back().end_s = 700;  // a 100 s leak: the alarm must still be held >= 300 s
  const LeakEstimatorConfig cfg;
  const auto recs = RunClosedLoop(sc, {.estimator = cfg});
  EXPECT_EQ(Count(recs, AlarmEvent::kRaised), 1);
  ASSERT_EQ(Count(recs, AlarmEvent::kCleared), 1);
  double raised = FirstRaise(recs), cleared = 0.0;
  for (const auto& r : recs)
    if (r.est.event == AlarmEvent::kCleared) cleared = r.t_s;
  EXPECT_GE(cleared - raised, cfg.min_alarm_duration_s);
  EXPECT_GE(cleared - 700.0, cfg.clear_delay_s);
  EXPECT_LT(cleared - 700.0, cfg.clear_delay_s + 200.0);
  EXPECT_FALSE(recs.back().est.leak.alarm);
}

TEST(LeakEstimator, LatchedAlarmNeedsAcknowledge) {
  LeakEstimatorConfig cfg;
  cfg.require_acknowledge = true;
  LeakEstimator est(cfg);
  // Drive the estimator directly with a synthetic steady plant: leak 0.3 kg/s for 200 s.
  // x2 from the model's steady state with the total spray, T_in 495, 65 kg/s.
  const plant::ReducedModel model(cfg.residual.model);
  auto input = [&](double t, double leak) {
    const double u = 0.85 - leak;
    const double x2 = model.SteadyState({0.85, 65.0, 530.0, 495.0, 0.0}).x2_c;
    return LeakEstimatorInput{t, 1.0, x2, 495.0, 65.0, u + 0.0 * leak, true};
  };
  int raised = 0, cleared = 0;
  for (int k = 0; k < 2000; ++k) {
    const auto o = est.Update(input(k, k >= 200 && k < 400 ? 0.3 : 0.0));
    raised += o.event == AlarmEvent::kRaised;
    cleared += o.event == AlarmEvent::kCleared;
  }
  EXPECT_EQ(raised, 1);
  EXPECT_EQ(cleared, 0);  // clear condition long met, but not acknowledged
  est.Acknowledge();
  const auto o = est.Update(input(2000, 0.0));
  EXPECT_EQ(o.event, AlarmEvent::kCleared);
}

// T01/T02: NaN or +-Inf in each channel for 10 s while a leak is being sized:
// nothing is fed, everything stays finite, the estimate and statistic are
// frozen, and the estimator recovers after a re-warm.
TEST(LeakEstimator, InvalidInputFreezesTheStatistics) {
  for (int channel = 0; channel < 5; ++channel) {
    auto sc = SteadyScenario(2200, 9);
    AddLeak(sc, 600, 0.2);
    const double bad = channel % 2 ? INFINITY : std::nan("");
    const auto recs = RunClosedLoop(sc, {.estimator = LeakEstimatorConfig{}, .estimator_hook = [&](LeakEstimatorInput& in) {
      if (in.t_s < 1500 || in.t_s >= 1510) return;
      switch (channel) {
        case 0: in.x2_c = bad; break;
        case 1: in.t_in_c = bad; break;
        case 2: in.steam_flow_kg_s = -bad; break;
        case 3: in.x2_c = 2000.0; break;   // out of range
        case 4: in.valid = false; break;   // flagged BAD upstream
      }
    }});
    const LoopRecord& before = At(recs, 1499);
    for (double t = 1500; t < 1510; ++t) {
      const auto& o = At(recs, t).est;
      EXPECT_EQ(o.status, EstimatorStatus::kInputInvalid) << channel;
      EXPECT_EQ(o.detector.statistic, before.est.detector.statistic) << channel;
      EXPECT_EQ(o.leak.f_kg_s, before.est.leak.f_kg_s) << channel;
      EXPECT_EQ(o.leak.sigma_kg_s, before.est.leak.sigma_kg_s) << channel;
      EXPECT_TRUE(o.leak.alarm);
    }
    for (const auto& r : recs) {
      ASSERT_TRUE(std::isfinite(r.est.residual.value) && std::isfinite(r.est.whitened.value) &&
                  std::isfinite(r.est.detector.statistic) && std::isfinite(r.est.leak.f_kg_s) &&
                  std::isfinite(r.est.leak.sigma_kg_s) && std::isfinite(r.est.z))
          << channel << " t " << r.t_s;
    }
    EXPECT_EQ(At(recs, 1515).est.status, EstimatorStatus::kWarmingUp) << channel;
    EXPECT_EQ(At(recs, 1700).est.status, EstimatorStatus::kOk) << channel;
    EXPECT_NEAR(At(recs, 2100).est.leak.f_kg_s, 0.2, 0.02) << channel;
    EXPECT_EQ(Count(recs, AlarmEvent::kRaised), 1) << channel;
    EXPECT_EQ(Count(recs, AlarmEvent::kCleared), 0) << channel;
  }
}

TEST(LeakSizer, TracksWithTheConfiguredTimeConstantAndStaysNonNegative) {
  LeakSizerConfig c;
  LeakSizer s(c);
  for (int k = 0; k < 2000; ++k) s.Update(0.0, 0.01);
  for (int k = 0; k < static_cast<int>(c.time_constant_s); ++k) s.Update(0.5, 0.01);
  // A first-order tracker reaches 1 - e^-1 of a step in one time constant.
  EXPECT_NEAR(s.estimate().f_kg_s / 0.5, 1.0 - std::exp(-1.0), 0.03);
  for (int k = 0; k < 2000; ++k) s.Update(-0.3, 0.01);
  EXPECT_EQ(s.estimate().f_kg_s, 0.0);
  EXPECT_NEAR(s.unconstrained_kg_s(), -0.3, 1e-3);
  const LeakEstimate e = s.Update(std::nan(""), 0.01);
  EXPECT_TRUE(std::isfinite(e.sigma_kg_s));
}

}  // namespace
}  // namespace hrsg::estimators
