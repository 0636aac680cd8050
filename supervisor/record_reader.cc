#include "supervisor/record_reader.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <system_error>

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Parses a cell strictly: optional surrounding blanks, a complete number,
/// finite. Anything else (empty, "NaN", "1,5", text, 1e400) is NaN.
double ParseCell(std::string_view text) {
  // The project's numeric-token rule (T12, plant::ParseNumericToken), so a
  // replayed cell and a table cell are numbers by the same test.
  const plant::NumericToken t = plant::ParseNumericToken(text);
  return t.value ? *t.value : kNaN;
}

/// A strict cursor over a timestamp: fixed-width digit fields, literal separators.
struct Cursor {
  std::string_view s;
  size_t i{0};
  bool Digits(size_t n, int& out) {
    if (i + n > s.size()) return false;
    int v = 0;
    for (size_t k = 0; k < n; ++k) {
      const char c = s[i + k];
      if (c < '0' || c > '9') return false;
      v = v * 10 + (c - '0');
    }
    out = v;
    i += n;
    return true;
  }
  bool Lit(char c) {
    if (i < s.size() && s[i] == c) {
      ++i;
      return true;
    }
    return false;
  }
  bool AtEnd() const { return i == s.size(); }
};

bool Fail(std::string* why, const char* reason) {
  if (why) *why = reason;
  return false;
}

/// HH:MM:SS[.f{1,9}][Z|+-HH[:MM|MM]] from the cursor to the end: seconds of
/// the day (before the offset), nanoseconds, and the offset in seconds.
bool ParseTimeOfDay(Cursor& c, std::int64_t& day_s, std::int64_t& ns, std::int64_t& offset_s, std::string* why) {
  int hh = 0, mm = 0, ss = 0;
  if (!c.Digits(2, hh) || !c.Lit(':') || !c.Digits(2, mm) || !c.Lit(':') || !c.Digits(2, ss))
    return Fail(why, "time of day is not HH:MM:SS");
  if (hh > 23 || mm > 59 || ss > 59) return Fail(why, "hour, minute or second out of range (a leap second :60 is refused)");
  day_s = hh * 3600 + mm * 60 + ss;
  ns = 0;
  if (c.Lit('.')) {
    int digits = 0;
    std::int64_t frac = 0;
    while (!c.AtEnd() && c.s[c.i] >= '0' && c.s[c.i] <= '9') {
      if (++digits > 9) return Fail(why, "more than 9 digits of fractional seconds");
      frac = frac * 10 + (c.s[c.i] - '0');
      ++c.i;
    }
    if (digits == 0) return Fail(why, "no digit after the decimal point");
    for (int k = digits; k < 9; ++k) frac *= 10;
    ns = frac;
  }
  offset_s = 0;
  if (c.Lit('Z') || c.Lit('z')) {
  } else if (!c.AtEnd() && (c.s[c.i] == '+' || c.s[c.i] == '-')) {
    const int sign = c.s[c.i] == '-' ? -1 : 1;
    ++c.i;
    int oh = 0, om = 0;
    if (!c.Digits(2, oh)) return Fail(why, "offset is not +HH:MM");
    if (c.Lit(':')) {
      if (!c.Digits(2, om)) return Fail(why, "offset is not +HH:MM");
    } else if (!c.AtEnd()) {
      if (!c.Digits(2, om)) return Fail(why, "offset is not +HH:MM");
    }
    if (oh > 23 || om > 59) return Fail(why, "offset out of range");
    offset_s = sign * (oh * 3600 + om * 60);
  }
  if (!c.AtEnd()) return Fail(why, "text after the time");
  return true;
}

}  // namespace

std::map<std::string, std::string> DefaultReplayColumns() {
  return {{"t", "t_s"},
          {"r", "r_c"},
          {"y", "y_meas_c"},
          {"x2", "x2_meas_c"},
          {"t_in", "t_in_meas_c"},
          {"tgt", "tgt_meas_c"},
          {"steam_flow", "steam_flow_meas_kg_s"},
          {"u", "u_cmd_kg_s"},
          {"u_prev", "u_prev_kg_s"},
          {"leak_true", "leak_true_kg_s"},
          {"y_true", "y_c"}};
}

TimeFormat ParseTimeFormat(const std::string& s) {
  if (s == "auto") return TimeFormat::kAuto;
  if (s == "seconds") return TimeFormat::kSeconds;
  if (s == "iso") return TimeFormat::kIso;
  if (s == "dmy") return TimeFormat::kDmy;
  if (s == "mdy") return TimeFormat::kMdy;
  throw std::invalid_argument("unknown time format '" + s + "' (known: auto, seconds, iso, dmy, mdy)");
}

const char* ToString(TimeFormat f) {
  switch (f) {
    case TimeFormat::kAuto: return "auto";
    case TimeFormat::kSeconds: return "seconds";
    case TimeFormat::kIso: return "iso";
    case TimeFormat::kDmy: return "dmy";
    case TimeFormat::kMdy: return "mdy";
  }
  return "auto";
}

std::optional<std::int64_t> ParseDateTimeNs(std::string_view text, TimeFormat fmt, std::string* why) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r')) text.remove_suffix(1);
  Cursor c{text};
  int y = 0, mo = 0, d = 0;
  if (fmt == TimeFormat::kIso) {
    if (!c.Digits(4, y) || !c.Lit('-') || !c.Digits(2, mo) || !c.Lit('-') || !c.Digits(2, d)) {
      Fail(why, "date is not YYYY-MM-DD");
      return std::nullopt;
    }
    if (!c.Lit('T') && !c.Lit(' ')) {
      Fail(why, "no 'T' or space between the date and the time");
      return std::nullopt;
    }
  } else if (fmt == TimeFormat::kDmy || fmt == TimeFormat::kMdy) {
    int a = 0, b = 0;
    if (!c.Digits(2, a) || !c.Lit('/') || !c.Digits(2, b) || !c.Lit('/') || !c.Digits(4, y) || !c.Lit(' ')) {
      Fail(why, fmt == TimeFormat::kDmy ? "date is not DD/MM/YYYY followed by a space"
                                        : "date is not MM/DD/YYYY followed by a space");
      return std::nullopt;
    }
    d = fmt == TimeFormat::kDmy ? a : b;
    mo = fmt == TimeFormat::kDmy ? b : a;
  } else {
    Fail(why, "not a datetime format");
    return std::nullopt;
  }
  using namespace std::chrono;
  const year_month_day ymd{year{y}, month{static_cast<unsigned>(mo)}, day{static_cast<unsigned>(d)}};
  if (!ymd.ok()) {
    Fail(why, "no such date");
    return std::nullopt;
  }
  std::int64_t day_s = 0, ns = 0, offset_s = 0;
  if (!ParseTimeOfDay(c, day_s, ns, offset_s, why)) return std::nullopt;
  const std::int64_t days = sys_days{ymd}.time_since_epoch().count();
  return (days * 86400 + day_s - offset_s) * 1'000'000'000 + ns;
}

std::map<std::string, std::string> ColumnsByRole(const std::map<std::string, std::string>& mapping) {
  auto cols = DefaultReplayColumns();
  for (const auto& [role, name] : mapping) {
    if (!cols.count(role)) {
      std::string known;
      for (const auto& [k, v] : cols) known += (known.empty() ? "" : ", ") + k;
      throw std::invalid_argument("replay: unknown column role '" + role + "' (known: " + known + ")");
    }
    cols[role] = name;
  }
  return cols;
}

namespace {
plant::CsvReader OpenRecording(const std::string& path) {
  // "-": standard input, read through /dev/stdin as a file stream (the
  // same buffered reads as a file; std::cin synchronised with stdio is slow).
  if (path == "-") {
    plant::CsvReader r = plant::CsvReader::Open("/dev/stdin");
    return r;
  }
  return plant::CsvReader::Open(path);
}
}  // namespace

RecordReader::RecordReader(const std::string& path, const std::map<std::string, std::string>& cols, TimeFormat fmt)
    : reader_(OpenRecording(path)), time_name_(cols.at("t")), fmt_(fmt) {
  for (const char* role : {"t", "y", "x2", "t_in", "tgt", "steam_flow", "u"}) {
    const size_t c = reader_.Column(cols.at(role));
    if (c == plant::CsvTable::npos) throw std::runtime_error(plant::MissingColumnMessage(path, role, cols.at(role)));
    idx_[role] = c;
  }
  for (const char* role : {"r", "u_prev", "leak_true", "y_true"})
    if (const size_t c = reader_.Column(cols.at(role)); c != plant::CsvTable::npos) idx_[role] = c;
  Fill(2);
  if (ahead_.size() < 2)
    throw std::runtime_error(path + ": needs at least 2 data rows, has " + std::to_string(ahead_.size()));
}

double RecordReader::TimeOf(const plant::CsvRecord& r) {
  const size_t col = idx_.at("t");
  const std::string& cell = r.fields[col];
  auto bad = [&](const std::string& what) {
    return std::runtime_error(reader_.Where(r, col) + ": column '" + time_name_ + "': " + what + ": '" +
                              (cell.size() > 64 ? cell.substr(0, 64) + "..." : cell) + "'");
  };
  if (fmt_ == TimeFormat::kAuto) {
    std::string why;
    if (std::isfinite(ParseCell(cell)))
      fmt_ = TimeFormat::kSeconds;
    else if (ParseDateTimeNs(cell, TimeFormat::kIso, &why))
      fmt_ = TimeFormat::kIso;
    else if (cell.find('/') != std::string::npos)
      throw bad("a date with slashes is ambiguous (day or month first): name it with --time-format dmy or mdy");
    else
      throw bad("time is neither a number of seconds nor an ISO 8601 date and time (" + why + ")");
  }
  if (fmt_ == TimeFormat::kSeconds) {
    const double t = ParseCell(cell);
    if (std::isnan(t)) throw bad("time is not a finite number");
    return t;
  }
  std::string why;
  const std::optional<std::int64_t> ns = ParseDateTimeNs(cell, fmt_, &why);
  if (!ns) {
    const char* what = fmt_ == TimeFormat::kIso   ? "an ISO 8601 date and time"
                       : fmt_ == TimeFormat::kDmy ? "a DD/MM/YYYY date and time"
                                                  : "a MM/DD/YYYY date and time";
    throw bad(std::string("time is not ") + what + " (" + why + ")");
  }
  if (!t0_ns_) t0_ns_ = *ns;
  // A division (correctly rounded), not a product with 1e-9: 15 s after the
  // first row is 15.0 exactly, the double a numeric "15" reads as.
  return static_cast<double>(*ns - *t0_ns_) / 1e9;
}

bool RecordReader::ReadOne(RecordedRow& row) {
  if (end_ || !reader_.Next(rec_)) {
    end_ = true;
    return false;
  }
  auto cell = [&](const char* role) { return ParseCell(rec_.fields[idx_.at(role)]); };
  auto optional_cell = [&](const char* role) {
    return idx_.count(role) ? std::optional<double>(cell(role)) : std::nullopt;
  };
  row = RecordedRow{};
  row.line = rec_.line;
  row.t_s = TimeOf(rec_);
  row.m.y_c = cell("y");
  row.m.x2_c = cell("x2");
  row.m.t_in_c = cell("t_in");
  row.m.t_gt_c = cell("tgt");
  row.m.steam_flow_kg_s = cell("steam_flow");
  row.u_kg_s = cell("u");
  row.r_c = optional_cell("r");
  row.u_prev_kg_s = optional_cell("u_prev");
  row.leak_true_kg_s = optional_cell("leak_true");
  row.y_true_c = optional_cell("y_true");
  return true;
}

bool RecordReader::Fill(std::size_t n) {
  while (ahead_.size() < n) {
    RecordedRow row;
    if (!ReadOne(row)) return false;
    ahead_.push_back(std::move(row));
  }
  return true;
}

bool RecordReader::Next(RecordedRow& row) {
  if (!ahead_.empty()) {
    row = std::move(ahead_.front());
    ahead_.pop_front();
  } else if (!ReadOne(row)) {
    return false;
  }
  ++rows_;
  return true;
}

double RecordReader::NominalStep(double dt_s) {
  double dt = dt_s;
  if (dt <= 0.0) {
    Fill(kNominalStepRows);
    std::vector<double> diffs;
    for (size_t r = 1; r < ahead_.size(); ++r)
      if (ahead_[r].t_s > ahead_[r - 1].t_s) diffs.push_back(ahead_[r].t_s - ahead_[r - 1].t_s);
    if (diffs.empty())
      throw std::runtime_error(path() + ": time never increases in the first " + std::to_string(ahead_.size()) +
                               " rows (set the step with --dt)");
    std::nth_element(diffs.begin(), diffs.begin() + diffs.size() / 2, diffs.end());
    dt = diffs[diffs.size() / 2];
  }
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::runtime_error(path() + ": cannot determine a positive time step");
  return dt;
}

}  // namespace hrsg::supervisor
