#pragma once
/// @file Run outputs: streamed CSV files and the KPI JSON, committed
/// atomically (docs/logging.md, reliability rule R6).
///
/// Files: every file is written as NAME.partial and renamed into place only
/// when the run completes, and an old kpis.json and the older run's logs
/// (RemoveOldRunLogs) are removed before a run starts, so a failed or refused
/// run never leaves output that looks like a result. A run killed outright (kill -9, power loss) leaves NAME.partial:
/// `hrsg log-check DIR` (supervisor/log_reader.h) reads those.
///
/// Records: CsvStream adds a leading `seq` column itself: the header is
/// "seq,<caller's columns>", and data record k (1-based) starts with k. A
/// missing record therefore shows as a gap in seq; the callers do not change.
///
/// Number format: shortest round-trip decimal (std::to_chars), so the same
/// run gives the same bytes; non-finite values are written NaN, Infinity,
/// -Infinity (every line stays parseable by a strict reader; in JSON they are
/// the strings "NaN", "Infinity", "-Infinity"): formats/text.h, the one rule.
///
/// Writing never blocks the control step (LogPolicy::async, the default): a
/// finished row is moved into a bounded queue, and a writer thread per file
/// drains it with write(2) every LogPolicy::flush_rows rows or
/// LogPolicy::flush_seconds, whichever comes first. If the queue is full (a
/// stalled disk) the row is dropped, counted, and a DROPOUT record (first
/// lost seq, count, duration) is kept: LogStatus, stderr, DIR/log_issues.jsonl.
/// Durability: fsync(2) of the file on Commit(), rename, then fsync(2) of the
/// folder.
///
/// Write errors (reliability test T32, docs/logging.md "Write errors"): the
/// first failed write or fsync is fatal for that *file*, never retried on it
/// (the PostgreSQL fsync lesson): the file is closed, renamed NAME.failed (its
/// records up to the failure stay readable there as evidence), and a
/// replacement file is opened in its place, LogSegmentPath(): timeseries.csv
/// -> timeseries.1.csv -> timeseries.2.csv ..., with the header, continuing the
/// seq numbers. The batch that failed is still in memory and goes to the
/// replacement, so a failed write loses no record when a replacement opens.
/// Records are counted lost exactly: those of a failed file whose fsync failed
/// (not known durable), and every record once no replacement could be opened
/// (at most LogPolicy::max_replacement_files). Each failure is a LogIssue:
/// stderr, one strict-JSON line of DIR/log_issues.jsonl, CsvStream::issues()
/// (what ControlLoop turns into a `log_error` event) and LogIssueCount().
/// The control loop keeps running: EndRow() never throws for I/O, and
/// Commit() throws only if the stream ended with no usable file.
/// Output bytes do not depend on the policy (sync or async, batch sizes).
///
/// Rotation (runs of weeks, docs/logging.md "Rotation"): with
/// LogPolicy::rotate_bytes, a file that has reached that size is committed at
/// the next row boundary (fsync, rename from .partial, folder fsync) and the
/// next file opens with the header, seq continuing; Rotate() does the same on
/// the caller's request (time-based rotation). Rotated files and T32
/// replacements share one numbering (LogSegmentPath: timeseries.csv,
/// timeseries.1.csv, ...), so a stream's files are ordered by their index
/// alone; the T32 rules hold per file (the replacement budget is renewed by
/// each rotation). Only the current file is NAME.partial. The rotation runs
/// where the rows are written (the writer thread under the default policy),
/// so it never blocks the control step, and it loses or repeats no row.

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

#include "formats/text.h"

namespace hrsg::supervisor {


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
  /// Replacement files a stream may open after write errors (T32). One is
  /// enough for a transient fault (one bad sector, a quota blip); a disk that
  /// keeps failing (full, read-only) fails every replacement at its header,
  /// so the bound stops a failing disk from collecting empty files and the
  /// issue log from flooding. Beyond it, later records are counted lost.
  int max_replacement_files{3};
  /// Rotation by size [bytes, header included]: a file whose size has reached
  /// this is committed before the next row is written, and the next file
  /// (LogSegmentPath index + 1) opens with the header, so a file holds at
  /// most rotate_bytes + one row. 0: never (the default: one file per stream,
  /// the output of every run unchanged). A shadow run of weeks sets it from
  /// `--rotate-mb` so that no file grows without bound.
  std::uint64_t rotate_bytes{0};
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

/// Cause codes of a LogIssue (the `reason` of a `log_error` event).
namespace log_cause {
inline constexpr const char* kWriteError = "LOG_WRITE_ERROR";   ///< write(2) failed (ENOSPC, EIO, ...)
inline constexpr const char* kFsyncError = "LOG_FSYNC_ERROR";   ///< fsync(2) failed: the file's records are not known durable
inline constexpr const char* kOpenError = "LOG_OPEN_ERROR";     ///< a replacement file could not be created
inline constexpr const char* kCloseError = "LOG_CLOSE_ERROR";   ///< close(2) failed on Commit
inline constexpr const char* kDropout = "LOG_DROPOUT";          ///< the writer queue was full (stalled disk)
inline constexpr const char* kRecordsLost = "LOG_RECORDS_LOST"; ///< records lost after the last file failed (summary)
inline constexpr const char* kRenameError = "LOG_RENAME_ERROR"; ///< a rotated file could not be renamed from NAME.partial (its records are kept there)
}  // namespace log_cause

/// One DROPOUT or write error of one stream, as written to log_issues.jsonl.
struct LogIssue {
  std::string type;      ///< "ERROR" or "DROPOUT"
  std::string cause;     ///< a log_cause code
  std::string file;      ///< the file it happened to, e.g. "timeseries.csv" (a replacement: "timeseries.1.csv")
  std::string op;        ///< "write", "fsync", "open", "close", "rename", "fsync_folder" ("" for DROPOUT and LOG_RECORDS_LOST)
  int err{0};            ///< errno (0 for DROPOUT and LOG_RECORDS_LOST)
  std::string error;     ///< strerror(err)
  std::string kept_as;   ///< the failed file's name on disk, e.g. "timeseries.csv.failed" ("" if none)
  std::string replacement;          ///< the file opened in its place ("" if none could be)
  std::uint64_t first_lost_seq{0};  ///< first seq lost (0: none lost)
  std::uint64_t records_lost{0};    ///< records this issue lost (never written to a usable file)
  std::uint64_t records_kept{0};    ///< ERROR: records the failed file keeps (durable); DROPOUT: 0
  double duration_s{0.0};           ///< DROPOUT: wall time from the first to the last lost row [s]
};
/// The issue as one strict-JSON object (no newline): the line of log_issues.jsonl
/// and the evidence of the `log_error` event.
std::string LogIssueJson(const LogIssue& issue);

/// Path of file number `index` of a stream whose first file is `final_path`
/// (T32 replacements and rotated files share the numbering): index 0 is final_path itself; index k >= 1 puts ".k"
/// before the extension: DIR/timeseries.csv -> DIR/timeseries.1.csv,
/// DIR/timeseries.2.csv; a name without extension gets ".k" appended.
std::filesystem::path LogSegmentPath(const std::filesystem::path& final_path, int index);
/// Suffix of a failed file kept as evidence: timeseries.csv.failed.
inline constexpr const char* kFailedSuffix = ".failed";

/// True if `filename` is one of the log files a run writes into its folder:
/// timeseries.csv / events.csv, their replacements NAME.k.csv, each with or
/// without .partial or .failed, and log_issues.jsonl.
bool IsRunLogFileName(const std::string& filename);
/// Removes every file of `dir` that IsRunLogFileName() names (never another
/// file), except `keep` if given (a replay's input may be DIR/timeseries.csv).
/// Called before a run's or a replay's first step, so that a reused folder
/// never shows an older run's records or issues as this run's (log-check and
/// ReadLogChain would otherwise chain them). Best effort: errors are ignored.
void RemoveOldRunLogs(const std::filesystem::path& dir, const std::filesystem::path& keep = {});

/// What happened to one stream (all its files).
struct LogStatus {
  std::uint64_t records{0};        ///< data records handed to the stream
  std::uint64_t written{0};        ///< data records written to a usable file (or a failed one that kept them)
  std::uint64_t dropped{0};        ///< lost to a full queue (sum of dropouts)
  std::uint64_t lost_to_error{0};  ///< lost to write/fsync errors (see LogIssue::records_lost)
  std::vector<Dropout> dropouts;
  bool failed{false};              ///< at least one file of the stream failed
  bool usable{true};               ///< a file is open to write to (false: every record from now on is lost)
  std::string error;               ///< first write/fsync error, e.g. "write: No space left on device"
  std::string file;                ///< the file written now (final name, e.g. "timeseries.1.csv"); "" if none
  std::vector<std::string> failed_files;  ///< failed files as kept on disk, in order
  std::uint64_t rotations{0};      ///< files committed by rotation (rotate_bytes or Rotate()) so far
  std::uint64_t Lost() const { return dropped + lost_to_error; }
};
/// Number of DROPOUT and write-error records raised by any stream in this
/// process. A control loop polls its own streams' CsvStream::issue_count()
/// instead (runs in parallel, as in `hrsg compare`, do not see each other's).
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
  /// Drains the queue (stopping the writer thread; later rows are written on
  /// Commit) and fsyncs the current file. A failed fsync is a write error:
  /// the file is marked failed and replaced (its records counted lost). Lets
  /// a caller log the issues this raised before Commit(). Never throws for I/O.
  void Sync();
  /// Sync(), then closes and renames the current file into place (then fsyncs
  /// the folder). Dropped rows and earlier failed files do not stop the commit
  /// (they are gaps in seq, NAME.failed files and LogIssues).
  /// @throws std::runtime_error if no usable file is left (every replacement
  /// failed) or closing/renaming fails; the partial and failed files are kept.
  void Commit();
  /// Closes and deletes the current partial file (called by the destructor
  /// if not committed). Files already committed by rotation are kept.
  void Abort();
  /// Time-based rotation: the current file is committed at this row boundary
  /// (after every row ended before the call, before any row ended after it)
  /// and the next one opens with the header, as with LogPolicy::rotate_bytes.
  /// Only enqueues the request under the default policy (the writer thread
  /// rotates), so it never waits for the disk; the synchronous policy
  /// rotates in the caller. A file with no record yet is not rotated (no
  /// empty files). A stream left with no usable file (T32, every replacement
  /// failed) tries a new file here, with a new replacement budget. No-op
  /// after Commit() or Abort(). Never throws for I/O. Called from the thread
  /// that ends the rows (its place among them is the order of the calls).
  void Rotate();
  size_t rows() const { return rows_; }
  /// A snapshot (thread-safe).
  LogStatus status() const;
  /// Issues raised so far (a lock-free read, cheap enough for every control step).
  std::uint64_t issue_count() const { return issue_count_.load(std::memory_order_acquire); }
  /// Issues from number `first` on (0-based, in the order they were raised).
  std::vector<LogIssue> issues(std::size_t first = 0) const;

 private:
  void Cell();
  void Enqueue(std::string&& line);
  void WriterLoop();
  /// Writes a batch in order: rows, and rotation markers (empty entries, a
  /// row never is) at which RotateSegment() runs; splits it at rotate_bytes.
  void WriteBatch(std::vector<std::string>& batch);
  /// Writes rows [first, last) of `batch` (no marker among them) to the
  /// current file, replacing it on a write error (T32).
  void WriteRows(const std::vector<std::string>& batch, std::size_t first, std::size_t last);
  /// Commits the current file (fsync, close, rename, folder fsync) and opens
  /// the next one; with no usable file, tries a new one. Writer side only.
  void RotateSegment();
  /// One attempt to open file number segment_ + 1 (header first); a failure
  /// is appended to `raised` (and a created file kept as NAME.failed).
  bool TryOpenNext(std::vector<LogIssue>& raised);
  /// Further attempts, bounded by max_replacement_files (T32).
  bool OpenReplacement(std::vector<LogIssue>& raised);
  /// The current file failed in `op` ("write", "fsync") with errno `err`:
  /// closes it (never written again), keeps it as NAME.failed, counts its
  /// records lost unless an fsync proves them durable, and opens the next
  /// replacement (header first). `pending` rows from seq `pending_first_seq`
  /// are in the caller's hand: it writes them to the replacement, or they
  /// are counted lost if none opens. Returns true if a replacement is open.
  bool Replace(const char* op, int err, std::uint64_t pending_first_seq, std::uint64_t pending);
  /// Opens file number segment_ and writes the header. Returns 0 or errno;
  /// `*op` names the call that failed ("open" or "write").
  int OpenSegment(const char** op);
  /// Records an issue: issues_, issue_count_, stderr, log_issues.jsonl.
  void Raise(LogIssue issue);
  void StopWriter();
  void ReportDropouts(bool all);
  void ReportRemainingLoss();
  /// Keeps first_unreported_lost_seq_ the smallest seq lost since the last report (under mu_).
  void NoteUnreportedLoss(std::uint64_t seq);

  std::filesystem::path final_path_;  ///< final name of file 0 (e.g. DIR/timeseries.csv)
  std::filesystem::path seg_path_;    ///< final name of the current file
  std::filesystem::path partial_path_;///< its partial name (seg_path_ + ".partial")
  int segment_{0};                    ///< index of the current file (LogSegmentPath)
  int replacement_attempts_{0};       ///< replacements tried (bounded by max_replacement_files)
  std::string head_;                  ///< the header line, for replacements
  LogPolicy policy_;
  const FileOps* ops_;
  int fd_{-1};                        ///< current file; -1 when none is usable
  bool finished_{false};              ///< committed or aborted
  std::uint64_t seg_records_{0};      ///< records written to the current file
  std::uint64_t seg_first_seq_{0};    ///< seq of its first record
  std::uint64_t seg_bytes_{0};        ///< bytes written to the current file (header included)
  std::uint64_t reported_lost_{0};    ///< lost_to_error already carried by an issue
  std::uint64_t first_unreported_lost_seq_{0};
  std::string line_;
  size_t width_{0}, cells_{0}, rows_{0};

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::string> queue_;   ///< rows, and "" for a Rotate() request
  std::size_t queued_rotations_{0};  ///< Rotate() requests in queue_ (wakes the writer)
  /// Bytes of the rows lost since the stream last had no usable file: with
  /// size rotation, a new file is tried when they reach rotate_bytes.
  std::uint64_t lost_bytes_{0};
  bool stop_{false};
  LogStatus status_;
  std::vector<LogIssue> issues_;
  std::atomic<std::uint64_t> issue_count_{0};
  bool in_dropout_{false};
  std::size_t reported_dropouts_{0};
  double dropout_t0_{0.0};
  std::thread writer_;
};

/// Whether WriteFileAtomically makes the file durable: kPolicy follows
/// DefaultLogPolicy().fsync (results: cells, kpis.json, manifests); kNoSync
/// only renames (a diagnostic rewritten often, e.g. a study's cells.running:
/// a kill -9 leaves the page cache's copy, only a power loss can lose it).
enum class Durability { kPolicy, kNoSync };

/// Writes `text` to DIR/NAME atomically (partial file, fsync, rename, folder
/// fsync; the fsyncs left out under Durability::kNoSync).
/// @throws std::runtime_error naming the path on I/O error.
void WriteFileAtomically(const std::filesystem::path& path, std::string_view text,
                         Durability durability = Durability::kPolicy);

}  // namespace hrsg::supervisor
