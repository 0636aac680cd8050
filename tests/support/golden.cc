#include "tests/support/golden.h"

#include <cstdlib>
#include <sstream>
#include <string_view>
#include <vector>

#include "tests/support/files.h"

namespace hrsg::test_support {

namespace fs = std::filesystem;

bool UpdateGoldenRequested() {
  const char* v = std::getenv("HRSG_UPDATE_GOLDEN");
  return v && *v && std::string_view(v) != "0";
}

namespace {

std::vector<std::string> Lines(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  for (std::string l; std::getline(is, l);) out.push_back(l);
  return out;
}

}  // namespace

std::string FirstDifference(const std::string& expected, const std::string& actual) {
  if (expected == actual) return {};
  const auto e = Lines(expected), a = Lines(actual);
  size_t i = 0;
  while (i < e.size() && i < a.size() && e[i] == a[i]) ++i;
  std::ostringstream os;
  os << "first difference at line " << (i + 1) << " (of " << e.size() << " expected, " << a.size()
     << " actual lines):\n  expected: " << (i < e.size() ? e[i] : "<end of file>")
     << "\n    actual: " << (i < a.size() ? a[i] : "<end of file>");
  if (i == e.size() && i == a.size()) os << "\n  (the lines agree; the files differ in a final line feed)";
  return os.str();
}

GoldenCheck CheckGolden(const fs::path& path, const std::string& actual) {
  GoldenCheck c;
  if (UpdateGoldenRequested()) {
    WriteFile(path, actual);
    c.ok = true;
    c.rewritten = true;
    c.message = "HRSG_UPDATE_GOLDEN: rewrote " + path.string() + " (" + std::to_string(actual.size()) +
                " bytes); state the reason for the change in the commit message";
    return c;
  }
  if (!fs::exists(path)) {
    c.message = "golden file " + path.string() + " is missing; create it with HRSG_UPDATE_GOLDEN=1 (tests/data/golden/README.md)";
    return c;
  }
  const std::string expected = Slurp(path);
  if (expected == actual) {
    c.ok = true;
    return c;
  }
  c.message = path.string() + " differs from this build's output; " + FirstDifference(expected, actual) +
              "\nIf the change is intended, rerun with HRSG_UPDATE_GOLDEN=1 and state the reason in the commit message "
              "(tests/data/golden/README.md).";
  return c;
}

}  // namespace hrsg::test_support
