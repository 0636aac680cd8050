// Logs that lose nothing (issue 9; reliability tests T31-T33, T36, T37):
// sequence numbers, output bytes independent of the writer policy, write and
// fsync errors injected through the file-layer seam (the file is failed, kept,
// replaced; the loss counted exactly; the control loop raises a log_error
// event and its valve commands do not change), a stalled disk, the tolerant
// reader on every truncation of a file, strict JSON with non-finite values in
// every logged field and in kpis.json.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "plant/csv_table.h"
#include "supervisor/log_reader.h"
#include "supervisor/loop.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

using ::hrsg::test_support::Slurp;

class LogFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("hrsg_run_log_faults_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    SetFileOpsForTesting(nullptr);
    fs::remove_all(dir_);
  }
  fs::path dir_;
};

/// Writes `rows` deterministic rows (numbers, text with quotes/newlines, non-finite values).
void WriteRows(CsvStream& csv, int rows) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(515.0, 3.0);
  for (int i = 0; i < rows; ++i) {
    const double v = i % 97 == 0 ? kNaN : i % 89 == 0 ? -kInf : n(rng);
    csv.Num(i).Num(v).Str(i % 13 == 0 ? "quote \"x\",\nnewline" : "pi");
    csv.EndRow();
  }
}

TEST_F(LogFaults, RecordsCarrySequenceNumbersAndBytesDoNotDependOnTheWriterPolicy) {
  LogPolicy sync;
  sync.async = false;
  sync.flush_rows = 1;
  LogPolicy async_small;
  async_small.flush_rows = 7;
  async_small.flush_seconds = 0.001;
  std::vector<std::string> texts;
  for (const LogPolicy& p : {LogPolicy{}, sync, async_small}) {
    const fs::path f = dir_ / ("p" + std::to_string(texts.size()) + ".csv");
    CsvStream csv(f, {"t_s", "y_c", "active"}, p);
    WriteRows(csv, 5000);
    csv.Commit();
    EXPECT_EQ(csv.status().written, 5000u);
    EXPECT_EQ(csv.status().dropped, 0u);
    texts.push_back(Slurp(f));
  }
  EXPECT_EQ(texts[0], texts[1]);
  EXPECT_EQ(texts[0], texts[2]);
  const LogFileReport r = ReadLogFile(dir_ / "p0.csv");
  EXPECT_TRUE(r.has_seq);
  EXPECT_EQ(r.records, 5000u);
  EXPECT_EQ(r.first_seq, 1u);
  EXPECT_EQ(r.last_seq, 5000u);
  EXPECT_TRUE(r.gaps.empty());
  EXPECT_FALSE(r.truncated_tail);
  EXPECT_TRUE(r.Consistent());
  // The strict reader agrees, and seq is the data row number.
  const plant::CsvTable t = plant::CsvTable::Read((dir_ / "p0.csv").string());
  ASSERT_EQ(t.rows(), 5000u);
  EXPECT_EQ(t.names()[0], "seq");
  for (size_t i = 0; i < t.rows(); i += 499) EXPECT_EQ(t.Cell(i, 0), std::to_string(i + 1));
}

// ------------------------------------------------------------ the seam

/// A disk that fails on command, through the FileOps seam. Files are known by
/// the name they were opened under (a failed file is renamed afterwards, and
/// fd numbers are reused), so every write call is counted per file name.
/// `target` is a log's final name (e.g. "timeseries.csv"): its first file is
/// "timeseries.csv.partial", its replacements "timeseries.<k>.csv.partial".
struct Disk {
  // What fails.
  static inline std::string target;
  static inline int fail_write_call{-1};  ///< this write call (0 = the header) of the first file fails
  static inline int write_err{ENOSPC};
  static inline bool short_write{false};  ///< the failing call first writes half its bytes (a partial write)
  static inline int fsync_err{0};         ///< every fsync of the first file fails with this errno
  static inline bool replacements_fail{false};      ///< every write to a replacement fails (write_err)
  static inline bool replacement_open_fails{false}; ///< creating a replacement fails (EACCES)
  static inline std::atomic<bool> gate_closed{false};  ///< writes to the target's files block (a stalled disk)
  static inline int replacement_open_failures{0};    ///< this many replacement creations fail (EACCES), then they work
  static inline int replacement_header_failures{0};  ///< this many replacement header writes fail, then they work
  static inline std::atomic<bool> open_gate_closed{false};  ///< creating a replacement blocks until opened
  static inline std::atomic<bool> in_replacement_open{false};  ///< a replacement creation was reached
  // What happened.
  static inline std::mutex mu;
  static inline std::map<int, std::string> fd_name;
  static inline std::map<std::string, int> writes;  ///< write calls per file name
  static inline std::map<std::string, int> writes_after_failure;
  static inline std::set<std::string> failed;       ///< files that were given an error
  static inline bool pending_short_failure{false};

  static void Reset() {
    target.clear();
    fail_write_call = -1;
    write_err = ENOSPC;
    short_write = false;
    fsync_err = 0;
    replacements_fail = false;
    replacement_open_fails = false;
    gate_closed = false;
    replacement_open_failures = 0;
    replacement_header_failures = 0;
    open_gate_closed = false;
    in_replacement_open = false;
    std::lock_guard lock(mu);
    fd_name.clear();
    writes.clear();
    writes_after_failure.clear();
    failed.clear();
    pending_short_failure = false;
  }
  /// 0: the target's first file; k >= 1: its replacement k; -1: another file.
  static int Role(const std::string& name) {
    if (target.empty()) return -1;
    if (name == target + ".partial") return 0;
    const fs::path t(target);
    const std::string stem = t.stem().string() + ".", tail = t.extension().string() + ".partial";
    if (name.size() <= stem.size() + tail.size() || !name.starts_with(stem) || !name.ends_with(tail)) return -1;
    const std::string k = name.substr(stem.size(), name.size() - stem.size() - tail.size());
    if (k.empty() || k.find_first_not_of("0123456789") != std::string::npos) return -1;
    return std::stoi(k);
  }
  static int Open(const char* path, int flags, int mode) {
    const std::string name = fs::path(path).filename().string();
    if (Role(name) >= 1) {
      in_replacement_open = true;
      while (open_gate_closed) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      bool fail = replacement_open_fails;
      {
        std::lock_guard lock(mu);
        if (replacement_open_failures > 0) {
          --replacement_open_failures;
          fail = true;
        }
      }
      if (fail) {
        errno = EACCES;
        return -1;
      }
    }
    const int fd = PosixFileOps().open(path, flags, mode);
    if (fd >= 0) {
      std::lock_guard lock(mu);
      fd_name[fd] = name;
    }
    return fd;
  }
  static ssize_t Write(int fd, const void* data, std::size_t size) {
    std::string name;
    int call = 0;
    {
      std::lock_guard lock(mu);
      name = fd_name.count(fd) ? fd_name[fd] : std::string();
      call = writes[name]++;
      if (failed.count(name)) ++writes_after_failure[name];
    }
    const int role = Role(name);
    if (role >= 0)
      while (gate_closed) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    bool fail = (role == 0 && call == fail_write_call) || (role >= 1 && replacements_fail);
    {
      std::lock_guard lock(mu);
      if (role >= 1 && call == 0 && replacement_header_failures > 0) {
        --replacement_header_failures;
        fail = true;
      }
      if (role == 0 && pending_short_failure) {
        pending_short_failure = false;
        fail = true;
      }
      if (fail && role == 0 && short_write && call == fail_write_call && size > 1) {
        pending_short_failure = true;  // half now, the error on the next call
        return PosixFileOps().write(fd, data, size / 2);
      }
      if (fail) failed.insert(name);
    }
    if (fail) {
      errno = write_err;
      return -1;
    }
    return PosixFileOps().write(fd, data, size);
  }
  static int Fsync(int fd) {
    std::string name;
    {
      std::lock_guard lock(mu);
      name = fd_name.count(fd) ? fd_name[fd] : std::string();
    }
    if (fsync_err != 0 && Role(name) == 0) {
      std::lock_guard lock(mu);
      failed.insert(name);
      errno = fsync_err;
      return -1;
    }
    return PosixFileOps().fsync(fd);
  }
  static int Close(int fd) {
    {
      std::lock_guard lock(mu);
      fd_name.erase(fd);
    }
    return PosixFileOps().close(fd);
  }
  static int WritesAfterFailure() {
    std::lock_guard lock(mu);
    int n = 0;
    for (const auto& [name, count] : writes_after_failure) n += count;
    return n;
  }
};
const FileOps kDisk{Disk::Open, Disk::Write, Disk::Fsync, Disk::Close};

std::vector<nlohmann::json> Issues(const fs::path& dir) {
  std::vector<nlohmann::json> out;
  std::ifstream is(dir / "log_issues.jsonl");
  for (std::string l; std::getline(is, l);) out.push_back(nlohmann::json::parse(l));  // strict: throws if not JSON
  return out;
}

/// The data lines of a log file (after its header).
std::vector<std::string> DataLines(const fs::path& p) {
  std::vector<std::string> out;
  std::istringstream is(Slurp(p));
  std::string l;
  std::getline(is, l);
  while (std::getline(is, l)) out.push_back(l);
  return out;
}

/// Writes 3000 rows to DIR/timeseries.csv in batches of exactly 100 (the
/// synchronous policy), so that a failing write call has a known place.
LogStatus WriteThousands(const fs::path& dir, bool expect_commit, std::vector<LogIssue>* issues = nullptr) {
  LogPolicy p;
  p.async = false;
  p.flush_rows = 100;
  CsvStream csv(dir / "timeseries.csv", {"t_s", "y_c", "active"}, p);
  CsvStream other(dir / "events.csv", {"t_s"}, p);  // a healthy file beside it
  // The "control loop": every EndRow returns, whatever the disk does.
  for (int i = 0; i < 3000; ++i) {
    csv.Num(i).Num(515.0 + 0.001 * i).Str("pi");
    EXPECT_NO_THROW(csv.EndRow());
    other.Num(i);
    other.EndRow();
  }
  if (expect_commit) {
    EXPECT_NO_THROW(csv.Commit());
  } else {
    EXPECT_THROW(csv.Commit(), std::runtime_error);
  }
  other.Commit();
  EXPECT_EQ(ReadLogFile(dir / "events.csv").records, 3000u);
  if (issues) *issues = csv.issues();
  return csv.status();
}

TEST_F(LogFaults, WriteErrorFailsTheFileKeepsItAndContinuesInAReplacementWithoutLoss) {
  // The same rows on a healthy disk: the reference.
  const fs::path clean = dir_ / "clean";
  fs::create_directories(clean);
  WriteThousands(clean, true);
  const std::string ref = Slurp(clean / "timeseries.csv");
  for (int e : {ENOSPC, EIO})
    for (bool partial : {false, true}) {
      SCOPED_TRACE(std::string(std::strerror(e)) + (partial ? ", partial write" : ""));
      const fs::path d = dir_ / (std::to_string(e) + (partial ? "p" : ""));
      fs::create_directories(d);
      Disk::Reset();
      Disk::target = "timeseries.csv";
      Disk::write_err = e;
      Disk::fail_write_call = 3;  // the header and two batches succeed; the third batch fails
      Disk::short_write = partial;
      SetFileOpsForTesting(&kDisk);
      const std::uint64_t issues0 = LogIssueCount();
      std::vector<LogIssue> issues;
      const LogStatus st = WriteThousands(d, true, &issues);
      SetFileOpsForTesting(nullptr);
      // Marked failed, kept, never written again; a replacement took over.
      EXPECT_TRUE(st.failed);
      EXPECT_TRUE(st.usable);
      EXPECT_NE(st.error.find(std::strerror(e)), std::string::npos) << st.error;
      EXPECT_EQ(st.failed_files, std::vector<std::string>{"timeseries.csv.failed"});
      EXPECT_EQ(st.file, "timeseries.1.csv");
      EXPECT_EQ(Disk::WritesAfterFailure(), 0) << "a failed file was written again";
      EXPECT_EQ(Disk::writes["timeseries.csv.partial"], partial ? 5 : 4) << "header, 2 batches, the failing call(s)";
      EXPECT_EQ(LogIssueCount(), issues0 + 1);
      // Lost records counted exactly: the failed batch went to the replacement, so none.
      EXPECT_EQ(st.records, 3000u);
      EXPECT_EQ(st.written, 3000u);
      EXPECT_EQ(st.lost_to_error, 0u);
      EXPECT_FALSE(fs::exists(d / "timeseries.csv"));
      EXPECT_FALSE(fs::exists(d / "timeseries.csv.partial"));
      // The failed file holds the first 200 records (and, after a partial
      // write, part of the third batch); the replacement starts with the
      // header and continues the seq numbers from the failed batch.
      const std::vector<std::string> failed = DataLines(d / "timeseries.csv.failed");
      const std::vector<std::string> repl = DataLines(d / "timeseries.1.csv");
      ASSERT_GE(failed.size(), 200u);
      ASSERT_EQ(repl.size(), 2800u);
      EXPECT_EQ(Slurp(d / "timeseries.1.csv").substr(0, ref.find('\n') + 1), ref.substr(0, ref.find('\n') + 1));
      std::string joined = ref.substr(0, ref.find('\n') + 1);
      for (size_t i = 0; i < 200; ++i) joined += failed[i] + "\n";
      for (const auto& l : repl) joined += l + "\n";
      EXPECT_EQ(joined, ref) << "failed file + replacement = the healthy disk's file, byte for byte";
      const plant::CsvTable t = plant::CsvTable::Read((d / "timeseries.1.csv").string());  // strict parse
      EXPECT_EQ(t.Cell(0, 0), "201");
      // The reader sees one log of 3000 records in two files, no gap.
      const LogChainReport chain = ReadLogChain(d, "timeseries.csv");
      ASSERT_EQ(chain.files.size(), 2u);
      EXPECT_EQ(chain.files[0].state, LogFileState::kFailed);
      EXPECT_EQ(chain.files[1].state, LogFileState::kCommitted);
      EXPECT_EQ(chain.records, 3000u);
      EXPECT_EQ(chain.first_seq, 1u);
      EXPECT_EQ(chain.last_seq, 3000u);
      EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(d));
      EXPECT_EQ(chain.files[1].overlap, failed.size() - 200) << "records of the partial write, written again";
      // The issue: strict JSON, with the file, the error, what was kept and lost.
      ASSERT_EQ(issues.size(), 1u);
      EXPECT_EQ(issues[0].cause, log_cause::kWriteError);
      const auto j = Issues(d);
      ASSERT_EQ(j.size(), 1u);
      EXPECT_EQ(j[0].at("type"), "ERROR");
      EXPECT_EQ(j[0].at("file"), "timeseries.csv");
      EXPECT_EQ(j[0].at("op"), "write");
      EXPECT_EQ(j[0].at("errno"), e);
      EXPECT_EQ(j[0].at("kept_as"), "timeseries.csv.failed");
      EXPECT_EQ(j[0].at("replacement"), "timeseries.1.csv");
      EXPECT_EQ(j[0].at("records_kept"), 200);
      EXPECT_EQ(j[0].at("records_lost"), 0);
    }
}

TEST_F(LogFaults, FsyncErrorAfterAWriteErrorLosesTheFailedFilesRecordsAndSaysHowMany) {
  // The write fails and so does the fsync that would prove the earlier
  // records durable: those 200 are counted lost (PostgreSQL: after a failed
  // fsync the kernel may have dropped the pages); the rest continue.
  Disk::Reset();
  Disk::target = "timeseries.csv";
  Disk::write_err = EIO;
  Disk::fail_write_call = 3;
  Disk::fsync_err = EIO;
  SetFileOpsForTesting(&kDisk);
  std::vector<LogIssue> issues;
  const LogStatus st = WriteThousands(dir_, true, &issues);
  EXPECT_EQ(Disk::WritesAfterFailure(), 0);
  EXPECT_EQ(st.lost_to_error, 200u);
  EXPECT_EQ(st.written, 2800u);
  EXPECT_EQ(st.written + st.Lost(), st.records);
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].records_lost, 200u);
  EXPECT_EQ(issues[0].records_kept, 0u);
  EXPECT_EQ(issues[0].first_lost_seq, 1u);
  EXPECT_EQ(ReadLogChain(dir_, "timeseries.csv").files.size(), 2u);
  EXPECT_EQ(ReadLogFile(dir_ / "timeseries.1.csv", 200).records, 2800u);
}

TEST_F(LogFaults, FsyncErrorOnCommitFailsTheFileCountsItsRecordsLostAndCommitsTheReplacement) {
  for (int e : {EIO, ENOSPC}) {
    SCOPED_TRACE(std::strerror(e));
    Disk::Reset();
    Disk::target = "timeseries.csv";
    Disk::fsync_err = e;
    SetFileOpsForTesting(&kDisk);
    std::vector<LogIssue> issues;
    const LogStatus st = WriteThousands(dir_, true, &issues);
    SetFileOpsForTesting(nullptr);
    EXPECT_EQ(Disk::WritesAfterFailure(), 0) << "a failed fsync is not retried by writing again";
    EXPECT_EQ(st.lost_to_error, 3000u) << "none of the file's records is known durable";
    EXPECT_EQ(st.written, 0u);
    EXPECT_FALSE(fs::exists(dir_ / "timeseries.csv"));
    EXPECT_TRUE(fs::exists(dir_ / "timeseries.csv.failed"));
    // The replacement is committed: the header, no record.
    const LogFileReport r = ReadLogFile(dir_ / "timeseries.1.csv");
    EXPECT_EQ(r.header.size(), 4u);
    EXPECT_EQ(r.records, 0u);
    ASSERT_EQ(issues.size(), 1u);
    EXPECT_EQ(issues[0].cause, log_cause::kFsyncError);
    EXPECT_EQ(issues[0].op, "fsync");
    EXPECT_EQ(issues[0].err, e);
    EXPECT_EQ(issues[0].records_lost, 3000u);
    EXPECT_EQ(issues[0].first_lost_seq, 1u);
    EXPECT_EQ(issues[0].replacement, "timeseries.1.csv");
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
}

TEST_F(LogFaults, WhenEveryReplacementFailsTheLossIsCountedExactlyAndCommitThrows) {
  for (bool open_fails : {false, true}) {
    SCOPED_TRACE(open_fails ? "replacements cannot be created" : "replacements fail at their header");
    Disk::Reset();
    Disk::target = "timeseries.csv";
    Disk::fail_write_call = 3;
    Disk::replacements_fail = !open_fails;
    Disk::replacement_open_fails = open_fails;
    SetFileOpsForTesting(&kDisk);
    std::vector<LogIssue> issues;
    const LogStatus st = WriteThousands(dir_, false, &issues);
    SetFileOpsForTesting(nullptr);
    const int max_repl = LogPolicy{}.max_replacement_files;
    EXPECT_EQ(Disk::WritesAfterFailure(), 0);
    EXPECT_FALSE(st.usable);
    EXPECT_EQ(st.written, 200u) << "the first two batches, kept (their fsync succeeded)";
    EXPECT_EQ(st.lost_to_error, 2800u) << "the failed batch and every later record";
    EXPECT_EQ(st.failed_files.size(), open_fails ? 1u : static_cast<size_t>(1 + max_repl));
    // The issues add up to the loss: the first failure carries its batch,
    // the final summary the records that came after.
    std::uint64_t reported = 0;
    for (const auto& is : issues) reported += is.records_lost;
    EXPECT_EQ(reported, st.lost_to_error);
    ASSERT_EQ(issues.size(), static_cast<size_t>(1 + max_repl + 1));
    EXPECT_EQ(issues.front().records_lost, 100u);
    EXPECT_EQ(issues.front().first_lost_seq, 201u);
    EXPECT_EQ(issues.front().replacement, "");
    for (int k = 1; k <= max_repl; ++k)
      EXPECT_EQ(issues[static_cast<size_t>(k)].cause, open_fails ? log_cause::kOpenError : log_cause::kWriteError);
    EXPECT_EQ(issues.back().cause, log_cause::kRecordsLost);
    EXPECT_EQ(issues.back().records_lost, 2700u);
    EXPECT_EQ(issues.back().first_lost_seq, 301u);
    EXPECT_EQ(Issues(dir_).size(), issues.size());
    // Files are never created past the bound.
    EXPECT_FALSE(fs::exists(LogSegmentPath(dir_ / "timeseries.csv", max_repl + 1).string() + ".failed"));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
}

TEST_F(LogFaults, ALogThatEndsInAFailedFileOrLostRecordsIsNotConsistentAndSaysHowManyWereLost) {
  // Every replacement cannot be created (or fails at its header): the chain
  // ends in a failed file, later records are lost; log-check must say so.
  for (bool open_fails : {true, false}) {
    SCOPED_TRACE(open_fails ? "replacements cannot be created" : "replacements fail at their header");
    Disk::Reset();
    Disk::target = "timeseries.csv";
    Disk::fail_write_call = 3;
    Disk::replacement_open_fails = open_fails;
    Disk::replacements_fail = !open_fails;
    SetFileOpsForTesting(&kDisk);
    WriteThousands(dir_, false);
    SetFileOpsForTesting(nullptr);
    const LogChainReport chain = ReadLogChain(dir_, "timeseries.csv");
    EXPECT_EQ(chain.records, 200u);
    EXPECT_TRUE(chain.ends_failed());
    EXPECT_EQ(chain.records_lost, 2800u);
    EXPECT_EQ(chain.first_lost_seq, 201u);
    EXPECT_TRUE(chain.gaps.empty()) << "no gap inside: the loss is after the last record";
    EXPECT_FALSE(chain.Consistent());
    const std::string report = FormatRunLogCheck(CheckRunLogs(dir_));
    EXPECT_NE(report.find("2800 records lost"), std::string::npos) << report;
    EXPECT_NE(report.find("[NOT CONSISTENT]"), std::string::npos) << report;
    // Without log_issues.jsonl (best effort: it may not have been written) the
    // chain still ends in a failed file, so it is still not consistent.
    fs::remove(dir_ / "log_issues.jsonl");
    EXPECT_FALSE(ReadLogChain(dir_, "timeseries.csv").Consistent());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  // The final fsync fails: the replacement is committed (header only), but
  // the failed file's 3000 records are not known durable: lost, not consistent.
  Disk::Reset();
  Disk::target = "timeseries.csv";
  Disk::fsync_err = EIO;
  SetFileOpsForTesting(&kDisk);
  WriteThousands(dir_, true);
  SetFileOpsForTesting(nullptr);
  const LogChainReport chain = ReadLogChain(dir_, "timeseries.csv");
  EXPECT_FALSE(chain.ends_failed());
  EXPECT_EQ(chain.records_lost, 3000u);
  EXPECT_FALSE(chain.Consistent());
  // events.csv beside it is untouched and consistent.
  EXPECT_TRUE(ReadLogChain(dir_, "events.csv").Consistent());
}

TEST_F(LogFaults, AFailedReplacementOpenUsesNoIndexAndAFailedHeaderKeepsTheChainConsistent) {
  // The first replacement cannot be created, the next one can: it takes the
  // same index (timeseries.1.csv), so the chain has no hole.
  Disk::Reset();
  Disk::target = "timeseries.csv";
  Disk::fail_write_call = 3;
  Disk::replacement_open_failures = 1;
  SetFileOpsForTesting(&kDisk);
  std::vector<LogIssue> issues;
  LogStatus st = WriteThousands(dir_, true, &issues);
  SetFileOpsForTesting(nullptr);
  EXPECT_EQ(st.lost_to_error, 0u);
  EXPECT_EQ(st.file, "timeseries.1.csv");
  ASSERT_EQ(issues.size(), 2u);
  EXPECT_EQ(issues[1].cause, log_cause::kOpenError);
  EXPECT_TRUE(fs::exists(dir_ / "timeseries.1.csv"));
  EXPECT_FALSE(fs::exists(dir_ / "timeseries.2.csv"));
  LogChainReport chain = ReadLogChain(dir_, "timeseries.csv");
  ASSERT_EQ(chain.files.size(), 2u);
  EXPECT_EQ(chain.records, 3000u);
  EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(dir_));
  // A hole in the indices (a folder from a writer that used one up) does not
  // end the chain: the reader still finds the later replacement.
  fs::rename(dir_ / "timeseries.1.csv", dir_ / "timeseries.2.csv");
  chain = ReadLogChain(dir_, "timeseries.csv");
  ASSERT_EQ(chain.files.size(), 2u);
  EXPECT_EQ(chain.records, 3000u);
  EXPECT_EQ(chain.last_seq, 3000u);
  EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(dir_));
  fs::remove_all(dir_);
  fs::create_directories(dir_);

  // The first replacement fails at its header (kept as .failed, no header,
  // no record), the next one works: the chain reads through it, consistent.
  Disk::Reset();
  Disk::target = "timeseries.csv";
  Disk::fail_write_call = 3;
  Disk::replacement_header_failures = 1;
  SetFileOpsForTesting(&kDisk);
  st = WriteThousands(dir_, true, &issues);
  SetFileOpsForTesting(nullptr);
  EXPECT_EQ(st.lost_to_error, 0u);
  EXPECT_EQ(st.file, "timeseries.2.csv");
  EXPECT_TRUE(fs::exists(dir_ / "timeseries.1.csv.failed"));
  chain = ReadLogChain(dir_, "timeseries.csv");
  ASSERT_EQ(chain.files.size(), 3u);
  EXPECT_EQ(chain.files[1].state, LogFileState::kFailed);
  EXPECT_EQ(chain.files[1].records, 0u);
  EXPECT_TRUE(chain.files[1].header.empty());
  EXPECT_EQ(chain.records, 3000u);
  EXPECT_TRUE(chain.Consistent()) << FormatRunLogCheck(CheckRunLogs(dir_));
}

TEST_F(LogFaults, WithTheWriterThreadTheRecordsLostIssueNamesTheFirstLostSeq) {
  // Rows 101-150 are queued while the writer is replacing the failed file;
  // the replacement cannot be created; rows 151-200 arrive after that and are
  // counted lost at once, the queued ones only later by the writer. The
  // LOG_RECORDS_LOST issue must still start at 101.
  Disk::Reset();
  Disk::target = "timeseries.csv";
  Disk::fail_write_call = 1;  // the first batch fails
  Disk::replacement_open_fails = true;
  Disk::open_gate_closed = true;
  SetFileOpsForTesting(&kDisk);
  LogPolicy p;
  p.flush_rows = 100;
  p.flush_seconds = 60.0;  // the writer waits for a full batch (or Sync)
  p.max_replacement_files = 1;
  {
    CsvStream csv(dir_ / "timeseries.csv", {"t_s"}, p);
    auto rows = [&](int from, int to) {
      for (int i = from; i < to; ++i) {
        csv.Num(i);
        csv.EndRow();
      }
    };
    auto wait_for = [](auto pred) {
      const auto t0 = std::chrono::steady_clock::now();
      while (!pred() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20))
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      return pred();
    };
    rows(0, 100);
    ASSERT_TRUE(wait_for([] { return Disk::in_replacement_open.load(); }));
    rows(100, 150);  // queued: the file is still "usable" while the writer replaces it
    Disk::open_gate_closed = false;
    ASSERT_TRUE(wait_for([&] { return csv.issue_count() >= 2; }));  // write error, open error
    rows(150, 200);  // no usable file: counted lost at once
    csv.Sync();
    const LogStatus st = csv.status();
    EXPECT_EQ(st.lost_to_error, 200u);
    const std::vector<LogIssue> issues = csv.issues();
    ASSERT_EQ(issues.size(), 3u);
    EXPECT_EQ(issues[0].records_lost, 100u);
    EXPECT_EQ(issues[0].first_lost_seq, 1u);
    EXPECT_EQ(issues[2].cause, log_cause::kRecordsLost);
    EXPECT_EQ(issues[2].records_lost, 100u);
    EXPECT_EQ(issues[2].first_lost_seq, 101u);
    csv.Abort();
  }
  SetFileOpsForTesting(nullptr);
}

TEST_F(LogFaults, SegmentNamesAreNumberedBeforeTheExtension) {
  EXPECT_EQ(LogSegmentPath("/d/timeseries.csv", 0), fs::path("/d/timeseries.csv"));
  EXPECT_EQ(LogSegmentPath("/d/timeseries.csv", 1), fs::path("/d/timeseries.1.csv"));
  EXPECT_EQ(LogSegmentPath("/d/events.csv", 12), fs::path("/d/events.12.csv"));
  EXPECT_EQ(LogSegmentPath("/d/log", 2), fs::path("/d/log.2"));
}

// ------------------------------------------------------------ T32 in the closed loop

/// One closed-loop run of a 600 s copy of leak_step.toml (reduced plant,
/// simplex:pinn, so every tuner and the estimator run) with `policy` for its
/// logs: the valve command applied at every step, the result or the error.
struct ClosedLoopRun {
  std::vector<double> u_kg_s;
  RunResult result;
  std::string error;         ///< what RunScenario threw ("" if it completed)
  double worst_step_s{0.0};  ///< longest wall time between two steps' ends [s]
};

ClosedLoopRun RunShortLeak(const fs::path& out, const LogPolicy& policy) {
  std::string text = Slurp(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "leak_step.toml");
  text.replace(text.find("duration_s = 4000.0"), 19, "duration_s = 600.0");
  text.replace(text.find("start_s = 1000.0"), 16, "start_s = 200.0");
  text.replace(text.find("from_s = 1000.0"), 15, "from_s = 200.0");
  const scenarios::Scenario sc = scenarios::ParseScenario(text, "leak_step_600s.toml");
  RunOptions o;
  o.policy = "simplex:pinn";
  o.plant = "reduced";
  o.out_dir = out.string();
  ClosedLoopRun r;
  auto last = std::chrono::steady_clock::now();
  o.on_step = [&](const StepTrace& s) {
    const auto now = std::chrono::steady_clock::now();
    r.worst_step_s = std::max(r.worst_step_s, std::chrono::duration<double>(now - last).count());
    last = now;
    r.u_kg_s.push_back(s.out->u_kg_s);
  };
  SetDefaultLogPolicy(policy);
  try {
    r.result = RunScenario(sc, o);
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  SetDefaultLogPolicy(LogPolicy{});
  return r;
}

/// Bit-for-bit equality of two command sequences.
bool BitIdentical(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

/// The events of a run folder's events log (events.csv, or its replacement).
plant::CsvTable EventsOf(const fs::path& dir) {
  for (const char* name : {"events.csv", "events.1.csv"})
    if (fs::exists(dir / name)) return plant::CsvTable::Read((dir / name).string());
  throw std::runtime_error("no events file in " + dir.string());
}

/// Every event but the log_error ones, as text (to compare with a clean run).
std::vector<std::string> NonLogEvents(const plant::CsvTable& ev) {
  std::vector<std::string> out;
  for (size_t r = 0; r < ev.rows(); ++r) {
    if (ev.Cell(r, ev.Column("kind")) == "log_error") continue;
    std::string row;
    for (size_t c = 1; c < ev.names().size(); ++c) row += ev.Cell(r, c) + "|";  // all but seq
    out.push_back(row);
  }
  return out;
}

TEST_F(LogFaults, T32WriteAndFsyncErrorsRaiseALogErrorEventOpenAReplacementAndLeaveControlUnchanged) {
  LogPolicy sync;  // the failing write call then falls at a known step
  sync.async = false;
  sync.flush_rows = 50;
  const ClosedLoopRun clean = RunShortLeak(dir_ / "clean", sync);
  ASSERT_EQ(clean.error, "");
  ASSERT_EQ(clean.u_kg_s.size(), 600u);
  EXPECT_EQ(clean.result.log_issues, 0);
  const std::string clean_ts = Slurp(dir_ / "clean" / "timeseries.csv");
  const plant::CsvTable clean_ev = EventsOf(dir_ / "clean");
  ASSERT_GT(clean_ev.rows(), 0u);

  struct Case {
    const char* what;
    std::string target;        // the log whose file fails
    int write_call;            // its failing write call (0 = header; -1: none)
    int write_err;
    int fsync_err;             // every fsync of its first file fails (0: none)
    std::uint64_t lost;        // records lost, as the injection makes them
    const char* cause;
    double event_t_s;          // when the event is raised (NaN: at the end of the run)
  };
  const double kEnd = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Case> cases{
      // Batch 3 of timeseries.csv (rows 101-150, written at step t = 149 s)
      // fails; the loop notices at the next step. Nothing is lost: the batch
      // goes to timeseries.1.csv.
      {"ENOSPC on write, timeseries.csv", "timeseries.csv", 3, ENOSPC, 0, 0, log_cause::kWriteError, 150.0},
      {"EIO on write, timeseries.csv", "timeseries.csv", 3, EIO, 0, 0, log_cause::kWriteError, 150.0},
      // The fsync of the run's end fails: none of the 600 records is known durable.
      {"EIO on fsync, timeseries.csv", "timeseries.csv", -1, 0, EIO, 600, log_cause::kFsyncError, kEnd},
      {"ENOSPC on fsync, timeseries.csv", "timeseries.csv", -1, 0, ENOSPC, 600, log_cause::kFsyncError, kEnd},
      // events.csv itself fails: the event goes to its replacement, events.1.csv.
      {"EIO on write, events.csv", "events.csv", 1, EIO, 0, 0, log_cause::kWriteError, kEnd},
      {"EIO on fsync, events.csv", "events.csv", -1, 0, EIO, clean_ev.rows(), log_cause::kFsyncError, kEnd},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    const fs::path out = dir_ / (std::string("case_") + std::to_string(&c - cases.data()));
    Disk::Reset();
    Disk::target = c.target;
    Disk::fail_write_call = c.write_call;
    Disk::write_err = c.write_err;
    Disk::fsync_err = c.fsync_err;
    SetFileOpsForTesting(&kDisk);
    const ClosedLoopRun run = RunShortLeak(out, sync);
    SetFileOpsForTesting(nullptr);
    ASSERT_EQ(run.error, "") << "the run completes: a replacement file took over";
    // Control is unaffected: the same valve command at every step, bit for bit.
    EXPECT_TRUE(BitIdentical(run.u_kg_s, clean.u_kg_s));
    // The failed file is kept under its documented name and never written again.
    EXPECT_EQ(Disk::WritesAfterFailure(), 0);
    const fs::path t(c.target);
    const std::string repl = t.stem().string() + ".1" + t.extension().string();
    EXPECT_TRUE(fs::exists(out / (c.target + ".failed")));
    EXPECT_FALSE(fs::exists(out / c.target));
    // The replacement exists, is committed and parses strictly, with the header.
    ASSERT_TRUE(fs::exists(out / repl));
    const plant::CsvTable rt = plant::CsvTable::Read((out / repl).string());
    // The event: in events.csv, or in its replacement when events.csv failed.
    const plant::CsvTable ev = EventsOf(out);
    EXPECT_EQ(ev.path(), (out / (c.target == "events.csv" ? repl : "events.csv")).string());
    std::vector<size_t> log_rows;
    for (size_t r = 0; r < ev.rows(); ++r)
      if (ev.Cell(r, ev.Column("kind")) == "log_error") log_rows.push_back(r);
    ASSERT_EQ(log_rows.size(), 1u);
    const size_t r = log_rows[0];
    EXPECT_EQ(ev.Cell(r, ev.Column("reason")), c.cause);
    EXPECT_EQ(ev.Cell(r, ev.Column("from")), c.target);
    EXPECT_EQ(ev.Cell(r, ev.Column("to")), repl);
    const double t_event = std::stod(ev.Cell(r, ev.Column("t_s")));
    EXPECT_EQ(t_event, std::isnan(c.event_t_s) ? 599.0 : c.event_t_s);
    const nlohmann::json evidence = nlohmann::json::parse(ev.Cell(r, ev.Column("evidence")));  // strict
    EXPECT_EQ(evidence.at("file"), c.target);
    EXPECT_EQ(evidence.at("errno"), c.write_call >= 0 ? c.write_err : c.fsync_err);
    EXPECT_EQ(evidence.at("error"), std::strerror(c.write_call >= 0 ? c.write_err : c.fsync_err));
    EXPECT_EQ(evidence.at("kept_as"), c.target + ".failed");
    EXPECT_EQ(evidence.at("replacement"), repl);
    // Lost records reported (event, kpis.json) == lost records injected.
    EXPECT_EQ(evidence.at("records_lost").get<std::uint64_t>(), c.lost);
    const nlohmann::json k = nlohmann::json::parse(Slurp(out / "kpis.json"));
    EXPECT_EQ(k.at("log_issues"), 1);
    EXPECT_EQ(k.at("log_records_lost").get<std::uint64_t>(), c.lost);
    EXPECT_EQ(run.result.log_records_lost, c.lost);
    // Nothing else changed in the decision log. (After a failed fsync of
    // events.csv, its records are in events.csv.failed, counted lost: the
    // replacement holds only the log_error event.)
    if (c.target == "events.csv" && c.lost > 0) {
      EXPECT_EQ(ev.rows(), 1u);
      EXPECT_EQ(NonLogEvents(plant::CsvTable::Read((out / "events.csv.failed").string())), NonLogEvents(clean_ev));
    } else {
      EXPECT_EQ(NonLogEvents(ev), NonLogEvents(clean_ev));
    }
    if (c.target == "timeseries.csv" && c.lost == 0) {
      // The failed file's records plus the replacement's are the clean run's records.
      const LogChainReport chain = ReadLogChain(out, "timeseries.csv");
      EXPECT_EQ(chain.records, 600u);
      EXPECT_TRUE(chain.Consistent());
      std::string joined = clean_ts.substr(0, clean_ts.find('\n') + 1);
      for (const auto& l : DataLines(out / "timeseries.csv.failed")) joined += l + "\n";
      for (const auto& l : DataLines(out / repl)) joined += l + "\n";
      EXPECT_EQ(joined, clean_ts);
      EXPECT_EQ(rt.rows(), 500u);
      EXPECT_EQ(rt.Cell(0, 0), "101");
    }
    if (c.target == "timeseries.csv" && c.lost > 0) {
      EXPECT_EQ(rt.rows(), 0u) << "the replacement opened at the end: header only";
    }
    // log-check reads the chain and reports the failed file.
    const std::string report = FormatRunLogCheck(CheckRunLogs(out));
    EXPECT_NE(report.find(c.target + ".failed [FAILED]"), std::string::npos) << report;
    EXPECT_NE(report.find(repl), std::string::npos) << report;
  }
}

TEST_F(LogFaults, AFolderReusedAfterAFailedRunShowsNoneOfTheOldRunsRecordsOrIssues) {
  LogPolicy sync;
  sync.async = false;
  sync.flush_rows = 50;
  const fs::path out = dir_ / "reused";
  // An older run, then stray files of older failures beside it, and files
  // that are not logs (they must survive).
  ASSERT_EQ(RunShortLeak(out, sync).error, "");
  const std::string old_ts = Slurp(out / "timeseries.csv");
  fs::copy_file(out / "timeseries.csv", out / "timeseries.1.csv");
  fs::copy_file(out / "events.csv", out / "events.2.csv.failed");
  fs::copy_file(out / "timeseries.csv", out / "timeseries.3.csv.partial");
  { std::ofstream(out / "log_issues.jsonl") << "{\"file\":\"timeseries.csv\",\"type\":\"ERROR\",\"records_lost\":7}\n"; }
  { std::ofstream(out / "notes.txt") << "keep me\n"; }
  { std::ofstream(out / "timeseries_notes.csv") << "keep me too\n"; }
  // This run's timeseries.csv fails after 100 records and no replacement works.
  Disk::Reset();
  Disk::target = "timeseries.csv";
  Disk::fail_write_call = 3;
  Disk::replacements_fail = true;
  SetFileOpsForTesting(&kDisk);
  const ClosedLoopRun failed = RunShortLeak(out, sync);
  SetFileOpsForTesting(nullptr);
  EXPECT_NE(failed.error, "") << "no usable file left: the run fails";
  EXPECT_FALSE(fs::exists(out / "timeseries.csv")) << "the older run's file would look like this run's";
  EXPECT_FALSE(fs::exists(out / "timeseries.3.csv.partial"));
  EXPECT_FALSE(fs::exists(out / "events.2.csv.failed"));
  EXPECT_FALSE(fs::exists(out / "kpis.json"));
  EXPECT_TRUE(fs::exists(out / "notes.txt"));
  EXPECT_TRUE(fs::exists(out / "timeseries_notes.csv"));
  EXPECT_TRUE(fs::exists(out / "manifest.json"));
  const RunLogCheck check = CheckRunLogs(out);
  const std::string report = FormatRunLogCheck(check);
  ASSERT_EQ(check.logs.size(), 2u);
  const LogChainReport& ts = check.logs[0];
  EXPECT_EQ(ts.records, 100u) << report;
  EXPECT_EQ(ts.last_seq, 100u) << report;
  EXPECT_EQ(ts.records_lost, 500u) << report;
  EXPECT_TRUE(ts.duplicates.empty()) << report;
  EXPECT_FALSE(ts.Consistent()) << report;
  for (const auto& f : ts.files) EXPECT_EQ(f.state, LogFileState::kFailed) << f.path;
  for (const auto& l : check.issues) EXPECT_EQ(l.find("\"records_lost\":7}"), std::string::npos) << "an old issue: " << l;
  // events.csv is this run's (committed, with the log_error event).
  EXPECT_TRUE(check.logs[1].Consistent()) << report;
  bool has_log_error = false;
  const plant::CsvTable ev = EventsOf(out);
  for (size_t r = 0; r < ev.rows(); ++r) has_log_error |= ev.Cell(r, ev.Column("kind")) == "log_error";
  EXPECT_TRUE(has_log_error);

  // A healthy run into the same folder: none of the failed run's files is
  // chained onto it, and there are no issues.
  fs::copy_file(out / "timeseries.csv.failed", out / "timeseries.1.csv");
  ASSERT_EQ(RunShortLeak(out, sync).error, "");
  const RunLogCheck again = CheckRunLogs(out);
  EXPECT_TRUE(again.complete);
  EXPECT_TRUE(again.issues.empty()) << FormatRunLogCheck(again);
  EXPECT_FALSE(fs::exists(out / "log_issues.jsonl"));
  for (const auto& l : again.logs) {
    EXPECT_EQ(l.files.size(), 1u) << FormatRunLogCheck(again);
    EXPECT_TRUE(l.Consistent()) << FormatRunLogCheck(again);
  }
  EXPECT_EQ(again.logs[0].records, 600u);
  EXPECT_EQ(Slurp(out / "timeseries.csv"), old_ts) << "the same run, the same bytes";
  EXPECT_TRUE(fs::exists(out / "notes.txt"));
}

TEST_F(LogFaults, T32WithTheWriterThreadTheControlStepNeverWaitsAndTheEventIsRaised) {
  // The default (asynchronous) policy: the failure and the replacement happen
  // in the writer thread; the event comes at whatever step the loop notices.
  const ClosedLoopRun clean = RunShortLeak(dir_ / "clean", LogPolicy{});
  ASSERT_EQ(clean.error, "");
  LogPolicy small;  // batches of 20 rows, so that the failure falls mid-run
  small.flush_rows = 20;
  small.flush_seconds = 0.001;
  int overruns = 0, steps = 0;
  double worst_s = 0.0;
  for (int e : {ENOSPC, EIO}) {
    SCOPED_TRACE(std::strerror(e));
    const fs::path out = dir_ / ("async_" + std::to_string(e));
    Disk::Reset();
    Disk::target = "timeseries.csv";
    Disk::fail_write_call = 2;  // the header and one batch succeed, whatever the batch sizes
    Disk::write_err = e;
    SetFileOpsForTesting(&kDisk);
    const ClosedLoopRun run = RunShortLeak(out, small);
    SetFileOpsForTesting(nullptr);
    ASSERT_EQ(run.error, "");
    EXPECT_TRUE(BitIdentical(run.u_kg_s, clean.u_kg_s));
    EXPECT_EQ(Disk::WritesAfterFailure(), 0);
    const LogChainReport chain = ReadLogChain(out, "timeseries.csv");
    EXPECT_EQ(chain.records, 600u);
    EXPECT_TRUE(chain.Consistent());
    EXPECT_EQ(run.result.log_records_lost, 0u);
    const plant::CsvTable ev = EventsOf(out);
    int log_events = 0;
    for (size_t r = 0; r < ev.rows(); ++r) log_events += ev.Cell(r, ev.Column("kind")) == "log_error";
    EXPECT_EQ(log_events, 1);
    // A control step is 1 s (dt); the run simulates 600 s in well under that.
    overruns += run.worst_step_s >= 1.0;
    steps += static_cast<int>(run.u_kg_s.size());
    worst_s = std::max(worst_s, run.worst_step_s);
  }
  EXPECT_EQ(overruns, 0);
  std::cout << "[ T32 ] control-step overruns " << overruns << " of " << steps
            << " steps with a write error (dt 1 s); longest step " << worst_s * 1e3 << " ms\n";
}

TEST_F(LogFaults, StalledDiskNeverBlocksTheLoopAndDropoutsAreCountedExactly) {
  Disk::Reset();
  Disk::target = "timeseries.csv";
  SetFileOpsForTesting(&kDisk);
  LogPolicy p;
  p.flush_rows = 10;
  p.queue_rows = 200;
  CsvStream csv(dir_ / "timeseries.csv", {"t_s", "y_c"}, p);  // header written before the stall
  Disk::gate_closed = true;                                    // the disk stalls
  double worst_s = 0.0;
  for (int i = 0; i < 5000; ++i) {
    if (i == 4000) Disk::gate_closed = false;  // ... and recovers
    if (i >= 4000) std::this_thread::sleep_for(std::chrono::microseconds(20));
    const auto t0 = std::chrono::steady_clock::now();
    csv.Num(i).Num(515.0);
    csv.EndRow();
    worst_s = std::max(worst_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  csv.Commit();
  const LogStatus st = csv.status();
  EXPECT_LT(worst_s, 0.05) << "a row waited for the disk";
  EXPECT_GT(st.dropped, 3000u);
  ASSERT_FALSE(st.dropouts.empty());
  std::uint64_t sum = 0;
  for (const auto& d : st.dropouts) {
    sum += d.count;
    EXPECT_GE(d.duration_s, 0.0);
  }
  EXPECT_EQ(sum, st.dropped);
  EXPECT_EQ(st.written + st.dropped, 5000u);
  // The gaps in seq are exactly the dropped records, and DROPOUT records say so.
  const LogFileReport r = ReadLogFile(dir_ / "timeseries.csv");
  EXPECT_EQ(r.LostInside(), st.dropped);
  EXPECT_EQ(r.records, st.written);
  std::uint64_t reported = 0;
  std::ifstream is(dir_ / "log_issues.jsonl");
  for (std::string l; std::getline(is, l);) {
    const nlohmann::json j = nlohmann::json::parse(l);
    ASSERT_EQ(j.at("type"), "DROPOUT");
    reported += j.at("count").get<std::uint64_t>();
    EXPECT_TRUE(j.at("duration_s").is_number());
  }
  EXPECT_EQ(reported, st.dropped);
}

// ------------------------------------------------------------ tolerant reader

TEST_F(LogFaults, EveryTruncationOfALogParsesUpToTheFinalPartialRecord) {
  const fs::path f = dir_ / "events.csv";
  {
    CsvStream csv(f, {"t_s", "kind", "evidence"});
    for (int i = 0; i < 12; ++i) {
      csv.Num(i * 0.5).Str(i % 3 ? "switch" : "alarm").Str(i % 2 ? "{\"a\":[1,2],\n\"b\":\"x,y\"}" : "{}");
      csv.EndRow();
    }
    csv.Commit();
  }
  const std::string full = Slurp(f);
  const LogFileReport whole = ReadLogFile(f);
  ASSERT_EQ(whole.records, 12u);
  ASSERT_TRUE(whole.Consistent());
  std::uint64_t prev_records = 0;
  for (size_t cut = 0; cut <= full.size(); ++cut) {
    const fs::path p = dir_ / "cut.csv.partial";
    std::ofstream(p, std::ios::binary) << full.substr(0, cut);
    const LogFileReport r = ReadLogFile(p);
    ASSERT_TRUE(r.bad_lines.empty()) << "cut " << cut;
    ASSERT_TRUE(r.gaps.empty()) << "cut " << cut;
    const bool at_record_end = cut == full.size() || (cut > 0 && full[cut - 1] == '\n' && r.truncated_tail == false);
    if (cut > 0 && full[cut - 1] != '\n') {
      ASSERT_TRUE(r.truncated_tail) << "cut " << cut;
    }
    if (at_record_end && !r.header.empty()) {
      ASSERT_FALSE(r.truncated_tail);
    }
    ASSERT_GE(r.records, prev_records) << "records only grow with the prefix";
    ASSERT_LE(r.records, prev_records + 1);
    if (!r.header.empty() && r.records > 0) {
      ASSERT_EQ(r.last_seq, r.records);
    }
    prev_records = r.records;
  }
  EXPECT_EQ(prev_records, 12u);
}

// ------------------------------------------------------------ T37

TEST_F(LogFaults, NonFiniteValuesInEveryLoggedFieldKeepEveryLineStrictlyParseable) {
  RunOptions opt;
  opt.plant = "reduced";
  opt.out_dir = (dir_ / "run").string();
  Supervisor sup = MakeSupervisor(opt, 3, plant::ValveParams{}, {});
  {
    ControlLoop loop(sup, opt.out_dir, estimators::LeakEstimatorConfigFor("reduced"));
    loop.set_kpi_window(scenarios::KpiSpec{}, 1.0);
    loop.set_initial_command(0.5);
    const double bad[] = {kNaN, kInf, -kInf};
    for (int k = 0; k < 400; ++k) {
      plant::Measurements m{static_cast<double>(k), 515.0, 420.0, 480.0, 530.0, 65.0};
      plant::PlantOutputs truth{static_cast<double>(k), 515.0, 420.0, 480.0, 530.0, 65.0, 0.5, 0.0, 0.5};
      const double b = bad[k % 3];
      if (k % 50 >= 20 && k % 50 < 30) {  // 10 bad steps in 50, a different field each time
        switch ((k / 50) % 6) {
          case 0: m.y_c = b; break;
          case 1: m.x2_c = b; break;
          case 2: m.t_in_c = b; break;
          case 3: m.t_gt_c = b; break;
          case 4: m.steam_flow_kg_s = b; break;
          default: truth.leak_kg_s = b; truth.y_c = b; break;
        }
      }
      loop.Step(static_cast<double>(k), 1.0, k % 100 == 99 ? kNaN : 515.0, m, truth, std::nullopt);
    }
    RunResult res;
    loop.Finish(res);
  }
  const fs::path run = opt.out_dir;
  // CSV: strict RFC 4180; every numeric-looking cell is a number or exactly NaN/Infinity/-Infinity.
  const plant::CsvTable ts = plant::CsvTable::Read((run / "timeseries.csv").string());
  ASSERT_EQ(ts.rows(), 400u);
  int non_finite = 0;
  const std::set<std::string> names{"NaN", "Infinity", "-Infinity"};
  for (size_t r = 0; r < ts.rows(); ++r)
    for (size_t c = 0; c < ts.names().size(); ++c) {
      const std::string& cell = ts.Cell(r, c);
      if (plant::ParseNumericToken(cell).value) continue;
      if (names.count(cell)) {
        ++non_finite;
        continue;
      }
      // Otherwise a text column (tuner id, status): never a C-library spelling of a non-finite number.
      for (const char* bad : {"nan", "inf", "-nan", "NAN", "INF"}) ASSERT_NE(cell, bad) << ts.Where(r, c);
    }
  EXPECT_GT(non_finite, 40) << "the injected values were logged";
  // JSON: every evidence cell of events.csv and kpis.json pass a strict parser.
  const plant::CsvTable ev = plant::CsvTable::Read((run / "events.csv").string());
  const size_t col = ev.Column("evidence");
  ASSERT_NE(col, plant::CsvTable::npos);
  for (size_t r = 0; r < ev.rows(); ++r)
    if (!ev.Cell(r, col).empty()) {
      ASSERT_TRUE(nlohmann::json::accept(ev.Cell(r, col))) << ev.Where(r, col) << ": " << ev.Cell(r, col);
    }
  // kpis.json: strict JSON; the samples with a non-finite outlet or set
  // point (14 of them: truth y in steps 270-279, r in 99, 199, 299, 399) are
  // skipped by every KPI (ComputeControlKpis, unscored_samples), never a NaN
  // IAE: y = r = 515 degC elsewhere, so the deviation KPIs are exactly 0. A
  // KPI that is non-finite would be one of the three strings, never null
  // (T37, formats/json_rule.h; json_rule_test).
  const nlohmann::json k = nlohmann::json::parse(Slurp(run / "kpis.json"));
  for (const char* key : {"iae_c_s", "max_overshoot_c", "control_effort_variance", "max_undershoot_c",
                          "time_outside_5c_s"}) {
    ASSERT_FALSE(k.at(key).is_null()) << key;
    if (k.at(key).is_string()) {
      EXPECT_TRUE(names.count(k.at(key).get<std::string>())) << key << ": " << k.at(key);
    }
  }
  for (const char* key : {"iae_c_s", "max_overshoot_c", "max_undershoot_c", "time_outside_5c_s"}) {
    ASSERT_TRUE(k.at(key).is_number()) << key << ": " << k.at(key);
    EXPECT_EQ(k.at(key).get<double>(), 0.0) << key;
  }
  // The manifest writes a non-finite number as a string.
  scenarios::Scenario sc;
  sc.name = "nonfinite";
  sc.duration_s = 10.0;
  sc.kpi.band_c = kNaN;
  sc.kpi.from_s = kInf;
  const nlohmann::json m = nlohmann::json::parse(RunManifestJson(sc, opt));
  EXPECT_EQ(m.at("config").at("scenario").at("loaded").at("kpi").at("band_c"), "NaN");
  EXPECT_EQ(m.at("config").at("scenario").at("loaded").at("kpi").at("from_s"), "Infinity");
}

}  // namespace
}  // namespace hrsg::supervisor
