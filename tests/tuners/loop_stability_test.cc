// The loop stability analysis (tuners/loop_stability.h): the sampled plant
// against a fine integration of the same linear system, the structure of the
// gain margin (an interval, scale-invariant), and the margin against a
// closed-loop simulation of the nonlinear reduced plant with its valve and
// thermocouple lags.

#include "tuners/loop_stability.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"

namespace hrsg::tuners {
namespace {

// The plant's steady point at steam flow ms, exhaust t_gt, outlet 515 degC.
struct Point {
  LoopOperatingPoint op;
  plant::ExogenousInputs in;
};
Point SteadyPoint(double ms_kg_s, double t_gt_c = 545.0) {
  plant::ReducedPlant p;
  Point pt;
  pt.in.t_gt_c = t_gt_c;
  pt.in.steam_flow_kg_s = ms_kg_s;
  p.InitializeSteady(0.0, pt.in, 515.0);
  const plant::PlantOutputs o = p.Outputs();
  pt.op = {o.y_c, o.x2_c, o.t_in_c, o.t_gt_c, o.steam_flow_kg_s, o.valve_flow_kg_s + o.leak_kg_s};
  return pt;
}

LoopAnalyzer At(const LoopOperatingPoint& op, double dt_s = 1.0) {
  LoopAnalyzer a(plant::ReducedModelParams{}, LoopLags{});
  EXPECT_TRUE(a.SetOperatingPoint(op, dt_s));
  return a;
}

TEST(LoopStabilityTest, SampledPlantMatchesFineIntegrationOfTheLinearisation) {
  // One control period of the open loop (x1, x2, v) from a deviation, with a
  // held command, against RK4 with 1000 substeps of the same Jacobian.
  const Point pt = SteadyPoint(40.0);
  LoopAnalyzer a = At(pt.op, 1.0);
  const plant::ReducedModel m(plant::ReducedModelParams{});
  plant::ReducedInputs in;
  in.spray_kg_s = pt.op.spray_kg_s;
  in.steam_flow_kg_s = pt.op.steam_flow_kg_s;
  in.t_gt_c = pt.op.t_gt_c;
  in.t_in_c = pt.op.t_in_c;
  const plant::ReducedJacobian j = m.Jacobian({pt.op.y_c, pt.op.x2_c}, in);
  const double tau_v = 3.0, du = 0.1;
  auto f = [&](const Eigen::Vector3d& x) {
    return Eigen::Vector3d(j.df1_dx1 * x(0) + j.df1_dx2 * x(1) + j.df1_ds * x(2),
                           j.df2_dx1 * x(0) + j.df2_dx2 * x(1) + j.df2_ds * x(2), (du - x(2)) / tau_v);
  };
  Eigen::Vector3d x(0.5, -1.0, 0.02);
  const Eigen::Vector3d x0 = x;
  const int n = 1000;
  const double h = 1.0 / n;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d k1 = f(x), k2 = f(x + 0.5 * h * k1), k3 = f(x + 0.5 * h * k2), k4 = f(x + h * k3);
    x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  // The closed-loop matrix with zero gains is the open loop with du = 0; the
  // command's column is read back from the gains' row: du = (kp + ki dt) dm.
  const Eigen::Matrix<double, 5, 5> open = a.ClosedLoopMatrix({0.0, 0.0, 0.0});
  Eigen::Matrix<double, 5, 1> z;
  z << x0(0), x0(1), x0(2), 0.0, 0.0;
  const Eigen::Matrix<double, 5, 5> with_u = a.ClosedLoopMatrix({1.0, 0.0, 0.0});  // du = 1 x dm
  Eigen::Matrix<double, 5, 1> zu = z;
  zu(3) = du;  // dm = du, so du_k = du
  const Eigen::Matrix<double, 5, 1> next = open * z + (with_u - open) * zu;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(next(i), x(i), 1e-9 * (1.0 + std::abs(x(i)))) << i;
  // The thermocouple: m_{k+1} = (1 - a) m_k + a x1_{k+1}, a = 1 - exp(-1/5).
  const double a_tc = 1.0 - std::exp(-1.0 / 5.0);
  EXPECT_NEAR(open(3, 3), 1.0 - a_tc, 1e-15);
  EXPECT_NEAR((open * z)(3), a_tc * (open * z)(0), 1e-12);
}

TEST(LoopStabilityTest, StableSetIsAnIntervalAndTheMarginScales) {
  const Gains simc = BaselinePiGains();
  const Gains hot{0.5, 3.0e-3, 0.0};  // the PINN's envelope corner
  for (double ms : {30.0, 45.0, 65.0})
    for (const Gains& g : {simc, hot}) {
      const LoopAnalyzer a = At(SteadyPoint(ms).op);
      const double gm = a.GainMargin(g, 1e-6);
      ASSERT_GT(gm, 1.0) << ms;
      // Scan k over (0, 2 GM]: stable exactly below GM.
      for (int i = 1; i <= 400; ++i) {
        const double k = 2.0 * gm * i / 400.0;
        if (std::abs(k - gm) < 1e-4 * gm) continue;
        EXPECT_EQ(a.StableAt(g, k), k < gm) << "ms " << ms << " k " << k << " gm " << gm;
      }
      // GM(c g) = GM(g) / c.
      const Gains half{0.5 * g.kp, 0.5 * g.ki, g.kff};
      EXPECT_NEAR(a.GainMargin(half, 1e-6), 2.0 * gm, 1e-4 * gm);
      // The feedforward does not enter the loop.
      const Gains ff{g.kp, g.ki, 0.05};
      EXPECT_EQ(a.SpectralRadius(ff), a.SpectralRadius(g));
      EXPECT_EQ(a.MeetsMargin(g, 0.99 * gm), true);
      EXPECT_EQ(a.MeetsMargin(g, 1.01 * gm), false);
    }
}

TEST(LoopStabilityTest, UnusableInputsAreNeverStable) {
  LoopAnalyzer a(plant::ReducedModelParams{}, LoopLags{});
  EXPECT_FALSE(a.StableAt(BaselinePiGains()));  // no operating point yet
  LoopOperatingPoint op = SteadyPoint(50.0).op;
  op.steam_flow_kg_s = std::nan("");
  EXPECT_FALSE(a.SetOperatingPoint(op, 1.0));
  EXPECT_FALSE(a.StableAt(BaselinePiGains()));
  EXPECT_FALSE(a.Assess(BaselinePiGains()).ok);
  ASSERT_TRUE(a.SetOperatingPoint(SteadyPoint(50.0).op, 1.0));
  EXPECT_FALSE(a.StableAt({std::nan(""), 1e-3, 0.0}));
  EXPECT_EQ(a.GainMargin({0.1, -1e-3, 0.0}), 0.0);
  EXPECT_FALSE(a.SetOperatingPoint(SteadyPoint(50.0).op, 0.0));
  EXPECT_THROW(LoopAnalyzer(plant::ReducedModelParams{}, LoopLags{0.0, 5.0}), std::invalid_argument);
}

TEST(LoopStabilityTest, LagsCostMargin) {
  // The valve and thermocouple lags add phase: without them (1 ms) the same
  // gains have a larger margin, with longer ones a smaller.
  const LoopOperatingPoint op = SteadyPoint(30.0).op;
  const Gains g{0.5, 3.0e-3, 0.0};
  auto gm = [&](double tv, double ttc) {
    LoopAnalyzer a(plant::ReducedModelParams{}, LoopLags{tv, ttc});
    a.SetOperatingPoint(op, 1.0);
    return a.GainMargin(g);
  };
  EXPECT_GT(gm(1e-3, 1e-3), gm(3.0, 5.0));
  EXPECT_GT(gm(3.0, 5.0), gm(6.0, 10.0));
}

// Closed loop of the nonlinear reduced plant (valve lag and stroke limit,
// CVODE) with a noise-free thermocouple, under the control law with the gains
// scaled by k, after a 0.5 degC setpoint step at steady state. Returns the
// error's peak-to-peak over the last 1000 s of 6000 s relative to the step:
// near 0 when the loop decays, of the order of the step or more (the valve's
// limits bound a growing oscillation) when it does not.
double GrowthRatio(double ms_kg_s, const Gains& g, double k) {
  const int n = 6000;
  scenarios::Scenario sc = test_support::SetpointStepScenario(n, 515.0, 515.5, 520.0, ms_kg_s);
  test_support::MakeNoiseFree(sc);
  double lo = 1e9, hi = -1e9;
  for (const auto& r : test_support::RunClosedLoop(sc, {.fixed = Gains{k * g.kp, k * g.ki, g.kff}}))
    if (r.k >= n - 1000) lo = std::min(lo, r.obs.e_c), hi = std::max(hi, r.obs.e_c);
  return (hi - lo) / 0.5;
}

TEST(LoopStabilityTest, MarginAgreesWithAClosedLoopSimulation) {
  // At 45 and 65 kg/s (exhaust 520 degC, where this plant's steady spray is
  // 1.5 and 0.66 kg/s, off the valve's limits): the nonlinear loop (CVODE,
  // valve stroke limit, the thermocouple as sensors.h discretises it) decays
  // at 0.85 GM and grows at 1.15 GM. The setpoint step is small (0.5 degC),
  // so the valve stays off its limits while the oscillation is small: the
  // comparison is of the linear margins.
  const Gains hot{0.5, 3.0e-3, 0.0};
  for (double ms : {45.0, 65.0}) {
    const double gm = At(SteadyPoint(ms, 520.0).op).GainMargin(hot, 1e-4);
    EXPECT_LT(GrowthRatio(ms, hot, 0.85 * gm), 0.5) << ms << " kg/s, GM " << gm;
    EXPECT_GT(GrowthRatio(ms, hot, 1.15 * gm), 1.0) << ms << " kg/s, GM " << gm;
  }
}

TEST(LoopStabilityTest, SimcMeetsTheMarginAcrossTheEnvelope) {
  // On the paper's two-state model (no transport lags; the uncalibrated
  // nominal parameters) the SIMC baseline has a gain margin above 4 at every
  // operating point from 30 to 70 kg/s and exhaust 520-560 degC. The
  // supervisor's shipped check (calibrated model, transport lags) gives it
  // 1.43-1.56 at 30 kg/s: tests/supervisor/supervisor_stability_test.cc.
  for (double ms = 30.0; ms <= 70.0; ms += 5.0)
    for (double tgt : {520.0, 545.0, 560.0}) {
      const LoopAnalyzer a = At(SteadyPoint(ms, tgt).op);
      EXPECT_GT(a.GainMargin(BaselinePiGains()), 4.0) << ms << " kg/s, " << tgt << " degC";
    }
}

// The probe responses against the matrix the stability test uses: a
// constant spray offset d enters z_{k+1} = Phi z_k + w with w the offset's
// new sample propagated down the cascade, and r enters through the law.
TEST(LoopStabilityTest, StepResponsesAgreeWithTheClosedLoopMatrix) {
  LoopAnalyzer a(plant::ReducedModelParams{}, LoopLags{3.0, 5.0, 2, 5.6, 65.0});
  ASSERT_TRUE(a.SetOperatingPoint(SteadyPoint(40.0).op, 1.0));
  const Gains g{0.15, 1.0e-3, 0.02};
  const int steps = 600;
  const double d = 0.1;
  const LoopAnalyzer::LoopMatrix phi = a.ClosedLoopMatrix(g);
  const int n = a.states();
  // w: the offset's effect in one sample. At (x1, x2, v) it is Bd d, and
  // Bd is Phi's column on dm divided by (Kp + Ki dt); each filter of the
  // cascade then takes its gain (b per transport lag at the total flow, a
  // for the thermocouple) times the new sample of the state before it.
  const LoopOperatingPoint op = SteadyPoint(40.0).op;
  const int im = n - 2;
  const double cm = g.kp + g.ki * 1.0;
  const double b = 1.0 - std::exp(-1.0 / (5.6 * 65.0 / (op.steam_flow_kg_s + op.spray_kg_s)));
  const double a_tc = 1.0 - std::exp(-1.0 / 5.0);
  Eigen::VectorXd bd = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < 3; ++i) bd(i) = phi(i, im) / cm * d;
  bd(3) = b * bd(0);
  bd(4) = b * bd(3);
  bd(im) = a_tc * bd(4);
  ASSERT_EQ(im, 5);
  double iae_d = 0.0;
  Eigen::VectorXd z = Eigen::VectorXd::Zero(n);
  for (int k = 0; k < steps; ++k) {
    z = phi * z + bd;
    iae_d += std::abs(z(0));
  }
  const LoopResponses r = a.StepResponses(g, steps, d, 1.0);
  ASSERT_TRUE(r.finite());
  EXPECT_NEAR(r.iae_disturbance_c_s, iae_d, 1e-9 * iae_d);
  // Linear: twice the probe, twice the IAE and travel; the integral removes
  // the offset (the last 100 samples add < 0.1 % to the IAE).
  const LoopResponses r2 = a.StepResponses(g, steps, 2.0 * d, 2.0);
  EXPECT_NEAR(r2.iae_disturbance_c_s, 2.0 * r.iae_disturbance_c_s, 1e-9 * r.iae_disturbance_c_s);
  EXPECT_NEAR(r2.iae_setpoint_c_s, 2.0 * r.iae_setpoint_c_s, 1e-9 * r.iae_setpoint_c_s);
  EXPECT_NEAR(r2.travel_setpoint_kg_s, 2.0 * r.travel_setpoint_kg_s, 1e-9 * r.travel_setpoint_kg_s);
  const LoopResponses settled = a.StepResponses(g, 2000, d, 1.0);
  const LoopResponses shorter = a.StepResponses(g, 1900, d, 1.0);
  EXPECT_LT(settled.iae_disturbance_c_s - shorter.iae_disturbance_c_s, 1e-3 * settled.iae_disturbance_c_s);
  EXPECT_LT(settled.iae_setpoint_c_s - shorter.iae_setpoint_c_s, 1e-3 * settled.iae_setpoint_c_s);
  // The spray step's command ends at -d (the law cancels the offset): its
  // travel is at least d.
  EXPECT_GE(settled.travel_disturbance_kg_s, d * (1.0 - 1e-3));
  // Beyond the margin the loop diverges: the IAE over 2N is far more than twice that over N.
  const double gm = a.GainMargin(g, 1e-6);
  const Gains hot{g.kp * gm * 2.0, g.ki * gm * 2.0, g.kff};
  const double iae_n = a.StepResponses(hot, 600, d, 1.0).iae_disturbance_c_s;
  const double iae_2n = a.StepResponses(hot, 1200, d, 1.0).iae_disturbance_c_s;
  EXPECT_GT(iae_2n, 4.0 * iae_n);
  // Not ready or non-finite gains: non-finite responses.
  EXPECT_FALSE(a.StepResponses({NAN, 1e-3, 0.0}, 10, d, 1.0).finite());
  LoopAnalyzer idle(plant::ReducedModelParams{}, LoopLags{});
  EXPECT_FALSE(idle.StepResponses(g, 10, d, 1.0).finite());
}

}  // namespace
}  // namespace hrsg::tuners
