// The tag map (live/tag_map.h, docs/live.md "Tag map"): the shipped example
// parses; every kind of bad map is refused with FILE:LINE: KEY; FormatTagMap
// and ParseTagMapText round-trip maps covering every type and order.

#include "live/tag_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace hrsg::live {
namespace {

/// A valid map with the six required roles, one table each (lines 1..).
std::string TagText(const std::string& role, int address, const std::string& extra = "") {
  const std::string unit = RoleUnit(role);
  std::string s = "[tags." + role + "]\nunit_id = 1\ntable = \"holding\"\naddress = " + std::to_string(address) +
                  "\ntype = \"int16\"\n";
  if (role == "mode") s += "good_values = [1]\n";
  else s += "unit = \"" + unit + "\"\nmin = 0.0\nmax = 1000.0\n";
  return s + extra + "\n";
}

std::string Valid() {
  return TagText("y", 0) + TagText("x2", 1) + TagText("t_in", 2) + TagText("tgt", 3) + TagText("steam_flow", 4) + TagText("u", 5);
}

/// `text` with the first `from` replaced by `to`.
std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::logic_error("test text has no '" + from + "'");
  return text.replace(at, from.size(), to);
}

/// The message of the error ParseTagMapText throws for `text`.
std::string ErrorOf(const std::string& text) {
  try {
    ParseTagMapText(text, "m.toml");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(TagMap, ShippedExampleParses) {
  const TagMap m = ParseTagMap(std::string(HRSG_SOURCE_DIR) + "/data/live/example_tags.toml");
  for (const auto& role : RequiredRoles()) ASSERT_NE(m.Find(role), nullptr) << role;
  EXPECT_EQ(m.tags.size(), 9u);
  const Tag* y = m.Find("y");
  EXPECT_EQ(y->table, RegisterTable::kInput);
  EXPECT_EQ(y->type, ValueType::kInt16);
  EXPECT_DOUBLE_EQ(y->scale, 0.1);
  const Tag* u = m.Find("u");
  EXPECT_EQ(u->table, RegisterTable::kHolding);
  EXPECT_EQ(u->type, ValueType::kFloat32);
  EXPECT_EQ(u->RegisterCount(), 2);
  EXPECT_EQ(m.Find("mode")->good_values, (std::vector<std::int64_t>{1, 2}));
  EXPECT_DOUBLE_EQ(m.connection.timeout_s, 0.5);
}

TEST(TagMap, ValidMapAndDefaults) {
  const TagMap m = ParseTagMapText(Valid(), "m.toml");
  EXPECT_EQ(m.origin, "m.toml");
  const Tag* x2 = m.Find("x2");
  ASSERT_NE(x2, nullptr);
  EXPECT_EQ(x2->address, 1);
  EXPECT_EQ(x2->line, 10);  // the [tags.x2] header: each table is 9 lines
  EXPECT_EQ(x2->word_order, WordOrder::kHighFirst);
  EXPECT_EQ(x2->byte_order, ByteOrder::kBig);
  EXPECT_DOUBLE_EQ(x2->scale, 1.0);
  EXPECT_DOUBLE_EQ(x2->offset, 0.0);
  EXPECT_EQ(m.Find("r"), nullptr);
}

struct BadCase {
  const char* what;
  std::string text;
  std::string expect;  ///< the message starts with this
};

TEST(TagMap, RefusesBadMapsNamingFileLineKey) {
  const std::string v = Valid();
  // Valid() is six 9-line tables: a table appended to it starts at line 55.
  const std::vector<BadCase> cases = {
      {"unknown role", v + "[tags.pressure]\nunit_id = 1\n", "m.toml:55: tags.pressure: unknown role"},
      {"unknown key", Replace(v, "[tags.y]\n", "[tags.y]\ncolour = 1\n"), "m.toml:2: tags.y.colour: unknown key"},
      {"unknown top-level key", "speed = 1\n" + v, "m.toml:1: speed: unknown key"},
      {"missing role", Replace(v, TagText("u", 5), ""), "m.toml:1: tags.u: missing required role"},
      {"missing key", Replace(v, "address = 0\n", ""), "m.toml:1: tags.y.address: missing required key"},
      {"wrong type", Replace(v, "unit_id = 1", "unit_id = \"one\""), "m.toml:2: tags.y.unit_id: expected an integer"},
      {"role twice", v + TagText("y", 40), "m.toml:55: tags.y: role 'y' given twice"},
      {"overlap", v + "[tags.r]\ntable = \"holding\"\naddress = 4\ntype = \"float32\"\nunit = \"degC\"\nmin = 0\nmax = 1\n",
       "m.toml:55: tags.r.address: registers 4..5 overlap those of role 'steam_flow' (line 37"},
      {"wrong unit", Replace(v, "unit = \"degC\"", "unit = \"degF\""), "m.toml:6: tags.y.unit: role 'y' is in \"degC\""},
      {"min >= max", v + "[tags.r]\ntable = \"input\"\naddress = 0\ntype = \"int16\"\nunit = \"degC\"\nmin = 5\nmax = 5\n",
       "m.toml:61: tags.r.max: min must be below max"},
      {"past 65535", v + "[tags.r]\ntable = \"input\"\naddress = 65535\ntype = \"float32\"\nunit = \"degC\"\nmin = 0\nmax = 1\n",
       "m.toml:57: tags.r.address: address 65535 + 2 registers runs past 65535"},
      {"unit id", v + "[tags.r]\nunit_id = 256\ntable = \"input\"\naddress = 0\ntype = \"int16\"\nunit = \"degC\"\nmin = 0\nmax = 1\n",
       "m.toml:56: tags.r.unit_id: value 256 outside 0..255"},
      {"scale 0", v + "[tags.r]\ntable = \"input\"\naddress = 0\ntype = \"int16\"\nscale = 0\nunit = \"degC\"\nmin = 0\nmax = 1\n",
       "m.toml:59: tags.r.scale: must not be 0"},
      {"scale nan", v + "[tags.r]\ntable = \"input\"\naddress = 0\ntype = \"int16\"\nscale = nan\nunit = \"degC\"\nmin = 0\nmax = 1\n",
       "m.toml:59: tags.r.scale: must be a finite number"},
      {"good_values off mode", v + "[tags.r]\ntable = \"input\"\naddress = 0\ntype = \"int16\"\nunit = \"degC\"\nmin = 0\nmax = 1\ngood_values = [1]\n",
       "m.toml:62: tags.r.good_values: only the mode role has good_values"},
      {"bad table name", v + "[tags.r]\ntable = \"coil\"\naddress = 0\ntype = \"int16\"\nunit = \"degC\"\nmin = 0\nmax = 1\n",
       "m.toml:56: tags.r.table: \"coil\" is not one of \"holding\", \"input\""},
      {"not TOML", v + "[tags.r\n", "m.toml:55: not valid TOML"},
      {"mode without good_values", v + "[tags.mode]\ntable = \"input\"\naddress = 0\ntype = \"uint16\"\n",
       "m.toml:55: tags.mode.good_values: missing required key"},
  };
  for (const auto& c : cases) {
    const std::string msg = ErrorOf(c.text);
    EXPECT_EQ(msg.rfind(c.expect, 0), 0u) << c.what << "\n  got:    " << msg << "\n  wanted: " << c.expect;
  }
}

TEST(TagMap, OverlapIsPerUnitAndTable) {
  // Same addresses in another table or under another unit id do not overlap.
  const std::string other_table = Valid() +
      "[tags.r]\ntable = \"input\"\naddress = 0\ntype = \"float32\"\nunit = \"degC\"\nmin = 0\nmax = 1\n";
  EXPECT_NO_THROW(ParseTagMapText(other_table, "m.toml"));
  const std::string other_unit = Valid() +
      "[tags.r]\nunit_id = 2\ntable = \"holding\"\naddress = 0\ntype = \"float32\"\nunit = \"degC\"\nmin = 0\nmax = 1\n";
  EXPECT_NO_THROW(ParseTagMapText(other_unit, "m.toml"));
  // Adjacent, not intersecting: 4..5 (float32 at 4) then 6.
  std::string adjacent = Valid() + "[tags.r]\ntable = \"holding\"\naddress = 6\ntype = \"int16\"\nunit = \"degC\"\nmin = 0\nmax = 1\n";
  EXPECT_NO_THROW(ParseTagMapText(adjacent, "m.toml"));
}

TEST(TagMap, FileErrorsNameTheFile) {
  try {
    ParseTagMap("/nonexistent/tags.toml");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("/nonexistent/tags.toml:", 0), 0u) << e.what();
  }
}

bool SameTag(const Tag& a, const Tag& b) {
  return a.role == b.role && a.unit_id == b.unit_id && a.table == b.table && a.address == b.address &&
         a.type == b.type && a.word_order == b.word_order && a.byte_order == b.byte_order && a.scale == b.scale &&
         a.offset == b.offset && a.unit == b.unit && a.min == b.min && a.max == b.max &&
         a.good_values == b.good_values;
}

TEST(TagMap, FormatRoundTripsEveryTypeAndOrder) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> any(-1000.0, 1000.0);
  const ValueType types[] = {ValueType::kInt16, ValueType::kUint16, ValueType::kInt32, ValueType::kUint32,
                             ValueType::kFloat32};
  std::vector<std::string> roles = RequiredRoles();
  roles.push_back("r");
  roles.push_back("t");
  int maps = 0;
  for (ValueType type : types)
    for (WordOrder w : {WordOrder::kHighFirst, WordOrder::kLowFirst})
      for (ByteOrder b : {ByteOrder::kBig, ByteOrder::kSwapped}) {
        TagMap m;
        m.origin = "rt.toml";
        m.connection.timeout_s = 0.25 + 0.001 * maps;
        int address = 10;
        for (const auto& role : roles) {
          Tag t;
          t.role = role;
          t.unit_id = static_cast<int>(rng() % 256);
          t.table = (rng() & 1) ? RegisterTable::kHolding : RegisterTable::kInput;
          t.type = type;
          t.word_order = w;
          t.byte_order = b;
          t.address = address;
          address += t.RegisterCount() + static_cast<int>(rng() % 3);
          t.scale = any(rng);  // arbitrary doubles: the text must keep every bit
          t.offset = (rng() & 1) ? 0.0 : any(rng);
          t.unit = RoleUnit(role);
          t.min = -std::fabs(any(rng));
          t.max = std::fabs(any(rng)) + 1e-3;
          m.tags[role] = t;
        }
        Tag mode;
        mode.role = "mode";
        mode.type = type == ValueType::kFloat32 ? ValueType::kUint16 : type;
        mode.word_order = w;
        mode.byte_order = b;
        mode.address = 1;
        mode.good_values = {0, 3, -7, 65535};
        m.tags["mode"] = mode;
        const std::string text = FormatTagMap(m);
        TagMap back;
        ASSERT_NO_THROW(back = ParseTagMapText(text, "rt.toml")) << text;
        ASSERT_EQ(back.tags.size(), m.tags.size());
        EXPECT_EQ(back.connection.timeout_s, m.connection.timeout_s);
        for (const auto& [role, tag] : m.tags) {
          const Tag* got = back.Find(role);
          ASSERT_NE(got, nullptr) << role;
          EXPECT_TRUE(SameTag(tag, *got)) << role << " in\n" << text;
        }
        ++maps;
      }
  EXPECT_EQ(maps, 20);
}

}  // namespace
}  // namespace hrsg::live
