#pragma once
/// @file The tests' one file reader and scratch folders (hrsg::test_support):
/// a whole file as bytes, as lines, as CSV rows; a fresh per-process folder
/// under the system's temporary directory.

#include <filesystem>
#include <string>
#include <vector>

namespace hrsg::test_support {

/// The file's bytes, unchanged ("" if it cannot be read).
std::string Slurp(const std::filesystem::path& path);

/// The file's lines without their '\n' (a last line without one is kept; a
/// '\r' before the '\n' is kept too: the logs' bytes are compared as they are).
/// Empty if the file cannot be read.
std::vector<std::string> ReadLines(const std::filesystem::path& path);

/// Writes `bytes` to `path` (binary, truncating), creating its parent folders.
/// @throws std::runtime_error if the file cannot be written.
void WriteFile(const std::filesystem::path& path, const std::string& bytes);

/// One CSV record split into its fields (RFC 4180: a field in double quotes
/// may hold commas and "" for a quote; the quotes are removed). A trailing
/// comma gives a trailing empty field; "" gives one empty field.
std::vector<std::string> SplitCsvLine(const std::string& line);

/// A CSV file: the first line as the header, every further line a row (one
/// record per line: the project's logs never put a line break in a field).
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  /// Index of the column `name`, -1 if there is none.
  int Col(const std::string& name) const;
  /// The column's cells. @throws std::out_of_range if there is no such column
  /// or a row is too short.
  std::vector<std::string> Column(const std::string& name) const;
  /// The column's cells read as numbers (strtod: "nan", "inf" as C reads them).
  std::vector<double> Numbers(const std::string& name) const;
};

/// Reads `path` as CSV (empty header and rows if it cannot be read). Empty
/// lines are skipped.
Csv ReadCsv(const std::filesystem::path& path);

/// TMP/<prefix>_<pid>/<leaf>, removed if it exists and not created (the code
/// under test usually creates it). Per process, so parallel ctest runs of
/// different tests do not share one.
std::filesystem::path FreshTestDir(const std::string& prefix, const std::string& leaf);

/// A scratch folder that exists for the object's lifetime: TMP/<prefix>_<pid>
/// [/<leaf>], emptied and created on construction, removed on destruction
/// (unless HRSG_KEEP_TEST_DIRS is set, for a look after a failure).
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& prefix, const std::string& leaf = "");
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::filesystem::path& p) const { return path_ / p; }

 private:
  std::filesystem::path path_;
};

}  // namespace hrsg::test_support
