#pragma once
/// @file Live shadow mode (docs/live.md "Shadow mode"): the control loop of
/// a replay run beside a running unit. Every control period the driver polls
/// a LiveSource (the unit's Modbus registers, live/modbus_source.h), builds
/// the same measurements, presence and recorded command a replay builds from
/// a row (the recorded command is the DCS's valve command read from its tag:
/// nothing is actuated), and makes the same ControlLoop::Step call, so the
/// same record gives the same decisions live and in replay.
///
/// Time: the loop's time axis is the nominal grid t_k = k dt_s, k the period
/// since the run started (t = 0 at the first poll). The loop starts stepping
/// at the first complete sample (every channel present and a finite command,
/// which becomes the command before the first step); the periods before it
/// are counted as waiting_periods and make no row. Wall clock: period k of the run starts at start + k dt_s / speed on
/// the steady clock; the poll of period k gives up at the start of period k+1
/// (its deadline), and the driver sleeps (std::this_thread::sleep_until)
/// until the next period starts. A poll that returns after its deadline is
/// *late*; the periods whose start had passed by then are *missed*: they are
/// stepped at once as steps with no sample on any channel (the loop holds, as
/// on a replay's "hold" gap; at most max_hold_steps per episode), so the logs
/// have a row per period and the laws integrate with the nominal dt. Each
/// late/missed episode is a `source` event (reason SHADOW_LATE), counted in
/// kpis.json's `live` object.
///
/// Events: the source's events (live/source.h) become `source` events in
/// events.csv (from = channel, reason = cause, evidence as given), logged
/// before the step of the poll that saw them.
///
/// Memory: nothing per step is kept. The loop streams rows and events and
/// accumulates its KPIs (KpiAccumulator); the driver calls
/// ControlLoop::ForgetWrittenEvents every step, so RunResult::events holds
/// only the events of the last period (every event is in events.csv; the
/// switch count counts all). The rolling KPI window is a ring of
/// snapshot_window_s / dt_s samples (40 bytes each), fixed at the start.
///
/// Stopping: when *stop becomes true (the CLI's SIGINT/SIGTERM handler) or
/// after duration_s of unit time, the driver finishes the current period,
/// commits the logs (the run-log .partial -> final rule) and writes kpis.json
/// with its `live` object.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "formats/output_folder.h"
#include "live/source.h"
#include "live/tag_map.h"
#include "scenarios/scenario.h"
#include "supervisor/kpis.h"
#include "supervisor/runner.h"

namespace hrsg::live {

/// Reason of the driver's own `source` events: a poll returned after its
/// period ended (late) and periods were missed (evidence: period, late by,
/// missed count).
inline constexpr const char* kShadowLate = "SHADOW_LATE";

struct ShadowOptions {
  std::string policy{"fixed:pi"};
  std::string out_dir;                  ///< required: the run folder (timeseries/events/kpis)
  std::string estimator_model{"truth"}; ///< "truth" or "reduced", as ReplayOptions::estimator_model
  std::string source_dir{};             ///< root of the data/ files; empty: the data directory
  std::uint64_t seed{0};                ///< seed of the learning tuners
  scenarios::SupervisorSpec supervisor; ///< a policy file's [supervisor] table
  scenarios::FallbackSpec fallback;     ///< --substitute, --fallback-file
  /// Setpoint [degC] when the map has no r tag (515: the paper's).
  double setpoint_c{515.0};
  /// KPI window: from_s on the loop's axis (0: from the first step), band.
  scenarios::KpiSpec kpi{};
  /// Control period [s] (1: the estimator's design period). > 0.
  double dt_s{1.0};
  /// Clock acceleration: the period in wall time is dt_s / speed; >= 1.
  /// 0: unpaced (no sleeping; each poll's deadline is now + unpaced_deadline_s,
  /// no period is late or missed): catching up from a lock-step test server
  /// or a long accelerated test, never beside a real unit.
  double speed{1.0};
  double unpaced_deadline_s{5.0};       ///< speed 0: how long one poll may take [s]
  /// Unit time to run [s] (0: until *stop): the run ends after the period
  /// whose end reaches it, counted from the first poll.
  double duration_s{0.0};
  /// Unit time between stderr status lines [s] (600: ten minutes; 0: none).
  double status_interval_s{600.0};
  /// Unit time between kpis.snapshot.json writes [s] (600; 0: none) and the
  /// rolling window it covers [s] (3600: an hour).
  double snapshot_interval_s{600.0};
  double snapshot_window_s{3600.0};
  /// Log rotation (docs/logging.md "Rotation"): every rotate_interval_s of
  /// unit time (0: never) ControlLoop::RotateLogs commits the current
  /// timeseries and events files and opens the next ones, seq continuing;
  /// rotate_bytes (0: never) rotates a file once it reaches that size
  /// (LogPolicy::rotate_bytes, set for this run's streams only).
  double rotate_interval_s{0.0};
  std::uint64_t rotate_bytes{0};
  /// Most missed periods one late episode steps (3600: an hour at 1 s, as
  /// replay's max_hold_steps); beyond it the loop's axis jumps (a GAP).
  long max_hold_steps{3600};
  /// Set by the signal handler; checked once per period. May be null.
  std::atomic<bool>* stop{nullptr};
  /// Where the status line goes (the CLI: stderr); empty: nowhere.
  std::function<void(const std::string&)> status;
  /// For the manifest only: the source's URL and the tag map's file.
  std::string source_url, tags_path;
};

/// The driver's own counters (kpis.json's `live` object with the source's).
struct ShadowStats {
  long periods{0};          ///< periods run (waiting ones included)
  long waiting_periods{0};  ///< periods before the first complete sample (no row)
  long steps{0};            ///< loop steps (rows): polled + missed
  long late_periods{0};     ///< polls that returned after their period ended
  long missed_periods{0};   ///< periods stepped with no poll (their start had passed)
  long late_episodes{0};    ///< SHADOW_LATE events
  long source_events{0};    ///< source events logged
  long incomplete_steps{0}; ///< steps with a channel not present
  long snapshots{0};        ///< kpis.snapshot.json writes
  long snapshot_failures{0};  ///< snapshot writes that failed (each a log_error event LOG_SNAPSHOT_ERROR; the run goes on)
  long rotations{0};        ///< RotateLogs calls (rotate_interval_s)
  long status_lines{0};
  double unit_time_s{0.0};  ///< unit time run: steps * dt_s
  double wall_time_s{0.0};
  bool stopped{false};      ///< ended by *stop (false: duration_s)
};

struct ShadowResult {
  supervisor::RunResult run;  ///< KPIs; events only those since the last period (ShadowOptions memory rule)
  ShadowStats stats;
  SourceCounters source;
};

/// The input-quality configuration of a shadow loop: the defaults
/// (estimators::DefaultInputQualityConfig) with each channel's range
/// intersected with its tag's [min, max] (u: the u tag's).
estimators::InputQualityConfig ShadowInputQuality(const TagMap& map);

/// The manifest text of a shadow run (kind "shadow": source URL, tag map path
/// and SHA-256, options); not rerunnable (Rerun refuses it, naming replay).
std::string ShadowManifestJson(const ShadowOptions& options);

/// Runs until *stop or duration_s (see the file comment). Writes
/// DIR/manifest.json before the first poll, DIR/kpis.snapshot.json
/// periodically, the logs and DIR/kpis.json at the end.
/// A source that never delivered a complete sample gives committed logs with
/// no row and kpis.json with steps 0 (the events say why).
/// @throws std::invalid_argument for bad options, std::runtime_error if the
/// output folder cannot be written or the logs could not be kept.
ShadowResult RunShadow(LiveSource& source, const TagMap& map, const ShadowOptions& options);

/// What a shadow run writes: a run folder (supervisor::RunFolderOutputs) and
/// kpis.snapshot.json.
const formats::OutputSpec& ShadowFolderOutputs();

}  // namespace hrsg::live
