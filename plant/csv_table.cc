#include "plant/csv_table.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace hrsg::plant {
namespace {

bool Blank(char c) { return c == ' ' || c == '\t'; }

std::string_view TrimBlanks(std::string_view s) {
  while (!s.empty() && Blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && Blank(s.back())) s.remove_suffix(1);
  return s;
}

std::string Loc(const std::string& source, std::size_t line, std::size_t col) {
  std::string s = source;
  s += ':';
  s += std::to_string(line);
  s += ':';
  s += std::to_string(col);
  s += ": ";
  return s;
}

/// One record of the file: its fields (unquoted), where each starts, and the
/// line it starts on.
struct Record {
  std::vector<std::string> fields;
  std::vector<std::uint32_t> columns;
  std::vector<std::uint32_t> line_delta;  ///< per field, lines after `line` (empty: all on it)
  std::size_t line{0};
  bool blank{false};  ///< a single unquoted field of blanks only
};

/// RFC 4180 scanner over the whole text (quoted fields may contain newlines).
class Scanner {
 public:
  Scanner(std::string_view text, const std::string& source) : s_(text), source_(source) {
    if (s_.substr(0, 3) == "\xEF\xBB\xBF") {
      pos_ = 3;
      line_start_ = 3;
    }
  }

  bool Done() const { return pos_ >= s_.size(); }

  /// Reads the next record. Precondition: !Done().
  Record Next() {
    Record r;
    r.line = line_;
    bool any_quoted = false;
    while (true) {
      const std::uint32_t col = static_cast<std::uint32_t>(pos_ - line_start_ + 1);
      const std::size_t field_line = line_;
      std::string field;
      if (pos_ < s_.size() && s_[pos_] == '"') {
        any_quoted = true;
        const std::size_t open_line = line_;
        ++pos_;
        while (true) {
          if (pos_ >= s_.size())
            throw std::runtime_error(Loc(source_, open_line, col) + "quoted field is not closed before the end of the file");
          const char c = s_[pos_];
          if (c == '"') {
            if (pos_ + 1 < s_.size() && s_[pos_ + 1] == '"') {
              field += '"';
              pos_ += 2;
              continue;
            }
            ++pos_;
            break;
          }
          field += c;
          ++pos_;
          if (c == '\n') {
            ++line_;
            line_start_ = pos_;
          }
        }
        if (pos_ < s_.size() && s_[pos_] != ',' && s_[pos_] != '\n' && !(s_[pos_] == '\r' && Crlf()))
          throw std::runtime_error(Loc(source_, line_, pos_ - line_start_ + 1) +
                                   "text after the closing quote of a quoted field");
      } else {
        while (pos_ < s_.size() && s_[pos_] != ',' && s_[pos_] != '\n') {
          const char c = s_[pos_];
          if (c == '\r') {
            if (Crlf()) break;
            throw std::runtime_error(Loc(source_, line_, pos_ - line_start_ + 1) +
                                     "carriage return not followed by a line feed");
          }
          if (c == '"')
            throw std::runtime_error(Loc(source_, line_, pos_ - line_start_ + 1) +
                                     "quote inside an unquoted field (quote the whole field, \"\" for a quote)");
          field += c;
          ++pos_;
        }
      }
      if (field_line != r.line && r.line_delta.empty()) r.line_delta.assign(r.fields.size(), 0);
      if (!r.line_delta.empty()) r.line_delta.push_back(static_cast<std::uint32_t>(field_line - r.line));
      r.fields.push_back(std::move(field));
      r.columns.push_back(col);
      if (pos_ < s_.size() && s_[pos_] == ',') {
        ++pos_;
        continue;
      }
      // End of record: CRLF, LF or the end of the file.
      if (pos_ < s_.size() && s_[pos_] == '\r') ++pos_;
      if (pos_ < s_.size() && s_[pos_] == '\n') {
        ++pos_;
        ++line_;
        line_start_ = pos_;
      }
      break;
    }
    r.blank = !any_quoted && r.fields.size() == 1 && TrimBlanks(r.fields[0]).empty();
    return r;
  }

 private:
  bool Crlf() const { return pos_ + 1 < s_.size() && s_[pos_ + 1] == '\n'; }
  std::string_view s_;
  const std::string& source_;
  std::size_t pos_{0}, line_start_{0}, line_{1};
};

}  // namespace

NumericToken ParseNumericToken(std::string_view text) {
  std::string_view t = TrimBlanks(text);
  if (t.empty()) return {std::nullopt, "empty cell"};
  if (t.front() == '+') {
    t.remove_prefix(1);
    if (t.empty() || !(std::isdigit(static_cast<unsigned char>(t.front())) || t.front() == '.'))
      return {std::nullopt, "not a number"};
  }
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec == std::errc::result_out_of_range) return {std::nullopt, "out of range for a double"};
  if (ec != std::errc() || ptr != t.data() + t.size()) return {std::nullopt, "not a number"};
  if (!std::isfinite(v)) return {std::nullopt, "non-finite value (NaN or infinity)"};
  return {v, {}};
}

CsvTable CsvTable::Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path + ": read error");
  return Parse(buf.str(), path);
}

CsvTable CsvTable::Parse(std::string_view text, const std::string& source) {
  CsvTable t;
  t.path_ = source;
  Scanner sc(text, source);
  Record header;
  bool have_header = false;
  while (!sc.Done()) {
    header = sc.Next();
    if (!header.blank) {
      have_header = true;
      break;
    }
  }
  if (!have_header) throw std::runtime_error(source + ":1:1: empty file (no header row)");
  for (std::size_t i = 0; i < header.fields.size(); ++i) {
    t.names_.emplace_back(TrimBlanks(header.fields[i]));
    if (t.names_[i].empty())
      throw std::runtime_error(Loc(source, header.line, header.columns[i]) + "header field " + std::to_string(i + 1) +
                               " is empty");
    for (std::size_t j = 0; j < i; ++j)
      if (t.names_[j] == t.names_[i])
        throw std::runtime_error(Loc(source, header.line, header.columns[i]) + "duplicate column '" + t.names_[i] +
                                 "' (also field " + std::to_string(j + 1) + ")");
  }
  while (!sc.Done()) {
    Record r = sc.Next();
    if (r.blank) continue;
    if (r.fields.size() != t.names_.size()) {
      const std::size_t at = std::min(r.fields.size(), t.names_.size());
      const std::size_t col = at < r.columns.size() ? r.columns[at] : r.columns.back();
      throw std::runtime_error(Loc(source, r.line, col) + "row has " + std::to_string(r.fields.size()) +
                               " fields, header has " + std::to_string(t.names_.size()));
    }
    t.cells_.push_back(std::move(r.fields));
    t.columns_.push_back(std::move(r.columns));
    t.line_delta_.push_back(std::move(r.line_delta));
    t.lines_.push_back(r.line);
  }
  return t;
}

bool CsvTable::Has(const std::string& name) const { return Column(name) != npos; }

std::size_t CsvTable::Column(const std::string& name) const {
  for (std::size_t i = 0; i < names_.size(); ++i)
    if (names_[i] == name) return i;
  return npos;
}

std::string CsvTable::Where(std::size_t row, std::size_t col) const {
  const std::size_t line = lines_[row] + (line_delta_[row].empty() ? 0 : line_delta_[row][col]);
  std::string s = Loc(path_, line, columns_[row][col]);
  s.resize(s.size() - 2);  // without the trailing ": "
  return s;
}

std::vector<double> CsvTable::Numeric(const std::string& name) const {
  const std::size_t col = Column(name);
  if (col == npos) {
    std::string have;
    for (const auto& n : names_) {
      if (!have.empty()) have += ", ";
      have += n;
    }
    throw std::runtime_error(path_ + ": missing column '" + name + "' (columns: " + have + ")");
  }
  std::vector<double> out(cells_.size());
  for (std::size_t r = 0; r < cells_.size(); ++r) {
    const NumericToken tok = ParseNumericToken(cells_[r][col]);
    if (!tok.value) {
      const std::string& raw = cells_[r][col];
      const std::string text = raw.size() > 64 ? raw.substr(0, 64) + "..." : raw;
      std::string msg = Where(r, col);
      msg += ": column '";
      msg += name;
      msg += "': ";
      if (tok.reason.rfind("empty", 0) == 0) {
        msg += "empty cell";
      } else if (tok.reason.rfind("non-finite", 0) == 0) {
        msg += "non-finite value '" + text + "' (NaN or inf)";
      } else {
        msg += "'" + text + "' is " + tok.reason;
      }
      throw std::runtime_error(msg);
    }
    out[r] = *tok.value;
  }
  return out;
}

void CsvTable::WriteNumeric(const std::string& path, const std::vector<std::string>& names,
                            const std::vector<std::vector<double>>& columns) {
  if (names.size() != columns.size()) throw std::runtime_error(path + ": names and columns differ in count");
  const std::size_t n = columns.empty() ? 0 : columns[0].size();
  for (const auto& c : columns)
    if (c.size() != n) throw std::runtime_error(path + ": columns differ in length");
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot write file");
  for (std::size_t i = 0; i < names.size(); ++i) out << (i ? "," : "") << names[i];
  out << "\n";
  char buf[32];
  for (std::size_t r = 0; r < n; ++r) {
    for (std::size_t i = 0; i < columns.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%.17g", columns[i][r]);
      out << (i ? "," : "") << buf;
    }
    out << "\n";
  }
  if (!out) throw std::runtime_error(path + ": write failed");
}

}  // namespace hrsg::plant
