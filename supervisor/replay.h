#pragma once
/// @file Shadow-mode evaluation on recorded plant data (a historian export, or
/// a run's own timeseries.csv as it is). No plant and nothing actuated: the
/// estimator and every tuner run on the recorded measurements through the
/// same ControlLoop as a simulation; the outputs record what each tuner would
/// have commanded, which one the policy would have chosen, and the alarms.
///
/// Data quality, never silent (each an event in events.csv and a count in
/// kpis.json's `replay` object; and, per channel, the loop's input-quality
/// flags: "input_quality" events with INPUT_GAP / INPUT_NONFINITE / ... at
/// the start and end of each episode, its duration in the end event's
/// evidence, and the q_* columns of timeseries.csv):
///   - a row whose time is not after the previous one (backward, duplicate) is
///     rejected with its line number ("skip"/"hold": dropped; "refuse": error);
///   - a forward jump larger than dt (1 + dt_tolerance) is a GAP: "hold" fills
///     the missing steps with no sample on any channel (every channel GAP;
///     nothing is interpolated or fabricated: tuners do not learn, the
///     estimator freezes, the laws and the command hold; at most
///     max_hold_steps per gap), "skip" resumes at the next row with that row
///     flagged GAP, "refuse" stops with an error;
///   - a missing, empty or non-numeric cell (NaN, Inf) makes that step's
///     measurements invalid ("hold": the step is evaluated flagged invalid, so
///     the laws hold and nothing learns or feeds the detector; "skip": the row
///     is dropped; "refuse": error naming the column and the line).
/// The laws always integrate with the nominal dt, never a raw time difference.
///
/// With an output folder, DIR/manifest.json is written before the first step
/// (kind "replay": the data file's path and SHA-256, every option below, the
/// data/ hashes), so `hrsg rerun DIR` reproduces the replay bit for bit and
/// refuses if the data file changed (supervisor/manifest.h, T34).

#include <functional>
#include <map>
#include <optional>
#include <string>

#include "supervisor/record_reader.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {

enum class GapPolicy { kHold, kSkip, kRefuse };

struct ReplayOptions {
  std::string policy{"fixed:pi"};
  std::string out_dir;                 ///< empty: nothing written
  /// Model calibration the estimator uses: "truth" (the shipped calibration
  /// against the truth plant, standing in for a real unit) or "reduced".
  std::string estimator_model{"truth"};
  GapPolicy gaps{GapPolicy::kHold};
  /// Nominal step; 0: the median time difference of the first
  /// RecordReader::kNominalStepRows rows (the record is streamed, never held).
  double dt_s{0.0};
  /// How the time column is read (supervisor/record_reader.h): numbers of
  /// seconds, ISO 8601, or day/month-first dates when named.
  TimeFormat time_format{TimeFormat::kAuto};
  double dt_tolerance{0.1};            ///< relative jitter accepted before a gap, 0..1
  /// Most steps "hold" fabricates for one gap (default 3600: an hour at 1 s).
  /// A longer gap (a corrupt or jumping timestamp) is held that long, then the
  /// replay resumes at the next row as under "skip"; both are logged. Without
  /// the cap a timestamp of 1e12 s would make the replay run for ever.
  long max_hold_steps{3600};
  double setpoint_c{515.0};            ///< used when the data has no setpoint column
  scenarios::KpiSpec kpi{};
  /// How `kpi` was chosen (ResolveReplayKpiWindow's source): "manifest",
  /// "option" or "guessed" (a warning). Reported in kpis.json's replay
  /// object; not part of the configuration (the window itself is).
  std::string kpi_window{"guessed"};
  /// Column names by role: t, r, y, x2, t_in, tgt, steam_flow, u (and the
  /// optional u_prev, leak_true, y_true). Defaults: a run's own
  /// timeseries.csv. y_true (a run's y_c) is the outlet temperature the KPIs
  /// are computed on when the record has it; else the measured y.
  std::map<std::string, std::string> columns;
  std::string source_dir{};
  /// Seed of the learning tuners: the recorded run's own seed (its kpis.json)
  /// reproduces its shadow proposals.
  std::uint64_t seed{0};
  /// Policy and supervisor parameters (a policy file's [supervisor] table).
  scenarios::SupervisorSpec supervisor;
  /// The input fallback's settings (`--substitute`, `--substitute-max`):
  /// the recorded y lost past the hold can be replayed on the substitute.
  scenarios::FallbackSpec fallback;
  /// Progress (the CLI's stderr line; not in the manifest): called with
  /// (rows read, -1: a stream's length is not known) every kProgressSteps
  /// rows and after the last.
  std::function<void(long, long)> progress;
};

/// The KPI window of a replay and where it came from.
struct ReplayKpiWindow {
  scenarios::KpiSpec kpi;     ///< from_s and band_c
  std::string source;         ///< "manifest", "option" or "guessed"
  std::string manifest_path;  ///< the manifest read, if any
};

/// The KPI window of a replay of `data_path`, so that the replay of a run's
/// timeseries.csv scores the same samples the run did:
///   from_s: `start_s` if given ("option"); else the recorded run's
///     kpi.from_s from `manifest_path` if given, else from manifest.json
///     beside the data when the data file is named timeseries.csv (a run's or
///     a replay's folder; "manifest"); else 0 s on the record's time axis
///     ("guessed": the replay warns);
///   band_c: `band_c` if given, else the manifest's, else 1 degC.
/// A manifest is read only when something is taken from it. The window has
/// no end: no run has one (the KPIs run to the last sample).
/// @throws std::runtime_error naming the manifest and the key when a given
/// or found manifest cannot be read or lacks the window.
ReplayKpiWindow ResolveReplayKpiWindow(const std::string& data_path, const std::string& manifest_path,
                                       std::optional<double> start_s, std::optional<double> band_c);

/// Parses "hold", "skip", "refuse". @throws std::invalid_argument.
GapPolicy ParseGapPolicy(const std::string& s);
/// "hold", "skip" or "refuse": the name ParseGapPolicy reads.
const char* ToString(GapPolicy g);

/// @throws std::runtime_error naming the file, the column and the line for
/// missing columns, too few rows, refused data; std::invalid_argument for an
/// unknown policy or role.
/// `csv_path` "-" reads standard input (nothing to hash: its manifest
/// cannot be rerun). The record is read one row at a time: memory does not
/// grow with its length (docs/cli.md "replay").
RunResult ReplayRecording(const std::string& csv_path, const ReplayOptions& options);

}  // namespace hrsg::supervisor
