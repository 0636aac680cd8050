#include "plant/csv_table.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <istream>
#include <memory>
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

/// RFC 4180 scanner over a stream, buffered: it holds the record being read
/// (and at most one read-ahead block), never the whole text, so its memory
/// is bounded by the longest record whatever the file's length. Quoted
/// fields may contain newlines.
class Scanner {
 public:
  /// Reads from `in` (nullptr: only `text`); `text` is what comes first.
  Scanner(std::istream* in, std::string text, const std::string& source)
      : in_(in), buf_(std::move(text)), source_(source) {
    if (Avail(2) && std::string_view(buf_).substr(0, 3) == "\xEF\xBB\xBF") {
      pos_ = 3;
      line_start_ = 3;
    }
  }

  bool Done() { return !Avail(pos_); }
  bool Bad() const { return in_ != nullptr && in_->bad(); }

  /// Reads the next record into `r`, reusing its storage. Precondition: !Done().
  void Next(CsvRecord& r) {
    Compact();
    r.line = line_;
    r.line_delta.clear();
    std::size_t n = 0;
    bool any_quoted = false;
    while (true) {
      const std::uint32_t col = static_cast<std::uint32_t>(pos_ - line_start_ + 1);
      const std::size_t field_line = line_;
      if (n == r.fields.size()) r.fields.emplace_back();
      if (n == r.columns.size()) r.columns.push_back(0);
      std::string& field = r.fields[n];
      field.clear();
      if (Avail(pos_) && buf_[pos_] == '"') {
        any_quoted = true;
        const std::size_t open_line = line_;
        ++pos_;
        while (true) {
          if (!Avail(pos_))
            throw std::runtime_error(Loc(source_, open_line, col) + "quoted field is not closed before the end of the file");
          const char c = buf_[pos_];
          if (c == '"') {
            if (Avail(pos_ + 1) && buf_[pos_ + 1] == '"') {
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
        if (Avail(pos_) && buf_[pos_] != ',' && buf_[pos_] != '\n' && !(buf_[pos_] == '\r' && Crlf()))
          throw std::runtime_error(Loc(source_, line_, pos_ - line_start_ + 1) +
                                   "text after the closing quote of a quoted field");
      } else {
        // The field's bytes up to a special one are appended at once (a
        // byte at a time was most of the cost of a wide row).
        while (true) {
          const std::size_t start = pos_;
          while (pos_ < buf_.size()) {
            const char c = buf_[pos_];
            if (c == ',' || c == '\n' || c == '\r' || c == '"') break;
            ++pos_;
          }
          field.append(buf_, start, pos_ - start);
          if (!Avail(pos_)) break;  // the end of the file
          const char c = buf_[pos_];
          if (c == ',' || c == '\n') break;
          if (c == '\r') {
            if (Crlf()) break;
            throw std::runtime_error(Loc(source_, line_, pos_ - line_start_ + 1) +
                                     "carriage return not followed by a line feed");
          }
          if (c == '"')
            throw std::runtime_error(Loc(source_, line_, pos_ - line_start_ + 1) +
                                     "quote inside an unquoted field (quote the whole field, \"\" for a quote)");
          // An ordinary byte: the buffer ended inside the field and more of
          // the stream was read; go on.
        }
      }
      if (field_line != r.line && r.line_delta.empty()) r.line_delta.assign(n, 0);
      if (!r.line_delta.empty()) r.line_delta.push_back(static_cast<std::uint32_t>(field_line - r.line));
      r.columns[n] = col;
      ++n;
      if (Avail(pos_) && buf_[pos_] == ',') {
        ++pos_;
        continue;
      }
      // End of record: CRLF, LF or the end of the file.
      if (Avail(pos_) && buf_[pos_] == '\r') ++pos_;
      if (Avail(pos_) && buf_[pos_] == '\n') {
        ++pos_;
        ++line_;
        line_start_ = pos_;
      }
      break;
    }
    r.fields.resize(n);
    r.columns.resize(n);
    r.blank = !any_quoted && n == 1 && TrimBlanks(r.fields[0]).empty();
  }

 private:
  /// True if byte `i` of the buffer exists, reading more of the stream if needed.
  bool Avail(std::size_t i) { return i < buf_.size() || Fill(i); }
  bool Fill(std::size_t i) {
    while (i >= buf_.size() && in_ != nullptr && *in_) {
      const std::size_t old = buf_.size();
      buf_.resize(old + kBlock);
      in_->read(buf_.data() + old, static_cast<std::streamsize>(kBlock));
      buf_.resize(old + static_cast<std::size_t>(in_->gcount()));
    }
    return i < buf_.size();
  }
  /// Drops what the records before have consumed (positions are kept
  /// relative to the buffer, so columns stay right).
  /// Only with a stream: a whole text given at once (Parse) is not moved
  /// (moving its rest at every block would be quadratic in its length).
  void Compact() {
    if (in_ == nullptr) return;
    const std::size_t drop = std::min(pos_, line_start_);
    if (drop < kBlock) return;  // not worth a move yet
    buf_.erase(0, drop);
    pos_ -= drop;
    line_start_ -= drop;
  }
  bool Crlf() { return Avail(pos_ + 1) && buf_[pos_ + 1] == '\n'; }

  /// Bytes read from the stream at a time (64 KiB: a few pages, far below a
  /// record of a wide export).
  static constexpr std::size_t kBlock = 1 << 16;
  std::istream* in_;
  std::string buf_;
  std::string source_;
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

std::string MissingColumnMessage(const std::string& source, const std::string& role, const std::string& name) {
  return source + ": missing column '" + name + "' (role " + role + "; map it with --column " + role + "=NAME)";
}

struct CsvReader::Impl {
  std::unique_ptr<std::istream> owned;
  Scanner scanner;
  Impl(std::unique_ptr<std::istream> o, std::istream* in, std::string text, const std::string& source)
      : owned(std::move(o)), scanner(owned ? owned.get() : in, std::move(text), source) {}
};

CsvReader::CsvReader(std::unique_ptr<std::istream> owned, std::istream* in, std::string text, std::string source)
    : source_(std::move(source)) {
  impl_ = std::make_unique<Impl>(std::move(owned), in, std::move(text), source_);
  ReadHeader();
}

CsvReader::CsvReader(std::istream& in, std::string source) : CsvReader(nullptr, &in, {}, std::move(source)) {}

CsvReader::~CsvReader() = default;
CsvReader::CsvReader(CsvReader&&) noexcept = default;

CsvReader CsvReader::Open(const std::string& path) {
  auto in = std::make_unique<std::ifstream>(path, std::ios::binary);
  if (!*in) throw std::runtime_error(path + ": cannot open file");
  return CsvReader(std::move(in), nullptr, {}, path);
}

CsvReader CsvReader::FromText(std::string_view text, const std::string& source) {
  return CsvReader(nullptr, nullptr, std::string(text), source);
}

void CsvReader::ReadHeader() {
  Scanner& sc = impl_->scanner;
  CsvRecord header;
  bool have_header = false;
  while (!sc.Done()) {
    sc.Next(header);
    if (!header.blank) {
      have_header = true;
      break;
    }
  }
  if (sc.Bad()) throw std::runtime_error(source_ + ": read error");
  if (!have_header) throw std::runtime_error(source_ + ":1:1: empty file (no header row)");
  // A hash of the names, not a scan of the ones before: a header of 200,000
  // columns is checked in linear time (a pairwise check took seconds).
  index_.reserve(header.fields.size());
  for (std::size_t i = 0; i < header.fields.size(); ++i) {
    names_.emplace_back(TrimBlanks(header.fields[i]));
    if (names_[i].empty())
      throw std::runtime_error(Loc(source_, header.line, header.columns[i]) + "header field " + std::to_string(i + 1) +
                               " is empty");
    const auto [it, fresh] = index_.emplace(names_[i], i);
    if (!fresh)
      throw std::runtime_error(Loc(source_, header.line, header.columns[i]) + "duplicate column '" + names_[i] +
                               "' (also field " + std::to_string(it->second + 1) + ")");
  }
}

std::size_t CsvReader::Column(const std::string& name) const {
  const auto it = index_.find(name);
  return it == index_.end() ? CsvTable::npos : it->second;
}

bool CsvReader::Next(CsvRecord& r) {
  Scanner& sc = impl_->scanner;
  while (!sc.Done()) {
    sc.Next(r);
    if (r.blank) continue;
    if (r.fields.size() != names_.size()) {
      const std::size_t at = std::min(r.fields.size(), names_.size());
      const std::size_t col = at < r.columns.size() ? r.columns[at] : r.columns.back();
      throw std::runtime_error(Loc(source_, r.line, col) + "row has " + std::to_string(r.fields.size()) +
                               " fields, header has " + std::to_string(names_.size()));
    }
    return true;
  }
  if (sc.Bad()) throw std::runtime_error(source_ + ": read error");
  return false;
}

std::string CsvReader::Where(const CsvRecord& r, std::size_t col) const {
  const std::size_t line = r.line + (r.line_delta.empty() ? 0 : r.line_delta[col]);
  std::string s = Loc(source_, line, r.columns[col]);
  s.resize(s.size() - 2);  // without the trailing ": "
  return s;
}

CsvTable CsvTable::FromReader(CsvReader& reader) {
  CsvTable t;
  t.path_ = reader.source();
  t.names_ = reader.names();
  t.index_ = reader.index_;
  CsvRecord r;
  while (reader.Next(r)) {
    t.cells_.push_back(std::move(r.fields));
    t.columns_.push_back(std::move(r.columns));
    t.line_delta_.push_back(std::move(r.line_delta));
    t.lines_.push_back(r.line);
    r = CsvRecord{};
  }
  return t;
}

CsvTable CsvTable::Read(const std::string& path) {
  CsvReader reader = CsvReader::Open(path);
  return FromReader(reader);
}

CsvTable CsvTable::Parse(std::string_view text, const std::string& source) {
  CsvReader reader = CsvReader::FromText(text, source);
  return FromReader(reader);
}

bool CsvTable::Has(const std::string& name) const { return Column(name) != npos; }

std::size_t CsvTable::Column(const std::string& name) const {
  const auto it = index_.find(name);
  return it == index_.end() ? npos : it->second;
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
