#pragma once
/// @file Run outputs: streamed CSV files and the KPI JSON, committed
/// atomically (docs/logging.md, reliability rule R6).
///
/// Files: every file is written as NAME.partial and renamed into place only
/// when the run completes, and an old kpis.json is removed before a run
/// starts, so a failed or refused run never leaves output that looks like a
/// result. A run killed outright (kill -9, power loss) leaves NAME.partial:
/// `hrsg log-check DIR` (supervisor/log_reader.h) reads those.
///
/// Records: CsvStream adds a leading `seq` column itself: the header is
/// "seq,<caller's columns>", and data record k (1-based) starts with k. A
/// missing record therefore shows as a gap in seq; the callers do not change.
///
/// Number format: shortest round-trip decimal (std::to_chars), so the same
/// run gives the same bytes; non-finite values are written NaN, Infinity,
/// -Infinity (every line stays parseable by a strict reader; in JSON they are
/// the strings "NaN", "Infinity", "-Infinity", NonFiniteName()).
///
/// Writing never blocks the control step (LogPolicy::async, the default): a
/// finished row is moved into a bounded queue, and a writer thread per file
/// drains it with write(2) every LogPolicy::flush_rows rows or
/// LogPolicy::flush_seconds, whichever comes first. If the queue is full (a
/// stalled disk) the row is dropped, counted, and a DROPOUT record (first
/// lost seq, count, duration) is kept: LogStatus, stderr, DIR/log_issues.jsonl.
/// Durability: fsync(2) of the file on Commit(), rename, then fsync(2) of the
/// folder. The first failed write or fsync is fatal for that file: it is
/// marked failed, the error is recorded (same three places), later records
/// are counted as lost and never retried on that file; the control loop keeps
/// running and Commit() then throws, keeping NAME.partial as evidence.
/// Output bytes do not depend on the policy (sync or async, batch sizes).

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <string>
#include <string_view>
#include <sys/types.h>
#include <thread>
#include <vector>

namespace hrsg::supervisor {

/// Appends `v` to `out` in the documented number format.
void AppendNumber(std::string& out, double v);
/// "NaN", "Infinity" or "-Infinity" for a non-finite v; nullptr if finite.
const char* NonFiniteName(double v);

/// The file layer every output goes through: a seam tests replace to inject
/// ENOSPC/EIO or a slow disk. Each function returns like its POSIX namesake
/// (-1 and errno on failure).
struct FileOps {
  int (*open)(const char* path, int flags, int mode);
  ssize_t (*write)(int fd, const void* data, std::size_t size);
  int (*fsync)(int fd);
  int (*close)(int fd);
};
/// The real POSIX calls.
const FileOps& PosixFileOps();
/// Replaces the file layer for every stream opened afterwards (nullptr: POSIX).
/// For tests; not thread-safe against streams being opened concurrently.
void SetFileOpsForTesting(const FileOps* ops);
const FileOps& CurrentFileOps();

struct LogPolicy {
  bool async{true};               ///< writer thread (false: write in the caller's thread)
  std::size_t flush_rows{256};    ///< write(2) at the latest every this many rows ...
  double flush_seconds{0.5};      ///< ... or this long after a row was queued
  std::size_t queue_rows{65536};  ///< bounded queue; beyond it rows are dropped (DROPOUT)
  bool fsync{true};               ///< fsync the file on Commit and the folder after the rename
};
/// Policy used by streams opened afterwards (default: LogPolicy{}).
void SetDefaultLogPolicy(const LogPolicy& policy);
LogPolicy DefaultLogPolicy();

/// One DROPOUT: rows lost because the queue was full.
struct Dropout {
  std::uint64_t first_seq{0};
  std::uint64_t count{0};
  double duration_s{0.0};  ///< wall time from the first to the last lost row
};

/// What happened to one file.
struct LogStatus {
  std::uint64_t records{0};        ///< data records handed to the stream
  std::uint64_t written{0};        ///< data records written to the file
  std::uint64_t dropped{0};        ///< lost to a full queue (sum of dropouts)
  std::uint64_t lost_to_error{0};  ///< lost because the file had failed
  std::vector<Dropout> dropouts;
  bool failed{false};
  std::string error;  ///< first write/fsync error, e.g. "write: No space left on device"
};

/// Number of DROPOUT and write-error records raised by any stream in this
/// process (for a control loop that turns them into alarms).
std::uint64_t LogIssueCount();

/// A CSV file written row by row to DIR/NAME.partial.
class CsvStream {
 public:
  /// @throws std::runtime_error naming the path if it cannot be opened.
  CsvStream(const std::filesystem::path& final_path, const std::vector<std::string>& header);
  CsvStream(const std::filesystem::path& final_path, const std::vector<std::string>& header, const LogPolicy& policy);
  ~CsvStream();
  CsvStream(const CsvStream&) = delete;
  CsvStream& operator=(const CsvStream&) = delete;

  CsvStream& Num(double v);
  CsvStream& Str(std::string_view s);  ///< quoted per RFC 4180 when needed
  /// Ends the row and hands it to the writer; never blocks on the disk.
  /// @throws std::runtime_error if the row's width is wrong (a programming error).
  void EndRow();
  /// Drains the queue, fsyncs, closes and renames into place (then fsyncs the
  /// folder). Dropped rows do not stop the commit (they are gaps in seq and
  /// DROPOUT records). @throws std::runtime_error if the file failed earlier
  /// or an I/O error occurs now; NAME.partial is then kept.
  void Commit();
  /// Closes and deletes the partial file (called by the destructor if not committed).
  void Abort();
  size_t rows() const { return rows_; }
  /// A snapshot (thread-safe).
  LogStatus status() const;

 private:
  void Cell();
  void Enqueue(std::string&& line);
  void WriterLoop();
  void WriteBatch(std::vector<std::string>& batch);
  void Fail(const char* what, int err, std::uint64_t lost);
  void StopWriter();
  void ReportDropouts(bool all);

  std::filesystem::path final_path_, partial_path_;
  LogPolicy policy_;
  const FileOps* ops_;
  int fd_{-1};
  std::string line_;
  size_t width_{0}, cells_{0}, rows_{0};

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::string> queue_;
  bool stop_{false};
  LogStatus status_;
  bool in_dropout_{false};
  std::size_t reported_dropouts_{0};
  double dropout_t0_{0.0};
  std::thread writer_;
};

/// Writes `text` to DIR/NAME atomically (partial file, fsync, rename, folder fsync).
/// @throws std::runtime_error naming the path on I/O error.
void WriteFileAtomically(const std::filesystem::path& path, std::string_view text);

}  // namespace hrsg::supervisor
