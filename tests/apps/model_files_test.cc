// Model files of the user's own (issue 22 item 2): --reduced-model and
// --lstm-model, the [models] table of a scenario and of a policy file, the
// data directory (HRSG_DATA_DIR, next to the binary, the source tree), their
// record in manifest.json, rerun's check, and `cmake --install`. On the real
// `hrsg`, with a 120 s scenario under fixed:pi_paper (a cheap policy; the
// PINN still proposes in shadow on the reduced model, so another model
// changes timeseries.csv).
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "supervisor/manifest.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test_support::CliResult;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }
using test_support::Has;

const fs::path kSource(HRSG_SOURCE_DIR);
const fs::path kShippedModel = kSource / "data" / "reduced_model_calibrated.toml";

constexpr const char* kShort = R"(name = "short"
duration_s = 120.0
dt_s = 1.0
seed = 5
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [20, 530.0], [60, 545.0]]
steam_flow_kg_s = [[0, 65.0]]
)";

/// The shipped reduced model with k1 (the spray's gain on x2, kg/s) halved:
/// a model that is valid but not the shipped one.
std::string AlteredModel() {
  std::string text = test_support::Slurp(kShippedModel);
  const auto at = text.find("\nk1_kg_s = ");
  EXPECT_NE(at, std::string::npos);
  const auto end = text.find('\n', at + 1);
  return text.substr(0, at) + "\nk1_kg_s = 4.2" + text.substr(end);
}

class ModelFiles : public ::testing::Test {
 protected:
  ModelFiles() : scratch_("hrsg_model_files_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    test_support::WriteFile(Dir() / "short.toml", kShort);
    test_support::WriteFile(Dir() / "mine.toml", AlteredModel());
  }
  fs::path Dir() const { return scratch_.path(); }
  CliResult Run(const std::string& args) { return test_support::RunCli(args, Dir()); }
  /// `hrsg run SCENARIO --policy fixed:pi_paper --no-report --out DIR EXTRA`; expects success.
  void RunTo(const fs::path& scenario, const fs::path& out, const std::string& extra = "", const std::string& env = "") {
    const std::string args = "run " + Quote(scenario) + " --policy fixed:pi_paper --no-report --out " + Quote(out) +
                             (extra.empty() ? "" : " " + extra);
    const CliResult r = env.empty() ? Run(args)
                                    : test_support::RunProgram("/usr/bin/env", env + " " + Quote(HRSG_CLI_PATH) + " " + args, Dir());
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  }
  static json Manifest(const fs::path& run) { return json::parse(test_support::Slurp(run / "manifest.json")); }
  static std::string Timeseries(const fs::path& run) { return test_support::Slurp(run / "timeseries.csv"); }
  test_support::ScratchDir scratch_;
};

TEST_F(ModelFiles, AnOptionChangesTheRunAndTheManifestNamesItWithItsSha256) {
  RunTo(Dir() / "short.toml", Dir() / "shipped");
  RunTo(Dir() / "short.toml", Dir() / "mine", "--reduced-model " + Quote(Dir() / "mine.toml"));
  EXPECT_NE(Timeseries(Dir() / "shipped"), Timeseries(Dir() / "mine"));

  const json shipped = Manifest(Dir() / "shipped").at("models");
  EXPECT_EQ(shipped.at("reduced_model").at("path"), kShippedModel.lexically_normal().string());
  EXPECT_EQ(shipped.at("reduced_model").at("origin"), "data directory");
  EXPECT_EQ(shipped.at("reduced_model").at("sha256"), supervisor::FileSha256Hex(kShippedModel));

  const json m = Manifest(Dir() / "mine");
  const json& r = m.at("models").at("reduced_model");
  EXPECT_EQ(r.at("path"), (Dir() / "mine.toml").string());
  EXPECT_EQ(r.at("origin"), "--reduced-model");
  // The SHA-256 of the bytes, as Sha256Hex computes it (checked on the FIPS 180 vectors: manifest_test,
  // Sha256.MatchesTheStandardExamples).
  EXPECT_EQ(r.at("sha256"), supervisor::Sha256Hex(AlteredModel()));
  EXPECT_EQ(m.at("config").at("models").at("reduced_model"), r.at("sha256"));
  EXPECT_NE(m.at("config_sha256"), Manifest(Dir() / "shipped").at("config_sha256"));
  // The LSTM model was not named: the shipped one.
  EXPECT_EQ(m.at("models").at("lstm_model").at("origin"), "data directory");
}

TEST_F(ModelFiles, AnLstmModelByOptionChangesTheRunAndIsNamed) {
  // The shipped network with the mean of its kp output moved by 20 %: the
  // lstm tuner's shadow proposals (timeseries.csv) move with it.
  nlohmann::ordered_json net =
      nlohmann::ordered_json::parse(test_support::Slurp(kSource / "data" / "models" / "lstm_default.json"));
  net.at("normalization").at("target_mean").at(0) = net.at("normalization").at("target_mean").at(0).get<double>() * 1.2;
  const std::string bytes = net.dump();
  test_support::WriteFile(Dir() / "lstm.json", bytes);
  RunTo(Dir() / "short.toml", Dir() / "shipped");
  RunTo(Dir() / "short.toml", Dir() / "mine", "--lstm-model " + Quote(Dir() / "lstm.json"));
  EXPECT_NE(Timeseries(Dir() / "shipped"), Timeseries(Dir() / "mine"));
  const json l = Manifest(Dir() / "mine").at("models").at("lstm_model");
  EXPECT_EQ(l.at("path"), (Dir() / "lstm.json").string());
  EXPECT_EQ(l.at("sha256"), supervisor::Sha256Hex(bytes));
  EXPECT_EQ(l.at("origin"), "--lstm-model");
}

TEST_F(ModelFiles, CompareAndReplayTakeTheOptionsToo) {
  const CliResult c = Run("compare " + Quote(Dir() / "short.toml") + " --policies fixed:pi_paper --no-report --out " +
                          Quote(Dir() / "cmp") + " --reduced-model " + Quote(Dir() / "mine.toml"));
  ASSERT_EQ(c.exit_code, 0) << c.out << c.err;
  const fs::path run = Dir() / "cmp" / "short" / "fixed_pi_paper";
  ASSERT_TRUE(fs::exists(run / "manifest.json")) << c.out;
  EXPECT_EQ(Manifest(run).at("models").at("reduced_model").at("path"), (Dir() / "mine.toml").string());

  const CliResult r = Run("replay " + Quote(run / "timeseries.csv") + " --policy fixed:pi_paper --no-report --out " +
                          Quote(Dir() / "replay") + " --reduced-model " + Quote(Dir() / "mine.toml"));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const json m = Manifest(Dir() / "replay");
  EXPECT_EQ(m.at("kind"), "replay");
  EXPECT_EQ(m.at("models").at("reduced_model").at("sha256"), supervisor::Sha256Hex(AlteredModel()));
  EXPECT_EQ(m.at("config").at("models").at("reduced_model"), m.at("models").at("reduced_model").at("sha256"));
}

TEST_F(ModelFiles, AMissingModelFileIsRefusedBeforeTheRunNamingIt) {
  const CliResult r = Run("run " + Quote(Dir() / "short.toml") + " --no-report --lstm-model " + Quote(Dir() / "nowhere.json") + " --out " +
                          Quote(Dir() / "out"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "hrsg: error: ")) << r.err;
  EXPECT_TRUE(Has(r.err, (Dir() / "nowhere.json").string() + ": LSTM model file not found (named at --lstm-model)"))
      << r.err;
  EXPECT_FALSE(fs::exists(Dir() / "out" / "timeseries.csv"));
  EXPECT_FALSE(fs::exists(Dir() / "out" / "manifest.json"));
}

// The studies of many runs check the files before the first one: one error
// naming the file, not one failed run per script, and no output folder.
TEST_F(ModelFiles, EveryStudyCommandTakesTheOptionsAndRefusesAMissingFileFirst) {
  const std::string missing = Quote(Dir() / "missing.toml");
  for (const std::string& cmd :
       {std::string("fdi-eval --no-figure --fault-free-days 0"), std::string("campaign --scripts 1"),
        std::string("soak --days 1"), "tune-pi " + Quote(Dir() / "short.toml")}) {
    const CliResult r = Run(cmd + " --reduced-model " + missing + " --out " + Quote(Dir() / "study"));
    EXPECT_EQ(r.exit_code, 1) << cmd << "\n" << r.out << r.err;
    EXPECT_TRUE(Has(r.err, (Dir() / "missing.toml").string() + ": reduced-model file not found (named at --reduced-model)"))
        << cmd << "\n" << r.err;
    EXPECT_FALSE(fs::exists(Dir() / "study" / "campaign.json")) << cmd;
    EXPECT_FALSE(fs::exists(Dir() / "study" / "soak.json")) << cmd;
    EXPECT_FALSE(fs::exists(Dir() / "study" / "fdi.json")) << cmd;
    EXPECT_TRUE(Has(Run(cmd.substr(0, cmd.find(' ')) + " --help").out, "--lstm-model")) << cmd;
  }
}

TEST_F(ModelFiles, ScenarioAndPolicyFileKeysTakeAPathRelativeToTheirFileAndTheOptionWinsOverBoth) {
  fs::create_directories(Dir() / "sc" / "models");
  fs::create_directories(Dir() / "pol");
  fs::copy_file(Dir() / "mine.toml", Dir() / "sc" / "models" / "a.toml");
  test_support::WriteFile(Dir() / "pol" / "b.toml", AlteredModel() + "# another copy\n");
  test_support::WriteFile(Dir() / "sc" / "short.toml", std::string(kShort) + "[models]\nreduced_model = \"models/a.toml\"\n");
  test_support::WriteFile(Dir() / "pol" / "policy.toml", "[models]\nreduced_model = \"b.toml\"\n");

  // Run from another working directory: the paths are the files', not the shell's.
  RunTo(Dir() / "sc" / "short.toml", Dir() / "scenario");
  const json s = Manifest(Dir() / "scenario").at("models").at("reduced_model");
  EXPECT_EQ(s.at("path"), (Dir() / "sc" / "models" / "a.toml").string());
  EXPECT_EQ(s.at("origin"), (Dir() / "sc" / "short.toml").string() + ":10:17");
  // The same bytes as by the option: the same run.
  RunTo(Dir() / "short.toml", Dir() / "option", "--reduced-model " + Quote(Dir() / "mine.toml"));
  EXPECT_EQ(Timeseries(Dir() / "scenario"), Timeseries(Dir() / "option"));

  RunTo(Dir() / "sc" / "short.toml", Dir() / "policy", "--policy-file " + Quote(Dir() / "pol" / "policy.toml"));
  EXPECT_EQ(Manifest(Dir() / "policy").at("models").at("reduced_model").at("path"), (Dir() / "pol" / "b.toml").string());

  RunTo(Dir() / "sc" / "short.toml", Dir() / "both",
        "--policy-file " + Quote(Dir() / "pol" / "policy.toml") + " --reduced-model " + Quote(kShippedModel));
  EXPECT_EQ(Manifest(Dir() / "both").at("models").at("reduced_model").at("origin"), "--reduced-model");
}

TEST_F(ModelFiles, HrsgDataDirOverridesTheDataDirectory) {
  const fs::path data = Dir() / "data_dir";
  fs::create_directories(data);
  fs::copy(kSource / "data", data / "data", fs::copy_options::recursive);
  test_support::WriteFile(data / "data" / "reduced_model_calibrated.toml", AlteredModel());

  RunTo(Dir() / "short.toml", Dir() / "source");
  RunTo(Dir() / "short.toml", Dir() / "override", "", "HRSG_DATA_DIR=" + Quote(data));
  EXPECT_NE(Timeseries(Dir() / "source"), Timeseries(Dir() / "override"));
  const json m = Manifest(Dir() / "override");
  EXPECT_EQ(m.at("models").at("reduced_model").at("path"), (data / "data" / "reduced_model_calibrated.toml").string());
  EXPECT_EQ(m.at("models").at("lstm_model").at("path"), (data / "data" / "models" / "lstm_default.json").string());
  EXPECT_EQ(m.at("source_dir"), data.string());
  // The altered model by the option on the source tree's data: the same run.
  RunTo(Dir() / "short.toml", Dir() / "option", "--reduced-model " + Quote(Dir() / "mine.toml"));
  EXPECT_EQ(Timeseries(Dir() / "override"), Timeseries(Dir() / "option"));

  // An override that holds no data is an error naming it, not a fall-through.
  const CliResult bad = test_support::RunProgram(
      "/usr/bin/env", "HRSG_DATA_DIR=" + Quote(Dir() / "empty") + " " + Quote(HRSG_CLI_PATH) + " run " +
                          Quote(Dir() / "short.toml") + " --no-report --out " + Quote(Dir() / "bad"),
      Dir());
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_TRUE(Has(bad.err, "HRSG_DATA_DIR=" + (Dir() / "empty").string() + " does not hold")) << bad.err;
}

TEST_F(ModelFiles, RerunUsesTheRecordedModelAndRefusesAChangedOne) {
  RunTo(Dir() / "short.toml", Dir() / "run", "--reduced-model " + Quote(Dir() / "mine.toml"));
  const CliResult same = Run("rerun " + Quote(Dir() / "run") + " --out " + Quote(Dir() / "again"));
  EXPECT_EQ(same.exit_code, 0) << same.out << same.err;
  EXPECT_TRUE(Has(same.out, "timeseries.csv: MATCH")) << same.out;

  test_support::WriteFile(Dir() / "mine.toml", AlteredModel() + "# edited\n");
  for (const char* force : {"", " --force"}) {  // other model bytes cannot reproduce the run, even forced
    const CliResult changed = Run("rerun " + Quote(Dir() / "run") + " --out " + Quote(Dir() / "changed") + force);
    EXPECT_EQ(changed.exit_code, 1) << force;
    EXPECT_TRUE(Has(changed.err, "reduced_model file " + (Dir() / "mine.toml").string() + " changed since the run"))
        << changed.err;
    EXPECT_TRUE(Has(changed.err, "rerun refused")) << changed.err;
  }
}

TEST_F(ModelFiles, AManifestWithoutModelsStillRerunsOnTheShippedFiles) {
  RunTo(Dir() / "short.toml", Dir() / "run");
  // A manifest as written before the models were recorded: no "models"
  // anywhere, its config_sha256 over the config without them.
  nlohmann::ordered_json m = nlohmann::ordered_json::parse(test_support::Slurp(Dir() / "run" / "manifest.json"));
  m.erase("models");
  m.at("config").erase("models");
  m["config_sha256"] = supervisor::Sha256Hex(m.at("config").dump());
  test_support::WriteFile(Dir() / "run" / "manifest.json", m.dump(2));
  const CliResult r = Run("rerun " + Quote(Dir() / "run") + " --out " + Quote(Dir() / "again"));
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_TRUE(Has(r.out, "(same now)")) << r.out;
  EXPECT_TRUE(Has(r.out, "timeseries.csv: MATCH")) << r.out;
}

#if defined(HRSG_BINARY_DIR) && defined(HRSG_CMAKE_COMMAND)
TEST_F(ModelFiles, TheInstalledBinaryRunsAShippedScenarioOnItsShareFolder) {
  const fs::path prefix = Dir() / "prefix";
  const CliResult install = test_support::RunProgram(
      HRSG_CMAKE_COMMAND, "--install " + Quote(HRSG_BINARY_DIR) + " --prefix " + Quote(prefix), Dir());
  ASSERT_EQ(install.exit_code, 0) << install.out << install.err;
  const fs::path share = prefix / "share" / "hrsg-ftc";
  ASSERT_TRUE(fs::is_regular_file(prefix / "bin" / "hrsg"));
  ASSERT_TRUE(fs::is_regular_file(share / "data" / "reduced_model_calibrated.toml"));
  ASSERT_TRUE(fs::is_regular_file(share / "data" / "models" / "lstm_default.json"));
  ASSERT_TRUE(fs::is_regular_file(share / "data" / "models" / "pi_tuned.toml"));
  ASSERT_TRUE(fs::is_regular_file(share / "scenarios" / "leak_step.toml"));
  EXPECT_FALSE(fs::exists(share / "scenarios" / "scenario.cc"));  // the loader's sources are not data

  // The shortest shipped scenario (3600 steps), from the share folder.
  const CliResult run = test_support::RunProgram(
      prefix / "bin" / "hrsg",
      "run " + Quote(share / "scenarios" / "reliability" / "t20_windup_upper.toml") +
          " --policy fixed:pi_paper --no-report --out " + Quote(Dir() / "run"),
      Dir());
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  const json m = Manifest(Dir() / "run");
  EXPECT_TRUE(fs::equivalent(m.at("source_dir").get<std::string>(), share));
  EXPECT_TRUE(fs::equivalent(m.at("models").at("reduced_model").at("path").get<std::string>(),
                             share / "data" / "reduced_model_calibrated.toml"));
  EXPECT_TRUE(fs::equivalent(m.at("models").at("lstm_model").at("path").get<std::string>(),
                             share / "data" / "models" / "lstm_default.json"));
  EXPECT_EQ(m.at("models").at("reduced_model").at("sha256"), supervisor::FileSha256Hex(kShippedModel));
}
#endif

}  // namespace
}  // namespace hrsg::apps
