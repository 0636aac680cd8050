// Issue 7's targets on the shipped scenarios (truth plant, their own seeds),
// as tests that fail when a change loses them (docs/supervisor.md, "The
// issue's targets, honestly"):
//   - fault-free (setpoint-steps, load-ramp, steam-flow-change): every
//     arbitrating policy within 5 % of fixed:pi in IAE, and the
//     fault-triggered policies never switch (the 24 h scenario is left to
//     `hrsg compare`: 86 400 steps per policy);
//   - leak scenarios (paper, leak-step): the best arbitrating policy's IAE is
//     below every fixed policy's;
//   - the oscillation monitor is what keeps simplex:pinn within 5 % on
//     setpoint-steps (its OSCILLATION latch is in the run's events);
//   - over other noise draws (a seed sweep, 8 seeds, every fixed policy):
//     the best fixed policy by median IAE is fixed:pinn, and transient:pinn's
//     IAE is below its on at least 7 of 8 seeds of each leak scenario (sign
//     test p = 0.07 at 7 of 8), its mean overshoot within 0.005 degC of it.
// Labelled slow (113 closed-loop runs, ~50 s in Release: 14.5 + 13.9 + 1.8 + 21.7 s in CI).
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
#include "supervisor/sweep.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::supervisor {
namespace {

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

TEST(SupervisorTargets, FaultFreeEveryArbitratingPolicyWithinFivePercentOfPi) {
  for (const char* file : {"setpoint_steps.toml", "load_ramp.toml", "steam_flow_change.toml"}) {
    const auto sc = Load(file);
    const double pi = RunPolicy(sc, "fixed:pi").kpis.iae_c_s;
    for (const std::string& p : PolicyNames(TunerIds())) {
      if (IsFixed(p)) continue;
      const RunResult r = RunPolicy(sc, p);
      EXPECT_LE(r.kpis.iae_c_s, 1.05 * pi) << file << " " << p << ": " << r.kpis.iae_c_s << " vs PI " << pi;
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
    double best_fixed = std::numeric_limits<double>::infinity();
    double best_arbitrating = std::numeric_limits<double>::infinity();
    std::string best_name;
    for (const std::string& p : PolicyNames(TunerIds())) {
      const double iae = RunPolicy(sc, p).kpis.iae_c_s;
      if (IsFixed(p)) {
        best_fixed = std::min(best_fixed, iae);
      } else if (iae < best_arbitrating) {
        best_arbitrating = iae;
        best_name = p;
      }
    }
    EXPECT_LT(best_arbitrating, best_fixed) << file << ": best arbitrating " << best_name;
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
  so.compare.policies = {"fixed:pi", "fixed:lstm", "fixed:pinn", "transient:pinn"};
  so.compare.out_dir = (std::filesystem::temp_directory_path() /
                        ("hrsg_targets_sweep_" + std::to_string(::getpid())))
                           .string();
  so.seeds = ParseSeedList("1-8");
  const SweepResult sw = SeedSweep({Load("paper_load_ramp_leak.toml"), Load("leak_step.toml")}, so);
  std::filesystem::remove_all(so.compare.out_dir);
  ASSERT_EQ(sw.baselines, (std::vector<std::string>{"fixed:pinn", "fixed:pinn"}));
  for (const SweepRow& r : sw.rows) {
    if (r.policy != "transient:pinn") continue;
    EXPECT_GE(r.iae_vs_baseline.lower, 7) << r.scenario;
    EXPECT_LT(r.iae_vs_baseline.mean_diff, -5.0) << r.scenario << " [degC s]";
    EXPECT_LT(std::abs(r.overshoot_vs_baseline.mean_diff), 0.005) << r.scenario << " [degC]";
  }
}

}  // namespace
}  // namespace hrsg::supervisor
