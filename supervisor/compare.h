#pragma once
/// @file Policy comparison: every policy on every scenario, in parallel over
/// cores (OpenMP), each run exactly as `hrsg run` would do it alone (runs
/// share nothing, so the results are identical to separate runs).
///
/// Writes OUT/<scenario>/<policy>/{timeseries.csv,events.csv,kpis.json} and
/// OUT/summary.json (the list of kpis.json objects), OUT/summary.csv and
/// OUT/summary.md (a Table-3-style table), all atomically. An older
/// comparison's or seed sweep's (supervisor/sweep.h) summaries in OUT are
/// removed before the runs.

#include <filesystem>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {

struct CompareOptions {
  std::vector<std::string> policies;  ///< empty or {"all"}: every policy
  std::string plant{"truth"};
  std::string out_dir;                ///< required
  int threads{0};                     ///< 0: OpenMP's default
  bool accommodate{false};            ///< RunOptions::accommodate for every run
  /// RunOptions::supervisor for every run (a policy file's parameters; its
  /// policy name is not used).
  scenarios::SupervisorSpec supervisor;
};

/// Folder-safe form of a policy name ("fixed:pi" -> "fixed_pi").
std::string PolicyFolder(const std::string& policy);

/// The policies `options` names ({"all"} or empty: every registered policy),
/// each checked, and every scenario's [supervisor] table with the policy
/// file's, before any run. @throws std::invalid_argument for an unknown
/// policy, bad parameters or two scenarios of the same name.
std::vector<std::string> CheckedPolicies(const std::vector<scenarios::Scenario>& scenarios,
                                         const CompareOptions& options);

/// One run of a comparison grid: `scenario` under `policy`, written to `out_dir`.
struct GridRun {
  scenarios::Scenario scenario;
  std::string policy;
  std::string out_dir;
};

/// Runs every entry in parallel (OpenMP, options.threads), each exactly as
/// `hrsg run` would alone; results in the order of `runs`. @throws
/// std::runtime_error naming the scenario, seed and policy of every run that
/// failed, after all runs ended.
std::vector<RunResult> RunGrid(const std::vector<GridRun>& runs, const CompareOptions& options);

/// summary.csv's header line and one run's row (no newline).
std::string SummaryCsvHeader();
std::string SummaryCsvRow(const RunResult& result);

/// The files a comparison writes in its folder and a seed sweep in each
/// seed's (summary.*), and those a sweep writes in its folder (sweep.*): each
/// command removes both sets from the folder it writes before its first run,
/// so no older result outlives a failed run as this one's.
inline constexpr const char* kCompareSummaryFiles[] = {"summary.json", "summary.csv", "summary.md"};
inline constexpr const char* kSweepSummaryFiles[] = {"sweep.json", "sweep.csv", "sweep.md"};
/// Removes both sets from `dir` (absent files are fine).
void RemoveSummaries(const std::filesystem::path& dir);

/// Writes DIR/summary.csv, DIR/summary.md and, last, DIR/summary.json (the
/// completion marker) of `results`, each atomically.
void WriteCompareSummary(const std::filesystem::path& dir, const std::vector<RunResult>& results);

/// @throws std::invalid_argument for an unknown policy or invalid
/// [supervisor] parameters of a scenario or the policy file (before any run),
/// std::runtime_error naming the scenario and policy of a run that failed
/// (after all runs ended; no summary is written then).
std::vector<RunResult> ComparePolicies(const std::vector<scenarios::Scenario>& scenarios, const CompareOptions& options);

}  // namespace hrsg::supervisor
