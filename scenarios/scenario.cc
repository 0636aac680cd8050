#include "scenarios/scenario.h"
#include "scenarios/toml_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#define TOML_EXCEPTIONS 1
#include <toml++/toml.h>

namespace hrsg::scenarios {

// ---------------------------------------------------------------- Schedule

Schedule::Schedule(std::vector<Breakpoint> points) : points_(std::move(points)) {
  for (size_t i = 0; i < points_.size(); ++i) {
    if (!std::isfinite(points_[i].t_s) || !std::isfinite(points_[i].value))
      throw std::invalid_argument("Schedule: non-finite breakpoint");
    if (i > 0 && !(points_[i].t_s > points_[i - 1].t_s))
      throw std::invalid_argument("Schedule: breakpoint times must be strictly increasing");
  }
}

double Schedule::At(double t_s) const {
  if (points_.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (t_s <= points_.front().t_s) return points_.front().value;
  if (t_s >= points_.back().t_s) return points_.back().value;
  auto hi = std::upper_bound(points_.begin(), points_.end(), t_s,
                             [](double t, const Breakpoint& b) { return t < b.t_s; });
  auto lo = hi - 1;
  const double w = (t_s - lo->t_s) / (hi->t_s - lo->t_s);
  return lo->value + w * (hi->value - lo->value);
}

// ---------------------------------------------------------------- Faults

std::string_view ToString(FaultKind k) {
  switch (k) {
    case FaultKind::kValveLeak: return "valve_leak";
    case FaultKind::kSensorNaN: return "sensor_nan";
    case FaultKind::kSensorInf: return "sensor_inf";
    case FaultKind::kSensorOutOfRange: return "sensor_out_of_range";
    case FaultKind::kSensorFrozen: return "sensor_frozen";
    case FaultKind::kSensorSpike: return "sensor_spike";
    case FaultKind::kSensorDrift: return "sensor_drift";
    case FaultKind::kSensorDropout: return "sensor_dropout";
  }
  return "unknown";
}

bool IsSensorFault(FaultKind k) { return k != FaultKind::kValveLeak; }

std::string_view ToString(SensorChannel c) {
  switch (c) {
    case SensorChannel::kY: return "y";
    case SensorChannel::kX2: return "x2";
    case SensorChannel::kTin: return "t_in";
    case SensorChannel::kTgt: return "t_gt";
    case SensorChannel::kSteamFlow: return "steam_flow";
  }
  return "unknown";
}

double FaultSpec::MagnitudeAt(double t_s) const {
  if (t_s < start_s || t_s >= end_s) return 0.0;
  if (ramp_s <= 0.0) return size;
  return size * std::min(1.0, (t_s - start_s) / ramp_s);
}

long Scenario::steps() const { return std::lround(duration_s / dt_s); }

double Scenario::LeakAt(double t_s) const {
  double f = 0.0;
  for (const auto& fault : faults)
    if (fault.kind == FaultKind::kValveLeak) f += fault.MagnitudeAt(t_s);
  return f;
}

double Scenario::FirstLeakOnset() const {
  double t = std::numeric_limits<double>::infinity();
  for (const auto& fault : faults)
    if (fault.kind == FaultKind::kValveLeak && fault.size > 0.0) t = std::min(t, fault.start_s);
  return t;
}

// ---------------------------------------------------------------- [supervisor]

SupervisorSpec SupervisorSpec::Overlay(const SupervisorSpec& over) const {
  SupervisorSpec r = *this;
  if (over.policy) {
    r.policy = over.policy;
    r.policy_where = over.policy_where;
  }
  for (const auto& [k, v] : over.values) r.values[k] = v;
  if (!over.where.empty()) r.where = over.where;
  r.models = models.Overlay(over.models);
  return r;
}

ModelsSpec ModelsSpec::Overlay(const ModelsSpec& over) const {
  ModelsSpec r = *this;
  if (over.reduced_model) {
    r.reduced_model = over.reduced_model;
    r.reduced_model_where = over.reduced_model_where;
  }
  if (over.lstm_model) {
    r.lstm_model = over.lstm_model;
    r.lstm_model_where = over.lstm_model_where;
  }
  return r;
}

// ---------------------------------------------------------------- Errors

namespace {
std::string FormatError(const std::string& file, int line, int column, const std::string& key,
                        const std::string& message) {
  std::ostringstream os;
  os << file << ":" << line << ":" << column << ": ";
  if (!key.empty()) os << "key '" << key << "': ";
  os << message;
  return os.str();
}
}  // namespace

ScenarioError::ScenarioError(std::string file, int line, int column, std::string key, std::string message)
    : std::runtime_error(FormatError(file, line, column, key, message)),
      file_(std::move(file)),
      key_(std::move(key)),
      message_(std::move(message)),
      line_(line),
      column_(column) {}

// ---------------------------------------------------------------- Loader

namespace {

/// Physical ranges a scenario value must lie in, with the reason.
struct Range {
  double lo, hi;
  const char* what;
};
constexpr Range kSetpoint{300.0, 600.0, "degC, superheated steam temperatures an HRSG runs at"};
constexpr Range kExhaust{300.0, 700.0, "degC, gas-turbine exhaust temperatures"};
constexpr Range kSteamFlow{5.0, 150.0, "kg/s, steam flows of this unit's class (nominal 65)"};
constexpr Range kLeak{0.0, 2.0, "kg/s, a leak cannot exceed the valve's full flow"};
// Sensor-fault parameters, in the channel's unit (degC or kg/s).
constexpr Range kSensorValue{-1.0e6, 1.0e6, "the reading a failed transmitter reports, finite"};
constexpr Range kSpike{-1.0e4, 1.0e4, "added to one sample"};
constexpr Range kDrift{-100.0, 100.0, "per s"};
// Any finite number (a key whose range is checked by its ParameterKey).
constexpr Range kAnyFinite{-std::numeric_limits<double>::max(), std::numeric_limits<double>::max(), "finite"};
constexpr double kMaxDuration_s = 400.0 * 86400.0;  // 400 days of simulated time

constexpr FaultKind kFaultKinds[] = {FaultKind::kValveLeak,        FaultKind::kSensorNaN,   FaultKind::kSensorInf,
                                     FaultKind::kSensorOutOfRange, FaultKind::kSensorFrozen, FaultKind::kSensorSpike,
                                     FaultKind::kSensorDrift,      FaultKind::kSensorDropout};
constexpr SensorChannel kSensorChannels[] = {SensorChannel::kY, SensorChannel::kX2, SensorChannel::kTin,
                                             SensorChannel::kTgt, SensorChannel::kSteamFlow};

/// Keys a [[faults]] table of this kind may have.
std::set<std::string> AllowedFaultKeys(FaultKind k) {
  switch (k) {
    case FaultKind::kValveLeak: return {"kind", "start_s", "size_kg_s", "ramp_s", "end_s"};
    case FaultKind::kSensorInf: return {"kind", "channel", "start_s", "end_s", "sign"};
    case FaultKind::kSensorOutOfRange: return {"kind", "channel", "start_s", "end_s", "value"};
    case FaultKind::kSensorSpike: return {"kind", "channel", "start_s", "size"};
    case FaultKind::kSensorDrift: return {"kind", "channel", "start_s", "end_s", "rate_per_s"};
    default: return {"kind", "channel", "start_s", "end_s"};
  }
}
constexpr double kMaxSteps = 5.0e7;

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void Fail(const toml::node* node, const std::string& key, const std::string& msg) const {
    int line = 1, col = 1;
    if (node) {
      line = static_cast<int>(node->source().begin.line);
      col = static_cast<int>(node->source().begin.column);
    }
    throw ScenarioError(file_, line, col, key, msg);
  }

  /// Rejects keys of `table` that are not in `allowed`.
  void OnlyKeys(const toml::table& table, const std::string& prefix, const std::set<std::string>& allowed) const {
    for (auto&& [k, v] : table) {
      const std::string name(k.str());
      if (!allowed.count(name)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        Fail(&v, prefix + name,
             list.empty() ? "unknown key (none allowed here)" : "unknown key (allowed here: " + list + ")");
      }
    }
  }

  double Number(const toml::node& node, const std::string& key, Range range) const {
    double v = 0.0;
    if (auto i = node.as_integer()) v = static_cast<double>(i->get());
    else if (auto f = node.as_floating_point()) v = f->get();
    else Fail(&node, key, std::string("expected a number, got ") + TypeName(node));
    if (!std::isfinite(v)) Fail(&node, key, "must be a finite number, got " + ToText(v));
    if (v < range.lo || v > range.hi) {
      std::ostringstream os;
      os << "value " << v << " outside [" << range.lo << ", " << range.hi << "] (" << range.what << ")";
      Fail(&node, key, os.str());
    }
    return v;
  }

  const toml::node& Required(const toml::table& table, const toml::node* where, const std::string& prefix,
                             const std::string& name) const {
    const toml::node* n = table.get(name);
    if (!n) Fail(where, prefix + name, "missing required key");
    return *n;
  }

  std::string String(const toml::node& node, const std::string& key) const {
    auto s = node.as_string();
    if (!s) Fail(&node, key, std::string("expected a string, got ") + TypeName(node));
    return s->get();
  }

  const toml::table& Table(const toml::node& node, const std::string& key) const {
    auto t = node.as_table();
    if (!t) Fail(&node, key, std::string("expected a table, got ") + TypeName(node));
    return *t;
  }

  static std::string Where(const std::string& file, const toml::node& n) {
    return file + ":" + std::to_string(n.source().begin.line) + ":" + std::to_string(n.source().begin.column);
  }

  /// The values a parameter table `t` (TOML table `name`) sets, each key
  /// checked against its ParameterKey (DeclaredParameterKeys(set)): unknown
  /// key, type (a number; an integer, true or false, or one of the names for
  /// the keys that take one), range; `extra`: other keys the caller reads.
  std::map<std::string, double> Parameters(const toml::table& t, ParameterSet set,
                                           const std::set<std::string>& extra) const {
    const std::string name = ToString(set);
    const std::vector<ParameterKey>& keys = DeclaredParameterKeys(set);
    std::set<std::string> allowed = extra;
    for (const auto& k : keys) allowed.insert(k.name);
    OnlyKeys(t, name + ".", allowed);
    std::map<std::string, double> values;
    for (const auto& k : keys) {
      const toml::node* v = t.get(k.name);
      if (!v) continue;
      const std::string key = name + "." + k.name;
      if (k.choices) {  // one of the names, held as its index
        const std::vector<std::string> names = ParameterKeyChoices(k);
        std::string expected;
        for (const auto& n : names) expected += (expected.empty() ? "\"" : ", \"") + n + "\"";
        if (!v->as_string()) Fail(v, key, "expected one of " + expected + ", got " + TypeName(*v));
        const std::string choice = v->as_string()->get();
        const auto it = std::find(names.begin(), names.end(), choice);
        if (it == names.end()) Fail(v, key, "'" + choice + "' is not one of " + expected);
        values[k.name] = static_cast<double>(it - names.begin());
        continue;
      }
      if (k.boolean) {  // true or false, held as 1 or 0
        if (!v->as_boolean()) Fail(v, key, std::string("expected true or false, got ") + TypeName(*v));
        values[k.name] = v->as_boolean()->get() ? 1.0 : 0.0;
        continue;
      }
      if (k.integer && !v->as_integer()) Fail(v, key, std::string("expected an integer, got ") + TypeName(*v));
      const double x = Number(*v, key, kAnyFinite);
      if (const std::string e = CheckParameterValue(k, x); !e.empty()) Fail(v, key, e);
      values[k.name] = x;
    }
    return values;
  }

  /// A [supervisor] table: `policy` (a non-empty string) and its declared keys.
  SupervisorSpec Supervisor(const toml::node& node) const {
    const toml::table& t = Table(node, "supervisor");
    SupervisorSpec spec;
    spec.where = Where(file_, node);
    spec.values = Parameters(t, ParameterSet::kSupervisor, {"policy"});
    if (auto p = t.get("policy")) {
      spec.policy = String(*p, "supervisor.policy");
      if (spec.policy->empty()) Fail(p, "supervisor.policy", "must not be empty");
      spec.policy_where = Where(file_, *p);
    }
    return spec;
  }

  /// A [models] table: `reduced_model` and `lstm_model`, non-empty strings,
  /// a relative path taken from the folder of the file (docs/scenarios.md).
  ModelsSpec Models(const toml::node& node) const {
    const toml::table& t = Table(node, "models");
    OnlyKeys(t, "models.", {"reduced_model", "lstm_model"});
    ModelsSpec m;
    auto path = [&](const char* key, std::optional<std::string>& out, std::string& where) {
      const toml::node* v = t.get(key);
      if (!v) return;
      const std::string name = std::string("models.") + key;
      const std::string text = String(*v, name);
      if (text.empty()) Fail(v, name, "must not be empty (a model file's path)");
      std::filesystem::path p(text);
      if (p.is_relative()) p = std::filesystem::path(file_).parent_path() / p;
      out = p.lexically_normal().string();
      where = Where(file_, *v);
    };
    path("reduced_model", m.reduced_model, m.reduced_model_where);
    path("lstm_model", m.lstm_model, m.lstm_model_where);
    return m;
  }

  /// A [fallback] table: its declared keys (docs/scenarios.md).
  FallbackSpec Fallback(const toml::node& node) const {
    FallbackSpec f;
    f.values = Parameters(Table(node, "fallback"), ParameterSet::kFallback, {});
    f.where = Where(file_, node);
    return f;
  }

  Schedule Breakpoints(const toml::node& node, const std::string& key, Range range, double duration_s) const {
    auto arr = node.as_array();
    if (!arr) Fail(&node, key, std::string("expected an array of [time_s, value] pairs, got ") + TypeName(node));
    if (arr->empty()) Fail(&node, key, "needs at least one [time_s, value] breakpoint");
    std::vector<Breakpoint> points;
    for (size_t i = 0; i < arr->size(); ++i) {
      const std::string item_key = key + "[" + std::to_string(i) + "]";
      const toml::node& item = (*arr)[i];
      auto pair = item.as_array();
      if (!pair || pair->size() != 2) Fail(&item, item_key, "expected a pair [time_s, value]");
      const double t = Number((*pair)[0], item_key + ".time_s", {0.0, duration_s, "s, within the scenario"});
      const double v = Number((*pair)[1], item_key + ".value", range);
      if (!points.empty() && !(t > points.back().t_s)) {
        std::ostringstream os;
        os << "breakpoint times must be strictly increasing: " << t << " s after " << points.back().t_s << " s";
        Fail(&item, item_key, os.str());
      }
      points.push_back({t, v});
    }
    return Schedule(std::move(points));
  }

 private:
  static const char* TypeName(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::table: return "a table";
      case toml::node_type::array: return "an array";
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a float";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::date: return "a date";
      case toml::node_type::time: return "a time";
      case toml::node_type::date_time: return "a date-time";
      default: return "nothing";
    }
  }
  static std::string ToText(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
  }
  std::string file_;
};

Scenario Build(const toml::table& root, const std::string& file) {
  Reader rd(file);
  rd.OnlyKeys(root, "", {"name", "description", "duration_s", "dt_s", "seed", "signals", "faults", "sensors", "kpi",
                         "supervisor", "fallback", "models"});
  Scenario sc;
  sc.source = file;
  sc.name = rd.String(rd.Required(root, nullptr, "", "name"), "name");
  if (sc.name.empty()) rd.Fail(root.get("name"), "name", "must not be empty");
  if (auto d = root.get("description")) sc.description = rd.String(*d, "description");
  sc.duration_s = rd.Number(rd.Required(root, nullptr, "", "duration_s"), "duration_s",
                            {0.0, kMaxDuration_s, "s, up to 400 days"});
  if (!(sc.duration_s > 0.0)) rd.Fail(root.get("duration_s"), "duration_s", "must be > 0");
  sc.dt_s = rd.Number(rd.Required(root, nullptr, "", "dt_s"), "dt_s", {0.0, 60.0, "s, a control step"});
  if (!(sc.dt_s > 0.0)) rd.Fail(root.get("dt_s"), "dt_s", "must be > 0");
  if (sc.duration_s / sc.dt_s > kMaxSteps) rd.Fail(root.get("duration_s"), "duration_s", "more than 5e7 control steps");
  if (std::abs(sc.duration_s / sc.dt_s - std::round(sc.duration_s / sc.dt_s)) > 1e-9 * (sc.duration_s / sc.dt_s))
    rd.Fail(root.get("dt_s"), "dt_s", "duration_s must be a whole number of steps");
  if (auto s = root.get("seed")) {
    auto i = s->as_integer();
    if (!i || i->get() < 0) rd.Fail(s, "seed", "expected a non-negative integer");
    sc.seed = static_cast<std::uint64_t>(i->get());
  }

  const toml::table& sig = rd.Table(rd.Required(root, nullptr, "", "signals"), "signals");
  rd.OnlyKeys(sig, "signals.", {"setpoint_c", "exhaust_temp_c", "steam_flow_kg_s"});
  sc.setpoint_c = rd.Breakpoints(rd.Required(sig, root.get("signals"), "signals.", "setpoint_c"), "signals.setpoint_c",
                                 kSetpoint, sc.duration_s);
  sc.exhaust_temp_c = rd.Breakpoints(rd.Required(sig, root.get("signals"), "signals.", "exhaust_temp_c"),
                                     "signals.exhaust_temp_c", kExhaust, sc.duration_s);
  sc.steam_flow_kg_s = rd.Breakpoints(rd.Required(sig, root.get("signals"), "signals.", "steam_flow_kg_s"),
                                      "signals.steam_flow_kg_s", kSteamFlow, sc.duration_s);

  if (auto fnode = root.get("faults")) {
    auto arr = fnode->as_array();
    if (!arr) rd.Fail(fnode, "faults", "expected an array of tables ([[faults]])");
    for (size_t i = 0; i < arr->size(); ++i) {
      const std::string p = "faults[" + std::to_string(i) + "].";
      const toml::table& ft = rd.Table((*arr)[i], "faults[" + std::to_string(i) + "]");
      FaultSpec f;
      const toml::node& kind = rd.Required(ft, arr->get(i), p, "kind");
      const std::string k = rd.String(kind, p + "kind");
      bool known = false;
      for (FaultKind fk : kFaultKinds)
        if (k == ToString(fk)) {
          f.kind = fk;
          known = true;
        }
      if (!known) {
        std::string list;
        for (FaultKind fk : kFaultKinds) {
          if (!list.empty()) list += ", ";
          list += ToString(fk);
        }
        rd.Fail(&kind, p + "kind", "unknown fault kind '" + k + "' (known: " + list + ")");
      }
      rd.OnlyKeys(ft, p, AllowedFaultKeys(f.kind));
      f.start_s = rd.Number(rd.Required(ft, arr->get(i), p, "start_s"), p + "start_s",
                            {0.0, sc.duration_s, "s, within the scenario"});
      if (f.kind == FaultKind::kValveLeak) {
        f.size = rd.Number(rd.Required(ft, arr->get(i), p, "size_kg_s"), p + "size_kg_s", kLeak);
        if (auto r = ft.get("ramp_s")) f.ramp_s = rd.Number(*r, p + "ramp_s", {0.0, kMaxDuration_s, "s, >= 0"});
      } else {
        const toml::node& ch = rd.Required(ft, arr->get(i), p, "channel");
        const std::string c = rd.String(ch, p + "channel");
        bool found = false;
        std::string list;
        for (SensorChannel sc_ch : kSensorChannels) {
          if (!list.empty()) list += ", ";
          list += ToString(sc_ch);
          if (c == ToString(sc_ch)) {
            f.channel = sc_ch;
            found = true;
          }
        }
        if (!found) rd.Fail(&ch, p + "channel", "unknown channel '" + c + "' (known: " + list + ")");
        switch (f.kind) {
          case FaultKind::kSensorInf:
            if (auto sn = ft.get("sign")) {
              auto iv = sn->as_integer();
              if (!iv) rd.Fail(sn, p + "sign", "expected 1 or -1, got a non-integer");
              if (iv->get() != 1 && iv->get() != -1)
                rd.Fail(sn, p + "sign", "expected 1 or -1, got " + std::to_string(iv->get()));
              f.sign = static_cast<int>(iv->get());
            }
            break;
          case FaultKind::kSensorOutOfRange:
            f.value = rd.Number(rd.Required(ft, arr->get(i), p, "value"), p + "value", kSensorValue);
            break;
          case FaultKind::kSensorSpike:
            f.size = rd.Number(rd.Required(ft, arr->get(i), p, "size"), p + "size", kSpike);
            if (f.size == 0.0) rd.Fail(ft.get("size"), p + "size", "must not be 0");
            break;
          case FaultKind::kSensorDrift:
            f.rate_per_s = rd.Number(rd.Required(ft, arr->get(i), p, "rate_per_s"), p + "rate_per_s", kDrift);
            if (f.rate_per_s == 0.0) rd.Fail(ft.get("rate_per_s"), p + "rate_per_s", "must not be 0");
            break;
          default: break;
        }
      }
      if (auto e = ft.get("end_s")) {
        f.end_s = rd.Number(*e, p + "end_s", {0.0, kMaxDuration_s, "s"});
        if (!(f.end_s > f.start_s)) rd.Fail(e, p + "end_s", "must be after start_s");
      }
      sc.faults.push_back(f);
    }
  }

  if (auto snode = root.get("sensors")) {
    const toml::table& st = rd.Table(*snode, "sensors");
    rd.OnlyKeys(st, "sensors.", {"temperature_noise_sd_c", "thermocouple_tau_s", "exhaust_noise_sd_c", "flow_noise_sd_kg_s"});
    if (auto v = st.get("temperature_noise_sd_c"))
      sc.sensors.temperature_noise_sd_c = rd.Number(*v, "sensors.temperature_noise_sd_c", {0.0, 10.0, "degC"});
    if (auto v = st.get("thermocouple_tau_s"))
      sc.sensors.thermocouple_tau_s = rd.Number(*v, "sensors.thermocouple_tau_s", {0.0, 300.0, "s"});
    if (auto v = st.get("exhaust_noise_sd_c"))
      sc.sensors.exhaust_noise_sd_c = rd.Number(*v, "sensors.exhaust_noise_sd_c", {0.0, 20.0, "degC"});
    if (auto v = st.get("flow_noise_sd_kg_s"))
      sc.sensors.flow_noise_sd_kg_s = rd.Number(*v, "sensors.flow_noise_sd_kg_s", {0.0, 10.0, "kg/s"});
  }

  if (auto knode = root.get("kpi")) {
    const toml::table& kt = rd.Table(*knode, "kpi");
    rd.OnlyKeys(kt, "kpi.", {"from_s", "band_c"});
    if (auto v = kt.get("from_s")) sc.kpi.from_s = rd.Number(*v, "kpi.from_s", {0.0, sc.duration_s, "s, within the scenario"});
    if (auto v = kt.get("band_c")) sc.kpi.band_c = rd.Number(*v, "kpi.band_c", {0.0, 50.0, "degC"});
    if (!(sc.kpi.band_c > 0.0)) rd.Fail(kt.get("band_c"), "kpi.band_c", "must be > 0");
    if (!(sc.kpi.from_s < sc.duration_s)) rd.Fail(kt.get("from_s"), "kpi.from_s", "must be before duration_s");
  }
  if (auto snode = root.get("supervisor")) sc.supervisor = rd.Supervisor(*snode);
  if (auto fnode = root.get("fallback")) sc.fallback = rd.Fallback(*fnode);
  if (auto mnode = root.get("models")) sc.supervisor.models = rd.Models(*mnode);
  return sc;
}

}  // namespace

namespace {
toml::table ParseToml(std::string_view toml_text, const std::string& source_name) {
  try {
    return toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& err) {
    throw ScenarioError(source_name, static_cast<int>(err.source().begin.line),
                        static_cast<int>(err.source().begin.column), "",
                        "not valid TOML: " + std::string(err.description()));
  }
}

std::string ReadFileText(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw ScenarioError(path, 0, 0, "", "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ScenarioError(path, 0, 0, "", "cannot open the file");
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) throw ScenarioError(path, 0, 0, "", "read error");
  return buf.str();
}
}  // namespace

Scenario ParseScenario(std::string_view toml_text, const std::string& source_name) {
  return Build(ParseToml(toml_text, source_name), source_name);
}

SupervisorSpec ParsePolicyFile(std::string_view toml_text, const std::string& source_name) {
  const toml::table root = ParseToml(toml_text, source_name);
  Reader rd(source_name);
  rd.OnlyKeys(root, "", {"supervisor", "models"});
  const toml::node* models = root.get("models");
  // A file of models alone is a policy file too (a study's runs take it with --policy-file).
  SupervisorSpec spec = models && !root.get("supervisor") ? SupervisorSpec{}
                                                          : rd.Supervisor(rd.Required(root, nullptr, "", "supervisor"));
  if (models) spec.models = rd.Models(*models);
  return spec;
}

toml::table ParseTomlFile(const std::string& path) { return ParseToml(ReadFileText(path), path); }

SupervisorSpec LoadPolicyFile(const std::string& path) { return ParsePolicyFile(ReadFileText(path), path); }

FallbackSpec ParseFallbackFile(std::string_view toml_text, const std::string& source_name) {
  const toml::table root = ParseToml(toml_text, source_name);
  Reader rd(source_name);
  rd.OnlyKeys(root, "", {"fallback"});
  return rd.Fallback(rd.Required(root, nullptr, "", "fallback"));
}

FallbackSpec LoadFallbackFile(const std::string& path) { return ParseFallbackFile(ReadFileText(path), path); }

Scenario LoadScenario(const std::string& path) {
  const std::string text = ReadFileText(path);
  if (text.empty()) throw ScenarioError(path, 1, 1, "", "empty file (missing required key 'name')");
  return ParseScenario(text, path);
}

}  // namespace hrsg::scenarios
