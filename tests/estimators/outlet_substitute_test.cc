// The substitute for y (estimators/outlet_substitute.h): its step is the
// exact solution of the reduced model's x1 equation with the inputs held,
// checked against the model's own steady state and derivative
// (plant/reduced_model.h); the bias filter's time constant; availability and
// restart when its inputs are lost, the coast over a missing sample; the
// config's checks.
#include "estimators/outlet_substitute.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "plant/reduced_model.h"

namespace hrsg::estimators {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A model with round numbers far from the defaults, so that a field read
/// from the wrong place shows.
plant::ReducedModelParams Model() {
  plant::ReducedModelParams p;
  p.k1_kg_s = 8.4;
  p.t_ref_c = 520.0;
  p.k2_per_kg = 1.2e-4;
  p.k3_per_kg = 7.2e-4;
  return p;
}

OutletSubstituteInputs In(double y, double x2, double dt = 1.0) {
  OutletSubstituteInputs in;
  in.dt_s = dt;
  in.y_meas_c = y;
  in.x2_c = x2;
  in.t_gt_c = 545.0;
  in.steam_flow_kg_s = 64.0;
  in.spray_kg_s = 1.0;
  return in;
}

double SteadyX1(const OutletSubstituteInputs& in) {
  const auto p = Model();
  return in.x2_c + p.k1_kg_s * (in.t_gt_c - p.t_ref_c) / (in.steam_flow_kg_s + in.spray_kg_s);
}

TEST(OutletSubstitute, SteadyStateIsTheReducedModelsOwn) {
  // The model's closed-form steady state for these inputs gives (x1, x2);
  // fed that x2, the substitute started there must sit at that x1.
  const plant::ReducedModel model(Model());
  plant::ReducedInputs ri;
  ri.spray_kg_s = 1.0;
  ri.steam_flow_kg_s = 64.0;
  ri.t_gt_c = 545.0;
  ri.t_in_c = 495.0;
  const plant::ReducedState ss = model.SteadyState(ri);
  OutletSubstitute sub(Model());
  sub.Update(In(ss.x1_c, ss.x2_c));
  ASSERT_TRUE(sub.available());
  EXPECT_NEAR(sub.model_c(), ss.x1_c, 1e-9);
  EXPECT_NEAR(sub.bias_c(), 0.0, 1e-9);
  for (int k = 0; k < 1000; ++k) sub.Update(In(kNaN, ss.x2_c));  // y lost: the model alone
  EXPECT_NEAR(sub.value_c(), ss.x1_c, 1e-9);
}

TEST(OutletSubstitute, AStepIsTheExactSolutionOfTheModelsX1Equation) {
  // Start at the steady state of one x2, then move x2 by +10 degC: the step
  // must match the model's derivative at the start (finite difference over a
  // short step) and compose exactly (one 10 s step = ten 1 s steps).
  const plant::ReducedModel model(Model());
  const OutletSubstituteInputs start = In(kNaN, 480.0);
  OutletSubstituteInputs first = start;
  first.y_meas_c = SteadyX1(start);
  OutletSubstitute a(Model()), b(Model()), c(Model());
  for (OutletSubstitute* s : {&a, &b, &c}) {
    s->Update(first);
    OutletSubstituteInputs moved = start;
    moved.x2_c = 490.0;
    moved.dt_s = 1.0;
    s->Update(moved);  // x2 = 490 is held from here on
  }
  const double x1_0 = a.model_c();
  // Finite difference against ReducedModel::Derivatives at (x1_0, 490).
  const double h = 1e-3;
  OutletSubstituteInputs hold = start;
  hold.x2_c = 490.0;
  hold.dt_s = h;
  a.Update(hold);
  plant::ReducedInputs ri;
  ri.spray_kg_s = hold.spray_kg_s;
  ri.steam_flow_kg_s = hold.steam_flow_kg_s;
  ri.t_gt_c = hold.t_gt_c;
  const double f1 = model.Derivatives({x1_0, 490.0}, ri).x1_c;
  ASSERT_GT(std::abs(f1), 1e-3);  // the state is really moving
  // A forward difference is off by a h |f1| / 2 (a = K2 w ~ 0.008 /s:
  // 4e-6 relative at h = 1 ms); a wrong rate or steady state is off by far more.
  EXPECT_NEAR((a.model_c() - x1_0) / h, f1, 1e-5 * std::abs(f1));
  // Composition.
  hold.dt_s = 10.0;
  b.Update(hold);
  hold.dt_s = 1.0;
  for (int k = 0; k < 10; ++k) c.Update(hold);
  EXPECT_NEAR(b.model_c(), c.model_c(), 1e-10);
  // And the closed form: x1 relaxes to x2 + K1 (T_gt - T_ref) / w at rate K2 w.
  const double w = hold.steam_flow_kg_s + hold.spray_kg_s;
  const double ss = SteadyX1(hold);
  EXPECT_NEAR(b.model_c(), ss + (x1_0 - ss) * std::exp(-Model().k2_per_kg * w * 10.0), 1e-10);
}

TEST(OutletSubstitute, BiasFollowsTheMismatchWithItsTimeConstantAndFreezesWithoutY) {
  OutletSubstituteConfig cfg;
  cfg.bias_filter_s = 200.0;
  OutletSubstitute sub(Model(), cfg);
  const OutletSubstituteInputs base = In(kNaN, 480.0);
  const double x1 = SteadyX1(base);
  // The plant reads 2 degC above the model: the first start takes it whole.
  OutletSubstituteInputs in = base;
  in.y_meas_c = x1 + 2.0;
  sub.Update(in);
  EXPECT_NEAR(sub.bias_c(), 2.0, 1e-12);
  EXPECT_NEAR(sub.value_c(), x1 + 2.0, 1e-9);
  // The mismatch steps to 3 degC: after one time constant the bias has come
  // 1 - 1/e of the way.
  in.y_meas_c = x1 + 3.0;
  for (int k = 0; k < 200; ++k) sub.Update(in);
  EXPECT_NEAR(sub.bias_c(), 3.0 - std::exp(-1.0), 1e-9);
  // y lost: the bias is frozen and the substitute is the model plus it.
  const double frozen = sub.bias_c();
  in.y_meas_c = kNaN;
  for (int k = 0; k < 500; ++k) sub.Update(in);
  ASSERT_TRUE(sub.available());
  EXPECT_EQ(sub.bias_c(), frozen);
  EXPECT_NEAR(sub.value_c(), x1 + frozen, 1e-9);
}

OutletSubstituteConfig NoCoast() {
  OutletSubstituteConfig c;
  c.max_coast_s = 0.0;
  return c;
}

TEST(OutletSubstitute, LosingAnInputMakesItUnavailableUntilYRestartsIt) {
  OutletSubstitute sub(Model(), NoCoast());
  EXPECT_FALSE(sub.available());
  EXPECT_TRUE(std::isnan(sub.value_c()));
  const OutletSubstituteInputs base = In(kNaN, 480.0);
  const double x1 = SteadyX1(base);
  OutletSubstituteInputs in = base;
  sub.Update(in);  // no y yet: nothing to start from
  EXPECT_FALSE(sub.available());
  in.y_meas_c = x1 + 1.5;
  sub.Update(in);
  ASSERT_TRUE(sub.available());
  const double bias = sub.bias_c();
  // x2 lost for one step while y is lost too: unavailable, and still so
  // when x2 is back (the state was not advanced over the gap).
  in.y_meas_c = kNaN;
  in.x2_c = kNaN;
  sub.Update(in);
  EXPECT_FALSE(sub.available());
  EXPECT_TRUE(std::isnan(sub.value_c()));
  in.x2_c = 480.0;
  sub.Update(in);
  EXPECT_FALSE(sub.available());
  // The same for each of T_gt and the steam flow.
  for (int which = 0; which < 2; ++which) {
    OutletSubstituteInputs lost = base;
    (which == 0 ? lost.t_gt_c : lost.steam_flow_kg_s) = kNaN;
    OutletSubstitute s(Model(), NoCoast());
    s.Update(In(x1, 480.0));
    ASSERT_TRUE(s.available());
    s.Update(lost);
    EXPECT_FALSE(s.available()) << which;
  }
  // y back: restarted at y less the bias it had learnt.
  in.y_meas_c = x1 + 0.7;
  sub.Update(in);
  ASSERT_TRUE(sub.available());
  EXPECT_EQ(sub.bias_c(), bias);
  EXPECT_NEAR(sub.value_c(), x1 + 0.7, 1e-9);
}

// A missing input is coasted over on the last usable ones for up to
// max_coast_s (5 s): the value is the one a substitute fed those held
// inputs gives, bit for bit; the sixth missing step in a row ends it; the
// budget starts again after a usable step; an input outside the envelope is
// not coasted over.
TEST(OutletSubstitute, AMissingInputIsCoastedOverForAtMostMaxCoast) {
  const OutletSubstituteInputs start = In(515.0, 480.0);
  OutletSubstitute sub(Model()), ref(Model());
  sub.Update(start);
  ref.Update(start);
  OutletSubstituteInputs moving = In(kNaN, 482.0);  // y lost, x2 moving: the state moves too
  sub.Update(moving);
  ref.Update(moving);
  for (int k = 1; k <= 5; ++k) {
    OutletSubstituteInputs gap = moving;
    gap.x2_c = k % 2 ? kNaN : gap.x2_c;  // x2 missing on odd steps ...
    gap.t_gt_c = k % 2 ? gap.t_gt_c : kNaN;  // ... T_gt on even ones: five missing steps in a row
    sub.Update(gap);
    ref.Update(moving);  // the held inputs
    ASSERT_TRUE(sub.available()) << k << ": " << sub.unavailable_reason();
    EXPECT_TRUE(sub.coasting());
    EXPECT_EQ(sub.value_c(), ref.value_c()) << k;
  }
  OutletSubstituteInputs sixth = moving;
  sixth.steam_flow_kg_s = kNaN;
  sub.Update(sixth);
  EXPECT_FALSE(sub.available());
  EXPECT_EQ(sub.unavailable_reason(), "steam_flow not usable");

  // The budget is per run of missing steps.
  OutletSubstitute again(Model());
  again.Update(start);
  for (int round = 0; round < 3; ++round) {
    for (int k = 0; k < 5; ++k) {
      OutletSubstituteInputs gap = moving;
      gap.x2_c = kNaN;
      again.Update(gap);
      ASSERT_TRUE(again.available()) << round << "/" << k;
    }
    again.Update(moving);
    EXPECT_TRUE(again.available());
    EXPECT_FALSE(again.coasting());
  }
  // Outside the envelope: no coast.
  OutletSubstitute edge(Model());
  edge.Update(start);
  OutletSubstituteInputs low = moving;
  low.steam_flow_kg_s = 45.0;
  edge.Update(low);
  EXPECT_FALSE(edge.available());
  EXPECT_FALSE(edge.coasting());
}

TEST(OutletSubstitute, RefusesABadConfigOrModel) {
  for (double tau : {0.0, -1.0, kNaN, std::numeric_limits<double>::infinity()}) {
    OutletSubstituteConfig cfg;
    cfg.bias_filter_s = tau;
    EXPECT_NE(cfg.Validate().find("bias_filter_s"), std::string::npos) << tau;
    EXPECT_THROW(OutletSubstitute(Model(), cfg), std::invalid_argument) << tau;
  }
  OutletSubstituteConfig flow;
  flow.min_steam_flow_kg_s = 0.0;
  // Named by its [fallback] key (estimators/fallback_parameters.h), in its range.
  EXPECT_EQ(flow.Validate().rfind("substitute_min_flow_kg_s: value 0 outside [5, 150] kg/s", 0), 0u) << flow.Validate();
  OutletSubstituteConfig order;
  order.min_exhaust_c = 600.0;
  EXPECT_EQ(order.Validate(), "substitute_min_exhaust_c (600) must be below substitute_max_exhaust_c (590)");
  OutletSubstituteConfig nan_value;
  nan_value.max_value_c = kNaN;
  EXPECT_NE(nan_value.Validate().find("max_value_c"), std::string::npos);
  for (double coast : {-1.0, 61.0, kNaN}) {
    OutletSubstituteConfig c;
    c.max_coast_s = coast;
    EXPECT_NE(c.Validate().find("max_coast_s"), std::string::npos) << coast;
  }
  EXPECT_THROW(OutletSubstitute(Model(), order), std::invalid_argument);
  plant::ReducedModelParams bad = Model();
  bad.k2_per_kg = -1.0;
  EXPECT_THROW(OutletSubstitute(bad, {}), std::invalid_argument);
}

TEST(OutletSubstitute, OutsideItsEnvelopeOrRangeItIsUnavailableAndSaysWhy) {
  const OutletSubstituteConfig cfg;  // 52-78 kg/s, 520-590 degC, value 250-650 degC
  const OutletSubstituteInputs base = In(kNaN, 480.0);
  const double x1 = SteadyX1(base);
  struct Case {
    const char* what;
    double flow, t_gt;
    const char* reason;
  };
  for (const Case& c : {Case{"low flow", 45.0, 545.0, "steam flow 45 kg/s outside [52, 78]"},
                        Case{"high flow", 80.0, 545.0, "steam flow 80 kg/s outside [52, 78]"},
                        Case{"cold exhaust", 64.0, 515.0, "exhaust 515 degC outside [520, 590]"},
                        Case{"hot exhaust", 64.0, 600.0, "exhaust 600 degC outside [520, 590]"}}) {
    OutletSubstitute sub(Model(), cfg);
    OutletSubstituteInputs in = base;
    in.y_meas_c = x1;
    sub.Update(in);
    ASSERT_TRUE(sub.available()) << c.what;
    EXPECT_EQ(sub.unavailable_reason(), "") << c.what;
    in.y_meas_c = kNaN;
    in.steam_flow_kg_s = c.flow;
    in.t_gt_c = c.t_gt;
    sub.Update(in);
    EXPECT_FALSE(sub.available()) << c.what;
    EXPECT_TRUE(std::isnan(sub.value_c())) << c.what;
    EXPECT_EQ(sub.unavailable_reason(), c.reason) << c.what;
    // Back inside, but the state was not advanced through the excursion:
    // still unavailable until y restarts it.
    sub.Update(base);
    EXPECT_FALSE(sub.available()) << c.what;
    EXPECT_NE(sub.unavailable_reason().find("not started"), std::string::npos) << c.what;
  }
  // A value outside its own range is not used either.
  OutletSubstituteConfig narrow;
  narrow.max_value_c = x1 - 1.0;
  OutletSubstitute sub(Model(), narrow);
  OutletSubstituteInputs in = base;
  in.y_meas_c = x1;
  sub.Update(in);
  EXPECT_FALSE(sub.available());
  EXPECT_EQ(sub.unavailable_reason().rfind("value ", 0), 0u) << sub.unavailable_reason();
  EXPECT_TRUE(std::isnan(sub.value_c()));
  // Missing inputs name their channel.
  OutletSubstitute lost(Model());
  OutletSubstituteInputs no_x2 = base;
  no_x2.x2_c = kNaN;
  lost.Update(no_x2);
  EXPECT_EQ(lost.unavailable_reason(), "x2 not usable");
}

}  // namespace
}  // namespace hrsg::estimators
