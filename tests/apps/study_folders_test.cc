// `hrsg log-check` and `hrsg rerun` on a study's folder (issue 22 item 8):
// given a comparison's folder, they check, and repeat, every run in it, where
// they used to call the folder itself an "INCOMPLETE run". On the real
// `hrsg`, with a 60 s scenario under two policies (a few seconds in all).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "supervisor/log_reader.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::CliResult;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }
using test_support::Has;

class StudyFolders : public ::testing::Test {
 protected:
  StudyFolders() : scratch_("hrsg_study_folders_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    test_support::WriteFile(scratch_ / "short.toml", test_support::kShortScenarioToml);
    const CliResult c = Run("compare " + Quote(scratch_ / "short.toml") + " --policies fixed:pi,fixed:pinn --no-report --out " +
                            Quote(Cmp()));
    EXPECT_EQ(c.exit_code, 0) << c.err;
  }
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  fs::path Cmp() const { return scratch_ / "cmp"; }
  test_support::ScratchDir scratch_;
};

TEST_F(StudyFolders, RunFoldersInFindsEveryRunOfAComparisonAndARunFolderItself) {
  const std::vector<fs::path> runs = supervisor::RunFoldersIn(Cmp());
  ASSERT_EQ(runs.size(), 2u);
  for (const auto& r : runs) EXPECT_TRUE(fs::exists(r / "manifest.json")) << r;
  EXPECT_EQ(supervisor::RunFoldersIn(runs.front()), std::vector<fs::path>{runs.front()});
  EXPECT_TRUE(supervisor::RunFoldersIn(scratch_ / "nowhere").empty());
  EXPECT_TRUE(supervisor::IsRunFolder(runs.front()));
  EXPECT_FALSE(supervisor::IsRunFolder(Cmp()));
}

TEST_F(StudyFolders, LogCheckChecksEveryRunAndNamesTheInconsistentOne) {
  const CliResult ok = Run("log-check " + Quote(Cmp()));
  EXPECT_EQ(ok.exit_code, 0) << ok.out << ok.err;
  EXPECT_TRUE(Has(ok.out, "2 run folders under")) << ok.out;
  EXPECT_FALSE(Has(ok.out, "INCOMPLETE")) << ok.out;
  EXPECT_FALSE(Has(ok.out, "NOT CONSISTENT")) << ok.out;

  // A record taken out of one run's timeseries.csv: a gap in seq.
  const fs::path broken = supervisor::RunFoldersIn(Cmp()).back() / "timeseries.csv";
  std::vector<std::string> lines = test_support::ReadLines(broken);
  ASSERT_GT(lines.size(), 10u);
  lines.erase(lines.begin() + 5);
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  test_support::WriteFile(broken, text);
  const CliResult bad = Run("log-check " + Quote(Cmp()));
  EXPECT_EQ(bad.exit_code, 1) << bad.out;
  EXPECT_TRUE(Has(bad.out, "1 with a log missing or inconsistent")) << bad.out;
  EXPECT_TRUE(Has(bad.err, broken.string())) << bad.err;
}

TEST_F(StudyFolders, RerunRepeatsEveryRunIntoTheSamePlaceUnderOut) {
  const fs::path out = scratch_ / "again";
  const CliResult c = Run("rerun " + Quote(Cmp()) + " --out " + Quote(out));
  EXPECT_EQ(c.exit_code, 0) << c.out << c.err;
  EXPECT_TRUE(Has(c.out, "rerun: 2 runs under")) << c.out;
  EXPECT_TRUE(Has(c.out, "2 identical, 0 differ, 0 could not be rerun")) << c.out;
  for (const auto& run : supervisor::RunFoldersIn(Cmp())) {
    const fs::path again = out / fs::relative(run, Cmp());
    EXPECT_EQ(test_support::Slurp(again / "timeseries.csv"), test_support::Slurp(run / "timeseries.csv")) << again;
    EXPECT_EQ(test_support::Slurp(again / "events.csv"), test_support::Slurp(run / "events.csv")) << again;
  }
}

}  // namespace
}  // namespace hrsg::apps
