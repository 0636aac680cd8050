#include "supervisor/log_reader.h"

#include <algorithm>
#include <charconv>
#include <cstring>
#include <map>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "supervisor/run_log.h"

namespace hrsg::supervisor {
namespace fs = std::filesystem;

std::uint64_t LogFileReport::LostInside() const {
  std::uint64_t n = 0;
  for (const auto& g : gaps) n += g.missing;
  return n;
}

const char* ToString(LogFileState s) {
  switch (s) {
    case LogFileState::kCommitted: return "committed";
    case LogFileState::kPartial: return "partial";
    case LogFileState::kFailed: return "FAILED";
  }
  return "unknown";
}

LogFileReport ReadLogFile(const fs::path& path, std::uint64_t after_seq) {
  LogFileReport rep;
  rep.path = path;
  const std::string fname = path.filename().string();
  if (fname.ends_with(".partial")) rep.state = LogFileState::kPartial;
  if (fname.ends_with(kFailedSuffix)) rep.state = LogFileState::kFailed;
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
    if (!have_prev && seq <= after_seq && rep.records == rep.overlap + 1) {
      // Repeated from the file before (the prefix of a failed write).
      ++rep.overlap;
      continue;
    }
    if (!have_prev) {
      rep.first_seq = seq;
      if (seq > after_seq + 1) rep.gaps.push_back({after_seq, seq - after_seq - 1});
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

std::size_t LogChainReport::failed_files() const {
  std::size_t n = 0;
  for (const auto& f : files) n += f.state == LogFileState::kFailed;
  return n;
}

std::size_t LogChainReport::rotated_files() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i + 1 < files.size(); ++i) n += files[i].state != LogFileState::kFailed;
  return n;
}

bool LogChainReport::ends_failed() const { return !files.empty() && files.back().state == LogFileState::kFailed; }

bool LogChainReport::Consistent() const {
  if (files.empty() || !gaps.empty() || !duplicates.empty() || repeated > 0 || !header_mismatch.empty()) return false;
  // Later records were lost: the chain ends in a failed file (no replacement
  // could take over), or log_issues.jsonl says a write error lost records.
  if (ends_failed() || records_lost > 0) return false;
  for (const auto& f : files) {
    if (!f.bad_lines.empty()) return false;
    // A replacement whose header write failed: kept as .failed, no header,
    // no record. It holds nothing to read; the chain goes on after it.
    if (f.header.empty() && !(f.state == LogFileState::kFailed && f.records == 0)) return false;
  }
  return true;
}

std::uint64_t LogChainReport::LostInside() const {
  std::uint64_t n = 0;
  for (const auto& g : gaps) n += g.missing;
  return n;
}

namespace {

/// The chain index of `filename` in the log `name` (0 for NAME itself, k for
/// LogSegmentPath(name, k)), ignoring a .partial or .failed suffix; -1 if it
/// is not a file of that log.
long SegmentIndex(const std::string& name, std::string filename) {
  if (filename.ends_with(".partial")) filename.resize(filename.size() - 8);
  else if (filename.ends_with(kFailedSuffix)) filename.resize(filename.size() - std::strlen(kFailedSuffix));
  if (filename == name) return 0;
  const fs::path n(name);
  const std::string stem = n.stem().string() + ".", ext = n.extension().string();
  if (filename.size() <= stem.size() + ext.size() || !filename.starts_with(stem) || !filename.ends_with(ext)) return -1;
  const std::string k = filename.substr(stem.size(), filename.size() - stem.size() - ext.size());
  if (k.empty() || k.size() > 9 || k.find_first_not_of("0123456789") != std::string::npos) return -1;
  const long v = std::stol(k);
  return v >= 1 ? v : -1;
}

}  // namespace

LogChainReport ReadLogChain(const fs::path& dir, const std::string& name) {
  LogChainReport c;
  c.name = name;
  std::error_code ec;
  // Every file of the log, by index. The writer leaves no missing index (a
  // failed open uses none up), but the reader does not rely on it: it reads
  // every index present, in order, so a hole (a folder from an older build)
  // never hides a later replacement; a missing record shows as a seq gap.
  std::map<long, std::vector<fs::path>> by_index;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code e2;
    if (!it->is_regular_file(e2)) continue;
    const long k = SegmentIndex(name, it->path().filename().string());
    if (k >= 0) by_index[k].push_back(it->path());
  }
  std::uint64_t last = 0;
  for (auto& [k, paths] : by_index) {
    // One file per index: NAME, else NAME.partial, else NAME.failed. More
    // than one means files of two runs: reported, the chain is inconsistent.
    const fs::path seg = LogSegmentPath(dir / name, static_cast<int>(k));
    fs::path p;
    for (const std::string suffix : {"", ".partial", kFailedSuffix}) {
      const fs::path cand = seg.string() + suffix;
      if (std::find(paths.begin(), paths.end(), cand) == paths.end()) continue;
      if (p.empty()) p = cand;
      else c.duplicates.push_back(cand.filename().string());
    }
    if (p.empty()) continue;
    LogFileReport f = ReadLogFile(p, last);
    // Only a failed write leaves records that the next file repeats.
    if (!c.files.empty() && c.files.back().state != LogFileState::kFailed) c.repeated += f.overlap;
    if (!f.header.empty()) {
      const auto first = std::find_if(c.files.begin(), c.files.end(), [](const auto& g) { return !g.header.empty(); });
      if (first != c.files.end() && first->header != f.header) c.header_mismatch.push_back(p.filename().string());
    }
    const std::uint64_t distinct = f.records - f.overlap;
    if (distinct > 0) {
      if (c.records == 0) c.first_seq = f.first_seq;
      c.last_seq = last = f.last_seq;
      c.records += distinct;
    }
    c.gaps.insert(c.gaps.end(), f.gaps.begin(), f.gaps.end());
    c.files.push_back(std::move(f));
  }
  // Records lost to write errors, as the writer counted them (log_issues.jsonl).
  if (std::ifstream is(dir / "log_issues.jsonl"); is)
    for (std::string l; std::getline(is, l);) {
      const nlohmann::json j = nlohmann::json::parse(l, nullptr, false);
      if (!j.is_object() || j.value("type", "") != "ERROR") continue;
      const auto file = j.find("file");
      if (file == j.end() || !file->is_string() || SegmentIndex(name, file->get<std::string>()) < 0) continue;
      const auto lost = j.find("records_lost");
      if (lost == j.end() || !lost->is_number_unsigned()) continue;
      const std::uint64_t n = lost->get<std::uint64_t>();
      if (n == 0) continue;
      c.records_lost += n;
      const auto first = j.find("first_lost_seq");
      if (first != j.end() && first->is_number_unsigned()) {
        const std::uint64_t s = first->get<std::uint64_t>();
        if (s > 0 && (c.first_lost_seq == 0 || s < c.first_lost_seq)) c.first_lost_seq = s;
      }
    }
  return c;
}

RunLogCheck CheckRunLogs(const fs::path& dir) {
  RunLogCheck c;
  c.dir = dir;
  std::error_code ec;
  bool any_partial = false;
  for (const char* name : {"timeseries.csv", "events.csv"}) {
    LogChainReport chain = ReadLogChain(dir, name);
    for (const auto& f : chain.files) any_partial = any_partial || f.state == LogFileState::kPartial;
    c.logs.push_back(std::move(chain));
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

namespace {

void FormatFile(std::ostringstream& os, const LogFileReport& f) {
  if (f.header.empty()) {
    os << "no complete header line";
  } else {
    os << f.records - f.overlap << " records";
    if (f.has_seq && f.records > f.overlap) os << " (seq " << f.first_seq << ".." << f.last_seq << ")";
    if (!f.has_seq) os << " (no seq column)";
    if (f.overlap > 0) os << " after " << f.overlap << " repeated from the failed file";
    os << ", " << f.gaps.size() << " gaps (" << f.LostInside() << " records missing)";
    os << ", " << f.bad_lines.size() << " bad lines";
  }
  if (f.truncated_tail) os << ", truncated final record at line " << f.tail_line << " (" << f.tail_bytes << " bytes)";
}

}  // namespace

bool IsRunFolder(const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(dir / "manifest.json", ec)) return true;
  for (const char* name : {"timeseries.csv", "timeseries.csv.partial"})
    if (fs::exists(dir / name, ec)) return true;
  return false;
}

namespace {

void CollectRunFolders(const fs::path& dir, std::vector<fs::path>& out) {
  if (IsRunFolder(dir)) {
    out.push_back(dir);
    return;
  }
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_directory(ec) && !e.is_symlink(ec)) CollectRunFolders(e.path(), out);
}

}  // namespace

std::vector<fs::path> RunFoldersIn(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  CollectRunFolders(dir, out);
  std::sort(out.begin(), out.end());
  return out;
}

std::string FormatRunLogCheck(const RunLogCheck& c) {
  std::ostringstream os;
  os << c.dir.string() << ": " << (c.complete ? "complete run" : "INCOMPLETE run (killed, failed or still running)")
     << "; manifest.json " << (c.manifest ? "ok" : "missing or invalid") << "\n";
  for (const auto& l : c.logs) {
    if (!l.exists()) {
      os << "  " << l.name << ": missing  [NOT CONSISTENT]\n";
      continue;
    }
    if (l.files.size() == 1) {
      const auto& f = l.files.front();
      os << "  " << f.path.filename().string() << ": ";
      FormatFile(os, f);
      if (f.state == LogFileState::kFailed) os << " (FAILED file, no replacement)";
    } else {
      os << "  " << l.name << ": " << l.records << " records in " << l.files.size() << " files (";
      if (l.rotated_files() > 0) os << l.rotated_files() << " rotated, ";
      os << l.failed_files() << " failed, replaced)";
      if (l.records > 0) os << " (seq " << l.first_seq << ".." << l.last_seq << ")";
      os << ", " << l.gaps.size() << " gaps (" << l.LostInside() << " records missing)";
    }
    os << (l.Consistent() ? "  [ok]" : "  [NOT CONSISTENT]");
    if (l.ends_failed()) os << "; ends in a failed file: later records lost (no replacement)";
    if (l.records_lost > 0)
      os << "; " << l.records_lost << " records lost to write errors"
         << (l.first_lost_seq > 0 ? " (first seq " + std::to_string(l.first_lost_seq) + ")" : std::string())
         << " per log_issues.jsonl";
    else if (l.ends_failed())
      os << "; count unknown (not in log_issues.jsonl)";
    os << "\n";
    if (l.repeated > 0)
      os << "    " << l.repeated << " records repeated at the start of a file after a complete one (duplicates)\n";
    for (const auto& h : l.header_mismatch)
      os << "    " << h << ": its header differs from the first file's (another run's?)\n";
    for (const auto& d : l.duplicates) os << "    " << d << ": a second file for one place of the chain (another run's?)\n";
    if (l.files.size() > 1)
      for (const auto& f : l.files) {
        os << "    " << f.path.filename().string() << " [" << ToString(f.state) << "]: ";
        FormatFile(os, f);
        os << "\n";
      }
    for (const auto& g : l.gaps) os << "    gap after seq " << g.after_seq << ": " << g.missing << " missing\n";
    for (const auto& f : l.files)
      for (std::size_t i = 0; i < f.bad_lines.size() && i < 10; ++i)
        os << "    " << f.path.filename().string() << ": bad record at line " << f.bad_lines[i] << "\n";
  }
  for (const auto& i : c.issues) os << "  log issue: " << i << "\n";
  return os.str();
}

}  // namespace hrsg::supervisor
