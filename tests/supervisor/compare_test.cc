// Tests of supervisor/compare: a comparison equals separate runs byte for
// byte, summary.json is the list of the per-run kpis.json objects, unknown
// policies are refused before any run, and two comparisons give the same bytes.
#include "supervisor/compare.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "tests/supervisor/test_files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

fs::path TestDir(const std::string& leaf) { return test_files::FreshTestDir("hrsg_compare_test", leaf); }

using test_files::Slurp;

/// Every regular file under `root`, by relative path, with its bytes.
std::map<std::string, std::string> Tree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) files[fs::relative(e.path(), root).string()] = Slurp(e.path());
  return files;
}

std::vector<scenarios::Scenario> TwoScenarios() {
  const auto leak = scenarios::ParseScenario(R"(
name = "cmp-leak"
duration_s = 600.0
dt_s = 1.0
seed = 21
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 150.0
size_kg_s = 0.3
[kpi]
from_s = 150.0
)",
                                             "cmp-leak.toml");
  const auto ramp = scenarios::ParseScenario(R"(
name = "cmp-ramp"
duration_s = 500.0
dt_s = 1.0
seed = 22
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [100, 530.0], [250, 550.0]]
steam_flow_kg_s = [[0, 65.0]]
[kpi]
from_s = 100.0
)",
                                             "cmp-ramp.toml");
  return {leak, ramp};
}

const std::vector<std::string> kPolicies{"fixed:pi", "fault:pinn", "predicted-cost"};

TEST(ComparePolicies, EqualsSeparateRunsByteForByte) {
  const fs::path out = TestDir("cmp");
  CompareOptions co;
  co.policies = kPolicies;
  co.out_dir = out.string();
  co.threads = 2;
  const auto results = ComparePolicies(TwoScenarios(), co);
  ASSERT_EQ(results.size(), 6u);
  const auto summary = nlohmann::json::parse(Slurp(out / "summary.json"));
  ASSERT_TRUE(summary.is_array());
  ASSERT_EQ(summary.size(), 6u);
  size_t i = 0;
  for (const auto& sc : TwoScenarios())
    for (const auto& policy : kPolicies) {
      const fs::path alone = TestDir("alone") / sc.name / PolicyFolder(policy);
      RunOptions ro;
      ro.policy = policy;
      ro.out_dir = alone.string();
      const RunResult r = RunScenario(sc, ro);
      const fs::path in_cmp = out / sc.name / PolicyFolder(policy);
      for (const char* f : {"timeseries.csv", "events.csv", "kpis.json"})
        EXPECT_EQ(Slurp(in_cmp / f), Slurp(alone / f)) << sc.name << " / " << policy << " / " << f;
      EXPECT_EQ(summary[i], nlohmann::json::parse(Slurp(alone / "kpis.json"))) << i;
      EXPECT_EQ(results[i].scenario, sc.name);
      EXPECT_EQ(results[i].policy, policy);
      EXPECT_EQ(results[i].kpis.iae_c_s, r.kpis.iae_c_s);
      ++i;
    }
  EXPECT_TRUE(fs::exists(out / "summary.csv"));
  EXPECT_TRUE(fs::exists(out / "summary.md"));
}

TEST(ComparePolicies, AccommodationFlagReachesEveryRun) {
  const fs::path out = TestDir("acc");
  CompareOptions co;
  co.policies = {"fixed:pi"};
  co.out_dir = out.string();
  co.accommodate = true;
  const auto sc = TwoScenarios();
  ComparePolicies({sc[0]}, co);
  RunOptions ro;
  ro.policy = "fixed:pi";
  ro.accommodate = true;
  ro.out_dir = TestDir("acc-alone").string();
  RunScenario(sc[0], ro);
  EXPECT_EQ(Slurp(out / "cmp-leak" / "fixed_pi" / "timeseries.csv"), Slurp(fs::path(ro.out_dir) / "timeseries.csv"));
  const auto k = nlohmann::json::parse(Slurp(out / "cmp-leak" / "fixed_pi" / "kpis.json"));
  EXPECT_EQ(k.at("accommodate"), true);
  EXPECT_NE(Slurp(out / "cmp-leak" / "fixed_pi" / "events.csv").find("accommodation_on"), std::string::npos);
}

TEST(ComparePolicies, UnknownPolicyRefusedBeforeAnyRun) {
  const fs::path out = TestDir("unknown");
  CompareOptions co;
  co.policies = {"fixed:pi", "fixed:nonesuch"};
  co.out_dir = out.string();
  try {
    ComparePolicies(TwoScenarios(), co);
    ADD_FAILURE() << "accepted an unknown policy";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fixed:nonesuch"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fixed:pi"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(out)) << "nothing may be written before the refusal";
}

TEST(ComparePolicies, TwoComparisonsGiveTheSameBytes) {
  CompareOptions co;
  co.policies = kPolicies;
  co.out_dir = TestDir("det1").string();
  co.threads = 2;
  ComparePolicies(TwoScenarios(), co);
  CompareOptions co2 = co;
  co2.out_dir = TestDir("det2").string();
  co2.threads = 1;  // a different schedule must not matter either
  ComparePolicies(TwoScenarios(), co2);
  const auto a = Tree(co.out_dir), b = Tree(co2.out_dir);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.size(), 3u + 6u * 4u);  // summary x 3; per run: timeseries, events, kpis, manifest
  for (const auto& [path, bytes] : a) {
    ASSERT_TRUE(b.count(path)) << path;
    EXPECT_EQ(bytes, b.at(path)) << path;
  }
}

}  // namespace
}  // namespace hrsg::supervisor
