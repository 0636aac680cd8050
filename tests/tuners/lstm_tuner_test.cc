// Tests of the LSTM tuner (warm-up, envelope, fallback) and of the dataset
// pipeline (NLopt-optimal segment gains, thread-count independence, splits).
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tuners/baseline_pi.h"
#include "tuners/lstm_dataset.h"
#include "tuners/lstm_model.h"
#include "tuners/lstm_tuner.h"
#include "plant/model_file.h"
#include "plant/reduced_plant.h"

namespace hrsg::tuners {
namespace {

const std::string kFixturePath = std::string(HRSG_SOURCE_DIR) + "/tests/data/fixtures/lstm/reference.json";

Observation Obs(double t, double y, double tgt, double u) {
  Observation o;
  o.t_s = t;
  o.y_c = y;
  o.e_c = 515.0 - y;
  o.t_gt_c = tgt;
  o.u_applied_kg_s = u;
  return o;
}

LstmTunerConfig Config() {
  LstmTunerConfig c;
  c.fallback = BaselinePiGains();
  return c;
}

TEST(LstmTuner, WarmsUpThenProposesClampedNetworkGains) {
  LstmTuner tuner(LoadLstmModel(kFixturePath), Config());
  LstmModel reference = LoadLstmModel(kFixturePath);
  const int n = tuner.window();
  ASSERT_EQ(n, 30);
  Eigen::MatrixXd history(4, n + 5);
  for (int k = 0; k < n + 5; ++k) {
    const Observation o = Obs(k, 515.0 + 0.3 * std::sin(0.2 * k), 530.0 + 0.1 * k, 0.8 + 0.01 * k);
    history.col(k) << o.e_c, o.y_c, o.t_gt_c, o.u_applied_kg_s;
    const Gains g = tuner.Propose(o);
    if (k < n - 1) {
      EXPECT_EQ(g, Config().fallback) << k;
      EXPECT_EQ(tuner.health(), TunerHealth::kWarmingUp);
      continue;
    }
    EXPECT_EQ(tuner.health(), TunerHealth::kOk) << k;
    // The window is the last n samples, oldest first; the raw output is clamped.
    const Gains raw = reference.Predict(history.middleCols(k - n + 1, n));
    const GainEnvelope e;
    EXPECT_EQ(g.kp, std::clamp(raw.kp, e.kp_min, e.kp_max));
    EXPECT_EQ(g.ki, std::clamp(raw.ki, e.ki_min, e.ki_max));
    EXPECT_EQ(g.kff, std::clamp(raw.kff, e.kff_min, e.kff_max));
    EXPECT_TRUE(e.Contains(g));
  }
  EXPECT_GT(tuner.clamped_steps(), 0);  // the fixture's raw Kp is negative
  tuner.Reset();
  EXPECT_EQ(tuner.health(), TunerHealth::kWarmingUp);
}

TEST(LstmTuner, NonFiniteOutputFallsBackAndInvalidObservationIsSkipped) {
  LstmModel model = LoadLstmModel(kFixturePath);
  model.network().params()[7] = std::numeric_limits<double>::quiet_NaN();
  LstmTuner tuner(std::move(model), Config());
  Gains g;
  for (int k = 0; k < 30; ++k) g = tuner.Propose(Obs(k, 515.0, 530.0, 0.85));
  EXPECT_EQ(tuner.health(), TunerHealth::kDegraded);
  EXPECT_EQ(g, Config().fallback);
  EXPECT_TRUE(g.finite());

  LstmTuner ok(LoadLstmModel(kFixturePath), Config());
  for (int k = 0; k < 30; ++k) g = ok.Propose(Obs(k, 515.0, 530.0, 0.85));
  Observation bad = Obs(30, std::numeric_limits<double>::quiet_NaN(), 530.0, 0.85);
  EXPECT_EQ(ok.Propose(bad), g);  // last proposal repeated, window unchanged
  bad = Obs(31, 515.0, 530.0, 0.85);
  bad.valid = false;
  EXPECT_EQ(ok.Propose(bad), g);
  EXPECT_EQ(ok.Propose(Obs(32, 515.0, 530.0, 0.85)), g);  // same window content
}

// The tuner predicts incrementally (LstmModel::StreamPush); its window is
// still the last 30 valid samples, oldest first: after a Reset it refills
// from nothing, and skipped (invalid) observations are not part of it. Each
// proposal is the reference's Predict of that window, bit for bit.
TEST(LstmTuner, AfterAResetAndAroundSkippedObservationsItsWindowIsTheLastValidSamples) {
  LstmTuner tuner(LoadLstmModel(kFixturePath), Config());
  LstmModel reference = LoadLstmModel(kFixturePath);
  const int n = tuner.window();
  std::vector<Eigen::Vector4d> valid;
  int predicted = 0;
  for (int k = 0; k < 140; ++k) {
    if (k == 70) {
      tuner.Reset();
      valid.clear();
    }
    Observation o = Obs(k, 515.0 + 0.4 * std::sin(0.13 * k), 530.0 + 3.0 * std::sin(0.05 * k), 0.8 + 0.2 * std::cos(0.07 * k));
    const bool skipped = k % 11 == 5;
    if (skipped) o.valid = false;
    const Gains g = tuner.Propose(o);
    if (skipped) continue;
    valid.emplace_back(o.e_c, o.y_c, o.t_gt_c, o.u_applied_kg_s);
    if (static_cast<int>(valid.size()) < n) {
      EXPECT_EQ(tuner.health(), TunerHealth::kWarmingUp) << k;
      EXPECT_EQ(g, Config().fallback) << k;
      continue;
    }
    Eigen::MatrixXd window(4, n);
    for (int t = 0; t < n; ++t) window.col(t) = valid[valid.size() - n + t];
    const Gains raw = reference.Predict(window);
    const GainEnvelope e;
    ASSERT_EQ(g.kp, std::clamp(raw.kp, e.kp_min, e.kp_max)) << k;
    ASSERT_EQ(g.ki, std::clamp(raw.ki, e.ki_min, e.ki_max)) << k;
    ASSERT_EQ(g.kff, std::clamp(raw.kff, e.kff_min, e.kff_max)) << k;
    ++predicted;
  }
  EXPECT_GT(predicted, 60);  // both halves predicted after their warm-up
}

TEST(LstmTuner, RejectsFallbackOutsideEnvelopeAndBadFiles) {
  LstmTunerConfig c = Config();
  c.fallback.kp = 10.0;
  EXPECT_THROW(LstmTuner(LoadLstmModel(kFixturePath), c), std::invalid_argument);
  EXPECT_THROW(LstmTuner::FromFile("/nonexistent/model.json", Config()), std::runtime_error);
}

// The calibrated model the shipped dataset runs on (apps/cmd_lstm.cc).
LstmDatasetConfig Calibrated() {
  LstmDatasetConfig c;
  c.plant.model = plant::LoadReducedModelParams(std::string(HRSG_SOURCE_DIR) + "/data/reduced_model_calibrated.toml");
  return c;
}

LstmDatasetConfig SmallDataset(int threads) {
  LstmDatasetConfig c = Calibrated();
  c.duration_h = 0.25;  // 15 segments of 60 s
  c.threads = threads;
  c.seed = 5;
  return c;
}

// An operating point of the reduced plant at steady state.
LoopOperatingPoint SteadyOp(const LstmDatasetConfig& c, double t_gt_c, double flow_kg_s) {
  plant::ReducedPlant p(c.plant);
  p.InitializeSteady(0.0, {t_gt_c, flow_kg_s, 0.0}, 515.0);
  const plant::PlantOutputs o = p.Outputs();
  return {o.y_c, o.x2_c, o.t_in_c, o.t_gt_c, o.steam_flow_kg_s, o.spray_kg_s};
}

TEST(LstmDataset, TargetsAreMarginKeepingOptimaAndDoNotDependOnThreads) {
  const LstmDataset one = GenerateLstmDataset(SmallDataset(1));
  const LstmDataset two = GenerateLstmDataset(SmallDataset(2));
  ASSERT_EQ(one.segments.size(), 15u);
  EXPECT_EQ(one.features.rows(), 5);
  EXPECT_EQ(one.features.cols(), 15 * 60);
  EXPECT_EQ(one.features, two.features);  // bit for bit
  const GainEnvelope envelope;
  const LstmDatasetConfig c = SmallDataset(1);
  int converged = 0;
  for (std::size_t s = 0; s < one.segments.size(); ++s) {
    const LstmSegment& g = one.segments[s];
    EXPECT_EQ(g.gains, two.segments[s].gains);
    EXPECT_TRUE(envelope.Contains(g.gains)) << s;
    // The margin holds (the projection scales onto it; bisection to 1e-3).
    EXPECT_GE(g.gain_margin, c.target.gain_margin * (1.0 - 2e-3)) << s;
    // The first start is the projected baseline, evaluated first: never worse.
    EXPECT_LE(g.cost, g.cost_baseline + 1e-12) << s;
    EXPECT_NEAR(g.cost_baseline, 1.0 + c.target.setpoint_weight + c.target.travel_weight, 1e-12) << s;
    EXPECT_GT(g.evaluations, 10);
    converged += g.converged() ? 1 : 0;
  }
  // A tolerance stopped BOBYQA and both starts reached the same cost to
  // 1e-5 on every segment (the full dataset's figures are in docs/lstm.md),
  // their gains within 1 % of the envelope.
  EXPECT_EQ(converged, 15);
  for (const LstmSegment& g : one.segments) EXPECT_LT(g.restart_spread, 1e-2);
  EXPECT_TRUE(one.features.allFinite());
  // Features (e, y, T_gt, u, m_s): e = r - y with r in [510, 520], u in the
  // valve's range, the measured flow in the envelope (noise sd 0.3 kg/s).
  for (Eigen::Index k = 0; k < one.features.cols(); ++k) {
    const double r = one.features(0, k) + one.features(1, k);
    ASSERT_GE(r, 510.0 - 1e-9) << k;
    ASSERT_LE(r, 520.0 + 1e-9) << k;
    ASSERT_GE(one.features(3, k), 0.0) << k;
    ASSERT_LE(one.features(3, k), 2.0) << k;
    ASSERT_GE(one.features(4, k), c.flow_min_kg_s - 3.0) << k;
    ASSERT_LE(one.features(4, k), c.flow_max_kg_s + 3.0) << k;
  }
}

TEST(LstmDataset, TargetIsALocalOptimumWithTheStaticFeedforward) {
  const LstmDatasetConfig c = Calibrated();
  for (const double flow : {32.0, 65.0}) {
    const LoopOperatingPoint op = SteadyOp(c, 535.0, flow);
    const LstmSegment t = ComputeLstmTarget(c, op, 515.0);
    ASSERT_GT(t.nlopt_result, 0) << flow;
    const double j = LstmTargetCost(c, op, t.gains);
    EXPECT_NEAR(j, t.cost, 1e-12) << flow;
    // No better point 1 % away in any of the eight directions of (kp, ki).
    for (int dk = -1; dk <= 1; ++dk) {
      for (int di = -1; di <= 1; ++di) {
        if (dk == 0 && di == 0) continue;
        const Gains g{t.gains.kp * (1.0 + 0.01 * dk), t.gains.ki * (1.0 + 0.01 * di), t.gains.kff};
        EXPECT_GE(LstmTargetCost(c, op, g), j - 1e-9) << flow << " " << dk << " " << di;
      }
    }
    // Kff is the steady spray per degree of exhaust (central difference of 2 degC each way).
    plant::ReducedPlant p(c.plant);
    const double up = p.InitializeSteady(0.0, {537.0, flow, 0.0}, 515.0);
    const double dn = p.InitializeSteady(0.0, {533.0, flow, 0.0}, 515.0);
    EXPECT_NEAR(t.gains.kff, (up - dn) / 4.0, 1e-12) << flow;
  }
  // Scheduling: at part load the process gain doubles and the loop slows,
  // so the optimal integral gain is lower than at full load.
  const LstmSegment low = ComputeLstmTarget(c, SteadyOp(c, 535.0, 32.0), 515.0);
  const LstmSegment full = ComputeLstmTarget(c, SteadyOp(c, 535.0, 65.0), 515.0);
  EXPECT_LT(low.gains.ki, 0.8 * full.gains.ki);
  EXPECT_LT(low.gains.kff, full.gains.kff);
}

TEST(LstmDataset, SplitsByTimeWithoutCrossingAndRoundTrips) {
  LstmDataset ds = GenerateLstmDataset(SmallDataset(0));
  // 10 segments of 90 steps from the same features (re-cut for the split test).
  ds.steps_per_segment = 90;
  std::vector<LstmSegment> segs(10);
  for (int s = 0; s < 10; ++s) segs[s].gains = {0.1 + 0.001 * s, 1e-3, 0.02};
  ds.segments = segs;
  const LstmSplits sp = MakeLstmSplits(ds, 30, 7);
  EXPECT_EQ(sp.train_segments, 7);
  EXPECT_EQ(sp.val_segments, 2);
  EXPECT_EQ(sp.test_segments, 1);
  EXPECT_EQ(sp.train.features.cols(), 7 * 90);
  EXPECT_EQ(sp.train.features.rows(), 5);
  EXPECT_TRUE(sp.train.Validate().empty());
  for (const LstmWindowSet* set : {&sp.train, &sp.val, &sp.test}) {
    for (std::size_t k = 0; k < set->ends.size(); ++k) {
      const Eigen::Index e = set->ends[k];
      EXPECT_EQ((e - 29) / 90, e / 90) << "window crosses a segment";
    }
  }
  EXPECT_DOUBLE_EQ(sp.val.targets(0, 0), 0.1 + 0.001 * 7);
  EXPECT_DOUBLE_EQ(sp.test.targets(0, sp.test.size() - 1), 0.1 + 0.001 * 9);
  // The paper's four inputs: the first four rows.
  const LstmSplits four = MakeLstmSplits(ds, 30, 7, 4);
  EXPECT_EQ(four.train.features.rows(), 4);
  EXPECT_EQ(four.train.features, sp.train.features.topRows(4));
  EXPECT_THROW(MakeLstmSplits(ds, 30, 7, 6), std::invalid_argument);

  const std::string dir = ::testing::TempDir() + "lstm_dataset_round_trip";
  SaveLstmDataset(ds, dir);
  const LstmDataset back = LoadLstmDataset(dir);
  EXPECT_EQ(back.segments.size(), ds.segments.size());
  EXPECT_EQ(back.steps_per_segment, 90);
  EXPECT_LT((back.features - ds.features).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_EQ(back.segments[3].gains, ds.segments[3].gains);
}

}  // namespace
}  // namespace hrsg::tuners
