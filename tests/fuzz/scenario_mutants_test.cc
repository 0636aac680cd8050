// T11: mutants of a shipped scenario file. Every mutant ends either in a valid
// load or in exactly one ScenarioError that names the file, a line >= 1 and
// the key at fault, before anything is simulated; none crashes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "tests/support/files.h"
#include "tests/support/fixtures.h"

namespace hrsg::scenarios {
namespace {

std::string Base() { return test_support::Slurp(test_support::ScenarioPath("leak_step.toml")); }

/// Replaces the first line starting with `prefix` by `line` ("" deletes it).
std::string ReplaceLine(const std::string& text, const std::string& prefix, const std::string& line) {
  std::istringstream in(text);
  std::string out, l;
  bool done = false;
  while (std::getline(in, l)) {
    if (!done && l.rfind(prefix, 0) == 0) {
      done = true;
      if (!line.empty()) {
        out += line;
        out += '\n';
      }
      continue;
    }
    out += l;
    out += '\n';
  }
  EXPECT_TRUE(done) << "mutant prefix not found: " << prefix;
  return out;
}

/// Inserts `line` after the first line starting with `prefix`.
std::string InsertAfter(const std::string& text, const std::string& prefix, const std::string& line) {
  const size_t at = text.find(prefix);
  EXPECT_NE(at, std::string::npos) << prefix;
  const size_t eol = text.find('\n', at);
  std::string out = text.substr(0, eol + 1);
  out += line;
  out += '\n';
  out += text.substr(eol + 1);
  return out;
}

struct Mutant {
  const char* name;
  std::function<std::string(const std::string&)> make;
  const char* key;      ///< expected key of the error; nullptr: must load
  const char* message;  ///< a fragment of the expected message ("" for any)
};

std::vector<Mutant> Mutants() {
  const std::string big(10u << 20, 'x');  // a 10 MB string
  return {
      {"missing name", [](auto t) { return ReplaceLine(t, "name =", ""); }, "name", "missing required key"},
      {"missing dt_s", [](auto t) { return ReplaceLine(t, "dt_s", ""); }, "dt_s", "missing required key"},
      {"missing setpoint", [](auto t) { return ReplaceLine(t, "setpoint_c", ""); }, "signals.setpoint_c", "missing"},
      {"missing fault kind", [](auto t) { return ReplaceLine(t, "kind =", ""); }, "faults[0].kind", "missing"},
      {"missing signals table",
       [](auto t) {
         t = ReplaceLine(t, "[signals]", "");
         t = ReplaceLine(t, "setpoint_c", "");
         t = ReplaceLine(t, "exhaust_temp_c", "");
         return ReplaceLine(t, "steam_flow_kg_s", "");
       },
       "signals", "missing"},
      {"duration as string", [](auto t) { return ReplaceLine(t, "duration_s", "duration_s = \"4000\""); }, "duration_s",
       "expected a number"},
      {"name as integer", [](auto t) { return ReplaceLine(t, "name =", "name = 5"); }, "name", "expected a string"},
      {"seed as float", [](auto t) { return ReplaceLine(t, "seed", "seed = 1.5"); }, "seed", "non-negative integer"},
      {"negative seed", [](auto t) { return ReplaceLine(t, "seed", "seed = -3"); }, "seed", "non-negative integer"},
      {"setpoint scalar", [](auto t) { return ReplaceLine(t, "setpoint_c", "setpoint_c = 515.0"); },
       "signals.setpoint_c", "expected an array"},
      {"nan dt", [](auto t) { return ReplaceLine(t, "dt_s", "dt_s = nan"); }, "dt_s", "finite"},
      {"inf duration", [](auto t) { return ReplaceLine(t, "duration_s", "duration_s = inf"); }, "duration_s", "finite"},
      {"nan leak as string", [](auto t) { return ReplaceLine(t, "size_kg_s", "size_kg_s = \"nan\""); },
       "faults[0].size_kg_s", "expected a number"},
      {"nan setpoint value", [](auto t) { return ReplaceLine(t, "setpoint_c", "setpoint_c = [[0, nan]]"); },
       "signals.setpoint_c[0].value", "finite"},
      {"negative leak", [](auto t) { return ReplaceLine(t, "size_kg_s", "size_kg_s = -0.25"); }, "faults[0].size_kg_s",
       "outside"},
      {"negative noise (a negative gain)",
       [](auto t) { return ReplaceLine(t, "temperature_noise_sd_c", "temperature_noise_sd_c = -0.05"); },
       "sensors.temperature_noise_sd_c", "outside"},
      {"dt zero", [](auto t) { return ReplaceLine(t, "dt_s", "dt_s = 0.0"); }, "dt_s", "> 0"},
      {"dt negative", [](auto t) { return ReplaceLine(t, "dt_s", "dt_s = -1.0"); }, "dt_s", "outside"},
      {"dt not dividing the duration", [](auto t) { return ReplaceLine(t, "dt_s", "dt_s = 0.7"); }, "dt_s",
       "whole number"},
      {"duration too long", [](auto t) { return ReplaceLine(t, "duration_s", "duration_s = 1e12"); }, "duration_s",
       "outside"},
      {"unknown version key", [](auto t) { return "version = 2\n" + t; }, "version", "unknown key"},
      {"controller gain key (not a scenario key)", [](auto t) { return InsertAfter(t, "seed", "kp = -1.0"); }, "kp",
       "unknown key"},
      {"duplicated key", [](auto t) { return InsertAfter(t, "dt_s", "dt_s = 2.0"); }, "", "not valid TOML"},
      {"duplicated table", [](auto t) { return t + "[kpi]\nband_c = 2.0\n"; }, "", "not valid TOML"},
      {"unknown fault kind", [](auto t) { return ReplaceLine(t, "kind =", "kind = \"valve_stuck_sideways\""); },
       "faults[0].kind", "unknown fault kind"},
      {"fault ends before it starts", [](auto t) { return InsertAfter(t, "size_kg_s", "end_s = 10.0"); },
       "faults[0].end_s", "after start_s"},
      {"breakpoints not increasing",
       [](auto t) { return ReplaceLine(t, "setpoint_c", "setpoint_c = [[0, 515.0], [0, 516.0]]"); },
       "signals.setpoint_c[1]", "strictly increasing"},
      {"kpi from after the end", [](auto t) { return ReplaceLine(t, "from_s", "from_s = 4000.0"); }, "kpi.from_s",
       "before duration_s"},
      {"truncated file", [](auto t) { return t.substr(0, t.find("[[0, 530.0]]") + 4); }, "", "not valid TOML"},
      {"NUL byte", [](auto t) { return t.substr(0, 10) + std::string(1, '\0') + t.substr(10); }, "", "not valid TOML"},
      {"empty text", [](auto) { return std::string(); }, "name", "missing required key"},
      {"10 MB description", [big](auto t) { return ReplaceLine(t, "description", "description = \"" + big + "\""); },
       nullptr, ""},
      {"10 MB string for a number", [big](auto t) { return ReplaceLine(t, "dt_s", "dt_s = \"" + big + "\""); }, "dt_s",
       "expected a number"},
      {"10 MB bare word", [big](auto t) { return ReplaceLine(t, "dt_s", "dt_s = " + big); }, "", "not valid TOML"},
      {"integer where a float is usual", [](auto t) { return ReplaceLine(t, "duration_s", "duration_s = 4000"); },
       nullptr, ""},
      {"extra comment lines", [](auto t) { return "# one\n# two\n" + t; }, nullptr, ""},
  };
}

TEST(ScenarioMutants, EachEndsInAValidLoadOrOnePreciseError) {
  const std::string base = Base();
  ASSERT_FALSE(base.empty());
  ASSERT_NO_THROW(ParseScenario(base, "leak_step.toml"));
  int valid = 0, refused = 0;
  for (const Mutant& m : Mutants()) {
    SCOPED_TRACE(m.name);
    const std::string text = m.make(base);
    ASSERT_NE(text, base) << "the mutant changes nothing";
    try {
      const Scenario sc = ParseScenario(text, "mutant.toml");
      EXPECT_EQ(m.key, nullptr) << "loaded, but an error on key '" << (m.key ? m.key : "") << "' was expected";
      EXPECT_TRUE(std::isfinite(sc.dt_s) && sc.dt_s > 0.0);
      EXPECT_GE(sc.steps(), 1);
      ++valid;
    } catch (const ScenarioError& e) {
      ++refused;
      ASSERT_NE(m.key, nullptr) << "refused: " << std::string(e.what()).substr(0, 300);
      EXPECT_EQ(e.file(), "mutant.toml");
      EXPECT_GE(e.line(), 1) << e.what();
      EXPECT_EQ(e.key(), m.key) << std::string(e.what()).substr(0, 300);
      EXPECT_NE(e.message().find(m.message), std::string::npos) << std::string(e.what()).substr(0, 300);
      EXPECT_EQ(std::string(e.what()).rfind("mutant.toml:", 0), 0u);
      EXPECT_LT(std::string(e.what()).size(), 4096u) << "an error message must not echo a 10 MB value";
    }
  }
  EXPECT_EQ(valid + refused, static_cast<int>(Mutants().size()));
  EXPECT_EQ(valid, 3);
}

}  // namespace
}  // namespace hrsg::scenarios
