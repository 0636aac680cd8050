// Issue 7's targets on the shipped scenarios (truth plant, their own seeds),
// as tests that fail when a change loses them (docs/supervisor.md, "The
// issue's targets, honestly"):
//   - fault-free (setpoint-steps, load-ramp, steam-flow-change): every
//     arbitrating policy within 5 % of fixed:pi in IAE, and the
//     fault-triggered policies never switch; no policy switches 3 times in
//     any 60 s here or on the leak scenarios (the 24 h scenario is left to
//     `hrsg compare`: 86 400 steps per policy);
//   - leak scenarios (paper, leak-step): the best arbitrating policy's IAE is
//     below every fixed policy's, transient:pinn's too, and on the paper
//     scenario it meets issue 19's overshoot target (at most 0.2 degC above
//     the lowest fixed overshoot); transient:pinn+lstm overshoots less than
//     fixed:pinn;
//   - the oscillation monitor is what keeps simplex:pinn within 5 % on
//     setpoint-steps (its OSCILLATION latch is in the run's events);
//   - over other noise draws (a seed sweep, 8 seeds, every fixed policy):
//     the best fixed policy by median IAE is fixed:pinn, and transient:pinn's
//     IAE is below its on at least 7 of 8 seeds of each leak scenario (sign
//     test p = 0.07 at 7 of 8), its mean overshoot within 0.005 degC of it;
//     transient:pinn+lstm's overshoot below fixed:pinn's on all 8 seeds.
// The issue-19 comparison out of sample is tests/integration/comparison_test.cc.
// Labelled slow (139 closed-loop runs, ~50 s in Release: 15.0 + 12.0 + 1.7 + 21.3 s here).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/policy.h"
#include "supervisor/runner.h"
#include "studies/sweep.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::supervisor {
namespace {

using namespace hrsg::studies;  // the study drivers these targets are measured with

scenarios::Scenario Load(const std::string& file) {
  return scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/" + file);
}

RunResult RunPolicy(const scenarios::Scenario& sc, const std::string& policy) {
  RunOptions o;
  o.policy = policy;
  o.source_dir = HRSG_SOURCE_DIR;
  return RunScenario(sc, o);
}

bool IsFixed(const std::string& p) { return p.rfind("fixed:", 0) == 0; }

/// Most switch events inside any 60 s (ISA-18.2's chattering window).
int MaxSwitchesIn60s(const RunResult& r) {
  std::vector<double> t;
  for (const Event& e : r.events)
    if (e.kind == "switch") t.push_back(e.t_s);
  int worst = 0;
  for (size_t i = 0; i < t.size(); ++i)
    worst = std::max(worst, static_cast<int>(std::upper_bound(t.begin() + i, t.end(), t[i] + 60.0 - 1e-9) - (t.begin() + i)));
  return worst;
}

TEST(SupervisorTargets, FaultFreeEveryArbitratingPolicyWithinFivePercentOfPi) {
  for (const char* file : {"setpoint_steps.toml", "load_ramp.toml", "steam_flow_change.toml"}) {
    const auto sc = Load(file);
    const double pi = RunPolicy(sc, "fixed:pi").kpis.iae_c_s;
    for (const std::string& p : PolicyNames(TunerIds())) {
      if (IsFixed(p)) continue;
      const RunResult r = RunPolicy(sc, p);
      EXPECT_LE(r.kpis.iae_c_s, 1.05 * pi) << file << " " << p << ": " << r.kpis.iae_c_s << " vs PI " << pi;
      EXPECT_LT(MaxSwitchesIn60s(r), 3) << file << " " << p;
      if (p.rfind("fault:", 0) == 0) {
        EXPECT_EQ(r.switch_count, 0) << file << " " << p;
      }
      EXPECT_EQ(r.fault.false_alarms, 0) << file << " " << p;
    }
  }
}

TEST(SupervisorTargets, LeakScenariosBestArbitratingPolicyBeatsEveryFixedOne) {
  for (const char* file : {"paper_load_ramp_leak.toml", "leak_step.toml"}) {
    const auto sc = Load(file);
    std::map<std::string, ControlKpis> k;
    for (const std::string& p : PolicyNames(TunerIds())) {
      const RunResult r = RunPolicy(sc, p);
      k[p] = r.kpis;
      EXPECT_LT(MaxSwitchesIn60s(r), 3) << file << " " << p;
    }
    std::string best_fixed, best_arbitrating;
    double min_fixed_mo = std::numeric_limits<double>::infinity();
    for (const auto& [p, kp] : k) {
      std::string& best = IsFixed(p) ? best_fixed : best_arbitrating;
      if (best.empty() || kp.iae_c_s < k[best].iae_c_s) best = p;
      if (IsFixed(p)) min_fixed_mo = std::min(min_fixed_mo, kp.max_overshoot_c);
    }
    EXPECT_LT(k[best_arbitrating].iae_c_s, k[best_fixed].iae_c_s) << file << ": best arbitrating " << best_arbitrating;
    // Issue 19's form of both targets with one policy, every fixed policy
    // counted (the tuned PI and both readings of the paper's included):
    // transient:pinn has a lower IAE than each; on the paper scenario (the
    // issue's set) with an overshoot at most 0.2 degC above the lowest fixed
    // one. On leak-step, a step leak at rest, PI barely overshoots (the
    // lowest fixed MO is ~0.01 degC) and the PINN's 0.29 is above that + 0.2.
    const ControlKpis& best = k.at("transient:pinn");
    EXPECT_EQ(best_fixed, "fixed:pinn") << file;
    EXPECT_LT(best.iae_c_s, k[best_fixed].iae_c_s) << file;
    if (std::string(file) == "paper_load_ramp_leak.toml") {
      EXPECT_LE(best.max_overshoot_c, min_fixed_mo + 0.2) << file;
    }
    // The LSTM as the cover trades the PINN's overshoot for IAE: since the
    // LSTM learned (issue 19) it drives the transient with the margin-keeping
    // gains of the operating point, slower than the first release's
    // near-constant kp 0.32 (docs/supervisor.md, "The comparison").
    const ControlKpis& cover = k.at("transient:pinn+lstm");
    EXPECT_LT(cover.max_overshoot_c, k[best_fixed].max_overshoot_c) << file;
  }
}

TEST(SupervisorTargets, OscillationMonitorLatchesThePinnOutAtRestOnSetpointSteps) {
  const RunResult r = RunPolicy(Load("setpoint_steps.toml"), "simplex:pinn");
  int latches = 0;
  for (const Event& e : r.events) latches += e.kind == "tuner_latch" && e.reason == cause::kOscillation && e.from == "pinn";
  EXPECT_GE(latches, 1);
  // fixed:pinn, not monitored, oscillates on: more than 1.5 x PI's IAE.
  const auto sc = Load("setpoint_steps.toml");
  EXPECT_GT(RunPolicy(sc, "fixed:pinn").kpis.iae_c_s, 1.5 * RunPolicy(sc, "fixed:pi").kpis.iae_c_s);
}

TEST(SupervisorTargets, OverEightSeedsTransientPinnBeatsTheBestFixedPolicyInIae) {
  SweepOptions so;
  so.compare.policies = {"fixed:pi", "fixed:lstm", "fixed:pinn", "transient:pinn", "transient:pinn+lstm"};
  so.compare.out_dir = (std::filesystem::temp_directory_path() /
                        ("hrsg_targets_sweep_" + std::to_string(::getpid())))
                           .string();
  so.seeds = ParseSeedList("1-8");
  const SweepResult sw = SeedSweep({Load("paper_load_ramp_leak.toml"), Load("leak_step.toml")}, so);
  std::filesystem::remove_all(so.compare.out_dir);
  ASSERT_EQ(sw.baselines, (std::vector<std::string>{"fixed:pinn", "fixed:pinn"}));
  for (const SweepRow& r : sw.rows) {
    if (r.policy == "transient:pinn") {
      EXPECT_GE(r.iae_vs_baseline.lower, 7) << r.scenario;
      EXPECT_LT(r.iae_vs_baseline.mean_diff, -5.0) << r.scenario << " [degC s]";
      EXPECT_LT(std::abs(r.overshoot_vs_baseline.mean_diff), 0.005) << r.scenario << " [degC]";
    }
    // The cover takes the PINN's overshoot away on every seed, at a higher
    // IAE since the LSTM learned (issue 19; docs/supervisor.md).
    if (r.policy == "transient:pinn+lstm") {
      EXPECT_EQ(r.overshoot_vs_baseline.lower, 8) << r.scenario;
      EXPECT_LT(r.overshoot_vs_baseline.mean_diff, -0.1) << r.scenario << " [degC]";
    }
  }
}

}  // namespace
}  // namespace hrsg::supervisor
