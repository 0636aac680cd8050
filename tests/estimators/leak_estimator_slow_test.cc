// Long closed-loop runs of the leak estimator (label `slow`, still run by
// ctest): the 24 h fault-free day of the shipped scenarios, and the
// false-alarm rate of the real residual against the threshold formula.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"
#include "estimators/leak_estimator.h"
#include "plant/truth_plant.h"
#include "scenarios/scenario.h"
#include "tuners/baseline_pi.h"

namespace hrsg::estimators {
namespace {

using test_support::RunClosedLoop;
using test_support::SteadyScenario;

// Issue target: no alarm in a 24 h fault-free run with load, setpoint and
// steam-flow moves, at the default design (ARL0 30 days).
TEST(LeakEstimatorSlow, NoAlarmInTheFaultFreeDay) {
  const auto sc = test_support::LoadShippedScenario("fault_free_24h.toml");
  ASSERT_TRUE(sc.faults.empty());
  ASSERT_GE(sc.duration_s, 86400.0);
  const auto recs = RunClosedLoop(sc, {.estimator = LeakEstimatorConfig{}});
  int raised = 0;
  double max_ratio = 0.0, max_f = 0.0;
  for (const auto& r : recs) {
    raised += r.est.event == AlarmEvent::kRaised;
    max_ratio = std::max(max_ratio, r.est.detector.test_ratio);
    max_f = std::max(max_f, r.est.leak.f_kg_s);
  }
  EXPECT_EQ(raised, 0);
  EXPECT_EQ(recs.back().est.crossings, 0);
  EXPECT_LT(max_f, 0.02);
  RecordProperty("max_test_ratio", std::to_string(max_ratio));
  RecordProperty("max_f_hat_kg_s", std::to_string(max_f));
}

// The real residual (not i.i.d. by construction) with the threshold from the
// formula: the number of CUSUM crossings over 2 fault-free days matches the
// design ARL0 within +-15 % (design shift 1 sigma, no mismatch budget, no clip).
TEST(LeakEstimator, FalseAlarmRateOfTheRealResidualMatchesDesign) {
  LeakEstimatorConfig cfg;
  cfg.residual.model_mismatch_sd_kg_s = 0.0;
  cfg.residual.storage_uncertainty = 0.0;
  cfg.design_shift_kg_s = DeriveNoiseModel(cfg.residual).whitened_sd_kg_s;  // delta = 1
  cfg.target_arl0_samples = 1000.0;
  cfg.clip_fraction_of_h = 1.0;
  const double days = 2.0;
  const auto recs = RunClosedLoop(SteadyScenario(days * 86400.0, 2024), {.estimator = cfg});
  long fed = 0;
  for (const auto& r : recs) fed += r.est.status == EstimatorStatus::kOk;
  const double arl = static_cast<double>(fed) / static_cast<double>(recs.back().est.crossings);
  EXPECT_NEAR(arl / 1000.0, 1.0, 0.15) << "crossings " << recs.back().est.crossings;
  RecordProperty("arl0_real_residual_design_1000", std::to_string(arl));
}

// The truth plant through the same fault-free day, at the default design.
TEST(LeakEstimatorSlow, NoAlarmInTheFaultFreeDayOnTheTruthPlant) {
  const auto sc = test_support::LoadShippedScenario("fault_free_24h.toml");
  plant::TruthPlant tp;
  const auto recs = RunClosedLoop(sc, {.plant = &tp, .estimator = LeakEstimatorConfigFor("truth")});
  int raised = 0;
  double max_f = 0.0;
  for (const auto& r : recs) {
    raised += r.est.event == AlarmEvent::kRaised;
    max_f = std::max(max_f, r.est.leak.f_kg_s);
  }
  EXPECT_EQ(raised, 0);
  EXPECT_LT(max_f, 0.04);
  RecordProperty("truth_max_f_hat_kg_s", std::to_string(max_f));
}

// TruthPlantBalanceParams() are what FitBalanceParameters gives on the first
// 40,000 s of the fault-free day (baseline PI) joined by a gap to the
// setpoint steps under 3x the baseline gains (the command that regenerates them).
TEST(LeakEstimatorSlow, TruthPlantBalanceParamsAreTheFit) {
  auto sc = test_support::LoadShippedScenario("fault_free_24h.toml");
  sc.duration_s = 40000.0;
  const auto bump = test_support::LoadShippedScenario("setpoint_steps.toml");
  LeakEstimatorConfig cfg;  // the reduced model's defaults as the starting point
  std::vector<ResidualInput> data;
  auto record = [&](LeakEstimatorInput& in) {
    data.push_back({in.dt_s, in.x2_c, in.t_in_c, in.steam_flow_kg_s, in.u_applied_kg_s, in.valid});
  };
  {
    plant::TruthPlant tp;
    RunClosedLoop(sc, {.plant = &tp, .estimator = cfg, .estimator_hook = record});
  }
  data.push_back({1.0, 0.0, 0.0, 0.0, 0.0, false});  // a gap: the filters restart
  {
    const tuners::Gains b = tuners::BaselinePiGains();
    plant::TruthPlant tp;
    RunClosedLoop(bump, {.plant = &tp, .estimator = cfg, .estimator_hook = record, .fixed = tuners::Gains{3.0 * b.kp, 3.0 * b.ki, b.kff}});
  }
  const BalanceFit fit = FitBalanceParameters(data, cfg.residual);
  ASSERT_TRUE(fit.ok);
  ASSERT_TRUE(fit.fitted_dynamics);
  const plant::ReducedModelParams shipped = TruthPlantBalanceParams();
  EXPECT_NEAR(fit.model.theta_evap_c, shipped.theta_evap_c, 1e-3 * shipped.theta_evap_c);
  EXPECT_NEAR(fit.model.k3_per_kg, shipped.k3_per_kg, 1e-2 * shipped.k3_per_kg);
  EXPECT_NEAR(fit.model.inlet_rate_mass_kg, shipped.inlet_rate_mass_kg, 0.05 * shipped.inlet_rate_mass_kg + 1.0);
}

}  // namespace
}  // namespace hrsg::estimators
