#include "tests/support/files.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace hrsg::test_support {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

std::vector<std::string> ReadLines(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

void WriteFile(const fs::path& path, const std::string& bytes) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
  out.close();
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cell += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.push_back(cell);
      cell.clear();
    } else {
      cell += c;
    }
  }
  cells.push_back(cell);
  return cells;
}

int Csv::Col(const std::string& name) const {
  const auto it = std::find(header.begin(), header.end(), name);
  return it == header.end() ? -1 : static_cast<int>(it - header.begin());
}

std::vector<std::string> Csv::Column(const std::string& name) const {
  const int c = Col(name);
  if (c < 0) throw std::out_of_range("no CSV column '" + name + "'");
  std::vector<std::string> v;
  v.reserve(rows.size());
  for (const auto& r : rows) v.push_back(r.at(static_cast<size_t>(c)));
  return v;
}

std::vector<double> Csv::Numbers(const std::string& name) const {
  std::vector<double> v;
  for (const auto& s : Column(name)) v.push_back(std::strtod(s.c_str(), nullptr));
  return v;
}

Csv ReadCsv(const fs::path& path) {
  Csv csv;
  bool first = true;
  for (const auto& l : ReadLines(path)) {
    if (l.empty()) continue;
    if (first) csv.header = SplitCsvLine(l);
    else csv.rows.push_back(SplitCsvLine(l));
    first = false;
  }
  return csv;
}

fs::path FreshTestDir(const std::string& prefix, const std::string& leaf) {
  const fs::path d = fs::temp_directory_path() / (prefix + "_" + std::to_string(::getpid())) / leaf;
  fs::remove_all(d);
  return d;
}

ScratchDir::ScratchDir(const std::string& prefix, const std::string& leaf) {
  path_ = fs::temp_directory_path() / (prefix + "_" + std::to_string(::getpid()));
  if (!leaf.empty()) path_ /= leaf;
  fs::remove_all(path_);
  fs::create_directories(path_);
}

ScratchDir::~ScratchDir() {
  if (std::getenv("HRSG_KEEP_TEST_DIRS")) return;
  std::error_code ec;
  fs::remove_all(path_, ec);
}

}  // namespace hrsg::test_support
