// Tests of supervisor/parameters: the [supervisor] parameter table is what the
// scenario loader checks, what ApplySupervisorSpec sets, what
// SupervisorConfig::Validate and PolicyParams::Validate check, and what
// docs/scenarios.md lists.
#include "supervisor/parameters.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/policy.h"
#include "supervisor/runner.h"
#include "supervisor/supervisor.h"
#include "tuners/pinn_tuner.h"

namespace hrsg::supervisor {
namespace {

/// The value a key's field holds in these structs.
double Get(const SupervisorParameter& p, const SupervisorConfig& c, const PolicyParams& pp,
           const tuners::PinnConfig& n) {
  if (const auto* f = std::get_if<ParameterField<PolicyParams>>(&p.field)) return f->get(pp);
  if (const auto* f = std::get_if<ParameterField<SupervisorConfig>>(&p.field)) return f->get(c);
  return std::get<ParameterField<tuners::PinnConfig>>(p.field).get(n);
}

/// Values inside the key's range: its ends, and for a key with choices every index.
std::vector<double> Inside(const scenarios::ParameterKey& k) {
  std::vector<double> v{k.lo, k.hi};
  if (k.zero_is_off) v.push_back(0.0);
  return v;
}

/// A TOML value for `v` of key `k`.
std::string Toml(const scenarios::ParameterKey& k, double v) {
  if (k.choices) return "\"" + scenarios::ParameterKeyChoices(k).at(static_cast<size_t>(v)) + "\"";
  std::ostringstream os;
  os.precision(17);
  if (k.integer) os << static_cast<long long>(v);
  else os << std::showpoint << v;
  return os.str();
}

TEST(SupervisorParameters, TheLoaderChecksExactlyTheTablesKeys) {
  const auto& table = SupervisorParameters();
  const auto& loader = scenarios::SupervisorKeys();
  ASSERT_EQ(loader.size(), table.size());
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_STREQ(loader[i].name, table[i].key.name);
    EXPECT_EQ(loader[i].lo, table[i].key.lo) << table[i].key.name;
    EXPECT_EQ(loader[i].hi, table[i].key.hi) << table[i].key.name;
    EXPECT_EQ(loader[i].integer, table[i].key.integer) << table[i].key.name;
    EXPECT_EQ(loader[i].zero_is_off, table[i].key.zero_is_off) << table[i].key.name;
  }
}

TEST(SupervisorParameters, NamesAreUniqueRangesOrderedAndDefaultsValid) {
  const SupervisorConfig c;
  const PolicyParams p;
  const tuners::PinnConfig n;
  std::set<std::string> names;
  for (const auto& e : SupervisorParameters()) {
    const auto& k = e.key;
    EXPECT_TRUE(names.insert(k.name).second) << k.name;
    EXPECT_NE(std::string(k.name), "policy");
    EXPECT_LT(k.lo, k.hi) << k.name;
    EXPECT_FALSE(std::string(k.unit).empty()) << k.name;
    EXPECT_FALSE(std::string(k.what).empty()) << k.name;
    EXPECT_EQ(scenarios::CheckParameterValue(k, Get(e, c, p, n)), "") << k.name << ": the default is outside";
    if (const auto choices = scenarios::ParameterKeyChoices(k); !choices.empty()) {
      EXPECT_TRUE(k.integer) << k.name;
      EXPECT_EQ(k.lo, 0.0) << k.name;
      EXPECT_EQ(k.hi, static_cast<double>(choices.size() - 1)) << k.name;
    }
  }
  EXPECT_GE(names.size(), 40u);
  EXPECT_EQ(c.Validate(), "");
  EXPECT_EQ(p.Validate(), "");
  EXPECT_EQ(n.Validate(), "");
}

TEST(SupervisorParameters, EveryKeyLoadsAtTheEndsOfItsRangeAndSetsItsField) {
  for (const auto& e : SupervisorParameters()) {
    const auto& k = e.key;
    for (double v : Inside(k)) {
      SCOPED_TRACE(std::string(k.name) + " = " + Toml(k, v));
      scenarios::SupervisorSpec spec;
      ASSERT_NO_THROW(spec = scenarios::ParsePolicyFile("[supervisor]\n" + std::string(k.name) + " = " + Toml(k, v) + "\n",
                                                        "p.toml"));
      ASSERT_EQ(spec.values.count(k.name), 1u);
      EXPECT_EQ(spec.values.at(k.name), v);
      SupervisorConfig c;
      PolicyParams p;
      tuners::PinnConfig n;
      SetSupervisorParameters(spec.values, c, p, n, "");
      EXPECT_EQ(Get(e, c, p, n), v);
    }
  }
}

TEST(SupervisorParameters, EveryKeyIsRefusedOutsideItsRangeNamingFileLineAndKey) {
  for (const auto& e : SupervisorParameters()) {
    const auto& k = e.key;
    if (k.choices) continue;  // a name, not a number (tests/scenarios)
    const double width = k.hi - k.lo;
    for (double v : {k.lo - 0.5 * width - 1.0, k.hi + 0.5 * width + 1.0}) {
      if (k.integer) v = std::round(v);
      const std::string text = "[supervisor]\npolicy = \"fixed:pi\"\n" + std::string(k.name) + " = " + Toml(k, v) + "\n";
      SCOPED_TRACE(text);
      try {
        scenarios::ParsePolicyFile(text, "unit.toml");
        ADD_FAILURE() << "accepted";
      } catch (const scenarios::ScenarioError& err) {
        EXPECT_EQ(err.file(), "unit.toml");
        EXPECT_EQ(err.line(), 3);
        EXPECT_EQ(err.key(), "supervisor." + std::string(k.name));
        EXPECT_NE(err.message().find("outside"), std::string::npos) << err.what();
        EXPECT_NE(err.message().find(k.what), std::string::npos) << err.what();
      }
      // The same value in a spec built in code is refused where it is applied.
      SupervisorConfig c;
      PolicyParams p;
      tuners::PinnConfig n;
      try {
        SetSupervisorParameters({{k.name, v}}, c, p, n, "at.toml:1:1: ");
        ADD_FAILURE() << "applied";
      } catch (const std::invalid_argument& err) {
        EXPECT_EQ(std::string(err.what()).rfind("at.toml:1:1: key 'supervisor." + std::string(k.name) + "': ", 0), 0u)
            << err.what();
      }
    }
    if (k.integer) {  // a float where a whole number belongs: a type error on loading
      const std::string text = "[supervisor]\n" + std::string(k.name) + " = " + std::to_string(k.lo) + "\n";
      try {
        scenarios::ParsePolicyFile(text, "unit.toml");
        ADD_FAILURE() << text;
      } catch (const scenarios::ScenarioError& err) {
        EXPECT_EQ(err.line(), 2);
        EXPECT_NE(err.message().find("expected an integer, got a float"), std::string::npos) << err.what();
      }
    }
  }
  try {
    scenarios::ParsePolicyFile("[supervisor]\nhysterisis = 0.1\n", "unit.toml");
    ADD_FAILURE() << "accepted an unknown key";
  } catch (const scenarios::ScenarioError& err) {
    EXPECT_EQ(err.line(), 2);
    EXPECT_EQ(err.key(), "supervisor.hysterisis");
    EXPECT_NE(err.message().find("unknown key"), std::string::npos) << err.what();
  }
}

TEST(SupervisorParameters, ValidateChecksEveryFieldAKeySetsAgainstItsEntry) {
  // A field out of its key's range makes its struct's Validate name the key.
  for (const auto& e : SupervisorParameters()) {
    const auto& k = e.key;
    const double bad = k.hi + (k.hi - k.lo) + 1.0;
    if (const auto* f = std::get_if<ParameterField<SupervisorConfig>>(&e.field)) {
      if (k.integer && k.hi == 1.0) continue;  // a bool holds only 0 or 1
      SupervisorConfig c;
      f->set(c, bad);
      EXPECT_EQ(CheckParameterFields(c).rfind(std::string(k.name) + ": value ", 0), 0u) << CheckParameterFields(c);
      // Validate says so too (or the oscillation monitor's own check first, naming oscillation.count).
      const std::string v = c.Validate();
      EXPECT_TRUE(v.rfind(std::string(k.name) + ": value ", 0) == 0 || v.rfind("oscillation.", 0) == 0) << v;
    } else if (const auto* g = std::get_if<ParameterField<PolicyParams>>(&e.field)) {
      PolicyParams p;
      g->set(p, bad);
      EXPECT_EQ(p.Validate().rfind(std::string(k.name) + ": value ", 0), 0u) << p.Validate();
    }
  }
  // The rules between fields stay Validate's own.
  SupervisorConfig c;
  c.disturbance_fast_s = c.disturbance_slow_s;
  EXPECT_EQ(c.Validate(), "disturbance_fast_s must be below disturbance_slow_s");
  c = {};
  c.t_sat_c = 374.0;
  c.saturation_margin_c = 200.0;
  EXPECT_EQ(c.Validate(), "t_sat_c + saturation_margin_c must be below t_max_c");
  c = {};
  c.oscillation_hold_steps = 10000000;
  c.oscillation_max_doublings = 10;
  EXPECT_NE(c.Validate().find("the most doubled hold must fit"), std::string::npos) << c.Validate();
  PolicyParams p;
  p.cover.exit = 0.2;
  EXPECT_EQ(p.Validate(), "cover_exit must not exceed cover_enter");
  // Fields no key sets are still checked.
  c = {};
  c.tuner_budget_s = 0.0;
  EXPECT_NE(c.Validate().find("tuner_budget_s"), std::string::npos);
}

TEST(SupervisorParameters, PinnStabilityMarginIsZeroOrAtLeastOne) {
  EXPECT_EQ(scenarios::ParsePolicyFile("[supervisor]\npinn_stability_margin = 0\n", "p.toml").values.at(
                "pinn_stability_margin"),
            0.0);
  try {
    scenarios::ParsePolicyFile("[supervisor]\npinn_stability_margin = 0.5\n", "p.toml");
    ADD_FAILURE() << "accepted a gain margin below 1";
  } catch (const scenarios::ScenarioError& err) {
    EXPECT_EQ(err.line(), 2);
    EXPECT_EQ(err.key(), "supervisor.pinn_stability_margin");
  }
}

TEST(SupervisorParameters, TheGeneratedTableHasOneRowPerKeyAndThePolicy) {
  const std::string md = SupervisorParametersMarkdown();
  EXPECT_EQ(md.rfind("| key | type | range | default | what |\n|---|---|---|---|---|\n| `policy` |", 0), 0u) << md;
  size_t rows = 0;
  for (char ch : md) rows += ch == '\n';
  EXPECT_EQ(rows, SupervisorParameters().size() + 3);
  EXPECT_NE(md.find("| `hysteresis` | number | 0..0.99 | 0.2 | predicted-cost: relative margin |\n"), std::string::npos)
      << md;
  EXPECT_NE(md.find("| `oscillation_count` | integer | 2..1000 | 6 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| `stability_check` | integer | 0 or 1 | 1 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| `pinn_stability_margin` | number | 0, or 1..100 | 1.3 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| `pinn_physics_residual` | string | `\"applied\"` or `\"command\"` | `\"applied\"` |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| `setpoint_move_c` | number | 1e-6..10 degC | 0.05 |"), std::string::npos) << md;
}

}  // namespace
}  // namespace hrsg::supervisor
