// Tests of formats/: the number rule, RFC 4180 fields, JSON string literals
// and the event-evidence builder (docs/logging.md "Record format", T37).
#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "formats/evidence.h"
#include "formats/json_rule.h"
#include "formats/text.h"

namespace hrsg::formats {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(Text, NumbersRoundTripAndNonFiniteValuesAreNamed) {
  for (const double v : {0.1, -1.0 / 3.0, 6.02214076e23, 5e-324, 1e308, -0.0, 515.0}) {
    std::string s;
    AppendNumber(s, v);
    double back = 0.0;
    ASSERT_EQ(std::from_chars(s.data(), s.data() + s.size(), back).ec, std::errc()) << s;
    EXPECT_EQ(back, v) << s;
    EXPECT_EQ(std::signbit(back), std::signbit(v)) << s;
  }
  std::string s;
  AppendNumber(s, kNaN);
  s += ',';
  AppendNumber(s, kInf);
  s += ',';
  AppendNumber(s, -kInf);
  EXPECT_EQ(s, "NaN,Infinity,-Infinity");
  EXPECT_EQ(NonFiniteName(1.0), nullptr);
}

TEST(Text, CsvFieldsAreQuotedOnlyWhenTheyMustBe) {
  EXPECT_EQ(CsvField("plain text"), "plain text");
  EXPECT_EQ(CsvField(""), "");
  EXPECT_EQ(CsvField("a,b"), "\"a,b\"");
  EXPECT_EQ(CsvField("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(CsvField("two\nlines"), "\"two\nlines\"");
  EXPECT_EQ(CsvField("cr\r"), "\"cr\r\"");
}

TEST(Text, JsonStringsAlwaysParseBackToTheirTextOrItsReplacement) {
  const std::string nasty = std::string("quote \" backslash \\ tab \t nul ") + '\0' + " bell \x07 end";
  const std::string lit = JsonString(nasty);
  ASSERT_TRUE(nlohmann::json::accept(lit)) << lit;
  EXPECT_EQ(nlohmann::json::parse(lit).get<std::string>(), nasty);
  EXPECT_NE(lit.find("\\u0007"), std::string::npos) << lit;
  // Bytes that are not UTF-8 become U+FFFD, so the literal is still strict JSON.
  const std::string bad = JsonString("ok \xff\xfe end");
  ASSERT_TRUE(nlohmann::json::accept(bad)) << bad;
  EXPECT_EQ(nlohmann::json::parse(bad).get<std::string>(), "ok \xEF\xBF\xBD\xEF\xBF\xBD end");
  // Valid UTF-8 passes as is.
  EXPECT_EQ(JsonString("515 \xC2\xB0" "C"), "\"515 \xC2\xB0" "C\"");
}

TEST(FormatsJsonRule, DumpJsonNamesNonFiniteValuesAndKeepsNull) {
  nlohmann::ordered_json j;
  j["a"] = kNaN;
  j["b"] = {kInf, -kInf, 1.5};
  j["none"] = nullptr;
  const std::string text = DumpJson(j);
  EXPECT_EQ(text, R"({"a":"NaN","b":["Infinity","-Infinity",1.5],"none":null})");
  const auto back = nlohmann::ordered_json::parse(text);
  EXPECT_TRUE(std::isnan(*DoubleFromJson(back["a"])));
  EXPECT_EQ(*DoubleFromJson(back["b"][1]), -kInf);
  EXPECT_FALSE(DoubleFromJson(back["none"]).has_value());
  EXPECT_FALSE(DoubleFromJson(nlohmann::json("nan")).has_value());  // only the three names
}

TEST(Evidence, KeysKeepTheirOrderAndNumbersFollowTheRule) {
  const double range[] = {-50.0, kInf};
  Evidence g;
  g.Num("kp", 0.15969).Num("ki", kNaN).Num("kff", 0.015807);
  const std::string text = Evidence()
                               .Str("channel", "y")
                               .Num("value", -kInf)
                               .Num("score", std::optional<double>{})
                               .Num("cost", std::optional<double>{2.5})
                               .Int("steps", 42)
                               .Bool("leak_estimate", false)
                               .Nums("range", range)
                               .Obj("gains", g)
                               .Text();
  EXPECT_EQ(text,
            R"({"channel":"y","value":"-Infinity","score":null,"cost":2.5,"steps":42,"leak_estimate":false,)"
            R"("range":[-50.0,"Infinity"],"gains":{"kp":0.15969,"ki":"NaN","kff":0.015807}})");
  EXPECT_TRUE(nlohmann::json::accept(text));
}

TEST(Evidence, ShortestRoundTripNotSixDigits) {
  // The hand-built evidence of log format 1 wrote some numbers at 6
  // significant digits; format 2 keeps every bit.
  const double f = 0.07321195989307702;
  const std::string text = Evidence().Num("f_hat_kg_s", f).Text();
  EXPECT_EQ(nlohmann::json::parse(text)["f_hat_kg_s"].get<double>(), f);
}

TEST(Evidence, ControlCharactersAndBadBytesInMessagesStayStrict) {
  std::vector<Evidence> waves(2);
  waves[0].Num("t_end_s", 10.0);
  waves[1].Num("t_end_s", 20.0);
  const std::string text = Evidence()
                               .Str("detail", std::string("line1\nline2\x01\xC3"))  // a truncated UTF-8 sequence
                               .Objs("half_waves", waves)
                               .Text();
  ASSERT_TRUE(nlohmann::json::accept(text)) << text;
  const auto j = nlohmann::json::parse(text);
  EXPECT_EQ(j["detail"].get<std::string>(), "line1\nline2\x01\xEF\xBF\xBD");
  EXPECT_EQ(j["half_waves"][1]["t_end_s"].get<double>(), 20.0);
  EXPECT_EQ(text.find('\n'), std::string::npos) << "one line of evidence per event";
}

TEST(TrimBlanks, RemovesSpacesAndTabsAtTheEndsOnly) {
  EXPECT_EQ(TrimBlanks(" \tfixed:pi , x\t "), "fixed:pi , x");
  EXPECT_EQ(TrimBlanks("a"), "a");
  EXPECT_EQ(TrimBlanks(" \t "), "");
  EXPECT_EQ(TrimBlanks(""), "");
  EXPECT_EQ(TrimBlanks("\na\n"), "\na\n");  // only blanks: a line break is kept
}

}  // namespace
}  // namespace hrsg::formats
