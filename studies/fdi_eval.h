#pragma once
/// @file Fault-detection evaluation (issue 6): the leak estimator over a grid
/// of injected leaks, plus a long fault-free run, each a closed-loop
/// supervisor::RunScenario on the chosen plant under the chosen policy.
///
/// Grid: leak size x onset condition x profile. Every cell starts at steady
/// state, the leak begins at t0 = onset_s (1000 s by default); the onset
/// conditions are (times for t0 = 1000 s, shifted with it)
///   steady      T_gt 530 degC, steam flow 65 kg/s, constant;
///   load_ramp   T_gt 530 -> 560 degC over 900..1200 s (the paper's 6 MW/min ramp);
///   flow_change steam flow 65 -> 58 kg/s over 940..1060 s at T_gt 545 degC;
/// the profiles a step, or incipient growth from 0 to the size over 600 s.
/// Per cell: detection delay (first raise at or after onset, minus onset),
/// missed (no raise within ramp + missed_window_s of the onset), the sizing
/// error f_hat - f 300 s after the leak reached its size (supervisor::FaultKpis sizing
/// sample), and whether it meets |error| <= max(10 % f, 0.02 kg/s).
///
/// Seeds: every cell runs `seeds_per_cell` times (T26-T28 ask 200), each run
/// with its own seed, and reports its runs and their spread (FdiCell).
///
/// Fault-free: `fault_free_days` independent days (seed per day), each with
/// random load ramps (T_gt 530..575 degC at <= 0.1 degC/s, steam flow
/// following the load), steam-flow changes and setpoint moves; the count of
/// raises gives false alarms per day. Cells and days run in parallel
/// (OpenMP); each is a separate supervisor::RunScenario sharing nothing, so the results do
/// not depend on the thread count.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/progress.h"
#include "supervisor/runner.h"

namespace hrsg::studies {

enum class FdiOnset {
  kSteady,      ///< constant load
  kLoadRamp,    ///< during an exhaust-temperature ramp
  kFlowChange,  ///< during a steam-flow change
};
const char* ToString(FdiOnset o);

struct FdiEvalOptions {
  std::vector<double> sizes_kg_s{0.05, 0.1, 0.2, 0.4, 0.8};  ///< leak sizes [kg/s], each in (0, 2]
  std::vector<FdiOnset> onsets{FdiOnset::kSteady, FdiOnset::kLoadRamp, FdiOnset::kFlowChange};
  std::vector<double> ramps_s{0.0, 600.0};  ///< profile: 0 step, > 0 incipient growth time [s]
  double fault_free_days{30.0};             ///< simulated fault-free days, >= 0 (0: none; fractions allowed)
  std::string policy{"fixed:pi"};
  std::string plant{"truth"};
  /// Model files of the user's own (--reduced-model, --lstm-model; docs/cli.md); empty: the shipped ones.
  scenarios::ModelsSpec models;
  std::string out_dir;        ///< where fdi.{csv,json,md} go; empty: nothing written
  bool keep_runs{false};      ///< also write every run under out_dir/runs/<name>
  int threads{0};             ///< 0: OpenMP's default
  /// Base seed: run k of cell i uses seed + i * seeds_per_cell + k; fault-free
  /// day d uses seed + max(1000, cells * seeds_per_cell) + d.
  std::uint64_t seed{1};
  int seeds_per_cell{1};      ///< runs per cell, 1..10000 (docs/reliability.md T26: 200)
  double onset_s{1000.0};     ///< leak onset of every cell [s], 300..1e5 (T26: 1500)
  /// Also run every cell once without sensor noise (FdiCell::noise_free_delay_s).
  bool noise_free_reference{false};
  double missed_window_s{600.0};  ///< missed: no raise within ramp + this after onset [s], > 0
  double temperature_noise_sd_c{0.05};  ///< sensor noise of every run [degC]
  /// Counts the runs; null: silent (not owned). With out_dir set, each run's
  /// kpis.json object is also written as it ends to
  /// out_dir/cells/<run's scenario name>.json (studies/cells.h).
  Progress* progress{nullptr};
  /// Resume a killed evaluation in out_dir: the runs with a cell file are
  /// read, the others run (studies/distributed.h); false: cells/ emptied first.
  bool resume{false};
  std::string Validate() const;  ///< empty if valid, else "field: value (expected ...)"
};

/// One run of a grid cell (one seed).
struct FdiCellRun {
  std::uint64_t seed{0};
  bool detected{false};
  bool missed{true};
  std::optional<double> delay_s;           ///< first raise at or after onset, minus onset
  std::optional<double> f_hat_sizing_kg_s; ///< f_hat 300 s after the leak reached its size
  std::optional<double> sizing_error_kg_s; ///< f_hat - f at that time
  bool sizing_ok{false};                   ///< |error| <= max(10 % f, 0.02 kg/s)
  int false_alarms{0};                     ///< raises before the onset
  std::optional<double> f_at_alarm_kg_s;   ///< true leak at the first alarm (T28)
  /// f_hat - f at the alarm and every supervisor::FaultKpis::kSizingTraceStepS after it (T27).
  std::vector<double> sizing_error_since_alarm_kg_s;
  /// T27's T_settle: the first time since the alarm, on the trace's 10 s
  /// grid, from which every later sample of that trace is within
  /// max(10 % f, 0.02 kg/s), f the leak at the end of the run; empty if the
  /// last sample is not.
  std::optional<double> sizing_settle_s;
};

/// Spread of one figure over a cell's runs (those that have it): detection
/// delays, the leak at the alarm, a sizing error. Quantiles by linear
/// interpolation between order statistics (Hyndman-Fan type 7, R's and
/// NumPy's default). All fields NaN when n == 0.
struct FdiSpread {
  int n{0};
  double mean{0.0}, sd{0.0}, q05{0.0}, q25{0.0}, median{0.0}, q75{0.0}, q95{0.0}, max{0.0};
};
/// The spread of the finite `values` (sd over n - 1, NaN for n < 2).
FdiSpread FdiSpreadOf(std::vector<double> values);

/// One grid cell: its runs, one per seed, and what they add up to.
struct FdiCell {
  double size_kg_s{0.0};
  FdiOnset onset{FdiOnset::kSteady};
  double ramp_s{0.0};
  double onset_s{1000.0};
  std::string scenario;          ///< generated scenario name (of the first seed)
  std::vector<FdiCellRun> runs;  ///< in seed order
  int detected_runs{0}, missed_runs{0}, sizing_ok_runs{0};
  int false_alarms{0};           ///< over all runs
  FdiSpread delay;               ///< over the runs with a delay
  FdiSpread f_at_alarm;          ///< the true leak at the first alarm [kg/s] (T28)
  FdiSpread sizing_settle;       ///< FdiCellRun::sizing_settle_s over the runs that settled [s]
  /// Sizing error f_hat - f [kg/s] k * supervisor::FaultKpis::kSizingTraceStepS after the
  /// alarm, over the runs that lasted that long (T27).
  std::vector<FdiSpread> sizing_error_since_alarm;
  std::optional<double> max_abs_sizing_error_kg_s;
  /// Reference delays: the same cell without sensor noise (the delay of the
  /// residual's mean response, its dynamics included; NaN if not detected),
  /// and Page's exact zero-state ARL1 [samples] of the design (kappa, h) for
  /// an i.i.d. shift of size / sigma_eps, which ignores the residual's
  /// dynamics and the clip (studies/fdi_eval.cc, docs/estimator.md).
  std::optional<double> noise_free_delay_s;
  double iid_arl1_s{0.0};
};
struct FdiFaultFree {
  double days{0.0};
  long runs{0};
  int false_alarms{0};
  double alarms_per_day{0.0};
  double design_alarms_per_day{0.0};  ///< 86400 dt / ARL0 of the estimator's design
};

struct FdiReport {
  std::string policy, plant;
  std::vector<FdiCell> cells;
  FdiFaultFree fault_free;
  double wall_time_s{0.0};
};

/// The scenario of one grid cell (public for tests and --keep-runs): the
/// load moves of `onset` placed around `onset_s` as the file comment says
/// for 1000 s.
scenarios::Scenario FdiCellScenario(double size_kg_s, FdiOnset onset, double ramp_s, std::uint64_t seed,
                                    double noise_sd_c, double onset_s = 1000.0);
/// One fault-free day with random load, flow and setpoint moves, from `seed`;
/// `duration_s` <= 86400.
scenarios::Scenario FdiFaultFreeScenario(std::uint64_t seed, double duration_s, double noise_sd_c);

/// Runs the grid and the fault-free days and, if out_dir is set, writes
/// fdi.csv (one row per run of a cell, then one fault_free row), fdi.json
/// (per cell its summary and its runs) and fdi.md.
/// @throws std::invalid_argument for invalid options (before any run),
/// std::runtime_error naming the run that failed (after all runs ended).
FdiReport RunFdiEval(const FdiEvalOptions& options);

/// The Markdown table of a report: one run per cell as it is, several per
/// cell as their spread.
std::string FdiMarkdown(const FdiReport& report);

/// The figures of docs/reliability.md T26 and T27, rendered by gnuplot
/// (`gnuplot` as in ReportOptions):
///   DIR/delay_vs_size.svg       per onset and profile, the detection delay
///                               against the leak size: median with the 25-75 %
///                               and 5-95 % ranges of the runs, the mean, and
///                               the noise-free reference if computed;
///   DIR/sizing_since_alarm.svg  per cell, the sizing error f_hat - f against
///                               the time since the alarm: median and 5-95 %,
///                               with the +-0.02 kg/s tolerance floor.
/// A figure with nothing to draw (no cell alarmed) is not written and is
/// named in `notes`. @throws std::runtime_error if gnuplot is missing or
/// fails. Returns the paths of the files written.
std::vector<std::filesystem::path> WriteFdiFigures(const FdiReport& report, const std::filesystem::path& dir,
                                                   std::vector<std::string>& notes,
                                                   const std::string& gnuplot = "gnuplot");
/// Checks before a long run that WriteFdiFigures will find gnuplot.
/// @throws std::runtime_error naming gnuplot, its package and --no-figure.
void RequireFdiFigureTools(const std::string& gnuplot = "gnuplot");

/// What `hrsg fdi-eval` writes into --out: fdi.{csv,json,md}, the two
/// figures (drawn in fdi_figure.partial/), runs/ (--keep-runs) and cells/.
const formats::OutputSpec& FdiEvalOutputs();

}  // namespace hrsg::studies
