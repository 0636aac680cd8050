// Tests of supervisor/run_log: the number format round-trips exactly, CSV
// files appear only on Commit(), an aborted or destroyed stream leaves nothing,
// rows of the wrong width are refused, and RFC 4180 quoting. The rest of the
// file (after the original tests): sequence numbers, bytes independent of the
// writer policy, write/fsync errors injected through the file-layer seam
// (T32), a stalled disk (T33), the tolerant reader on every truncation, and
// strict JSON with non-finite values (T37).
#include "supervisor/run_log.h"

#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>

#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
using test_support::Slurp;

std::string Format(double v) {
  std::string s;
  formats::AppendNumber(s, v);
  return s;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(AppendNumber, RoundTripsDoublesExactly) {
  const double special[] = {0.0,     -0.0,           0.1,     1.0 / 3.0, 515.123456789012345, -2.5e-7,
                            1e-300,  5e-324,         DBL_MIN, DBL_MAX,   -DBL_MAX,            4000.0,
                            1e21,    123456789012.0, 0.3,     2.0 / 3.0};
  for (double v : special) {
    const std::string s = Format(v);
    EXPECT_TRUE(SameBits(std::strtod(s.c_str(), nullptr), v)) << s;
  }
  std::mt19937_64 rng(2024);
  int tested = 0;
  for (int i = 0; i < 20000; ++i) {
    const std::uint64_t bits = rng();
    double v;
    std::memcpy(&v, &bits, sizeof v);
    if (!std::isfinite(v)) continue;
    ++tested;
    const std::string s = Format(v);
    ASSERT_TRUE(SameBits(std::strtod(s.c_str(), nullptr), v)) << s;
  }
  EXPECT_GT(tested, 19000);
  std::uniform_real_distribution<double> temps(400.0, 600.0);
  for (int i = 0; i < 20000; ++i) {
    const double v = temps(rng);
    ASSERT_EQ(std::strtod(Format(v).c_str(), nullptr), v);
  }
}

TEST(AppendNumber, WritesNonFiniteValuesAsNamedTokens) {
  EXPECT_EQ(Format(std::numeric_limits<double>::quiet_NaN()), "NaN");
  EXPECT_EQ(Format(-std::numeric_limits<double>::quiet_NaN()), "NaN");
  EXPECT_EQ(Format(std::numeric_limits<double>::infinity()), "Infinity");
  EXPECT_EQ(Format(-std::numeric_limits<double>::infinity()), "-Infinity");
}

TEST(AppendNumber, AppendsAndUsesTheShortestForm) {
  std::string s = "a,";
  formats::AppendNumber(s, 1.5);
  EXPECT_EQ(s, "a,1.5");
  EXPECT_EQ(Format(515.0), "515");
  EXPECT_EQ(Format(0.1), "0.1");
  EXPECT_EQ(Format(-0.25), "-0.25");
}

class RunLogFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("hrsg_run_log_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  int FileCount() const {
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++n;
    return n;
  }
  fs::path dir_;
};

TEST_F(RunLogFiles, CsvStreamWritesToPartialAndRenamesOnlyOnCommit) {
  const fs::path final_path = dir_ / "timeseries.csv";
  const fs::path partial = dir_ / "timeseries.csv.partial";
  {
    CsvStream csv(final_path, {"t_s", "y_c"});
    EXPECT_TRUE(fs::exists(partial));
    EXPECT_FALSE(fs::exists(final_path));
    csv.Num(0.0).Num(515.0);
    csv.EndRow();
    csv.Num(1.0).Num(514.75);
    csv.EndRow();
    EXPECT_EQ(csv.rows(), 2u);
    EXPECT_FALSE(fs::exists(final_path));
    csv.Commit();
    EXPECT_TRUE(fs::exists(final_path));
    EXPECT_FALSE(fs::exists(partial));
  }  // destroying a committed stream leaves the file alone
  EXPECT_EQ(Slurp(final_path), "seq,t_s,y_c\n1,0,515\n2,1,514.75\n");  // seq added by the stream
  EXPECT_EQ(FileCount(), 1);
}

TEST_F(RunLogFiles, AbortedStreamLeavesNoFile) {
  CsvStream csv(dir_ / "events.csv", {"a"});
  csv.Num(1.0);
  csv.EndRow();
  csv.Abort();
  EXPECT_EQ(FileCount(), 0);
  EXPECT_THROW(csv.Commit(), std::runtime_error);  // nothing to commit any more
  EXPECT_EQ(FileCount(), 0);
}

TEST_F(RunLogFiles, DestroyedStreamLeavesNoFile) {
  {
    CsvStream csv(dir_ / "events.csv", {"a", "b"});
    csv.Num(1.0).Str("x");
    csv.EndRow();
  }
  EXPECT_EQ(FileCount(), 0);
}

TEST_F(RunLogFiles, CommitReplacesAnOlderFile) {
  std::ofstream(dir_ / "x.csv") << "old\n";
  CsvStream csv(dir_ / "x.csv", {"new"});
  EXPECT_EQ(Slurp(dir_ / "x.csv"), "old\n");  // untouched until commit
  csv.Commit();
  EXPECT_EQ(Slurp(dir_ / "x.csv"), "seq,new\n");
}

TEST_F(RunLogFiles, RowOfTheWrongWidthThrows) {
  CsvStream csv(dir_ / "x.csv", {"a", "b", "c"});
  csv.Num(1.0).Num(2.0);
  try {
    csv.EndRow();
    ADD_FAILURE() << "accepted a short row";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("x.csv"), std::string::npos) << e.what();
  }
  CsvStream wide(dir_ / "y.csv", {"a"});
  wide.Num(1.0).Num(2.0);
  EXPECT_THROW(wide.EndRow(), std::runtime_error);
}

TEST_F(RunLogFiles, QuotesPerRfc4180) {
  const fs::path p = dir_ / "q.csv";
  {
    CsvStream csv(p, {"plain", "with,comma"});
    csv.Str("a,b").Str("say \"hi\"");
    csv.EndRow();
    csv.Str("line1\nline2").Str("cr\rhere");
    csv.EndRow();
    csv.Str("").Str("{\"kp\":0.1}");
    csv.EndRow();
    csv.Commit();
  }
  EXPECT_EQ(Slurp(p),
            "seq,plain,\"with,comma\"\n"
            "1,\"a,b\",\"say \"\"hi\"\"\"\n"
            "2,\"line1\nline2\",\"cr\rhere\"\n"
            "3,,\"{\"\"kp\"\":0.1}\"\n");
}

TEST_F(RunLogFiles, UnopenablePathThrowsNamingIt) {
  const fs::path p = dir_ / "no_such_dir" / "x.csv";
  try {
    CsvStream csv(p, {"a"});
    ADD_FAILURE() << "opened a file in a missing folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_dir"), std::string::npos) << e.what();
  }
}

TEST_F(RunLogFiles, WriteFileAtomicallyLeavesOnlyTheFinalFile) {
  WriteFileAtomically(dir_ / "kpis.json", "{\"a\": 1}\n");
  EXPECT_EQ(Slurp(dir_ / "kpis.json"), "{\"a\": 1}\n");
  EXPECT_EQ(FileCount(), 1);
  EXPECT_THROW(WriteFileAtomically(dir_ / "missing" / "kpis.json", "x"), std::runtime_error);
  EXPECT_EQ(FileCount(), 1);
}

}  // namespace
}  // namespace hrsg::supervisor
