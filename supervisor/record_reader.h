#pragma once
/// @file Reading a recording for replay (a historian export, a run's own
/// timeseries.csv): one row at a time, so that replay's memory is bounded
/// whatever the record's length (a month at 1 Hz is 2.6 million rows).
///
/// Time column (`--time-format`, TimeFormat):
///   - "seconds": a number of seconds (a run's own t_s, Unix time), used as
///     it is, on the recording's own axis;
///   - "iso": ISO 8601 date and time, `YYYY-MM-DDTHH:MM:SS` or with a space
///     for the T (`2026-12-21 10:00:00`, the common historian form), with
///     optional fractional seconds (`.250`, 1 to 9 digits) and an optional
///     offset (`Z`, `+01:00`, `+0100`, `-05`); a time without an offset is
///     taken as UTC as written (a daylight-saving change then shows as a
///     gap or a backward step, never silently). The first row is t = 0 s;
///   - "dmy" / "mdy": `DD/MM/YYYY HH:MM:SS[.fff]` / `MM/DD/YYYY ...`, only
///     when named (03/04/2026 is ambiguous); first row t = 0 s as for "iso";
///   - "auto" (default): "seconds" if the first row's time is a number, else
///     "iso" if it is one; a slash date asks for "dmy" or "mdy".
/// Every row then must be in that format; a bad timestamp is an error naming
/// FILE:LINE:COLUMN and the column. A leap second (:60) is refused.
/// Datetimes are kept as whole nanoseconds, so t is exact before it
/// becomes a double of seconds since the first row.

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "plant/csv_table.h"
#include "plant/sensors.h"

namespace hrsg::supervisor {

enum class TimeFormat { kAuto, kSeconds, kIso, kDmy, kMdy };

/// Parses "auto", "seconds", "iso", "dmy", "mdy". @throws std::invalid_argument.
TimeFormat ParseTimeFormat(const std::string& s);
const char* ToString(TimeFormat f);

/// Nanoseconds since 1970-01-01T00:00:00Z of a date and time in `fmt`
/// (kIso, kDmy or kMdy), or nullopt with the reason in `why`.
std::optional<std::int64_t> ParseDateTimeNs(std::string_view text, TimeFormat fmt, std::string* why = nullptr);

/// One row of the recording by role, every cell parsed strictly (NaN:
/// missing or bad).
struct RecordedRow {
  std::size_t line{0};  ///< its file line, for messages
  double t_s{0.0};
  plant::Measurements m;  ///< y, x2, t_in, t_gt, steam flow (t_s is the step's, set when stepping)
  double u_kg_s{0.0};     ///< the recorded command
  std::optional<double> r_c, u_prev_kg_s, leak_true_kg_s;  ///< only if the recording has the column
  /// A run's own true outlet temperature (role y_true, its y_c), if the
  /// recording has it; for the replay's KPIs on a simulated run's record.
  std::optional<double> y_true_c;
};

/// Default column names by role (those of a run's timeseries.csv).
std::map<std::string, std::string> DefaultReplayColumns();

/// Column names by role: DefaultReplayColumns() with `mapping` over them.
/// @throws std::invalid_argument for an unknown role.
std::map<std::string, std::string> ColumnsByRole(const std::map<std::string, std::string>& mapping);

/// Rows of a recording read as they are needed: memory is the header, the
/// read-ahead rows of NominalStep and one record, whatever the length.
class RecordReader {
 public:
  /// Opens `path` ("-": standard input) and checks the header: every
  /// required role's column (t, y, x2, t_in, tgt, steam_flow, u) named in
  /// `cols`; reads the first 2 rows (a replay needs them).
  /// @throws std::runtime_error naming the file (and line, column).
  RecordReader(const std::string& path, const std::map<std::string, std::string>& cols, TimeFormat fmt);

  /// The next row; false after the last one. @throws std::runtime_error for
  /// bad CSV or a bad timestamp (FILE:LINE:COLUMN).
  bool Next(RecordedRow& row);
  /// The nominal step [s]: `dt_s` if > 0, else the median forward time
  /// difference of the first kNominalStepRows rows (read ahead and kept).
  double NominalStep(double dt_s);

  /// The file's name in messages ("-" is "/dev/stdin").
  const std::string& path() const { return reader_.source(); }
  /// The time format in use (never kAuto once a row is read).
  TimeFormat time_format() const { return fmt_; }
  /// Data rows handed out by Next so far.
  long rows() const { return rows_; }

  /// Rows NominalStep reads ahead: the median of 100 differences is the
  /// step even if up to 49 of them are gaps or duplicates, and 101 rows are
  /// under 2 minutes at 1 Hz, 17 at 10 s.
  static constexpr std::size_t kNominalStepRows = 101;

 private:
  bool ReadOne(RecordedRow& row);
  double TimeOf(const plant::CsvRecord& r);
  bool Fill(std::size_t n);  // at least n rows read ahead, if the file has them

  plant::CsvReader reader_;
  std::map<std::string, std::size_t> idx_;  // column by role; an optional role only if present
  std::string time_name_;
  TimeFormat fmt_;
  std::optional<std::int64_t> t0_ns_;  // the first row's time, for a datetime format
  plant::CsvRecord rec_;
  std::deque<RecordedRow> ahead_;
  long rows_{0};
  bool end_{false};
};

}  // namespace hrsg::supervisor
