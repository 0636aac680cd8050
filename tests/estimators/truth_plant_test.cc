// The leak estimator against the higher-fidelity truth plant (plant/
// truth_plant.h), the targets with sensor noise on: the reduced
// balance now carries real model mismatch (IF97 enthalpies, desuperheater
// wall, link piping), budgeted by the fitted parameters and the mismatch sd.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <utility>
#include <vector>
#include <string>

#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"
#include "estimators/leak_estimator.h"
#include "plant/truth_plant.h"
#include "scenarios/scenario.h"
#include "tuners/baseline_pi.h"
#include "tuners/gains.h"

namespace hrsg::estimators {
namespace {

using test_support::AddLeak;
using test_support::LoopRecord;
using test_support::RunClosedLoop;
using test_support::SteadyScenario;


std::vector<LoopRecord> RunTruth(const scenarios::Scenario& sc) {
  plant::TruthPlant tp;
  return RunClosedLoop(sc, {.plant = &tp, .estimator = LeakEstimatorConfigFor("truth")});
}

double FirstRaise(const std::vector<LoopRecord>& recs) {
  for (const auto& r : recs)
    if (r.est.event == AlarmEvent::kRaised) return r.t_s;
  return std::nan("");
}

TEST(TruthPlantEstimator, DetectsStepLeaksWithinTargetDelay) {
  for (auto [f, limit_s] : {std::pair{0.1, 60.0}, std::pair{0.2, 30.0}}) {
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      auto sc = SteadyScenario(1400, seed);
      AddLeak(sc, 1000, f);
      const double t = FirstRaise(RunTruth(sc));
      ASSERT_TRUE(std::isfinite(t)) << f << " seed " << seed;
      EXPECT_GE(t, 1000.0) << f << " seed " << seed;
      EXPECT_LE(t - 1000.0, limit_s) << f << " seed " << seed;
    }
  }
}

TEST(TruthPlantEstimator, SizesStepAndIncipientLeaks) {
  for (double f : {0.05, 0.1, 0.4, 0.8}) {
    for (double ramp : {0.0, 600.0}) {
      auto sc = SteadyScenario(600 + ramp + 301, 4);
      AddLeak(sc, 600, f, ramp);
      const auto recs = RunTruth(sc);
      const auto& r = recs.back();
      EXPECT_NEAR(r.est.leak.f_kg_s, f, std::max(0.1 * f, 0.02)) << f << " ramp " << ramp;
      EXPECT_TRUE(r.est.leak.alarm) << f << " ramp " << ramp;
    }
  }
}

TEST(TruthPlantEstimator, QuietThroughFaultFreeMoves) {
  for (const char* file : {"load_ramp.toml", "setpoint_steps.toml", "steam_flow_change.toml"}) {
    const auto recs = RunTruth(test_support::LoadShippedScenario(file));
    int raised = 0;
    double max_f = 0.0;
    for (const auto& r : recs) {
      raised += r.est.event == AlarmEvent::kRaised;
      max_f = std::max(max_f, r.est.leak.f_kg_s);
    }
    EXPECT_EQ(raised, 0) << file;
    EXPECT_LT(max_f, 0.04) << file;
  }
}

// Whatever the controller does, no leak means no alarm: the setpoint steps
// (large, fast valve strokes down to the closed stop) under 3x the baseline
// PI gains, and under a tuner whose gains jump every 30 s to a random point
// of the whole gain envelope (tuners::GainEnvelope), as an online learner's
// may. Before the storage terms were fitted on excited data, the first
// raised two alarms on this scenario (residual 0.08 kg/s at x2 rising
// 0.6 degC/s).
TEST(TruthPlantEstimator, QuietUnderAggressiveAndWanderingControllers) {
  const auto sc = test_support::LoadShippedScenario("setpoint_steps.toml");
  const tuners::Gains b = tuners::BaselinePiGains();
  const tuners::GainEnvelope env;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  tuners::Gains wander = b;
  const std::vector<std::pair<const char*, test_support::GainSchedule>> controllers{
      {"3x PI", [&](long) { return tuners::Gains{3.0 * b.kp, 3.0 * b.ki, b.kff}; }},
      {"wandering", [&](long k) {
         if (k % 30 == 0)
           wander = {env.kp_min + unit(rng) * (env.kp_max - env.kp_min),
                     env.ki_min + unit(rng) * (env.ki_max - env.ki_min),
                     env.kff_min + unit(rng) * (env.kff_max - env.kff_min)};
         return wander;
       }}};
  for (const auto& [name, schedule] : controllers) {
    plant::TruthPlant tp;
    const auto recs = RunClosedLoop(sc, {.plant = &tp, .estimator = LeakEstimatorConfigFor("truth"), .schedule = schedule});
    int raised = 0;
    double max_ratio = 0.0, max_r = -1.0;
    for (const auto& r : recs) {
      raised += r.est.event == AlarmEvent::kRaised;
      max_ratio = std::max(max_ratio, r.est.detector.test_ratio);
      if (r.est.status == EstimatorStatus::kOk) max_r = std::max(max_r, r.est.residual.value);
    }
    EXPECT_EQ(raised, 0) << name;
    EXPECT_EQ(recs.back().est.crossings, 0) << name;
    EXPECT_LT(max_ratio, 0.5) << name;  // far from the gate, not just under it
    EXPECT_LT(max_r, 0.03) << name;     // the residual itself stays small
  }
}

}  // namespace
}  // namespace hrsg::estimators
