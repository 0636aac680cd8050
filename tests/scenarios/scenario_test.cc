// Tests of scenarios/scenario: the shipped set loads, schedules and faults
// evaluate as documented, and every kind of bad file is refused with its own
// message naming the file, the line and the key.
#include "scenarios/scenario.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace hrsg::scenarios {
namespace {

namespace fs = std::filesystem;
const fs::path kScenarioDir = fs::path(HRSG_SOURCE_DIR) / "scenarios";

/// The loader owns no [supervisor] or [fallback] key: the components'
/// parameter tables declare them (supervisor/parameters.h,
/// estimators/fallback_parameters.h, tested in
/// tests/supervisor/parameters_test.cc and
/// tests/estimators/fallback_parameters_test.cc), and this test links
/// neither. These stand in for them, one of each kind: numbers, whole
/// numbers, a key that is 0 when off, a key with choices, a boolean.
const std::vector<ParameterKey>& StandInKeys() {
  static const std::vector<ParameterKey> keys{
      {"hysteresis", "-", 0.0, 0.99, false, "predicted-cost: relative margin"},
      {"min_dwell_s", "s", 0.0, 86400.0, false, "predicted-cost: minimum dwell"},
      {"cost_floor", "-", 0.0, 1.0e6, false, "predicted-cost: absolute margin on J"},
      {"rest_s", "s", 1.0, 86400.0, false, "transient: rest"},
      {"oscillation_amplitude_c", "degC", 1.0e-6, 100.0, false, "oscillation monitor: acceptable amplitude"},
      {"oscillation_count", "-", 2.0, 1000.0, true, "oscillation monitor: large half-waves"},
      {"pinn_stability_margin", "-", 1.0, 100.0, false, "the PINN's gain margin, 0 off", nullptr, true},
      {"pinn_physics_residual", "-", 0.0, 1.0, true, "the spray of L_physics", "applied,command"},
  };
  return keys;
}
const std::vector<ParameterKey>& StandInFallbackKeys() {
  static const std::vector<ParameterKey> keys{
      {"t_hold_s", "s", 0.0, 86400.0, false, "longest hold"},
      {"operator_clear_steps", "steps", 1.0, 86400.0, true, "good y steps before the operator level clears"},
      {"substitute", "-", 0.0, 1.0, true, "close the loop on the substitute", nullptr, false, true},
  };
  return keys;
}
const std::vector<ParameterKey>& NoKeys() {
  static const std::vector<ParameterKey> none;
  return none;
}
[[maybe_unused]] const bool kStandInDeclared =
    (DeclareParameterKeys(ParameterSet::kSupervisor, &StandInKeys),
     DeclareParameterKeys(ParameterSet::kFallback, &StandInFallbackKeys), true);

// ------------------------------------------------------------ shipped set

std::vector<fs::path> ShippedScenarios() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kScenarioDir))
    if (e.path().extension() == ".toml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

TEST(LoadScenario, EveryShippedScenarioLoads) {
  const auto files = ShippedScenarios();
  // Issue 2: paper case, ramp only, leak only, setpoint steps, steam-flow change, 24 h.
  ASSERT_GE(files.size(), 6u);
  std::set<std::string> names;
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    Scenario sc;
    ASSERT_NO_THROW(sc = LoadScenario(f.string()));
    EXPECT_FALSE(sc.name.empty());
    EXPECT_TRUE(names.insert(sc.name).second) << "duplicate scenario name " << sc.name;
    EXPECT_EQ(sc.source, f.string());
    EXPECT_GT(sc.steps(), 0);
    EXPECT_FALSE(sc.setpoint_c.empty());
    EXPECT_FALSE(sc.exhaust_temp_c.empty());
    EXPECT_FALSE(sc.steam_flow_kg_s.empty());
    EXPECT_LT(sc.kpi.from_s, sc.duration_s);
  }
}

TEST(LoadScenario, PaperScenarioHasTheDesignContents) {
  const Scenario sc = LoadScenario((kScenarioDir / "paper_load_ramp_leak.toml").string());
  EXPECT_EQ(sc.name, "paper-load-ramp-leak");
  EXPECT_EQ(sc.duration_s, 4000.0);
  EXPECT_EQ(sc.dt_s, 1.0);
  EXPECT_EQ(sc.steps(), 4000);
  EXPECT_EQ(sc.seed, 42u);
  EXPECT_EQ(sc.setpoint_c.At(2000.0), 515.0);
  EXPECT_EQ(sc.exhaust_temp_c.At(999.0), 530.0);
  EXPECT_DOUBLE_EQ(sc.exhaust_temp_c.At(1150.0), 545.0);  // 30 C over 300 s: 0.1 C/s
  EXPECT_EQ(sc.exhaust_temp_c.At(4000.0), 560.0);
  EXPECT_EQ(sc.steam_flow_kg_s.At(0.0), 65.0);
  ASSERT_EQ(sc.faults.size(), 1u);
  EXPECT_EQ(sc.faults[0].kind, FaultKind::kValveLeak);
  EXPECT_EQ(sc.LeakAt(999.0), 0.0);
  EXPECT_EQ(sc.LeakAt(1000.0), 0.25);
  EXPECT_EQ(sc.FirstLeakOnset(), 1000.0);
  EXPECT_EQ(sc.sensors.temperature_noise_sd_c, 0.05);
  EXPECT_EQ(sc.kpi.from_s, 1000.0);
  EXPECT_EQ(sc.kpi.band_c, 1.0);
}

// ------------------------------------------------------------ Schedule

TEST(Schedule, InterpolatesLinearlyBetweenBreakpoints) {
  const Schedule s({{0.0, 10.0}, {10.0, 20.0}, {30.0, 0.0}});
  EXPECT_DOUBLE_EQ(s.At(0.0), 10.0);
  EXPECT_DOUBLE_EQ(s.At(2.5), 12.5);
  EXPECT_DOUBLE_EQ(s.At(10.0), 20.0);
  EXPECT_DOUBLE_EQ(s.At(15.0), 15.0);
  EXPECT_DOUBLE_EQ(s.At(27.0), 3.0);
}

TEST(Schedule, HoldsBeforeTheFirstAndAfterTheLastBreakpoint) {
  const Schedule s({{100.0, 515.0}, {200.0, 520.0}});
  EXPECT_EQ(s.At(-50.0), 515.0);
  EXPECT_EQ(s.At(0.0), 515.0);
  EXPECT_EQ(s.At(200.0), 520.0);
  EXPECT_EQ(s.At(1e9), 520.0);
  const Schedule one({{0.0, 65.0}});
  EXPECT_EQ(one.At(-1.0), 65.0);
  EXPECT_EQ(one.At(12345.0), 65.0);
}

TEST(Schedule, RefusesBadBreakpointsAndEmptyIsNaN) {
  EXPECT_THROW(Schedule({{0.0, 1.0}, {0.0, 2.0}}), std::invalid_argument);
  EXPECT_THROW(Schedule({{5.0, 1.0}, {1.0, 2.0}}), std::invalid_argument);
  EXPECT_THROW(Schedule({{0.0, std::nan("")}}), std::invalid_argument);
  EXPECT_TRUE(std::isnan(Schedule().At(0.0)));
}

// ------------------------------------------------------------ FaultSpec

TEST(FaultSpec, StepMagnitude) {
  FaultSpec f;
  f.start_s = 100.0;
  f.size = 0.3;
  EXPECT_EQ(f.MagnitudeAt(99.999), 0.0);
  EXPECT_EQ(f.MagnitudeAt(100.0), 0.3);
  EXPECT_EQ(f.MagnitudeAt(1e7), 0.3);
}

TEST(FaultSpec, RampMagnitude) {
  FaultSpec f;
  f.start_s = 100.0;
  f.size = 0.4;
  f.ramp_s = 200.0;
  EXPECT_EQ(f.MagnitudeAt(50.0), 0.0);
  EXPECT_DOUBLE_EQ(f.MagnitudeAt(100.0), 0.0);
  EXPECT_DOUBLE_EQ(f.MagnitudeAt(150.0), 0.1);
  EXPECT_DOUBLE_EQ(f.MagnitudeAt(200.0), 0.2);
  EXPECT_DOUBLE_EQ(f.MagnitudeAt(300.0), 0.4);
  EXPECT_DOUBLE_EQ(f.MagnitudeAt(5000.0), 0.4);
}

TEST(FaultSpec, EndStopsTheFault) {
  FaultSpec f;
  f.start_s = 10.0;
  f.size = 0.2;
  f.end_s = 20.0;
  EXPECT_EQ(f.MagnitudeAt(19.5), 0.2);
  EXPECT_EQ(f.MagnitudeAt(20.0), 0.0);
  EXPECT_EQ(f.MagnitudeAt(100.0), 0.0);
  f.ramp_s = 20.0;  // ended before the ramp completes
  EXPECT_DOUBLE_EQ(f.MagnitudeAt(15.0), 0.05);
  EXPECT_EQ(f.MagnitudeAt(25.0), 0.0);
}

TEST(Scenario, LeakAtSumsEveryLeakAndFirstOnsetIsTheEarliest) {
  Scenario sc;
  FaultSpec a, b;
  a.start_s = 100.0;
  a.size = 0.1;
  b.start_s = 50.0;
  b.size = 0.2;
  b.end_s = 150.0;
  sc.faults = {a, b};
  EXPECT_EQ(sc.LeakAt(10.0), 0.0);
  EXPECT_DOUBLE_EQ(sc.LeakAt(60.0), 0.2);
  EXPECT_DOUBLE_EQ(sc.LeakAt(120.0), 0.3);
  EXPECT_DOUBLE_EQ(sc.LeakAt(200.0), 0.1);
  EXPECT_EQ(sc.FirstLeakOnset(), 50.0);
  EXPECT_TRUE(std::isinf(Scenario{}.FirstLeakOnset()));
}

// ------------------------------------------------------------ bad files

using Lines = std::vector<std::string>;

// A valid scenario, one statement per line (line numbers in the comments).
Lines Base() {
  return {
      "name = \"t\"",                                  // 1
      "duration_s = 100.0",                            // 2
      "dt_s = 1.0",                                    // 3
      "seed = 1",                                      // 4
      "[signals]",                                     // 5
      "setpoint_c = [[0, 515.0]]",                     // 6
      "exhaust_temp_c = [[0, 530.0], [50, 540.0]]",    // 7
      "steam_flow_kg_s = [[0, 65.0]]",                 // 8
      "[[faults]]",                                    // 9
      "kind = \"valve_leak\"",                         // 10
      "start_s = 10.0",                                // 11
      "size_kg_s = 0.25",                              // 12
      "[kpi]",                                         // 13
      "from_s = 0.0",                                  // 14
      "band_c = 1.0",                                  // 15
  };
}
std::string Text(const Lines& l) {
  std::string s;
  for (const auto& x : l) s += x + "\n";
  return s;
}
Lines Replace(Lines l, int line, const std::string& text) {
  l.at(line - 1) = text;
  return l;
}
Lines Insert(Lines l, int before_line, const std::string& text) {
  l.insert(l.begin() + (before_line - 1), text);
  return l;
}
Lines Remove(Lines l, int line) {
  l.erase(l.begin() + (line - 1));
  return l;
}

TEST(ParseScenario, BaseTextIsValid) {
  const Scenario sc = ParseScenario(Text(Base()), "good.toml");
  EXPECT_EQ(sc.name, "t");
  EXPECT_EQ(sc.steps(), 100);
  ASSERT_EQ(sc.faults.size(), 1u);
  EXPECT_EQ(sc.faults[0].size, 0.25);
  EXPECT_DOUBLE_EQ(sc.exhaust_temp_c.At(25.0), 535.0);
}

struct BadCase {
  const char* what;
  Lines lines;
  int line;              ///< expected line of the offending node
  std::string key;       ///< expected key
  std::string message;   ///< expected fragment of the message
};

std::vector<BadCase> BadCases() {
  return {
      {"unknown top-level key", Insert(Base(), 5, "colour = \"red\""), 5, "colour", "unknown key"},
      {"unknown key in [signals]", Insert(Base(), 9, "pressure_bar = [[0, 100.0]]"), 9, "signals.pressure_bar",
       "unknown key"},
      {"unknown key in [[faults]]", Insert(Base(), 13, "severity = 2"), 13, "faults[0].severity", "unknown key"},
      {"unknown key in [kpi]", Insert(Base(), 16, "band = 2.0"), 16, "kpi.band", "unknown key"},
      {"string for a number", Replace(Base(), 2, "duration_s = \"100\""), 2, "duration_s", "expected a number"},
      {"number for a string", Replace(Base(), 1, "name = 5"), 1, "name", "expected a string"},
      {"scalar for a schedule", Replace(Base(), 6, "setpoint_c = 515.0"), 6, "signals.setpoint_c", "expected an array"},
      {"string breakpoint value", Replace(Base(), 6, "setpoint_c = [[0, \"hot\"]]"), 6, "signals.setpoint_c[0].value",
       "expected a number"},
      {"breakpoint of three", Replace(Base(), 8, "steam_flow_kg_s = [[0, 65.0, 1.0]]"), 8, "signals.steam_flow_kg_s[0]",
       "pair"},
      {"boolean fault kind", Replace(Base(), 10, "kind = true"), 10, "faults[0].kind", "expected a string"},
      {"float seed", Replace(Base(), 4, "seed = 1.5"), 4, "seed", "non-negative integer"},
      {"missing name", Remove(Base(), 1), 1, "name", "missing required key"},
      {"missing duration_s", Remove(Base(), 2), 1, "duration_s", "missing required key"},
      {"missing dt_s", Remove(Base(), 3), 1, "dt_s", "missing required key"},
      {"missing [signals]", Remove(Remove(Remove(Remove(Base(), 8), 7), 6), 5), 1, "signals", "missing required key"},
      {"missing setpoint_c", Remove(Base(), 6), 5, "signals.setpoint_c", "missing required key"},
      {"missing exhaust_temp_c", Remove(Base(), 7), 5, "signals.exhaust_temp_c", "missing required key"},
      {"missing steam_flow_kg_s", Remove(Base(), 8), 5, "signals.steam_flow_kg_s", "missing required key"},
      {"missing fault kind", Remove(Base(), 10), 9, "faults[0].kind", "missing required key"},
      {"missing fault size", Remove(Base(), 12), 9, "faults[0].size_kg_s", "missing required key"},
      {"empty schedule", Replace(Base(), 6, "setpoint_c = []"), 6, "signals.setpoint_c", "at least one"},
      {"nan duration", Replace(Base(), 2, "duration_s = nan"), 2, "duration_s", "finite"},
      {"inf dt", Replace(Base(), 3, "dt_s = inf"), 3, "dt_s", "finite"},
      {"-inf breakpoint", Replace(Base(), 7, "exhaust_temp_c = [[0, -inf]]"), 7, "signals.exhaust_temp_c[0].value",
       "finite"},
      {"nan leak", Replace(Base(), 12, "size_kg_s = nan"), 12, "faults[0].size_kg_s", "finite"},
      {"repeated breakpoint time", Replace(Base(), 7, "exhaust_temp_c = [[0, 530.0], [50, 540.0], [50, 545.0]]"), 7,
       "signals.exhaust_temp_c[2]", "strictly increasing"},
      {"decreasing breakpoint time", Replace(Base(), 8, "steam_flow_kg_s = [[20, 65.0], [10, 60.0]]"), 8,
       "signals.steam_flow_kg_s[1]", "strictly increasing"},
      {"breakpoint after the end", Replace(Base(), 6, "setpoint_c = [[0, 515.0], [500, 520.0]]"), 6,
       "signals.setpoint_c[1].time_s", "outside"},
      {"zero dt", Replace(Base(), 3, "dt_s = 0.0"), 3, "dt_s", "> 0"},
      {"negative dt", Replace(Base(), 3, "dt_s = -1.0"), 3, "dt_s", "outside"},
      {"dt not dividing duration", Replace(Base(), 3, "dt_s = 0.3"), 3, "dt_s", "whole number of steps"},
      {"zero duration", Replace(Base(), 2, "duration_s = 0.0"), 2, "duration_s", "> 0"},
      {"negative duration", Replace(Base(), 2, "duration_s = -100.0"), 2, "duration_s", "outside"},
      {"absurd duration", Replace(Base(), 2, "duration_s = 1e12"), 2, "duration_s", "outside"},
      {"too many steps", Replace(Replace(Base(), 2, "duration_s = 1e7"), 3, "dt_s = 0.01"), 2, "duration_s",
       "control steps"},
      {"negative leak", Replace(Base(), 12, "size_kg_s = -0.1"), 12, "faults[0].size_kg_s", "outside"},
      {"leak above valve range", Replace(Base(), 12, "size_kg_s = 5.0"), 12, "faults[0].size_kg_s", "outside"},
      {"negative ramp", Insert(Base(), 13, "ramp_s = -5.0"), 13, "faults[0].ramp_s", "outside"},
      {"end before start", Insert(Base(), 13, "end_s = 5.0"), 13, "faults[0].end_s", "after start_s"},
      {"fault after the end", Replace(Base(), 11, "start_s = 1000.0"), 11, "faults[0].start_s", "outside"},
      {"negative flow", Replace(Base(), 8, "steam_flow_kg_s = [[0, -65.0]]"), 8, "signals.steam_flow_kg_s[0].value",
       "outside"},
      {"setpoint 2000 C", Replace(Base(), 6, "setpoint_c = [[0, 2000.0]]"), 6, "signals.setpoint_c[0].value",
       "outside"},
      {"exhaust below ambient", Replace(Base(), 7, "exhaust_temp_c = [[0, -40.0]]"), 7,
       "signals.exhaust_temp_c[0].value", "outside"},
      {"negative noise", Insert(Base(), 13, "[sensors]\ntemperature_noise_sd_c = -0.1"), 14,
       "sensors.temperature_noise_sd_c", "outside"},
      {"unknown sensor key", Insert(Base(), 13, "[sensors]\nnoise = 0.1"), 14, "sensors.noise", "unknown key"},
      {"zero band", Replace(Base(), 15, "band_c = 0.0"), 15, "kpi.band_c", "> 0"},
      {"kpi from after the end", Replace(Base(), 14, "from_s = 100.0"), 14, "kpi.from_s", "before duration_s"},
      {"unknown fault kind", Replace(Base(), 10, "kind = \"sensor_bias\""), 10, "faults[0].kind",
       "unknown fault kind 'sensor_bias'"},
      {"faults not an array of tables", Insert(Remove(Remove(Remove(Remove(Base(), 12), 11), 10), 9), 5, "faults = 3"), 5, "faults", "expected an array"},
      {"signals not a table", Insert(Remove(Remove(Remove(Remove(Base(), 8), 7), 6), 5), 5, "signals = 1"), 5,
       "signals", "expected a table"},
      {"unknown [supervisor] key", Insert(Base(), 13, "[supervisor]\nhysterisis = 0.1"), 14, "supervisor.hysterisis",
       "unknown key"},
      {"[supervisor] policy not a string", Insert(Base(), 13, "[supervisor]\npolicy = 3"), 14, "supervisor.policy",
       "expected a string"},
      {"[supervisor] empty policy", Insert(Base(), 13, "[supervisor]\npolicy = \"\""), 14, "supervisor.policy",
       "must not be empty"},
      {"[supervisor] float for a step count", Insert(Base(), 13, "[supervisor]\noscillation_count = 6.5"), 14,
       "supervisor.oscillation_count", "expected an integer"},
      {"[supervisor] hysteresis of 1", Insert(Base(), 13, "[supervisor]\nhysteresis = 1.0"), 14,
       "supervisor.hysteresis", "outside"},
      {"[supervisor] nan amplitude", Insert(Base(), 13, "[supervisor]\noscillation_amplitude_c = nan"), 14,
       "supervisor.oscillation_amplitude_c", "finite"},
      {"[supervisor] not a table", Insert(Base(), 5, "supervisor = \"simplex:pinn\""), 5, "supervisor",
       "expected a table"},
      {"unknown [fallback] key", Insert(Base(), 13, "[fallback]\nsubstitute_y = true"), 14, "fallback.substitute_y",
       "unknown key"},
      {"[fallback] number for substitute", Insert(Base(), 13, "[fallback]\nsubstitute = 1"), 14,
       "fallback.substitute", "expected true or false"},
      {"[fallback] float step count", Insert(Base(), 13, "[fallback]\noperator_clear_steps = 2.5"), 14,
       "fallback.operator_clear_steps", "expected an integer"},
      {"[fallback] negative hold", Insert(Base(), 13, "[fallback]\nt_hold_s = -1.0"), 14, "fallback.t_hold_s",
       "outside"},
      {"[fallback] nan hold", Insert(Base(), 13, "[fallback]\nt_hold_s = nan"), 14, "fallback.t_hold_s", "finite"},
      {"[fallback] hold as a string", Insert(Base(), 13, "[fallback]\nt_hold_s = \"long\""), 14, "fallback.t_hold_s",
       "expected a number"},
      {"[fallback] not a table", Insert(Base(), 5, "fallback = true"), 5, "fallback", "expected a table"},
  };
}

TEST(ParseScenario, EachBadCaseGivesItsOwnMessageNamingFileLineAndKey) {
  std::set<std::string> messages;
  for (const BadCase& c : BadCases()) {
    SCOPED_TRACE(c.what);
    try {
      ParseScenario(Text(c.lines), "bad.toml");
      ADD_FAILURE() << "accepted: " << c.what;
    } catch (const ScenarioError& e) {
      const std::string what = e.what();
      EXPECT_EQ(e.file(), "bad.toml");
      EXPECT_EQ(e.line(), c.line) << what;
      EXPECT_EQ(e.key(), c.key) << what;
      EXPECT_NE(e.message().find(c.message), std::string::npos) << what;
      EXPECT_EQ(what.rfind("bad.toml:" + std::to_string(c.line) + ":", 0), 0u) << what;
      EXPECT_NE(what.find("key '" + c.key + "'"), std::string::npos) << what;
      EXPECT_TRUE(messages.insert(what).second) << "same message as another case: " << what;
    }
  }
}

TEST(ParseScenario, TruncatedOrNonTomlTextIsRefusedNamingFileAndLine) {
  const std::string full = Text(Base());
  const std::string truncated = full.substr(0, full.find("[50, 540.0]") + 4);  // "... [[0, 530.0], [50,"
  struct Case {
    const char* what;
    std::string text;
    int line;
  };
  const Case cases[] = {
      {"truncated inside an array", truncated, 7},
      {"unterminated string", "name = \"t\nduration_s = 1.0\n", 1},
      {"prose", "This is not a scenario.\nJust words.\n", 1},
      {"json", "{\"name\": \"t\"}\n", 1},
      {"duplicate key", "name = \"a\"\nname = \"b\"\n", 2},
  };
  std::set<std::string> messages;
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    try {
      ParseScenario(c.text, "bad.toml");
      ADD_FAILURE() << "accepted: " << c.what;
    } catch (const ScenarioError& e) {
      const std::string what = e.what();
      EXPECT_EQ(e.file(), "bad.toml");
      EXPECT_EQ(e.line(), c.line) << what;
      EXPECT_NE(e.message().find("not valid TOML"), std::string::npos) << what;
      EXPECT_EQ(what.rfind("bad.toml:" + std::to_string(c.line) + ":", 0), 0u) << what;
      EXPECT_TRUE(messages.insert(what).second) << what;
    }
  }
}

TEST(ParseScenario, EmptyTextIsMissingTheName) {
  try {
    ParseScenario("", "bad.toml");
    ADD_FAILURE() << "accepted empty text";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.key(), "name");
    EXPECT_EQ(e.line(), 1);
  }
}

class ScenarioFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hrsg_scenario_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ScenarioFiles, LoadScenarioOnAMissingFileNamesThePath) {
  const std::string path = (dir_ / "does_not_exist.toml").string();
  try {
    LoadScenario(path);
    ADD_FAILURE() << "loaded a missing file";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    EXPECT_NE(e.message().find("cannot open"), std::string::npos) << e.what();
  }
}

TEST_F(ScenarioFiles, LoadScenarioOnAnEmptyFileNamesThePath) {
  const std::string path = (dir_ / "empty.toml").string();
  std::ofstream(path).close();
  try {
    LoadScenario(path);
    ADD_FAILURE() << "loaded an empty file";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), 1);
    EXPECT_NE(e.message().find("empty"), std::string::npos) << e.what();
  }
}

TEST_F(ScenarioFiles, LoadScenarioReportsTheFilePathInParseErrors) {
  const std::string path = (dir_ / "typo.toml").string();
  std::ofstream(path) << Text(Replace(Base(), 3, "dtt_s = 1.0"));
  try {
    LoadScenario(path);
    ADD_FAILURE() << "loaded a file with an unknown key";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), 3);
    EXPECT_EQ(e.key(), "dtt_s");
    EXPECT_EQ(std::string(e.what()).rfind(path + ":3:", 0), 0u) << e.what();
  }
}

TEST(ParseScenario, SupervisorTableSetsThePolicyAndTheParametersItNames) {
  const Scenario plain = ParseScenario(Text(Base()), "good.toml");
  EXPECT_TRUE(plain.supervisor.empty());
  const Scenario sc = ParseScenario(
      Text(Insert(Base(), 13, "[supervisor]\npolicy = \"transient:pinn\"\nrest_s = 120\noscillation_count = 8")),
      "good.toml");
  ASSERT_TRUE(sc.supervisor.policy.has_value());
  EXPECT_EQ(*sc.supervisor.policy, "transient:pinn");
  EXPECT_EQ(sc.supervisor.policy_where, "good.toml:14:10");
  EXPECT_EQ(sc.supervisor.where.rfind("good.toml:13:", 0), 0u) << sc.supervisor.where;
  ASSERT_EQ(sc.supervisor.values.size(), 2u);
  EXPECT_EQ(sc.supervisor.values.at("rest_s"), 120.0);
  EXPECT_EQ(sc.supervisor.values.at("oscillation_count"), 8.0);
  // The other sections are untouched.
  EXPECT_EQ(sc.kpi.from_s, plain.kpi.from_s);
}

TEST(ParseScenario, FallbackTableSetsOnlyTheKeysItNames) {
  const Scenario plain = ParseScenario(Text(Base()), "good.toml");
  EXPECT_TRUE(plain.fallback.empty());
  const Scenario sc = ParseScenario(
      Text(Insert(Base(), 13, "[fallback]\nsubstitute = true\nt_hold_s = 30\noperator_clear_steps = 20")), "good.toml");
  EXPECT_EQ(sc.fallback.values, (std::map<std::string, double>{
                                    {"substitute", 1.0}, {"t_hold_s", 30.0}, {"operator_clear_steps", 20.0}}));
  EXPECT_EQ(sc.fallback.where.rfind("good.toml:13:", 0), 0u) << sc.fallback.where;
  const Scenario partial = ParseScenario(Text(Insert(Base(), 13, "[fallback]\nsubstitute = false")), "good.toml");
  EXPECT_EQ(partial.fallback.values, (std::map<std::string, double>{{"substitute", 0.0}}));
  // The same table alone in a file.
  const FallbackSpec file = ParseFallbackFile("[fallback]\nt_hold_s = 10\n", "f.toml");
  EXPECT_EQ(file.values, (std::map<std::string, double>{{"t_hold_s", 10.0}}));
  EXPECT_EQ(file.where, "f.toml:1:1");
}

TEST(ParseScenario, ABooleanKeyTakesTrueOrFalseOnly) {
  for (const char* bad : {"1", "0", "\"true\"", "1.0", "[true]"}) {
    try {
      ParseFallbackFile(std::string("[fallback]\nsubstitute = ") + bad + "\n", "f.toml");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ScenarioError& e) {
      EXPECT_EQ(e.file(), "f.toml") << e.what();
      EXPECT_EQ(e.line(), 2) << e.what();
      EXPECT_EQ(e.column(), 14) << e.what();
      EXPECT_EQ(e.key(), "fallback.substitute") << e.what();
      EXPECT_NE(e.message().find("expected true or false, got "), std::string::npos) << e.what();
    }
  }
}

TEST(SupervisorSpec, OverlayTakesTheOverridesPolicyAndValues) {
  SupervisorSpec base;
  base.policy = "simplex:pinn";
  base.policy_where = "a.toml:2:10";
  base.values = {{"rest_s", 100.0}, {"hysteresis", 0.1}};
  SupervisorSpec over;
  over.values = {{"rest_s", 200.0}};
  const SupervisorSpec a = base.Overlay(over);
  EXPECT_EQ(*a.policy, "simplex:pinn");  // over sets no policy
  EXPECT_EQ(a.values.at("rest_s"), 200.0);
  EXPECT_EQ(a.values.at("hysteresis"), 0.1);
  over.policy = "fixed:pi";
  over.policy_where = "b.toml:2:10";
  const SupervisorSpec b = base.Overlay(over);
  EXPECT_EQ(*b.policy, "fixed:pi");
  EXPECT_EQ(b.policy_where, "b.toml:2:10");
}

TEST(ParsePolicyFile, OneSupervisorTableAndNothingElse) {
  const SupervisorSpec spec = ParsePolicyFile("[supervisor]\npolicy = \"predicted-cost\"\ncost_floor = 0.1\n", "p.toml");
  EXPECT_EQ(*spec.policy, "predicted-cost");
  EXPECT_EQ(spec.values.at("cost_floor"), 0.1);
  auto refused = [](const std::string& text, int line, const std::string& key) {
    try {
      ParsePolicyFile(text, "p.toml");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const ScenarioError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_EQ(e.key(), key) << e.what();
    }
  };
  refused("name = \"x\"\n[supervisor]\npolicy = \"fixed:pi\"\n", 1, "name");
  refused("policy = \"fixed:pi\"\n", 1, "policy");
  refused("", 1, "supervisor");
  refused("[supervisor]\nmin_dwell_s = -1\n", 2, "supervisor.min_dwell_s");
  refused("[supervisor\n", 1, "");
  EXPECT_THROW(LoadPolicyFile("/nonexistent/policy.toml"), ScenarioError);
  // A directory is named as one, not read as an empty file.
  for (auto load : {+[](const std::string& p) { LoadPolicyFile(p); }, +[](const std::string& p) { LoadScenario(p); }}) {
    try {
      load(kScenarioDir.string());
      ADD_FAILURE() << "a directory was accepted";
    } catch (const ScenarioError& e) {
      EXPECT_NE(e.message().find("is a directory"), std::string::npos) << e.what();
    }
  }
}

// [models] (docs/scenarios.md, "Model files"): a relative path is taken
// from the folder of the file that names it, an absolute one as it is; the
// keys are checked for type, emptiness and name, naming the line.
TEST(ParseScenario, ModelsTableResolvesAPathAgainstTheFilesFolder) {
  const Scenario sc = ParseScenario(Text(Base()) + "[models]\nreduced_model = \"m/a.toml\"\nlstm_model = \"/abs/l.json\"\n",
                                    "/units/u3/scenario.toml");
  ASSERT_TRUE(sc.supervisor.models.reduced_model);
  EXPECT_EQ(*sc.supervisor.models.reduced_model, "/units/u3/m/a.toml");
  EXPECT_EQ(*sc.supervisor.models.lstm_model, "/abs/l.json");
  EXPECT_NE(sc.supervisor.models.reduced_model_where.find("/units/u3/scenario.toml:"), std::string::npos);
  EXPECT_TRUE(sc.supervisor.empty());  // a [models] table sets no supervisor parameter
  const Scenario none = ParseScenario(Text(Base()), "s.toml");
  EXPECT_TRUE(none.supervisor.models.empty());
  for (const auto& [table, key] : std::vector<std::pair<std::string, std::string>>{
           {Text(Base()) + "[models]\nreduced_model = 3\n", "models.reduced_model"},
           {Text(Base()) + "[models]\nlstm_model = \"\"\n", "models.lstm_model"},
           {Text(Base()) + "[models]\nreduced = \"a.toml\"\n", "models.reduced"},
           {"models = \"a.toml\"\n" + Text(Base()), "models"}}) {
    try {
      ParseScenario(table, "s.toml");
      ADD_FAILURE() << "accepted: " << table;
    } catch (const ScenarioError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
    }
  }
}

TEST(ParsePolicyFile, AModelsTableAloneOrBesideTheSupervisorsAndTheOverlayTakesTheOverridesFiles) {
  const SupervisorSpec alone = ParsePolicyFile("[models]\nlstm_model = \"l.json\"\n", "dir/p.toml");
  EXPECT_FALSE(alone.policy);
  EXPECT_EQ(*alone.models.lstm_model, "dir/l.json");
  EXPECT_FALSE(alone.models.reduced_model);
  const SupervisorSpec both =
      ParsePolicyFile("[supervisor]\npolicy = \"fixed:pi\"\n[models]\nreduced_model = \"r.toml\"\n", "p.toml");
  EXPECT_EQ(*both.policy, "fixed:pi");
  EXPECT_EQ(*both.models.reduced_model, "r.toml");
  const SupervisorSpec over = both.Overlay(alone);  // the policy file's over a scenario's: per key
  EXPECT_EQ(*over.models.reduced_model, "r.toml");
  EXPECT_EQ(*over.models.lstm_model, "dir/l.json");
  EXPECT_EQ(over.models.lstm_model_where, alone.models.lstm_model_where);
}

TEST(ParsePolicyFile, AKeyWithChoicesTakesOneOfItsNamesAndHoldsItsIndex) {
  EXPECT_EQ(ParsePolicyFile("[supervisor]\npinn_physics_residual = \"applied\"\n", "p.toml").values.at(
                "pinn_physics_residual"),
            0.0);
  EXPECT_EQ(ParsePolicyFile("[supervisor]\npinn_physics_residual = \"command\"\n", "p.toml").values.at(
                "pinn_physics_residual"),
            1.0);
  for (const char* bad : {"1", "\"Command\"", "\"cmd\"", "true"}) {
    try {
      ParsePolicyFile(std::string("[supervisor]\npinn_physics_residual = ") + bad + "\n", "p.toml");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ScenarioError& e) {
      EXPECT_EQ(e.line(), 2) << e.what();
      EXPECT_EQ(e.key(), "supervisor.pinn_physics_residual") << e.what();
      EXPECT_NE(e.message().find("\"applied\", \"command\""), std::string::npos) << e.what();
    }
  }
  const auto& keys = DeclaredParameterKeys(ParameterSet::kSupervisor);
  EXPECT_EQ(ParameterKeyChoices(keys.back()), (std::vector<std::string>{"applied", "command"}));
  EXPECT_TRUE(ParameterKeyChoices(keys.front()).empty());
}

TEST(ParsePolicyFile, RangesUnitsAndWholeNumbersComeFromTheDeclaredKeys) {
  auto refused = [](const std::string& line, const std::string& key, const std::string& fragment) {
    try {
      ParsePolicyFile("[supervisor]\n" + line + "\n", "p.toml");
      ADD_FAILURE() << "accepted: " << line;
    } catch (const ScenarioError& e) {
      EXPECT_EQ(e.file(), "p.toml") << e.what();
      EXPECT_EQ(e.line(), 2) << e.what();
      EXPECT_EQ(e.key(), "supervisor." + key) << e.what();
      EXPECT_NE(e.message().find(fragment), std::string::npos) << e.what();
    }
  };
  refused("min_dwell_s = 90000", "min_dwell_s", "value 90000 outside [0, 86400] s (predicted-cost: minimum dwell)");
  refused("hysteresis = 1", "hysteresis", "outside [0, 0.99] (predicted-cost: relative margin)");  // no unit: "-"
  refused("oscillation_count = 6.0", "oscillation_count", "expected an integer, got a float");
  refused("oscillation_count = 1", "oscillation_count", "outside [2, 1000]");
  refused("pinn_stability_margin = 0.5", "pinn_stability_margin", "outside [1, 100] and not 0 (off)");
  refused("oscillation_amplitude_c = \"small\"", "oscillation_amplitude_c", "expected a number, got a string");
  EXPECT_EQ(ParsePolicyFile("[supervisor]\npinn_stability_margin = 0\n", "p.toml").values.at("pinn_stability_margin"),
            0.0);
  EXPECT_EQ(ParsePolicyFile("[supervisor]\npinn_stability_margin = 2\n", "p.toml").values.at("pinn_stability_margin"),
            2.0);
}

TEST(CheckParameterValue, SaysWhatIsWrongOrNothing) {
  const ParameterKey count{"n", "steps", 1.0, 10.0, true, "a count"};
  EXPECT_EQ(CheckParameterValue(count, 1.0), "");
  EXPECT_EQ(CheckParameterValue(count, 10.0), "");
  EXPECT_EQ(CheckParameterValue(count, 11.0), "value 11 outside [1, 10] steps (a count)");
  EXPECT_EQ(CheckParameterValue(count, 2.5), "value 2.5 is not a whole number (a count)");
  EXPECT_NE(CheckParameterValue(count, std::nan("")), "");
  const ParameterKey off{"m", "-", 1.0, 100.0, false, "a margin", nullptr, true};
  EXPECT_EQ(CheckParameterValue(off, 0.0), "");
  EXPECT_EQ(CheckParameterValue(off, 0.5), "value 0.5 outside [1, 100] and not 0 (off) (a margin)");
}

TEST(DeclaredParameterKeys, AProgramWithoutTheSupervisorsTableAcceptsOnlyThePolicy) {
  DeclareParameterKeys(ParameterSet::kSupervisor, &NoKeys);
  EXPECT_EQ(*ParsePolicyFile("[supervisor]\npolicy = \"fixed:pi\"\n", "p.toml").policy, "fixed:pi");
  try {
    ParsePolicyFile("[supervisor]\nrest_s = 120\n", "p.toml");
    ADD_FAILURE() << "accepted a key nobody declared";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.key(), "supervisor.rest_s") << e.what();
    EXPECT_NE(e.message().find("unknown key (allowed here: policy)"), std::string::npos) << e.what();
  }
  DeclareParameterKeys(ParameterSet::kSupervisor, &StandInKeys);
  EXPECT_EQ(ParsePolicyFile("[supervisor]\nrest_s = 120\n", "p.toml").values.at("rest_s"), 120.0);
}

TEST(DeclaredParameterKeys, EachSetHasItsOwnKeys) {
  // A [supervisor] key is not a [fallback] one, and a program without the
  // fallback's table accepts none.
  try {
    ParseFallbackFile("[fallback]\nrest_s = 120\n", "f.toml");
    ADD_FAILURE() << "accepted a [supervisor] key in [fallback]";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.key(), "fallback.rest_s") << e.what();
  }
  DeclareParameterKeys(ParameterSet::kFallback, &NoKeys);
  try {
    ParseFallbackFile("[fallback]\nt_hold_s = 30\n", "f.toml");
    ADD_FAILURE() << "accepted a key nobody declared";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.key(), "fallback.t_hold_s") << e.what();
    EXPECT_NE(e.message().find("unknown key (none allowed here)"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(ParseFallbackFile("[fallback]\n", "f.toml").empty());
  DeclareParameterKeys(ParameterSet::kFallback, &StandInFallbackKeys);
  EXPECT_EQ(ParseFallbackFile("[fallback]\nt_hold_s = 30\n", "f.toml").values.at("t_hold_s"), 30.0);
  EXPECT_STREQ(ToString(ParameterSet::kSupervisor), "supervisor");
  EXPECT_STREQ(ToString(ParameterSet::kFallback), "fallback");
}

TEST(ParameterMarkdownRow, WritesEachKindOfKey) {
  EXPECT_EQ(ParameterMarkdownHeader(), "| key | type | range | default | what |\n|---|---|---|---|---|\n");
  const ParameterKey hold{"t_hold_s", "s", 0.0, 86400.0, false, "longest hold"};
  EXPECT_EQ(ParameterMarkdownRow(hold, 60.0), "| `t_hold_s` | number | 0..86400 s | 60 | longest hold |\n");
  const ParameterKey steps{"n", "steps", 1.0, 1.0e7, true, "a count"};
  EXPECT_EQ(ParameterMarkdownRow(steps, 60.0), "| `n` | integer | 1..1e7 steps | 60 | a count |\n");
  const ParameterKey on_off{"check", "-", 0.0, 1.0, true, "a 0/1 switch"};
  EXPECT_EQ(ParameterMarkdownRow(on_off, 1.0), "| `check` | integer | 0 or 1 | 1 | a 0/1 switch |\n");
  const ParameterKey boolean{"substitute", "-", 0.0, 1.0, true, "a switch", nullptr, false, true};
  EXPECT_EQ(ParameterMarkdownRow(boolean, 0.0), "| `substitute` | boolean | true, false | false | a switch |\n");
  EXPECT_EQ(ParameterMarkdownRow(boolean, 1.0), "| `substitute` | boolean | true, false | true | a switch |\n");
  const ParameterKey off{"m", "-", 1.0, 100.0, false, "a margin, 0 off", nullptr, true};
  EXPECT_EQ(ParameterMarkdownRow(off, 1.3), "| `m` | number | 0, or 1..100 | 1.3 | a margin, 0 off |\n");
  const ParameterKey small{"e", "degC", 1.0e-6, 10.0, false, "a move"};
  EXPECT_EQ(ParameterMarkdownRow(small, 0.05), "| `e` | number | 1e-6..10 degC | 0.05 | a move |\n");
  const ParameterKey choice{"r", "-", 0.0, 1.0, true, "which", "applied,command"};
  EXPECT_EQ(ParameterMarkdownRow(choice, 1.0),
            "| `r` | string | `\"applied\"` or `\"command\"` | `\"command\"` | which |\n");
}

}  // namespace
}  // namespace hrsg::scenarios
