#pragma once
/// @file A tolerant reader of a run's CSV logs (docs/logging.md), for files a
/// run may have left behind when it was killed: it never throws on content,
/// it reports. A complete record ends with a line feed; a last record without
/// one (or with a quote left open) is the truncated tail, reported and not
/// counted. Records carry CsvStream's leading `seq` column; gaps are listed.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace hrsg::supervisor {

struct SeqGap {
  std::uint64_t after_seq{0};  ///< last seq before the gap
  std::uint64_t missing{0};    ///< seq numbers skipped
};

struct LogFileReport {
  std::filesystem::path path;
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
  /// Parseable up to at most the final partial record: header present, no bad line, no gap.
  bool Consistent() const { return !header.empty() && bad_lines.empty() && gaps.empty(); }
  /// Records missing inside the file (gaps), i.e. beyond a truncated tail.
  std::uint64_t LostInside() const;
};

/// Reads one log file. Never throws for content; std::runtime_error only if
/// the file exists but cannot be read.
LogFileReport ReadLogFile(const std::filesystem::path& path);

/// The log files of a run folder: timeseries.csv and events.csv, each the
/// committed file if present, else its NAME.partial (a killed run).
struct RunLogCheck {
  std::filesystem::path dir;
  bool complete{false};         ///< kpis.json present and no .partial log left
  bool manifest{false};         ///< manifest.json present and valid JSON
  std::vector<LogFileReport> files;
  std::vector<std::string> issues;  ///< lines of DIR/log_issues.jsonl (DROPOUT, ERROR)
};
RunLogCheck CheckRunLogs(const std::filesystem::path& dir);

/// Human-readable report of a check (what `hrsg log-check` prints).
std::string FormatRunLogCheck(const RunLogCheck& check);

}  // namespace hrsg::supervisor
