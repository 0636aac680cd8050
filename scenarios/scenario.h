#pragma once
/// @file Scenario description (format: docs/scenarios.md) and its loader.
///
/// Time-varying inputs are piecewise-linear breakpoints [time_s, value], held
/// before the first and after the last. A scenario is a plain struct; loading
/// lives in free functions that refuse a bad file with one precise message
/// naming the file, the line and the key, before anything is simulated.

#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "scenarios/parameter_key.h"

namespace hrsg::scenarios {

struct Breakpoint {
  double t_s{0.0};
  double value{0.0};
};

/// Piecewise-linear schedule; breakpoint times strictly increasing.
class Schedule {
 public:
  Schedule() = default;
  explicit Schedule(std::vector<Breakpoint> points);  ///< @throws std::invalid_argument
  double At(double t_s) const;
  const std::vector<Breakpoint>& points() const { return points_; }
  bool empty() const { return points_.empty(); }

 private:
  std::vector<Breakpoint> points_;
};

/// Fault kinds a scenario may inject (docs/scenarios.md).
enum class FaultKind {
  kValveLeak,         ///< uncommanded spray f >= 0 [kg/s] through the valve
  kSensorNaN,         ///< "sensor_nan": the channel reads NaN
  kSensorInf,         ///< "sensor_inf": the channel reads sign * Inf
  kSensorOutOfRange,  ///< "sensor_out_of_range": the channel reads `value`
  kSensorFrozen,      ///< "sensor_frozen": the channel holds its value at start_s
  kSensorSpike,       ///< "sensor_spike": `size` added to the one sample at start_s
  kSensorDrift,       ///< "sensor_drift": rate_per_s * (t - start_s) added
  kSensorDropout,     ///< "sensor_dropout": no sample (a GAP on the channel)
};
std::string_view ToString(FaultKind k);
/// True for every sensor_* kind.
bool IsSensorFault(FaultKind k);

/// Measured channels a sensor fault can act on.
enum class SensorChannel {
  kY,          ///< "y": final outlet temperature [degC]
  kX2,         ///< "x2": desuperheater outlet temperature [degC]
  kTin,        ///< "t_in": desuperheater inlet temperature [degC]
  kTgt,        ///< "t_gt": exhaust temperature [degC]
  kSteamFlow,  ///< "steam_flow": steam flow [kg/s]
};
std::string_view ToString(SensorChannel c);

/// One injected fault. A leak's magnitude grows linearly from 0 at start_s to
/// size over ramp_s (0: a step), and stops at end_s (default: never). A
/// sensor fault acts on `channel` while start_s <= t < end_s (a spike: on
/// the one step at start_s); its parameters are in the channel's unit.
struct FaultSpec {
  FaultKind kind{FaultKind::kValveLeak};
  double start_s{0.0};
  double size{0.0};  ///< kg/s for a leak; the spike's size for sensor_spike (channel unit)
  double ramp_s{0.0};
  double end_s{std::numeric_limits<double>::infinity()};
  SensorChannel channel{SensorChannel::kY};  ///< sensor faults
  double value{0.0};       ///< sensor_out_of_range: the reading (channel unit)
  double rate_per_s{0.0};  ///< sensor_drift: drift rate (channel unit per s)
  int sign{1};             ///< sensor_inf: +1 or -1
  /// Magnitude of a leak at time t_s (0 before start and after end).
  double MagnitudeAt(double t_s) const;
};

struct SensorSpec {
  double temperature_noise_sd_c{0.05};
  double thermocouple_tau_s{5.0};
  double exhaust_noise_sd_c{0.2};
  double flow_noise_sd_kg_s{0.1};
};

struct KpiSpec {
  double from_s{0.0};  ///< KPIs are computed from here on
  double band_c{1.0};  ///< settling band +- [degC]
};

/// The optional [fallback] table: the input-fallback settings of docs/reliability.md
/// R3 (estimators/input_quality.h FallbackConfig, estimators/outlet_substitute.h).
/// Validated against DeclaredParameterKeys(ParameterSet::kFallback) on loading
/// (the table of estimators/fallback_parameters.h, which also sets the fields
/// and checks the rules between keys). A key left out keeps the component's
/// default; docs/scenarios.md lists them.
struct FallbackSpec {
  std::map<std::string, double> values;  ///< set parameters by key (a boolean as 1 or 0)
  std::string where;  ///< "FILE:LINE:COL" of the [fallback] table (for cross-key errors); not configuration
  bool empty() const { return values.empty(); }
};

/// The optional [models] table of a scenario or a policy file: model files of
/// the user's own in place of the shipped ones (docs/scenarios.md, "Model
/// files"). A relative path is resolved against the folder of the file that
/// names it, so a scenario and its models can move together; the path is
/// not checked here (the run checks it, naming the key's place, before the
/// first step). A key left out: the next source decides (`hrsg run
/// --reduced-model`/--lstm-model > policy file > scenario > the data
/// directory's shipped file, supervisor/data_dir.h).
struct ModelsSpec {
  std::optional<std::string> reduced_model;  ///< a reduced-model file (plant/model_file.h), as `hrsg calibrate` writes
  std::optional<std::string> lstm_model;     ///< an LSTM model file (JSON), as `hrsg lstm train` writes
  std::string reduced_model_where;           ///< "FILE:LINE:COL" of the key, or "--reduced-model"; for messages
  std::string lstm_model_where;              ///< "FILE:LINE:COL" of the key, or "--lstm-model"; for messages
  bool empty() const { return !reduced_model && !lstm_model; }
  /// This spec with `over`'s files in place of its own.
  ModelsSpec Overlay(const ModelsSpec& over) const;
};

/// A [supervisor] table, in a scenario or alone in a policy file: the policy
/// by name and the parameters it sets; every parameter not set keeps its
/// default. Validated against DeclaredParameterKeys(ParameterSet::kSupervisor)
/// on loading (the table of supervisor/parameters.h); the policy name
/// and cross-field rules are checked when the supervisor is built, and those
/// messages cite `policy_where` / `where`.
struct SupervisorSpec {
  std::optional<std::string> policy;
  std::string policy_where;              ///< "FILE:LINE:COL" of the policy key
  std::map<std::string, double> values;  ///< set parameters by key
  std::string where;                     ///< "FILE:LINE:COL" of the [supervisor] table
  /// The [models] table of the same file (a scenario's or a policy file's):
  /// carried with the parameters so that every run of a study that takes a
  /// policy file takes its models too. Not part of empty().
  ModelsSpec models;
  bool empty() const { return !policy && values.empty(); }
  /// This spec with `over`'s policy, values and models in place of its own.
  SupervisorSpec Overlay(const SupervisorSpec& over) const;
};

/// Every seed is below this: a scenario's `seed` is a non-negative TOML
/// integer (int64), and JSON readers parse integers as int64 too. The sweep's
/// seed lists and `hrsg run --seed` check against it.
inline constexpr std::uint64_t kSeedLimit = std::uint64_t{1} << 63;

struct Scenario {
  std::string name;
  std::string description;
  std::string source;  ///< file it was loaded from (for messages)
  double duration_s{0.0};
  double dt_s{1.0};
  std::uint64_t seed{0};
  Schedule setpoint_c;
  Schedule exhaust_temp_c;
  Schedule steam_flow_kg_s;
  std::vector<FaultSpec> faults;
  SensorSpec sensors;
  KpiSpec kpi;
  SupervisorSpec supervisor;  ///< the optional [supervisor] table; its `models`: the optional [models] table
  FallbackSpec fallback;      ///< the optional [fallback] table

  /// Number of control steps: round(duration_s / dt_s).
  long steps() const;
  /// Total leak [kg/s] at t_s from every valve_leak fault.
  double LeakAt(double t_s) const;
  /// First leak onset [s], or +inf if the scenario has no leak.
  double FirstLeakOnset() const;
};

/// A refused scenario: what() is "FILE:LINE:COL: key 'KEY': MESSAGE".
class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(std::string file, int line, int column, std::string key, std::string message);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  int column() const { return column_; }
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }

 private:
  std::string file_, key_, message_;
  int line_, column_;
};

/// @throws ScenarioError on any problem (unreadable, not TOML, unknown or
/// missing keys, wrong types, non-finite numbers, bad breakpoints, values
/// outside physical ranges, unknown fault kinds).
Scenario LoadScenario(const std::string& path);
/// Same, from text; `source_name` is used in messages.
Scenario ParseScenario(std::string_view toml_text, const std::string& source_name);

/// A policy file: a TOML file holding a [supervisor] table (the same keys
/// as a scenario's), a [models] table, or both (at least one).
/// @throws ScenarioError naming file, line and key.
SupervisorSpec LoadPolicyFile(const std::string& path);
SupervisorSpec ParsePolicyFile(std::string_view toml_text, const std::string& source_name);

/// A fallback file: a TOML file holding a [fallback] table and nothing else
/// (`hrsg replay --fallback-file`), checked as a scenario's [fallback].
/// @throws ScenarioError naming FILE:LINE:COL and the key.
FallbackSpec LoadFallbackFile(const std::string& path);
FallbackSpec ParseFallbackFile(std::string_view toml_text, const std::string& source_name);

}  // namespace hrsg::scenarios
