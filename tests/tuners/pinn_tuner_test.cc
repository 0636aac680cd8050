#include "tuners/pinn_tuner.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "plant/reduced_model.h"
#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"

namespace hrsg::tuners {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The nominal operating point (test_support::NominalObservation).
Observation Nominal(double t_s = 1.0) { return test_support::NominalObservation(t_s); }

// ---------------------------------------------------------------- closed loop

struct LoopTrace {
  double iae_after_c_s{0.0};      // from the leak onset, true outlet
  double max_abs_e_after_c{0.0};
  double max_abs_e_final_c{0.0};  // over the last 1000 s
  std::vector<double> y_c, u_kg_s;
  bool ok{true};
};

// Reduced plant + sensors + the one control law with the PINN's gains
// (test_support::RunClosedLoop, fed as the run loop feeds a tuner): a leak
// of `leak_kg_s` from t = 1000 s and a T_gt ramp 530 -> 560 degC over
// 1000-1300 s (the paper scenario of DESIGN.md).
LoopTrace RunLeakLoop(PinnTuner& tuner, std::uint64_t seed, double duration_s = 4000.0, double leak_kg_s = 0.25) {
  scenarios::Scenario sc = test_support::SteadyScenario(duration_s, seed);
  sc.exhaust_temp_c = scenarios::Schedule({{0.0, 530.0}, {1000.0, 530.0}, {1300.0, 560.0}});
  test_support::AddLeak(sc, 1000.0, leak_kg_s);
  LoopTrace tr;
  test_support::LoopOptions opt;
  opt.tuner = &tuner;
  opt.keep_records = false;
  opt.on_step = [&](const test_support::LoopRecord& r) {
    EXPECT_TRUE(tuner.config().envelope.Contains(r.gains)) << "t = " << r.t_s;
    const double e = r.r_c - r.y_c;
    if (r.t_s >= 1000.0) {
      tr.iae_after_c_s += std::abs(e) * sc.dt_s;
      tr.max_abs_e_after_c = std::max(tr.max_abs_e_after_c, std::abs(e));
    }
    if (r.t_s > duration_s - 1000.0) tr.max_abs_e_final_c = std::max(tr.max_abs_e_final_c, std::abs(e));
    tr.y_c.push_back(r.y_c);
    tr.u_kg_s.push_back(r.u_cmd_kg_s);
    return true;
  };
  try {
    test_support::RunClosedLoop(sc, opt);
  } catch (const std::runtime_error& e) {
    ADD_FAILURE() << e.what();
    tr.ok = false;
  }
  return tr;
}

TEST(PinnTuner, OnlineLearningRejectsLeakBetterThanFrozenNetwork) {
  PinnTuner learning;
  PinnConfig frozen_cfg;
  frozen_cfg.learning_enabled = false;
  PinnTuner frozen(frozen_cfg);
  const LoopTrace on = RunLeakLoop(learning, 42);
  const LoopTrace off = RunLeakLoop(frozen, 42);
  ASSERT_TRUE(on.ok);
  ASSERT_TRUE(off.ok);
  RecordProperty("iae_learning_c_s", std::to_string(on.iae_after_c_s));
  RecordProperty("iae_frozen_c_s", std::to_string(off.iae_after_c_s));
  RecordProperty("max_abs_e_learning_c", std::to_string(on.max_abs_e_after_c));
  RecordProperty("max_abs_e_frozen_c", std::to_string(off.max_abs_e_after_c));
  RecordProperty("max_abs_e_final_learning_c", std::to_string(on.max_abs_e_final_c));
  RecordProperty("max_abs_e_final_frozen_c", std::to_string(off.max_abs_e_final_c));
  RecordProperty("leak_learned_kg_s", std::to_string(learning.leak_learned_kg_s()));
  // Steady-state error back within +-0.5 degC with learning on.
  EXPECT_LT(on.max_abs_e_final_c, 0.5);
  // Measured: IAE 100.2 vs 252.8 degC s, peak |e| 0.78 vs 1.15 degC (seed 42,
  // the loop of test_support::RunClosedLoop; 101.6 and 0.77 were measured
  // with the lag-free rollout, rollout_*_tau_s = 0, on the earlier loop).
  EXPECT_LT(on.iae_after_c_s, 0.6 * off.iae_after_c_s)
      << "learning " << on.iae_after_c_s << " frozen " << off.iae_after_c_s;
  EXPECT_LT(on.max_abs_e_after_c, 0.85 * off.max_abs_e_after_c);
  // The physics loss identified the leak.
  EXPECT_NEAR(learning.leak_learned_kg_s(), 0.25, 0.03);
  EXPECT_EQ(frozen.leak_learned_kg_s(), 0.0);
  EXPECT_EQ(frozen.stats().updates, 0);
  EXPECT_GT(learning.stats().updates, 3900);
  EXPECT_EQ(learning.stats().skipped_faults, 0);
  EXPECT_EQ(learning.health(), TunerHealth::kOk);
}

TEST(PinnTuner, SameSeedGivesIdenticalRunsAndOtherSeedDiffers) {
  PinnTuner a, b;
  PinnConfig c;
  c.seed = 2;
  PinnTuner other(c);
  const LoopTrace ta = RunLeakLoop(a, 42, 1500.0);
  const LoopTrace tb = RunLeakLoop(b, 42, 1500.0);
  const LoopTrace tc = RunLeakLoop(other, 42, 1500.0);
  EXPECT_EQ(ta.y_c, tb.y_c);
  EXPECT_EQ(ta.u_kg_s, tb.u_kg_s);
  EXPECT_EQ(a.network().params(), b.network().params());
  EXPECT_NE(ta.u_kg_s, tc.u_kg_s);
}

// The replay must not depend on the machine: the closed loop with online
// learning gives the same bits on every kernel path this CPU has.
TEST(PinnTuner, SameRunOnEveryKernelPath) {
  ASSERT_TRUE(SetMlpKernelPath(MlpKernelPath::kBaseline));
  PinnTuner base;
  const LoopTrace tb = RunLeakLoop(base, 42, 1300.0);
  int compared = 0;
  for (MlpKernelPath p : {MlpKernelPath::kAvx2, MlpKernelPath::kAvx512}) {
    if (!SetMlpKernelPath(p)) continue;
    PinnTuner t;
    const LoopTrace tr = RunLeakLoop(t, 42, 1300.0);
    EXPECT_EQ(tr.y_c, tb.y_c) << "path " << static_cast<int>(p);
    EXPECT_EQ(tr.u_kg_s, tb.u_kg_s) << "path " << static_cast<int>(p);
    EXPECT_EQ(t.network().params(), base.network().params()) << "path " << static_cast<int>(p);
    EXPECT_EQ(t.leak_learned_kg_s(), base.leak_learned_kg_s());
    ++compared;
  }
  ASSERT_TRUE(SetMlpKernelPath(MlpKernelPath::kAuto));
  EXPECT_GT(base.stats().updates, 1000);
  if (compared == 0) GTEST_SKIP() << "only the baseline kernel path is available on this CPU";
}

// ---------------------------------------------------------------- transform

TEST(GainTransform, CentreAtZeroEnvelopeForAnyInputAndDerivative) {
  const GainEnvelope env;
  const Gains g0 = BaselinePiGains();
  const GainTransform tf(env, g0);
  const double zero[3] = {0.0, 0.0, 0.0};
  EXPECT_EQ(tf.Apply(zero, nullptr), g0);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0.0, 30.0);
  for (int i = 0; i < 2000; ++i) {
    const double z[3] = {n(rng), n(rng), n(rng)};
    EXPECT_TRUE(env.Contains(tf.Apply(z, nullptr)));
  }
  const double big[3] = {1e300, -1e300, 800.0};
  EXPECT_TRUE(env.Contains(tf.Apply(big, nullptr)));
  const double z[3] = {0.3, -0.8, 1.2};
  double d[3];
  tf.Apply(z, d);
  for (int j = 0; j < 3; ++j) {
    double zp[3] = {z[0], z[1], z[2]}, zm[3] = {z[0], z[1], z[2]};
    zp[j] += 1e-6;
    zm[j] -= 1e-6;
    const Gains gp = tf.Apply(zp, nullptr), gm = tf.Apply(zm, nullptr);
    const double fd[3] = {(gp.kp - gm.kp) / 2e-6, (gp.ki - gm.ki) / 2e-6, (gp.kff - gm.kff) / 2e-6};
    EXPECT_NEAR(d[j], fd[j], 1e-7 * std::abs(d[j]) + 1e-12);
    EXPECT_GT(d[j], 0.0);
  }
  EXPECT_THROW(GainTransform(env, Gains{env.kp_max, g0.ki, g0.kff}), std::invalid_argument);
}

TEST(PinnConfig, ValidateNamesTheBadField) {
  PinnConfig c;
  EXPECT_EQ(c.Validate(), "");
  c.learning_rate = -1.0;
  EXPECT_NE(c.Validate().find("learning_rate"), std::string::npos);
  EXPECT_THROW(PinnTuner{c}, std::invalid_argument);
  c = PinnConfig{};
  c.horizon_steps = 0;
  EXPECT_NE(c.Validate().find("horizon_steps"), std::string::npos);
  c = PinnConfig{};
  c.center.kp = 10.0;
  EXPECT_NE(c.Validate().find("center"), std::string::npos);
}

TEST(PinnConfig, RolloutLagsDefaultOnAndRangeChecked) {
  const PinnConfig d;
  EXPECT_EQ(d.rollout_valve_tau_s, 3.0);
  EXPECT_EQ(d.rollout_sensor_tau_s, 5.0);
  for (double tau : {0.0, 0.5, 600.0}) {
    PinnConfig c;
    c.rollout_valve_tau_s = tau;
    c.rollout_sensor_tau_s = tau;
    EXPECT_EQ(c.Validate(), "") << tau;
  }
  for (double tau : {-1e-9, 600.1, kNaN, std::numeric_limits<double>::infinity()}) {
    PinnConfig c;
    c.rollout_valve_tau_s = tau;
    EXPECT_NE(c.Validate().find("rollout_valve_tau_s"), std::string::npos) << tau;
    EXPECT_THROW(PinnTuner{c}, std::invalid_argument);
    c = PinnConfig{};
    c.rollout_sensor_tau_s = tau;
    EXPECT_NE(c.Validate().find("rollout_sensor_tau_s"), std::string::npos) << tau;
  }
}

// ---------------------------------------------------------------- proposals

TEST(PinnTuner, FirstProposalEqualsBaselineExactly) {
  for (double e : {-7.0, 0.0, 3.0}) {
    PinnTuner t;
    Observation o = Nominal();
    o.e_c = e;
    o.y_c = o.r_c - e;
    o.t_gt_c = 545.0 + e;
    EXPECT_EQ(t.Propose(o), BaselinePiGains());
    EXPECT_EQ(t.health(), TunerHealth::kOk);
  }
}

TEST(PinnTuner, FrozenNetworkNeverChangesAndAlwaysProposesBaseline) {
  PinnConfig c;
  c.learning_enabled = false;
  PinnTuner t(c);
  const Mlp::Vector p0 = t.network().params();
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0.0, 3.0);
  for (int k = 1; k <= 50; ++k) {
    Observation o = Nominal(k);
    o.y_c += n(rng);
    o.e_c = o.r_c - o.y_c;
    EXPECT_EQ(t.Propose(o), BaselinePiGains());
  }
  EXPECT_EQ(t.network().params(), p0);
  EXPECT_EQ(t.stats().updates, 0);
}

TEST(PinnTuner, ProposalsStayFiniteAndInsideEnvelopeUnderGarbage) {
  PinnTuner t;
  std::mt19937_64 rng(123);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  auto garbage = [&](double typical, double spread) {
    const double p = u01(rng);
    if (p < 0.03) return kNaN;
    if (p < 0.05) return std::numeric_limits<double>::infinity() * (u01(rng) < 0.5 ? -1 : 1);
    if (p < 0.10) return n(rng) * 1e6;
    return typical + spread * n(rng);
  };
  for (int k = 1; k <= 3000; ++k) {
    Observation o;
    o.t_s = k;
    o.dt_s = u01(rng) < 0.02 ? -1.0 : 1.0;
    o.r_c = garbage(515.0, 2.0);
    o.y_c = garbage(515.0, 20.0);
    o.e_c = u01(rng) < 0.5 ? o.r_c - o.y_c : garbage(0.0, 30.0);
    o.x2_c = garbage(490.0, 20.0);
    o.t_in_c = garbage(495.0, 10.0);
    o.t_gt_c = garbage(545.0, 30.0);
    o.steam_flow_kg_s = garbage(65.0, 10.0);
    o.u_applied_kg_s = garbage(1.0, 1.0);
    o.leak_estimate_kg_s = garbage(0.2, 0.5);
    o.leak_sigma_kg_s = garbage(0.05, 0.1);
    o.valid = u01(rng) < 0.9;
    const Gains g = t.Propose(o);
    ASSERT_TRUE(g.finite()) << "step " << k;
    ASSERT_TRUE(t.config().envelope.Contains(g)) << "step " << k << ": " << t.config().envelope.Violation(g);
    ASSERT_NE(t.health(), TunerHealth::kFailed);
  }
  EXPECT_TRUE(t.network().ParamsFinite());
  EXPECT_TRUE(std::isfinite(t.leak_learned_kg_s()));
  EXPECT_GE(t.leak_learned_kg_s(), 0.0);
  EXPECT_GT(t.stats().updates, 0);
  EXPECT_GT(t.stats().skipped_invalid, 0);
}

TEST(PinnTuner, InvalidObservationSkipsLearning) {
  PinnTuner t;
  t.Propose(Nominal(1.0));
  const Mlp::Vector p = t.network().params();
  for (int k = 2; k < 10; ++k) {
    Observation o = Nominal(k);
    o.y_c += 3.0;
    o.e_c -= 3.0;
    o.valid = false;
    t.Propose(o);
  }
  EXPECT_EQ(t.network().params(), p);
  EXPECT_EQ(t.stats().updates, 0);
  EXPECT_EQ(t.stats().skipped_invalid, 8);
}

// Runs the tuner on a short closed loop so that its parameters have moved
// off the initialisation (every layer then receives gradient).
PinnTuner Trained(PinnConfig c = {}) {
  PinnTuner t(c);
  RunLeakLoop(t, 5, 1150.0);
  return t;
}

TEST(PinnTuner, NaNInNetworkRestoresCheckpointAndReportsDegraded) {
  PinnConfig c;
  c.checkpoint_interval_steps = 10;
  c.degraded_hold_steps = 5;
  PinnTuner t(c);
  for (int k = 1; k <= 25; ++k) {
    Observation o = Nominal(k);
    o.y_c = 516.0 + 0.1 * k;
    o.e_c = o.r_c - o.y_c;
    t.Propose(o);
  }
  ASSERT_EQ(t.health(), TunerHealth::kOk);
  // Find the checkpoint: it is what Restore brings back; record the params
  // before the injection to show they were replaced, not kept.
  const Mlp::Vector before = t.network().params();
  t.mutable_network().weight(2)(3, 4) = kNaN;
  const Gains g = t.Propose(Nominal(26));
  EXPECT_TRUE(g.finite());
  EXPECT_TRUE(t.config().envelope.Contains(g));
  EXPECT_EQ(t.health(), TunerHealth::kDegraded);
  EXPECT_NE(t.health_detail().find("restored"), std::string::npos) << t.health_detail();
  EXPECT_EQ(t.stats().restores, 1);
  EXPECT_TRUE(t.network().ParamsFinite());
  EXPECT_NE(t.network().params(), before);  // the checkpoint (step 21) predates the last updates
  for (int k = 27; k <= 32; ++k) t.Propose(Nominal(k));
  EXPECT_EQ(t.health(), TunerHealth::kOk);
}

TEST(PinnTuner, RestoreBringsBackTheCheckpointExactly) {
  PinnConfig c;
  c.learning_enabled = false;  // the checkpoint is then the initial network
  PinnTuner t(c);
  const Mlp::Vector p0 = t.network().params();
  t.Propose(Nominal(1));
  t.mutable_network().bias(0)(7) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(t.Propose(Nominal(2)), BaselinePiGains());
  EXPECT_EQ(t.network().params(), p0);
  EXPECT_EQ(t.health(), TunerHealth::kDegraded);
}

TEST(PinnTuner, ExplodingGradientSkipsUpdateAndKeepsParameters) {
  PinnConfig c;
  c.max_grad_norm = 1e-9;
  PinnTuner t(c);
  const Mlp::Vector p0 = t.network().params();
  for (int k = 1; k <= 20; ++k) {
    Observation o = Nominal(k);
    o.y_c = 517.0;
    o.e_c = -2.0;
    t.Propose(o);
  }
  EXPECT_EQ(t.network().params(), p0);
  EXPECT_EQ(t.stats().updates, 0);
  EXPECT_EQ(t.stats().skipped_faults, 19);
  EXPECT_EQ(t.health(), TunerHealth::kDegraded);
  EXPECT_NE(t.health_detail().find("exploding gradient"), std::string::npos) << t.health_detail();
}

TEST(PinnTuner, AdamAndClippingOptionsLearnAndStayInEnvelope) {
  PinnConfig c;
  c.optimizer = PinnOptimizer::kAdam;
  c.learning_rate = 1e-3;
  c.clip_grad_norm = 1.0;
  PinnTuner t(c);
  const Mlp::Vector p0 = t.network().params();
  const LoopTrace tr = RunLeakLoop(t, 42, 1600.0);
  ASSERT_TRUE(tr.ok);
  EXPECT_GT((t.network().params() - p0).norm(), 0.0);
  EXPECT_NEAR(t.leak_learned_kg_s(), 0.25, 0.05);
  EXPECT_EQ(t.stats().skipped_faults, 0);
}

// ---------------------------------------------------------------- gradients

PinnStepData SampleStep() {
  PinnStepData d;
  d.r_c = 515.0;
  d.y_c = 513.6;
  d.x2_c = 489.0;
  d.t_in_c = 496.0;
  d.t_gt_c = 541.0;
  d.steam_flow_kg_s = 65.2;
  d.e_c = 1.4;
  d.de_c = 0.05;
  d.dt_gt_c = 0.11;
  d.dt_s = 1.0;
  d.u_applied_kg_s = 1.0;
  d.t_gt_rate_c_s = 0.1;
  d.t_in_rate_c_s = 0.01;
  d.dx1_c_s = -0.01;
  d.dx2_c_s = -0.05;
  d.x1_mid_c = 513.7;
  d.x2_mid_c = 489.1;
  d.t_in_mid_c = 496.0;
  d.t_gt_mid_c = 540.9;
  d.flow_mid_kg_s = 65.1;
  d.u_mid_kg_s = 0.98;
  d.leak_estimate_kg_s = 0.2;
  d.leak_sigma_kg_s = 0.05;
  return d;
}

TEST(PinnObjective, GradientsMatchFiniteDifferences) {
  const PinnConfig c;  // default: both rollout lags on
  ASSERT_GT(c.rollout_valve_tau_s, 0.0);
  ASSERT_GT(c.rollout_sensor_tau_s, 0.0);
  const PinnObjective obj(c);
  const PinnStepData d = SampleStep();
  const Gains g{0.2, 2.0e-3, 0.025};
  const double f = 0.15;
  const PinnLossResult r = obj.Evaluate(d, g, f);
  ASSERT_GT(r.data, 0.0);
  ASSERT_GT(r.physics, 0.0);
  ASSERT_GT(r.leak, 0.0);
  auto total = [&](Gains gg, double ff) { return obj.Evaluate(d, gg, ff).total; };
  const double steps[3] = {1e-6, 1e-8, 1e-7};
  for (int j = 0; j < 3; ++j) {
    Gains gp = g, gm = g;
    double* pp = j == 0 ? &gp.kp : j == 1 ? &gp.ki : &gp.kff;
    double* pm = j == 0 ? &gm.kp : j == 1 ? &gm.ki : &gm.kff;
    *pp += steps[j];
    *pm -= steps[j];
    const double fd = (total(gp, f) - total(gm, f)) / (2 * steps[j]);
    EXPECT_NEAR(r.dtotal_dgains[j], fd, 1e-6 * std::abs(fd) + 1e-9) << "gain " << j;
  }
  const double hf = 1e-7;
  const double fd_f = (total(g, f + hf) - total(g, f - hf)) / (2 * hf);
  EXPECT_NEAR(r.ddata_df + r.dphys_df, fd_f, 1e-6 * std::abs(fd_f) + 1e-9);
  // L_physics and L_leak do not depend on the gains; L_data does.
  Gains g2 = g;
  g2.ki *= 1.5;
  const PinnLossResult r2 = obj.Evaluate(d, g2, f);
  EXPECT_EQ(r2.physics, r.physics);
  EXPECT_EQ(r2.leak, r.leak);
  EXPECT_NE(r2.data, r.data);
}

// ---------------------------------------------------------------- rollout lags

PinnConfig WithLags(double valve_tau_s, double sensor_tau_s) {
  PinnConfig c;
  c.rollout_valve_tau_s = valve_tau_s;
  c.rollout_sensor_tau_s = sensor_tau_s;
  return c;
}

// A cold outlet (6.4 degC under the setpoint) with the valve well open: the
// law closes it and the rollout's command sits at u_min for a few steps, then
// comes off the limit (asserted through saturated_steps below).
PinnStepData SaturatingStep() {
  PinnStepData d = SampleStep();
  d.y_c = 508.6;
  d.e_c = d.r_c - d.y_c;
  d.u_applied_kg_s = 1.6;
  d.bias1_c_s = 2.0e-3;  // the offset-free terms enter too
  d.bias2_c_s = -1.0e-2;
  return d;
}

// Part load: steam flow 30 kg/s in the steady state of the reduced model at
// x1 = r = 515 degC (T_gt 530, T_in 495 degC), with the applied spray
// `spray_offset_kg_s` above its steady value, no trends; the physics residual
// is taken at that steady state.
PinnStepData PartLoadStep(double spray_offset_kg_s) {
  const plant::ReducedModel model(plant::ReducedModelParams{});
  plant::ReducedInputs in;
  in.steam_flow_kg_s = 30.0;
  in.t_gt_c = 530.0;
  in.t_in_c = 495.0;
  in.spray_kg_s = model.SteadySprayFor(515.0, in);
  const plant::ReducedState x = model.SteadyState(in);
  PinnStepData d;
  d.r_c = 515.0;
  d.y_c = x.x1_c;
  d.x2_c = x.x2_c;
  d.t_in_c = in.t_in_c;
  d.t_gt_c = in.t_gt_c;
  d.steam_flow_kg_s = in.steam_flow_kg_s;
  d.e_c = d.r_c - d.y_c;
  d.dt_s = 1.0;
  d.u_applied_kg_s = in.spray_kg_s + spray_offset_kg_s;
  d.x1_mid_c = x.x1_c;
  d.x2_mid_c = x.x2_c;
  d.t_in_mid_c = in.t_in_c;
  d.t_gt_mid_c = in.t_gt_c;
  d.flow_mid_kg_s = in.steam_flow_kg_s;
  d.u_mid_kg_s = in.spray_kg_s;
  return d;
}

// Central differences of L_total in each gain and in f, and of L_data in f,
// against the adjoint. Steps as in GradientsMatchFiniteDifferences.
void ExpectGradientsMatchFd(const PinnObjective& obj, const PinnStepData& d, const Gains& g, double f,
                            const std::string& what) {
  const PinnLossResult r = obj.Evaluate(d, g, f);
  auto eval = [&](Gains gg, double ff) { return obj.Evaluate(d, gg, ff); };
  const double steps[3] = {1e-6, 1e-8, 1e-7};
  for (int j = 0; j < 3; ++j) {
    Gains gp = g, gm = g;
    double* pp = j == 0 ? &gp.kp : j == 1 ? &gp.ki : &gp.kff;
    double* pm = j == 0 ? &gm.kp : j == 1 ? &gm.ki : &gm.kff;
    *pp += steps[j];
    *pm -= steps[j];
    const double fd = (eval(gp, f).total - eval(gm, f).total) / (2 * steps[j]);
    EXPECT_NEAR(r.dtotal_dgains[j], fd, 1e-6 * std::abs(fd) + 1e-9) << what << ", gain " << j;
  }
  const double hf = 1e-7;
  const PinnLossResult rp = eval(g, f + hf), rm = eval(g, f - hf);
  const double fd_total = (rp.total - rm.total) / (2 * hf);
  const double fd_data = (rp.data - rm.data) / (2 * hf);
  EXPECT_NEAR(r.ddata_df + r.dphys_df, fd_total, 1e-6 * std::abs(fd_total) + 1e-9) << what << ", f (total)";
  EXPECT_NEAR(r.ddata_df, fd_data, 1e-6 * std::abs(fd_data) + 1e-9) << what << ", f (data)";
}

// Every lag combination (both on at the defaults, each alone, none, and both
// slower than the defaults), in three situations: mid load with trends (the
// sample step), a rollout that saturates for some of its steps, and part load;
// f_learn nonzero in all of them.
TEST(PinnObjective, LaggedRolloutGradientsMatchFiniteDifferences) {
  struct Lags {
    double valve_tau_s, sensor_tau_s;
  };
  const Lags lags[] = {{3.0, 5.0}, {3.0, 0.0}, {0.0, 5.0}, {0.0, 0.0}, {12.0, 10.0}};
  for (const Lags& l : lags) {
    const PinnObjective obj(WithLags(l.valve_tau_s, l.sensor_tau_s));
    const std::string tag = "valve tau " + std::to_string(l.valve_tau_s) + " s, sensor tau " +
                            std::to_string(l.sensor_tau_s) + " s";
    ExpectGradientsMatchFd(obj, SampleStep(), Gains{0.2, 2.0e-3, 0.025}, 0.15, tag + ", sample step");

    const PinnStepData sat = SaturatingStep();
    const Gains gs{0.4, 2.0e-3, 0.025};
    const PinnLossResult rs = obj.Evaluate(sat, gs, 0.15);
    EXPECT_GT(rs.u0_kg_s, 0.0) << tag << ": u_0 is free, so the clamped commands are rollout steps";
    EXPECT_GT(rs.saturated_steps, 0) << tag;
    EXPECT_LT(rs.saturated_steps, 12) << tag << ": the command must come off the limit";
    ExpectGradientsMatchFd(obj, sat, gs, 0.15, tag + ", saturating step");

    PinnStepData part_load = PartLoadStep(0.1);
    part_load.t_gt_rate_c_s = -0.05;  // a falling exhaust, so that Kff's gradient is not zero
    part_load.dt_gt_c = -0.05;
    ExpectGradientsMatchFd(obj, part_load, Gains{0.5, 3.0e-3, 0.02}, 0.3, tag + ", part load");
  }
}

// The rollout as it was before the lags existed (valve flow = command, the
// law on x1), written out here with the same operations in the same order:
// L_data, its gradients and the diagnostics. It is the reference that
// tau_v = tau_m = 0 must reproduce bit for bit.
struct LagFreeReference {
  double data{0.0}, dgains[3]{0.0, 0.0, 0.0}, ddata_df{0.0}, u0_kg_s{0.0}, x1_end_c{0.0};
};

LagFreeReference LagFreeRollout(const PinnConfig& c, const PinnStepData& d, const Gains& g, double f) {
  const plant::ReducedModel model(c.model);
  const int n = c.horizon_steps;
  const double h = c.horizon_step_s, r = d.r_c;
  const double umin = c.law.u_min_kg_s, umax = c.law.u_max_kg_s;
  const double inv_n_s2 = 1.0 / (n * c.data_scale_c * c.data_scale_c);
  std::vector<double> x1(n + 1), x2(n + 1), u(n + 1);
  std::vector<bool> unclamped(n + 1);
  std::vector<plant::ReducedJacobian> jac(n + 1);
  LagFreeReference out;
  const double u0 = d.u_applied_kg_s + g.kff * d.dt_gt_c - g.kp * d.de_c - g.ki * d.e_c * d.dt_s;
  unclamped[0] = u0 >= umin && u0 <= umax;
  u[0] = std::clamp(u0, umin, umax);
  x1[0] = d.y_c;
  x2[0] = d.x2_c;
  out.u0_kg_s = u[0];
  for (int j = 0; j < n; ++j) {
    plant::ReducedInputs in;
    in.spray_kg_s = u[j] + f;
    in.steam_flow_kg_s = d.steam_flow_kg_s;
    in.t_gt_c = d.t_gt_c + j * h * d.t_gt_rate_c_s;
    in.t_in_c = d.t_in_c + j * h * d.t_in_rate_c_s;
    in.dt_in_dt_c_s = d.t_in_rate_c_s;
    const plant::ReducedState dx = model.Derivatives({x1[j], x2[j]}, in);
    jac[j] = model.Jacobian({x1[j], x2[j]}, in);
    x1[j + 1] = x1[j] + h * (dx.x1_c + d.bias1_c_s);
    x2[j + 1] = x2[j] + h * (dx.x2_c + d.bias2_c_s);
    const double e = r - x1[j + 1];
    out.data += 0.5 * e * e * inv_n_s2;
    if (j + 1 < n) {
      const double ut = u[j] + g.kff * h * d.t_gt_rate_c_s + g.kp * (x1[j + 1] - x1[j]) - g.ki * h * e;
      unclamped[j + 1] = ut >= umin && ut <= umax;
      u[j + 1] = std::clamp(ut, umin, umax);
    }
  }
  out.x1_end_c = x1[n];
  double a1 = 0.0, a2 = 0.0, au = 0.0, gkp = 0.0, gki = 0.0, gkff = 0.0, gf = 0.0;
  for (int j = n - 1; j >= 0; --j) {
    a1 += -(r - x1[j + 1]) * inv_n_s2;
    double au_law = 0.0, a1_law = 0.0;
    if (j + 1 < n) {
      const double at = unclamped[j + 1] ? au : 0.0;
      a1 += at * (g.kp + g.ki * h);
      au_law = at;
      a1_law = -g.kp * at;
      gkff += at * h * d.t_gt_rate_c_s;
      gkp += at * (x1[j + 1] - x1[j]);
      gki += at * (-h * (r - x1[j + 1]));
    }
    const plant::ReducedJacobian& jc = jac[j];
    const double as = a1 * h * jc.df1_ds + a2 * h * jc.df2_ds;
    const double na1 = a1 * (1.0 + h * jc.df1_dx1) + a2 * h * jc.df2_dx1 + a1_law;
    const double na2 = a1 * h * jc.df1_dx2 + a2 * (1.0 + h * jc.df2_dx2);
    gf += as;
    a1 = na1;
    a2 = na2;
    au = au_law + as;
  }
  const double at0 = unclamped[0] ? au : 0.0;
  out.dgains[0] = gkp + at0 * (-d.de_c);
  out.dgains[1] = gki + at0 * (-d.e_c * d.dt_s);
  out.dgains[2] = gkff + at0 * d.dt_gt_c;
  out.ddata_df = gf;
  return out;
}

TEST(PinnObjective, ZeroLagsReproduceTheLagFreeRolloutBitForBit) {
  const PinnConfig c = WithLags(0.0, 0.0);
  const PinnObjective obj(c);
  PinnStepData trending = SampleStep();
  trending.bias1_c_s = 1.5e-3;
  trending.bias2_c_s = -4.0e-3;
  const PinnStepData steps[] = {SampleStep(), trending, SaturatingStep(), PartLoadStep(0.1)};
  const Gains gains[] = {{0.2, 2.0e-3, 0.025}, {0.5, 3.0e-3, 0.01}, {0.124, 1.26e-3, 0.02}, {0.4, 2.0e-3, 0.025}};
  int saturating = 0;
  for (const PinnStepData& d : steps) {
    for (const Gains& g : gains) {
      for (double f : {0.0, 0.15, 0.6}) {
        const PinnLossResult r = obj.Evaluate(d, g, f);
        const LagFreeReference ref = LagFreeRollout(c, d, g, f);
        EXPECT_EQ(r.data, ref.data);
        EXPECT_EQ(r.total, ref.data + c.mu * r.physics + c.leak_prior_weight * r.leak);
        for (int j = 0; j < 3; ++j) EXPECT_EQ(r.dtotal_dgains[j], ref.dgains[j]) << "gain " << j;
        EXPECT_EQ(r.ddata_df, ref.ddata_df);
        EXPECT_EQ(r.u0_kg_s, ref.u0_kg_s);
        EXPECT_EQ(r.x1_end_c, ref.x1_end_c);
        if (r.saturated_steps > 0) ++saturating;
      }
    }
  }
  EXPECT_GT(saturating, 0);  // the clamp's branch is compared too
}

// x1_1 .. x1_n predicted by the rollout: the rollout over k steps is the first
// k steps of any longer one, so x1_k is x1_end_c of a k-step rollout.
std::vector<double> PredictedOutlet(PinnConfig c, const PinnStepData& d, const Gains& g, double f, int n) {
  std::vector<double> x1;
  for (int k = 1; k <= n; ++k) {
    c.horizon_steps = k;
    x1.push_back(PinnObjective(c).Evaluate(d, g, f).x1_end_c);
  }
  return x1;
}

// Why the lags matter. Part load (steam 30 kg/s), steady at r = 515 degC but
// with the spray 0.1 kg/s above its steady value, gains at the envelope
// corner the learner drifts to (kp 0.5, ki 3e-3). The steady gain of x1 in
// the spray is about twice that at full load (~-30 vs ~-15 degC per kg/s),
// so these gains leave the loop little phase margin, and the valve (3 s) and
// thermocouple (5 s) lags take most of what is left. Measured:
//  - over the tuner's own horizon (24 x 5 s) the lag-aware rollout predicts a
//    deeper dip (min x1 - r = -0.311 vs -0.244 degC) and a larger loss
//    (L_data 2.166 vs 1.451, x1.49);
//  - over 300 s it overshoots the setpoint (max x1 - r = +0.107 degC, the
//    lag-free prediction never reaches r: max -0.006 degC, its first step)
//    and dL_data/dKi changes sign (+29.2 with the lags, -133.0 without):
//    with the lags, more integral action makes the prediction worse;
//  - over 1000 s the lagged loop still rings, with a period of ~150 s (max
//    |x1 - r| over the last 150 s 0.098 degC), while the lag-free one has
//    settled (0.0014 degC).
TEST(PinnObjective, LagsMakeThePartLoadLoopRingAtTheEnvelopeCorner) {
  const PinnStepData d = PartLoadStep(0.1);
  const Gains g{0.5, 3.0e-3, 0.02};
  const PinnConfig lagged = WithLags(3.0, 5.0), lag_free = WithLags(0.0, 0.0);
  ASSERT_NEAR(d.u_applied_kg_s, 1.647, 1e-3);  // steady spray 1.547 kg/s at 30 kg/s steam, + 0.1

  const PinnLossResult rl = PinnObjective(lagged).Evaluate(d, g, 0.0);
  const PinnLossResult r0 = PinnObjective(lag_free).Evaluate(d, g, 0.0);
  RecordProperty("data_lagged", std::to_string(rl.data));
  RecordProperty("data_lag_free", std::to_string(r0.data));
  EXPECT_GT(rl.data, 1.3 * r0.data) << rl.data << " vs " << r0.data;

  // x1 - r over 200 steps (1000 s); the first 24 are the default horizon.
  auto error_trace = [&](const PinnConfig& c) {
    std::vector<double> x1 = PredictedOutlet(c, d, g, 0.0, 200);
    for (double& v : x1) v -= d.r_c;
    return x1;
  };
  const std::vector<double> el = error_trace(lagged), en = error_trace(lag_free);
  auto min_of = [](const std::vector<double>& v, int from, int to) {
    return *std::min_element(v.begin() + from, v.begin() + to);
  };
  auto max_of = [](const std::vector<double>& v, int from, int to) {
    return *std::max_element(v.begin() + from, v.begin() + to);
  };
  auto max_abs_of = [&](const std::vector<double>& v, int from, int to) {
    return std::max(max_of(v, from, to), -min_of(v, from, to));
  };
  RecordProperty("dip_lagged_c", std::to_string(min_of(el, 0, 24)));
  RecordProperty("dip_lag_free_c", std::to_string(min_of(en, 0, 24)));
  EXPECT_LT(min_of(el, 0, 24), min_of(en, 0, 24) - 0.05);

  RecordProperty("overshoot_lagged_c", std::to_string(max_of(el, 0, 60)));
  RecordProperty("overshoot_lag_free_c", std::to_string(max_of(en, 0, 60)));
  EXPECT_GT(max_of(el, 0, 60), 0.05);
  EXPECT_LT(max_of(en, 0, 60), 0.0);
  PinnConfig long_lagged = lagged, long_lag_free = lag_free;
  long_lagged.horizon_steps = long_lag_free.horizon_steps = 60;  // 300 s
  const double dki_lagged = PinnObjective(long_lagged).Evaluate(d, g, 0.0).dtotal_dgains[1];
  const double dki_lag_free = PinnObjective(long_lag_free).Evaluate(d, g, 0.0).dtotal_dgains[1];
  RecordProperty("dki_lagged_300s", std::to_string(dki_lagged));
  RecordProperty("dki_lag_free_300s", std::to_string(dki_lag_free));
  EXPECT_GT(dki_lagged, 0.0);
  EXPECT_LT(dki_lag_free, 0.0);

  RecordProperty("ringing_lagged_c", std::to_string(max_abs_of(el, 170, 200)));
  RecordProperty("ringing_lag_free_c", std::to_string(max_abs_of(en, 170, 200)));
  EXPECT_GT(max_abs_of(el, 170, 200), 0.05);
  EXPECT_LT(max_abs_of(en, 170, 200), 0.01);
}

// The full online gradient, network and physics terms together: L_total as a
// function of every trained parameter (network weights and f_learn) at a
// state reached by online learning, against central differences. The output
// layer starts at 0.1 x PyTorch's scale so that every layer's gradient stands
// well above the loss's round-off (~1e-11: x1 ~ 515 degC through 24 steps);
// h = 1e-3 keeps the difference quotient above it, truncation ~1e-5 relative.
// ---------------------------------------------------------------- physics residual at the command

PinnConfig CommandResidual(PinnConfig c = {}) {
  c.physics_residual = PinnPhysicsResidual::kCommand;
  return c;
}

// Central differences of L_data and of mu L_physics in each gain, each
// against its part of the adjoint (dtotal_dgains - dphys_dgains, and
// dphys_dgains), and of L_total against dtotal_dgains with the tolerance on
// the two parts' sizes (they can nearly cancel: the total is then a small
// difference of two well-checked numbers, whose differences carry the parts'
// round-off); f as in ExpectGradientsMatchFd. Steps as in
// GradientsMatchFiniteDifferences.
void ExpectCommandGradientsMatchFd(const PinnObjective& obj, const PinnConfig& c, const PinnStepData& d,
                                   const Gains& g, double f, const std::string& what) {
  const PinnLossResult r = obj.Evaluate(d, g, f);
  const double steps[3] = {1e-6, 1e-8, 1e-7};
  for (int j = 0; j < 3; ++j) {
    Gains gp = g, gm = g;
    double* pp = j == 0 ? &gp.kp : j == 1 ? &gp.ki : &gp.kff;
    double* pm = j == 0 ? &gm.kp : j == 1 ? &gm.ki : &gm.kff;
    *pp += steps[j];
    *pm -= steps[j];
    const PinnLossResult lp = obj.Evaluate(d, gp, f), lm = obj.Evaluate(d, gm, f);
    const double fd_data = (lp.data - lm.data) / (2 * steps[j]);
    const double fd_phys = c.mu * (lp.physics - lm.physics) / (2 * steps[j]);
    const double fd_total = (lp.total - lm.total) / (2 * steps[j]);
    EXPECT_NEAR(r.dtotal_dgains[j] - r.dphys_dgains[j], fd_data, 1e-6 * std::abs(fd_data) + 1e-9)
        << what << ", L_data, gain " << j;
    EXPECT_NEAR(r.dphys_dgains[j], fd_phys, 1e-6 * std::abs(fd_phys) + 1e-9) << what << ", L_physics, gain " << j;
    EXPECT_NEAR(r.dtotal_dgains[j], fd_total, 1e-6 * (std::abs(fd_data) + std::abs(fd_phys)) + 1e-9)
        << what << ", L_total, gain " << j;
  }
  const double hf = 1e-7;
  const PinnLossResult rp = obj.Evaluate(d, g, f + hf), rm = obj.Evaluate(d, g, f - hf);
  const double fd_total = (rp.total - rm.total) / (2 * hf);
  const double fd_data = (rp.data - rm.data) / (2 * hf);
  EXPECT_NEAR(r.ddata_df + r.dphys_df, fd_total, 1e-6 * std::abs(fd_total) + 1e-9) << what << ", f (total)";
  EXPECT_NEAR(r.ddata_df, fd_data, 1e-6 * std::abs(fd_data) + 1e-9) << what << ", f (data)";
}

// The residual at u_theta = u_0(g): dL_phys/dg = dL_phys/ds du_0/dg with
// du_0/d(kp, ki, kff) = (-de, -e dt, dT_gt) off the valve's limits, and 0 at
// them. Checked against central differences in three situations (the sample
// step with trends, the saturating rollout, part load), every lag setting of
// the lagged-rollout check, mu = 1 and mu = 3.
TEST(PinnObjective, CommandResidualGradientsMatchFiniteDifferences) {
  const PinnStepData sat = SaturatingStep();
  PinnStepData part = PartLoadStep(0.1);
  part.e_c = -0.4;  // the law's error and increments, so that u_0 moves with every gain
  part.y_c = part.r_c - part.e_c;
  part.de_c = -0.03;
  part.dt_gt_c = 0.08;
  part.dx1_c_s = 0.004;
  part.dx2_c_s = -0.02;
  for (double mu : {1.0, 3.0})
    for (const auto& [valve_tau_s, sensor_tau_s] : {std::pair{3.0, 5.0}, std::pair{0.0, 0.0}, std::pair{12.0, 10.0}}) {
      PinnConfig c = CommandResidual(WithLags(valve_tau_s, sensor_tau_s));
      c.mu = mu;
      const PinnObjective obj(c);
      const std::string tag = "mu " + std::to_string(mu) + ", lags " + std::to_string(valve_tau_s) + "/" +
                              std::to_string(sensor_tau_s) + " s";
      const Gains g{0.2, 2.0e-3, 0.025};
      for (const auto& [d, what] : {std::pair{SampleStep(), "sample step"}, std::pair{sat, "saturating rollout"},
                                    std::pair{part, "part load"}}) {
        const PinnLossResult r = obj.Evaluate(d, g, 0.15);
        ASSERT_GT(r.physics, 0.0) << tag << ", " << what;
        for (int j = 0; j < 3; ++j) EXPECT_NE(r.dphys_dgains[j], 0.0) << tag << ", " << what << ", gain " << j;
        ExpectCommandGradientsMatchFd(obj, c, d, g, 0.15, tag + ", " + what);
      }
    }
  // At the applied spray the same losses give the gains nothing from L_physics.
  const PinnObjective applied{PinnConfig{}};
  const PinnLossResult ra = applied.Evaluate(SampleStep(), Gains{0.2, 2.0e-3, 0.025}, 0.15);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(ra.dphys_dgains[j], 0.0) << j;
}

// A clamped u_0 (valve shut, outlet cold: the law asks for less than
// nothing) leaves L_physics independent of the gains: du_0/dg = 0 there, so
// its gradient is exactly 0 and the loss does not move with them.
TEST(PinnObjective, CommandResidualGivesNoGainGradientWhileTheCommandIsClamped) {
  const PinnObjective obj(CommandResidual());
  PinnStepData d = SampleStep();
  d.u_applied_kg_s = 0.0;
  d.u_mid_kg_s = 0.01;
  d.e_c = 3.0;  // cold: the law closes further
  d.y_c = d.r_c - d.e_c;
  const Gains g{0.2, 2.0e-3, 0.025};
  const PinnLossResult r = obj.Evaluate(d, g, 0.1);
  ASSERT_EQ(r.u0_kg_s, 0.0);
  ASSERT_GT(r.physics, 0.0);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(r.dphys_dgains[j], 0.0) << j;
  Gains g2 = g;
  g2.ki *= 1.5;
  g2.kp *= 1.2;
  EXPECT_EQ(obj.Evaluate(d, g2, 0.1).physics, r.physics);
  // ... and off the limit the residual is that of the applied spray shifted by
  // the command's increment: with u_0 = u_applied it equals kApplied's.
  PinnStepData still = SampleStep();
  still.de_c = 0.0;
  still.e_c = 0.0;
  still.y_c = still.r_c;
  still.dt_gt_c = 0.0;
  const PinnObjective applied{PinnConfig{}};
  EXPECT_EQ(obj.Evaluate(still, g, 0.1).physics, applied.Evaluate(still, g, 0.1).physics);
  EXPECT_EQ(obj.Evaluate(still, g, 0.1).dphys_df, applied.Evaluate(still, g, 0.1).dphys_df);
}

// The whole online gradient with the residual at the command, through the
// network: L_total in 30 parameters over all five layers and in f_learn, at a
// state reached by online learning with kCommand (central differences, as in
// FullOnlineGradientMatchesFiniteDifferences below); and the part of the
// weights' gradient that comes from L_physics alone is nonzero and matches
// the differences of mu L_physics, where the default's is exactly zero.
TEST(PinnTuner, CommandResidualOnlineGradientReachesTheWeightsAndMatchesFiniteDifferences) {
  PinnConfig c = CommandResidual();
  c.output_init_scale = 0.1;
  PinnTuner t(c);
  RunLeakLoop(t, 5, 1150.0);
  const PinnStepData d = t.last_step_data();
  const PinnObjective& obj = t.objective();
  const GainTransform& tf = t.transform();
  const Eigen::Vector3d n = obj.NetworkInput(d.e_c, d.y_c, d.t_gt_c);
  const double f0 = t.leak_learned_kg_s();
  ASSERT_GT(f0, 0.1);
  auto losses = [&](Mlp& net, double f) {
    const Mlp::Vector& z = net.Forward(n);
    return obj.Evaluate(d, tf.Apply(z.data(), nullptr), f);
  };
  Mlp net = t.network();
  const Mlp::Vector& z = net.Forward(n);
  double dg[3];
  const Gains g = tf.Apply(z.data(), dg);
  const PinnLossResult r = obj.Evaluate(d, g, f0);
  ASSERT_GT(r.physics, 0.0);
  Mlp::Vector up(3), up_phys(3);
  for (int j = 0; j < 3; ++j) {
    up(j) = r.dtotal_dgains[j] * dg[j];
    up_phys(j) = r.dphys_dgains[j] * dg[j];
  }
  net.Backward(up);
  Mlp::Vector grad = Mlp::Vector::Zero(net.num_params());
  net.AddGradientTo(grad);
  Mlp net_phys = t.network();
  net_phys.Forward(n);
  net_phys.Backward(up_phys);
  Mlp::Vector grad_phys = Mlp::Vector::Zero(net.num_params());
  net_phys.AddGradientTo(grad_phys);
  ASSERT_GT(grad_phys.norm(), 1e-6 * grad.norm());
  std::mt19937_64 rng(23);
  int checked = 0;
  double worst = 0.0;
  for (int l = 0; l < net.num_layers(); ++l) {
    const Eigen::Index begin = net.weight_offset(l);
    const Eigen::Index end = l + 1 < net.num_layers() ? net.weight_offset(l + 1) : net.num_params();
    std::uniform_int_distribution<Eigen::Index> pick(begin, end - 1);
    for (int k = 0; k < 6; ++k) {
      const Eigen::Index i = pick(rng);
      Mlp p = t.network();
      const double h = 1e-3;
      p.params()(i) += h;
      const PinnLossResult lp = losses(p, f0);
      p.params()(i) -= 2 * h;
      const PinnLossResult lm = losses(p, f0);
      const double fd = (lp.total - lm.total) / (2 * h);
      const double fd_phys = c.mu * (lp.physics - lm.physics) / (2 * h);
      EXPECT_NEAR(grad(i), fd, 1e-4 * std::abs(fd) + 1e-9) << "layer " << l << " param " << i;
      EXPECT_NEAR(grad_phys(i), fd_phys, 1e-4 * std::abs(fd_phys) + 1e-9) << "layer " << l << " param " << i;
      if (std::abs(fd) > 1e-6) worst = std::max(worst, std::abs(grad(i) - fd) / std::abs(fd));
      ++checked;
    }
  }
  EXPECT_EQ(checked, 30);
  const double hf = 1e-7;
  Mlp p = t.network();
  const double fd_f = (losses(p, f0 + hf).total - losses(p, f0 - hf).total) / (2 * hf);
  EXPECT_NEAR(r.ddata_df + r.dphys_df, fd_f, 1e-5 * std::abs(fd_f) + 1e-8);
  RecordProperty("worst_relative_error", std::to_string(worst));

  // The default, at the same step data and gains: no L_physics part at all.
  const PinnObjective applied{PinnConfig{}};
  const PinnLossResult ra = applied.Evaluate(d, g, f0);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(ra.dphys_dgains[j], 0.0) << j;
}

TEST(PinnTuner, FullOnlineGradientMatchesFiniteDifferences) {
  PinnConfig c;
  c.output_init_scale = 0.1;
  PinnTuner t = Trained(c);
  const PinnStepData d = t.last_step_data();
  const PinnObjective& obj = t.objective();
  const GainTransform& tf = t.transform();
  const Eigen::Vector3d n = obj.NetworkInput(d.e_c, d.y_c, d.t_gt_c);
  const double f0 = t.leak_learned_kg_s();
  ASSERT_GT(f0, 0.1);
  auto total = [&](Mlp& net, double f) {
    const Mlp::Vector& z = net.Forward(n);
    return obj.Evaluate(d, tf.Apply(z.data(), nullptr), f).total;
  };
  Mlp net = t.network();
  const Mlp::Vector& z = net.Forward(n);
  double dg[3];
  const Gains g = tf.Apply(z.data(), dg);
  const PinnLossResult r = obj.Evaluate(d, g, f0);
  ASSERT_GT(r.data, 0.0);
  ASSERT_GT(r.physics, 0.0);
  Mlp::Vector up(3);
  for (int j = 0; j < 3; ++j) up(j) = r.dtotal_dgains[j] * dg[j];
  net.Backward(up);
  Mlp::Vector grad = Mlp::Vector::Zero(net.num_params());
  net.AddGradientTo(grad);
  ASSERT_GT(grad.norm(), 0.0);
  std::mt19937_64 rng(17);
  int checked = 0;
  for (int l = 0; l < net.num_layers(); ++l) {
    const Eigen::Index begin = net.weight_offset(l);
    const Eigen::Index end = l + 1 < net.num_layers() ? net.weight_offset(l + 1) : net.num_params();
    std::uniform_int_distribution<Eigen::Index> pick(begin, end - 1);
    for (int k = 0; k < 6; ++k) {
      const Eigen::Index i = pick(rng);
      Mlp p = t.network();
      const double h = 1e-3;
      p.params()(i) += h;
      const double lp = total(p, f0);
      p.params()(i) -= 2 * h;
      const double lm = total(p, f0);
      const double fd = (lp - lm) / (2 * h);
      EXPECT_NEAR(grad(i), fd, 1e-4 * std::abs(fd) + 1e-9) << "layer " << l << " param " << i;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 30);
  Mlp p = t.network();
  const double hf = 1e-7;
  const double fd_f = (total(p, f0 + hf) - total(p, f0 - hf)) / (2 * hf);
  EXPECT_NEAR(r.ddata_df + r.dphys_df, fd_f, 1e-5 * std::abs(fd_f) + 1e-8);
}

}  // namespace
}  // namespace hrsg::tuners

// ---------------------------------------------------------------- stability projection

namespace hrsg::tuners {
namespace {

/// The reduced plant's steady point at `ms_kg_s` steam, exhaust 520 degC, as
/// the tuner observes it.
Observation SteadyObservation(double ms_kg_s) {
  plant::ReducedPlant p;
  plant::ExogenousInputs in;
  in.t_gt_c = 520.0;
  in.steam_flow_kg_s = ms_kg_s;
  const double u = p.InitializeSteady(0.0, in, 515.0);
  const plant::PlantOutputs out = p.Outputs();
  Observation o;
  o.t_s = 1.0;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.y_c = out.y_c;
  o.e_c = o.r_c - o.y_c;
  o.x2_c = out.x2_c;
  o.t_in_c = out.t_in_c;
  o.t_gt_c = out.t_gt_c;
  o.steam_flow_kg_s = out.steam_flow_kg_s;
  o.u_applied_kg_s = u;
  return o;
}

/// A frozen PINN whose every proposal, before the projection, is `center`.
PinnConfig FrozenAt(const Gains& center) {
  PinnConfig c;
  c.learning_enabled = false;
  c.center = center;
  return c;
}

double MarginAt(const PinnConfig& c, const Observation& o, const Gains& g) {
  LoopAnalyzer a(c.model, c.stability_lags);
  EXPECT_TRUE(a.SetOperatingPoint({o.y_c, o.x2_c, o.t_in_c, o.t_gt_c, o.steam_flow_kg_s, o.u_applied_kg_s}, o.dt_s));
  return a.GainMargin(g, 1e-6);
}

TEST(PinnStabilityProjection, ScalesKpAndKiOntoTheTargetMarginAndLeavesKffAlone) {
  const Gains hot{0.45, 2.8e-3, 0.02};
  const PinnConfig c = FrozenAt(hot);
  const Observation o = SteadyObservation(45.0);
  const double target = c.stability_margin * c.stability_headroom;
  ASSERT_LT(MarginAt(c, o, hot), target);  // the precondition: these gains lack it here
  PinnTuner t(c);
  const Gains g = t.Propose(o);
  EXPECT_NEAR(MarginAt(c, o, g), target, 2e-3 * target);  // GM(c g) = GM(g) / c, to the bisection's 1e-3
  EXPECT_NEAR(g.kp / g.ki, hot.kp / hot.ki, 1e-9 * hot.kp / hot.ki);
  EXPECT_EQ(g.kff, hot.kff);
  EXPECT_LT(g.kp, hot.kp);
  EXPECT_EQ(t.stats().projected, 1);
  EXPECT_NEAR(t.stats().last_projection, g.kp / hot.kp, 1e-12);
  // Off: the network's gains as they are.
  PinnConfig off = c;
  off.stability_margin = 0.0;
  PinnTuner t_off(off);
  EXPECT_EQ(t_off.Propose(o), hot);
  EXPECT_EQ(t_off.stats().projected, 0);
  // Where the gains have the margin (nominal flow), nothing is touched.
  PinnTuner t_nom(FrozenAt(BaselinePiGains()));
  EXPECT_EQ(t_nom.Propose(SteadyObservation(65.0)), BaselinePiGains());
  EXPECT_EQ(t_nom.stats().projected, 0);
}

TEST(PinnStabilityProjection, StopsAtTheEnvelopeMinimaAndKeepsProjectingWhenAChannelDropsOut) {
  const Gains hot{0.45, 2.8e-3, 0.02};
  PinnConfig c = FrozenAt(hot);
  c.envelope.kp_min = 0.44;  // the scaling would take kp below it
  const Observation o = SteadyObservation(45.0);
  PinnTuner t(c);
  const Gains g = t.Propose(o);
  EXPECT_EQ(g.kp, 0.44);
  EXPECT_TRUE(c.envelope.Contains(g));
  EXPECT_LT(MarginAt(c, o, g), c.stability_margin * c.stability_headroom);  // the supervisor bars the rest
  // A channel drops out (x2 not usable): the proposal is projected at the
  // last usable operating point, not returned raw.
  PinnTuner t2(FrozenAt(hot));
  const Gains first = t2.Propose(o);
  Observation lost = o;
  lost.t_s = 2.0;
  lost.x2_c = kNaN;
  lost.valid = false;
  EXPECT_EQ(t2.Propose(lost), first);
  EXPECT_EQ(t2.stats().projected, 2);
  // Before any usable operating point there is nothing to project at.
  PinnTuner t3(FrozenAt(hot));
  EXPECT_EQ(t3.Propose(lost), hot);
}

TEST(PinnStabilityProjection, KeysAreRangeChecked) {
  PinnConfig c;
  c.stability_margin = 0.5;
  EXPECT_NE(c.Validate().find("stability_margin"), std::string::npos);
  c = {};
  c.stability_headroom = 0.9;
  EXPECT_NE(c.Validate().find("stability_headroom"), std::string::npos);
  c = {};
  c.stability_lags.valve_tau_s = -1.0;
  EXPECT_NE(c.Validate().find("stability_lags.valve_tau_s"), std::string::npos);
}

}  // namespace
}  // namespace hrsg::tuners
