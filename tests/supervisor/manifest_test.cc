// The run manifest (T34, T35): SHA-256 against the FIPS 180-4 examples; two
// runs of one configuration give identical log hashes; a rerun from the
// manifest alone reproduces them; the config hash moves with the config; a
// tampered manifest is refused.
#include "supervisor/manifest.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "scenarios/scenario.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

std::string Read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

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
    std::string text = Read(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "leak_step.toml");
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
  const nlohmann::json ma = nlohmann::json::parse(Read(root_ / "a" / "manifest.json"));
  const nlohmann::json mb = nlohmann::json::parse(Read(root_ / "b" / "manifest.json"));
  EXPECT_EQ(ma.at("config_sha256"), mb.at("config_sha256"));
  EXPECT_EQ(ma.at("master_seed"), 44);
  EXPECT_EQ(ma.at("config").at("scenario").at("text"), Read(scenario_));
  EXPECT_EQ(ma.at("config_sha256").get<std::string>().size(), 64u);
  EXPECT_FALSE(ma.at("build").at("compiler").get<std::string>().empty());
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
  // Changed in code after loading: the text is not recorded, the loaded fields are.
  EXPECT_TRUE(nlohmann::json::parse(RunManifestJson(seed, Options("x"))).at("config").at("scenario").at("text").is_null());

  // Two runs that differ: CompareLogFiles names the first differing record and column.
  RunScenario(sc, Options("s44"));
  RunScenario(seed, Options("s45"));
  const LogComparison c = CompareLogFiles(root_ / "s44" / "timeseries.csv", root_ / "s45" / "timeseries.csv");
  EXPECT_FALSE(c.same);
  EXPECT_GE(c.line, 2u);
  EXPECT_EQ(c.seq, std::to_string(c.line - 1));
  EXPECT_FALSE(c.column.empty());
  // The code-built scenario reruns from its recorded fields.
  const RerunReport r = Rerun(root_ / "s45", root_ / "s45again");
  EXPECT_TRUE(r.Match()) << FormatRerun(r);
}

TEST_F(Manifest, ATamperedOrMissingManifestIsRefused) {
  EXPECT_THROW(Rerun(root_ / "nothing", root_ / "out"), std::runtime_error);
  const scenarios::Scenario sc = scenarios::LoadScenario(scenario_.string());
  RunOptions o = Options("t");
  fs::create_directories(o.out_dir);
  WriteRunManifest(sc, o);
  std::string m = Read(root_ / "t" / "manifest.json");
  m.replace(m.find("\"fixed:pi\""), 10, "\"fixed:lstm\"");
  std::ofstream(root_ / "t" / "manifest.json") << m;
  try {
    Rerun(root_ / "t", root_ / "out");
    ADD_FAILURE() << "a tampered manifest was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("config_sha256"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hrsg::supervisor
