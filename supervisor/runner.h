#pragma once
/// @file Closed-loop run of one scenario under one policy:
///   scenario signals -> plant (CVODE) -> sensors -> observation
///   -> [leak estimator] -> supervisor (all tuners in shadow, policy, law)
///   -> valve command -> plant ...
/// with timeseries.csv, events.csv and kpis.json written atomically to the
/// output folder (supervisor/run_log.h).

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "formats/output_folder.h"
#include "estimators/input_quality.h"
#include "estimators/outlet_substitute.h"
#include "plant/plant.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "supervisor/kpis.h"
#include "supervisor/supervisor.h"

namespace hrsg::supervisor {

/// What RunOptions::on_step sees after each control step.
struct StepTrace {
  double t_s{0.0};
  const StepOutput* out{nullptr};
  double u_min_kg_s{0.0}, u_max_kg_s{0.0};  ///< the valve's command range [kg/s]
  size_t tuners{0};                          ///< number of tuners in the supervisor
  double detector_statistic{0.0};            ///< the leak detector's statistic after the step
  /// What the loop was given this step (hrsg serve publishes it, live/serve.h):
  /// the sampled measurements (sensor noise and the scenario's sensor faults
  /// included, as timeseries.csv logs them), which channels had a sample, and
  /// the setpoint [degC].
  const plant::Measurements* measurements{nullptr};
  const std::array<bool, estimators::kChannelCount>* present{nullptr};  ///< ControlLoop's InputPresence
  double setpoint_c{0.0};
};

struct RunOptions {
  std::string policy{"fixed:pi"};
  std::string plant{"truth"};  ///< "truth" (plant/truth_plant.h, default) or "reduced" (the paper's model)
  std::string out_dir;           ///< empty: nothing written
  std::string source_dir{};      ///< root of the shipped data/ files; empty: the data directory (supervisor/data_dir.h)
  tuners::ControlLawParams law{};
  /// Fault accommodation (SupervisorConfig::accommodate): once the leak is
  /// sized the valve command is reduced by f_hat. Recorded in kpis.json as
  /// "accommodate": true when on (the key is absent when off).
  bool accommodate{false};
  /// Policy and supervisor parameters from a policy file (`--policy-file`),
  /// overlaid on the scenario's own [supervisor] table (its keys win); the
  /// policy name itself is `policy` above (the CLI resolves it: --policy,
  /// else the policy file's, else the scenario's, else fixed:pi).
  scenarios::SupervisorSpec supervisor;
  /// A comparison variant's label (studies/compare.h): the result's
  /// policy, in kpis.json and every summary, is then RunRowName(policy,
  /// label). Empty (default): the policy. Recorded in the manifest when set.
  std::string label;
  /// Fault-campaign and test hooks, not part of a run's configuration (not in
  /// the manifest): `wrap_tuners` may replace tuners (supervisor/
  /// fault_injection.h) after they are built; `on_step` sees every step.
  std::function<void(std::vector<TunerEntry>&)> wrap_tuners;
  std::function<void(const StepTrace&)> on_step;
  /// Asked after each step (after on_step and the plant's advance): true ends
  /// the run there, as if the scenario ended (the logs, kpis.json and the
  /// manifest committed; RunResult::steps counts the steps done). hrsg serve's
  /// SIGINT/SIGTERM. Not in the manifest. Empty: the whole scenario runs.
  std::function<bool()> stop;
  /// Progress of the run (the CLI's stderr line; not in the manifest):
  /// called with (steps done, steps in all) every kProgressSteps steps and
  /// after the last.
  std::function<void(long, long)> progress;
};

/// How often RunOptions::progress and ReplayOptions::progress are called:
/// every 4096 steps (about 0.4 s of a run with every tuner in shadow), so the
/// callback costs nothing measurable against the steps.
inline constexpr long kProgressSteps = 4096;

/// Fault-detection KPIs of a run (issue 6), under every policy.
struct FaultKpis {
  bool detected{false};                 ///< an alarm raised at or after the leak onset
  /// The true leak is known (simulated runs; a replay with a leak_true
  /// column): without it `detected`, the delay and false_alarms say nothing.
  bool ground_truth{true};
  std::optional<double> first_alarm_s;  ///< first raise at any time, leak or not
  std::optional<double> onset_s;        ///< first time the true leak was > 0 (simulated runs)
  std::optional<double> alarm_time_s;   ///< first raise at or after the onset
  std::optional<double> detection_delay_s;
  int false_alarms{0};                  ///< raises while no leak was present
  int alarms{0};                        ///< all raises
  double f_hat_final_kg_s{0.0};
  double f_hat_sd_final_kg_s{0.0};
  double f_true_kg_s{0.0};              ///< true leak at the end (NaN if unknown)
  /// Sizing sample: f_hat kSizingDelayS after the true leak last changed (a
  /// step's onset, the end of an incipient leak's growth), while leaking.
  static constexpr double kSizingDelayS = 300.0;
  std::optional<double> leak_steady_from_s;  ///< last change of the true leak [s] (simulated runs)
  std::optional<double> sizing_time_s;       ///< leak_steady_from_s + kSizingDelayS, once reached
  std::optional<double> f_hat_sizing_kg_s;   ///< f_hat at sizing_time_s
  std::optional<double> f_true_sizing_kg_s;  ///< true leak at sizing_time_s
  /// The true leak at the first alarm (simulated runs; docs/reliability.md T28).
  std::optional<double> f_true_at_alarm_kg_s;
  /// f_hat - f at the first alarm and every kSizingTraceStepS after it, up to
  /// kSizingTraceS or the end of the run: the sizing error against the time
  /// since the alarm (simulated runs; T27's figure, `hrsg fdi-eval`). Not
  /// written to kpis.json.
  static constexpr double kSizingTraceStepS = 10.0;
  static constexpr double kSizingTraceS = 900.0;
  std::vector<double> sizing_error_since_alarm_kg_s;
  /// The residual-noise monitor (T29, estimators/variance_monitor.h): raises
  /// (each a `noise_alarm` event), and the range of sigma_hat / sigma_dc
  /// once it was warmed up. Not written to kpis.json.
  int noise_alarms{0};
  std::optional<double> noise_ratio_min, noise_ratio_max;
};

/// Data-quality counts of a replay (absent for simulated runs).
struct ReplayStats {
  long rows{0};             ///< data rows read
  long steps{0};            ///< control steps evaluated (held gap steps included)
  long rejected_rows{0};    ///< backward or duplicate timestamps
  long gaps{0};             ///< forward jumps larger than dt (1 + tolerance)
  long gap_steps{0};        ///< steps held (hold) or skipped over (skip) in gaps
  long invalid_cells{0};    ///< missing, empty, non-numeric or non-finite cells
  long invalid_steps{0};    ///< steps whose measurements were flagged invalid
  std::string gap_policy;
  /// Where the KPI window came from: "manifest" (the recorded run's), "option"
  /// (--kpi-start-s) or "guessed" (neither: the default, with a warning).
  std::string kpi_window{"guessed"};
  /// The leak estimator's sampling period [s]: the record's when it could be
  /// adapted to it (estimators::ConfigForPeriod), else its 1 s design.
  double estimator_period_s{1.0};
  long estimator_offered_steps{0};   ///< steps evaluated with valid measurements (not held, not flagged)
  long estimator_rejected_steps{0};  ///< ... of them the estimator rejected (status input_invalid)
  /// What the replay could not do as asked, for stderr (each also an event or
  /// a kpis.json field); not written to kpis.json.
  std::vector<std::string> warnings;
};

struct RunResult {
  std::string scenario;
  std::string policy;
  std::string plant;
  bool accommodate{false};  ///< fault accommodation was on
  bool anti_windup{true};   ///< false: the naive-PI baseline of T20/T21 (ControlLawParams::anti_windup)
  std::uint64_t seed{0};
  long steps{0};
  ControlKpis kpis;
  int switch_count{0};
  std::map<std::string, double> time_active_s;
  std::vector<Event> events;
  FaultKpis fault;
  std::optional<ReplayStats> replay;
  /// Issues the run's log files raised (write/fsync errors, dropouts: each a
  /// `log_error` event, supervisor/run_log.h), and the log records they lost.
  int log_issues{0};
  std::uint64_t log_records_lost{0};
  double wall_time_s{0.0};  ///< not written to kpis.json (not reproducible)
};

/// Builds the named plant. @throws std::invalid_argument for an unknown name.
std::unique_ptr<plant::Plant> MakePlant(const std::string& name, const scenarios::Scenario& scenario);

/// The reduced-model calibration the estimator, the physics-based tuners and
/// the look-ahead use on `plant`: the file `models` names (a [models] table,
/// --reduced-model), else for "truth" the data directory's
/// data/reduced_model_calibrated.toml (fitted to the truth plant,
/// docs/truth-plant.md), for "reduced" the model itself (the defaults).
/// @throws std::runtime_error if the file is missing or bad (naming it).
plant::ReducedModelParams ModelFor(const std::string& plant, const std::string& source_dir,
                                   const scenarios::ModelsSpec& models = {});

/// Loads the model files a run on `plant` with `models` would load (the
/// reduced model, and the tuners with the LSTM network), so that a study of
/// many runs refuses a missing or malformed one before its first run.
/// @throws std::runtime_error naming the file (and where it was named).
void CheckModelFiles(const std::string& plant, const std::string& source_dir, const scenarios::ModelsSpec& models);

/// The [supervisor] parameters a run of a scenario uses: its own table
/// under the policy file's (`file`). The scenario's table is checked alone
/// first, so that its own errors name it; the combination's errors name both
/// tables; a policy name in either must be known. @throws
/// std::invalid_argument naming FILE:LINE:COL.
scenarios::SupervisorSpec EffectiveSupervisorSpec(const scenarios::SupervisorSpec& scenario,
                                                  const scenarios::SupervisorSpec& file);

/// The name a run's result goes by: `policy`, or "<policy>@<label>" for a
/// comparison variant (RunOptions::label not empty).
std::string RunRowName(const std::string& policy, const std::string& label);

/// The policy a run uses: `explicit_name` if not empty, else the spec's
/// policy, else "fixed:pi".
std::string ResolvePolicyName(const std::string& explicit_name, const scenarios::SupervisorSpec& spec);

/// Sets the parameters `spec` names in `config`, `params` and `pinn` (each
/// through its entry of the parameter table, supervisor/parameters.h, which
/// checks the value first; a null `pinn`: the pinn_* keys are checked only).
/// @throws std::invalid_argument naming the spec's table (FILE:LINE:COL) and
/// the key for an unknown key or a bad value, or the table if the result
/// breaks a rule between fields (SupervisorConfig::Validate,
/// PolicyParams::Validate, tuners::PinnConfig::Validate).
void ApplySupervisorSpec(const scenarios::SupervisorSpec& spec, SupervisorConfig& config, PolicyParams& params,
                         tuners::PinnConfig* pinn = nullptr);

/// Sets the input-fallback settings the scenario's [fallback] table names
/// (each through its entry of the parameter table,
/// estimators/fallback_parameters.h, which checks the value first); the
/// others keep their values.
/// @throws std::invalid_argument naming the spec's table (FILE:LINE:COL) and
/// the key for an unknown key or a bad value, or the table if the result
/// breaks a rule between keys (e.g. the envelope's minimum not below its
/// maximum).
void ApplyFallbackSpec(const scenarios::FallbackSpec& spec, estimators::FallbackConfig& fallback,
                       estimators::OutletSubstituteConfig& substitute);

/// The supervisor of a run: every registered tuner in shadow mode, the named
/// policy with options.supervisor's parameters, the law bounded by the
/// valve's range. @throws std::invalid_argument for an unknown policy (naming
/// where a spec set it) or invalid parameters, std::runtime_error if a tuner
/// cannot be built. The stability check's lags are the valve's and
/// `sensor_tau_s` (the outlet thermocouple's) [s].
Supervisor MakeSupervisor(const RunOptions& options, std::uint64_t seed, const plant::ValveParams& valve,
                          const plant::ReducedModelParams& model = {}, double sensor_tau_s = 5.0);

/// Runs the scenario under options.policy (the scenario's [supervisor]
/// policy name is not consulted here: the CLI resolves the name,
/// ResolvePolicyName; its parameters are, under options.supervisor's).
/// Configuration errors (unknown policy or plant, a tuner
/// that cannot be built, an output folder that cannot be written) throw
/// before the first step; a numerical failure of the plant ends the run with
/// std::runtime_error naming the time and the CVODE flag, and leaves no
/// result files.
RunResult RunScenario(const scenarios::Scenario& scenario, const RunOptions& options);

/// The kpis.json object of a run (ordered keys). Non-finite numbers are the
/// strings "NaN", "Infinity", "-Infinity"; null marks a value that does not
/// exist (formats/json_rule.h, T37).
std::string KpisJson(const RunResult& result);

/// The fault KPIs in words, as kpis.json's fault.verdict and the table's
/// "leak detected" cell of a run without ground truth say them: with the true
/// leak known "detected at 1008 s, delay 8 s", "missed (leak from 1000 s)",
/// "no leak, no alarm", "no leak, 2 false alarms"; without it (a replay
/// without leak_true) "alarm at 1008 s, no ground truth" or "no alarm, no
/// ground truth": never "not detected" for a leak nobody knows of.
std::string FaultVerdict(const FaultKpis& fault);

/// One-line-per-run table in the paper's Table 3 layout (Markdown). A run
/// without ground truth (FaultKpis::ground_truth false) has its verdict in
/// the "leak detected" cell, "-" as delay and false alarms (not counted) and
/// "unknown" as the true leak.
std::string KpiTable(const std::vector<RunResult>& results);

/// What RunScenario and ReplayRecording write into a run folder: the logs
/// (IsRunLogFileName), kpis.json and manifest.json, each also as NAME.partial
/// (formats/output_folder.h). A run's report is studies::ReportOutputs().
const formats::OutputSpec& RunFolderOutputs();

}  // namespace hrsg::supervisor
