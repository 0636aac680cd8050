#pragma once
/// @file Golden traces (tests/data/golden/README.md): a test's output compared
/// byte for byte with a committed file; HRSG_UPDATE_GOLDEN=1 rewrites the
/// file instead (and says so), for a change whose reason the commit states.

#include <filesystem>
#include <string>

namespace hrsg::test_support {

/// True if HRSG_UPDATE_GOLDEN is set to a value other than "" or "0".
bool UpdateGoldenRequested();

/// Where the first difference of two texts is, as
///   "first difference at line N (of E expected, A actual lines):\n
///    expected: <line>\n   actual: <line>"
/// ("<end of file>" for a line one side lacks); "" if they are equal.
std::string FirstDifference(const std::string& expected, const std::string& actual);

struct GoldenCheck {
  bool ok{false};         ///< equal, or rewritten on request
  bool rewritten{false};  ///< HRSG_UPDATE_GOLDEN=1 rewrote the file
  std::string message;    ///< what happened: the first difference, or the file rewritten
};

/// Compares `actual` with the golden file `path`, or rewrites it on request.
/// A missing file is a failure naming how to create it.
GoldenCheck CheckGolden(const std::filesystem::path& path, const std::string& actual);

}  // namespace hrsg::test_support
