// `--column ROLE=NAME` (apps/column_option) on the real `hrsg`: replay,
// calibrate and lstm predict read a renamed header through it to the same
// results as the default names; an unknown role is a usage error (exit 2)
// naming the command's roles, a missing column a work error (exit 1) naming
// the file, the column and the role, in the same words for all three.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::CliResult;
using test_support::Slurp;
using test_support::WriteFile;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }
using test_support::Has;

/// `text` with its first line replaced by `header`.
std::string WithHeader(const std::string& text, const std::string& header) {
  return header + text.substr(text.find('\n'));
}

class ColumnOption : public ::testing::Test {
 protected:
  ColumnOption() : scratch_("hrsg_column_option_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {}
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  test_support::ScratchDir scratch_;
};

TEST_F(ColumnOption, ReplayReadsARenamedHeaderAndNamesUnknownRolesAndMissingColumns) {
  std::string rec = "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s\n";
  char buf[160];
  for (int k = 0; k < 300; ++k) {
    std::snprintf(buf, sizeof buf, "%d,515,%.3f,%.3f,560,%.3f,65,%.4f\n", k, 515 + 2 * std::sin(k / 50.0),
                  420 + std::sin(k / 40.0), 530 + 5 * std::sin(k / 300.0), 0.5 + 0.05 * std::sin(k / 60.0));
    rec += buf;
  }
  WriteFile(scratch_ / "default.csv", rec);
  WriteFile(scratch_ / "renamed.csv", WithHeader(rec, "Time,SP,TT101,TT102,TT103,TT_GT,FT201,FCV301"));
  const std::string common = " --policy fixed:pi_paper --estimator-model reduced --no-report --out ";
  const CliResult a = Run("replay " + Quote(scratch_ / "default.csv") + common + Quote(scratch_ / "a"));
  ASSERT_EQ(a.exit_code, 0) << a.err;
  // Repeated and comma-separated items mix.
  const CliResult b = Run("replay " + Quote(scratch_ / "renamed.csv") +
                          " --column t=Time,r=SP --column y=TT101 --column x2=TT102,t_in=TT103 --column tgt=TT_GT "
                          "--column steam_flow=FT201 --column u=FCV301" +
                          common + Quote(scratch_ / "b"));
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_EQ(Slurp(scratch_ / "b" / "timeseries.csv"), Slurp(scratch_ / "a" / "timeseries.csv"));

  const CliResult unknown = Run("replay " + Quote(scratch_ / "renamed.csv") + " --column temp=TT101" + common +
                                Quote(scratch_ / "c"));
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_TRUE(Has(unknown.err, "hrsg: error: --column: unknown role 'temp' for replay (roles: leak_true, r, "
                               "steam_flow, t, t_in, tgt, u, u_prev, x2, y, y_true)"))
      << unknown.err;
  EXPECT_FALSE(fs::exists(scratch_ / "c"));
  const CliResult missing = Run("replay " + Quote(scratch_ / "default.csv") + " --column y=TT101" + common +
                                Quote(scratch_ / "d"));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_TRUE(Has(missing.err, "default.csv: missing column 'TT101' (role y; map it with --column y=NAME)"))
      << missing.err;
  const CliResult malformed = Run("replay " + Quote(scratch_ / "default.csv") + " --column y" + common +
                                  Quote(scratch_ / "e"));
  EXPECT_EQ(malformed.exit_code, 2);
  EXPECT_TRUE(Has(malformed.err, "--column: expects ROLE=NAME, got 'y'")) << malformed.err;
}

/// The fitted parameters of DIR/calibration.json (the rest names the file).
std::string Fitted(const fs::path& dir) {
  const std::string j = Slurp(dir / "calibration.json");
  const size_t at = j.find("\"fitted_parameters\"");
  return at == std::string::npos ? std::string() : j.substr(at, j.find('}', at) - at);
}

TEST_F(ColumnOption, CalibrateReadsARenamedHeaderAndNamesUnknownRolesAndMissingColumns) {
  // A 10-minute truth experiment, 10 evaluations: the fit itself is not the point.
  const std::string fast = " --max-evaluations 10 --out ";
  const CliResult a = Run("calibrate " + Quote(scratch_ / "rec.csv") + " --write-truth-experiment --duration-s 600" +
                          fast + Quote(scratch_ / "a"));
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const std::string rec = Slurp(scratch_ / "rec.csv");
  ASSERT_EQ(rec.substr(0, rec.find('\n')),
            "t_s,u_cmd_kg_s,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,y_c,x2_c,spray_kg_s");
  WriteFile(scratch_ / "renamed.csv", WithHeader(rec, "Time,FCV301,TT101,TT102,TT103,TT_GT,FT201,a,b,c"));
  const CliResult b = Run("calibrate " + Quote(scratch_ / "renamed.csv") +
                          " --column t=Time,u=FCV301,y=TT101,x2=TT102,t_in=TT103,tgt=TT_GT,steam_flow=FT201" + fast +
                          Quote(scratch_ / "b"));
  ASSERT_EQ(b.exit_code, 0) << b.err;
  ASSERT_FALSE(Fitted(scratch_ / "a").empty());
  EXPECT_EQ(Fitted(scratch_ / "b"), Fitted(scratch_ / "a"));
  // The older --col-* spellings still work, as aliases.
  const CliResult alias = Run("calibrate " + Quote(scratch_ / "renamed.csv") +
                              " --col-time Time --col-valve FCV301 --col-y TT101 --col-x2 TT102 --col-tin TT103 "
                              "--col-tgt TT_GT --col-steam FT201" +
                              fast + Quote(scratch_ / "alias"));
  ASSERT_EQ(alias.exit_code, 0) << alias.err;
  EXPECT_EQ(Fitted(scratch_ / "alias"), Fitted(scratch_ / "a"));

  const CliResult unknown = Run("calibrate " + Quote(scratch_ / "rec.csv") + " --column r=SP" + fast +
                                Quote(scratch_ / "c"));
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_TRUE(Has(unknown.err, "hrsg: error: --column: unknown role 'r' for calibrate (roles: spray, steam_flow, t, "
                               "t_in, tgt, u, x2, y)"))
      << unknown.err;
  const CliResult missing = Run("calibrate " + Quote(scratch_ / "renamed.csv") + fast + Quote(scratch_ / "d"));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_TRUE(Has(missing.err, "renamed.csv: missing column 't_s' (role t; map it with --column t=NAME)"))
      << missing.err;
}

TEST_F(ColumnOption, LstmPredictReadsARenamedHeaderAndNamesUnknownRolesAndMissingColumns) {
  const std::string model = std::string(HRSG_SOURCE_DIR) + "/data/models/lstm_default.json";
  std::string series = "e_c,y_c,tgt_c,u_kg_s,flow_kg_s,note\n";
  char buf[160];
  for (int k = 0; k < 40; ++k) {
    std::snprintf(buf, sizeof buf, "%.3f,%.3f,%.3f,%.4f,%.2f,row %d\n", 2 * std::sin(k / 7.0),
                  515 - 2 * std::sin(k / 7.0), 530 + k * 0.5, 0.5 + 0.01 * k, 60 + 0.1 * k, k);
    series += buf;
  }
  WriteFile(scratch_ / "series.csv", series);
  WriteFile(scratch_ / "renamed.csv", WithHeader(series, "err,TT101,TT_GT,FCV301,FT201,note"));
  const std::string m = " --model " + Quote(model) + " --input ";
  const CliResult a = Run("lstm predict" + m + Quote(scratch_ / "series.csv") + " --out " + Quote(scratch_ / "a.csv"));
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const CliResult b = Run("lstm predict" + m + Quote(scratch_ / "renamed.csv") +
                          " --column e=err,y=TT101,tgt=TT_GT,u=FCV301,steam_flow=FT201 --out " +
                          Quote(scratch_ / "b.csv"));
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const std::string gains = Slurp(scratch_ / "a.csv");
  EXPECT_EQ(std::count(gains.begin(), gains.end(), '\n'), 1 + 40 - 30 + 1);  // header + L - N + 1 rows (window 30)
  EXPECT_EQ(Slurp(scratch_ / "b.csv"), gains);

  const CliResult unknown = Run("lstm predict" + m + Quote(scratch_ / "series.csv") + " --column x2=TT102 --out " +
                                Quote(scratch_ / "c.csv"));
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_TRUE(Has(unknown.err, "hrsg: error: --column: unknown role 'x2' for lstm predict (roles: e, steam_flow, "
                               "tgt, u, y)"))
      << unknown.err;
  const CliResult missing = Run("lstm predict" + m + Quote(scratch_ / "renamed.csv") + " --out " +
                                Quote(scratch_ / "d.csv"));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_TRUE(Has(missing.err, "renamed.csv: missing column 'e_c' (role e; map it with --column e=NAME)"))
      << missing.err;
}

}  // namespace
}  // namespace hrsg::apps
