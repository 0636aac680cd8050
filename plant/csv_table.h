#pragma once
/// @file A small CSV table for recorded data (historian exports, a run's own
/// timeseries.csv): a header row of column names, then one row per sample.
/// Cells are kept as text and parsed per column on request, so non-numeric
/// columns (a tuner's name, an event reason) do not get in the way.
///
/// Syntax (RFC 4180, strict):
///  - records end with LF or CRLF (a lone CR inside an unquoted field is an
///    error); a final record without a line end is accepted;
///  - a UTF-8 byte-order mark at the very start of the file is skipped;
///  - a field may be double-quoted; inside quotes "" is one quote and commas,
///    CR and LF are data (a record may then span several file lines; its line
///    is the one it starts on). A quote inside an unquoted field, text after a
///    closing quote, or a quote left open at the end of the file is an error;
///  - blank lines (empty or only spaces/tabs) are skipped; header names are
///    trimmed of surrounding spaces and tabs.
/// Numbers: see ParseNumericToken. Every error names FILE:LINE:COLUMN (1-based
/// column in bytes of that file line, after a BOM).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <iosfwd>
#include <memory>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace hrsg::plant {

/// Result of parsing one numeric cell.
struct NumericToken {
  std::optional<double> value;  ///< set iff the token is a valid finite number
  std::string reason;           ///< why not, when value is empty
};

/// The documented numeric-token rule (reliability test T12):
///  - surrounding spaces/tabs are ignored (" 12" -> 12); an optional leading
///    '+' is accepted; the rest must be one complete decimal number in the C
///    locale (std::from_chars, general format: "12", "-0.5", "1e-3", ".5");
///  - "-0" is valid and keeps its sign (-0.0);
///  - empty (or blank) -> invalid "empty cell";
///  - "nan", "NaN", "inf", "Infinity", ... -> invalid "non-finite value";
///  - magnitude beyond double ("1e400") or a nonzero number below the
///    smallest subnormal ("1e-400") -> invalid "out of range";
///  - anything else ("1,5" with a locale decimal comma, "12abc", "0x10",
///    "1 2") -> invalid "not a number".
NumericToken ParseNumericToken(std::string_view text);

/// One data record of a CsvReader: its fields (quotes removed, untrimmed),
/// where each starts, and the file line the record starts on.
struct CsvRecord {
  std::vector<std::string> fields;
  std::vector<std::uint32_t> columns;     ///< 1-based file column of each field, on its own line
  std::vector<std::uint32_t> line_delta;  ///< per field, lines below `line` (empty: all on it)
  std::size_t line{0};
  bool blank{false};  ///< a single unquoted field of blanks only (skipped by CsvReader::Next)
};

/// Reads a CSV (the syntax above, the same messages as CsvTable) one record
/// at a time: its memory is one record and a 64 KiB read-ahead block,
/// whatever the file's length, so a month of 1 Hz rows can be streamed.
/// The header is read (and checked: empty or duplicate names) on opening;
/// Column() is a hash lookup, so a header of 200,000 columns costs linear time.
class CsvReader {
 public:
  /// Reads from `in` (which must outlive the reader); `source` names it in messages.
  CsvReader(std::istream& in, std::string source);
  /// @throws std::runtime_error if `path` cannot be opened or its header is bad.
  static CsvReader Open(const std::string& path);
  static CsvReader FromText(std::string_view text, const std::string& source);
  ~CsvReader();
  CsvReader(CsvReader&&) noexcept;

  const std::string& source() const { return source_; }
  const std::vector<std::string>& names() const { return names_; }
  /// Index of column `name`, or CsvTable::npos.
  std::size_t Column(const std::string& name) const;
  /// The next data record into `r` (blank lines skipped); false at the end.
  /// @throws std::runtime_error naming FILE:LINE:COLUMN for bad syntax or a
  /// row with another number of fields than the header.
  bool Next(CsvRecord& r);
  /// "FILE:LINE:COLUMN" of field `col` of `r`.
  std::string Where(const CsvRecord& r, std::size_t col) const;

 private:
  friend class CsvTable;
  struct Impl;
  CsvReader(std::unique_ptr<std::istream> owned, std::istream* in, std::string text, std::string source);
  void ReadHeader();
  std::string source_;
  std::vector<std::string> names_;
  std::unordered_map<std::string, std::size_t> index_;
  std::unique_ptr<Impl> impl_;
};

/// The message of a recorded-data command (replay, calibrate, lstm
/// predict) for a role's column missing from `source`'s header: the same
/// words everywhere, with the --column mapping that fixes it.
std::string MissingColumnMessage(const std::string& source, const std::string& role, const std::string& name);

class CsvTable {
 public:
  /// Reads `path`. @throws std::runtime_error naming FILE:LINE:COLUMN if it
  /// cannot be opened, is not valid CSV (above), has no header, an empty or
  /// duplicate column name, or a row with a different number of fields than
  /// the header.
  static CsvTable Read(const std::string& path);
  /// Same from text; `source` names it in messages.
  static CsvTable Parse(std::string_view text, const std::string& source);
  /// The rest of `reader`'s records.
  static CsvTable FromReader(CsvReader& reader);

  const std::string& path() const { return path_; }
  const std::vector<std::string>& names() const { return names_; }
  std::size_t rows() const { return cells_.size(); }
  bool Has(const std::string& name) const;
  /// File line (1-based, header = line 1 unless blank lines precede it) of data row `row` (0-based).
  std::size_t FileLine(std::size_t row) const { return lines_[row]; }
  /// File column (1-based) where cell (row, col) starts, on its own file line
  /// (FileLine(row) unless a quoted newline precedes it in the record; Where() has both).
  std::size_t FileColumn(std::size_t row, std::size_t col) const { return columns_[row][col]; }
  /// "FILE:LINE:COLUMN" of a cell.
  std::string Where(std::size_t row, std::size_t col) const;
  /// The column parsed as numbers (ParseNumericToken). @throws std::runtime_error
  /// naming FILE:LINE:COLUMN, the column and the reason if the column is
  /// missing or a cell is invalid.
  std::vector<double> Numeric(const std::string& name) const;

  /// Index of column `name`, or npos if absent.
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
  std::size_t Column(const std::string& name) const;
  /// Raw text of one cell (0-based data row and column), untrimmed, quotes removed.
  const std::string& Cell(std::size_t row, std::size_t col) const { return cells_[row][col]; }

  /// Writes a numeric table (full precision, %.17g) with the given header.
  /// @throws std::runtime_error if the file cannot be written or the columns differ in length.
  static void WriteNumeric(const std::string& path, const std::vector<std::string>& names,
                           const std::vector<std::vector<double>>& columns);

 private:
  std::string path_;
  std::vector<std::string> names_;
  std::unordered_map<std::string, std::size_t> index_;  // column by name
  std::vector<std::vector<std::string>> cells_;  // [row][column]
  std::vector<std::vector<std::uint32_t>> columns_;  // [row][column] file column of each cell
  std::vector<std::vector<std::uint32_t>> line_delta_;  // [row][column] lines below the row's first, if any
  std::vector<std::size_t> lines_;
};

}  // namespace hrsg::plant
