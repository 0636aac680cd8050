#pragma once
/// @file Policy comparison: every policy on every scenario, in parallel over
/// cores (OpenMP), each run exactly as `hrsg run` would do it alone (runs
/// share nothing, so the results are identical to separate runs).
///
/// Variants (`hrsg compare --policy-file A.toml --policy-file B.toml ...`):
/// with two or more policy files each is a labelled variant, its label the
/// file's stem; every policy runs under every variant's parameters, and each
/// (policy, variant) is one row named "<policy>@<label>" (supervisor::RunResult::policy,
/// so the summaries, the KPI table, a seed sweep's statistics and the report
/// show one row per variant), in OUT/<scenario>/<PolicyFolder of the row>/.
/// With one policy file (or none) nothing changes: rows are policies.
///
/// Writes OUT/<scenario>/<policy>/{timeseries.csv,events.csv,kpis.json} and
/// OUT/summary.json (the list of kpis.json objects), OUT/summary.csv and
/// OUT/summary.md (a Table-3-style table), all atomically; while the runs
/// go, OUT/cells/<scenario>__<policy folder>.json as each ends (RunGrid).
/// An older comparison's or seed sweep's (studies/sweep.h) summaries and
/// cells/ in OUT are removed before the runs.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/progress.h"
#include "supervisor/runner.h"

namespace hrsg::studies {

/// A labelled set of [supervisor] parameters: one policy file of several
/// given to `hrsg compare`.
struct PolicyVariant {
  std::string label;  ///< the row suffix and folder part (CheckVariantLabel)
  scenarios::SupervisorSpec supervisor;  ///< its policy name is not used: CompareOptions::policies names them
};

struct CompareOptions {
  std::vector<std::string> policies;  ///< empty or {"all"}: every policy
  std::string plant{"truth"};
  std::string out_dir;                ///< required
  int threads{0};                     ///< 0: OpenMP's default
  bool accommodate{false};            ///< supervisor::RunOptions::accommodate for every run
  /// supervisor::RunOptions::supervisor for every run (a policy file's parameters; its
  /// policy name is not used). Must be empty when `variants` is not.
  scenarios::SupervisorSpec supervisor;
  /// Empty: one row per policy (above). Else every policy runs under each
  /// variant's parameters, one row "<policy>@<label>" per pair, policy-major.
  std::vector<PolicyVariant> variants;
  Progress* progress{nullptr};        ///< counts the runs (RunGrid); null: silent (not owned)
  /// Resume a killed comparison or sweep in out_dir: the runs with a cell
  /// file are read, the others run (studies/distributed.h). false: cells/ is
  /// emptied first.
  bool resume{false};
};

/// Folder-safe form of a policy name ("fixed:pi" -> "fixed_pi").
std::string PolicyFolder(const std::string& policy);

/// A variant's label: the stem of its policy file ("a/b/no_leak.toml" ->
/// "no_leak"). @throws std::invalid_argument if it is not a valid label.
std::string VariantLabelOf(const std::string& policy_file);
/// Refuses a label that is not 1..64 characters of [A-Za-z0-9_-] starting
/// with a letter or digit, so that "<policy>@<label>" is safe as a folder
/// name, a CSV cell and a figure-file suffix. @throws std::invalid_argument.
void CheckVariantLabel(const std::string& label);

/// One row of a comparison: `policy` run with `supervisor` (the policy
/// file's or a variant's parameters), named `name` (the policy, or
/// "<policy>@<label>", supervisor::RunRowName), in OUT/<scenario>/`folder`.
struct CompareRow {
  std::string name, policy, label, folder;
  scenarios::SupervisorSpec supervisor;
};

/// The rows `options` names: its policies ({"all"} or empty: every
/// registered policy), each checked, times its variants if any; every
/// scenario's [supervisor] table checked with each policy file's or
/// variant's, before any run. @throws std::invalid_argument for an unknown
/// or repeated policy, bad parameters, two scenarios of the same name, a bad
/// or repeated label, two rows in one folder, or both a policy file and
/// variants.
std::vector<CompareRow> CheckedRows(const std::vector<scenarios::Scenario>& scenarios, const CompareOptions& options);

/// The rows' names (CheckedRows): the policies when there are no variants.
std::vector<std::string> CheckedPolicies(const std::vector<scenarios::Scenario>& scenarios,
                                         const CompareOptions& options);

/// One run of a comparison grid: `scenario` under `policy`, written to
/// `out_dir`; with a label, under `supervisor` (in place of the options'),
/// named "<policy>@<label>".
struct GridRun {
  scenarios::Scenario scenario;
  std::string policy;
  std::string out_dir;
  std::string label{};
  std::optional<scenarios::SupervisorSpec> supervisor{};
};

/// The grid entry of `row` on `sc`, written to `dir`.
GridRun GridRunOf(const scenarios::Scenario& sc, const CompareRow& row, const std::filesystem::path& dir);

/// The stem of a grid run's cell file: its folder relative to `study_dir`,
/// '/' replaced by "__" ("leak_step__fixed_pi", a sweep's
/// "seed_3__leak_step__fixed_pi"): unique as the run folders are.
std::string GridCellStem(const std::filesystem::path& study_dir, const GridRun& run);

/// Runs every entry (studies/distributed.h: in parallel over
/// options.threads, over MPI ranks when started by mpirun), each exactly as
/// `hrsg run` would alone; results in the order of `runs`, each read back
/// from its cell record (RunCellJson), so they are the same whichever
/// process ran them. With options.out_dir set, each run's record is also
/// written as it ends to OUT/cells/<GridCellStem>.json (studies/cells.h; an
/// older study's cells/ is removed first unless options.resume). @throws
/// std::runtime_error naming the scenario, seed and policy of every run that
/// failed, after all runs ended.
std::vector<supervisor::RunResult> RunGrid(const std::vector<GridRun>& runs, const CompareOptions& options);

/// summary.csv's header line and one run's row (no newline).
std::string SummaryCsvHeader();
std::string SummaryCsvRow(const supervisor::RunResult& result);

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
void WriteCompareSummary(const std::filesystem::path& dir, const std::vector<supervisor::RunResult>& results);

/// @throws std::invalid_argument for an unknown policy or invalid
/// [supervisor] parameters of a scenario or the policy file (before any run),
/// std::runtime_error naming the scenario and policy of a run that failed
/// (after all runs ended; no summary is written then).
std::vector<supervisor::RunResult> ComparePolicies(const std::vector<scenarios::Scenario>& scenarios, const CompareOptions& options);

/// What `hrsg compare` writes into --out: the summaries of ComparePolicies
/// and of SeedSweep (summary.*, sweep.*), cells/ (one file per finished
/// study cell), the report, and the run folders <scenario>/<policy>/; a
/// sweep's seed_K/ comparisons are folders this list owns in turn.
const formats::OutputSpec& CompareOutputs();

}  // namespace hrsg::studies
