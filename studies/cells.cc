#include "studies/cells.h"

#include <nlohmann/json.hpp>
#include <stdexcept>

#include "formats/json_rule.h"
#include "supervisor/run_log.h"

namespace hrsg::studies {

std::filesystem::path ResetCells(const std::filesystem::path& out) {
  const std::filesystem::path cells = out / kCellsFolder;
  std::filesystem::remove_all(cells);
  std::filesystem::create_directories(cells);
  return cells;
}

void WriteCell(const std::filesystem::path& cells, const std::string& stem, const std::string& json) {
  std::string text = json;
  if (text.empty() || text.back() != '\n') text += '\n';
  supervisor::WriteFileAtomically(cells / (stem + ".json"), text);
}

namespace {

using Json = nlohmann::ordered_json;

[[noreturn]] void Bad(const std::string& where, const std::string& key, const std::string& why) {
  throw std::runtime_error(where + ": key '" + key + "': " + why);
}

const Json& At(const Json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) Bad(where, key, "missing");
  return j.at(key);
}

double Number(const Json& j, const char* key, const std::string& where) {
  const auto v = formats::DoubleFromJson(At(j, key, where));
  if (!v) Bad(where, key, "not a number");
  return *v;
}

std::optional<double> OptNumber(const Json& j, const char* key, const std::string& where) {
  const Json& v = At(j, key, where);
  if (v.is_null()) return std::nullopt;
  return Number(j, key, where);
}

template <class T>
T Integer(const Json& j, const char* key, const std::string& where) {
  const Json& v = At(j, key, where);
  if (!v.is_number_integer()) Bad(where, key, "not an integer");
  return v.get<T>();
}

bool Bool(const Json& j, const char* key, const std::string& where) {
  const Json& v = At(j, key, where);
  if (!v.is_boolean()) Bad(where, key, "not true or false");
  return v.get<bool>();
}

std::string Text(const Json& j, const char* key, const std::string& where) {
  const Json& v = At(j, key, where);
  if (!v.is_string()) Bad(where, key, "not a string");
  return v.get<std::string>();
}

}  // namespace

std::string RunCellJson(const supervisor::RunResult& r, bool trace) {
  if (!trace) return supervisor::KpisJson(r);
  Json j = Json::parse(supervisor::KpisJson(r));
  Json t;
  t["f_true_at_alarm_kg_s"] =
      r.fault.f_true_at_alarm_kg_s ? formats::NumberJson(*r.fault.f_true_at_alarm_kg_s) : Json(nullptr);
  Json e = Json::array();
  for (double v : r.fault.sizing_error_since_alarm_kg_s) e.push_back(formats::NumberJson(v));
  t["sizing_error_since_alarm_kg_s"] = e;
  j["trace"] = t;
  return formats::DumpJson(j, 2);
}

supervisor::RunResult RunResultFromCell(const std::string& text, const std::string& where) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const nlohmann::json::exception& ex) {
    throw std::runtime_error(where + ": not JSON (" + ex.what() + ")");
  }
  supervisor::RunResult r;
  r.scenario = Text(j, "scenario", where);
  r.policy = Text(j, "policy", where);
  r.plant = Text(j, "plant", where);
  r.accommodate = j.contains("accommodate") && Bool(j, "accommodate", where);
  r.anti_windup = !j.contains("anti_windup") || Bool(j, "anti_windup", where);
  r.seed = Integer<std::uint64_t>(j, "seed", where);
  r.steps = Integer<long>(j, "steps", where);
  r.kpis.iae_c_s = Number(j, "iae_c_s", where);
  r.kpis.max_overshoot_c = Number(j, "max_overshoot_c", where);
  r.kpis.settling_time_s = OptNumber(j, "settling_time_s", where);
  r.kpis.control_effort_variance = Number(j, "control_effort_variance", where);
  r.kpis.max_undershoot_c = Number(j, "max_undershoot_c", where);
  r.kpis.time_outside_5c_s = Number(j, "time_outside_5c_s", where);
  r.switch_count = Integer<int>(j, "switch_count", where);
  const Json& active = At(j, "time_active_s", where);
  if (!active.is_object()) Bad(where, "time_active_s", "not an object");
  for (const auto& [k, v] : active.items()) r.time_active_s[k] = Number(active, k.c_str(), where);
  if (j.contains("replay")) Bad(where, "replay", "a replay is not a study cell");
  const Json& f = At(j, "fault", where);
  const std::string fw = where + ": fault";
  r.fault.detected = Bool(f, "detected", fw);
  r.fault.onset_s = OptNumber(f, "onset_s", fw);
  r.fault.alarm_time_s = OptNumber(f, "alarm_time_s", fw);
  r.fault.detection_delay_s = OptNumber(f, "detection_delay_s", fw);
  r.fault.false_alarms = Integer<int>(f, "false_alarms", fw);
  r.fault.alarms = Integer<int>(f, "alarms", fw);
  r.fault.f_hat_final_kg_s = Number(f, "f_hat_final_kg_s", fw);
  r.fault.f_hat_sd_final_kg_s = Number(f, "f_hat_sd_final_kg_s", fw);
  r.fault.f_true_kg_s = Number(f, "f_true_kg_s", fw);
  r.fault.sizing_time_s = OptNumber(f, "sizing_time_s", fw);
  r.fault.f_hat_sizing_kg_s = OptNumber(f, "f_hat_sizing_kg_s", fw);
  r.fault.f_true_sizing_kg_s = OptNumber(f, "f_true_sizing_kg_s", fw);
  r.fault.ground_truth = Bool(f, "ground_truth", fw);
  r.fault.first_alarm_s = OptNumber(f, "first_alarm_s", fw);
  r.log_issues = Integer<int>(j, "log_issues", where);
  r.log_records_lost = Integer<std::uint64_t>(j, "log_records_lost", where);
  if (!j.contains("trace")) return r;
  const Json& t = At(j, "trace", where);
  const std::string tw = where + ": trace";
  r.fault.f_true_at_alarm_kg_s = OptNumber(t, "f_true_at_alarm_kg_s", tw);
  const Json& e = At(t, "sizing_error_since_alarm_kg_s", tw);
  if (!e.is_array()) Bad(tw, "sizing_error_since_alarm_kg_s", "not a list");
  for (const auto& v : e) {
    const auto d = formats::DoubleFromJson(v);
    if (!d) Bad(tw, "sizing_error_since_alarm_kg_s", "holds something that is not a number");
    r.fault.sizing_error_since_alarm_kg_s.push_back(*d);
  }
  return r;
}

}  // namespace hrsg::studies
