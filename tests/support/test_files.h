#pragma once
/// @file File helpers shared by the comparison and sweep tests: a fresh
/// per-process scratch folder and a whole-file read.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace hrsg::supervisor::test_files {

/// TMP/<prefix>_<pid>/<leaf>, removed if it exists (not created).
inline std::filesystem::path FreshTestDir(const std::string& prefix, const std::string& leaf) {
  const auto d = std::filesystem::temp_directory_path() / (prefix + "_" + std::to_string(::getpid())) / leaf;
  std::filesystem::remove_all(d);
  return d;
}

/// The file's bytes ("" if it cannot be read).
inline std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

}  // namespace hrsg::supervisor::test_files
