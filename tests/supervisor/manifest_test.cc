// The run manifest (T34, T35): SHA-256 against the FIPS 180-4 examples; two
// runs of one configuration give identical log hashes; a rerun from the
// manifest alone reproduces them; the config hash moves with the config; a
// tampered manifest is refused. A replay writes its manifest too: a rerun
// reproduces it bit for bit, and is refused, naming the file, if the input
// data file changed or is gone.
#include "supervisor/manifest.h"
#include "supervisor/version.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "scenarios/scenario.h"
#include "supervisor/replay.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

using ::hrsg::test_support::Slurp;

TEST(Sha256, MatchesTheStandardExamples) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // Lengths around the padding boundary differ from one another.
  std::string prev;
  for (size_t n = 50; n < 70; ++n) {
    const std::string h = Sha256Hex(std::string(n, 'x'));
    EXPECT_EQ(h.size(), 64u);
    EXPECT_NE(h, prev);
    prev = h;
  }
}

class Manifest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("hrsg_manifest_test_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
    // A short copy of a shipped scenario, as a file (the manifest records its text).
    std::string text = Slurp(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "leak_step.toml");
    text.replace(text.find("duration_s = 4000.0"), 19, "duration_s = 600.0");
    text.replace(text.find("start_s = 1000.0"), 16, "start_s = 200.0");
    text.replace(text.find("from_s = 1000.0"), 15, "from_s = 200.0");
    scenario_ = root_ / "short.toml";
    std::ofstream(scenario_) << text;
  }
  void TearDown() override { fs::remove_all(root_); }
  RunOptions Options(const std::string& out) const {
    RunOptions o;
    o.policy = "fixed:pi";
    o.plant = "reduced";
    o.out_dir = (root_ / out).string();
    return o;
  }
  fs::path root_, scenario_;
};

TEST_F(Manifest, TwoRunsHaveIdenticalHashesAndARerunFromTheManifestReproducesThem) {
  const scenarios::Scenario sc = scenarios::LoadScenario(scenario_.string());
  RunScenario(sc, Options("a"));
  RunScenario(sc, Options("b"));
  for (const char* f : {"timeseries.csv", "events.csv", "kpis.json"})
    EXPECT_EQ(FileSha256Hex(root_ / "a" / f), FileSha256Hex(root_ / "b" / f)) << f;
  const nlohmann::json ma = nlohmann::json::parse(Slurp(root_ / "a" / "manifest.json"));
  const nlohmann::json mb = nlohmann::json::parse(Slurp(root_ / "b" / "manifest.json"));
  EXPECT_EQ(ma.at("config_sha256"), mb.at("config_sha256"));
  EXPECT_EQ(ma.at("master_seed"), 44);
  EXPECT_EQ(ma.at("config").at("scenario").at("text"), Slurp(scenario_));
  EXPECT_EQ(ma.at("config_sha256").get<std::string>().size(), 64u);
  EXPECT_FALSE(ma.at("build").at("compiler").get<std::string>().empty());
  // The hrsg that wrote it, as --version names it (supervisor/version.h).
  EXPECT_EQ(ma.at("build").at("version"), Version());
  EXPECT_EQ(ma.at("build").at("commit"), SourceCommit());
  EXPECT_FALSE(ma.at("build").at("commit").get<std::string>().empty());
  EXPECT_FALSE(ma.at("config").at("data_files").empty());

  // The scenario file goes away: the manifest alone is enough.
  fs::remove(scenario_);
  const RerunReport r = Rerun(root_ / "a", root_ / "again");
  EXPECT_TRUE(r.Match()) << FormatRerun(r);
  EXPECT_EQ(r.timeseries.sha_a, FileSha256Hex(root_ / "a" / "timeseries.csv"));
  EXPECT_EQ(r.timeseries.sha_b, FileSha256Hex(root_ / "again" / "timeseries.csv"));
  EXPECT_EQ(r.config_sha256, r.config_sha256_now);
  EXPECT_NE(FormatRerun(r).find("MATCH"), std::string::npos);
}

TEST_F(Manifest, ConfigHashMovesWithTheConfigurationAndADifferenceIsLocated) {
  scenarios::Scenario sc = scenarios::LoadScenario(scenario_.string());
  const auto hash = [](const std::string& manifest) {
    return nlohmann::json::parse(manifest).at("config_sha256").get<std::string>();
  };
  const std::string h0 = hash(RunManifestJson(sc, Options("x")));
  EXPECT_EQ(h0, hash(RunManifestJson(sc, Options("y")))) << "the output folder is not configuration";
  RunOptions acc = Options("x");
  acc.accommodate = true;
  EXPECT_NE(h0, hash(RunManifestJson(sc, acc)));
  RunOptions pol = Options("x");
  pol.policy = "fixed:pi_paper";
  EXPECT_NE(h0, hash(RunManifestJson(sc, pol)));
  scenarios::Scenario seed = sc;
  seed.seed = 45;
  EXPECT_NE(h0, hash(RunManifestJson(seed, Options("x"))));
  // A seed in place of the file's (run --seed, a sweep) keeps the text; the loaded fields hold the seed used.
  const auto seeded = nlohmann::json::parse(RunManifestJson(seed, Options("x"))).at("config").at("scenario");
  EXPECT_TRUE(seeded.at("text").is_string());
  EXPECT_EQ(seeded.at("loaded").at("seed"), 45);
  // Any other field changed in code after loading: the text is not recorded, the loaded fields are.
  scenarios::Scenario longer = sc;
  longer.duration_s += 10.0;
  EXPECT_NE(h0, hash(RunManifestJson(longer, Options("x"))));
  EXPECT_TRUE(nlohmann::json::parse(RunManifestJson(longer, Options("x"))).at("config").at("scenario").at("text").is_null());
  // So is the [fallback] table (a scenario set to the substitute in code
  // must not be recorded as its file's text, which has none).
  scenarios::Scenario substitute = sc;
  substitute.fallback.values["substitute"] = 1.0;
  EXPECT_NE(h0, hash(RunManifestJson(substitute, Options("x"))));
  const auto sub_json = nlohmann::json::parse(RunManifestJson(substitute, Options("x"))).at("config").at("scenario");
  EXPECT_TRUE(sub_json.at("text").is_null());
  EXPECT_EQ(sub_json.at("loaded").at("fallback").at("substitute"), true);

  // Two runs that differ: CompareLogFiles names the first differing record and column.
  RunScenario(sc, Options("s44"));
  RunScenario(seed, Options("s45"));
  const LogComparison c = CompareLogFiles(root_ / "s44" / "timeseries.csv", root_ / "s45" / "timeseries.csv");
  EXPECT_FALSE(c.same);
  EXPECT_GE(c.line, 2u);
  EXPECT_EQ(c.seq, std::to_string(c.line - 1));
  EXPECT_FALSE(c.column.empty());
  // The re-seeded scenario reruns from its text and recorded seed, the code-built one from its recorded fields.
  const RerunReport r = Rerun(root_ / "s45", root_ / "s45again");
  EXPECT_TRUE(r.Match()) << FormatRerun(r);
  RunScenario(longer, Options("long"));
  const RerunReport rl = Rerun(root_ / "long", root_ / "long_again");
  EXPECT_TRUE(rl.Match()) << FormatRerun(rl);
  EXPECT_EQ(rl.config_sha256_now, rl.config_sha256);
}

TEST_F(Manifest, ATamperedOrMissingManifestIsRefused) {
  EXPECT_THROW(Rerun(root_ / "nothing", root_ / "out"), std::runtime_error);
  const scenarios::Scenario sc = scenarios::LoadScenario(scenario_.string());
  RunOptions o = Options("t");
  fs::create_directories(o.out_dir);
  WriteRunManifest(sc, o);
  std::string m = Slurp(root_ / "t" / "manifest.json");
  m.replace(m.find("\"fixed:pi\""), 10, "\"fixed:lstm\"");
  std::ofstream(root_ / "t" / "manifest.json") << m;
  try {
    Rerun(root_ / "t", root_ / "out");
    ADD_FAILURE() << "a tampered manifest was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("config_sha256"), std::string::npos) << e.what();
  }
}

// ------------------------------------------------------------ replay (T34)

/// A recording to replay: a short run's own timeseries.csv, with a leak (so
/// the replay has alarms) and rows deleted (so it has gap events that cite
/// the data file's path and lines).
fs::path MakeRecording(const fs::path& root, const fs::path& scenario) {
  RunOptions o;
  o.policy = "fixed:pi";
  o.plant = "reduced";
  o.out_dir = (root / "recorded").string();
  RunScenario(scenarios::LoadScenario(scenario.string()), o);
  std::istringstream in(Slurp(root / "recorded" / "timeseries.csv"));
  std::ostringstream out;
  int line = 0;
  for (std::string l; std::getline(in, l); ++line)
    if (line < 300 || line >= 310) out << l << "\n";  // rows of t = 299..308 s missing
  const fs::path data = root / "recording.csv";
  std::ofstream(data, std::ios::binary) << out.str();
  return data;
}

ReplayOptions Replay(const fs::path& out) {
  ReplayOptions o;
  o.policy = "simplex:pinn";
  o.seed = 44;
  o.out_dir = out.string();
  return o;
}

TEST_F(Manifest, AReplayWritesAManifestAndItsRerunReproducesItBitForBit) {
  const fs::path data = MakeRecording(root_, scenario_);
  ReplayRecording(data.string(), Replay(root_ / "r1"));
  ReplayRecording(data.string(), Replay(root_ / "r2"));
  for (const char* f : {"timeseries.csv", "events.csv", "kpis.json"})
    EXPECT_EQ(FileSha256Hex(root_ / "r1" / f), FileSha256Hex(root_ / "r2" / f)) << f;
  const nlohmann::json m = nlohmann::json::parse(Slurp(root_ / "r1" / "manifest.json"));
  EXPECT_EQ(m.at("kind"), "replay");
  EXPECT_EQ(m.at("master_seed"), 44);
  EXPECT_EQ(m.at("config").at("data").at("path"), data.string());
  EXPECT_EQ(m.at("config").at("data").at("sha256"), FileSha256Hex(data));
  EXPECT_EQ(m.at("config").at("policy"), "simplex:pinn");
  EXPECT_EQ(m.at("config_sha256"), nlohmann::json::parse(Slurp(root_ / "r2" / "manifest.json")).at("config_sha256"));
  EXPECT_NE(Slurp(root_ / "r1" / "events.csv").find("data_gap"), std::string::npos) << "the gap is an event";

  const RerunReport r = Rerun(root_ / "r1", root_ / "r1.again");
  EXPECT_EQ(r.kind, "replay");
  EXPECT_EQ(r.data_file, data.string());
  EXPECT_TRUE(r.Match()) << FormatRerun(r);
  EXPECT_EQ(r.timeseries.sha_b, FileSha256Hex(root_ / "r1" / "timeseries.csv"));
  EXPECT_EQ(r.events.sha_b, FileSha256Hex(root_ / "r1" / "events.csv"));
  EXPECT_NE(FormatRerun(r).find("rerun of the replay"), std::string::npos);
}

TEST_F(Manifest, ADataFileNameThatIsNotUtf8GivesAStrictManifestAndAClearRerunRefusal) {
  // File names are bytes; JSON is UTF-8. The manifest records the name with
  // U+FFFD in place of the bad byte (formats::DumpJson) instead of failing
  // the replay at its end with nlohmann's type_error 316.
  const fs::path good = MakeRecording(root_, scenario_);
  const fs::path data = root_ / "export\xfe.csv";
  fs::copy_file(good, data);
  ReplayRecording(data.string(), Replay(root_ / "r"));
  const std::string text = Slurp(root_ / "r" / "manifest.json");
  ASSERT_TRUE(nlohmann::json::accept(text));
  const nlohmann::json m = nlohmann::json::parse(text);
  EXPECT_EQ(m.at("log_format"), kLogFormat);
  EXPECT_EQ(m.at("config").at("data").at("path"), (root_ / "export\xEF\xBF\xBD.csv").string());
  // The recorded name no longer opens the file: the rerun says so, naming it.
  try {
    Rerun(root_ / "r", root_ / "r.again");
    ADD_FAILURE() << "a rerun from a lossy data path must be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("export"), std::string::npos) << e.what();
  }
}

TEST_F(Manifest, ARerunSaysWhichLogFormatTheRunWasWrittenIn) {
  ASSERT_NO_THROW(RunScenario(scenarios::LoadScenario(scenario_.string()), Options("a")));
  const RerunReport r = Rerun(root_ / "a", root_ / "a.again");
  EXPECT_EQ(r.log_format, kLogFormat);
  EXPECT_NE(FormatRerun(r).find(std::string("log format ") + kLogFormat + " (same now)"), std::string::npos)
      << FormatRerun(r);
  // A manifest of log format 1 (before the key existed) is read as such and
  // the report says the bytes cannot match by construction.
  std::string text = Slurp(root_ / "a" / "manifest.json");
  const auto at = text.find("  \"log_format\"");
  ASSERT_NE(at, std::string::npos);
  text.erase(at, text.find('\n', at) + 1 - at);
  std::ofstream(root_ / "a" / "manifest.json", std::ios::trunc) << text;
  const RerunReport old = Rerun(root_ / "a", root_ / "a.again2");
  EXPECT_EQ(old.log_format, "hrsg-run-log/1");
  EXPECT_NE(FormatRerun(old).find("DIFFERS now"), std::string::npos) << FormatRerun(old);
}

TEST_F(Manifest, ReplayConfigHashMovesWithEveryOption) {
  const fs::path data = MakeRecording(root_, scenario_);
  const auto hash = [&](const ReplayOptions& o) {
    return nlohmann::json::parse(ReplayManifestJson(data.string(), o)).at("config_sha256").get<std::string>();
  };
  const std::string h0 = hash(Replay(root_ / "x"));
  EXPECT_EQ(h0, hash(Replay(root_ / "y"))) << "the output folder is not configuration";
  ReplayOptions o = Replay(root_ / "x");
  o.seed = 45;
  EXPECT_NE(h0, hash(o));
  o = Replay(root_ / "x");
  o.policy = "fixed:pi";
  EXPECT_NE(h0, hash(o));
  o = Replay(root_ / "x");
  o.gaps = GapPolicy::kSkip;
  EXPECT_NE(h0, hash(o));
  o = Replay(root_ / "x");
  o.columns["y"] = "y_c";
  EXPECT_NE(h0, hash(o));
  o = Replay(root_ / "x");
  o.kpi.band_c = 2.0;
  EXPECT_NE(h0, hash(o));
  o = Replay(root_ / "x");
  o.fallback.values["substitute"] = 1.0;
  const std::string h_sub = hash(o);
  EXPECT_NE(h0, h_sub);
  o.fallback.values["substitute_max_s"] = 900.0;
  EXPECT_NE(h_sub, hash(o));
  const std::string h_max = hash(o);
  o.fallback.values["substitute_max_coast_s"] = 0.0;
  EXPECT_NE(h_max, hash(o));
  std::ofstream(data, std::ios::app) << "\n";  // the data file's bytes are configuration too
  EXPECT_NE(h0, hash(Replay(root_ / "x")));
}

TEST_F(Manifest, ARerunOfAReplayIsRefusedNamingTheDataFileIfItChangedOrIsGone) {
  const fs::path data = MakeRecording(root_, scenario_);
  ReplayRecording(data.string(), Replay(root_ / "r"));
  const std::string original = Slurp(data);
  const auto expect_refused = [&](bool force, const std::string& must_say) {
    try {
      Rerun(root_ / "r", root_ / "again", force);
      ADD_FAILURE() << "a rerun ran on other data";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(data.string()), std::string::npos) << "names the file: " << what;
      EXPECT_NE(what.find(must_say), std::string::npos) << what;
    }
    EXPECT_FALSE(fs::exists(root_ / "again" / "timeseries.csv")) << "nothing was run";
  };
  // One digit of one cell changed: same size, other bytes.
  std::string edited = original;
  const size_t at = edited.find("515", edited.find('\n', edited.size() / 2));
  ASSERT_NE(at, std::string::npos);
  edited[at + 2] = edited[at + 2] == '5' ? '6' : '5';
  std::ofstream(data, std::ios::binary | std::ios::trunc) << edited;
  expect_refused(false, "changed");
  expect_refused(true, "changed");  // --force does not make other data reproduce a replay
  fs::remove(data);
  expect_refused(false, "missing");
  // Restored, it reruns and matches.
  std::ofstream(data, std::ios::binary) << original;
  EXPECT_TRUE(Rerun(root_ / "r", root_ / "again").Match());
}

}  // namespace
}  // namespace hrsg::supervisor
