#pragma once
/// @file A tolerant reader of a run's CSV logs (docs/logging.md), for files a
/// run may have left behind when it was killed: it never throws on content,
/// it reports. A complete record ends with a line feed; a last record without
/// one (or with a quote left open) is the truncated tail, reported and not
/// counted. Records carry CsvStream's leading `seq` column; gaps are listed.
///
/// Replacement files (T32, supervisor/run_log.h): a stream whose file failed
/// continues in NAME.1.csv, NAME.2.csv, ... (LogSegmentPath), the failed one
/// kept as NAME.failed. CheckRunLogs reads such a chain in order as one log:
/// seq continues across the files, a record repeated at the start of a
/// replacement (the part of a failed write that reached the failed file
/// before the error, written again in full to the replacement) is counted as
/// an overlap, not as bad, and the gaps are those of the whole chain.
///
/// Rotated logs (docs/logging.md "Rotation"): a long run's files committed by
/// rotation share that numbering (timeseries.csv, timeseries.1.csv, ...), so
/// the same chain is every file of the log in order: committed files, failed
/// ones and their replacements, and the current one (NAME.k.csv.partial) if
/// the run was killed or is still running. A file that follows one that did
/// not fail must start exactly where it ended: a record repeated there is a
/// duplicate (the writer never writes one), reported and not consistent.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace hrsg::supervisor {

struct SeqGap {
  std::uint64_t after_seq{0};  ///< last seq before the gap
  std::uint64_t missing{0};    ///< seq numbers skipped
};

/// Where a file of a log chain stands.
enum class LogFileState {
  kCommitted,  ///< NAME: the run completed
  kPartial,    ///< NAME.partial: killed, failed or still running
  kFailed,     ///< NAME.failed: a write or fsync error; kept as evidence, never written again
};
const char* ToString(LogFileState s);

struct LogFileReport {
  std::filesystem::path path;
  LogFileState state{LogFileState::kCommitted};
  bool exists{false};
  std::vector<std::string> header;   ///< empty if not even the header is complete
  bool has_seq{false};               ///< first column is "seq"
  std::uint64_t records{0};          ///< complete data records
  std::uint64_t first_seq{0}, last_seq{0};
  std::vector<SeqGap> gaps;
  std::vector<std::uint64_t> bad_lines;  ///< file lines of complete records with a wrong width or seq
  bool truncated_tail{false};            ///< the file ends inside a record
  std::uint64_t tail_bytes{0};           ///< bytes of that partial record
  std::uint64_t tail_line{0};            ///< file line it starts on
  std::uint64_t overlap{0};              ///< records at the start with seq <= after_seq (repeated from the file before)
  /// Parseable up to at most the final partial record: header present, no bad line, no gap.
  bool Consistent() const { return !header.empty() && bad_lines.empty() && gaps.empty(); }
  /// Records missing inside the file (gaps), i.e. beyond a truncated tail.
  std::uint64_t LostInside() const;
};

/// Reads one log file. Never throws for content; std::runtime_error only if
/// the file exists but cannot be read. `after_seq`: the last seq of the file
/// before this one in a chain (0 for a first file): the records are expected
/// to continue at after_seq + 1; records at the start with seq <= after_seq
/// are counted in `overlap`, and a first seq beyond after_seq + 1 is a gap.
LogFileReport ReadLogFile(const std::filesystem::path& path, std::uint64_t after_seq = 0);

/// One log (timeseries.csv or events.csv) read as its chain of files: file 0
/// (NAME, else NAME.partial, else NAME.failed), then each replacement
/// NAME.k.csv present in the folder the same way, in index order (a missing
/// index does not end the chain). Also reads DIR/log_issues.jsonl for the
/// records the writer counted lost to write errors in this log.
struct LogChainReport {
  std::string name;                  ///< "timeseries.csv"
  std::vector<LogFileReport> files;  ///< in chain order; empty if the log is missing
  std::uint64_t records{0};          ///< distinct complete records over the chain
  std::uint64_t first_seq{0}, last_seq{0};
  std::vector<SeqGap> gaps;          ///< over the whole chain
  std::vector<std::string> duplicates;  ///< second files found for one index (e.g. NAME and NAME.failed)
  /// Records repeated at the start of a file that follows a file that did not
  /// fail (an overlap is expected only after a failed write): duplicates.
  std::uint64_t repeated{0};
  /// Files whose header differs from the first file's with a header (another
  /// run's or another build's file in the chain).
  std::vector<std::string> header_mismatch;
  std::uint64_t records_lost{0};     ///< sum of records_lost of this log's ERROR issues in log_issues.jsonl
  std::uint64_t first_lost_seq{0};   ///< smallest first_lost_seq among them (0: none)
  bool exists() const { return !files.empty(); }
  std::size_t failed_files() const;
  /// Files followed by another one that are not failed: closed by rotation
  /// (or, kept as NAME.partial, a rotated file whose rename failed).
  std::size_t rotated_files() const;
  /// The last file is a failed one: no replacement took over, later records were lost.
  bool ends_failed() const;
  /// Every file has its header (except a failed replacement with no record,
  /// whose header write failed) and no bad line, the chain has no gap and no
  /// duplicate file, header mismatch or repeated record, does not end in a failed file, and
  /// log_issues.jsonl reports no record of it lost.
  bool Consistent() const;
  std::uint64_t LostInside() const;
};
LogChainReport ReadLogChain(const std::filesystem::path& dir, const std::string& name);

/// The logs of a run folder: timeseries.csv and events.csv, each as a chain.
struct RunLogCheck {
  std::filesystem::path dir;
  bool complete{false};         ///< kpis.json present and no .partial log left
  bool manifest{false};         ///< manifest.json present and valid JSON
  std::vector<LogChainReport> logs;
  std::vector<std::string> issues;  ///< lines of DIR/log_issues.jsonl (DROPOUT, ERROR)
};
RunLogCheck CheckRunLogs(const std::filesystem::path& dir);

/// Human-readable report of a check (what `hrsg log-check` prints).
std::string FormatRunLogCheck(const RunLogCheck& check);

/// The run folders `dir` stands for: `dir` itself if it is a run folder (it
/// has a manifest.json or a timeseries log), else every run folder below it,
/// sorted (a comparison's SCENARIO/POLICY/, a seed sweep's
/// seed_K/SCENARIO/POLICY/, fdi-eval's runs/...: each has its manifest.json),
/// else nothing. A run folder's own subfolders (figures/) are not searched.
std::vector<std::filesystem::path> RunFoldersIn(const std::filesystem::path& dir);
/// `dir` is a run folder: it has a manifest.json or a timeseries log.
bool IsRunFolder(const std::filesystem::path& dir);

}  // namespace hrsg::supervisor
