#include "supervisor/log_reader.h"

#include <charconv>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace hrsg::supervisor {
namespace fs = std::filesystem;

std::uint64_t LogFileReport::LostInside() const {
  std::uint64_t n = 0;
  for (const auto& g : gaps) n += g.missing;
  return n;
}

LogFileReport ReadLogFile(const fs::path& path) {
  LogFileReport rep;
  rep.path = path;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return rep;
  rep.exists = true;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open file");
  std::ostringstream os;
  os << in.rdbuf();
  const std::string s = os.str();

  std::size_t pos = 0, line = 1;
  bool have_prev = false;
  std::uint64_t prev = 0;
  while (pos < s.size()) {
    // One record: fields, honouring quotes; complete only if it ends with '\n'.
    const std::size_t start = pos, start_line = line;
    std::vector<std::string> fields(1);
    bool quoted = false, complete = false;
    while (pos < s.size()) {
      const char c = s[pos++];
      if (quoted) {
        if (c == '"') {
          if (pos < s.size() && s[pos] == '"') {
            fields.back() += '"';
            ++pos;
          } else {
            quoted = false;
          }
        } else {
          if (c == '\n') ++line;
          fields.back() += c;
        }
      } else if (c == '"') {
        quoted = true;
      } else if (c == ',') {
        fields.emplace_back();
      } else if (c == '\n') {
        ++line;
        complete = true;
        break;
      } else if (c != '\r') {
        fields.back() += c;
      }
    }
    if (!complete) {
      rep.truncated_tail = true;
      rep.tail_bytes = s.size() - start;
      rep.tail_line = start_line;
      break;
    }
    if (rep.header.empty()) {
      rep.header = fields;
      rep.has_seq = !fields.empty() && fields[0] == "seq";
      continue;
    }
    if (fields.size() != rep.header.size()) {
      rep.bad_lines.push_back(start_line);
      continue;
    }
    ++rep.records;
    if (!rep.has_seq) continue;
    std::uint64_t seq = 0;
    const std::string& f = fields[0];
    const auto [p, e] = std::from_chars(f.data(), f.data() + f.size(), seq);
    if (e != std::errc() || p != f.data() + f.size()) {
      rep.bad_lines.push_back(start_line);
      continue;
    }
    if (!have_prev) {
      rep.first_seq = seq;
      if (seq > 1) rep.gaps.push_back({0, seq - 1});
    } else if (seq != prev + 1) {
      if (seq > prev + 1) rep.gaps.push_back({prev, seq - prev - 1});
      else rep.bad_lines.push_back(start_line);  // repeated or backwards
    }
    have_prev = true;
    prev = seq;
    rep.last_seq = seq;
  }
  return rep;
}

RunLogCheck CheckRunLogs(const fs::path& dir) {
  RunLogCheck c;
  c.dir = dir;
  std::error_code ec;
  bool any_partial = false;
  for (const char* name : {"timeseries.csv", "events.csv"}) {
    const fs::path final_path = dir / name;
    const fs::path partial = dir / (std::string(name) + ".partial");
    if (fs::exists(final_path, ec)) {
      c.files.push_back(ReadLogFile(final_path));
    } else if (fs::exists(partial, ec)) {
      any_partial = true;
      c.files.push_back(ReadLogFile(partial));
    } else {
      LogFileReport missing;
      missing.path = final_path;
      c.files.push_back(missing);
    }
  }
  c.complete = fs::exists(dir / "kpis.json", ec) && !any_partial;
  if (std::ifstream m(dir / "manifest.json", std::ios::binary); m) {
    std::ostringstream os;
    os << m.rdbuf();
    c.manifest = nlohmann::json::accept(os.str());
  }
  if (std::ifstream is(dir / "log_issues.jsonl"); is)
    for (std::string l; std::getline(is, l);)
      if (!l.empty()) c.issues.push_back(l);
  return c;
}

std::string FormatRunLogCheck(const RunLogCheck& c) {
  std::ostringstream os;
  os << c.dir.string() << ": " << (c.complete ? "complete run" : "INCOMPLETE run (killed, failed or still running)")
     << "; manifest.json " << (c.manifest ? "ok" : "missing or invalid") << "\n";
  for (const auto& f : c.files) {
    os << "  " << f.path.filename().string() << ": ";
    if (!f.exists) {
      os << "missing\n";
      continue;
    }
    if (f.header.empty()) {
      os << "no complete header line";
    } else {
      os << f.records << " records";
      if (f.has_seq && f.records > 0) os << " (seq " << f.first_seq << ".." << f.last_seq << ")";
      if (!f.has_seq) os << " (no seq column)";
      os << ", " << f.gaps.size() << " gaps (" << f.LostInside() << " records missing)";
      os << ", " << f.bad_lines.size() << " bad lines";
    }
    if (f.truncated_tail) os << ", truncated final record at line " << f.tail_line << " (" << f.tail_bytes << " bytes)";
    os << (f.Consistent() ? "  [ok]" : "  [NOT CONSISTENT]") << "\n";
    for (const auto& g : f.gaps) os << "    gap after seq " << g.after_seq << ": " << g.missing << " missing\n";
    for (std::size_t i = 0; i < f.bad_lines.size() && i < 10; ++i)
      os << "    bad record at line " << f.bad_lines[i] << "\n";
  }
  for (const auto& i : c.issues) os << "  log issue: " << i << "\n";
  return os.str();
}

}  // namespace hrsg::supervisor
