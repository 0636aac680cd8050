// formats/output_folder.h: the check and the cleanup of an output folder
// (issue 22 item 3). A folder with a foreign entry is refused and left
// exactly as it was; an own older output is removed, at any depth the list
// allows; --force keeps the foreign entries; the command's inputs stay.
#include "formats/output_folder.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "tests/support/files.h"

namespace hrsg::formats {
namespace {

namespace fs = std::filesystem;

/// Every entry under `dir` (relative path) with its size and mtime: what
/// "nothing touched" compares.
std::map<std::string, std::pair<std::uintmax_t, fs::file_time_type>> Snapshot(const fs::path& dir) {
  std::map<std::string, std::pair<std::uintmax_t, fs::file_time_type>> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    out[fs::relative(e.path(), dir).string()] = {e.is_regular_file() ? e.file_size() : 0, e.last_write_time()};
  return out;
}

// A run folder, and a study whose <scenario>/ folders hold run folders and
// whose seed_K/ folders are studies again: the shapes of compare's list.
const OutputSpec& RunSpec() {
  static const OutputSpec s{.command = "run", .names = {"kpis.json", "timeseries*.csv", "figures"}};
  return s;
}
const OutputSpec& Study() {
  static const OutputSpec scenario{.command = "study", .folders = {&RunSpec()}};
  static const OutputSpec s{.command = "study", .names = {"summary.json"}, .folders = {&scenario}, .nested = true};
  return s;
}

class OutputFolder : public ::testing::Test {
 protected:
  OutputFolder() : scratch_("hrsg_output_folder_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {}
  fs::path Out() const { return scratch_ / "out"; }
  void Write(const std::string& rel, const std::string& text = "x") { test_support::WriteFile(Out() / rel, text); }
  test_support::ScratchDir scratch_;
};

TEST_F(OutputFolder, AMissingOrEmptyFolderIsReady) {
  EXPECT_EQ(PrepareOutputFolder(Out(), RunSpec(), false), "");
  EXPECT_FALSE(fs::exists(Out()));  // nothing created: the command does that
  fs::create_directories(Out());
  EXPECT_EQ(PrepareOutputFolder(Out(), RunSpec(), false), "");
  EXPECT_TRUE(fs::is_empty(Out()));
}

TEST_F(OutputFolder, ForeignFilesAreRefusedByNameAndNothingIsTouched) {
  Write("kpis.json", "{}");
  Write("figures/a.svg", "<svg/>");
  Write("notes.txt", "mine");
  Write("data/b.csv", "1,2");
  const auto before = Snapshot(Out());
  const std::string why = PrepareOutputFolder(Out(), RunSpec(), false);
  EXPECT_EQ(why, "--out " + Out().string() + " holds files hrsg run did not write: data/, notes.txt "
                 "(use an empty folder, or --force to write beside them)");
  EXPECT_EQ(Snapshot(Out()), before);
}

TEST_F(OutputFolder, OwnOlderOutputsAndTheirPartialFormsAreRemoved) {
  Write("kpis.json");
  Write("timeseries.csv");
  Write("timeseries.3.csv.partial");
  Write("figures/a.svg");
  Write("figures.partial/b.svg");
  EXPECT_EQ(PrepareOutputFolder(Out(), RunSpec(), false), "");
  EXPECT_TRUE(fs::is_directory(Out()));
  EXPECT_TRUE(fs::is_empty(Out()));
}

TEST_F(OutputFolder, ForceKeepsForeignFilesAndStillRemovesOwnOnes) {
  Write("kpis.json");
  Write("figures/a.svg");
  Write("notes.txt", "mine");
  EXPECT_EQ(PrepareOutputFolder(Out(), RunSpec(), true), "");
  EXPECT_FALSE(fs::exists(Out() / "kpis.json"));
  EXPECT_FALSE(fs::exists(Out() / "figures"));
  EXPECT_EQ(test_support::Slurp(Out() / "notes.txt"), "mine");
}

TEST_F(OutputFolder, AStudysRunFoldersAtAnyDepthAreOwnAndRemoved) {
  Write("summary.json");
  Write("leak/fixed_pi/kpis.json");
  Write("leak/fixed_pi/timeseries.csv");
  Write("seed_3/summary.json");
  Write("seed_3/leak/pinn/kpis.json");
  EXPECT_TRUE(ForeignEntries(Out(), Study()).empty());
  EXPECT_EQ(PrepareOutputFolder(Out(), Study(), false), "");
  EXPECT_TRUE(fs::is_empty(Out()));
}

TEST_F(OutputFolder, ARunFolderHoldingAForeignFileIsForeignAndUnderForceKeepsOnlyThatFile) {
  Write("leak/fixed_pi/kpis.json");
  Write("leak/fixed_pi/mine.txt", "mine");
  Write("other/kpis.json");  // a run folder directly in the study: not where a study puts one
  EXPECT_EQ(ForeignEntries(Out(), Study()), (std::vector<std::string>{"leak/", "other/"}));
  EXPECT_NE(PrepareOutputFolder(Out(), Study(), false), "");
  EXPECT_TRUE(fs::exists(Out() / "leak/fixed_pi/kpis.json"));
  EXPECT_EQ(PrepareOutputFolder(Out(), Study(), true), "");
  EXPECT_FALSE(fs::exists(Out() / "leak/fixed_pi/kpis.json"));
  EXPECT_EQ(test_support::Slurp(Out() / "leak/fixed_pi/mine.txt"), "mine");
}

TEST_F(OutputFolder, AnInputInsideTheFolderIsNeitherForeignNorRemoved) {
  Write("timeseries.csv", "t_s\n0\n");  // a replay reading its own folder's log
  Write("recording.csv", "t_s\n0\n");
  EXPECT_EQ(PrepareOutputFolder(Out(), RunSpec(), false, {Out() / "recording.csv", Out() / "timeseries.csv"}), "");
  EXPECT_TRUE(fs::exists(Out() / "timeseries.csv"));
  EXPECT_TRUE(fs::exists(Out() / "recording.csv"));
}

TEST_F(OutputFolder, AtMostTenForeignNamesAreListed) {
  for (int i = 0; i < 12; ++i) {
    std::string name = "f";  // appended piece by piece: GCC 12 warns -Wrestrict, falsely, on "f" + s + ".txt"
    name += std::to_string(10 + i);
    name += ".txt";
    Write(name);
  }
  const std::string why = PrepareOutputFolder(Out(), RunSpec(), false, {}, "--work");
  EXPECT_EQ(why.rfind("--work ", 0), 0u) << why;
  EXPECT_NE(why.find("f19.txt and 2 more"), std::string::npos) << why;
  EXPECT_EQ(why.find("f20.txt"), std::string::npos) << why;
}

TEST(OutputSpecNames, StarMatchesAnyRunAndPartialIsOwnedWithItsName) {
  EXPECT_TRUE(OwnsName(RunSpec(), "timeseries.csv"));
  EXPECT_TRUE(OwnsName(RunSpec(), "timeseries.12.csv"));
  EXPECT_TRUE(OwnsName(RunSpec(), "kpis.json.partial"));
  EXPECT_FALSE(OwnsName(RunSpec(), "kpis.json.bak"));
  EXPECT_FALSE(OwnsName(RunSpec(), "events.csv"));
  EXPECT_TRUE(OwnsName(Study(), "summary.json"));
  EXPECT_FALSE(OwnsName(Study(), "kpis.json"));  // only inside a <scenario>/<policy>/ folder
}

}  // namespace
}  // namespace hrsg::formats
