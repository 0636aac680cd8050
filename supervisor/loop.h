#pragma once
/// @file The work of one control step once the measurements are in, whatever
/// their source (a simulated plant, or recorded data in replay): observation,
/// leak estimator, supervisor, per-step log row, events, KPI samples. The
/// estimator, tuners and supervisor cannot tell the two sources apart.
///
/// Input quality (docs/reliability.md): every step each channel (y, x2, t_in,
/// T_gt, steam flow and the applied/recorded command u) is validated by an
/// estimators::InputQualityMonitor; only usable samples reach the estimator,
/// the tuners and the laws, and an estimators::FallbackLogic picks the ordered
/// fallback: a channel that is not usable is NaN in the tuners' Observation
/// (valid false: nothing learns); y unusable makes the error NaN, so every law
/// holds its state and the valve command is held at the last command computed
/// on good data; T_gt unusable freezes the feedforward input at its last
/// usable value; x2, t_in or steam flow unusable freezes the estimator. With
/// the engineer-defined substitute switched on (FallbackConfig::substitute),
/// y lost past the hold closes the loop on the model estimate of y
/// (estimators::OutletSubstitute, updated every step) with the PI baseline
/// forced (Supervisor::ForceBaselineForInputs); e_c in the log is then r minus the
/// substitute. Flag
/// changes ("input_quality") and fallback changes ("input_fallback") are
/// events with their cause code and evidence.
///
/// Log health (reliability test T32, docs/logging.md "Write errors"): every
/// step the loop polls its two log streams' issue counters (two atomic loads).
/// A new issue, a write/fsync error (the stream has marked the file failed,
/// kept it as NAME.failed and opened a replacement) or a DROPOUT, becomes a
/// `log_error` event: from = the file, to = its replacement, reason = the
/// cause code (LOG_WRITE_ERROR, LOG_FSYNC_ERROR, LOG_OPEN_ERROR, LOG_DROPOUT,
/// LOG_RECORDS_LOST), evidence = the issue's JSON (file, errno, error text,
/// records kept and lost). It is written to events.csv, or to its
/// replacement if events.csv is what failed, and counted in kpis.json
/// (`log_issues`, `log_records_lost`). The control path does not read the
/// logs: the valve commands are those of a run with a healthy disk.

#include <array>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "estimators/input_quality.h"
#include "estimators/leak_estimator.h"
#include "estimators/outlet_substitute.h"
#include "plant/plant.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"
#include "supervisor/supervisor.h"

namespace hrsg::supervisor {

/// Which channels delivered a sample this step, indexed by estimators::Channel.
using InputPresence = std::array<bool, estimators::kChannelCount>;
inline InputPresence AllPresent() { return {true, true, true, true, true, true}; }

class ControlLoop {
 public:
  /// `out_dir` empty: nothing written. `log_policy`: how the two logs are
  /// written (writer thread, fsync, size rotation). @throws
  /// std::runtime_error if the output files cannot be opened.
  ControlLoop(Supervisor& supervisor, const std::string& out_dir, estimators::LeakEstimatorConfig estimator,
              estimators::InputQualityConfig quality = estimators::DefaultInputQualityConfig(),
              estimators::FallbackConfig fallback = {}, estimators::OutletSubstituteConfig substitute = {},
              const LogPolicy& log_policy = DefaultLogPolicy());

  /// One step at t_s. `truth` holds the plant's true values (NaN in replay).
  /// `recorded_u_kg_s` is set in replay: nothing is actuated, the returned
  /// command is the policy's would-be command, and every law tracks the
  /// recorded one. `present[c]` false: channel c delivered no sample this
  /// step (a dropout or a replay gap; its value is ignored).
  StepOutput Step(double t_s, double dt_s, double r_c, const plant::Measurements& m, const plant::PlantOutputs& truth,
                  std::optional<double> recorded_u_kg_s, const InputPresence& present = AllPresent());

  /// Input quality and fallback of the last step; the estimator's last output.
  const estimators::InputQualityStep& quality() const { return quality_; }
  estimators::FallbackLevel fallback_level() const { return fallback_.level(); }
  /// The substitute for y, updated every step while it is switched on
  /// (FallbackConfig::substitute), whether or not the loop is closed on it.
  const estimators::OutletSubstitute& substitute() const { return substitute_; }
  const estimators::LeakEstimatorOutput& estimator_output() const { return est_; }
  const estimators::LeakEstimator& estimator() const { return estimator_; }
  const std::vector<Event>& events() const { return events_; }

  /// Logs an event from the measurement source (e.g. a data gap in replay).
  void AddEvent(Event e) { events_.push_back(std::move(e)); }

  /// Drops from memory the events already written to events.csv, so that a
  /// loop stepping for weeks (live shadow mode, live/shadow.h) holds a
  /// bounded number of them: events() then holds only those not yet
  /// written, RunResult::events after Finish only the events since the last
  /// call, and switch_count still counts every switch. No-op when not writing.
  void ForgetWrittenEvents();

  /// The command applied over the previous step (the observation's u_applied).
  double u_applied_kg_s() const { return u_applied_kg_s_; }
  void set_initial_command(double u_kg_s) { u_applied_kg_s_ = u_kg_s; }

  /// The KPI window and step, before the first Step: the KPIs are
  /// accumulated as the loop steps (KpiAccumulator), in constant memory
  /// whatever the run's length. Required: Step throws std::logic_error
  /// without it.
  void set_kpi_window(const scenarios::KpiSpec& kpi, double dt_s) { kpi_.emplace(kpi.from_s, kpi.band_c, dt_s); }

  /// Computes the KPIs and, if writing, syncs the logs (an fsync error there
  /// is still logged as a log_error event), commits timeseries.csv and
  /// events.csv (or their replacements), then kpis.json (last). Fills
  /// res.kpis, events, switch_count, time_active_s, log_issues,
  /// log_records_lost. @throws std::runtime_error, after committing what it
  /// can and writing no kpis.json, if a log was left with no usable file.
  void Finish(RunResult& res);

  /// Rotates both logs (CsvStream::Rotate): the current timeseries and events
  /// files are committed at this step boundary and the next ones open, seq
  /// continuing (docs/logging.md "Rotation"). What a shadow run calls every N
  /// hours of unit time; the size limit is the constructor's
  /// LogPolicy::rotate_bytes. Never
  /// blocks on the disk under the default policy; no-op when not writing.
  void RotateLogs();

  /// Log issues turned into log_error events so far.
  int log_issues() const { return log_issues_; }

 private:
  // The stages of Step, in order (loop.cc has each one's contract and defines
  // the stage outputs).
  struct Usable;  // which channels are usable this step
  struct Levels;  // the fallback level before and after this step
  Usable CheckInputs(double t, double dt, const plant::Measurements& m, std::optional<double> recorded_u,
                     const InputPresence& present);
  void UpdateSubstitute(double dt, const plant::Measurements& m, const Usable& ok);
  Levels UpdateFallback(double t, double dt);
  std::optional<double> ReplayTrackCommand(std::optional<double> recorded_u, bool u_ok);
  tuners::Observation Observe(double t, double dt, double r, const plant::Measurements& m, const Usable& ok,
                              bool on_substitute) const;
  void EstimateLeak(double t, double dt, const Usable& ok, tuners::Observation& obs);
  void RecordFault(double t, const plant::PlantOutputs& truth);
  void RecordLeakAlarm(double t, const plant::PlantOutputs& truth, bool leak_present);
  void RecordNoiseAlarm(double t);
  void RecordSizing(double t, const plant::PlantOutputs& truth, bool leak_present);
  StepOutput Supervise(const tuners::Observation& obs, const Levels& levels, std::optional<double> track_u,
                       bool replaying, bool u_ok, double dt);
  void Record(double t, double r, const plant::Measurements& m, const plant::PlantOutputs& truth,
              const tuners::Observation& obs, const StepOutput& so);
  void Row(double t, double r, const plant::Measurements& m, const plant::PlantOutputs& truth,
           const tuners::Observation& obs, const StepOutput& so, const estimators::LeakEstimatorOutput& est);
  void WriteEvents();
  /// New issues of the log streams -> log_error events at t_s.
  void PollLogIssues(double t_s);

  Supervisor& sup_;
  estimators::LeakEstimator estimator_;
  estimators::InputQualityMonitor monitor_;
  estimators::FallbackLogic fallback_;
  estimators::OutletSubstitute substitute_;
  estimators::InputQualityStep quality_;
  estimators::LeakEstimatorOutput est_;
  std::vector<estimators::QualityEvent> qevents_;
  std::vector<estimators::FallbackTransition> ftrans_;
  double last_tgt_c_{std::numeric_limits<double>::quiet_NaN()};  ///< last usable T_gt [degC]
  double held_u_kg_s_{0.0};       ///< command held while y is unusable [kg/s]
  bool u_applied_ok_{true};       ///< the command applied over the previous step was usable
  std::optional<double> last_recorded_u_;  ///< replay: last usable recorded command [kg/s]
  FaultKpis fault_;
  double leak_onset_s_{std::numeric_limits<double>::quiet_NaN()};
  std::vector<std::string> ids_;
  bool write_{false};
  std::filesystem::path dir_;
  std::unique_ptr<CsvStream> ts_, ev_;
  std::vector<Event> events_;
  size_t events_written_{0};
  int forgotten_switches_{0};  ///< switch events dropped by ForgetWrittenEvents
  std::size_t ts_issues_seen_{0}, ev_issues_seen_{0};  ///< issues already turned into events
  int log_issues_{0};
  std::optional<KpiAccumulator> kpi_;  ///< set_kpi_window
  double last_t_s_{0.0};               ///< time of the last step recorded
  std::map<std::string, double> active_time_;
  double u_applied_kg_s_{0.0};
  bool first_{true};
};

}  // namespace hrsg::supervisor
