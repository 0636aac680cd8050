// Tests of plant/reduced_plant, plant/valve and plant/sensors: CVODE against a
// fine fixed-step RK4 reference on the same right-hand side, steady states
// that stay put, the leak adding exactly f to the spray, the spray-step
// dynamics the calibration promises, the valve's bounds, lag and rate limit,
// the last line of defence against a non-finite command, and the sensors.
#include "plant/reduced_plant.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "plant/erk_integrator.h"
#include "plant/sensors.h"
#include "plant/valve.h"

namespace hrsg::plant {
namespace {

using State = std::array<double, ReducedPlant::kStates>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
const ExogenousInputs kNominal{530.0, 65.0, 0.0};

/// Classical RK4 with step h on the plant's own right-hand side, with the
/// inputs `in` and the command `u_cmd` held (set through SetState).
State Rk4Reference(const State& x0, const ExogenousInputs& in, double u_cmd, double t_end, double h) {
  ReducedPlant rhs_owner;
  rhs_owner.SetState(0.0, x0, in, u_cmd);
  State x = x0, k1{}, k2{}, k3{}, k4{}, tmp{};
  const long n = std::lround(t_end / h);
  for (long i = 0; i < n; ++i) {
    rhs_owner.Rhs(x.data(), k1.data());
    for (int j = 0; j < ReducedPlant::kStates; ++j) tmp[j] = x[j] + 0.5 * h * k1[j];
    rhs_owner.Rhs(tmp.data(), k2.data());
    for (int j = 0; j < ReducedPlant::kStates; ++j) tmp[j] = x[j] + 0.5 * h * k2[j];
    rhs_owner.Rhs(tmp.data(), k3.data());
    for (int j = 0; j < ReducedPlant::kStates; ++j) tmp[j] = x[j] + h * k3[j];
    rhs_owner.Rhs(tmp.data(), k4.data());
    for (int j = 0; j < ReducedPlant::kStates; ++j) x[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }
  return x;
}

/// Runs the CVODE plant from steady state at kNominal under a held command
/// and inputs for t_end seconds in 1 s control steps.
State CvodeRun(const ExogenousInputs& in, double u_cmd, double t_end, State* x0_out) {
  ReducedPlant p;
  p.InitializeSteady(0.0, kNominal, 515.0);
  *x0_out = p.state();
  for (int k = 0; k < static_cast<int>(t_end); ++k) {
    const IntegratorStatus s = p.Advance(u_cmd, in, 1.0);
    EXPECT_TRUE(s.ok()) << s.message;
  }
  return p.state();
}

// Tolerance: the plant's integrator (ERK rel_tol 1e-9, or BDF rel_tol 1e-10)
// has a local error weight of ~5e-7 degC per internal step on states of ~500
// degC; on these strongly damped dynamics the global error stays of that order. RK4 at h = 1e-3 s on time
// constants >= 3 s has a truncation error of ~(h/3)^4 ~ 1e-14 relative, and
// the valve's rate-limit kink costs O(h^2) once: the reference is exact to
// far below 1e-6 degC. 1e-4 degC, the bound of the first release (CVODE at
// a looser tolerance), is now ~200x the error weight: these two tests guard
// against gross errors (a wrong right-hand side, a lost input); the
// integrators' accuracy is pinned by the ERK-against-BDF tests below (3e-7).
constexpr double kTempTol_c = 1e-4;
constexpr double kValveTol_kg_s = 1e-6;  // abs_tol 1e-6 on the valve state

TEST(ReducedPlant, IntegratorMatchesRk4ReferenceAfterValveStep) {
  State x0{};
  ReducedPlant probe;
  const double u0 = probe.InitializeSteady(0.0, kNominal, 515.0);
  const double u_cmd = u0 + 0.5;  // a rate-limited stroke: 0.5 / 3 s > 0.2 kg/s/s at first
  const State cv = CvodeRun(kNominal, u_cmd, 200.0, &x0);
  const State ref = Rk4Reference(x0, kNominal, u_cmd, 200.0, 1e-3);
  EXPECT_NEAR(cv[ReducedPlant::kX1], ref[ReducedPlant::kX1], kTempTol_c);
  EXPECT_NEAR(cv[ReducedPlant::kX2], ref[ReducedPlant::kX2], kTempTol_c);
  EXPECT_NEAR(cv[ReducedPlant::kTin], ref[ReducedPlant::kTin], kTempTol_c);
  EXPECT_NEAR(cv[ReducedPlant::kValve], ref[ReducedPlant::kValve], kValveTol_kg_s);
  // The step did move the plant well beyond the tolerance (the test can fail).
  EXPECT_GT(std::abs(ref[ReducedPlant::kX1] - x0[ReducedPlant::kX1]), 1.0);
}

TEST(ReducedPlant, IntegratorMatchesRk4ReferenceAfterExhaustStepWithLeakAndFlowChange) {
  State x0{};
  ReducedPlant probe;
  const double u0 = probe.InitializeSteady(0.0, kNominal, 515.0);
  const ExogenousInputs in{560.0, 60.0, 0.25};
  const State cv = CvodeRun(in, u0, 200.0, &x0);
  const State ref = Rk4Reference(x0, in, u0, 200.0, 1e-3);
  EXPECT_NEAR(cv[ReducedPlant::kX1], ref[ReducedPlant::kX1], kTempTol_c);
  EXPECT_NEAR(cv[ReducedPlant::kX2], ref[ReducedPlant::kX2], kTempTol_c);
  EXPECT_NEAR(cv[ReducedPlant::kTin], ref[ReducedPlant::kTin], kTempTol_c);
  EXPECT_NEAR(cv[ReducedPlant::kValve], ref[ReducedPlant::kValve], kValveTol_kg_s);
  EXPECT_GT(std::abs(ref[ReducedPlant::kX1] - x0[ReducedPlant::kX1]), 1.0);
  EXPECT_GT(std::abs(ref[ReducedPlant::kTin] - x0[ReducedPlant::kTin]), 1.0);
}

// The integrator of the shipped plant (ERK, DP5) against BDF at rel_tol
// 1e-13 / abs_tol 1e-12 (a reference ~1e-10 degC exact), over 4000 control
// steps of a closed-loop-like command: a 0.05 kg/s square wave of period 20 s
// on a slow sine, an exhaust ramp of 30 degC from 1000 s, a 0.25 kg/s leak
// from 2000 s and a 0.8 kg/s command step at 3000 s (the valve's rate limit
// engages). Measured (2026-12-21): ERK max 9.4e-8 degC / 5.7e-8 kg/s at 21.2
// right-hand sides a step, BDF at its shipped rel_tol 1e-10 max 1.4e-6 degC /
// 1.4e-7 kg/s at 36.1. The bounds: ERK within 3e-7 degC and 2e-7 kg/s (3x
// the measured error, ~1/500 of the 1e-4 degC the RK4 tests allow), no less
// accurate in temperature than BDF, and at most 25 right-hand sides a step,
// fewer than BDF's.
struct SequenceResult {
  double max_temp_err_c{0.0};
  double max_valve_err_kg_s{0.0};
  double rhs_per_step{0.0};
};

SequenceResult RunSequenceAgainstReference(ReducedPlantParams params, double flow0_kg_s = kNominal.steam_flow_kg_s,
                                           double flow_ramp_kg_s_per_s = 0.0) {
  ReducedPlantParams ref_params;
  ref_params.integrator = ReducedIntegrator::kBdf;
  ref_params.cvode.rel_tol = 1e-13;
  ref_params.cvode.abs_tol = 1e-12;
  ReducedPlant p(params), ref(ref_params);
  ExogenousInputs in = kNominal;
  in.steam_flow_kg_s = flow0_kg_s;
  const double u0 = p.InitializeSteady(0.0, in, 515.0);
  ref.InitializeSteady(0.0, in, 515.0);
  SequenceResult r;
  constexpr int kSteps = 4000;
  for (int k = 0; k < kSteps; ++k) {
    in.t_gt_c = 530.0 + (k > 1000 ? std::min(30.0, (k - 1000) * 0.05) : 0.0);
    in.leak_kg_s = k > 2000 ? 0.25 : 0.0;
    in.steam_flow_kg_s = flow0_kg_s + flow_ramp_kg_s_per_s * std::clamp(k - 1500, 0, 1000);
    const double u = u0 + 0.05 * ((k % 20) < 10 ? 1.0 : -1.0) + 0.3 * std::sin(k * 0.01) + (k > 3000 ? 0.8 : 0.0);
    const IntegratorStatus s = p.Advance(u, in, 1.0);
    EXPECT_TRUE(s.ok()) << s.message;
    EXPECT_TRUE(ref.Advance(u, in, 1.0).ok());
    for (int j : {ReducedPlant::kX1, ReducedPlant::kX2, ReducedPlant::kTin})
      r.max_temp_err_c = std::max(r.max_temp_err_c, std::abs(p.state()[j] - ref.state()[j]));
    r.max_valve_err_kg_s =
        std::max(r.max_valve_err_kg_s, std::abs(p.state()[ReducedPlant::kValve] - ref.state()[ReducedPlant::kValve]));
  }
  r.rhs_per_step = static_cast<double>(p.rhs_evaluations()) / kSteps;
  return r;
}

TEST(ReducedPlantIntegration, ErkIsAsAccurateAsBdfWithFewerRightHandSides) {
  const ReducedPlantParams erk_params;  // the shipped default
  ASSERT_EQ(erk_params.integrator, ReducedIntegrator::kErk);
  ReducedPlantParams bdf_params;
  bdf_params.integrator = ReducedIntegrator::kBdf;
  const SequenceResult erk = RunSequenceAgainstReference(erk_params);
  const SequenceResult bdf = RunSequenceAgainstReference(bdf_params);
  EXPECT_LT(erk.max_temp_err_c, 3e-7);
  EXPECT_LT(erk.max_valve_err_kg_s, 2e-7);
  EXPECT_LE(erk.max_temp_err_c, bdf.max_temp_err_c);
  EXPECT_LE(erk.rhs_per_step, 25.0);
  EXPECT_LT(erk.rhs_per_step, bdf.rhs_per_step);
  // The sequence does exercise the integrators (the test can fail): BDF's
  // error is well above ERK's bound, and BDF restarts cost it > 30 RHS a step.
  EXPECT_GT(bdf.max_temp_err_c, 3e-7);
  EXPECT_GT(bdf.rhs_per_step, 30.0);
}

// The same at part load, where the loop is slowest and the delay longest: 30
// kg/s (the envelope's lower end), ramping to 50 kg/s between 1500 and 2500
// s, with the same command, exhaust ramp, leak and valve step. Measured
// (2026-12-21): ERK max 2.8e-8 degC / 4.4e-9 kg/s at 13.8 right-hand sides
// a step; BDF at its shipped rel_tol 1e-10: 2.1e-5 degC at 23.1. Same bounds
// as at 65 kg/s.
TEST(ReducedPlantIntegration, ErkIsAsAccurateAsBdfAtPartLoadAndThroughAFlowRamp) {
  const ReducedPlantParams erk_params;
  ReducedPlantParams bdf_params;
  bdf_params.integrator = ReducedIntegrator::kBdf;
  const SequenceResult erk = RunSequenceAgainstReference(erk_params, 30.0, 0.02);
  const SequenceResult bdf = RunSequenceAgainstReference(bdf_params, 30.0, 0.02);
  std::printf("FIGURE part load: ERK %.3g degC %.3g kg/s %.1f RHS, BDF %.3g degC %.1f RHS\n", erk.max_temp_err_c,
              erk.max_valve_err_kg_s, erk.rhs_per_step, bdf.max_temp_err_c, bdf.rhs_per_step);
  EXPECT_LT(erk.max_temp_err_c, 3e-7);
  EXPECT_LT(erk.max_valve_err_kg_s, 2e-7);
  EXPECT_LE(erk.max_temp_err_c, bdf.max_temp_err_c);
  EXPECT_LE(erk.rhs_per_step, 25.0);
  EXPECT_LT(erk.rhs_per_step, bdf.rhs_per_step);
}

// The counter adds up across the Reset of every control step: it grows at
// every Advance and by at least one DP5 step (6 new stages) each time.
TEST(ReducedPlantIntegration, RhsCounterAccumulatesAcrossControlSteps) {
  ReducedPlant p;
  p.InitializeSteady(0.0, kNominal, 515.0);
  long before = p.rhs_evaluations();
  EXPECT_EQ(before, 0);
  for (int k = 0; k < 50; ++k) {
    ASSERT_TRUE(p.Advance(0.9 + 0.1 * (k % 2), kNominal, 1.0).ok());
    const long now = p.rhs_evaluations();
    EXPECT_GE(now - before, 6) << "step " << k;
    before = now;
  }
}

// A state set from outside (SetState, InitializeSteady) starts afresh: the
// next steps are those of a fresh plant from that state, bit for bit,
// whatever the plant integrated before (the step the ERK integrator carries
// from one control step to the next is forgotten).
TEST(ReducedPlantIntegration, SetStateForgetsWhatThePlantIntegratedBefore) {
  ReducedPlant fresh, used;
  const ExogenousInputs part_load{545.0, 30.0, 0.1};
  used.InitializeSteady(0.0, part_load, 515.0);
  for (int k = 0; k < 37; ++k) ASSERT_TRUE(used.Advance(k % 3 ? 1.4 : 0.2, part_load, 1.0).ok());
  fresh.InitializeSteady(100.0, kNominal, 515.0);
  used.InitializeSteady(100.0, kNominal, 515.0);
  ASSERT_EQ(used.state(), fresh.state());
  for (int k = 0; k < 20; ++k) {
    const double u = 0.9 + 0.2 * (k % 2);
    ASSERT_TRUE(fresh.Advance(u, kNominal, 1.0).ok());
    ASSERT_TRUE(used.Advance(u, kNominal, 1.0).ok());
    ASSERT_EQ(used.state(), fresh.state()) << "step " << k;
  }
}

// The integrator's counter is the number of right-hand-side calls, summed
// over the re-initialisations (ARKStepReInit zeroes ARKODE's own counters).
TEST(ReducedPlantIntegration, ErkCounterEqualsTheRightHandSideCalls) {
  long calls = 0;
  double u = 1.0;
  ErkIntegrator integrator(2, [&](double, const double* x, double* xdot) {
    ++calls;
    xdot[0] = -x[0] / 3.0 + u;           // the valve's 3 s lag
    xdot[1] = (x[0] - x[1]) / 25.0;      // the desuperheater's 25 s
    return 0;
  });
  std::array<double, 2> x{0.0, 0.0};
  for (int k = 0; k < 100; ++k) {
    u = (k % 2) ? 1.0 : 0.5;  // an input jump at every step
    ASSERT_TRUE(integrator.Reset(k, x).ok());
    ASSERT_TRUE(integrator.StepTo(k + 1.0, x).ok());
  }
  EXPECT_EQ(integrator.rhs_evaluations(), calls);
  EXPECT_GT(calls, 100 * 6);  // at least one DP5 step (6 new stages) per interval
  EXPECT_GE(integrator.internal_steps(), 100);
}

TEST(ReducedPlant, SteadyStateStaysPutOver2000s) {
  for (const ExogenousInputs& in : {kNominal, ExogenousInputs{560.0, 70.0, 0.25}}) {
    ReducedPlant p;
    const double u = p.InitializeSteady(0.0, in, 515.0);
    const State x0 = p.state();
    EXPECT_NEAR(x0[ReducedPlant::kX1], 515.0, 1e-9);
    for (int k = 0; k < 2000; ++k) ASSERT_TRUE(p.Advance(u, in, 1.0).ok());
    for (int j = 0; j < ReducedPlant::kStates; ++j) EXPECT_NEAR(p.state()[j], x0[j], 1e-6) << "state " << j;
    EXPECT_NEAR(p.Outputs().t_s, 2000.0, 1e-9);
  }
}

TEST(ReducedPlant, InitializeSteadyReturnsTheValveFlowNetOfTheLeak) {
  ReducedPlant a, b;
  const double u_no_leak = a.InitializeSteady(0.0, kNominal, 515.0);
  const double u_leak = b.InitializeSteady(0.0, {530.0, 65.0, 0.25}, 515.0);
  EXPECT_NEAR(u_no_leak - u_leak, 0.25, 1e-12);
  EXPECT_NEAR(b.Outputs().spray_kg_s, a.Outputs().spray_kg_s, 1e-12);
  // A leak larger than the steady spray: the valve is clamped shut.
  ReducedPlant c;
  EXPECT_EQ(c.InitializeSteady(0.0, {530.0, 65.0, 1.5}, 515.0), 0.0);
}

TEST(ReducedPlant, LeakAddsExactlyFToTheSprayAtEveryValvePosition) {
  for (double u_cmd : {0.0, 0.3, 1.0, 2.0}) {
    for (double f : {0.0, 0.05, 0.25, 0.7}) {
      ReducedPlant p;
      p.InitializeSteady(0.0, kNominal, 515.0);
      ReducedPlant ref;
      ref.InitializeSteady(0.0, kNominal, 515.0);
      for (int k = 0; k < 30; ++k) {
        ASSERT_TRUE(p.Advance(u_cmd, {530.0, 65.0, f}, 1.0).ok());
        ASSERT_TRUE(ref.Advance(u_cmd, kNominal, 1.0).ok());
        const PlantOutputs o = p.Outputs();
        EXPECT_EQ(o.leak_kg_s, f);
        EXPECT_EQ(o.spray_kg_s, o.valve_flow_kg_s + f) << "u " << u_cmd << " f " << f << " k " << k;
        // The valve's own flow does not see the leak (its ODE is decoupled;
        // only CVODE's shared step selection differs).
        EXPECT_NEAR(o.valve_flow_kg_s, ref.Outputs().valve_flow_kg_s, kValveTol_kg_s);
      }
    }
  }
}

TEST(ReducedPlant, LeakFlowsWithTheValveShut) {
  ReducedPlant p;
  p.SetState(0.0, {515.0, 480.0, 495.0, 0.0}, kNominal, 0.0);
  for (int k = 0; k < 50; ++k) {
    ASSERT_TRUE(p.Advance(0.0, {530.0, 65.0, 0.3}, 1.0).ok());
    EXPECT_EQ(p.Outputs().valve_flow_kg_s, 0.0);  // shut means shut: du/dt = 0 exactly
    EXPECT_EQ(p.Outputs().spray_kg_s, 0.3);
  }
}

TEST(ReducedPlant, TheModelSeesOnlyTheSumOfValveFlowAndLeak) {
  // Valve shut with leak f, versus valve open at f with no leak: same spray,
  // same temperatures.
  const double f = 0.4;
  const State x0{515.0, 485.0, 495.0, 0.0};
  ReducedPlant shut_leaking, open_tight;
  shut_leaking.SetState(0.0, x0, kNominal, 0.0);
  State x0_open = x0;
  x0_open[ReducedPlant::kValve] = f;
  open_tight.SetState(0.0, x0_open, kNominal, f);
  for (int k = 0; k < 300; ++k) {
    ASSERT_TRUE(shut_leaking.Advance(0.0, {530.0, 65.0, f}, 1.0).ok());
    ASSERT_TRUE(open_tight.Advance(f, kNominal, 1.0).ok());
  }
  EXPECT_EQ(shut_leaking.Outputs().spray_kg_s, open_tight.Outputs().spray_kg_s);
  EXPECT_NEAR(shut_leaking.Outputs().y_c, open_tight.Outputs().y_c, kTempTol_c);
  EXPECT_NEAR(shut_leaking.Outputs().x2_c, open_tight.Outputs().x2_c, kTempTol_c);
  EXPECT_GT(std::abs(shut_leaking.Outputs().y_c - 515.0), 1.0);  // the leak did cool
}

TEST(ReducedPlant, NegativeOrNonFiniteLeakIsTreatedAsNone) {
  ReducedPlant p;
  p.InitializeSteady(0.0, kNominal, 515.0);
  ASSERT_TRUE(p.Advance(0.5, {530.0, 65.0, -0.3}, 1.0).ok());
  EXPECT_EQ(p.Outputs().leak_kg_s, 0.0);
  ASSERT_TRUE(p.Advance(0.5, {530.0, 65.0, kNaN}, 1.0).ok());
  EXPECT_EQ(p.Outputs().leak_kg_s, 0.0);
  EXPECT_TRUE(std::isfinite(p.Outputs().y_c));
}

TEST(ReducedPlant, SprayStepHasDominantTimeConstantOfOrder100sAndDelayOfTensOfSeconds) {
  ReducedPlant p;
  const double u0 = p.InitializeSteady(0.0, kNominal, 515.0);
  const double y0 = p.Outputs().y_c;
  const double du = 0.1;
  // Final value from the closed form: T_in is unchanged by the spray.
  const ReducedInputs after{u0 + du, 65.0, 530.0, p.Outputs().t_in_c, 0.0};
  const double dy_final = p.model().SteadyState(after).x1_c - y0;
  ASSERT_LT(dy_final, -0.5);  // spray cools
  std::vector<double> dy{0.0};
  for (int k = 1; k <= 1500; ++k) {
    ASSERT_TRUE(p.Advance(u0 + du, kNominal, 1.0).ok());
    dy.push_back((p.Outputs().y_c - y0) / dy_final);  // normalised response 0 -> 1
  }
  EXPECT_NEAR(dy.back(), 1.0, 1e-3);
  auto first_crossing = [&](double level) {
    for (size_t k = 0; k < dy.size(); ++k)
      if (dy[k] >= level) return static_cast<double>(k);
    return std::numeric_limits<double>::infinity();
  };
  const double t63 = first_crossing(0.632);
  EXPECT_GE(t63, 60.0);
  EXPECT_LE(t63, 200.0);
  // Effective delay (tangent construction): where the steepest tangent of the
  // normalised response crosses zero.
  size_t k_max = 1;
  for (size_t k = 1; k + 1 < dy.size(); ++k)
    if (dy[k + 1] - dy[k - 1] > dy[k_max + 1] - dy[k_max - 1]) k_max = k;
  const double slope = (dy[k_max + 1] - dy[k_max - 1]) / 2.0;
  const double delay = static_cast<double>(k_max) - dy[k_max] / slope;
  EXPECT_GE(delay, 10.0);
  EXPECT_LE(delay, 90.0);
  EXPECT_LT(delay, t63);
}

// ------------------------------------------------------------------- valve

TEST(Valve, ClampValveCommandBoundsAndFallback) {
  const ValveParams v;
  EXPECT_EQ(ClampValveCommand(v, 1.3, 0.5), 1.3);
  EXPECT_EQ(ClampValveCommand(v, -0.1, 0.5), 0.0);
  EXPECT_EQ(ClampValveCommand(v, 7.0, 0.5), 2.0);
  EXPECT_EQ(ClampValveCommand(v, kNaN, 0.5), 0.5);
  EXPECT_EQ(ClampValveCommand(v, kInf, 0.5), 0.5);
  EXPECT_EQ(ClampValveCommand(v, -kInf, 1.5), 1.5);
  EXPECT_EQ(ClampValveCommand(v, kNaN, 9.0), 2.0);   // the fallback is clamped too
  EXPECT_EQ(ClampValveCommand(v, kNaN, kNaN), 0.0);  // nothing good: shut
}

TEST(Valve, RateIsFirstOrderLagInsideTheRateLimit) {
  const ValveParams v;
  EXPECT_DOUBLE_EQ(ValveRate(v, 1.0, 1.3), 0.3 / 3.0);
  EXPECT_DOUBLE_EQ(ValveRate(v, 1.0, 0.7), -0.3 / 3.0);
  EXPECT_DOUBLE_EQ(ValveRate(v, 0.0, 2.0), 0.2);
  EXPECT_DOUBLE_EQ(ValveRate(v, 2.0, 0.0), -0.2);
  EXPECT_DOUBLE_EQ(ValveRateDerivative(v, 1.0, 1.3), -1.0 / 3.0);
  EXPECT_EQ(ValveRateDerivative(v, 0.0, 2.0), 0.0);
}

TEST(Valve, ValidateNamesTheField) {
  ValveParams v;
  EXPECT_EQ(v.Validate(), "");
  v.u_max_kg_s = -1.0;
  EXPECT_EQ(v.Validate().rfind("u_max_kg_s", 0), 0u);
  v = {};
  v.tau_s = 0.0;
  EXPECT_EQ(v.Validate().rfind("tau_s", 0), 0u);
  v = {};
  v.rate_limit_kg_s2 = kNaN;
  EXPECT_EQ(v.Validate().rfind("rate_limit_kg_s2", 0), 0u);
  v = {};
  v.u_min_kg_s = -0.5;
  EXPECT_EQ(v.Validate().rfind("u_min_kg_s", 0), 0u);
  ReducedPlantParams pp;
  pp.valve.tau_s = -1.0;
  EXPECT_THROW(ReducedPlant{pp}, std::invalid_argument);
}

TEST(ReducedPlant, ValveRespectsBounds) {
  ReducedPlant p;
  p.InitializeSteady(0.0, kNominal, 515.0);
  for (int k = 0; k < 80; ++k) {
    ASSERT_TRUE(p.Advance(5.0, kNominal, 1.0).ok());
    EXPECT_LE(p.Outputs().valve_flow_kg_s, 2.0 + kValveTol_kg_s);
  }
  EXPECT_NEAR(p.Outputs().valve_flow_kg_s, 2.0, kValveTol_kg_s);
  EXPECT_LE(p.Outputs().valve_flow_kg_s, 2.0 + kValveTol_kg_s);
  for (int k = 0; k < 60; ++k) {
    ASSERT_TRUE(p.Advance(-3.0, kNominal, 1.0).ok());
    EXPECT_GE(p.Outputs().valve_flow_kg_s, -kValveTol_kg_s);
  }
  EXPECT_NEAR(p.Outputs().valve_flow_kg_s, 0.0, kValveTol_kg_s);
}

TEST(ReducedPlant, ValveFullStrokeIsRateLimited) {
  // 0 -> 2 kg/s: (2 - u)/3 > 0.2 until u = 1.4, so the valve moves at exactly
  // 0.2 kg/s/s for the first 7 s; then the lag: u = 2 - 0.6 exp(-(t - 7)/3).
  ReducedPlant p;
  p.SetState(0.0, {515.0, 485.0, 495.0, 0.0}, kNominal, 0.0);
  for (int k = 1; k <= 20; ++k) {
    ASSERT_TRUE(p.Advance(2.0, kNominal, 1.0).ok());
    const double t = k;
    const double expected = t <= 7.0 ? 0.2 * t : 2.0 - 0.6 * std::exp(-(t - 7.0) / 3.0);
    EXPECT_NEAR(p.Outputs().valve_flow_kg_s, expected, 1e-5) << "t " << t;
  }
}

TEST(ReducedPlant, ValveSmallStepIsFirstOrderLag) {
  ReducedPlant p;
  p.SetState(0.0, {515.0, 485.0, 495.0, 0.8}, kNominal, 0.8);
  for (int k = 1; k <= 15; ++k) {
    ASSERT_TRUE(p.Advance(0.9, kNominal, 1.0).ok());
    EXPECT_NEAR(p.Outputs().valve_flow_kg_s, 0.8 + 0.1 * (1.0 - std::exp(-k / 3.0)), 1e-6) << "t " << k;
  }
}

TEST(ReducedPlant, NonFiniteCommandIsHeldAndNeverReachesTheOde) {
  ReducedPlant held, explicit_cmd;
  held.InitializeSteady(0.0, kNominal, 515.0);
  explicit_cmd.InitializeSteady(0.0, kNominal, 515.0);
  ASSERT_TRUE(held.Advance(1.2, kNominal, 1.0).ok());
  ASSERT_TRUE(explicit_cmd.Advance(1.2, kNominal, 1.0).ok());
  for (double bad : {kNaN, kInf, -kInf, kNaN, kNaN}) {
    const IntegratorStatus s = held.Advance(bad, kNominal, 1.0);
    ASSERT_TRUE(s.ok()) << s.message;
    ASSERT_TRUE(explicit_cmd.Advance(1.2, kNominal, 1.0).ok());
    for (int j = 0; j < ReducedPlant::kStates; ++j) {
      ASSERT_TRUE(std::isfinite(held.state()[j]));
      EXPECT_EQ(held.state()[j], explicit_cmd.state()[j]) << "state " << j;
    }
  }
  // Right after initialisation the held command is the steady one.
  ReducedPlant fresh;
  fresh.InitializeSteady(0.0, kNominal, 515.0);
  const State x0 = fresh.state();
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(fresh.Advance(kNaN, kNominal, 1.0).ok());
  EXPECT_NEAR(fresh.Outputs().y_c, x0[ReducedPlant::kX1], 1e-6);
}

TEST(ReducedPlant, BadTimeStepIsAStatusNotAThrow) {
  ReducedPlant p;
  p.InitializeSteady(0.0, kNominal, 515.0);
  const State x0 = p.state();
  for (double dt : {0.0, -1.0, kNaN, kInf}) {
    const IntegratorStatus s = p.Advance(0.5, kNominal, dt);
    EXPECT_FALSE(s.ok());
    EXPECT_FALSE(s.message.empty());
  }
  EXPECT_EQ(p.state(), x0);
  EXPECT_EQ(p.Outputs().t_s, 0.0);
}

// ----------------------------------------------------------------- sensors

PlantOutputs Truth(double y) {
  PlantOutputs o;
  o.y_c = y;
  o.x2_c = y - 30.0;
  o.t_in_c = 495.0;
  o.t_gt_c = 530.0;
  o.steam_flow_kg_s = 65.0;
  return o;
}

TEST(SensorSuite, SameSeedSameSequenceDifferentSeedDifferentSequence) {
  SensorSuite a(SensorParams{}, 42), b(SensorParams{}, 42), c(SensorParams{}, 43);
  a.Initialize(Truth(515.0));
  b.Initialize(Truth(515.0));
  c.Initialize(Truth(515.0));
  int differ = 0;
  for (int k = 0; k < 200; ++k) {
    const Measurements ma = a.Sample(Truth(515.0 + 0.01 * k), 1.0);
    const Measurements mb = b.Sample(Truth(515.0 + 0.01 * k), 1.0);
    const Measurements mc = c.Sample(Truth(515.0 + 0.01 * k), 1.0);
    EXPECT_EQ(ma.y_c, mb.y_c);
    EXPECT_EQ(ma.x2_c, mb.x2_c);
    EXPECT_EQ(ma.t_in_c, mb.t_in_c);
    EXPECT_EQ(ma.t_gt_c, mb.t_gt_c);
    EXPECT_EQ(ma.steam_flow_kg_s, mb.steam_flow_kg_s);
    differ += ma.y_c != mc.y_c;
  }
  EXPECT_EQ(differ, 200);
}

TEST(SensorSuite, NoiseStandardDeviationMatchesTheParameters) {
  SensorParams sp;
  sp.temperature_noise_sd_c = 0.3;
  sp.exhaust_noise_sd_c = 1.5;
  sp.flow_noise_sd_kg_s = 0.2;
  SensorSuite s(sp, 7);
  const PlantOutputs truth = Truth(515.0);
  s.Initialize(truth);  // lag starts at the truth and stays there: m - truth is pure noise
  const int n = 40000;
  struct Acc {
    double sum = 0, sum2 = 0;
    void Add(double v) { sum += v, sum2 += v * v; }
  } y, x2, tin, tgt, flow;
  for (int k = 0; k < n; ++k) {
    const Measurements m = s.Sample(truth, 1.0);
    y.Add(m.y_c - truth.y_c);
    x2.Add(m.x2_c - truth.x2_c);
    tin.Add(m.t_in_c - truth.t_in_c);
    tgt.Add(m.t_gt_c - truth.t_gt_c);
    flow.Add(m.steam_flow_kg_s - truth.steam_flow_kg_s);
  }
  // Sample sd of n Gaussian draws has relative sd 1/sqrt(2n) = 0.35 %: a 2 %
  // band is ~5.7 sigma. The mean's sd is sd/sqrt(n) = 0.5 % of sd: 3 % band.
  auto check = [n](const Acc& a, double sd, const char* what) {
    const double mean = a.sum / n;
    const double sample_sd = std::sqrt(a.sum2 / n - mean * mean);
    EXPECT_NEAR(sample_sd / sd, 1.0, 0.02) << what;
    EXPECT_NEAR(mean / sd, 0.0, 0.03) << what;
  };
  check(y, 0.3, "y");
  check(x2, 0.3, "x2");
  check(tin, 0.3, "t_in");
  check(tgt, 1.5, "t_gt");
  check(flow, 0.2, "flow");
}

TEST(SensorSuite, LagDiscretisationIsExactForAStep) {
  SensorParams sp;
  sp.temperature_noise_sd_c = 0.0;
  sp.exhaust_noise_sd_c = 0.0;
  sp.flow_noise_sd_kg_s = 0.0;
  sp.thermocouple_tau_s = 5.0;
  for (double dt : {1.0, 0.25, 3.0}) {
    SensorSuite s(sp, 1);
    s.Initialize(Truth(500.0));
    for (int k = 1; k <= 40; ++k) {
      const Measurements m = s.Sample(Truth(510.0), dt);
      // Exact response of a first-order lag to a step held from t = 0.
      EXPECT_NEAR(m.y_c, 510.0 - 10.0 * std::exp(-k * dt / 5.0), 1e-9) << "dt " << dt << " k " << k;
      EXPECT_NEAR(m.x2_c, 480.0 - 10.0 * std::exp(-k * dt / 5.0), 1e-9);
    }
  }
}

TEST(SensorSuite, ZeroLagPassesTheTruthThrough) {
  SensorParams sp;
  sp.temperature_noise_sd_c = sp.exhaust_noise_sd_c = sp.flow_noise_sd_kg_s = 0.0;
  sp.thermocouple_tau_s = 0.0;
  SensorSuite s(sp, 1);
  s.Initialize(Truth(500.0));
  EXPECT_EQ(s.Sample(Truth(512.5), 1.0).y_c, 512.5);
}

TEST(SensorSuite, InvalidParamsAreRefusedNamingTheField) {
  SensorParams sp;
  sp.temperature_noise_sd_c = -1.0;
  EXPECT_EQ(sp.Validate().rfind("temperature_noise_sd_c", 0), 0u);
  try {
    SensorSuite s(sp, 1);
    ADD_FAILURE() << "accepted a negative noise level";
  } catch (const std::invalid_argument& ex) {
    EXPECT_NE(std::string(ex.what()).find("temperature_noise_sd_c"), std::string::npos);
  }
}

}  // namespace
}  // namespace hrsg::plant
