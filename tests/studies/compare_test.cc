// Tests of supervisor/compare: a comparison equals separate runs byte for
// byte, summary.json is the list of the per-run kpis.json objects, unknown
// policies are refused before any run, two comparisons give the same bytes,
// and policy-file variants are one row each, equal to separate runs with
// their parameters, with safe and unique folders.
#include "studies/compare.h"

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
#include "supervisor/manifest.h"
#include "supervisor/runner.h"
#include "studies/sweep.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

namespace fs = std::filesystem;

fs::path TestDir(const std::string& leaf) { return ::hrsg::test_support::FreshTestDir("hrsg_compare_test", leaf); }

using ::hrsg::test_support::Slurp;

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

// summary.csv carries every column summary.md shows (issue 22): the
// policy's markers as columns, the detection and the sizing; and summary.md
// says what Ts = 0 means.
TEST(CompareSummary, CsvCarriesEveryColumnOfTheMarkdownTable) {
  RunResult r;
  r.scenario = "s";
  r.policy = "fixed:pi";
  r.plant = "truth";
  r.accommodate = true;
  r.anti_windup = false;
  r.kpis.iae_c_s = 12.5;
  r.kpis.settling_time_s = 0.0;
  r.fault.detected = true;
  r.fault.detection_delay_s = 7.0;
  r.fault.false_alarms = 2;
  r.fault.f_hat_final_kg_s = 0.245;
  r.fault.f_true_kg_s = 0.25;
  const std::vector<std::string> header = test_support::SplitCsvLine(SummaryCsvHeader());
  const std::vector<std::string> row = test_support::SplitCsvLine(SummaryCsvRow(r));
  ASSERT_EQ(header.size(), row.size());
  std::map<std::string, std::string> cell;
  for (size_t i = 0; i < header.size(); ++i) cell[header[i]] = row[i];
  EXPECT_EQ(cell.at("accommodate"), "1");
  EXPECT_EQ(cell.at("anti_windup"), "0");
  EXPECT_EQ(cell.at("leak_detected"), "1");
  EXPECT_EQ(cell.at("detection_delay_s"), "7");
  EXPECT_EQ(cell.at("false_alarms"), "2");
  EXPECT_EQ(cell.at("f_hat_final_kg_s"), "0.245");
  EXPECT_EQ(cell.at("f_true_kg_s"), "0.25");
  EXPECT_EQ(cell.at("settling_time_s"), "0");
  const std::string md = KpiTable({r});
  EXPECT_NE(md.find("| s | fixed:pi +acc noAW | 12.5 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 0 (in band) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| yes | 7 | 2 | 0.245 | 0.250 |"), std::string::npos) << md;

  r.fault.detected = false;
  r.fault.detection_delay_s.reset();
  r.kpis.settling_time_s.reset();
  const std::vector<std::string> undetected = test_support::SplitCsvLine(SummaryCsvRow(r));
  for (size_t i = 0; i < header.size(); ++i) cell[header[i]] = undetected[i];
  EXPECT_EQ(cell.at("leak_detected"), "0");
  EXPECT_EQ(cell.at("detection_delay_s"), "");  // empty: not detected
  EXPECT_EQ(cell.at("settling_time_s"), "");    // empty: never settled
  EXPECT_NE(KpiTable({r}).find("| never |"), std::string::npos);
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
  // summary x 3; per run: timeseries, events, kpis, manifest, and its cells/
  // file; cells.manifest and accounting.json (studies/distributed.h)
  EXPECT_EQ(a.size(), 3u + 6u * 5u + 2u);
  for (const auto& [path, bytes] : a) {
    ASSERT_TRUE(b.count(path)) << path;
    if (fs::path(path).filename() == "accounting.json") continue;  // the threads and wall times of the process
    EXPECT_EQ(bytes, b.at(path)) << path;
  }
}

// ---------------------------------------------------------------- variants

std::vector<PolicyVariant> TwoVariants() {
  return {{"frozen", scenarios::ParsePolicyFile("[supervisor]\npolicy = \"fixed:pinn\"\npinn_learning = 0\n",
                                                "pinn_ablation/frozen.toml")},
          {"no_physics", scenarios::ParsePolicyFile("[supervisor]\npinn_mu = 0\n", "pinn_ablation/no_physics.toml")}};
}

TEST(ComparePolicies, VariantsAreOneRowEachAndEqualSeparateRunsWithTheirParameters) {
  const fs::path out = TestDir("variants");
  CompareOptions co;
  co.policies = {"fixed:pi", "fixed:pinn"};
  co.variants = TwoVariants();
  co.out_dir = out.string();
  co.threads = 2;
  const std::vector<scenarios::Scenario> scs{TwoScenarios()[0]};
  const auto results = ComparePolicies(scs, co);
  const std::vector<std::string> rows{"fixed:pi@frozen", "fixed:pi@no_physics", "fixed:pinn@frozen",
                                      "fixed:pinn@no_physics"};
  ASSERT_EQ(results.size(), rows.size());
  const auto summary = nlohmann::json::parse(Slurp(out / "summary.json"));
  ASSERT_EQ(summary.size(), rows.size());
  const std::string csv = Slurp(out / "summary.csv"), md = Slurp(out / "summary.md");
  for (size_t i = 0; i < rows.size(); ++i) {
    const PolicyVariant& v = co.variants[i % 2];
    const std::string policy = co.policies[i / 2];
    EXPECT_EQ(results[i].policy, rows[i]);
    EXPECT_EQ(summary[i].at("policy"), rows[i]);
    EXPECT_NE(csv.find("cmp-leak," + rows[i] + ",truth,"), std::string::npos) << csv;
    EXPECT_NE(md.find("| cmp-leak | " + rows[i] + " |"), std::string::npos) << md;
    // The folder is the row's, and its run is the one `hrsg run` gives with
    // the variant's parameters (its policy name is not used).
    const fs::path in_cmp = out / "cmp-leak" / PolicyFolder(rows[i]);
    EXPECT_EQ(in_cmp.filename().string(), PolicyFolder(policy) + "@" + v.label);
    RunOptions ro;
    ro.policy = policy;
    ro.supervisor = v.supervisor;
    ro.supervisor.policy.reset();
    ro.supervisor.policy_where.clear();
    ro.label = v.label;
    ro.out_dir = TestDir("alone_" + std::to_string(i)).string();
    const RunResult alone = RunScenario(scs[0], ro);
    EXPECT_EQ(alone.policy, rows[i]);
    for (const char* f : {"timeseries.csv", "events.csv", "kpis.json", "manifest.json"})
      EXPECT_EQ(Slurp(in_cmp / f), Slurp(fs::path(ro.out_dir) / f)) << rows[i] << " / " << f;
    EXPECT_EQ(nlohmann::json::parse(Slurp(in_cmp / "manifest.json")).at("config").at("label"), v.label);
  }
  // The variants' parameters took effect: the frozen PINN drives exactly the
  // centre gains, the learning one does not.
  EXPECT_NE(Slurp(out / "cmp-leak" / "fixed_pinn@frozen" / "timeseries.csv"),
            Slurp(out / "cmp-leak" / "fixed_pinn@no_physics" / "timeseries.csv"));
  EXPECT_NE(results[2].kpis.iae_c_s, results[3].kpis.iae_c_s);
  // A variant run's manifest reruns it, label and all.
  const fs::path rerun = TestDir("rerun");
  const RerunReport rr = Rerun(out / "cmp-leak" / "fixed_pinn@no_physics", rerun, false);
  EXPECT_TRUE(rr.Match()) << FormatRerun(rr);
  EXPECT_EQ(nlohmann::json::parse(Slurp(rerun / "kpis.json")).at("policy"), "fixed:pinn@no_physics");
}

TEST(ComparePolicies, WithoutVariantsRowsArePoliciesAndCarryNoLabel) {
  const fs::path out = TestDir("one_file");
  CompareOptions co;
  co.policies = {"fixed:pinn"};
  co.supervisor = TwoVariants()[0].supervisor;  // one policy file: parameters, not a variant
  co.out_dir = out.string();
  const auto results = ComparePolicies({TwoScenarios()[0]}, co);
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].policy, "fixed:pinn");
  EXPECT_TRUE(fs::exists(out / "cmp-leak" / "fixed_pinn" / "kpis.json"));
  EXPECT_FALSE(nlohmann::json::parse(Slurp(out / "cmp-leak" / "fixed_pinn" / "manifest.json")).at("config").contains("label"));
}

TEST(ComparePolicies, BadOrRepeatedVariantLabelsAreRefusedBeforeAnyRun) {
  EXPECT_EQ(VariantLabelOf("scenarios/policies/pinn_ablation/no_physics_no_leak.toml"), "no_physics_no_leak");
  EXPECT_EQ(VariantLabelOf("A-1.toml"), "A-1");
  for (const std::string& bad : std::vector<std::string>{"", "a b", "..", "-x", "_x", ".hidden", "a@b", "a:b", "a,b",
                                                          "\xc3\xa9", std::string(65, 'a')}) {
    EXPECT_THROW(CheckVariantLabel(bad), std::invalid_argument) << bad;
  }
  EXPECT_NO_THROW(CheckVariantLabel(std::string(64, 'a')));
  EXPECT_THROW(VariantLabelOf("dir/a b.toml"), std::invalid_argument);
  EXPECT_THROW(VariantLabelOf("dir/.toml"), std::invalid_argument);

  auto refused = [](CompareOptions co, const std::string& needle) {
    const fs::path out = TestDir("refused");
    fs::remove_all(out);
    co.out_dir = out.string();
    try {
      ComparePolicies({TwoScenarios()[0]}, co);
      ADD_FAILURE() << "accepted (" << needle << ")";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(out)) << "nothing may be written before the refusal";
  };
  CompareOptions co;
  co.policies = {"fixed:pinn"};
  co.variants = TwoVariants();
  co.variants[1].label = "frozen";
  refused(co, "two variants are labelled 'frozen' (pinn_ablation/frozen.toml:1:1, pinn_ablation/no_physics.toml:1:1)");
  co.variants = TwoVariants();
  co.variants[0].label = "../up";
  refused(co, "variant label '../up'");
  co.variants = TwoVariants();
  co.supervisor = co.variants[0].supervisor;
  refused(co, "a policy file and variants at once");
  co.supervisor = {};
  co.variants[1].supervisor = scenarios::ParsePolicyFile("[supervisor]\ncover_exit = 0.2\n", "bad.toml");
  refused(co, "bad.toml:1:1: table 'supervisor': cover_exit must not exceed cover_enter");
}

TEST(SeedSweep, VariantsAreRowsOfTheStatisticsAndOneCanBeTheBaseline) {
  const fs::path out = TestDir("sweep_variants");
  SweepOptions so;
  so.compare.policies = {"fixed:pinn"};
  so.compare.variants = TwoVariants();
  so.compare.out_dir = out.string();
  so.compare.threads = 2;
  so.seeds = {3, 4};
  so.baseline = "fixed:pinn@frozen";
  auto sc = TwoScenarios()[1];
  const SweepResult sw = SeedSweep({sc}, so);
  EXPECT_EQ(sw.policies, (std::vector<std::string>{"fixed:pinn@frozen", "fixed:pinn@no_physics"}));
  EXPECT_EQ(sw.baselines, (std::vector<std::string>{"fixed:pinn@frozen"}));
  ASSERT_EQ(sw.rows.size(), 2u);
  EXPECT_TRUE(sw.rows[0].is_baseline);
  EXPECT_EQ(sw.rows[1].iae_vs_baseline.n, 2);
  for (const char* seed : {"seed_3", "seed_4"})
    for (const char* folder : {"fixed_pinn@frozen", "fixed_pinn@no_physics"})
      EXPECT_TRUE(fs::exists(out / seed / "cmp-ramp" / folder / "kpis.json")) << seed << "/" << folder;
  // Each seed's folder is the variant comparison of the re-seeded scenario.
  sc.seed = 4;
  CompareOptions co = so.compare;
  co.out_dir = TestDir("sweep_variants_plain").string();
  ComparePolicies({sc}, co);
  EXPECT_EQ(Slurp(out / "seed_4" / "summary.json"), Slurp(fs::path(co.out_dir) / "summary.json"));
  const SweepResult back = ReadSweep(out);
  EXPECT_EQ(back.policies, sw.policies);
  EXPECT_EQ(back.baselines, sw.baselines);
  EXPECT_EQ(back.rows[1].iae_c_s.mean, sw.rows[1].iae_c_s.mean);
  so.baseline = "fixed:pinn";  // not a row when there are variants
  so.compare.out_dir = TestDir("sweep_variants_bad").string();
  fs::remove_all(so.compare.out_dir);
  EXPECT_THROW(SeedSweep({sc}, so), std::invalid_argument);
  EXPECT_FALSE(fs::exists(so.compare.out_dir));
}

}  // namespace
}  // namespace hrsg::studies
