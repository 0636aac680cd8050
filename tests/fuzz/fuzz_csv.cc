// libFuzzer target (T10): the CSV reader on arbitrary bytes. Pass: the text is
// read into a rectangular table, or refused with a message that starts with
// FILE:LINE:COLUMN; every numeric column either parses to finite numbers or is
// refused the same way; no crash, no sanitizer report.
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <string>
#include <string_view>

#include "plant/csv_table.h"
#include "tests/fuzz/fuzz_target.h"

namespace {

/// True if `what` starts with "SOURCE:LINE:COLUMN: ".
bool HasLocation(const std::string& what, const std::string& source) {
  if (what.rfind(source + ":", 0) != 0) return false;
  std::size_t i = source.size() + 1;
  for (int part = 0; part < 2; ++part) {
    const std::size_t start = i;
    while (i < what.size() && std::isdigit(static_cast<unsigned char>(what[i]))) ++i;
    if (i == start || i >= what.size() || what[i] != ':') return false;
    ++i;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string source = "fuzz.csv";
  hrsg::plant::CsvTable t;
  try {
    t = hrsg::plant::CsvTable::Parse(text, source);
  } catch (const std::runtime_error& e) {
    HRSG_FUZZ_CHECK(HasLocation(e.what(), source), e.what());
    return 0;
  }
  HRSG_FUZZ_CHECK(!t.names().empty(), "a table has a header");
  for (std::size_t r = 0; r < t.rows(); ++r) {
    HRSG_FUZZ_CHECK(t.FileLine(r) >= 1, "lines are 1-based");
    for (std::size_t c = 0; c < t.names().size(); ++c) HRSG_FUZZ_CHECK(t.FileColumn(r, c) >= 1, "columns are 1-based");
  }
  for (const auto& name : t.names()) {
    HRSG_FUZZ_CHECK(t.Column(name) != hrsg::plant::CsvTable::npos, "every header name is found");
    try {
      for (double v : t.Numeric(name)) HRSG_FUZZ_CHECK(std::isfinite(v), "numeric cells are finite");
    } catch (const std::runtime_error& e) {
      HRSG_FUZZ_CHECK(HasLocation(e.what(), source), e.what());
    }
  }
  return 0;
}
