// Closed-loop runs end to end: RunScenario on the paper scenario under the PI
// baseline writes the documented files, the KPIs in kpis.json are those of
// timeseries.csv, two runs are byte-identical, refused runs leave no result,
// and the `hrsg` executable behaves.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

#ifndef HRSG_CLI_PATH
#error "HRSG_CLI_PATH must name the hrsg executable (tests/integration/CMakeLists.txt)"
#endif

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
const fs::path kPaper = fs::path(HRSG_SOURCE_DIR) / "scenarios" / "paper_load_ramp_leak.toml";

using ::hrsg::test_support::Slurp;

using test_support::Csv;
using test_support::ReadCsv;

class RunFolders : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("hrsg_run_test_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  static int Files(const fs::path& dir) {
    if (!fs::exists(dir)) return 0;
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
    return n;
  }
  RunResult RunPaper(const fs::path& out, const std::string& policy = "fixed:pi") {
    RunOptions opt;
    opt.policy = policy;
    opt.plant = "reduced";  // the paper's model (this slice); the CLI test below runs the default plant
    opt.out_dir = out.string();
    return RunScenario(scenarios::LoadScenario(kPaper.string()), opt);
  }
  fs::path root_;
};

TEST_F(RunFolders, PaperScenarioUnderPiWritesTheDocumentedFiles) {
  const fs::path out = root_ / "out";
  const RunResult res = RunPaper(out);
  ASSERT_TRUE(fs::exists(out / "timeseries.csv"));
  ASSERT_TRUE(fs::exists(out / "events.csv"));
  ASSERT_TRUE(fs::exists(out / "kpis.json"));
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_NE(e.path().extension(), ".partial") << e.path();

  const Csv ts = ReadCsv(out / "timeseries.csv");
  EXPECT_EQ(ts.rows.size(), 4000u);
  EXPECT_EQ(res.steps, 4000);
  for (const char* col : {"t_s", "r_c", "y_c", "u_cmd_kg_s", "e_c", "leak_true_kg_s", "active"})
    EXPECT_GE(ts.Col(col), 0) << "missing column " << col;
  for (size_t i = 0; i < ts.rows.size(); ++i) ASSERT_EQ(ts.rows[i].size(), ts.header.size()) << "row " << i + 1;
  const std::vector<double> t = ts.Numbers("t_s"), u = ts.Numbers("u_cmd_kg_s");
  for (size_t i = 0; i < u.size(); ++i) {
    ASSERT_EQ(t[i], static_cast<double>(i));
    ASSERT_TRUE(std::isfinite(u[i])) << "t " << t[i];
    ASSERT_GE(u[i], 0.0) << "t " << t[i];
    ASSERT_LE(u[i], 2.0) << "t " << t[i];
  }
  // The leak is in the plant from 1000 s (0.25 kg/s step).
  const std::vector<double> leak = ts.Numbers("leak_true_kg_s");
  EXPECT_EQ(leak[999], 0.0);
  EXPECT_EQ(leak[1001], 0.25);

  const std::string events = Slurp(out / "events.csv");
  EXPECT_EQ(events.substr(0, events.find('\n')), "seq,t_s,kind,from,to,reason,evidence");

  const nlohmann::json k = nlohmann::json::parse(Slurp(out / "kpis.json"));
  EXPECT_EQ(k.at("scenario"), "paper-load-ramp-leak");
  EXPECT_EQ(k.at("policy"), "fixed:pi");
  for (const char* key : {"iae_c_s", "max_overshoot_c", "control_effort_variance", "max_undershoot_c"})
    EXPECT_TRUE(k.at(key).is_number()) << key;
  EXPECT_TRUE(k.at("settling_time_s").is_number() || k.at("settling_time_s").is_null());
}

TEST_F(RunFolders, KpisJsonEqualsTheKpisRecomputedFromTheTimeseries) {
  const fs::path out = root_ / "out";
  RunPaper(out);
  const Csv ts = ReadCsv(out / "timeseries.csv");
  const std::vector<double> t = ts.Numbers("t_s"), r = ts.Numbers("r_c"), y = ts.Numbers("y_c"),
                            u = ts.Numbers("u_cmd_kg_s");
  // The paper's definitions, from kpi.from_s = 1000 s, band 1 C, dt 1 s.
  const double from = 1000.0, band = 1.0, dt = 1.0;
  double iae = 0.0, mo = 0.0, mu = 0.0, su = 0.0, suu = 0.0;
  int n = 0;
  std::optional<double> last_outside;
  for (size_t i = 0; i < t.size(); ++i) {
    if (t[i] < from) continue;
    const double d = y[i] - r[i];
    iae += std::abs(d) * dt;
    mo = std::max(mo, d);
    mu = std::max(mu, -d);
    if (std::abs(d) > band) last_outside = t[i];
    su += u[i];
    ++n;
  }
  const double mean = su / n;
  for (size_t i = 0; i < t.size(); ++i)
    if (t[i] >= from) suu += (u[i] - mean) * (u[i] - mean);
  const double cev = suu / n;
  const bool settled = !last_outside || *last_outside < t.back();
  const double ts_s = last_outside ? *last_outside + dt - from : 0.0;

  const nlohmann::json k = nlohmann::json::parse(Slurp(out / "kpis.json"));
  EXPECT_NEAR(k.at("iae_c_s").get<double>(), iae, 1e-9 * iae);
  EXPECT_NEAR(k.at("max_overshoot_c").get<double>(), mo, 1e-12);
  EXPECT_NEAR(k.at("max_undershoot_c").get<double>(), mu, 1e-12);
  EXPECT_NEAR(k.at("control_effort_variance").get<double>(), cev, 1e-9 * cev + 1e-15);
  if (settled) {
    ASSERT_TRUE(k.at("settling_time_s").is_number());
    EXPECT_NEAR(k.at("settling_time_s").get<double>(), ts_s, 1e-9);
  } else {
    EXPECT_TRUE(k.at("settling_time_s").is_null());
  }
  // The scenario does disturb the loop: there is something to measure.
  EXPECT_GT(iae, 1.0);
  EXPECT_GT(cev, 0.0);
}

TEST_F(RunFolders, TwoRunsAreByteIdentical) {
  RunPaper(root_ / "a");
  RunPaper(root_ / "b");
  for (const char* f : {"timeseries.csv", "events.csv", "kpis.json"}) {
    const std::string a = Slurp(root_ / "a" / f), b = Slurp(root_ / "b" / f);
    EXPECT_FALSE(a.empty()) << f;
    EXPECT_TRUE(a == b) << f << " differs between two runs";
  }
}

TEST_F(RunFolders, UnknownPolicyLeavesNoOutputInAFreshFolder) {
  const fs::path out = root_ / "fresh";
  EXPECT_THROW(RunPaper(out, "fixed:nonexistent"), std::invalid_argument);
  EXPECT_EQ(Files(out), 0);
}

TEST_F(RunFolders, UnknownPolicyDoesNotLeaveAnOldResultLookingCurrent) {
  const fs::path out = root_ / "reused";
  RunPaper(out);  // an earlier, successful run
  ASSERT_TRUE(fs::exists(out / "kpis.json"));
  EXPECT_THROW(RunPaper(out, "fixed:nonexistent"), std::invalid_argument);
  // kpis.json is the completion marker: a refused run must not leave one.
  EXPECT_FALSE(fs::exists(out / "kpis.json"));
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_NE(e.path().extension(), ".partial") << e.path();
}

// ------------------------------------------------------------ the executable

using Cli = test_support::CliResult;
using test_support::RunCli;  // tests/support/process.h

// `hrsg lstm pipeline` refuses to write a model that has not beaten the
// train-mean predictor: one epoch at a vanishing learning rate leaves the
// seeded initial network, whose outputs are not the mean gains.
TEST_F(RunFolders, LstmPipelineRefusesAModelThatHasNotLearned) {
  const fs::path model = root_ / "unlearned.json";
  const Cli c = RunCli("lstm pipeline --hours 0.5 --threads 1 --epochs 1 --lr 1e-15 --out \"" + model.string() + "\"",
                       root_);
  EXPECT_NE(c.exit_code, 0) << c.out << c.err;
  EXPECT_NE(c.err.find("refusing to write"), std::string::npos) << c.err;
  // Either reason: no epoch beat the initial weights, or the best one does
  // not beat the train-mean predictor.
  EXPECT_TRUE(c.err.find("train-mean predictor") != std::string::npos ||
              c.err.find("best_epoch 0") != std::string::npos)
      << c.err;
  EXPECT_FALSE(fs::exists(model));
  EXPECT_FALSE(fs::exists(model.string() + ".tmp"));
}

TEST_F(RunFolders, CliHelpExitsZero) {
  const Cli top = RunCli("--help", root_);
  EXPECT_EQ(top.exit_code, 0) << top.err;
  EXPECT_NE(top.out.find("run"), std::string::npos) << top.out;
  const Cli run = RunCli("run --help", root_);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("--policy"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("--out"), std::string::npos) << run.out;
}

TEST_F(RunFolders, CliWithoutASubcommandFails) { EXPECT_NE(RunCli("", root_).exit_code, 0); }

TEST_F(RunFolders, CliRunsThePaperScenario) {
  const fs::path out = root_ / "cli_out";
  const Cli c = RunCli("run \"" + kPaper.string() + "\" --policy fixed:pi --out \"" + out.string() + "\"", root_);
  EXPECT_EQ(c.exit_code, 0) << c.err;
  EXPECT_TRUE(fs::exists(out / "kpis.json"));
  EXPECT_NE(c.out.find("paper-load-ramp-leak"), std::string::npos) << c.out;  // the KPI table
}

TEST_F(RunFolders, CliBadScenarioExitsNonZeroNamingTheFileAndLeavesNoOutput) {
  const fs::path bad = root_ / "bad_scenario.toml";
  std::ofstream(bad) << "name = \"x\"\nduration_s = nan\n";
  const fs::path out = root_ / "fresh_out";
  const Cli c = RunCli("run \"" + bad.string() + "\" --out \"" + out.string() + "\"", root_);
  EXPECT_NE(c.exit_code, 0);
  EXPECT_NE(c.err.find("bad_scenario.toml"), std::string::npos) << c.err;
  EXPECT_NE(c.err.find("duration_s"), std::string::npos) << c.err;
  EXPECT_EQ(Files(out), 0);
}

TEST_F(RunFolders, CliBadScenarioDoesNotLeaveAnOldResultLookingCurrent) {
  const fs::path out = root_ / "reused";
  RunPaper(out);
  ASSERT_TRUE(fs::exists(out / "kpis.json"));
  const fs::path bad = root_ / "bad_scenario.toml";
  std::ofstream(bad) << "this is [not toml\n";
  const Cli c = RunCli("run \"" + bad.string() + "\" --out \"" + out.string() + "\"", root_);
  EXPECT_NE(c.exit_code, 0);
  EXPECT_NE(c.err.find("bad_scenario.toml"), std::string::npos) << c.err;
  EXPECT_FALSE(fs::exists(out / "kpis.json"));
}

TEST_F(RunFolders, CliMissingScenarioAndUnknownPolicyExitNonZero) {
  const fs::path out = root_ / "fresh_out";
  const Cli missing = RunCli("run \"" + (root_ / "nope.toml").string() + "\" --out \"" + out.string() + "\"", root_);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.err.find("nope.toml"), std::string::npos) << missing.err;
  const Cli policy =
      RunCli("run \"" + kPaper.string() + "\" --policy fixed:nonexistent --out \"" + out.string() + "\"", root_);
  EXPECT_NE(policy.exit_code, 0);
  EXPECT_NE(policy.err.find("fixed:nonexistent"), std::string::npos) << policy.err;
  EXPECT_EQ(Files(out), 0);
}

TEST_F(RunFolders, CliPolicyComesFromTheFlagThePolicyFileOrTheScenarioInThatOrder) {
  const fs::path sc = root_ / "short.toml";
  std::ofstream(sc) << "name = \"short\"\nduration_s = 200.0\ndt_s = 1.0\nseed = 3\n"
                       "[signals]\nsetpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, 530.0]]\n"
                       "steam_flow_kg_s = [[0, 65.0]]\n"
                       "[supervisor]\npolicy = \"fixed:lstm\"\nservo_hold_s = 100\n";
  const fs::path pf = root_ / "policy.toml";
  std::ofstream(pf) << "[supervisor]\npolicy = \"fault:pinn\"\nfault_hold_s = 60\n";
  auto policy_of = [&](const std::string& extra, const std::string& folder) {
    const fs::path out = root_ / folder;
    const Cli c = RunCli("run \"" + sc.string() + "\" " + extra + " --no-report --out \"" + out.string() + "\"", root_);
    EXPECT_EQ(c.exit_code, 0) << c.err;
    const auto k = nlohmann::json::parse(Slurp(out / "kpis.json"));
    return k.at("policy").get<std::string>();
  };
  EXPECT_EQ(policy_of("", "from_scenario"), "fixed:lstm");
  EXPECT_EQ(policy_of("--policy-file \"" + pf.string() + "\"", "from_file"), "fault:pinn");
  EXPECT_EQ(policy_of("--policy fixed:pi --policy-file \"" + pf.string() + "\"", "from_flag"), "fixed:pi");
}

TEST_F(RunFolders, CliPolicyFileParametersTakeEffectAndARerunReproducesThem) {
  // A setpoint step under simplex:pinn: the servo hold decides who drives
  // after it, so servo_hold_s = 0 changes the run.
  const fs::path sc = root_ / "step.toml";
  std::ofstream(sc) << "name = \"step\"\nduration_s = 400.0\ndt_s = 1.0\nseed = 3\n"
                       "[signals]\nsetpoint_c = [[0, 515.0], [50, 515.0], [51, 518.0]]\n"
                       "exhaust_temp_c = [[0, 530.0]]\nsteam_flow_kg_s = [[0, 65.0]]\n";
  const fs::path pf = root_ / "no_hold.toml";
  std::ofstream(pf) << "[supervisor]\npolicy = \"simplex:pinn\"\nservo_hold_s = 0\n";
  auto run = [&](const std::string& extra, const std::string& folder) {
    const fs::path out = root_ / folder;
    const Cli c = RunCli("run \"" + sc.string() + "\" " + extra + " --no-report --out \"" + out.string() + "\"", root_);
    EXPECT_EQ(c.exit_code, 0) << c.err;
    return nlohmann::json::parse(Slurp(out / "kpis.json"));
  };
  const auto with_hold = run("--policy simplex:pinn", "hold");
  const auto no_hold = run("--policy-file \"" + pf.string() + "\"", "no_hold");
  EXPECT_EQ(no_hold.at("policy"), "simplex:pinn");
  EXPECT_NE(no_hold.at("iae_c_s").get<double>(), with_hold.at("iae_c_s").get<double>());
  EXPECT_LT(no_hold.at("switch_count").get<int>(), with_hold.at("switch_count").get<int>());  // no hand-over to PI
  // The manifest carries the policy file's parameters: a rerun reproduces the run.
  const Cli rr = RunCli("rerun \"" + (root_ / "no_hold").string() + "\" --out \"" + (root_ / "rr").string() + "\"",
                        root_);
  EXPECT_EQ(rr.exit_code, 0) << rr.err << rr.out;
  EXPECT_NE(rr.out.find("timeseries.csv: MATCH"), std::string::npos) << rr.out;
  EXPECT_NE(rr.out.find("events.csv: MATCH"), std::string::npos) << rr.out;
  // compare takes the names from --policies and the parameters from the
  // file: its simplex:pinn run is the no-hold run.
  const Cli cmp = RunCli("compare \"" + sc.string() + "\" --policies simplex:pinn --policy-file \"" + pf.string() +
                             "\" --no-report --out \"" + (root_ / "cmp").string() + "\"",
                         root_);
  EXPECT_EQ(cmp.exit_code, 0) << cmp.err;
  EXPECT_EQ(Slurp(root_ / "cmp" / "step" / "simplex_pinn" / "timeseries.csv"), Slurp(root_ / "no_hold" / "timeseries.csv"));
}

TEST_F(RunFolders, CliBadPolicyFileNamesFileLineAndKeyAndLeavesNoOutput) {
  const fs::path pf = root_ / "bad_policy.toml";
  std::ofstream(pf) << "[supervisor]\nhysteresis = \"high\"\n";
  const fs::path out = root_ / "fresh_out";
  const Cli c = RunCli("run \"" + kPaper.string() + "\" --policy-file \"" + pf.string() + "\" --out \"" +
                           out.string() + "\"",
                       root_);
  EXPECT_NE(c.exit_code, 0);
  EXPECT_NE(c.err.find("bad_policy.toml:2:"), std::string::npos) << c.err;
  EXPECT_NE(c.err.find("supervisor.hysteresis"), std::string::npos) << c.err;
  EXPECT_EQ(Files(out), 0);
  // An unknown policy name in the file is refused naming its line too.
  std::ofstream(pf) << "[supervisor]\npolicy = \"simplex:nothing\"\n";
  const Cli u = RunCli("run \"" + kPaper.string() + "\" --policy-file \"" + pf.string() + "\" --out \"" +
                           out.string() + "\"",
                       root_);
  EXPECT_NE(u.exit_code, 0);
  EXPECT_NE(u.err.find("bad_policy.toml:2:10: key 'supervisor.policy': unknown policy 'simplex:nothing'"),
            std::string::npos)
      << u.err;
  EXPECT_EQ(Files(out), 0);
}

TEST_F(RunFolders, CliCompareTakesSeveralPolicyFilesAsLabelledVariants) {
  const fs::path sc = root_ / "short.toml";
  std::ofstream(sc) << "name = \"short\"\nduration_s = 200.0\ndt_s = 1.0\nseed = 3\n"
                       "[signals]\nsetpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, 530.0], [50, 530.0], [150, 545.0]]\n"
                       "steam_flow_kg_s = [[0, 65.0]]\n";
  fs::create_directories(root_ / "v1");
  fs::create_directories(root_ / "v2");
  const fs::path frozen = root_ / "v1" / "frozen.toml", learning = root_ / "v1" / "learning.toml";
  std::ofstream(frozen) << "[supervisor]\npolicy = \"fixed:pinn\"\npinn_learning = 0\n";
  std::ofstream(learning) << "[supervisor]\npolicy = \"fixed:pinn\"\npinn_physics_residual = \"command\"\n";
  const fs::path out = root_ / "cmp";
  const Cli c = RunCli("compare \"" + sc.string() + "\" --policies fixed:pinn --policy-file \"" + frozen.string() +
                           "\" --policy-file \"" + learning.string() + "\" --threads 1 --out \"" + out.string() + "\"",
                       root_);
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_NE(c.out.find("| short | fixed:pinn@frozen |"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("| short | fixed:pinn@learning |"), std::string::npos) << c.out;
  for (const char* folder : {"fixed_pinn@frozen", "fixed_pinn@learning"})
    EXPECT_TRUE(fs::exists(out / "short" / folder / "kpis.json")) << folder;
  EXPECT_FALSE(fs::exists(out / "short" / "fixed_pinn"));
  EXPECT_NE(Slurp(out / "report.html").find("fixed:pinn@learning"), std::string::npos);
  // Two files with one stem would share a folder: refused before any run.
  const fs::path twin = root_ / "v2" / "frozen.toml";
  std::ofstream(twin) << "[supervisor]\npinn_mu = 0\n";
  const fs::path out2 = root_ / "cmp2";
  const Cli d = RunCli("compare \"" + sc.string() + "\" --policies fixed:pinn --policy-file \"" + frozen.string() +
                           "\" --policy-file \"" + twin.string() + "\" --no-report --out \"" + out2.string() + "\"",
                       root_);
  EXPECT_NE(d.exit_code, 0);
  EXPECT_NE(d.err.find("two variants are labelled 'frozen'"), std::string::npos) << d.err;
  EXPECT_EQ(Files(out2), 0);
}

TEST_F(RunFolders, CliSeedReplacesTheScenariosAndASweepWritesItsStatistics) {
  const fs::path sc = root_ / "short.toml";
  std::ofstream(sc) << "name = \"short\"\nduration_s = 200.0\ndt_s = 1.0\nseed = 3\n"
                       "[signals]\nsetpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, 530.0]]\n"
                       "steam_flow_kg_s = [[0, 65.0]]\n";
  const Cli run = RunCli("run \"" + sc.string() + "\" --seed 2 --no-report --out \"" + (root_ / "s2").string() + "\"",
                         root_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(Slurp(root_ / "s2" / "kpis.json")).at("seed"), 2);
  const Cli neg = RunCli("run \"" + sc.string() + "\" --seed -1 --out \"" + (root_ / "neg").string() + "\"", root_);
  EXPECT_NE(neg.exit_code, 0);
  EXPECT_NE(neg.err.find("--seed"), std::string::npos) << neg.err;
  EXPECT_EQ(Files(root_ / "neg"), 0);

  const fs::path sw = root_ / "sweep";
  const Cli c = RunCli("compare \"" + sc.string() + "\" --policies fixed:pi,fixed:lstm --seeds 2-3 --out \"" +
                           sw.string() + "\"",
                       root_);
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_NE(c.out.find("### short: seeds 2,3 (n = 2), paired against"), std::string::npos) << c.out;
  EXPECT_TRUE(fs::exists(sw / "sweep.json"));
  // The sweep's report, unless --no-report.
  EXPECT_NE(c.out.find("wrote " + (sw / "report.html").string()), std::string::npos) << c.out;
  EXPECT_TRUE(fs::exists(sw / "report.html"));
  EXPECT_TRUE(fs::exists(sw / "figures" / "sweep_iae_short.svg"));
  const Cli named = RunCli("compare \"" + sc.string() + "\" --policies fixed:pi,fixed:lstm --seeds 2 --baseline fixed:lstm "
                           "--no-report --out \"" + (root_ / "named").string() + "\"",
                           root_);
  ASSERT_EQ(named.exit_code, 0) << named.err;
  EXPECT_NE(named.out.find("paired against fixed:lstm"), std::string::npos) << named.out;
  EXPECT_FALSE(fs::exists(root_ / "named" / "report.html"));
  // The sweep's seed-2 run of fixed:pi is `run --seed 2`.
  EXPECT_EQ(Slurp(sw / "seed_2" / "short" / "fixed_pi" / "timeseries.csv"), Slurp(root_ / "s2" / "timeseries.csv"));

  const fs::path bad = root_ / "bad_sweep";
  const Cli back = RunCli("compare \"" + sc.string() + "\" --policies fixed:pi --seeds 3-1 --out \"" + bad.string() + "\"",
                          root_);
  EXPECT_NE(back.exit_code, 0);
  EXPECT_NE(back.err.find("'3-1' runs backwards"), std::string::npos) << back.err;
  EXPECT_EQ(Files(bad), 0);
  const Cli lone = RunCli("compare \"" + sc.string() + "\" --policies fixed:pi --baseline fixed:pi --out \"" +
                              bad.string() + "\"",
                          root_);
  EXPECT_NE(lone.exit_code, 0) << "--baseline without --seeds";
  EXPECT_NE(lone.err.find("--seeds"), std::string::npos) << lone.err;
  EXPECT_EQ(Files(bad), 0);
}

TEST_F(RunFolders, CliReplaySubstituteOptionsAreCheckedAndRecorded) {
  // A short recording to replay.
  const fs::path sc = root_ / "short.toml";
  std::ofstream(sc) << "name = \"short\"\nduration_s = 200.0\ndt_s = 1.0\nseed = 3\n[signals]\n"
                       "setpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, 530.0]]\nsteam_flow_kg_s = [[0, 65.0]]\n";
  const fs::path rec = root_ / "rec";
  ASSERT_EQ(RunCli("run \"" + sc.string() + "\" --no-report --out \"" + rec.string() + "\"", root_).exit_code, 0);
  const std::string data = "\"" + (rec / "timeseries.csv").string() + "\"";
  const fs::path bad = root_ / "bad_replay";
  const Cli lone = RunCli("replay " + data + " --substitute-max 60 --no-report --out \"" + bad.string() + "\"", root_);
  EXPECT_NE(lone.exit_code, 0);
  EXPECT_NE(lone.err.find("--substitute-max needs --substitute"), std::string::npos) << lone.err;
  const Cli range =
      RunCli("replay " + data + " --substitute --substitute-max -5 --no-report --out \"" + bad.string() + "\"", root_);
  EXPECT_NE(range.exit_code, 0);
  EXPECT_NE(range.err.find("--substitute-max"), std::string::npos) << range.err;
  EXPECT_EQ(Files(bad), 0);
  const fs::path good = root_ / "sub_replay";
  const Cli ok =
      RunCli("replay " + data + " --substitute --substitute-max 900 --no-report --out \"" + good.string() + "\"", root_);
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const auto m = nlohmann::json::parse(Slurp(good / "manifest.json"));
  EXPECT_EQ(m.at("config").at("fallback").at("substitute"), true);
  EXPECT_EQ(m.at("config").at("fallback").at("substitute_max_s"), 900.0);
  // A fallback file sets the other keys; the flags go over it.
  const fs::path ff = root_ / "fallback.toml";
  std::ofstream(ff) << "[fallback]\nt_hold_s = 30\nsubstitute_max_s = 100\n";
  const fs::path filed = root_ / "file_replay";
  const Cli f = RunCli("replay " + data + " --fallback-file \"" + ff.string() + "\" --substitute --no-report --out \"" +
                           filed.string() + "\"",
                       root_);
  ASSERT_EQ(f.exit_code, 0) << f.err;
  const auto mf = nlohmann::json::parse(Slurp(filed / "manifest.json")).at("config").at("fallback");
  EXPECT_EQ(mf.at("t_hold_s"), 30.0);
  EXPECT_EQ(mf.at("substitute"), true);
  EXPECT_EQ(mf.at("substitute_max_s"), 100.0);
  // --substitute-max over a file that switches the substitute on itself.
  std::ofstream(ff) << "[fallback]\nsubstitute = true\nsubstitute_max_s = 100\n";
  const fs::path over = root_ / "over_replay";
  const Cli o = RunCli("replay " + data + " --fallback-file \"" + ff.string() + "\" --substitute-max 200 --no-report --out \"" +
                           over.string() + "\"",
                       root_);
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_EQ(nlohmann::json::parse(Slurp(over / "manifest.json")).at("config").at("fallback").at("substitute_max_s"), 200.0);
  // A bad fallback file is refused naming its file, line and key.
  std::ofstream(ff) << "[fallback]\nt_hold = 30\n";
  const Cli b = RunCli("replay " + data + " --fallback-file \"" + ff.string() + "\" --no-report --out \"" +
                           bad.string() + "\"",
                       root_);
  EXPECT_NE(b.exit_code, 0);
  EXPECT_NE(b.err.find("fallback.toml:2:10: key 'fallback.t_hold': unknown key"), std::string::npos) << b.err;
  EXPECT_EQ(Files(bad), 0);
}

TEST_F(RunFolders, CliFallbackCrossKeyErrorNamesTheTableAndBothKeysAndLeavesNoOutput) {
  const fs::path sc = root_ / "bad_fallback.toml";
  std::ofstream(sc) << "name = \"x\"\nduration_s = 10.0\ndt_s = 1.0\n[signals]\nsetpoint_c = [[0, 515.0]]\n"
                       "exhaust_temp_c = [[0, 530.0]]\nsteam_flow_kg_s = [[0, 65.0]]\n[fallback]\nsubstitute = true\n"
                       "substitute_min_flow_kg_s = 90\n";
  for (const char* cmd : {"run", "compare"}) {
    const fs::path out = root_ / (std::string("bad_fallback_") + cmd);
    const std::string extra = std::string(cmd) == "compare" ? " --policies fixed:pi" : "";
    const Cli c = RunCli(std::string(cmd) + " \"" + sc.string() + "\"" + extra + " --out \"" + out.string() + "\"", root_);
    EXPECT_NE(c.exit_code, 0) << cmd;
    EXPECT_NE(c.err.find("bad_fallback.toml:8:1: table 'fallback': substitute_min_flow_kg_s (90) must be below "
                         "substitute_max_flow_kg_s (78)"),
              std::string::npos)
        << cmd << ": " << c.err;
    EXPECT_EQ(Files(out), 0) << cmd;
  }
}

}  // namespace
}  // namespace hrsg::supervisor
