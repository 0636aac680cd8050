// Tests of the sensor-fault kinds of scenarios/scenario: every kind loads with
// its parameters, and every bad sensor-fault table is refused with a message
// naming the file, the line, the column and the key.
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "scenarios/scenario.h"

namespace hrsg::scenarios {
namespace {

using Lines = std::vector<std::string>;

// A valid scenario with one sensor fault, one statement per line.
Lines Base() {
  return {
      "name = \"s\"",                    // 1
      "duration_s = 100.0",              // 2
      "dt_s = 1.0",                      // 3
      "[signals]",                       // 4
      "setpoint_c = [[0, 515.0]]",       // 5
      "exhaust_temp_c = [[0, 530.0]]",   // 6
      "steam_flow_kg_s = [[0, 65.0]]",   // 7
      "[[faults]]",                      // 8
      "kind = \"sensor_nan\"",           // 9
      "channel = \"y\"",                 // 10
      "start_s = 10.0",                  // 11
      "end_s = 20.0",                    // 12
  };
}
std::string Text(const Lines& l) {
  std::string s;
  for (const auto& x : l) {
    s += x;
    s += "\n";
  }
  return s;
}
Lines Replace(Lines l, int line, const std::string& text) {
  l.at(static_cast<size_t>(line - 1)) = text;
  return l;
}
Lines Append(Lines l, const std::string& text) {
  l.push_back(text);
  return l;
}
Lines Remove(Lines l, int line) {
  l.erase(l.begin() + (line - 1));
  return l;
}

TEST(SensorFaults, EveryKindLoadsWithItsParameters) {
  const std::string text = R"(name = "all"
duration_s = 4000.0
dt_s = 1.0
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "sensor_nan"
channel = "y"
start_s = 1500.0
end_s = 1510.0
[[faults]]
kind = "sensor_inf"
channel = "steam_flow"
start_s = 100.0
end_s = 110.0
sign = -1
[[faults]]
kind = "sensor_out_of_range"
channel = "x2"
start_s = 200.0
end_s = 230.0
value = 2000.0
[[faults]]
kind = "sensor_frozen"
channel = "y"
start_s = 2000.0
end_s = 2300.0
[[faults]]
kind = "sensor_spike"
channel = "y"
start_s = 1800.0
size = 50.0
[[faults]]
kind = "sensor_drift"
channel = "t_in"
start_s = 300.0
rate_per_s = -0.0016666666666666668
[[faults]]
kind = "sensor_dropout"
channel = "t_gt"
start_s = 400.0
end_s = 401.0
[[faults]]
kind = "valve_leak"
start_s = 1000.0
size_kg_s = 0.1
)";
  const Scenario sc = ParseScenario(text, "all.toml");
  ASSERT_EQ(sc.faults.size(), 8u);
  EXPECT_EQ(sc.faults[0].kind, FaultKind::kSensorNaN);
  EXPECT_EQ(sc.faults[0].channel, SensorChannel::kY);
  EXPECT_EQ(sc.faults[0].end_s, 1510.0);
  EXPECT_EQ(sc.faults[1].kind, FaultKind::kSensorInf);
  EXPECT_EQ(sc.faults[1].channel, SensorChannel::kSteamFlow);
  EXPECT_EQ(sc.faults[1].sign, -1);
  EXPECT_EQ(sc.faults[2].kind, FaultKind::kSensorOutOfRange);
  EXPECT_EQ(sc.faults[2].value, 2000.0);
  EXPECT_EQ(sc.faults[3].kind, FaultKind::kSensorFrozen);
  EXPECT_EQ(sc.faults[4].kind, FaultKind::kSensorSpike);
  EXPECT_EQ(sc.faults[4].size, 50.0);
  EXPECT_EQ(sc.faults[5].kind, FaultKind::kSensorDrift);
  EXPECT_EQ(sc.faults[5].channel, SensorChannel::kTin);
  EXPECT_DOUBLE_EQ(sc.faults[5].rate_per_s, -0.1 / 60.0);
  EXPECT_EQ(sc.faults[6].kind, FaultKind::kSensorDropout);
  EXPECT_EQ(sc.faults[6].channel, SensorChannel::kTgt);
  // Sensor faults are not leaks.
  EXPECT_EQ(sc.LeakAt(1500.0), 0.1);
  EXPECT_EQ(sc.FirstLeakOnset(), 1000.0);
  for (const auto& f : sc.faults) EXPECT_EQ(IsSensorFault(f.kind), f.kind != FaultKind::kValveLeak);
  EXPECT_EQ(ToString(FaultKind::kSensorOutOfRange), "sensor_out_of_range");
  EXPECT_EQ(ToString(SensorChannel::kSteamFlow), "steam_flow");
}

TEST(SensorFaults, BaseTextIsValidAndSignDefaultsToPlus) {
  const Scenario sc = ParseScenario(Text(Base()), "good.toml");
  ASSERT_EQ(sc.faults.size(), 1u);
  EXPECT_EQ(sc.faults[0].kind, FaultKind::kSensorNaN);
  const Scenario inf = ParseScenario(Text(Replace(Base(), 9, "kind = \"sensor_inf\"")), "good.toml");
  EXPECT_EQ(inf.faults[0].sign, 1);
}

struct BadCase {
  const char* what;
  Lines lines;
  int line;
  int column;
  std::string key;
  std::string message;
};

TEST(SensorFaults, EachBadTableGivesItsOwnMessageNamingFileLineColumnAndKey) {
  const std::vector<BadCase> cases = {
      {"missing channel", Remove(Base(), 10), 8, 1, "faults[0].channel", "missing required key"},
      {"unknown channel", Replace(Base(), 10, "channel = \"pressure\""), 10, 11, "faults[0].channel",
       "unknown channel 'pressure'"},
      {"numeric channel", Replace(Base(), 10, "channel = 3"), 10, 11, "faults[0].channel", "expected a string"},
      {"leak key on a sensor fault", Append(Base(), "size_kg_s = 0.1"), 13, 13, "faults[0].size_kg_s", "unknown key"},
      {"channel on a leak", Replace(Replace(Base(), 9, "kind = \"valve_leak\""), 12, "size_kg_s = 0.1"), 10, 11,
       "faults[0].channel", "unknown key"},
      {"sign on a nan fault", Append(Base(), "sign = -1"), 13, 8, "faults[0].sign", "unknown key"},
      {"sign 2", Append(Replace(Base(), 9, "kind = \"sensor_inf\""), "sign = 2"), 13, 8, "faults[0].sign",
       "expected 1 or -1"},
      {"sign as text", Append(Replace(Base(), 9, "kind = \"sensor_inf\""), "sign = \"-\""), 13, 8, "faults[0].sign",
       "expected 1 or -1"},
      {"out of range without value", Replace(Base(), 9, "kind = \"sensor_out_of_range\""), 8, 1, "faults[0].value",
       "missing required key"},
      {"out of range nan value", Append(Replace(Base(), 9, "kind = \"sensor_out_of_range\""), "value = nan"), 13, 9,
       "faults[0].value", "finite"},
      {"spike without size", Remove(Replace(Base(), 9, "kind = \"sensor_spike\""), 12), 8, 1, "faults[0].size",
       "missing required key"},
      {"spike with end_s", Append(Replace(Base(), 9, "kind = \"sensor_spike\""), "size = 50.0"), 12, 9, "faults[0].end_s",
       "unknown key"},
      {"zero spike", Append(Remove(Replace(Base(), 9, "kind = \"sensor_spike\""), 12), "size = 0.0"), 12, 8,
       "faults[0].size", "must not be 0"},
      {"drift without rate", Replace(Base(), 9, "kind = \"sensor_drift\""), 8, 1, "faults[0].rate_per_s",
       "missing required key"},
      {"absurd drift", Append(Replace(Base(), 9, "kind = \"sensor_drift\""), "rate_per_s = 1e6"), 13, 14,
       "faults[0].rate_per_s", "outside"},
      {"sensor fault after the end", Replace(Base(), 11, "start_s = 500.0"), 11, 11, "faults[0].start_s", "outside"},
      {"sensor fault ending before it starts", Replace(Base(), 12, "end_s = 5.0"), 12, 9, "faults[0].end_s",
       "after start_s"},
      {"misspelt kind", Replace(Base(), 9, "kind = \"sensor_nan_\""), 9, 8, "faults[0].kind",
       "unknown fault kind 'sensor_nan_'"},
  };
  std::set<std::string> messages;
  for (const BadCase& c : cases) {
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
      std::string prefix = "bad.toml:";
      prefix += std::to_string(c.line);
      prefix += ":";
      prefix += std::to_string(c.column);
      prefix += ":";
      EXPECT_EQ(what.rfind(prefix, 0), 0u) << what;
      EXPECT_TRUE(messages.insert(what).second) << "same message as another case: " << what;
    }
  }
}

TEST(SensorFaults, UnknownKindListsTheSensorKinds) {
  try {
    ParseScenario(Text(Replace(Base(), 9, "kind = \"sensor_bias\"")), "bad.toml");
    ADD_FAILURE() << "accepted sensor_bias";
  } catch (const ScenarioError& e) {
    const std::string what = e.what();
    for (const char* k : {"valve_leak", "sensor_nan", "sensor_inf", "sensor_out_of_range", "sensor_frozen", "sensor_spike",
                          "sensor_drift", "sensor_dropout"})
      EXPECT_NE(what.find(k), std::string::npos) << k << " in " << what;
  }
}

}  // namespace
}  // namespace hrsg::scenarios
