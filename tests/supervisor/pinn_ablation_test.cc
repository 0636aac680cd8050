// The PINN ablation (docs/pinn.md, "Ablation: what trains the weights"): the
// shipped policy files in scenarios/policies/pinn_ablation/ set exactly the
// keys the table says, and each variant's PINN, driven through the same
// closed loop, differs from the default's the way the table reads it:
//   frozen              every proposal is the centre (SIMC) gains, bit for bit;
//                       nothing learns
//   no_physics          f_learn is moved by L_leak alone: it follows the
//                       L_leak recursion exactly and is 0 before the
//                       estimator reports a sigma; the gains still learn
//   no_physics_no_leak  f_learn stays exactly 0; the gains still learn
//   no_leak             bit for bit the default until the estimator reports a
//                       sigma, different after
//   default             L_physics gives the weights nothing (its gain
//                       gradient is exactly 0 at every step); f_learn finds the leak
//   residual_command    L_physics's gain gradient is nonzero and the run
//                       differs from the default's from the first update on
// and the table's robust ordering holds (frozen worst; no physics-side loss
// at all, or the residual at the command, worse than the default).
// Reduced plant, seeded sensors, a fixed stand-in for the estimator: fully
// deterministic.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/pinn_tuner.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
const fs::path kDir = fs::path(HRSG_SOURCE_DIR) / "scenarios" / "policies" / "pinn_ablation";
const std::vector<std::string> kLabels{"frozen", "no_physics", "no_leak", "no_physics_no_leak", "default",
                                       "residual_command"};

scenarios::SupervisorSpec SpecOf(const std::string& label) {
  return scenarios::LoadPolicyFile((kDir / (label + ".toml")).string());
}

tuners::PinnConfig PinnConfigOf(const std::string& label) {
  SupervisorConfig c;
  PolicyParams p;
  tuners::PinnConfig n;
  ApplySupervisorSpec(SpecOf(label), c, p, &n);
  return n;
}

TEST(PinnAblationFiles, EachSetsExactlyTheKeysOfItsRow) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(kDir))
    if (e.path().extension() == ".toml") found.push_back(e.path().stem().string());
  std::sort(found.begin(), found.end());
  std::vector<std::string> expected = kLabels;
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(found, expected);
  const std::map<std::string, std::map<std::string, double>> keys{
      {"frozen", {{"pinn_learning", 0.0}}},
      {"no_physics", {{"pinn_mu", 0.0}}},
      {"no_leak", {{"pinn_leak_prior_weight", 0.0}}},
      {"no_physics_no_leak", {{"pinn_mu", 0.0}, {"pinn_leak_prior_weight", 0.0}}},
      {"default", {}},
      {"residual_command", {{"pinn_physics_residual", 1.0}}},
  };
  for (const auto& label : kLabels) {
    const scenarios::SupervisorSpec spec = SpecOf(label);
    ASSERT_TRUE(spec.policy.has_value()) << label;
    EXPECT_EQ(*spec.policy, "fixed:pinn") << label;
    EXPECT_EQ(spec.values, keys.at(label)) << label;
  }
  const tuners::PinnConfig d = PinnConfigOf("default");
  EXPECT_TRUE(d.learning_enabled);
  EXPECT_EQ(d.mu, 1.0);
  EXPECT_EQ(d.leak_prior_weight, 1.0);
  EXPECT_EQ(d.physics_residual, tuners::PinnPhysicsResidual::kApplied);
  EXPECT_EQ(PinnConfigOf("residual_command").physics_residual, tuners::PinnPhysicsResidual::kCommand);
}

// ---------------------------------------------------------------- closed loop

constexpr double kLeakOnsetS = 1000.0, kLeakKgS = 0.25;
/// The stand-in estimator: from this time on it reports f_hat with a sigma
/// (0 before: L_leak inactive), a leak sized 0.01 kg/s under the true one.
constexpr double kEstimateFromS = 1100.0, kEstimateKgS = 0.24, kEstimateSigmaKgS = 0.03;

struct Step {
  tuners::Gains proposal;
  double f_learn_kg_s{0.0};
  bool updated{false};
  double dphys_dgains[3]{0.0, 0.0, 0.0};
};

struct Trace {
  std::vector<Step> steps;
  double iae_c_s{0.0};  // true outlet, from the leak onset
  bool params_unchanged{false};
};

/// The reduced plant and seeded sensors (seed 11) under the one control law
/// with the PINN's gains (test_support::RunClosedLoop, fed as the run loop
/// feeds a tuner): T_gt 530 -> 560 degC over 1000-1300 s and a 0.25 kg/s
/// leak from 1000 s (the paper scenario's disturbances), 2000 s; the
/// stand-in estimate in the observation from kEstimateFromS on.
Trace RunLoop(const tuners::PinnConfig& config) {
  tuners::PinnTuner tuner(config);
  const tuners::Mlp::Vector p0 = tuner.network().params();
  scenarios::Scenario sc = test_support::SteadyScenario(2000.0, 11);
  sc.exhaust_temp_c = scenarios::Schedule({{0.0, 530.0}, {1000.0, 530.0}, {1300.0, 560.0}});
  test_support::AddLeak(sc, kLeakOnsetS, kLeakKgS);
  Trace tr;
  long updates = 0;
  test_support::LoopOptions opt;
  opt.tuner = &tuner;
  opt.keep_records = false;
  opt.observe = [](tuners::Observation& o) {
    if (o.t_s >= kEstimateFromS) {
      o.leak_estimate_kg_s = kEstimateKgS;
      o.leak_sigma_kg_s = kEstimateSigmaKgS;
    }
  };
  opt.on_step = [&](const test_support::LoopRecord& r) {
    Step s;
    s.proposal = r.gains;
    s.f_learn_kg_s = tuner.leak_learned_kg_s();
    s.updated = tuner.stats().updates > updates;
    updates = tuner.stats().updates;
    if (s.updated)
      for (int j = 0; j < 3; ++j) s.dphys_dgains[j] = tuner.stats().last_loss.dphys_dgains[j];
    tr.steps.push_back(s);
    if (r.t_s >= kLeakOnsetS) tr.iae_c_s += std::abs(r.r_c - r.y_c) * sc.dt_s;
    return true;
  };
  test_support::RunClosedLoop(sc, opt);
  tr.params_unchanged = tuner.network().params() == p0;
  return tr;
}

bool LeavesTheCentre(const Trace& tr, const tuners::Gains& centre) {
  return std::any_of(tr.steps.begin(), tr.steps.end(), [&](const Step& s) { return !(s.proposal == centre); });
}

class PinnAblationLoop : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    traces_ = new std::map<std::string, Trace>;
    for (const auto& label : kLabels) (*traces_)[label] = RunLoop(PinnConfigOf(label));
  }
  static void TearDownTestSuite() {
    delete traces_;
    traces_ = nullptr;
  }
  static const Trace& Of(const std::string& label) { return traces_->at(label); }
  static std::map<std::string, Trace>* traces_;
};
std::map<std::string, Trace>* PinnAblationLoop::traces_ = nullptr;

TEST_F(PinnAblationLoop, FrozenProposesTheCentreGainsExactlyAndLearnsNothing) {
  const Trace& tr = Of("frozen");
  for (const Step& s : tr.steps) {
    ASSERT_EQ(s.proposal, tuners::BaselinePiGains());
    ASSERT_EQ(s.f_learn_kg_s, 0.0);
    ASSERT_FALSE(s.updated);
  }
  EXPECT_TRUE(tr.params_unchanged);
}

TEST_F(PinnAblationLoop, DefaultGivesTheWeightsNoPhysicsGradientAndFindsTheLeak) {
  const Trace& tr = Of("default");
  long updates = 0;
  for (const Step& s : tr.steps) {
    updates += s.updated;
    for (double g : s.dphys_dgains) ASSERT_EQ(g, 0.0);
  }
  EXPECT_GT(updates, 1900);
  EXPECT_TRUE(LeavesTheCentre(tr, tuners::BaselinePiGains()));
  EXPECT_NEAR(tr.steps.back().f_learn_kg_s, kLeakKgS, 0.03);  // L_physics and L_leak (0.24) together
}

TEST_F(PinnAblationLoop, WithoutThePhysicsLossTheLeakFollowsTheEstimatorAlone) {
  // mu = 0: before the estimator reports a sigma nothing moves f_learn; after
  // it, each step is the Gauss-Newton step on L_leak alone,
  // f <- f - leak_rate (f - f_hat), computed here independently.
  const Trace& tr = Of("no_physics");
  const double leak_rate = tuners::PinnConfig{}.leak_rate;
  double f = 0.0;
  for (size_t k = 0; k < tr.steps.size(); ++k) {
    const double t = static_cast<double>(k);  // step k is at t = k s
    const Step& s = tr.steps[k];
    if (s.updated && t >= kEstimateFromS) f = std::clamp(f - leak_rate * (f - kEstimateKgS), 0.0, 2.0);
    ASSERT_NEAR(s.f_learn_kg_s, f, 1e-12) << "t = " << t;
    if (t < kEstimateFromS) {
      ASSERT_EQ(s.f_learn_kg_s, 0.0) << "t = " << t;
    }
  }
  EXPECT_NEAR(tr.steps.back().f_learn_kg_s, kEstimateKgS, 1e-9);
  EXPECT_TRUE(LeavesTheCentre(tr, tuners::BaselinePiGains()));
  // ... whereas with L_physics the leak is found before the estimator speaks.
  EXPECT_GT(Of("default").steps[static_cast<size_t>(kEstimateFromS) - 1].f_learn_kg_s, 0.1);  // t = 1099 s
}

TEST_F(PinnAblationLoop, WithoutPhysicsAndLeakLossesTheLeakStaysZeroAndTheGainsStillLearn) {
  const Trace& tr = Of("no_physics_no_leak");
  for (const Step& s : tr.steps) ASSERT_EQ(s.f_learn_kg_s, 0.0);
  EXPECT_TRUE(LeavesTheCentre(tr, tuners::BaselinePiGains()));
  EXPECT_NE(tr.iae_c_s, Of("default").iae_c_s);
}

TEST_F(PinnAblationLoop, WithoutTheLeakLossTheRunIsTheDefaultsUntilTheEstimatorReportsASigma) {
  const Trace& a = Of("no_leak");
  const Trace& d = Of("default");
  const auto until = static_cast<size_t>(kEstimateFromS);  // steps before t = 1100 s (step k at t = k s)
  for (size_t k = 0; k < until; ++k) {
    ASSERT_EQ(a.steps[k].proposal, d.steps[k].proposal) << "t = " << k;
    ASSERT_EQ(a.steps[k].f_learn_kg_s, d.steps[k].f_learn_kg_s) << "t = " << k;
  }
  EXPECT_NE(a.steps[until].f_learn_kg_s, d.steps[until].f_learn_kg_s);
  EXPECT_NE(a.steps.back().f_learn_kg_s, d.steps.back().f_learn_kg_s);
}

TEST_F(PinnAblationLoop, ResidualAtTheCommandGivesTheWeightsAPhysicsGradient) {
  const Trace& c = Of("residual_command");
  const Trace& d = Of("default");
  long updates = 0, with_physics = 0;
  for (const Step& s : c.steps) {
    if (!s.updated) continue;
    ++updates;
    with_physics += s.dphys_dgains[0] != 0.0 || s.dphys_dgains[1] != 0.0 || s.dphys_dgains[2] != 0.0;
  }
  EXPECT_GT(updates, 1900);
  EXPECT_GT(with_physics, updates * 9 / 10);  // zero only while u_0 sits at a valve limit (or de = e = dT_gt = 0)
  // The first update already differs (the output layer moves by the physics
  // part too), so the proposals part from the default's after it.
  size_t first_diff = c.steps.size();
  for (size_t k = 0; k < c.steps.size(); ++k)
    if (!(c.steps[k].proposal == d.steps[k].proposal)) {
      first_diff = k;
      break;
    }
  EXPECT_LE(first_diff, 3u);
  EXPECT_NE(c.iae_c_s, d.iae_c_s);
}

// The orderings of docs/pinn.md's table that are robust: they hold on the
// truth plant over seeds 1-5 on the paper scenario and the out-of-sample set,
// and here on the reduced loop with a margin (measured here: frozen 238.5,
// no_physics 146.3, no_physics_no_leak 128.8, residual_command 109.8,
// no_leak 79.6, default 79.4 degC s; the loop of test_support::RunClosedLoop,
// whose first observation is at t = 0). Frozen is far worse than every
// learning variant; removing both physics-side losses, or taking the
// residual at the command, costs the default's IAE.
TEST_F(PinnAblationLoop, TheTablesRobustOrderingHoldsOnTheReducedLoop) {
  const double d = Of("default").iae_c_s;
  for (const auto& label : kLabels) {
    if (label != "frozen") {
      EXPECT_GT(Of("frozen").iae_c_s, 1.5 * Of(label).iae_c_s) << label;
    }
  }
  EXPECT_GT(Of("no_physics_no_leak").iae_c_s, 1.2 * d);
  EXPECT_GT(Of("residual_command").iae_c_s, 1.2 * d);
  const Trace& c = Of("residual_command");
  RecordProperty("iae_default_c_s", std::to_string(d));
  RecordProperty("iae_residual_command_c_s", std::to_string(c.iae_c_s));
  RecordProperty("iae_frozen_c_s", std::to_string(Of("frozen").iae_c_s));
  RecordProperty("iae_no_physics_c_s", std::to_string(Of("no_physics").iae_c_s));
  RecordProperty("iae_no_leak_c_s", std::to_string(Of("no_leak").iae_c_s));
  RecordProperty("iae_no_physics_no_leak_c_s", std::to_string(Of("no_physics_no_leak").iae_c_s));
}

}  // namespace
}  // namespace hrsg::supervisor
