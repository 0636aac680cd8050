// Tests of tuners/baseline_pi: the shipped SIMC constants are what the method
// gives on the current plant model, the FOPDT fit is good, SIMC's formulas are
// applied as documented, and the baseline is a fairly tuned, stable loop.
#include "tuners/baseline_pi.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "tuners/control_law.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"

namespace hrsg::tuners {
namespace {

const SimcResult& Simc() {
  static const SimcResult r = DeriveSimcBaseline();
  return r;
}

TEST(BaselinePi, ShippedGainsAreWhatSimcGivesOnTheCurrentModel) {
  const Gains shipped = BaselinePiGains();
  const Gains derived = Simc().gains;
  EXPECT_NEAR(shipped.kp / derived.kp, 1.0, 0.01) << "kp shipped " << shipped.kp << " derived " << derived.kp;
  EXPECT_NEAR(shipped.ki / derived.ki, 1.0, 0.01) << "ki shipped " << shipped.ki << " derived " << derived.ki;
  EXPECT_NEAR(shipped.kff / derived.kff, 1.0, 0.01) << "kff shipped " << shipped.kff << " derived " << derived.kff;
}

TEST(BaselinePi, FopdtFitIsGoodAndPhysical) {
  const FopdtFit& f = Simc().fit;
  EXPECT_LT(f.gain_c_per_kg_s, 0.0);  // spray cools
  const double step_response_c = std::abs(f.gain_c_per_kg_s) * 0.1;
  // rms residual under 2 % of the 0.1 kg/s step's steady response.
  EXPECT_LT(f.rms_error_c, 0.02 * step_response_c) << "rms " << f.rms_error_c << " of " << step_response_c;
  EXPECT_GE(f.tau_s, 60.0);  // dominant lag of order 100 s
  EXPECT_LE(f.tau_s, 200.0);
  EXPECT_GE(f.dead_time_s, 5.0);  // effective delay of some tens of seconds
  EXPECT_LE(f.dead_time_s, 90.0);
}

TEST(BaselinePi, FitGainMatchesTheModelsSteadyStateSensitivity) {
  // Static gain of y to spray at nominal, by the closed form (T_in unchanged).
  plant::ReducedPlant p;
  const double u0 = p.InitializeSteady(0.0, {530.0, 65.0, 0.0}, 515.0);
  const double t_in = p.Outputs().t_in_c;
  const auto y = [&](double s) { return p.model().SteadyState({s, 65.0, 530.0, t_in, 0.0}).x1_c; };
  const double k_model = (y(u0 + 0.1) - y(u0)) / 0.1;
  EXPECT_NEAR(Simc().fit.gain_c_per_kg_s / k_model, 1.0, 0.02);
}

TEST(BaselinePi, SimcFormulasAreAppliedAsDocumented) {
  const SimcResult& r = Simc();
  const double theta = r.fit.dead_time_s, tau = r.fit.tau_s, k = std::abs(r.fit.gain_c_per_kg_s);
  EXPECT_NEAR(r.tau_c_s, std::max(theta, 1.0), 1e-12);
  const double kp = tau / (k * (r.tau_c_s + theta));
  const double ti = std::min(tau, 4.0 * (r.tau_c_s + theta));
  EXPECT_NEAR(r.gains.kp, kp, 1e-12 * kp);
  EXPECT_NEAR(r.gains.ki, kp / ti, 1e-12 * kp / ti);
  // Feedforward: the static spray per exhaust degree between 530 and 560 C.
  plant::ReducedPlant p;
  const double s530 = p.InitializeSteady(0.0, {530.0, 65.0, 0.0}, 515.0);
  const double s560 = p.InitializeSteady(0.0, {560.0, 65.0, 0.0}, 515.0);
  EXPECT_NEAR(r.gains.kff, (s560 - s530) / 30.0, 1e-12);
}

TEST(BaselinePi, BaselineGainsLieInsideTheDefaultEnvelope) {
  EXPECT_TRUE(GainEnvelope{}.Contains(BaselinePiGains())) << GainEnvelope{}.Violation(BaselinePiGains());
  EXPECT_FALSE(GainEnvelope{}.Contains(PaperPiGains()));
  EXPECT_EQ(PaperPiGains(), (Gains{1.2, 105.0, 0.0}));
}

TEST(BaselinePi, PaperGainsReadAsPercentOfTheValveRangeAndAnIntegralTime) {
  // Kp = 1.2 % of the 2 kg/s valve range per degC; Ti = 105 s; no feedforward.
  const Gains g = PaperPiPercentGains();
  EXPECT_DOUBLE_EQ(g.kp, 0.024);
  EXPECT_DOUBLE_EQ(g.ki, 0.024 / 105.0);
  EXPECT_EQ(g.kff, 0.0);
  EXPECT_DOUBLE_EQ(g.kp / g.ki, 105.0);  // the integral time
  // Scales with the valve's range; the integral time does not.
  const Gains big = PaperPiPercentGains(4.0);
  EXPECT_DOUBLE_EQ(big.kp, 0.048);
  EXPECT_DOUBLE_EQ(big.kp / big.ki, 105.0);
  // The two readings of the paper's numbers differ by 50x in Kp and ~4.6e5x in Ki.
  EXPECT_NEAR(PaperPiGains().kp / g.kp, 50.0, 1e-12);
  EXPECT_NEAR(PaperPiGains().ki / g.ki, 105.0 * 105.0 / 0.024, 1e-6);
  // Below the default envelope's kp_min (0.05): a reference, not a candidate.
  EXPECT_FALSE(GainEnvelope{}.Contains(g));
}

/// Closed loop at nominal (test_support::RunClosedLoop): reduced plant,
/// noise-free thermocouple, the law with gains g; setpoint 515 -> 516 C at
/// the first step. Returns the true outlet after each step.
std::vector<double> SetpointStepResponse(const Gains& g, int steps) {
  scenarios::Scenario sc = test_support::SetpointStepScenario(steps, 515.0, 516.0);
  test_support::MakeNoiseFree(sc);
  std::vector<double> y;
  for (const auto& r : test_support::RunClosedLoop(sc, {.fixed = g})) y.push_back(r.y_next_c);
  return y;
}

TEST(BaselinePi, ClosedLoopSetpointStepSettlesWithoutSustainedOscillation) {
  const std::vector<double> y = SetpointStepResponse(BaselinePiGains(), 3000);
  int last_outside = -1;
  for (int k = 0; k < static_cast<int>(y.size()); ++k)
    if (std::abs(y[k] - 516.0) > 0.1) last_outside = k;
  EXPECT_LT(last_outside + 1, 1000) << "settles within +-0.1 C only at t = " << last_outside + 1 << " s";
  // No sustained oscillation: the last 1000 s are flat to a hundredth of the step.
  const auto [lo, hi] = std::minmax_element(y.end() - 1000, y.end());
  EXPECT_LT(*hi - *lo, 0.01);
  EXPECT_NEAR(y.back(), 516.0, 0.01);
  // It does respond (reaches 90 % of the step), and fairly: overshoot under 30 %.
  EXPECT_GT(*std::max_element(y.begin(), y.end()), 515.9);
  EXPECT_LT(*std::max_element(y.begin(), y.end()), 516.3);
}

TEST(BaselinePi, PaperGainsDriveTheValveLimitToLimit) {
  // docs: the paper's Kp = 1.2, Ki = 105 read in these units saturate the loop.
  plant::ReducedPlant p;
  const plant::ExogenousInputs in{530.0, 65.0, 0.0};
  double u = p.InitializeSteady(0.0, in, 515.0);
  ControlLaw law;
  law.Track(u, 0.0, 530.0, PaperPiGains());
  int at_limit = 0;
  for (int k = 0; k < 600; ++k) {
    u = law.Step(516.0 - p.Outputs().y_c, p.Outputs().t_gt_c, PaperPiGains(), 1.0).u_kg_s;
    ASSERT_TRUE(p.Advance(u, in, 1.0).ok());
    at_limit += (u == 0.0 || u == 2.0);
  }
  EXPECT_GT(at_limit, 300);
}

}  // namespace
}  // namespace hrsg::tuners
