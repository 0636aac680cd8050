// Issue 20's targets across the operating envelope (docs/supervisor.md, "The
// guarantee across the envelope"), as tests that fail when a change loses
// them: on the shipped envelope scenarios (scenarios/envelope/: 30 kg/s
// exhaust ramp with a leak, load following 65 -> 33 -> 65 kg/s with a leak at
// low load, set-point moves at 45 kg/s, fault-free at 30 kg/s) over seeds 1-3,
// every arbitrating policy
//   - is never more than 10 % worse in IAE than fixed:pi on any seed,
//   - settles wherever fixed:pi settles,
//   - overshoots by at most 0.5 degC more than fixed:pi;
// the leak is detected and sized at part load in every leak run, and the
// fault-free runs raise no alarm. On the nominal scenarios the shipped seeds'
// results of the previous release (before the stability check; recorded
// below) are not made worse by more than 5 %.
// Labelled slow (17 policies x 4 scenarios x 3 seeds = 204 runs plus 18 since
// issue 19 added pi_tuned; 475 s in Release on 2 threads of the loaded shared
// machine, about 90 s with the 10 policies before).
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/compare.h"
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

std::vector<std::string> ArbitratingPolicies() {
  std::vector<std::string> v;
  for (const std::string& p : PolicyNames(TunerIds()))
    if (p.rfind("fixed:", 0) != 0) v.push_back(p);
  return v;
}

TEST(EnvelopeTargets, NoArbitratingPolicyMuchWorseThanPiOnAnySeedOfTheEnvelope) {
  std::vector<std::string> policies = {"fixed:pi"};
  for (const auto& p : ArbitratingPolicies()) policies.push_back(p);
  ASSERT_GE(policies.size(), 10u);
  SweepOptions so;
  so.compare.policies = policies;
  so.compare.out_dir =
      (std::filesystem::temp_directory_path() / ("hrsg_envelope_sweep_" + std::to_string(::getpid()))).string();
  so.seeds = ParseSeedList("1-3");
  so.baseline = "fixed:pi";
  const std::vector<std::string> files = {"envelope/part_load_exhaust_ramp_leak.toml", "envelope/load_following_leak.toml",
                                          "envelope/setpoint_steps_mid_load.toml", "envelope/fault_free_low_load.toml"};
  std::vector<scenarios::Scenario> scs;
  for (const auto& f : files) scs.push_back(Load(f));
  const SweepResult sw = SeedSweep(scs, so);
  std::filesystem::remove_all(so.compare.out_dir);
  // The runs, keyed (scenario, policy, seed).
  std::map<std::tuple<std::string, std::string, std::uint64_t>, const RunResult*> runs;
  for (const RunResult& r : sw.runs) runs[{r.scenario, r.policy, r.seed}] = &r;
  ASSERT_EQ(runs.size(), policies.size() * scs.size() * 3);
  for (const auto& sc : scs)
    for (std::uint64_t seed : sw.seeds) {
      const RunResult& pi = *runs.at({sc.name, "fixed:pi", seed});
      const bool leak = !sc.faults.empty();
      for (const auto& p : policies) {
        const RunResult& r = *runs.at({sc.name, p, seed});
        const std::string at = sc.name + " / " + p + " / seed " + std::to_string(seed);
        EXPECT_LE(r.kpis.iae_c_s, 1.10 * pi.kpis.iae_c_s) << at << ": IAE vs PI's " << pi.kpis.iae_c_s;
        if (pi.kpis.settling_time_s) {
          EXPECT_TRUE(r.kpis.settling_time_s.has_value()) << at << ": never settles";
        }
        EXPECT_LE(r.kpis.max_overshoot_c, pi.kpis.max_overshoot_c + 0.5) << at;
        // Fault detection unchanged at part load.
        if (leak) {
          EXPECT_TRUE(r.fault.detected) << at;
          ASSERT_TRUE(r.fault.detection_delay_s) << at;
          EXPECT_LE(*r.fault.detection_delay_s, 30.0) << at;
          EXPECT_NEAR(r.fault.f_hat_final_kg_s, r.fault.f_true_kg_s, 0.03) << at;
        }
        EXPECT_EQ(r.fault.false_alarms, 0) << at;
        if (!leak) {
          EXPECT_EQ(r.fault.alarms, 0) << at;
        }
      }
    }
}

TEST(EnvelopeTargets, NominalResultsOfThePreviousReleaseNotWorseByMoreThanFivePercent) {
  // IAE [degC s] of the shipped seeds under the previous release (main at
  // 0beff98, before the stability check, the PINN's lags and its
  // projection), from `hrsg compare scenarios/paper_load_ramp_leak.toml
  // scenarios/leak_step.toml --policies all`. The policies that use the
  // LSTM are not here: its model was replaced in issue 19 (the first one had
  // not learned: near-constant gains), which changes them by design; their
  // results are in docs/supervisor.md ("The comparison"), and
  // predicted-cost, which now also weighs fixed:pi_tuned, likewise.
  const std::map<std::string, std::map<std::string, double>> before = {
      {"paper_load_ramp_leak.toml",
       {{"fixed:pinn", 127.1}, {"fault:pinn", 127.6}, {"simplex:pinn", 127.1}, {"transient:pinn", 114.4}}},
      {"leak_step.toml",
       {{"fixed:pinn", 113.6}, {"fault:pinn", 112.2}, {"simplex:pinn", 111.6}, {"transient:pinn", 98.3}}},
  };
  for (const auto& [file, rows] : before) {
    const scenarios::Scenario sc = Load(file);
    for (const auto& [policy, iae] : rows) {
      RunOptions o;
      o.policy = policy;
      o.source_dir = HRSG_SOURCE_DIR;
      const RunResult r = RunScenario(sc, o);
      EXPECT_LE(r.kpis.iae_c_s, 1.05 * iae) << file << " / " << policy;
      // A policy that falls back more often would show here too.
      EXPECT_LE(r.switch_count, 8) << file << " / " << policy;
      EXPECT_EQ(r.fault.false_alarms, 0) << file << " / " << policy;
    }
  }
}

}  // namespace
}  // namespace hrsg::supervisor
