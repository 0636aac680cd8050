// Log rotation for runs of weeks (issue 23 item 5, docs/logging.md
// "Rotation"): by size (LogPolicy::rotate_bytes) and on request
// (CsvStream::Rotate, ControlLoop::RotateLogs). The rotated files, read in
// their chain order without their repeated headers, are byte for byte the
// unrotated file; the writer policy does not change a byte; seq continues;
// `hrsg log-check` (CheckRunLogs) reads a rotated set, a killed one (one
// .partial, every earlier file complete) and one with a write error in it;
// 10,000 rotations leave one open file and no growing state.
#include <gtest/gtest.h>
#include <malloc.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "supervisor/log_reader.h"
#include "supervisor/loop.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

using ::hrsg::test_support::Slurp;

class Rotation : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("hrsg_rotation_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    SetFileOpsForTesting(nullptr);
    SetDefaultLogPolicy(LogPolicy{});
    fs::remove_all(dir_);
  }
  fs::path dir_;
};

const std::vector<std::string> kHeader{"t_s", "y_c", "active"};

/// Row i of a deterministic log (numbers, non-finite values, text with a
/// quote, a comma and a line break inside a field, rows of varying length).
void WriteRow(CsvStream& csv, int i) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(i) * 7919u + 7u);
  std::normal_distribution<double> n(515.0, 3.0);
  const double v = i % 97 == 0 ? kNaN : i % 89 == 0 ? -kInf : n(rng);
  csv.Num(i).Num(v).Str(i % 13 == 0 ? "quote \"x\",\nnewline" : i % 7 == 0 ? "simplex:pinn" : "pi");
  csv.EndRow();
}

/// The log's files in chain order (ReadLogChain), as paths.
std::vector<fs::path> ChainFiles(const fs::path& dir, const std::string& name) {
  std::vector<fs::path> out;
  for (const auto& f : ReadLogChain(dir, name).files) out.push_back(f.path);
  return out;
}

/// The records of CSV text, each with its line feed (RFC 4180: a line feed
/// inside quotes does not end one). The header is records[0].
std::vector<std::string> Records(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (const char c : text) {
    cur += c;
    if (c == '"') quoted = !quoted;
    if (c == '\n' && !quoted) {
      out.push_back(cur);
      cur.clear();
    }
  }
  if (!cur.empty()) out.push_back(cur);  // a truncated tail
  return out;
}

/// The files' contents joined, each without its header line.
std::string Concatenated(const std::vector<fs::path>& files) {
  std::string all;
  for (const auto& f : files) {
    const std::string t = Slurp(f);
    const auto nl = t.find('\n');
    all += nl == std::string::npos ? std::string() : t.substr(nl + 1);
  }
  return all;
}

/// Header line plus data records of an unrotated reference log of `rows` rows.
std::string Reference(const fs::path& path, int rows) {
  LogPolicy p;
  p.async = false;
  CsvStream csv(path, kHeader, p);
  for (int i = 0; i < rows; ++i) WriteRow(csv, i);
  csv.Commit();
  return Slurp(path);
}

std::string WithoutHeader(const std::string& text) { return text.substr(text.find('\n') + 1); }

/// Files of the folder whose name ends with `suffix`.
int CountEnding(const fs::path& dir, const std::string& suffix) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename().string().ends_with(suffix);
  return n;
}

LogPolicy Sync1() {
  LogPolicy p;
  p.async = false;
  p.flush_rows = 1;
  return p;
}
LogPolicy AsyncSmall() {
  LogPolicy p;
  p.flush_rows = 7;
  p.flush_seconds = 0.001;
  return p;
}

// ------------------------------------------------------------ by size

TEST_F(Rotation, BySizeEachFileReachesTheLimitHoldsAtMostOneRowMoreAndTheSetIsTheUnrotatedFile) {
  constexpr int kRows = 3000;
  const std::string ref = Reference(dir_ / "ref.csv", kRows);
  const std::string head = ref.substr(0, ref.find('\n') + 1);
  std::size_t longest_row = 0;
  for (const auto& r : Records(WithoutHeader(ref))) longest_row = std::max(longest_row, r.size());
  for (const std::uint64_t limit : {std::uint64_t{1}, std::uint64_t{500}, std::uint64_t{4096}, std::uint64_t{30000}}) {
    std::vector<std::map<std::string, std::string>> sets;  // per policy: file name -> bytes
    for (LogPolicy p : {LogPolicy{}, Sync1(), AsyncSmall()}) {
      p.rotate_bytes = limit;
      // Thousands of files: without fsync (a file and a folder fsync each
      // would take minutes on a shared disk; the bytes do not depend on it).
      p.fsync = limit > 500;
      const fs::path d = dir_ / ("l" + std::to_string(limit) + "_p" + std::to_string(sets.size()));
      fs::create_directories(d);
      CsvStream csv(d / "timeseries.csv", kHeader, p);
      for (int i = 0; i < kRows; ++i) WriteRow(csv, i);
      csv.Commit();
      const std::vector<fs::path> files = ChainFiles(d, "timeseries.csv");
      ASSERT_GE(files.size(), 1u);
      EXPECT_EQ(csv.status().rotations, files.size() - 1);
      EXPECT_EQ(CountEnding(d, ".partial"), 0);
      EXPECT_EQ(Concatenated(files), WithoutHeader(ref)) << "limit " << limit;
      std::map<std::string, std::string> set;
      for (std::size_t k = 0; k < files.size(); ++k) {
        EXPECT_EQ(files[k].filename(), LogSegmentPath(d / "timeseries.csv", static_cast<int>(k)).filename());
        const std::string t = Slurp(files[k]);
        ASSERT_TRUE(t.starts_with(head)) << files[k];
        const std::vector<std::string> recs = Records(t);
        ASSERT_GE(recs.size(), 2u) << files[k] << ": a rotated file holds at least one record";
        // Without its last record the file is below the limit (the row that
        // made it reach the limit is its last), and a file followed by
        // another one has reached it.
        EXPECT_LT(t.size() - recs.back().size(), std::max<std::uint64_t>(limit, head.size() + 1)) << files[k];
        EXPECT_LE(t.size(), limit + longest_row + head.size()) << files[k];
        if (k + 1 < files.size()) {
          EXPECT_GE(t.size(), limit) << files[k];
        }
        set[files[k].filename().string()] = t;
      }
      if (limit == 1) {
        EXPECT_EQ(files.size(), static_cast<std::size_t>(kRows)) << "one record per file";
      }
      if (limit == 30000) {
        EXPECT_LT(files.size(), 10u);
      }
      sets.push_back(std::move(set));
    }
    EXPECT_EQ(sets[0], sets[1]) << "limit " << limit << ": async and sync give the same files";
    EXPECT_EQ(sets[0], sets[2]) << "limit " << limit << ": batch size changes no byte";
  }
}

TEST_F(Rotation, ZeroRotateBytesIsTheDefaultAndWritesOneFile) {
  EXPECT_EQ(LogPolicy{}.rotate_bytes, 0u);
  const std::string ref = Reference(dir_ / "timeseries.csv", 2000);
  EXPECT_EQ(ChainFiles(dir_, "timeseries.csv").size(), 1u);
  EXPECT_FALSE(fs::exists(dir_ / "timeseries.1.csv"));
}

// ------------------------------------------------------------ on request

TEST_F(Rotation, RotateAtArbitraryRowsGivesTheSameFilesUnderEveryPolicyAndSeqContinues) {
  constexpr int kRows = 2500;
  const std::string ref = Reference(dir_ / "ref.csv", kRows);
  // Seeded rotation points: several at one row boundary, one before the
  // first row and one after the last (neither makes an empty file).
  std::mt19937 rng(23);
  std::uniform_int_distribution<int> at(0, kRows);
  std::multiset<int> points{0, 0, 1, 1, 1, kRows, kRows};
  for (int k = 0; k < 60; ++k) points.insert(at(rng));
  std::set<int> distinct_inner;  // boundaries with a record before and after
  for (int p : points)
    if (p > 0 && p < kRows) distinct_inner.insert(p);
  std::vector<std::map<std::string, std::string>> sets;
  for (LogPolicy p : {LogPolicy{}, Sync1(), AsyncSmall()}) {
    const fs::path d = dir_ / ("p" + std::to_string(sets.size()));
    fs::create_directories(d);
    CsvStream csv(d / "events.csv", kHeader, p);
    auto next = points.begin();
    for (int i = 0; i <= kRows; ++i) {
      for (; next != points.end() && *next == i; ++next) csv.Rotate();
      if (i < kRows) WriteRow(csv, i);
    }
    csv.Commit();
    const LogChainReport chain = ReadLogChain(d, "events.csv");
    // A rotation after the last row makes one header-only file at the end.
    ASSERT_EQ(chain.files.size(), distinct_inner.size() + 2);
    EXPECT_EQ(csv.status().rotations, distinct_inner.size() + 1);
    EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(d));
    EXPECT_EQ(chain.records, static_cast<std::uint64_t>(kRows));
    EXPECT_EQ(chain.first_seq, 1u);
    EXPECT_EQ(chain.last_seq, static_cast<std::uint64_t>(kRows));
    // Each file starts at the row after a rotation point: seq = row + 1.
    auto b = distinct_inner.begin();
    for (std::size_t k = 0; k + 1 < chain.files.size(); ++k) {
      const LogFileReport& f = chain.files[k];
      EXPECT_EQ(f.state, LogFileState::kCommitted);
      EXPECT_EQ(f.first_seq, k == 0 ? 1u : static_cast<std::uint64_t>(*std::prev(b)) + 1) << f.path;
      EXPECT_EQ(f.last_seq, b == distinct_inner.end() ? static_cast<std::uint64_t>(kRows)
                                                       : static_cast<std::uint64_t>(*b))
          << f.path;
      if (b != distinct_inner.end()) ++b;
    }
    EXPECT_EQ(chain.files.back().records, 0u);
    std::vector<fs::path> files;
    std::map<std::string, std::string> set;
    for (const auto& f : chain.files) {
      files.push_back(f.path);
      set[f.path.filename().string()] = Slurp(f.path);
    }
    EXPECT_EQ(Concatenated(files), WithoutHeader(ref));
    sets.push_back(std::move(set));
  }
  EXPECT_EQ(sets[0], sets[1]);
  EXPECT_EQ(sets[0], sets[2]);
}

TEST_F(Rotation, RotateAndRotateBytesTogetherAfterSyncAndAfterCommit) {
  constexpr int kRows = 1200;
  const std::string ref = Reference(dir_ / "ref.csv", kRows);
  std::vector<std::map<std::string, std::string>> sets;
  for (LogPolicy p : {LogPolicy{}, Sync1()}) {
    p.rotate_bytes = 8000;
    const fs::path d = dir_ / ("p" + std::to_string(sets.size()));
    fs::create_directories(d);
    CsvStream csv(d / "timeseries.csv", kHeader, p);
    for (int i = 0; i < kRows; ++i) {
      if (i % 111 == 50) csv.Rotate();
      if (i == 1000) csv.Sync();  // the writer stops; the rest (and one rotation) waits for Commit
      WriteRow(csv, i);
    }
    csv.Commit();
    csv.Rotate();  // no-op once committed
    EXPECT_EQ(CountEnding(d, ".partial"), 0);
    const std::vector<fs::path> files = ChainFiles(d, "timeseries.csv");
    EXPECT_EQ(Concatenated(files), WithoutHeader(ref));
    std::map<std::string, std::string> set;
    for (const auto& f : files) set[f.filename().string()] = Slurp(f);
    sets.push_back(std::move(set));
  }
  EXPECT_EQ(sets[0], sets[1]);
  EXPECT_GT(sets[0].size(), 11u);
}

// ------------------------------------------------------------ log-check

TEST_F(Rotation, LogCheckReadsARotatedSetFindsEveryRowAndFlagsAMissingOrForeignFile) {
  constexpr int kRows = 4000;
  LogPolicy p;
  p.rotate_bytes = 20000;
  {
    CsvStream ts(dir_ / "timeseries.csv", kHeader, p);
    CsvStream ev(dir_ / "events.csv", kHeader, p);
    for (int i = 0; i < kRows; ++i) {
      WriteRow(ts, i);
      if (i % 10 == 0) WriteRow(ev, i);
      if (i % 1000 == 999) ev.Rotate();
    }
    ts.Commit();
    ev.Commit();
  }
  WriteFileAtomically(dir_ / "kpis.json", "{}\n");
  const RunLogCheck c = CheckRunLogs(dir_);
  const std::string report = FormatRunLogCheck(c);
  EXPECT_TRUE(c.complete) << report;
  ASSERT_EQ(c.logs.size(), 2u);
  const LogChainReport& ts = c.logs[0];
  EXPECT_TRUE(ts.Consistent()) << report;
  EXPECT_EQ(ts.records, static_cast<std::uint64_t>(kRows));
  EXPECT_EQ(ts.last_seq, static_cast<std::uint64_t>(kRows));
  EXPECT_GT(ts.files.size(), 5u);
  EXPECT_EQ(ts.rotated_files(), ts.files.size() - 1);
  EXPECT_EQ(ts.failed_files(), 0u);
  std::uint64_t sum = 0;
  for (const auto& f : ts.files) sum += f.records;
  EXPECT_EQ(sum, static_cast<std::uint64_t>(kRows));
  const LogChainReport& ev = c.logs[1];
  EXPECT_TRUE(ev.Consistent()) << report;
  EXPECT_EQ(ev.records, static_cast<std::uint64_t>(kRows / 10));
  EXPECT_EQ(ev.files.size(), 4u + 1u) << report;  // 4 rotations by request (the last leaves a header-only file)
  // The report names every file and its records.
  EXPECT_NE(report.find("timeseries.csv: 4000 records in " + std::to_string(ts.files.size()) + " files (" +
                        std::to_string(ts.files.size() - 1) + " rotated, 0 failed, replaced)"),
            std::string::npos)
      << report;
  for (const auto& f : ts.files)
    EXPECT_NE(report.find("    " + f.path.filename().string() + " [committed]: " + std::to_string(f.records) +
                          " records (seq " + std::to_string(f.first_seq) + ".." + std::to_string(f.last_seq) + ")"),
              std::string::npos)
        << report;

  // A missing middle file is a gap of exactly its records.
  const LogFileReport third = ts.files[2];
  fs::rename(third.path, dir_ / "aside.csv");
  const LogChainReport holed = ReadLogChain(dir_, "timeseries.csv");
  EXPECT_FALSE(holed.Consistent());
  ASSERT_EQ(holed.gaps.size(), 1u);
  EXPECT_EQ(holed.gaps[0].after_seq, third.first_seq - 1);
  EXPECT_EQ(holed.gaps[0].missing, third.records);
  EXPECT_EQ(holed.records, kRows - third.records);
  fs::rename(dir_ / "aside.csv", third.path);
  ASSERT_TRUE(ReadLogChain(dir_, "timeseries.csv").Consistent());

  // A file that starts by repeating the last record of a complete file: a
  // duplicate (only a failed write leaves records that the next file repeats).
  {
    const std::string prev = Slurp(ts.files[1].path);
    const std::vector<std::string> recs = Records(prev);
    const std::string cur = Slurp(ts.files[2].path);
    const std::string head = cur.substr(0, cur.find('\n') + 1);
    test_support::WriteFile(ts.files[2].path, head + recs.back() + cur.substr(head.size()));
    const LogChainReport dup = ReadLogChain(dir_, "timeseries.csv");
    EXPECT_EQ(dup.repeated, 1u);
    EXPECT_FALSE(dup.Consistent());
    EXPECT_NE(FormatRunLogCheck(CheckRunLogs(dir_)).find("1 records repeated"), std::string::npos);
    test_support::WriteFile(ts.files[2].path, cur);
  }
  // Another header (another run's or build's file) in the chain.
  {
    const std::string cur = Slurp(ts.files[3].path);
    test_support::WriteFile(ts.files[3].path, "seq,t_s,y_c,other\n" + cur.substr(cur.find('\n') + 1));
    const LogChainReport foreign = ReadLogChain(dir_, "timeseries.csv");
    ASSERT_EQ(foreign.header_mismatch.size(), 1u);
    EXPECT_EQ(foreign.header_mismatch[0], ts.files[3].path.filename().string());
    EXPECT_FALSE(foreign.Consistent());
    test_support::WriteFile(ts.files[3].path, cur);
  }
  EXPECT_TRUE(ReadLogChain(dir_, "timeseries.csv").Consistent());
  // Killed between creating the next file and writing its header: an empty
  // last .partial holds nothing; the same in the middle of a chain does not
  // (a file there had records or at least its header).
  const std::size_t n = ts.files.size();
  const fs::path next = LogSegmentPath(dir_ / "timeseries.csv", static_cast<int>(n)).string() + ".partial";
  test_support::WriteFile(next, "");
  {
    const LogChainReport opened = ReadLogChain(dir_, "timeseries.csv");
    ASSERT_EQ(opened.files.size(), n + 1);
    EXPECT_TRUE(opened.OpenedWhenKilled(n));
    EXPECT_TRUE(opened.Consistent()) << FormatRunLogCheck(CheckRunLogs(dir_));
    EXPECT_EQ(opened.records, static_cast<std::uint64_t>(kRows));
    EXPECT_NE(FormatRunLogCheck(CheckRunLogs(dir_)).find("before its header: holds nothing"), std::string::npos);
  }
  test_support::WriteFile(LogSegmentPath(dir_ / "timeseries.csv", static_cast<int>(n + 1)), Slurp(ts.files[0].path));
  {
    const LogChainReport middle = ReadLogChain(dir_, "timeseries.csv");
    EXPECT_FALSE(middle.OpenedWhenKilled(n));
    EXPECT_FALSE(middle.Consistent());
  }
}

// ------------------------------------------------------------ kill -9

/// Child: writes `rows` rows with rotation (by size and every 150 rows), then
/// kills itself without Commit (rows < 0: writes until killed by the parent).
[[noreturn]] void ChildWrites(const fs::path& dir, const LogPolicy& p, int rows) {
  CsvStream ts(dir / "timeseries.csv", kHeader, p);
  CsvStream ev(dir / "events.csv", kHeader, p);
  for (int i = 0; rows < 0 || i < rows; ++i) {
    WriteRow(ts, i);
    if (i % 5 == 0) WriteRow(ev, i);
    if (i % 150 == 149) {
      ts.Rotate();
      ev.Rotate();
    }
    if (rows < 0 && i % 64 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ::raise(SIGKILL);
  ::_exit(3);  // not reached
}

/// The folder left by a killed writer: every file but the last committed,
/// the last one NAME.partial, the chain without a gap. Returns its records.
std::uint64_t CheckKilledChain(const fs::path& dir, const std::string& name, const std::string& report) {
  const LogChainReport c = ReadLogChain(dir, name);
  EXPECT_FALSE(c.files.empty()) << report;
  if (c.files.empty()) return 0;
  for (std::size_t k = 0; k + 1 < c.files.size(); ++k) {
    EXPECT_EQ(c.files[k].state, LogFileState::kCommitted) << c.files[k].path;
    EXPECT_FALSE(c.files[k].truncated_tail) << c.files[k].path;
    EXPECT_GT(c.files[k].records, 0u) << c.files[k].path;
  }
  EXPECT_EQ(c.files.back().state, LogFileState::kPartial) << report;
  EXPECT_TRUE(c.gaps.empty()) << report;
  EXPECT_TRUE(c.Consistent()) << report;
  EXPECT_EQ(c.first_seq, c.records > 0 ? 1u : 0u);
  EXPECT_EQ(c.last_seq, c.records);
  return c.records;
}

int Partials(const fs::path& dir, const std::string& stem) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string f = e.path().filename().string();
    n += f.starts_with(stem) && f.ends_with(".partial");
  }
  return n;
}

TEST_F(Rotation, AKilledRotatedRunLeavesCompleteEarlierFilesAndOnePartialThatLogCheckReads) {
  // 1. Killed right after a known row: the synchronous writer has written every row.
  for (const int rows : {1, 149, 150, 151, 1777}) {
    const fs::path d = dir_ / ("sync_" + std::to_string(rows));
    fs::create_directories(d);
    LogPolicy p = Sync1();
    p.rotate_bytes = 2000;
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) ChildWrites(d, p, rows);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    const RunLogCheck c = CheckRunLogs(d);
    const std::string report = FormatRunLogCheck(c);
    EXPECT_FALSE(c.complete) << report;
    EXPECT_EQ(Partials(d, "timeseries."), 1) << report;
    EXPECT_EQ(Partials(d, "events."), 1) << report;
    EXPECT_EQ(CheckKilledChain(d, "timeseries.csv", report), static_cast<std::uint64_t>(rows)) << report;
    EXPECT_EQ(CheckKilledChain(d, "events.csv", report), static_cast<std::uint64_t>((rows + 4) / 5)) << report;
    if (rows == 1777) {
      EXPECT_GT(c.logs[0].files.size(), 20u) << report;
    }
  }
  // 2. Killed by the parent at seeded instants, default (writer-thread) policy:
  //    what reached the disk is a prefix of the rows, in files that are complete.
  std::mt19937 rng(31);
  std::uniform_int_distribution<int> delay_ms(20, 400);
  for (int run = 0; run < 6; ++run) {
    const fs::path d = dir_ / ("async_" + std::to_string(run));
    fs::create_directories(d);
    LogPolicy p;
    p.flush_seconds = 0.005;
    p.rotate_bytes = 3000;
    p.fsync = run % 2 == 0;
    const int ms = delay_ms(rng);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) ChildWrites(d, p, -1);
    // The delay counts from the child's first file (a loaded machine may
    // take longer than the delay to start it).
    for (int w = 0; w < 5000 && !fs::exists(d / "timeseries.csv.partial") && !fs::exists(d / "timeseries.csv"); ++w)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::this_thread::sleep_for(std::chrono::milliseconds(ms));
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(status));
    const std::string report = FormatRunLogCheck(CheckRunLogs(d));
    EXPECT_LE(Partials(d, "timeseries."), 1) << report;
    EXPECT_LE(Partials(d, "events."), 1) << report;
    const LogChainReport c = ReadLogChain(d, "timeseries.csv");
    ASSERT_FALSE(c.files.empty()) << report;
    EXPECT_TRUE(c.Consistent()) << report;
    for (std::size_t k = 0; k + 1 < c.files.size(); ++k) {
      EXPECT_EQ(c.files[k].state, LogFileState::kCommitted) << report;
      EXPECT_FALSE(c.files[k].truncated_tail) << report;
    }
    EXPECT_EQ(c.last_seq, c.records) << report;
  }
}

// ------------------------------------------------------------ write errors

/// A disk whose write calls to one file (by the name it was opened under)
/// fail once, through the FileOps seam; every other call is POSIX.
struct FlakyDisk {
  static inline std::mutex mu;
  static inline std::map<int, std::string> fd_name;
  static inline std::map<std::string, int> writes;
  static inline std::string fail_file;     ///< e.g. "timeseries.3.csv.partial"
  static inline int fail_call{-1};         ///< its write call that fails (0 = header)
  static inline std::string fsync_fail_file;  ///< fsyncs of this file (or folder) fail (EIO) ...
  static inline int fsync_fail_max{1 << 30};  ///< ... this many times
  static inline int fsync_failures{0};
  static inline std::string close_fail_file;  ///< closing this file fails (EIO; the fd is closed)
  static inline int close_failures{0};
  static void Reset() {
    std::lock_guard l(mu);
    fd_name.clear();
    writes.clear();
    fail_file.clear();
    fail_call = -1;
    fsync_fail_file.clear();
    fsync_fail_max = 1 << 30;
    fsync_failures = 0;
    close_fail_file.clear();
    close_failures = 0;
  }
  static int Open(const char* path, int flags, int mode) {
    const int fd = PosixFileOps().open(path, flags, mode);
    if (fd >= 0) {
      std::lock_guard l(mu);
      fd_name[fd] = fs::path(path).filename().string();
    }
    return fd;
  }
  static ssize_t Write(int fd, const void* data, std::size_t size) {
    {
      std::lock_guard l(mu);
      const std::string& name = fd_name[fd];
      const int call = writes[name]++;
      if (name == fail_file && call == fail_call) {
        errno = ENOSPC;
        return -1;
      }
    }
    return PosixFileOps().write(fd, data, size);
  }
  static int Fsync(int fd) {
    {
      std::lock_guard l(mu);
      if (!fsync_fail_file.empty() && fd_name[fd] == fsync_fail_file && fsync_failures < fsync_fail_max) {
        ++fsync_failures;
        errno = EIO;
        return -1;
      }
    }
    return PosixFileOps().fsync(fd);
  }
  static int Close(int fd) {
    bool fail = false;
    {
      std::lock_guard l(mu);
      fail = !close_fail_file.empty() && fd_name[fd] == close_fail_file;
      close_failures += fail;
      fd_name.erase(fd);
    }
    const int rc = PosixFileOps().close(fd);
    if (fail) {
      errno = EIO;
      return -1;
    }
    return rc;
  }
  static const FileOps& Ops() {
    static const FileOps ops{Open, Write, Fsync, Close};
    return ops;
  }
};

/// Distinct records of a chain by seq (a record repeated after a failed
/// write counted once), as the bytes of the data records in seq order.
std::string DistinctRecords(const LogChainReport& chain) {
  std::map<std::uint64_t, std::string> by_seq;
  for (const auto& f : chain.files) {
    const std::vector<std::string> recs = Records(Slurp(f.path));
    for (std::size_t k = 1; k < recs.size(); ++k) by_seq.emplace(std::stoull(recs[k]), recs[k]);
  }
  std::string all;
  for (const auto& [seq, r] : by_seq) all += r;
  return all;
}

TEST_F(Rotation, AWriteErrorInARotatedRunLosesNoRowAndTheNextFilesGoOn) {
  constexpr int kRows = 3000;
  const std::string ref = WithoutHeader(Reference(dir_ / "ref.csv", kRows));
  for (LogPolicy p : {Sync1(), AsyncSmall()}) {
    p.rotate_bytes = 10000;
    const fs::path d = dir_ / (p.async ? "async" : "sync");
    fs::create_directories(d);
    FlakyDisk::Reset();
    FlakyDisk::fail_file = "timeseries.3.csv.partial";
    // A write of rows: after the header and a few rows (synchronous), or the
    // first write of rows (the writer thread may write the file in one call).
    FlakyDisk::fail_call = p.async ? 1 : 4;
    SetFileOpsForTesting(&FlakyDisk::Ops());
    CsvStream csv(d / "timeseries.csv", kHeader, p);
    for (int i = 0; i < kRows; ++i) {
      WriteRow(csv, i);
      if (i == 2500) csv.Rotate();
    }
    csv.Commit();
    SetFileOpsForTesting(nullptr);
    const LogStatus st = csv.status();
    EXPECT_EQ(st.written, static_cast<std::uint64_t>(kRows));
    EXPECT_EQ(st.Lost(), 0u);
    ASSERT_EQ(st.failed_files.size(), 1u);
    EXPECT_EQ(st.failed_files[0], "timeseries.3.csv.failed");
    const std::vector<LogIssue> issues = csv.issues();
    ASSERT_EQ(issues.size(), 1u);
    EXPECT_EQ(issues[0].cause, log_cause::kWriteError);
    EXPECT_EQ(issues[0].replacement, "timeseries.4.csv");
    EXPECT_EQ(issues[0].records_lost, 0u);
    const LogChainReport chain = ReadLogChain(d, "timeseries.csv");
    EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(d));
    EXPECT_EQ(chain.records, static_cast<std::uint64_t>(kRows));
    EXPECT_EQ(chain.failed_files(), 1u);
    EXPECT_GT(chain.files.size(), 6u) << "rotation goes on after the replacement";
    EXPECT_EQ(chain.files[3].state, LogFileState::kFailed);
    EXPECT_EQ(chain.files[4].path.filename(), "timeseries.4.csv");
    for (std::size_t k = 4; k < chain.files.size(); ++k) EXPECT_EQ(chain.files[k].state, LogFileState::kCommitted);
    EXPECT_EQ(DistinctRecords(chain), ref);
  }
}

TEST_F(Rotation, AFailedFsyncAtRotationFailsThatFileCountsItsRecordsLostExactlyAndTheLogGoesOn) {
  constexpr int kRows = 2000;
  const std::string ref = WithoutHeader(Reference(dir_ / "ref.csv", kRows));
  LogPolicy p = Sync1();
  p.rotate_bytes = 10000;
  FlakyDisk::Reset();
  FlakyDisk::fsync_fail_file = "timeseries.1.csv.partial";
  SetFileOpsForTesting(&FlakyDisk::Ops());
  CsvStream csv(dir_ / "timeseries.csv", kHeader, p);
  for (int i = 0; i < kRows; ++i) WriteRow(csv, i);
  csv.Commit();
  SetFileOpsForTesting(nullptr);
  EXPECT_EQ(FlakyDisk::fsync_failures, 1);
  const LogChainReport chain = ReadLogChain(dir_, "timeseries.csv");
  ASSERT_GT(chain.files.size(), 3u);
  const LogFileReport& failed = chain.files[1];
  EXPECT_EQ(failed.path.filename(), "timeseries.1.csv.failed");
  const std::vector<LogIssue> issues = csv.issues();
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].cause, log_cause::kFsyncError);
  EXPECT_EQ(issues[0].replacement, "timeseries.2.csv");
  // Not known durable: counted lost, exactly the failed file's records.
  EXPECT_EQ(issues[0].records_lost, failed.records);
  EXPECT_EQ(issues[0].first_lost_seq, failed.first_seq);
  EXPECT_EQ(csv.status().lost_to_error, failed.records);
  EXPECT_EQ(chain.records_lost, failed.records);
  EXPECT_FALSE(chain.Consistent()) << "records of it were lost";
  EXPECT_TRUE(chain.gaps.empty());
  EXPECT_EQ(chain.records, static_cast<std::uint64_t>(kRows));  // readable, though not known durable
  EXPECT_EQ(DistinctRecords(chain), ref);
}

/// Creating a log file fails with ENOSPC while `closed` (a full disk).
struct OpenGate {
  static inline std::atomic<bool> closed{false};
  static int Open(const char* path, int flags, int mode) {
    if (closed.load() && std::string(path).find("timeseries.") != std::string::npos) {
      errno = ENOSPC;
      return -1;
    }
    return PosixFileOps().open(path, flags, mode);
  }
};

TEST_F(Rotation, AFailedCloseOrFolderFsyncAtRotationKeepsEveryRecordAndIsAnIssue) {
  constexpr int kRows = 2000;
  const std::string ref = WithoutHeader(Reference(dir_ / "ref.csv", kRows));
  {
    // close(2) of timeseries.1.csv fails: after a good fsync its records are
    // durable, so they are kept (in the failed file) and none is lost.
    const fs::path d = dir_ / "close";
    fs::create_directories(d);
    LogPolicy p = Sync1();
    p.rotate_bytes = 10000;
    FlakyDisk::Reset();
    FlakyDisk::close_fail_file = "timeseries.1.csv.partial";
    SetFileOpsForTesting(&FlakyDisk::Ops());
    CsvStream csv(d / "timeseries.csv", kHeader, p);
    for (int i = 0; i < kRows; ++i) WriteRow(csv, i);
    csv.Commit();
    SetFileOpsForTesting(nullptr);
    EXPECT_EQ(FlakyDisk::close_failures, 1);
    const std::vector<LogIssue> issues = csv.issues();
    ASSERT_EQ(issues.size(), 1u);
    EXPECT_EQ(issues[0].cause, log_cause::kCloseError);
    EXPECT_EQ(issues[0].kept_as, "timeseries.1.csv.failed");
    EXPECT_EQ(issues[0].replacement, "timeseries.2.csv");
    EXPECT_EQ(issues[0].records_lost, 0u);
    EXPECT_GT(issues[0].records_kept, 0u);
    EXPECT_EQ(csv.status().Lost(), 0u);
    const LogChainReport chain = ReadLogChain(d, "timeseries.csv");
    EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(d));
    EXPECT_EQ(chain.files[1].path.filename(), "timeseries.1.csv.failed");
    EXPECT_EQ(chain.files[1].records, issues[0].records_kept);
    EXPECT_EQ(DistinctRecords(chain), ref);
  }
  {
    // The folder's fsync after the first rotation's rename fails once: the
    // rename may not survive a power loss, the file itself is durable.
    const fs::path d = dir_ / "folder";
    fs::create_directories(d);
    LogPolicy p = Sync1();
    p.rotate_bytes = 10000;
    FlakyDisk::Reset();
    FlakyDisk::fsync_fail_file = d.filename().string();
    FlakyDisk::fsync_fail_max = 1;
    SetFileOpsForTesting(&FlakyDisk::Ops());
    CsvStream csv(d / "timeseries.csv", kHeader, p);
    for (int i = 0; i < kRows; ++i) WriteRow(csv, i);
    csv.Commit();
    SetFileOpsForTesting(nullptr);
    EXPECT_EQ(FlakyDisk::fsync_failures, 1);
    const std::vector<LogIssue> issues = csv.issues();
    ASSERT_EQ(issues.size(), 1u);
    EXPECT_EQ(issues[0].cause, log_cause::kFsyncError);
    EXPECT_EQ(issues[0].op, "fsync_folder");
    EXPECT_EQ(issues[0].file, "timeseries.csv");
    EXPECT_EQ(issues[0].kept_as, "timeseries.csv");
    EXPECT_EQ(issues[0].replacement, "timeseries.1.csv");
    EXPECT_EQ(issues[0].records_lost, 0u);
    const LogChainReport chain = ReadLogChain(d, "timeseries.csv");
    EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(d));
    EXPECT_EQ(chain.failed_files(), 0u);
    EXPECT_EQ(DistinctRecords(chain), ref);
  }
}

TEST_F(Rotation, AStreamWithNoUsableFileTriesANewOneAtTheNextRotation) {
  // Every file creation fails for a while (a full disk), then works again.
  static const FileOps ops{OpenGate::Open, PosixFileOps().write, PosixFileOps().fsync, PosixFileOps().close};
  auto& Gate = OpenGate::closed;
  LogPolicy p = Sync1();
  p.max_replacement_files = 2;
  SetFileOpsForTesting(&ops);
  CsvStream csv(dir_ / "timeseries.csv", kHeader, p);
  for (int i = 0; i < 100; ++i) WriteRow(csv, i);
  Gate = true;
  csv.Rotate();  // commits timeseries.csv; the next file cannot be created (1 + 2 attempts)
  EXPECT_FALSE(csv.status().usable);
  for (int i = 100; i < 160; ++i) WriteRow(csv, i);  // lost
  csv.Rotate();  // still full: no file
  EXPECT_FALSE(csv.status().usable);
  for (int i = 160; i < 200; ++i) WriteRow(csv, i);  // lost
  Gate = false;
  csv.Rotate();  // a new file, seq continuing after the gap
  EXPECT_TRUE(csv.status().usable);
  for (int i = 200; i < 300; ++i) WriteRow(csv, i);
  csv.Commit();
  SetFileOpsForTesting(nullptr);
  const LogStatus st = csv.status();
  EXPECT_EQ(st.written, 200u);
  EXPECT_EQ(st.lost_to_error, 100u);
  std::uint64_t reported = 0;
  for (const auto& is : csv.issues()) reported += is.records_lost;
  EXPECT_EQ(reported, 100u) << "the issues' records_lost add up to the lost records";
  const LogChainReport chain = ReadLogChain(dir_, "timeseries.csv");
  ASSERT_EQ(chain.files.size(), 2u);
  EXPECT_EQ(chain.files[1].path.filename(), "timeseries.1.csv");
  EXPECT_EQ(chain.files[1].first_seq, 201u);
  ASSERT_EQ(chain.gaps.size(), 1u);
  EXPECT_EQ(chain.gaps[0].after_seq, 100u);
  EXPECT_EQ(chain.gaps[0].missing, 100u);
  EXPECT_EQ(chain.records_lost, 100u);
  EXPECT_EQ(chain.first_lost_seq, 101u);
  EXPECT_FALSE(chain.Consistent());
}

TEST_F(Rotation, SizeRotationAloneTriesANewFileOnceTheLostRowsWouldHaveFilledOne) {
  // --rotate-mb without --rotate-hours: no Rotate() caller. The disk is full
  // when the first file reaches its size, then has room again: the stream
  // tries a new file by itself after about one file's worth of lost rows.
  static const FileOps ops{OpenGate::Open, PosixFileOps().write, PosixFileOps().fsync, PosixFileOps().close};
  auto& Gate = OpenGate::closed;
  LogPolicy p = Sync1();
  p.max_replacement_files = 2;
  p.rotate_bytes = 4096;
  SetFileOpsForTesting(&ops);
  CsvStream csv(dir_ / "timeseries.csv", kHeader, p);
  Gate = true;
  int i = 0;
  while (csv.status().usable && i < 100000) WriteRow(csv, i++);
  ASSERT_FALSE(csv.status().usable);
  Gate = false;
  const int failed_at = i;
  while (!csv.status().usable && i < failed_at + 100000) WriteRow(csv, i++);
  EXPECT_TRUE(csv.status().usable) << "no new file after " << i - failed_at << " lost rows";
  for (int k = 0; k < 50; ++k) WriteRow(csv, i++);
  csv.Commit();
  SetFileOpsForTesting(nullptr);
  const LogStatus st = csv.status();
  const LogChainReport chain = ReadLogChain(dir_, "timeseries.csv");
  ASSERT_EQ(chain.files.size(), 2u);
  const auto in_first = static_cast<long>(chain.files[0].records);
  const auto lost = static_cast<long>(st.lost_to_error);
  EXPECT_NEAR(static_cast<double>(lost), static_cast<double>(in_first), in_first / 4.0 + 2.0)
      << "lost rows: about one file's worth (" << in_first << " rows)";
  ASSERT_EQ(chain.gaps.size(), 1u);
  EXPECT_EQ(chain.gaps[0].after_seq, static_cast<std::uint64_t>(in_first));
  EXPECT_EQ(chain.gaps[0].missing, static_cast<std::uint64_t>(lost));
  EXPECT_EQ(chain.records, static_cast<std::uint64_t>(i - lost));
}

// ------------------------------------------------------------ weeks

int OpenFds() {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator("/proc/self/fd")) ++n;
  return n;
}

TEST_F(Rotation, TenThousandRotationsLeaveOneOpenFileAndNoGrowingState) {
  // fsync off: 20,000 file and folder fsyncs would take minutes on a shared
  // disk; the fsync path of a rotation is the one the tests above run.
  for (LogPolicy p : {Sync1(), LogPolicy{}}) {
    p.fsync = false;
    const fs::path d = dir_ / (p.async ? "async" : "sync");
    fs::create_directories(d);
    const int before = OpenFds();
    CsvStream csv(d / "timeseries.csv", kHeader, p);
    EXPECT_EQ(OpenFds(), before + 1);
    std::size_t heap_at_1000 = 0;
    for (int i = 0; i < 10000; ++i) {
      WriteRow(csv, i);
      csv.Rotate();
      if (i == 999) {
        csv.Sync();  // settles the writer (the rest waits for Commit)
        EXPECT_EQ(OpenFds(), before + 1);
        heap_at_1000 = mallinfo2().uordblks;
      }
    }
    if (!p.async) {
      EXPECT_EQ(OpenFds(), before + 1);
      // The stream's heap does not grow with the rotations (a small index at
      // most): 9,000 more rotations, within 64 KiB.
      const std::size_t heap_at_10000 = mallinfo2().uordblks;
      EXPECT_LT(heap_at_10000, heap_at_1000 + 64 * 1024) << heap_at_1000 << " -> " << heap_at_10000;
    }
    csv.Commit();
    EXPECT_EQ(OpenFds(), before);
    const LogStatus st = csv.status();
    EXPECT_EQ(st.rotations, 10000u);
    EXPECT_EQ(st.written, 10000u);
    EXPECT_TRUE(st.failed_files.empty());
    EXPECT_TRUE(st.dropouts.empty());
    EXPECT_TRUE(csv.issues().empty());
    const LogChainReport chain = ReadLogChain(d, "timeseries.csv");
    EXPECT_EQ(chain.files.size(), 10001u);  // the last one header-only
    EXPECT_EQ(chain.records, 10000u);
    EXPECT_TRUE(chain.Consistent());
    fs::remove_all(d);
  }
}

// ------------------------------------------------------------ the loop

/// A 400-step loop with bad inputs (input_quality events); rotates its logs
/// every `every` steps (0: never). Returns the run's kpis.json text.
std::string RunLoop(const fs::path& out, int every, const LogPolicy& logs = LogPolicy{}) {
  RunOptions opt;
  opt.plant = "reduced";
  opt.out_dir = out.string();
  Supervisor sup = MakeSupervisor(opt, 3, plant::ValveParams{}, {});
  ControlLoop loop(sup, opt.out_dir, estimators::LeakEstimatorConfigFor("reduced"),
                   estimators::DefaultInputQualityConfig(), {}, {}, logs);
  loop.set_kpi_window(scenarios::KpiSpec{}, 1.0);
  loop.set_initial_command(0.5);
  for (int k = 0; k < 400; ++k) {
    plant::Measurements m{static_cast<double>(k), 515.0 + 0.01 * k, 420.0, 480.0, 530.0, 65.0};
    plant::PlantOutputs truth{static_cast<double>(k), 515.0, 420.0, 480.0, 530.0, 65.0, 0.5, 0.0, 0.5};
    if (k % 50 >= 20 && k % 50 < 30) m.x2_c = kNaN;
    loop.Step(static_cast<double>(k), 1.0, 515.0, m, truth, std::nullopt);
    if (every > 0 && k % every == every - 1) loop.RotateLogs();
  }
  RunResult res;
  loop.Finish(res);
  return Slurp(out / "kpis.json");
}

TEST_F(Rotation, ControlLoopRotateLogsRotatesBothLogsWithoutChangingARecord) {
  const std::string kpis_plain = RunLoop(dir_ / "plain", 0);
  LogPolicy p;
  p.rotate_bytes = 16384;
  const std::string kpis_rot = RunLoop(dir_ / "rot", 60, p);  // the loop's own log policy
  EXPECT_EQ(kpis_rot, kpis_plain);
  for (const char* name : {"timeseries.csv", "events.csv"}) {
    const LogChainReport plain = ReadLogChain(dir_ / "plain", name);
    const LogChainReport rot = ReadLogChain(dir_ / "rot", name);
    ASSERT_EQ(plain.files.size(), 1u);
    EXPECT_GT(rot.files.size(), 2u) << name;
    EXPECT_TRUE(rot.Consistent()) << FormatRunLogCheck(CheckRunLogs(dir_ / "rot"));
    EXPECT_EQ(rot.records, plain.records) << name;
    EXPECT_GT(rot.records, 0u) << name;
    std::vector<fs::path> files;
    for (const auto& f : rot.files) files.push_back(f.path);
    EXPECT_EQ(Concatenated(files), WithoutHeader(Slurp(plain.files[0].path))) << name;
  }
  // timeseries: at least one rotation per 60 steps (the loop's), more by size.
  EXPECT_GE(ReadLogChain(dir_ / "rot", "timeseries.csv").files.size(), 400u / 60u + 1u);
}

}  // namespace
}  // namespace hrsg::supervisor
