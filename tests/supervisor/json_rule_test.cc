// T37 for the JSON hrsg writes outside the logs (formats/json_rule.h):
// a non-finite KPI is the string "NaN", "Infinity" or "-Infinity", like the
// logs' NonFiniteName(); every line passes a strict parser; null is kept for
// a value that does not exist; readers take both forms back.
#include "formats/json_rule.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// A result with NaN, +Inf and -Inf forced into every double KPI.
RunResult NonFiniteResult() {
  RunResult r;
  r.scenario = "forced";
  r.policy = "fixed:pi";
  r.plant = "reduced";
  r.steps = 10;
  r.kpis.iae_c_s = kNaN;
  r.kpis.max_overshoot_c = kInf;
  r.kpis.settling_time_s = -kInf;
  r.kpis.control_effort_variance = kNaN;
  r.kpis.max_undershoot_c = -kInf;
  r.kpis.time_outside_5c_s = kInf;
  r.time_active_s = {{"pi", kNaN}, {"pinn", kInf}};
  r.fault.onset_s = kNaN;
  r.fault.alarm_time_s = kInf;
  r.fault.detection_delay_s = -kInf;
  r.fault.f_hat_final_kg_s = kNaN;
  r.fault.f_hat_sd_final_kg_s = kInf;
  r.fault.f_true_kg_s = -kInf;
  r.fault.sizing_time_s = kNaN;
  r.fault.f_hat_sizing_kg_s = kInf;
  r.fault.f_true_sizing_kg_s = -kInf;
  r.fault.first_alarm_s = kNaN;
  return r;
}

TEST(JsonRule, ForcedNonFiniteKpisAreStringsInStrictJson) {
  const std::string text = KpisJson(NonFiniteResult());
  // Every line of the file is part of one strict document; parse it strictly.
  nlohmann::json k;
  ASSERT_NO_THROW(k = nlohmann::json::parse(text)) << text;
  EXPECT_EQ(k.at("iae_c_s"), "NaN");
  EXPECT_EQ(k.at("max_overshoot_c"), "Infinity");
  EXPECT_EQ(k.at("settling_time_s"), "-Infinity");
  EXPECT_EQ(k.at("control_effort_variance"), "NaN");
  EXPECT_EQ(k.at("max_undershoot_c"), "-Infinity");
  EXPECT_EQ(k.at("time_outside_5c_s"), "Infinity");
  EXPECT_EQ(k.at("time_active_s").at("pi"), "NaN");
  EXPECT_EQ(k.at("time_active_s").at("pinn"), "Infinity");
  const auto& f = k.at("fault");
  EXPECT_EQ(f.at("onset_s"), "NaN");
  EXPECT_EQ(f.at("alarm_time_s"), "Infinity");
  EXPECT_EQ(f.at("detection_delay_s"), "-Infinity");
  EXPECT_EQ(f.at("f_hat_final_kg_s"), "NaN");
  EXPECT_EQ(f.at("f_hat_sd_final_kg_s"), "Infinity");
  EXPECT_EQ(f.at("f_true_kg_s"), "-Infinity");
  EXPECT_EQ(f.at("sizing_time_s"), "NaN");
  EXPECT_EQ(f.at("f_hat_sizing_kg_s"), "Infinity");
  EXPECT_EQ(f.at("f_true_sizing_kg_s"), "-Infinity");
  EXPECT_EQ(f.at("first_alarm_s"), "NaN");
  // No silent null (every optional here has a value) and no C-library spelling.
  EXPECT_EQ(text.find("null"), std::string::npos) << text;
  std::istringstream lines(text);
  for (std::string l; std::getline(lines, l);)
    for (const char* bad : {": nan", ": inf", ": -nan", ": -inf"}) EXPECT_EQ(l.find(bad), std::string::npos) << l;
}

TEST(JsonRule, NullStillMeansNoValue) {
  RunResult r;
  r.kpis.settling_time_s.reset();  // never settled
  const nlohmann::json k = nlohmann::json::parse(KpisJson(r));
  EXPECT_TRUE(k.at("settling_time_s").is_null());
  EXPECT_TRUE(k.at("fault").at("alarm_time_s").is_null());
  EXPECT_EQ(k.at("log_issues"), 0);
  EXPECT_EQ(k.at("log_records_lost"), 0);
}

TEST(JsonRule, ReadersTakeBothFormsBack) {
  nlohmann::ordered_json j = {{"a", kNaN}, {"b", {kInf, -kInf, 1.5}}, {"c", nullptr}, {"d", "text"}, {"e", 2}};
  formats::StringifyNonFinite(j);
  const nlohmann::json back = nlohmann::json::parse(j.dump());  // strict
  EXPECT_EQ(back.at("a"), "NaN");
  EXPECT_EQ(back.at("b").at(0), "Infinity");
  EXPECT_EQ(back.at("b").at(1), "-Infinity");
  EXPECT_TRUE(std::isnan(*formats::DoubleFromJson(back.at("a"))));
  EXPECT_EQ(*formats::DoubleFromJson(back.at("b").at(0)), kInf);
  EXPECT_EQ(*formats::DoubleFromJson(back.at("b").at(1)), -kInf);
  EXPECT_EQ(*formats::DoubleFromJson(back.at("b").at(2)), 1.5);
  EXPECT_EQ(*formats::DoubleFromJson(back.at("e")), 2.0);
  EXPECT_FALSE(formats::DoubleFromJson(back.at("c")).has_value()) << "null is no value";
  EXPECT_FALSE(formats::DoubleFromJson(back.at("d")).has_value()) << "another string is not a number";
  EXPECT_EQ(formats::NumberJson(-kInf), "-Infinity");
  EXPECT_EQ(formats::NumberJson(0.1).get<double>(), 0.1);
}

}  // namespace
}  // namespace hrsg::supervisor
