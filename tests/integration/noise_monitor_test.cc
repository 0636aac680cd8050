// docs/reliability.md T29 in closed loop (truth plant, fixed:pi): the residual-
// noise monitor stays quiet on the shipped fault-free day across its load
// range (its ratio sigma_hat / sigma_dc measured there), and raises one
// annunciated `noise_alarm` when the temperature sensors are 20 % noisier
// than the estimator was designed for, none at +10 % of the temperature
// noise (eps grows less: the flow's noise is unchanged), with its evidence.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "scenarios/scenario.h"
#include "studies/campaign.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

using namespace hrsg::studies;  // the study drivers these targets are measured with

RunResult RunWithNoise(const std::string& file, double temperature_noise_sd_c) {
  scenarios::Scenario sc = scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/" + file);
  sc.sensors.temperature_noise_sd_c = temperature_noise_sd_c;
  RunOptions ro;
  ro.policy = "fixed:pi";
  return RunScenario(sc, ro);
}

TEST(NoiseMonitor, QuietThroughTheFaultFreeDaysLoadRange) {
  const RunResult r = RunWithNoise("fault_free_24h.toml", 0.05);
  ASSERT_TRUE(r.fault.noise_ratio_min && r.fault.noise_ratio_max);
  std::printf("FIGURE T29 fault-free 24 h: sigma_hat / sigma_dc in [%.3f, %.3f] once warmed up, %d noise alarms\n",
              *r.fault.noise_ratio_min, *r.fault.noise_ratio_max, r.fault.noise_alarms);
  EXPECT_EQ(r.fault.noise_alarms, 0);
  // Within 10 % of the design everywhere: the whitening holds across the load range.
  EXPECT_GT(*r.fault.noise_ratio_min, 0.9);
  EXPECT_LT(*r.fault.noise_ratio_max, 1.05);
}

TEST(NoiseMonitor, RaisesWhenTheTemperatureSensorsAreNoisierThanDesigned) {
  const RunResult nominal = RunWithNoise("paper_load_ramp_leak.toml", 0.05);
  const RunResult plus10 = RunWithNoise("paper_load_ramp_leak.toml", 0.055);
  const RunResult plus20 = RunWithNoise("paper_load_ramp_leak.toml", 0.06);
  std::printf("FIGURE T29 paper scenario: ratio max %.3f / %.3f / %.3f at 0.050 / 0.055 / 0.060 degC\n",
              nominal.fault.noise_ratio_max.value_or(-1.0), plus10.fault.noise_ratio_max.value_or(-1.0),
              plus20.fault.noise_ratio_max.value_or(-1.0));
  EXPECT_EQ(nominal.fault.noise_alarms, 0);
  EXPECT_EQ(plus10.fault.noise_alarms, 0);
  EXPECT_EQ(plus20.fault.noise_alarms, 1);
  int events = 0;
  for (const Event& e : plus20.events) {
    if (e.kind != "noise_alarm") continue;
    ++events;
    EXPECT_EQ(e.from, "normal");
    EXPECT_EQ(e.to, "high");
    EXPECT_EQ(e.reason, "residual_noise");
    EXPECT_NE(e.evidence.find("\"ratio\":"), std::string::npos) << e.evidence;
    EXPECT_NE(e.evidence.find("\"threshold\":1.1"), std::string::npos) << e.evidence;
    EXPECT_TRUE(IsAnnunciated(e));
  }
  EXPECT_EQ(events, 1);
  // The leak is still found, and sized, with the noisier sensors.
  EXPECT_TRUE(plus20.fault.detected);
  EXPECT_EQ(plus20.fault.false_alarms, 0);
}

}  // namespace
}  // namespace hrsg::supervisor
