// Issue 19's comparison, as tests that fail when a change loses what
// docs/supervisor.md ("The comparison") reports: on the paper scenario and
// the out-of-sample set (scenarios/out_of_sample/: a leak during a load move
// at 30 and at 45 kg/s, never used to tune or train anything), over seeds
// 1-3, with every fixed policy (SIMC, tuned, the paper's in both readings,
// LSTM, PINN) in the field:
//   - the best arbitrating policy, transient:pinn, has a lower mean IAE than
//     every fixed policy on each scenario, with a mean overshoot at most
//     0.2 degC above the lowest fixed one (issue 19's targets);
//   - the tuned fixed PI beats SIMC on each scenario (it is the stronger
//     baseline), and the LSTM beats SIMC on each;
//   - the LSTM against the tuned PI, as reported: lower IAE at 65 and 45
//     kg/s, higher at 30 kg/s, where the target "fixed:lstm below
//     fixed:pi_tuned in total IAE out of sample" is missed.
// Labelled slow (8 policies x 3 scenarios x 3 seeds = 72 runs, ~45 s in
// Release on 2 threads).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/sweep.h"

namespace hrsg::supervisor {
namespace {

using namespace hrsg::studies;  // the study drivers these targets are measured with

scenarios::Scenario Load(const std::string& file) {
  return scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/" + file);
}

TEST(Comparison, OutOfSampleTargetsOverSeeds) {
  const std::vector<std::string> fixed = {"fixed:pi",   "fixed:pi_tuned", "fixed:pi_paper", "fixed:pi_paper_pct",
                                          "fixed:lstm", "fixed:pinn"};
  SweepOptions so;
  so.compare.policies = fixed;
  so.compare.policies.push_back("transient:pinn");
  so.compare.policies.push_back("transient:pinn+lstm");
  so.compare.out_dir =
      (std::filesystem::temp_directory_path() / ("hrsg_comparison_" + std::to_string(::getpid()))).string();
  so.seeds = ParseSeedList("1-3");
  so.baseline = "fixed:pi_tuned";
  const SweepResult sw = SeedSweep({Load("paper_load_ramp_leak.toml"), Load("out_of_sample/low_load_move_leak.toml"),
                                    Load("out_of_sample/mid_load_move_leak.toml")},
                                   so);
  std::filesystem::remove_all(so.compare.out_dir);
  // Mean IAE and overshoot per (scenario, policy).
  std::map<std::string, std::map<std::string, std::pair<double, double>>> mean;
  for (const RunResult& r : sw.runs) {
    auto& m = mean[r.scenario][r.policy];
    m.first += r.kpis.iae_c_s / 3.0;
    m.second += r.kpis.max_overshoot_c / 3.0;
  }
  ASSERT_EQ(mean.size(), 3u);
  for (const auto& [sc, m] : mean) {
    double best_fixed_iae = std::numeric_limits<double>::infinity(), min_fixed_mo = best_fixed_iae;
    for (const std::string& p : fixed) {
      best_fixed_iae = std::min(best_fixed_iae, m.at(p).first);
      min_fixed_mo = std::min(min_fixed_mo, m.at(p).second);
    }
    EXPECT_LT(m.at("transient:pinn").first, best_fixed_iae) << sc;
    EXPECT_LE(m.at("transient:pinn").second, min_fixed_mo + 0.2) << sc;
    EXPECT_LT(m.at("fixed:pi_tuned").first, m.at("fixed:pi").first) << sc;
    EXPECT_LT(m.at("fixed:lstm").first, m.at("fixed:pi").first) << sc;
  }
  const auto lstm_vs_tuned = [&](const std::string& sc) {
    return mean.at(sc).at("fixed:lstm").first - mean.at(sc).at("fixed:pi_tuned").first;
  };
  EXPECT_LT(lstm_vs_tuned("paper-load-ramp-leak"), 0.0);
  EXPECT_LT(lstm_vs_tuned("oos-mid-load-move-leak"), 0.0);
  EXPECT_GT(lstm_vs_tuned("oos-low-load-move-leak"), 0.0);
  EXPECT_GT(lstm_vs_tuned("oos-low-load-move-leak") + lstm_vs_tuned("oos-mid-load-move-leak"), 0.0)
      << "the out-of-sample target for fixed:lstm is now met: update docs/supervisor.md and README";
}

}  // namespace
}  // namespace hrsg::supervisor
