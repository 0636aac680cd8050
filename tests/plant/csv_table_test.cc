// T12: the numeric-token table and the CSV syntax of plant/csv_table.h. Each
// token and each file maps to its documented result; every rejection names
// FILE:LINE:COLUMN.
#include "plant/csv_table.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace hrsg::plant {
namespace {

struct TokenRow {
  const char* text;
  std::optional<double> value;  ///< expected value, or invalid
  const char* reason;           ///< fragment of the reason when invalid
};

TEST(NumericToken, TableMapsEachTokenToItsDocumentedResult) {
  const std::vector<TokenRow> table = {
      {"12", 12.0, ""},
      {"-0.5", -0.5, ""},
      {"1e-3", 1e-3, ""},
      {".5", 0.5, ""},
      {"+7", 7.0, ""},
      {" 12", 12.0, ""},  // leading blank ignored
      {"12\t", 12.0, ""},
      {"-0", -0.0, ""},  // sign kept, checked below
      {"4.9406564584124654e-324", 4.9406564584124654e-324, ""},
      {"1.7976931348623157e308", 1.7976931348623157e308, ""},
      {"nan", std::nullopt, "non-finite"},
      {"NaN", std::nullopt, "non-finite"},
      {"-nan", std::nullopt, "non-finite"},
      {"inf", std::nullopt, "non-finite"},
      {"Infinity", std::nullopt, "non-finite"},
      {"-Infinity", std::nullopt, "non-finite"},
      {"1e400", std::nullopt, "out of range"},
      {"-1e400", std::nullopt, "out of range"},
      {"1e-400", std::nullopt, "out of range"},
      {"1,5", std::nullopt, "not a number"},  // a locale decimal comma (when quoted)
      {"", std::nullopt, "empty"},
      {"   ", std::nullopt, "empty"},
      {"12abc", std::nullopt, "not a number"},
      {"0x10", std::nullopt, "not a number"},
      {"1 2", std::nullopt, "not a number"},
      {"+", std::nullopt, "not a number"},
      {"+-1", std::nullopt, "not a number"},
      {"--1", std::nullopt, "not a number"},
      {"\xEF\xBB\xBF" "12", std::nullopt, "not a number"},  // a BOM inside a cell is not skipped
  };
  int passing = 0;
  for (const TokenRow& row : table) {
    SCOPED_TRACE(std::string("token '") + row.text + "'");
    const NumericToken t = ParseNumericToken(row.text);
    if (row.value) {
      ASSERT_TRUE(t.value.has_value()) << t.reason;
      EXPECT_EQ(*t.value, *row.value);
      EXPECT_EQ(std::signbit(*t.value), std::signbit(*row.value));
      EXPECT_TRUE(t.reason.empty());
    } else {
      ASSERT_FALSE(t.value.has_value()) << *t.value;
      EXPECT_NE(t.reason.find(row.reason), std::string::npos) << t.reason;
    }
    passing += !::testing::Test::HasFailure();
  }
  EXPECT_EQ(passing, static_cast<int>(table.size()));
}

std::string ErrorOf(const std::string& text) {
  try {
    const CsvTable t = CsvTable::Parse(text, "in.csv");
    for (const auto& n : t.names()) t.Numeric(n);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(CsvSyntax, BomCrlfAndQuotedNewlinesAreHonoured) {
  const CsvTable t = CsvTable::Parse("\xEF\xBB\xBFt_s,note,y_c\r\n0,\"two\nlines\",515\r\n1,\"a \"\"q\"\", b\",516\r\n",
                                     "in.csv");
  ASSERT_EQ(t.names().size(), 3u);
  EXPECT_EQ(t.names()[0], "t_s");  // the BOM is not part of the first name
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.Cell(0, 1), "two\nlines");
  EXPECT_EQ(t.Cell(1, 1), "a \"q\", b");
  EXPECT_EQ(t.Cell(0, 2), "515");  // no CR left on the last field
  EXPECT_EQ(t.FileLine(0), 2u);
  EXPECT_EQ(t.FileLine(1), 4u);  // the quoted newline moved it down one line
  EXPECT_EQ(t.FileColumn(1, 2), 16u);
  EXPECT_EQ(t.Numeric("y_c"), (std::vector<double>{515.0, 516.0}));
  // A cell after a quoted newline is located on its own line.
  const CsvTable v = CsvTable::Parse("t,note,y\n0,\"a\nb\",x\n", "v.csv");
  EXPECT_EQ(v.Where(0, 2), "v.csv:3:4");
  try {
    v.Numeric("y");
    ADD_FAILURE() << "accepted 'x'";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("v.csv:3:4: column 'y': 'x' is not a number", 0), 0u) << e.what();
  }
  // No line end after the last record; blank lines skipped.
  const CsvTable u = CsvTable::Parse("a,b\n\n1,2\n   \n3,4", "u.csv");
  ASSERT_EQ(u.rows(), 2u);
  EXPECT_EQ(u.FileLine(1), 5u);
  EXPECT_EQ(u.Numeric("b"), (std::vector<double>{2.0, 4.0}));
}

struct FileRow {
  const char* what;
  std::string text;
  const char* location;  ///< expected "in.csv:LINE:COL:" prefix
  const char* message;
};

TEST(CsvSyntax, EveryRejectionNamesFileLineAndColumn) {
  const std::vector<FileRow> rows = {
      {"nan cell", "t,y\n0,1\n1,nan\n", "in.csv:3:3:", "non-finite"},
      {"1e400 cell", "t,y\n0,1e400\n", "in.csv:2:3:", "out of range"},
      {"empty cell", "t,y\n0,\n", "in.csv:2:3:", "empty cell"},
      {"quoted locale comma", "t,y\n0,\"1,5\"\n", "in.csv:2:3:", "not a number"},
      {"unquoted locale comma", "t,y\n0,1,5\n", "in.csv:2:5:", "3 fields, header has 2"},
      {"short row", "t,y\n0\n", "in.csv:2:1:", "1 fields, header has 2"},
      {"open quote", "t,y\n0,\"abc\n1,2\n", "in.csv:2:3:", "not closed"},
      {"text after closing quote", "t,y\n0,\"1\"x\n", "in.csv:2:6:", "after the closing quote"},
      {"quote inside a field", "t,y\n0,1\"2\n", "in.csv:2:4:", "quote inside an unquoted field"},
      {"lone CR", "t,y\r0,1\n", "in.csv:1:4:", "carriage return"},
      {"duplicate column", "t,y,t\n", "in.csv:1:5:", "duplicate column 't'"},
      {"empty header name", "t,,y\n", "in.csv:1:3:", "header field 2 is empty"},
      {"empty file", "", "in.csv:1:1:", "empty file"},
      {"only blank lines", "\n  \n", "in.csv:1:1:", "empty file"},
  };
  for (const auto& r : rows) {
    SCOPED_TRACE(r.what);
    const std::string e = ErrorOf(r.text);
    ASSERT_FALSE(e.empty()) << "accepted";
    EXPECT_EQ(e.rfind(r.location, 0), 0u) << e;
    EXPECT_NE(e.find(r.message), std::string::npos) << e;
  }
}

TEST(CsvSyntax, ReadNamesTheFileAndMissingColumnsListTheColumns) {
  try {
    CsvTable::Read("/nonexistent/x.csv");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.csv"), std::string::npos);
  }
  const CsvTable t = CsvTable::Parse("a,b\n1,2\n", "in.csv");
  try {
    t.Numeric("c");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing column 'c' (columns: a, b)"), std::string::npos) << e.what();
  }
}


/// A text of several 64 KiB read-ahead blocks whose records straddle the
/// blocks' ends in every way: quoted fields with "" and newlines, CRLF and
/// LF, blank lines, fields of every length up to 96 bytes.
std::string StraddlingText() {
  std::string t = "a,b,c\r\n";
  for (int k = 0; t.size() < 4 * 65536; ++k) {
    const std::string fill(static_cast<std::size_t>(k % 97), static_cast<char>('a' + k % 26));
    t += std::to_string(k) + ",";
    if (k % 3 == 0) t += "\"" + fill + "\"\"x\ny\"";  // a quoted field with a quote and a newline
    else t += fill;
    t += "," + std::to_string(k % 7);
    t += k % 2 ? "\r\n" : "\n";
    if (k % 11 == 0) t += "  \n";  // a blank line
  }
  return t;
}

TEST(CsvReader, StreamedRecordsEqualTheWholeTextsAcrossTheReadAheadBlocks) {
  const std::string text = StraddlingText();
  const CsvTable whole = CsvTable::Parse(text, "s.csv");
  std::istringstream in(text);
  CsvReader reader(in, "s.csv");
  ASSERT_EQ(reader.names(), whole.names());
  CsvRecord r;
  std::size_t row = 0;
  while (reader.Next(r)) {
    ASSERT_LT(row, whole.rows());
    for (std::size_t c = 0; c < 3; ++c) {
      ASSERT_EQ(r.fields[c], whole.Cell(row, c)) << "row " << row;
      ASSERT_EQ(reader.Where(r, c), whole.Where(row, c)) << "row " << row;
    }
    ASSERT_EQ(r.line, whole.FileLine(row));
    ++row;
  }
  EXPECT_EQ(row, whole.rows());
  EXPECT_GT(row, 3000u);
  // An error past the first blocks names the same FILE:LINE:COLUMN both ways.
  const std::string bad = text + "1,x\"y,2\n";
  std::string from_whole, from_stream;
  try {
    CsvTable::Parse(bad, "s.csv");
  } catch (const std::runtime_error& e) {
    from_whole = e.what();
  }
  try {
    std::istringstream bin(bad);
    CsvReader b(bin, "s.csv");
    while (b.Next(r)) {
    }
  } catch (const std::runtime_error& e) {
    from_stream = e.what();
  }
  EXPECT_NE(from_whole.find("quote inside an unquoted field"), std::string::npos) << from_whole;
  EXPECT_EQ(from_stream, from_whole);
}

TEST(CsvReader, ColumnsAreFoundByNameAndDuplicatesNamedWithBothFields) {
  CsvReader r = CsvReader::FromText("x, y ,z\n1,2,3\n", "h.csv");
  EXPECT_EQ(r.Column("y"), 1u);
  EXPECT_EQ(r.Column("w"), CsvTable::npos);
  try {
    CsvReader::FromText("x,y,z,y\n", "h.csv");
    ADD_FAILURE() << "a duplicate name was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "h.csv:1:7: duplicate column 'y' (also field 2)");
  }
}

}  // namespace
}  // namespace hrsg::plant
