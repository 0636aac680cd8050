#pragma once
/// @file Randomized fault campaign and nominal soak (docs/reliability.md T30, T38).
///
/// Campaign: `scripts` closed-loop runs of `script_s` seconds each (default
/// 1000 x 2592 s = 30 simulated days), each a fault-free day's load, flow and
/// setpoint moves (FdiFaultFreeScenario) plus one to three random faults drawn
/// from: a valve leak (step or incipient), a sensor fault on a random channel
/// (nan, inf, out of range, frozen, spike, drift, dropout), and a tuner fault
/// on a learning tuner (nan, absurd, throw, stall). Script i uses seed + i and
/// policy i mod |policies|, so the campaign is reproducible and covers every
/// policy. Every step of every run is checked against the supervisor's
/// invariants (T17): the applied command finite and inside [u_min, u_max];
/// exactly one valid active tuner; every change of the active tuner carried by
/// a `switch` event with a cause; the estimator's statistic finite.
///
/// Soak: `days` consecutive fault-free days under one policy with every alarm
/// source on; the figures are the alarm-management KPIs of ISA-18.2 / EEMUA
/// 191 (alarms per day, the most in any 10-minute window, floods of more than
/// 10 in 10 minutes, chattering of 3 or more of one alarm within 60 s), for
/// alarms and for tuner switches alike (R7).

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "studies/false_alarm.h"
#include "studies/fault_injection.h"
#include "studies/progress.h"
#include "supervisor/runner.h"

namespace hrsg::studies {

/// Which logged events are annunciated to the operator as alarms: the leak
/// alarm (alarm_raise), the start of an input fault (input_quality to a flag
/// other than good), the input fallback reaching `operator` (y held too
/// long) or `substitute` (the loop on the model estimate of y), a fallback of the chosen tuner to the PI baseline, a Simplex
/// rejection, a tuner latched out for a fault (tuner_latch), and a log file
/// that failed or dropped records (log_error, T32). Switches
/// are counted apart; clears and health changes are logged, not annunciated.
bool IsAnnunciated(const supervisor::Event& e);

/// ISA-18.2 / EEMUA 191 rates of a list of events over `duration_s`.
struct AlarmRates {
  double days{0.0};
  long annunciated{0};
  double per_day{0.0};
  int max_per_10min{0};      ///< most annunciations in any 600 s window
  int floods{0};             ///< episodes of more than 10 in a sliding 600 s window (one per 600 s at most)
  int chattering{0};         ///< episodes: 3 or more of one alarm (kind, source) within 60 s
  long switches{0};
  double switches_per_hour{0.0};
  int switch_chattering{0};  ///< episodes of 3 or more switches within 60 s
  std::map<std::string, long> by_kind;  ///< annunciations per event kind
};
/// Events must be in time order (as a run logs them).
AlarmRates ComputeAlarmRates(const std::vector<supervisor::Event>& events, double duration_s);
/// Merges the rates of consecutive, independent periods.
void Accumulate(AlarmRates& total, const AlarmRates& part);

struct CampaignOptions {
  long scripts{1000};          ///< fault scripts, >= 1
  double script_s{2592.0};     ///< length of each [s], >= 600 (1000 x 2592 s = 30 days)
  std::uint64_t seed{1};       ///< script i uses seed + i
  /// Policies, used in turn; empty: every registered policy.
  std::vector<std::string> policies;
  std::string plant{"truth"};
  /// Model files of the user's own (--reduced-model, --lstm-model; docs/cli.md); empty: the shipped ones.
  scenarios::ModelsSpec models;
  /// Wall time a stalled tuner blocks per faulty call [ms]: 250 ms, more
  /// than the supervisor's 0.2 s tuner budget. The stall sleeps, and the
  /// default synchronous budget check confirms an overrun on thread CPU time,
  /// so a stall is not rejected as a deadline miss there: what the campaign
  /// checks is that every step still ends with a valid command.
  double stall_ms{250.0};
  int threads{0};              ///< 0: OpenMP's default
  /// campaign.{json,csv,md}, and cells/script_<index>.json as each script
  /// ends (studies/cells.h); empty: nothing written
  std::string out_dir;
  Progress* progress{nullptr}; ///< counts the scripts; null: silent (not owned)
  bool resume{false};          ///< read the scripts that have a cell file, run the others (studies/distributed.h)
  std::string Validate() const;
};

/// One fault script: the scenario (with its sensor and leak faults), its
/// tuner faults and its policy.
struct CampaignScript {
  long index{0};
  std::string policy;
  scenarios::Scenario scenario;
  std::vector<TunerFaultSpec> tuner_faults;
  std::vector<std::string> labels;  ///< "kind@start_s" per fault, for the report
};
/// The deterministic script `index` of a campaign.
CampaignScript MakeCampaignScript(const CampaignOptions& options, long index, const std::vector<std::string>& policies);

/// Invariant violations (each must be 0) and what was exercised.
struct InvariantCounts {
  long steps{0};
  long invalid_u{0};             ///< applied command not finite or outside [u_min, u_max]
  long bad_active{0};            ///< active index outside the tuner list
  long unlogged_switches{0};     ///< active tuner changed without a switch event with a cause
  long nonfinite_statistic{0};   ///< detector statistic not finite
  void Add(const InvariantCounts& o);
  long violations() const { return invalid_u + bad_active + unlogged_switches + nonfinite_statistic; }
};

struct CampaignScriptResult {
  long index{0};
  std::string policy;
  std::vector<std::string> labels;
  InvariantCounts invariants;
  AlarmRates alarms;
  double iae_c_s{0.0};
  double rss_mib_after{0.0};  ///< resident set of the process that ran it, after the run [MiB]; NaN if resumed
  std::string error;          ///< a run that threw (counted as a failure)
};

struct CampaignReport {
  CampaignOptions options;
  std::vector<CampaignScriptResult> scripts;
  InvariantCounts invariants;
  AlarmRates alarms;
  std::map<std::string, long> faults_by_kind;
  long failed_runs{0};
  double rss_mib_warm{0.0};   ///< resident set after the first 10 % of the scripts [MiB]
  double rss_mib_final{0.0};  ///< after the last [MiB]
  double wall_time_s{0.0};
};

/// One script's cell file, cells/script_<index>.json: what campaign.csv
/// holds of it but the resident set (which differs from one run to the
/// next), as one JSON object (docs/outputs.md, "Cell files").
std::string CampaignScriptJson(const CampaignScriptResult& result);
/// The script result of a CampaignScriptJson text (rss_mib_after not set).
/// @throws std::runtime_error naming `where` (the cell file) and the key.
CampaignScriptResult CampaignScriptFromJson(const std::string& text, const std::string& where);

/// Runs the campaign in parallel (each script a separate run sharing nothing,
/// so the results do not depend on the thread count) and writes
/// campaign.{json,csv,md} if out_dir is set, and each script's cell file as
/// it ends (an older campaign's cells/ is removed first).
/// @throws std::invalid_argument for bad options (before any run).
CampaignReport RunCampaign(const CampaignOptions& options);
std::string CampaignMarkdown(const CampaignReport& report);

struct SoakOptions {
  double days{30.0};          ///< consecutive fault-free days, > 0
  std::uint64_t seed{1};      ///< day d uses seed + d
  std::string policy{"simplex:pinn"};
  std::string plant{"truth"};
  /// Model files of the user's own (--reduced-model, --lstm-model; docs/cli.md); empty: the shipped ones.
  scenarios::ModelsSpec models;
  int threads{0};
  /// soak.{json,md}, and cells/day_<d>.json as each day ends
  /// (studies/cells.h); empty: nothing written
  std::string out_dir;
  Progress* progress{nullptr}; ///< counts the days; null: silent (not owned)
  bool resume{false};          ///< read the days that have a cell file, run the others (studies/distributed.h)
  std::string Validate() const;
};

struct SoakReport {
  SoakOptions options;
  AlarmRates alarms;
  InvariantCounts invariants;
  long leak_alarms{0};        ///< false leak alarms (no leak is injected)
  double design_leak_alarms_per_day{0.0};
  /// The false-alarm study of the leak detector over the soak's days
  /// (studies/false_alarm.h): each day an independent restart, its exposure
  /// the day less DetectorWarmupS; soak.json's `false_alarm`.
  FalseAlarmStudy false_alarm;
  std::vector<double> rss_mib;  ///< after each day, in day order of completion
  double wall_time_s{0.0};
};
/// Day d's cell file, cells/day_<d>.json: the day's share of soak.json's
/// figures but the resident set (which differs from one run to the next),
/// as one JSON object (docs/outputs.md, "Cell files").
std::string SoakDayJson(long day_index, const scenarios::Scenario& day, const AlarmRates& alarms,
                        const InvariantCounts& invariants, int false_leak_alarms);
/// Runs the days in parallel; writes soak.{json,md} if out_dir is set, and
/// each day's cell file as it ends (an older soak's cells/ is removed first).
SoakReport RunSoak(const SoakOptions& options);
std::string SoakMarkdown(const SoakReport& report);

/// Resident set size of this process [MiB] (Linux /proc/self/status), or NaN.
double ResidentMiB();

/// What `hrsg campaign` writes into --out: campaign.{csv,json,md} and cells/.
const formats::OutputSpec& CampaignOutputs();
/// What `hrsg soak` writes into --out: soak.{json,md} and cells/.
const formats::OutputSpec& SoakOutputs();

}  // namespace hrsg::studies
