// Tests of tuners/control_law and tuners/gains: the law's output for known
// inputs (computed by hand from control_law.h), anti-windup at both valve
// limits compared with a naive integrator, bumpless gain changes, Track(),
// non-finite and absurd inputs, and the gain envelope's messages.
#include "tuners/control_law.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "tuners/gains.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"

namespace hrsg::tuners {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
const Gains kG{0.2, 0.01, 0.05};

// u = Kff (T_gt - 530) - Kp e - Ki I, I += e dt before evaluating.
TEST(ControlLaw, OutputForKnownInputsFromAFreshState) {
  ControlLaw law;
  // I = -1; u = 0 - 0.2 (-1) - 0.01 (-1) = 0.21.
  const LawOutput o = law.Step(-1.0, 530.0, kG, 1.0);
  EXPECT_NEAR(o.u_kg_s, 0.21, 1e-15);
  EXPECT_NEAR(law.integral_c_s(), -1.0, 1e-15);
  EXPECT_FALSE(o.saturated);
  EXPECT_FALSE(o.held);
  // I = -1 + (-2)(0.5) = -2; u = 0.05 (10) - 0.2 (-2) - 0.01 (-2) = 0.92.
  const LawOutput o2 = law.Step(-2.0, 540.0, kG, 0.5);
  EXPECT_NEAR(o2.u_kg_s, 0.92, 1e-15);
  EXPECT_NEAR(law.integral_c_s(), -2.0, 1e-15);
  EXPECT_EQ(law.last_u_kg_s(), o2.u_kg_s);
}

TEST(ControlLaw, OutputForKnownInputsAfterTrack) {
  ControlLaw law;
  // Track 1.0 at e = 0, T_gt = 530: I = (0 - 0 - 1) / 0.01 = -100.
  law.Track(1.0, 0.0, 530.0, kG);
  EXPECT_NEAR(law.integral_c_s(), -100.0, 1e-12);
  // I = -100 + 2 = -98; u = 0.05 (10) - 0.2 (2) - 0.01 (-98) = 0.5 - 0.4 + 0.98 = 1.08.
  const LawOutput o = law.Step(2.0, 540.0, kG, 1.0);
  EXPECT_NEAR(o.u_kg_s, 1.08, 1e-12);
  EXPECT_NEAR(law.integral_c_s(), -98.0, 1e-12);
}

TEST(ControlLaw, EvaluateHasNoSideEffectsAndFeedforwardReferenceIsAParameter) {
  ControlLawParams p;
  p.feedforward_ref_c = 0.0;  // the paper's literal Kff T_gt
  ControlLaw law(p);
  EXPECT_NEAR(law.Evaluate(1.0, 10.0, {0.1, 0.01, 0.02}, -3.0), 0.2 - 0.1 + 0.03, 1e-15);
  EXPECT_EQ(law.integral_c_s(), 0.0);
  EXPECT_THROW(ControlLaw({2.0, 1.0, 530.0}), std::invalid_argument);
  EXPECT_THROW(ControlLaw({0.0, 2.0, kNaN}), std::invalid_argument);
}

TEST(ControlLaw, SignConventionIsReverseActing) {
  // Too hot (e = r - y < 0): more spray. Too cold: less spray.
  const Gains g{0.1, 1e-3, 0.0};
  ControlLaw hot, cold;
  hot.Track(1.0, 0.0, 530.0, g);
  cold.Track(1.0, 0.0, 530.0, g);
  EXPECT_GT(hot.Step(-2.0, 530.0, g, 1.0).u_kg_s, 1.0);
  EXPECT_LT(cold.Step(2.0, 530.0, g, 1.0).u_kg_s, 1.0);
}

/// Naive PI (no anti-windup) on the same law, saturated only at the output.
struct NaivePi {
  double integral{0.0};
  double Step(double e, double t_gt, const Gains& g, double dt) {
    integral += e * dt;
    const double u = g.kff * (t_gt - 530.0) - g.kp * e - g.ki * integral;
    return std::clamp(u, 0.0, 2.0);
  }
};

TEST(ControlLaw, AntiWindupAtTheUpperLimit) {
  // Setpoint the valve cannot reach: steam 10 degC too hot for 600 steps.
  const Gains g{0.1242, 1.261e-3, 0.02034};
  ControlLaw law;
  NaivePi naive;
  law.Track(1.0, 0.0, 530.0, g);
  naive.integral = law.integral_c_s();
  int pinned = 0;
  for (int k = 0; k < 600; ++k) {
    const LawOutput o = law.Step(-10.0, 530.0, g, 1.0);
    naive.Step(-10.0, 530.0, g, 1.0);
    if (o.u_kg_s == 2.0) ++pinned;
    EXPECT_LE(o.u_kg_s, 2.0);
  }
  EXPECT_GT(pinned, 500);  // pinned at u_max for most of the 600 steps
  // Bounded: back-calculation keeps the unsaturated output at the limit,
  // I = (ff - kp e - u_max) / ki.
  const double i_limit = (0.0 - g.kp * -10.0 - 2.0) / g.ki;
  EXPECT_NEAR(law.integral_c_s(), i_limit, 1e-9 * std::abs(i_limit));
  EXPECT_LT(naive.integral, -5000.0);  // the naive one wound up: 600 s x 10 C
  // The error changes sign (the steam is now 0.5 C too cold).
  const LawOutput first = law.Step(0.5, 530.0, g, 1.0);
  EXPECT_LT(first.u_kg_s, 2.0);  // off the limit in the very first step
  EXPECT_FALSE(first.saturated);
  int naive_steps = 0;
  while (naive.Step(0.5, 530.0, g, 1.0) >= 2.0 && naive_steps < 100000) ++naive_steps;
  EXPECT_GT(naive_steps, 1000);  // the naive integrator stays pinned for a long time
}

TEST(ControlLaw, AntiWindupAtTheLowerLimitInTheLeakCase) {
  // A leak larger than the spray needed: too cold even with the valve shut.
  const Gains g{0.1242, 1.261e-3, 0.02034};
  ControlLaw law;
  NaivePi naive;
  law.Track(0.5, 0.0, 530.0, g);
  naive.integral = law.integral_c_s();
  for (int k = 0; k < 600; ++k) {
    const LawOutput o = law.Step(5.0, 530.0, g, 1.0);
    naive.Step(5.0, 530.0, g, 1.0);
    EXPECT_GE(o.u_kg_s, 0.0);
    if (k > 100) {
      EXPECT_EQ(o.u_kg_s, 0.0);
    }
  }
  const double i_limit = (0.0 - g.kp * 5.0 - 0.0) / g.ki;
  EXPECT_NEAR(law.integral_c_s(), i_limit, 1e-9 * std::abs(i_limit));
  EXPECT_GT(naive.integral, 2500.0);
  const LawOutput first = law.Step(-0.5, 530.0, g, 1.0);
  EXPECT_GT(first.u_kg_s, 0.0);
  int naive_steps = 0;
  while (naive.Step(-0.5, 530.0, g, 1.0) <= 0.0 && naive_steps < 100000) ++naive_steps;
  EXPECT_GT(naive_steps, 1000);
}

TEST(ControlLaw, WithoutAntiWindupItIsTheNaivePiClampedOnlyAtTheOutput) {
  // The T20/T21 baseline (ControlLawParams::anti_windup = false) must be the
  // naive PI above, step for step, through both limits.
  const Gains g{0.1242, 1.261e-3, 0.02034};
  ControlLawParams p;
  p.anti_windup = false;
  ControlLaw law(p);
  NaivePi naive;
  law.Track(1.0, 0.0, 530.0, g);
  naive.integral = law.integral_c_s();
  int saturated = 0;
  for (int k = 0; k < 1800; ++k) {
    const double e = k < 600 ? -10.0 : (k < 1200 ? 5.0 : -0.5);  // upper limit, lower limit, back inside
    const LawOutput o = law.Step(e, 530.0, g, 1.0);
    const double u_naive = naive.Step(e, 530.0, g, 1.0);
    ASSERT_NEAR(o.u_kg_s, u_naive, 1e-12) << k;
    ASSERT_NEAR(law.integral_c_s(), naive.integral, 1e-9 * std::max(1.0, std::abs(naive.integral))) << k;
    saturated += o.saturated;
  }
  EXPECT_GT(saturated, 900);  // both limits were reached
}

TEST(ControlLaw, BumplessGainChange) {
  std::mt19937_64 rng(12345);
  const GainEnvelope env;
  std::uniform_real_distribution<double> ukp(env.kp_min, env.kp_max), uki(env.ki_min, env.ki_max),
      ukff(env.kff_min, env.kff_max), ue(-3.0, 3.0), utgt(530.0, 570.0);
  int meaningful = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Gains g1{ukp(rng), uki(rng), ukff(rng)}, g2{ukp(rng), uki(rng), ukff(rng)};
    const double e = ue(rng), tgt = utgt(rng);
    ControlLaw law;
    law.Track(1.0, e, tgt, g1);
    const LawOutput before = law.Step(e, tgt, g1, 1.0);
    if (before.saturated) continue;
    const double integral_before = law.integral_c_s();
    const LawOutput after = law.Step(e, tgt, g2, 1.0);
    if (after.saturated) continue;
    // Only the new gains' integration of this step's error moves u.
    const double bound = g2.ki * std::abs(e) * 1.0 + 1e-12;
    EXPECT_LE(std::abs(after.u_kg_s - before.u_kg_s), bound) << "trial " << trial;
    EXPECT_NEAR(after.u_kg_s - before.u_kg_s, -g2.ki * e * 1.0, 1e-12);
    // Without re-basing the integrator the same change would have stepped u.
    const double naive_jump = std::abs(law.Evaluate(e, tgt, g2, integral_before + e) - before.u_kg_s);
    if (naive_jump > 10.0 * bound) ++meaningful;
  }
  EXPECT_GT(meaningful, 50);  // the test exercises real gain steps
}

TEST(ControlLaw, BumplessGainChangeRightAfterSaturation) {
  const Gains g1{0.1242, 1.261e-3, 0.02034}, g2{0.3, 4e-3, 0.05};
  ControlLaw law;
  law.Track(1.9, 0.0, 530.0, g1);
  for (int k = 0; k < 50; ++k) law.Step(-10.0, 530.0, g1, 1.0);
  ASSERT_EQ(law.last_u_kg_s(), 2.0);
  const LawOutput after = law.Step(-10.0, 530.0, g2, 1.0);
  EXPECT_EQ(after.u_kg_s, 2.0);  // still at the limit, no excursion
  const LawOutput off = law.Step(0.2, 530.0, g2, 1.0);
  EXPECT_LT(off.u_kg_s, 2.0);
}

TEST(ControlLaw, TrackMakesTheNextOutputTheTrackedValuePlusItsIncrement) {
  const Gains g{0.15, 2e-3, 0.03};
  ControlLaw law;
  law.Track(0.7, -1.5, 545.0, g);
  EXPECT_EQ(law.last_u_kg_s(), 0.7);
  // Same error and exhaust: only the integration of e moves u.
  EXPECT_NEAR(law.Step(-1.5, 545.0, g, 1.0).u_kg_s, 0.7 - g.ki * -1.5 * 1.0, 1e-12);
  // New error and exhaust: the proportional and feedforward increments too.
  law.Track(0.7, -1.5, 545.0, g);
  const double expected = 0.7 - g.kp * (0.5 - -1.5) + g.kff * (550.0 - 545.0) - g.ki * 0.5 * 2.0;
  EXPECT_NEAR(law.Step(0.5, 550.0, g, 2.0).u_kg_s, expected, 1e-12);
  // A tracked value outside the valve range is clamped.
  law.Track(3.0, 0.0, 530.0, g);
  EXPECT_EQ(law.last_u_kg_s(), 2.0);
  // Non-finite tracking requests are ignored.
  const double i = law.integral_c_s();
  law.Track(kNaN, 0.0, 530.0, g);
  law.Track(1.0, kInf, 530.0, g);
  law.Track(1.0, 0.0, 530.0, {kNaN, 0.0, 0.0});
  EXPECT_EQ(law.integral_c_s(), i);
  EXPECT_EQ(law.last_u_kg_s(), 2.0);
}

TEST(ControlLaw, NonFiniteInputsOrGainsHoldTheLastCommandAndLeaveTheState) {
  ControlLaw law;
  law.Track(0.9, 0.0, 530.0, kG);
  const LawOutput good = law.Step(-0.4, 535.0, kG, 1.0);
  const double i0 = law.integral_c_s();
  const Gains g0 = law.gains();
  struct Case {
    double e, tgt;
    Gains g;
    double dt;
  };
  const Case cases[] = {
      {kNaN, 530.0, kG, 1.0},         {kInf, 530.0, kG, 1.0},        {-0.4, kNaN, kG, 1.0},
      {-0.4, -kInf, kG, 1.0},         {-0.4, 530.0, {kNaN, 0.01, 0.05}, 1.0},
      {-0.4, 530.0, {0.2, kInf, 0.05}, 1.0}, {-0.4, 530.0, {0.2, 0.01, -kInf}, 1.0},
      {-0.4, 530.0, kG, kNaN},        {-0.4, 530.0, kG, 0.0},        {-0.4, 530.0, kG, -1.0},
      {-0.4, 530.0, kG, kInf},
  };
  for (const auto& c : cases) {
    const LawOutput o = law.Step(c.e, c.tgt, c.g, c.dt);
    EXPECT_TRUE(o.held);
    EXPECT_EQ(o.u_kg_s, good.u_kg_s);
    EXPECT_EQ(law.integral_c_s(), i0);
    EXPECT_EQ(law.gains(), g0);
    EXPECT_EQ(law.last_u_kg_s(), good.u_kg_s);
  }
  // And the law carries on from where it was.
  EXPECT_NEAR(law.Step(-0.4, 535.0, kG, 1.0).u_kg_s, good.u_kg_s - kG.ki * -0.4, 1e-12);
}

TEST(ControlLaw, AbsurdFiniteGainsNeverGiveANonFiniteOrOutOfBoundsCommand) {
  std::mt19937_64 rng(7);
  const double big[] = {1e300, -1e300, 1e-300, 0.0, 1e150, 0.1};
  const double errs[] = {1e-3, -1e-3, 5.0, -5.0, 1e10, -1e10, 1e300, -1e300, 0.0};
  std::uniform_int_distribution<int> pick_g(0, 5), pick_e(0, 8);
  std::uniform_real_distribution<double> tgt(300.0, 700.0);
  ControlLaw law;
  for (int k = 0; k < 5000; ++k) {
    const Gains g = (k % 7 == 0) ? kG : Gains{big[pick_g(rng)], big[pick_g(rng)], big[pick_g(rng)]};
    const LawOutput o = law.Step(errs[pick_e(rng)], tgt(rng), g, 1.0);
    ASSERT_TRUE(std::isfinite(o.u_kg_s)) << "k " << k;
    ASSERT_GE(o.u_kg_s, 0.0);
    ASSERT_LE(o.u_kg_s, 2.0);
    ASSERT_TRUE(std::isfinite(law.integral_c_s())) << "k " << k;
    if (k % 11 == 0) law.Track(1.0, errs[pick_e(rng)], tgt(rng), g);
  }
}

TEST(GainEnvelope, ContainsAndViolationNameTheBound) {
  const GainEnvelope env;
  EXPECT_EQ(env.Validate(), "");
  const Gains inside{0.12, 1.3e-3, 0.02};
  EXPECT_TRUE(env.Contains(inside));
  EXPECT_EQ(env.Violation(inside), "");
  const std::string hi = env.Violation({1e6, 1.3e-3, 0.02});
  EXPECT_NE(hi.find("kp_max"), std::string::npos) << hi;
  const std::string lo = env.Violation({0.12, 1e-6, 0.02});
  EXPECT_NE(lo.find("ki_min"), std::string::npos) << lo;
  const std::string ff = env.Violation({0.12, 1.3e-3, 0.5});
  EXPECT_NE(ff.find("kff_max"), std::string::npos) << ff;
  const std::string neg = env.Violation({-0.1, 1.3e-3, 0.02});
  EXPECT_NE(neg.find("kp_min"), std::string::npos) << neg;
  const std::string nan = env.Violation({0.12, kNaN, 0.02});
  EXPECT_EQ(nan.rfind("ki", 0), 0u) << nan;
  EXPECT_NE(nan.find("not finite"), std::string::npos) << nan;
  EXPECT_FALSE(env.Contains({0.12, kNaN, 0.02}));
  EXPECT_FALSE(env.Contains({1e6, 1.3e-3, 0.02}));
  GainEnvelope bad = env;
  bad.ki_min = 1.0;  // above ki_max
  EXPECT_EQ(bad.Validate().rfind("ki", 0), 0u) << bad.Validate();
}

// gains.h promises that no proposal inside the default envelope destabilises
// the nominal loop by gain alone. At nominal (constant T_gt, noise-free) the
// feedforward is inert, so the four (kp, ki) corners are the extremes: each,
// in closed loop on the reduced plant with the thermocouple lag after a 1 C
// setpoint step, must not saturate and must keep decaying (the largest
// deviation over 6000-8000 s well below that over 2000-4000 s, or settled).
TEST(GainEnvelope, EveryCornerOfTheDefaultEnvelopeIsStableAtNominal) {
  const GainEnvelope env;
  for (int corner = 0; corner < 4; ++corner) {
    const Gains g{corner & 1 ? env.kp_max : env.kp_min, corner & 2 ? env.ki_max : env.ki_min, env.kff_max};
    SCOPED_TRACE("kp " + std::to_string(g.kp) + " ki " + std::to_string(g.ki));
    const double r = 516.0;
    scenarios::Scenario sc = test_support::SetpointStepScenario(8000.0, 515.0, r);
    test_support::MakeNoiseFree(sc);
    double early = 0.0, late = 0.0;
    int saturated = 0;
    for (const auto& rec : test_support::RunClosedLoop(sc, {.fixed = g})) {
      saturated += rec.law.saturated;
      const double dev = std::abs(rec.y_next_c - r);
      if (rec.k >= 2000 && rec.k < 4000) early = std::max(early, dev);
      if (rec.k >= 6000) late = std::max(late, dev);
    }
    EXPECT_EQ(saturated, 0);
    EXPECT_TRUE(late < 1e-3 || late < 0.6 * early) << "early " << early << " late " << late;
  }
}

// The criterion above does catch a limit cycle: kp 0 with ki 5e-3 (outside
// the envelope) oscillates between the valve limits.
TEST(GainEnvelope, StabilityCheckCatchesALimitCycleOutsideTheEnvelope) {
  const Gains g{0.0, 5e-3, 0.0};
  EXPECT_FALSE(GainEnvelope{}.Contains(g));
  plant::ReducedPlant p;
  const plant::ExogenousInputs in{530.0, 65.0, 0.0};
  double u = p.InitializeSteady(0.0, in, 515.0);
  ControlLaw law;
  law.Track(u, 1.0, 530.0, g);
  double early = 0.0, late = 0.0;
  for (int k = 0; k < 8000; ++k) {
    u = law.Step(516.0 - p.Outputs().y_c, 530.0, g, 1.0).u_kg_s;
    ASSERT_TRUE(p.Advance(u, in, 1.0).ok());
    const double dev = std::abs(p.Outputs().y_c - 516.0);
    if (k >= 2000 && k < 4000) early = std::max(early, dev);
    if (k >= 6000) late = std::max(late, dev);
  }
  EXPECT_FALSE(late < 1e-3 || late < 0.6 * early) << "early " << early << " late " << late;
}

}  // namespace
}  // namespace hrsg::tuners
