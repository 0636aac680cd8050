#include "tuners/pinn_tuner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"

namespace hrsg::tuners {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Observation Nominal(double t_s = 1.0) {
  Observation o;
  o.t_s = t_s;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.y_c = 515.2;
  o.e_c = -0.2;
  o.x2_c = 490.9;
  o.t_in_c = 495.0;
  o.t_gt_c = 530.0;
  o.steam_flow_kg_s = 65.0;
  o.u_applied_kg_s = 0.86;
  return o;
}

// ---------------------------------------------------------------- closed loop

double ExhaustTemp(double t) {
  if (t <= 1000.0) return 530.0;
  if (t >= 1300.0) return 560.0;
  return 530.0 + 30.0 * (t - 1000.0) / 300.0;
}

struct LoopTrace {
  double iae_after_c_s{0.0};      // from the leak onset, true outlet
  double max_abs_e_after_c{0.0};
  double max_abs_e_final_c{0.0};  // over the last 1000 s
  std::vector<double> y_c, u_kg_s;
  bool ok{true};
};

// Reduced plant + sensors + the one control law with the PINN's gains: a leak
// of `leak_kg_s` from t = 1000 s and a T_gt ramp 530 -> 560 degC over
// 1000-1300 s (the paper scenario of DESIGN.md).
LoopTrace RunLeakLoop(PinnTuner& tuner, std::uint64_t seed, double duration_s = 4000.0, double leak_kg_s = 0.25) {
  plant::ReducedPlant plant;
  plant::SensorSuite sensors({}, seed);
  ControlLaw law;
  const double r = 515.0, dt = 1.0;
  plant::ExogenousInputs ex{530.0, 65.0, 0.0};
  double u = plant.InitializeSteady(0.0, ex, r);
  sensors.Initialize(plant.Outputs());
  law.Track(u, 0.0, 530.0, tuner.config().center);
  LoopTrace tr;
  const int steps = static_cast<int>(duration_s / dt);
  for (int k = 1; k <= steps; ++k) {
    const double t0 = (k - 1) * dt, t = k * dt;
    ex.t_gt_c = ExhaustTemp(t0);
    ex.leak_kg_s = t0 >= 1000.0 ? leak_kg_s : 0.0;
    if (!plant.Advance(u, ex, dt).ok()) {
      tr.ok = false;
      break;
    }
    const plant::Measurements m = sensors.Sample(plant.Outputs(), dt);
    Observation o;
    o.t_s = t;
    o.dt_s = dt;
    o.r_c = r;
    o.y_c = m.y_c;
    o.e_c = r - m.y_c;
    o.x2_c = m.x2_c;
    o.t_in_c = m.t_in_c;
    o.t_gt_c = m.t_gt_c;
    o.steam_flow_kg_s = m.steam_flow_kg_s;
    o.u_applied_kg_s = u;
    const Gains g = tuner.Propose(o);
    EXPECT_TRUE(tuner.config().envelope.Contains(g)) << "t = " << t;
    u = law.Step(o.e_c, o.t_gt_c, g, dt).u_kg_s;
    const double e = r - plant.Outputs().y_c;
    if (t >= 1000.0) {
      tr.iae_after_c_s += std::abs(e) * dt;
      tr.max_abs_e_after_c = std::max(tr.max_abs_e_after_c, std::abs(e));
    }
    if (t > duration_s - 1000.0) tr.max_abs_e_final_c = std::max(tr.max_abs_e_final_c, std::abs(e));
    tr.y_c.push_back(plant.Outputs().y_c);
    tr.u_kg_s.push_back(u);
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
  // Steady-state error back within +-0.5 degC with learning on.
  EXPECT_LT(on.max_abs_e_final_c, 0.5);
  // Measured: IAE 101.6 vs 252.8 degC s, peak |e| 0.77 vs 1.15 degC (seed 42).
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
  const PinnConfig c;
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

// The full online gradient, network and physics terms together: L_total as a
// function of every trained parameter (network weights and f_learn) at a
// state reached by online learning, against central differences. The output
// layer starts at 0.1 x PyTorch's scale so that every layer's gradient stands
// well above the loss's round-off (~1e-11: x1 ~ 515 degC through 24 steps);
// h = 1e-3 keeps the difference quotient above it, truncation ~1e-5 relative.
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
