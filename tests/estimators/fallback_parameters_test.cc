// Tests of estimators/fallback_parameters: the [fallback] parameter table is
// what the scenario loader checks, what SetFallbackParameters sets, what
// FallbackConfig::Validate and OutletSubstituteConfig::Validate check.
#include "estimators/fallback_parameters.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "estimators/input_quality.h"
#include "estimators/outlet_substitute.h"
#include "scenarios/scenario.h"

namespace hrsg::estimators {
namespace {

/// A TOML value for `v` of key `k`.
std::string Toml(const scenarios::ParameterKey& k, double v) {
  if (k.boolean) return v != 0.0 ? "true" : "false";
  std::ostringstream os;
  os.precision(17);
  if (k.integer) os << static_cast<long long>(v);
  else os << std::showpoint << v;
  return os.str();
}

/// Values inside the key's range: its ends (for a boolean, false and true).
std::vector<double> Inside(const scenarios::ParameterKey& k) { return {k.lo, k.hi}; }

/// The error of SetFallbackParameters on `values`, or "" if it accepts them.
std::string SetError(const std::map<std::string, double>& values, const std::string& at) {
  FallbackConfig f;
  OutletSubstituteConfig s;
  try {
    SetFallbackParameters(values, f, s, at);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return {};
}

TEST(FallbackParameters, TheLoaderChecksExactlyTheTablesKeys) {
  const auto& table = FallbackParameters();
  const auto& loader = scenarios::DeclaredParameterKeys(scenarios::ParameterSet::kFallback);
  ASSERT_EQ(loader.size(), table.size());
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_STREQ(loader[i].name, table[i].key.name);
    EXPECT_EQ(loader[i].lo, table[i].key.lo) << table[i].key.name;
    EXPECT_EQ(loader[i].hi, table[i].key.hi) << table[i].key.name;
    EXPECT_EQ(loader[i].integer, table[i].key.integer) << table[i].key.name;
    EXPECT_EQ(loader[i].boolean, table[i].key.boolean) << table[i].key.name;
  }
}

TEST(FallbackParameters, KeysRangesAndUnitsAreTheDocumentedOnes) {
  struct Expected {
    const char* name;
    const char* unit;
    double lo, hi;
    bool integer, boolean;
  };
  // docs/scenarios.md as it stood before the table: the loader's physical ranges.
  const std::vector<Expected> expected{
      {"t_hold_s", "s", 0.0, 86400.0, false, false},
      {"operator_clear_steps", "steps", 1.0, 86400.0, true, false},
      {"substitute", "-", 0.0, 1.0, true, true},
      {"substitute_max_s", "s", 0.0, 86400.0, false, false},
      {"substitute_bias_filter_s", "s", 1.0, 86400.0, false, false},
      {"substitute_min_flow_kg_s", "kg/s", 5.0, 150.0, false, false},
      {"substitute_max_flow_kg_s", "kg/s", 5.0, 150.0, false, false},
      {"substitute_min_exhaust_c", "degC", 300.0, 700.0, false, false},
      {"substitute_max_exhaust_c", "degC", 300.0, 700.0, false, false},
      {"substitute_max_coast_s", "s", 0.0, 60.0, false, false},
  };
  const auto& table = FallbackParameters();
  ASSERT_EQ(table.size(), expected.size());
  const FallbackConfig f;
  const OutletSubstituteConfig s;
  std::set<std::string> names;
  for (size_t i = 0; i < table.size(); ++i) {
    const auto& k = table[i].key;
    SCOPED_TRACE(k.name);
    EXPECT_STREQ(k.name, expected[i].name);
    EXPECT_STREQ(k.unit, expected[i].unit);
    EXPECT_EQ(k.lo, expected[i].lo);
    EXPECT_EQ(k.hi, expected[i].hi);
    EXPECT_EQ(k.integer, expected[i].integer);
    EXPECT_EQ(k.boolean, expected[i].boolean);
    EXPECT_EQ(k.choices, nullptr);
    EXPECT_FALSE(k.zero_is_off);
    EXPECT_FALSE(std::string(k.what).empty());
    EXPECT_TRUE(names.insert(k.name).second);
    EXPECT_EQ(FindFallbackParameter(k.name), &table[i]);
    EXPECT_EQ(scenarios::CheckParameterValue(k, table[i].Get(f, s)), "") << "the default is outside";
  }
  EXPECT_EQ(FindFallbackParameter("t_hold"), nullptr);
}

TEST(FallbackParameters, TheDefaultsValidate) {
  EXPECT_EQ(FallbackConfig{}.Validate(), "");
  EXPECT_EQ(OutletSubstituteConfig{}.Validate(), "");
  EXPECT_EQ(CheckParameterFields(FallbackConfig{}), "");
  EXPECT_EQ(CheckParameterFields(OutletSubstituteConfig{}), "");
  EXPECT_EQ(SetError({}, "unit.toml:1:1: "), "");
}

TEST(FallbackParameters, EveryKeyLoadsAtTheEndsOfItsRangeAndSetsItsField) {
  for (const auto& e : FallbackParameters()) {
    const auto& k = e.key;
    for (double v : Inside(k)) {
      const std::string text = "[fallback]\n" + std::string(k.name) + " = " + Toml(k, v) + "\n";
      SCOPED_TRACE(text);
      scenarios::FallbackSpec spec;
      ASSERT_NO_THROW(spec = scenarios::ParseFallbackFile(text, "f.toml"));
      ASSERT_EQ(spec.values.size(), 1u);
      ASSERT_EQ(spec.values.count(k.name), 1u);
      EXPECT_EQ(spec.values.at(k.name), v);
      // Set alone: a bound of an envelope may break min < max with the
      // other's default (refused, below); this is the field's own setter.
      FallbackConfig f;
      OutletSubstituteConfig s;
      e.Set(spec.values.at(k.name), f, s);
      EXPECT_EQ(e.Get(f, s), v);
    }
  }
  // Every key at once, through SetFallbackParameters, each reaching its field.
  const scenarios::FallbackSpec all = scenarios::ParseFallbackFile(
      "[fallback]\nt_hold_s = 30\noperator_clear_steps = 20\nsubstitute = true\nsubstitute_max_s = 900.0\n"
      "substitute_bias_filter_s = 300.0\nsubstitute_min_flow_kg_s = 40\nsubstitute_max_flow_kg_s = 90\n"
      "substitute_min_exhaust_c = 500\nsubstitute_max_exhaust_c = 600\nsubstitute_max_coast_s = 3\n",
      "f.toml");
  EXPECT_EQ(all.values.size(), FallbackParameters().size());
  FallbackConfig f;
  OutletSubstituteConfig s;
  SetFallbackParameters(all.values, f, s, all.where + ": ");
  EXPECT_EQ(f.t_hold_s, 30.0);
  EXPECT_EQ(f.operator_clear_steps, 20);
  EXPECT_TRUE(f.substitute);
  EXPECT_EQ(f.t_substitute_max_s, 900.0);
  EXPECT_EQ(s.bias_filter_s, 300.0);
  EXPECT_EQ(s.min_steam_flow_kg_s, 40.0);
  EXPECT_EQ(s.max_steam_flow_kg_s, 90.0);
  EXPECT_EQ(s.min_exhaust_c, 500.0);
  EXPECT_EQ(s.max_exhaust_c, 600.0);
  EXPECT_EQ(s.max_coast_s, 3.0);
  // The fields no key sets keep their defaults.
  EXPECT_EQ(s.min_value_c, OutletSubstituteConfig{}.min_value_c);
  EXPECT_EQ(s.max_value_c, OutletSubstituteConfig{}.max_value_c);
}

TEST(FallbackParameters, EveryKeyIsRefusedOutsideItsRangeNamingFileLineAndKey) {
  for (const auto& e : FallbackParameters()) {
    const auto& k = e.key;
    if (k.boolean) continue;  // true or false: the type is checked, below
    const double width = k.hi - k.lo;
    for (double v : {k.lo - 0.5 * width - 1.0, k.hi + 0.5 * width + 1.0}) {
      if (k.integer) v = std::round(v);
      const std::string text = "[fallback]\nsubstitute = true\n" + std::string(k.name) + " = " + Toml(k, v) + "\n";
      SCOPED_TRACE(text);
      try {
        scenarios::ParseFallbackFile(text, "unit.toml");
        ADD_FAILURE() << "accepted";
      } catch (const scenarios::ScenarioError& err) {
        EXPECT_EQ(err.file(), "unit.toml");
        EXPECT_EQ(err.line(), 3);
        EXPECT_EQ(err.column(), static_cast<int>(std::string(k.name).size()) + 4);
        EXPECT_EQ(err.key(), "fallback." + std::string(k.name));
        EXPECT_NE(err.message().find("outside"), std::string::npos) << err.what();
        EXPECT_NE(err.message().find(k.what), std::string::npos) << err.what();
      }
      // The same value in a spec built in code is refused where it is applied.
      EXPECT_EQ(SetError({{k.name, v}}, "at.toml:1:1: ").rfind("at.toml:1:1: key 'fallback." + std::string(k.name) + "': value ", 0),
                0u)
          << SetError({{k.name, v}}, "at.toml:1:1: ");
    }
    // A value of the wrong type: a string where a number belongs.
    try {
      scenarios::ParseFallbackFile("[fallback]\n" + std::string(k.name) + " = \"60\"\n", "unit.toml");
      ADD_FAILURE() << k.name << " accepted a string";
    } catch (const scenarios::ScenarioError& err) {
      EXPECT_EQ(err.line(), 2);
      EXPECT_EQ(err.key(), "fallback." + std::string(k.name));
      EXPECT_NE(err.message().find(k.integer ? "expected an integer, got a string" : "expected a number, got a string"),
                std::string::npos)
          << err.what();
    }
    if (k.integer) {  // a float where a whole number belongs: a type error on loading
      try {
        scenarios::ParseFallbackFile("[fallback]\n" + std::string(k.name) + " = " + std::to_string(k.lo) + "\n",
                                     "unit.toml");
        ADD_FAILURE() << k.name << " accepted a float";
      } catch (const scenarios::ScenarioError& err) {
        EXPECT_EQ(err.line(), 2);
        EXPECT_NE(err.message().find("expected an integer, got a float"), std::string::npos) << err.what();
      }
      EXPECT_NE(SetError({{k.name, k.lo + 0.5}}, "").find("is not a whole number"), std::string::npos);
    }
  }
}

TEST(FallbackParameters, ABooleanKeyTakesTrueOrFalseAndAnUnknownKeyIsRefused) {
  for (const char* bad : {"1", "0", "\"true\"", "0.0"}) {
    try {
      scenarios::ParseFallbackFile(std::string("[fallback]\nt_hold_s = 30\nsubstitute = ") + bad + "\n", "unit.toml");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const scenarios::ScenarioError& err) {
      EXPECT_EQ(err.file(), "unit.toml");
      EXPECT_EQ(err.line(), 3);
      EXPECT_EQ(err.column(), 14);
      EXPECT_EQ(err.key(), "fallback.substitute");
      EXPECT_NE(err.message().find("expected true or false, got "), std::string::npos) << err.what();
      EXPECT_EQ(std::string(err.what()).rfind("unit.toml:3:14: key 'fallback.substitute': ", 0), 0u) << err.what();
    }
  }
  // In code: 0 or 1 only.
  EXPECT_NE(SetError({{"substitute", 2.0}}, "").find("key 'fallback.substitute': value 2 outside [0, 1]"),
            std::string::npos);
  try {
    scenarios::ParseFallbackFile("[fallback]\nt_hold = 30\n", "unit.toml");
    ADD_FAILURE() << "accepted an unknown key";
  } catch (const scenarios::ScenarioError& err) {
    EXPECT_EQ(err.line(), 2);
    EXPECT_EQ(err.column(), 10);  // the value's, as for every unknown key
    EXPECT_EQ(err.key(), "fallback.t_hold");
    EXPECT_NE(err.message().find("unknown key (allowed here: operator_clear_steps, substitute, "), std::string::npos)
        << err.what();
  }
  EXPECT_EQ(SetError({{"t_hold", 30.0}}, "at.toml:1:1: "), "at.toml:1:1: table 'fallback': unknown key 't_hold'");
}

TEST(FallbackParameters, AMinimumNotBelowItsMaximumIsRefusedNamingTheTable) {
  // With the default of the key left out (substitute_max_flow_kg_s 78).
  EXPECT_EQ(SetError({{"substitute_min_flow_kg_s", 90.0}}, "unit.toml:8:1: "),
            "unit.toml:8:1: table 'fallback': substitute_min_flow_kg_s (90) must be below substitute_max_flow_kg_s (78)");
  EXPECT_EQ(SetError({{"substitute_min_flow_kg_s", 60.0}, {"substitute_max_flow_kg_s", 60.0}}, ""),
            "table 'fallback': substitute_min_flow_kg_s (60) must be below substitute_max_flow_kg_s (60)");
  EXPECT_EQ(SetError({{"substitute_max_exhaust_c", 500.0}}, "unit.toml:8:1: "),
            "unit.toml:8:1: table 'fallback': substitute_min_exhaust_c (520) must be below substitute_max_exhaust_c "
            "(500)");
  // Both moved together is fine.
  EXPECT_EQ(SetError({{"substitute_min_flow_kg_s", 90.0}, {"substitute_max_flow_kg_s", 120.0}}, ""), "");
  // A loaded table names its own line.
  const scenarios::FallbackSpec spec = scenarios::ParseFallbackFile(
      "# a unit's fallback\n\n\n\n\n\n\n[fallback]\nsubstitute = true\nsubstitute_min_flow_kg_s = 90\n", "unit.toml");
  EXPECT_EQ(SetError(spec.values, spec.where + ": "),
            "unit.toml:8:1: table 'fallback': substitute_min_flow_kg_s (90) must be below substitute_max_flow_kg_s (78)");
}

TEST(FallbackParameters, ValidateRefusesEachOutOfRangeFieldNamingItsKey) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& e : FallbackParameters()) {
    const auto& k = e.key;
    if (k.boolean) continue;  // a bool holds only 0 or 1
    for (double bad : {k.lo - 1.0, k.hi + 1.0, nan}) {
      if (k.integer && std::isnan(bad)) continue;  // an int holds no NaN
      FallbackConfig f;
      OutletSubstituteConfig s;
      e.Set(bad, f, s);
      const std::string v = std::holds_alternative<scenarios::ParameterField<FallbackConfig>>(e.field)
                                ? f.Validate()
                                : s.Validate();
      EXPECT_EQ(v.rfind(std::string(k.name) + ": value ", 0), 0u) << k.name << " = " << bad << ": " << v;
      EXPECT_EQ(std::holds_alternative<scenarios::ParameterField<FallbackConfig>>(e.field) ? CheckParameterFields(f)
                                                                                           : CheckParameterFields(s),
                v);
    }
  }
  // The rules the table cannot express stay Validate's own.
  OutletSubstituteConfig s;
  s.min_exhaust_c = 590.0;
  EXPECT_EQ(s.Validate(), "substitute_min_exhaust_c (590) must be below substitute_max_exhaust_c (590)");
  s = {};
  s.min_value_c = 700.0;
  EXPECT_EQ(s.Validate(), "min_value_c: 700 (expected below max_value_c 650)");
  s = {};
  s.max_value_c = nan;
  EXPECT_NE(s.Validate().find("max_value_c"), std::string::npos) << s.Validate();
}

TEST(FallbackParameters, TheGeneratedTableHasOneRowPerKey) {
  const std::string md = FallbackParametersMarkdown();
  EXPECT_EQ(md.rfind("| key | type | range | default | what |\n|---|---|---|---|---|\n| `t_hold_s` |", 0), 0u) << md;
  size_t rows = 0;
  for (char ch : md) rows += ch == '\n';
  EXPECT_EQ(rows, FallbackParameters().size() + 2);
  EXPECT_NE(md.find("| `t_hold_s` | number | 0..86400 s | 60 | "), std::string::npos) << md;
  EXPECT_NE(md.find("| `operator_clear_steps` | integer | 1..86400 steps | 60 | "), std::string::npos) << md;
  EXPECT_NE(md.find("| `substitute` | boolean | true, false | false | "), std::string::npos) << md;
  EXPECT_NE(md.find("| `substitute_min_flow_kg_s` | number | 5..150 kg/s | 52 | "), std::string::npos) << md;
  EXPECT_NE(md.find("| `substitute_max_exhaust_c` | number | 300..700 degC | 590 | "), std::string::npos) << md;
  EXPECT_NE(md.find("| `substitute_max_coast_s` | number | 0..60 s | 5 | "), std::string::npos) << md;
}

}  // namespace
}  // namespace hrsg::estimators
