// Tests of studies/sweep: the seed list grammar and its errors, the
// statistics against closed forms (exact binomial sums, a hand-computed
// sample sd) and with non-finite KPIs, the baseline choice, a sweep equal to
// separate runs with the seed set (byte for byte, per-seed summaries
// included) and read back from its folder bit for bit, no stale summary after a failed run, refusals before any run,
// and a run with a seed in place of its scenario's reproduced by rerun.
#include "studies/sweep.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/compare.h"
#include "supervisor/manifest.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

namespace fs = std::filesystem;

fs::path TestDir(const std::string& leaf) { return ::hrsg::test_support::FreshTestDir("hrsg_sweep_test", leaf); }

using ::hrsg::test_support::Slurp;

std::string ErrorOf(const std::string& spec) {
  try {
    ParseSeedList(spec);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// ------------------------------------------------------------- seed lists

TEST(SeedList, ParsesSeedsAndInclusiveRangesInOrder) {
  EXPECT_EQ(ParseSeedList("1-3,7"), (std::vector<std::uint64_t>{1, 2, 3, 7}));
  EXPECT_EQ(ParseSeedList(" 42 "), (std::vector<std::uint64_t>{42}));
  EXPECT_EQ(ParseSeedList("9, 4 - 5,0"), (std::vector<std::uint64_t>{9, 4, 5, 0}));
  EXPECT_EQ(ParseSeedList("5-5"), (std::vector<std::uint64_t>{5}));
  EXPECT_EQ(ParseSeedList("9223372036854775807"), (std::vector<std::uint64_t>{9223372036854775807ull}));
  EXPECT_EQ(ParseSeedList("0-9999").size(), kMaxSweepSeeds);
}

TEST(SeedList, RefusesBadListsNamingTheToken) {
  struct Case {
    std::string spec, needle;
  };
  for (const Case& c : std::vector<Case>{{"", "empty list"},
                                         {"  ", "empty list"},
                                         {"1,,2", "empty item"},
                                         {"1,", "empty item"},
                                         {"abc", "'abc'"},
                                         {"1.5", "'1.5'"},
                                         {"-3", "'-3'"},
                                         {"3-1", "'3-1' runs backwards"},
                                         {"1-", "'1-'"},
                                         {"2--4", "'2--4'"},
                                         {"1-3,2", "seed 2 is listed twice"},
                                         {"7,7", "seed 7 is listed twice"},
                                         {"9223372036854775808", "'9223372036854775808'"},
                                         {"0-10000", "more than 10000 seeds"},
                                         {"0-5000,6000-11000", "more than 10000 seeds"}}) {
    const std::string e = ErrorOf(c.spec);
    EXPECT_NE(e.find("--seeds"), std::string::npos) << "'" << c.spec << "': " << e;
    EXPECT_NE(e.find(c.needle), std::string::npos) << "'" << c.spec << "': " << e;
  }
}

TEST(SeedList, CompactFormJoinsRunsAndRoundTrips) {
  const std::vector<std::uint64_t> s{1, 2, 3, 7, 9, 10, 12};
  EXPECT_EQ(FormatSeedList(s), "1-3,7,9,10,12");
  EXPECT_EQ(ParseSeedList(FormatSeedList(s)), s);
  EXPECT_EQ(FormatSeedList({5}), "5");
  EXPECT_EQ(FormatSeedList({}), "");
}

// ------------------------------------------------------------- statistics

TEST(SweepStatistics, SpreadMatchesHandComputedValues) {
  // {3, 1, 2, 10}: median (2 + 3) / 2, mean 4, squared deviations 1 + 9 + 4 + 36 = 50 over n - 1 = 3.
  const Spread s = SpreadOf({3.0, 1.0, 2.0, 10.0});
  EXPECT_EQ(s.n, 4);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.mean, 4.0);
  EXPECT_NEAR(s.sd, std::sqrt(50.0 / 3.0), 1e-12);
  EXPECT_EQ(s.min, 1.0);
  EXPECT_EQ(s.max, 10.0);
  const Spread odd = SpreadOf({5.0, -1.0, 2.0});
  EXPECT_EQ(odd.median, 2.0);
  const Spread one = SpreadOf({7.0});
  EXPECT_EQ(one.median, 7.0);
  EXPECT_TRUE(std::isnan(one.sd)) << "a sample sd of one value is undefined";
  const Spread none = SpreadOf({});
  EXPECT_EQ(none.n, 0);
  EXPECT_TRUE(std::isnan(none.median) && std::isnan(none.mean));
}

TEST(SweepStatistics, NonFiniteValuesAreCountedAndLeftOut) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  // The finite values are {4, 3, 2, 1}: a NaN anywhere must not disturb their order statistics.
  for (const std::vector<double>& v : {std::vector<double>{nan, 4.0, 3.0, 2.0, 1.0, inf},
                                       std::vector<double>{4.0, nan, 3.0, -inf, 2.0, 1.0},
                                       std::vector<double>{1.0, 2.0, 3.0, 4.0, nan, nan}}) {
    const Spread s = SpreadOf(v);
    EXPECT_EQ(s.n, 4);
    EXPECT_EQ(s.nonfinite, 2);
    EXPECT_EQ(s.min, 1.0);
    EXPECT_EQ(s.max, 4.0);
    EXPECT_DOUBLE_EQ(s.median, 2.5);
    EXPECT_DOUBLE_EQ(s.mean, 2.5);
  }
  const Spread all_bad = SpreadOf({nan, inf});
  EXPECT_EQ(all_bad.n, 0);
  EXPECT_EQ(all_bad.nonfinite, 2);
  EXPECT_TRUE(std::isnan(all_bad.median));
  // Paired: an infinite difference counts by its sign, a NaN one in none; the mean is over the finite ones.
  const Paired p = PairedOf({1.0, inf, nan, 3.0}, {2.0, 1.0, 1.0, 1.0});
  EXPECT_EQ(p.lower, 1);
  EXPECT_EQ(p.higher, 2);
  EXPECT_EQ(p.ties, 0);
  EXPECT_EQ(p.n, 2);
  EXPECT_DOUBLE_EQ(p.mean_diff, 0.5);
}

TEST(SweepStatistics, SignTestEqualsExactBinomialSums) {
  // References: exact rational sums 2 * sum_{i<=k} C(m, i) / 2^m (Python fractions.Fraction).
  EXPECT_NEAR(SignTestP(9, 1), 11.0 / 512.0, 1e-15);
  EXPECT_NEAR(SignTestP(1, 9), 11.0 / 512.0, 1e-15);
  EXPECT_NEAR(SignTestP(10, 0), 1.0 / 512.0, 1e-15);
  EXPECT_NEAR(SignTestP(15, 5), 5425.0 / 131072.0, 1e-14);
  EXPECT_NEAR(SignTestP(11, 9), 215955.0 / 262144.0, 1e-14);
  EXPECT_NEAR(SignTestP(60, 40), 0.05688793364098079, 1e-12);
  EXPECT_EQ(SignTestP(5, 5), 1.0);  // 2 P(X <= 5) > 1 is capped
  EXPECT_EQ(SignTestP(0, 1), 1.0);
  EXPECT_EQ(SignTestP(0, 0), 1.0);
  EXPECT_GT(SignTestP(3000, 3000), 0.99);  // large m stays finite (log-space sum)
  EXPECT_LT(SignTestP(3300, 2700), 1e-12);
  EXPECT_THROW(SignTestP(-1, 3), std::invalid_argument);
}

TEST(SweepStatistics, PairedCountsAndDifferences) {
  const Paired p = PairedOf({1.0, 5.0, 3.0, 2.0}, {2.0, 4.0, 3.0, 4.0});  // diffs -1, +1, 0, -2
  EXPECT_EQ(p.n, 4);
  EXPECT_EQ(p.lower, 2);
  EXPECT_EQ(p.ties, 1);
  EXPECT_EQ(p.higher, 1);
  EXPECT_DOUBLE_EQ(p.mean_diff, -0.5);
  EXPECT_NEAR(p.sd_diff, std::sqrt((0.25 + 2.25 + 0.25 + 2.25) / 3.0), 1e-12);
  EXPECT_DOUBLE_EQ(p.sign_test_p, SignTestP(2, 1));
  EXPECT_THROW(PairedOf({1.0}, {1.0, 2.0}), std::invalid_argument);
}

RunResult Fake(const std::string& sc, const std::string& po, std::uint64_t seed, double iae, double mo) {
  RunResult r;
  r.scenario = sc;
  r.policy = po;
  r.seed = seed;
  r.kpis.iae_c_s = iae;
  r.kpis.max_overshoot_c = mo;
  return r;
}

TEST(SweepStatistics, DefaultBaselineIsTheFixedPolicyWithTheLowestMedianIae) {
  const std::vector<std::uint64_t> seeds{1, 2, 3};
  std::vector<RunResult> runs;
  // fixed:pi median 10, fixed:pinn median 8 (mean 20: an outlier must not decide), transient:pinn median 5.
  const double pi[] = {10, 10, 11}, pinn[] = {8, 7, 45}, tr[] = {5, 6, 4};
  for (int k = 0; k < 3; ++k) {
    runs.push_back(Fake("s", "fixed:pi", seeds[k], pi[k], 0.1));
    runs.push_back(Fake("s", "fixed:pinn", seeds[k], pinn[k], 0.3));
    runs.push_back(Fake("s", "transient:pinn", seeds[k], tr[k], 0.3 - 0.01 * k));
  }
  const auto sw = SweepStatistics(runs, seeds, {"s"}, {"fixed:pi", "fixed:pinn", "transient:pinn"}, "");
  ASSERT_EQ(sw.baselines, std::vector<std::string>{"fixed:pinn"});
  ASSERT_EQ(sw.rows.size(), 3u);
  EXPECT_TRUE(sw.rows[1].is_baseline);
  EXPECT_EQ(sw.rows[1].iae_vs_baseline.n, 0);
  const SweepRow& t = sw.rows[2];
  EXPECT_EQ(t.iae_vs_baseline.lower, 3);
  EXPECT_DOUBLE_EQ(t.iae_vs_baseline.mean_diff, ((5 - 8) + (6 - 7) + (4 - 45)) / 3.0);
  EXPECT_EQ(t.overshoot_vs_baseline.ties, 1);  // seed 1: 0.3 against 0.3
  EXPECT_EQ(t.overshoot_vs_baseline.lower, 2);
  EXPECT_DOUBLE_EQ(t.iae_c_s.median, 5.0);

  const auto named = SweepStatistics(runs, seeds, {"s"}, {"fixed:pi", "fixed:pinn", "transient:pinn"}, "fixed:pi");
  EXPECT_EQ(named.baselines[0], "fixed:pi");
  EXPECT_TRUE(named.rows[0].is_baseline);
  EXPECT_EQ(named.rows[2].iae_vs_baseline.lower, 3);

  const auto no_fixed = SweepStatistics(runs, seeds, {"s"}, {"transient:pinn", "fixed:pinn"}, "");
  EXPECT_EQ(no_fixed.baselines[0], "fixed:pinn");
  const auto none_fixed = SweepStatistics(runs, seeds, {"s"}, {"transient:pinn"}, "");
  EXPECT_EQ(none_fixed.baselines[0], "transient:pinn") << "without a fixed policy, the first is the baseline";

  EXPECT_THROW(SweepStatistics(runs, seeds, {"s"}, {"fixed:pi"}, "fixed:lstm"), std::invalid_argument);
  std::vector<RunResult> twice = runs;
  twice.push_back(runs.front());
  try {
    SweepStatistics(twice, seeds, {"s"}, {"fixed:pi", "fixed:pinn", "transient:pinn"}, "");
    ADD_FAILURE() << "accepted a repeated run";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("two runs of s / fixed:pi with seed 1"), std::string::npos) << e.what();
  }
  runs.pop_back();  // transient:pinn, seed 3
  try {
    SweepStatistics(runs, seeds, {"s"}, {"fixed:pi", "transient:pinn"}, "");
    ADD_FAILURE() << "accepted a missing run";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("transient:pinn with seed 3"), std::string::npos) << e.what();
  }
}

TEST(SweepStatistics, EveryFixedMedianNanFallsBackToTheFirstFixedPolicyAndTheTableSaysNa) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<RunResult> runs;
  for (std::uint64_t seed : {1u, 2u}) {
    runs.push_back(Fake("s", "transient:pinn", seed, 5.0, 0.2));
    runs.push_back(Fake("s", "fixed:pi", seed, nan, 0.1));
    runs.push_back(Fake("s", "fixed:lstm", seed, nan, 0.1));
  }
  const auto sw = SweepStatistics(runs, {1, 2}, {"s"}, {"transient:pinn", "fixed:pi", "fixed:lstm"}, "");
  EXPECT_EQ(sw.baselines[0], "fixed:pi");
  EXPECT_EQ(sw.rows[1].iae_c_s.nonfinite, 2);
  const std::string md = SweepTable(sw);
  EXPECT_NE(md.find("| fixed:pi | n/a | n/a ± n/a |"), std::string::npos) << md;
  EXPECT_NE(md.find("- fixed:pi: 2 non-finite IAE value(s) left out of its statistics"), std::string::npos) << md;
  EXPECT_NE(md.find("| fixed:lstm | n/a |"), std::string::npos) << md;
}

// ------------------------------------------------------------- whole sweeps

scenarios::Scenario Leak() {
  return scenarios::ParseScenario(R"(
name = "sw-leak"
duration_s = 400.0
dt_s = 1.0
seed = 21
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 100.0
size_kg_s = 0.3
[kpi]
from_s = 100.0
)",
                                  "sw-leak.toml");
}

scenarios::Scenario Ramp() {
  return scenarios::ParseScenario(R"(
name = "sw-ramp"
duration_s = 300.0
dt_s = 1.0
seed = 22
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [100, 530.0], [200, 545.0]]
steam_flow_kg_s = [[0, 65.0]]
[kpi]
from_s = 100.0
)",
                                  "sw-ramp.toml");
}

const std::vector<std::string> kPolicies{"fixed:pi", "transient:pinn"};
const std::vector<std::uint64_t> kSeeds{4, 9};

TEST(SeedSweep, EqualsSeparateRunsWithTheSeedSetAndWritesEverySummary) {
  const fs::path out = TestDir("sweep");
  SweepOptions so;
  so.compare.policies = kPolicies;
  so.compare.out_dir = out.string();
  so.compare.threads = 2;
  so.seeds = kSeeds;
  const SweepResult sw = SeedSweep({Leak(), Ramp()}, so);
  ASSERT_EQ(sw.runs.size(), 8u);
  EXPECT_EQ(sw.baselines, (std::vector<std::string>{"fixed:pi", "fixed:pi"}));

  size_t i = 0;
  for (const auto seed : kSeeds) {
    std::vector<scenarios::Scenario> both{Leak(), Ramp()};
    for (auto& sc : both) sc.seed = seed;
    // The seed's folder is what a plain comparison of the re-seeded scenarios writes.
    CompareOptions co;
    co.policies = kPolicies;
    co.out_dir = TestDir("plain_" + std::to_string(seed)).string();
    ComparePolicies(both, co);
    const fs::path mine = out / ("seed_" + std::to_string(seed));
    for (const char* f : {"summary.json", "summary.csv", "summary.md"})
      EXPECT_EQ(Slurp(mine / f), Slurp(fs::path(co.out_dir) / f)) << seed << " / " << f;
    for (const auto& sc : both) {
      for (const auto& policy : kPolicies) {
        // Results come seed-major, then scenario, then policy.
        EXPECT_EQ(sw.runs[i].seed, seed);
        EXPECT_EQ(sw.runs[i].scenario, sc.name);
        EXPECT_EQ(sw.runs[i].policy, policy);
        ++i;
        RunOptions ro;
        ro.policy = policy;
        ro.out_dir = TestDir("alone").string();
        const RunResult r = RunScenario(sc, ro);
        EXPECT_EQ(r.seed, seed);
        EXPECT_EQ(r.kpis.iae_c_s, sw.runs[i - 1].kpis.iae_c_s);
        for (const char* f : {"timeseries.csv", "events.csv", "kpis.json", "manifest.json"})
          EXPECT_EQ(Slurp(mine / sc.name / PolicyFolder(policy) / f), Slurp(fs::path(ro.out_dir) / f))
              << seed << " / " << sc.name << " / " << policy << " / " << f;
      }
    }
  }
  // The seed takes effect: two seeds, two noise realisations.
  EXPECT_NE(Slurp(out / "seed_4" / "sw-leak" / "fixed_pi" / "timeseries.csv"),
            Slurp(out / "seed_9" / "sw-leak" / "fixed_pi" / "timeseries.csv"));
  EXPECT_NE(sw.runs[0].kpis.iae_c_s, sw.runs[4].kpis.iae_c_s);

  // sweep.csv: a header and one row per run, seed first.
  const std::vector<std::string> lines = ::hrsg::test_support::ReadLines(out / "sweep.csv");
  ASSERT_EQ(lines.size(), 9u);
  EXPECT_EQ(lines[0], "seed," + SummaryCsvHeader());
  EXPECT_EQ(lines[1], "4," + SummaryCsvRow(sw.runs[0]));
  EXPECT_EQ(lines[8], "9," + SummaryCsvRow(sw.runs[7]));

  // sweep.json holds the statistics SweepStatistics computes from the runs.
  const auto j = nlohmann::json::parse(Slurp(out / "sweep.json"));
  EXPECT_EQ(j.at("seed_list"), "4,9");
  EXPECT_EQ(j.at("seeds"), nlohmann::json::array({4, 9}));
  EXPECT_EQ(j.at("baseline_option"), "");  // chosen from the runs
  const auto& rows = j.at("scenarios").at(0).at("policies");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_TRUE(rows[0].at("baseline").get<bool>());
  EXPECT_TRUE(rows[0].at("iae_vs_baseline").is_null());
  EXPECT_EQ(j.at("scenarios").at(0).at("scenario"), "sw-leak");
  const double iae_tr_4 = sw.runs[1].kpis.iae_c_s, iae_tr_9 = sw.runs[5].kpis.iae_c_s;
  EXPECT_DOUBLE_EQ(rows[1].at("iae_c_s").at("mean").get<double>(), 0.5 * (iae_tr_4 + iae_tr_9));
  const double d4 = iae_tr_4 - sw.runs[0].kpis.iae_c_s, d9 = iae_tr_9 - sw.runs[4].kpis.iae_c_s;
  EXPECT_DOUBLE_EQ(rows[1].at("iae_vs_baseline").at("mean_diff").get<double>(), 0.5 * (d4 + d9));
  EXPECT_EQ(rows[1].at("iae_vs_baseline").at("lower").get<int>(), (d4 < 0) + (d9 < 0));
  const std::string md = Slurp(out / "sweep.md");
  EXPECT_NE(md.find("### sw-leak: seeds 4,9 (n = 2), paired against fixed:pi"), std::string::npos) << md;
  EXPECT_NE(md.find("| transient:pinn |"), std::string::npos) << md;

  // Read back from the folder: the same runs' KPIs, bit for bit, and so the
  // same statistics and the same sweep.md.
  const SweepResult back = ReadSweep(out);
  EXPECT_EQ(back.seeds, sw.seeds);
  EXPECT_EQ(back.scenarios, sw.scenarios);
  EXPECT_EQ(back.policies, sw.policies);
  EXPECT_EQ(back.baselines, sw.baselines);
  EXPECT_EQ(back.plant, "truth");
  EXPECT_FALSE(back.accommodate);
  ASSERT_EQ(back.runs.size(), sw.runs.size());
  for (size_t k = 0; k < sw.runs.size(); ++k) {
    EXPECT_EQ(back.runs[k].seed, sw.runs[k].seed);
    EXPECT_EQ(back.runs[k].kpis.iae_c_s, sw.runs[k].kpis.iae_c_s) << k;
    EXPECT_EQ(back.runs[k].kpis.max_overshoot_c, sw.runs[k].kpis.max_overshoot_c) << k;
    EXPECT_EQ(back.runs[k].kpis.settling_time_s, sw.runs[k].kpis.settling_time_s) << k;
    EXPECT_EQ(back.runs[k].kpis.control_effort_variance, sw.runs[k].kpis.control_effort_variance) << k;
    EXPECT_EQ(back.runs[k].switch_count, sw.runs[k].switch_count) << k;
  }
  ASSERT_EQ(back.rows.size(), sw.rows.size());
  for (size_t k = 0; k < sw.rows.size(); ++k) {
    EXPECT_EQ(back.rows[k].iae_c_s.mean, sw.rows[k].iae_c_s.mean) << k;
    EXPECT_EQ(back.rows[k].iae_vs_baseline.mean_diff, sw.rows[k].iae_vs_baseline.mean_diff) << k;
    EXPECT_EQ(SweepTableCells(back.rows[k]), SweepTableCells(sw.rows[k])) << k;
  }
  EXPECT_EQ(SweepTable(back), md);
}

TEST(SeedSweep, AFailedRunLeavesNoSummaryOfThisOrAnEarlierSweepOrComparison) {
  const fs::path out = TestDir("stale");
  SweepOptions so;
  so.compare.policies = kPolicies;
  so.compare.out_dir = out.string();
  so.seeds = {4, 5, 6};
  SeedSweep({Leak()}, so);  // an earlier sweep of three seeds
  CompareOptions co = so.compare;
  ComparePolicies({Leak()}, co);  // and an earlier plain comparison in the same folder
  ASSERT_TRUE(fs::exists(out / "summary.json"));
  ASSERT_TRUE(fs::exists(out / "seed_6" / "summary.json"));
  // A plain comparison removed the sweep's own files.
  EXPECT_FALSE(fs::exists(out / "sweep.json"));
  SeedSweep({Leak()}, so);
  EXPECT_FALSE(fs::exists(out / "summary.json")) << "a sweep removes a comparison's summaries";
  ASSERT_TRUE(fs::exists(out / "sweep.json"));

  // Now a sweep of seeds 4-5 where one run cannot write its folder (a file is in the way).
  fs::remove_all(out / "seed_5" / "sw-leak" / "transient_pinn");
  std::ofstream(out / "seed_5" / "sw-leak" / "transient_pinn") << "in the way\n";
  so.seeds = {4, 5};
  try {
    SeedSweep({Leak()}, so);
    ADD_FAILURE() << "a failed run went unreported";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sw-leak (seed 5) / transient:pinn"), std::string::npos) << e.what();
  }
  for (const fs::path& f : {out / "sweep.json", out / "sweep.md", out / "sweep.csv", out / "summary.json",
                            out / "seed_4" / "summary.json", out / "seed_5" / "summary.json",
                            out / "seed_6" / "summary.json"})
    EXPECT_FALSE(fs::exists(f)) << f << " survived a failed sweep";
}

TEST(SeedSweep, RefusesBadRequestsBeforeAnyRun) {
  auto refused = [](SweepOptions so, const std::string& needle) {
    const fs::path out = TestDir("refused");
    so.compare.out_dir = out.string();
    try {
      SeedSweep({Leak()}, so);
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(out)) << needle << ": nothing may be written before the refusal";
  };
  SweepOptions so;
  so.compare.policies = kPolicies;
  so.seeds = kSeeds;
  SweepOptions bad = so;
  bad.baseline = "fixed:lstm";
  refused(bad, "--baseline: 'fixed:lstm'");
  bad = so;
  bad.seeds.clear();
  refused(bad, "--seeds: empty");
  bad = so;
  bad.seeds = {3, 3};
  refused(bad, "--seeds: seed 3 is listed twice");
  bad = so;
  bad.seeds = {scenarios::kSeedLimit};
  refused(bad, "is not below 2^63");
  bad = so;
  bad.seeds.resize(kMaxSweepSeeds + 1);
  for (size_t k = 0; k < bad.seeds.size(); ++k) bad.seeds[k] = k;
  refused(bad, "more than 10000 seeds");
  bad = so;
  bad.compare.policies = {"fixed:pi", "fixed:nonesuch"};
  refused(bad, "fixed:nonesuch");
  bad = so;
  bad.compare.policies = {"fixed:pi", "fixed:pi"};
  refused(bad, "policy 'fixed:pi' is listed twice");
}

TEST(SeedSweep, ARunWithASeedInPlaceOfItsScenariosIsReproducedByRerun) {
  const fs::path dir = TestDir("reseeded");
  fs::create_directories(dir);
  const fs::path file = dir / "short.toml";
  std::ofstream(file) << "name = \"short\"\nduration_s = 150.0\ndt_s = 1.0\nseed = 3\n"
                         "[signals]\nsetpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, 530.0]]\n"
                         "steam_flow_kg_s = [[0, 65.0]]\n"
                         "[[faults]]\nkind = \"sensor_frozen\"\nchannel = \"steam_flow\"\nstart_s = 60.0\nend_s = 90.0\n";
  scenarios::Scenario sc = scenarios::LoadScenario(file.string());
  sc.seed = 77;
  RunOptions ro;
  ro.policy = "fault:pinn";
  ro.out_dir = (dir / "run").string();
  EXPECT_EQ(RunScenario(sc, ro).seed, 77u);
  const auto m = nlohmann::json::parse(Slurp(dir / "run" / "manifest.json"));
  EXPECT_EQ(m.at("master_seed"), 77);
  // The file's text is kept (its sensor fault cannot be rebuilt without it), with the seed used beside it.
  EXPECT_TRUE(m.at("config").at("scenario").at("text").is_string());
  EXPECT_EQ(m.at("config").at("scenario").at("loaded").at("seed"), 77);
  const RerunReport r = Rerun(dir / "run", dir / "again");
  EXPECT_TRUE(r.Match()) << FormatRerun(r);
  EXPECT_EQ(r.config_sha256_now, r.config_sha256);
  // And the seed mattered: the scenario's own seed gives other bytes.
  RunOptions own = ro;
  own.out_dir = (dir / "own").string();
  RunScenario(scenarios::LoadScenario(file.string()), own);
  EXPECT_NE(Slurp(dir / "own" / "timeseries.csv"), Slurp(dir / "run" / "timeseries.csv"));
}

}  // namespace
}  // namespace hrsg::studies
