#pragma once
/// @file Seed sweep: a policy comparison repeated over noise realisations,
/// with paired statistics (`hrsg compare ... --seeds 1-20`).
///
/// One run's KPIs are one draw of the sensor noise (and of the PINN's
/// hidden-layer initialisation): a difference of a few thousandths of a degree
/// in overshoot between two policies on one seed says nothing about which is
/// better. A sweep runs every policy on every scenario with each seed in
/// place of the scenario's own, and compares the policies seed by seed, so
/// that each pair of runs shares its noise realisation (a paired design).
///
/// Layout of OUT:
///   seed_<k>/               one complete comparison per seed, exactly what
///                           `hrsg compare` writes for the scenarios with
///                           seed = k (summary.{json,csv,md}, one folder per run)
///   sweep.csv               one row per run: seed first, then summary.csv's columns
///   sweep.md                per scenario, the statistics table (below)
///   sweep.json              the same statistics, written last: the completion marker
///   cells/                  each run's kpis.json object as it ends,
///                           seed_<k>__<scenario>__<policy folder>.json (RunGrid)
///
/// Statistics, per scenario and policy, over the seeds: median, mean, sample
/// standard deviation, min and max of the IAE, the max overshoot and the
/// switch count; and, against the scenario's baseline policy, paired on the
/// seed: the mean and standard deviation of the difference (policy minus
/// baseline; negative is better for both KPIs), how many seeds the policy is
/// lower, equal or higher, and the two-sided exact sign test's p-value
/// (ties dropped). The baseline is `baseline` if named, else the `fixed:*`
/// policy with the lowest median IAE on that scenario (the first fixed
/// policy if every fixed median is NaN, the first policy if none is fixed).
/// The default baseline is chosen from the same runs it is then compared
/// with, so the other fixed policies' p-values against it lean towards
/// "worse"; name one with --baseline for an unbiased test of them.
///
/// With variants (studies/compare.h, two or more --policy-file) the rows
/// are "<policy>@<label>", everywhere a policy name stands above (folders,
/// sweep.csv, the statistics, --baseline).

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/compare.h"
#include "supervisor/runner.h"

namespace hrsg::studies {

/// Parses a seed list: comma-separated seeds or inclusive ranges A-B
/// ("1-12", "3,7,40-42"). Seeds are decimal integers in [0, 2^63). @throws
/// std::invalid_argument naming the bad token (empty list or item, not a
/// number, A > B, a repeated seed, more than kMaxSweepSeeds).
std::vector<std::uint64_t> ParseSeedList(const std::string& spec);
inline constexpr std::size_t kMaxSweepSeeds = 10000;

/// "1-3,7": the compact form of a seed list (runs of consecutive seeds joined).
std::string FormatSeedList(const std::vector<std::uint64_t>& seeds);

/// Spread of one KPI over the seeds, of its finite values: n counts them,
/// nonfinite counts the NaN and infinite ones left out (a KPI can be
/// non-finite, kpis.json's T37 rule). sd is the sample standard deviation
/// (n - 1); NaN when n < 2. All NaN when n == 0.
struct Spread {
  int n{0};
  int nonfinite{0};
  double median{0.0}, mean{0.0}, sd{0.0}, min{0.0}, max{0.0};
};
Spread SpreadOf(std::vector<double> values);

/// Two-sided exact sign test: p = min(1, 2 P(X <= min(lower, higher))),
/// X ~ Binomial(lower + higher, 1/2); 1 when lower + higher == 0.
double SignTestP(int lower, int higher);

/// Policy against baseline, paired element by element (same seed).
/// diff = policy - baseline; lower: diff < 0 (an infinite difference counts
/// by its sign, a NaN one in none); n, mean_diff and sd_diff are over the
/// finite differences.
struct Paired {
  int n{0}, lower{0}, ties{0}, higher{0};
  double mean_diff{0.0}, sd_diff{0.0};  ///< sd_diff NaN when n < 2
  double sign_test_p{1.0};
};
/// @throws std::invalid_argument if the lengths differ.
Paired PairedOf(const std::vector<double>& policy, const std::vector<double>& baseline);

struct SweepRow {
  std::string scenario, policy;
  Spread iae_c_s, max_overshoot_c, switch_count;
  bool is_baseline{false};
  Paired iae_vs_baseline, overshoot_vs_baseline;  ///< unset (n = 0) for the baseline itself
};

struct SweepResult {
  std::vector<std::uint64_t> seeds;
  std::string plant{"truth"};           ///< CompareOptions::plant of the runs
  bool accommodate{false};              ///< CompareOptions::accommodate of the runs
  std::vector<std::string> scenarios;   ///< in the order given
  std::vector<std::string> policies;    ///< in the order compared
  std::vector<std::string> baselines;   ///< per scenario
  std::vector<SweepRow> rows;           ///< scenario-major, then policy order
  std::vector<supervisor::RunResult> runs;          ///< seed-major, then scenario, then policy
};

struct SweepOptions {
  CompareOptions compare;             ///< out_dir: the sweep's folder
  std::vector<std::uint64_t> seeds;   ///< non-empty, distinct
  std::string baseline;               ///< empty: per scenario, the best fixed policy by median IAE
};

/// The statistics of a sweep's runs (pure; SeedSweep calls it). `runs` must
/// hold exactly one run per seed, scenario and policy. @throws
/// std::invalid_argument if one is missing or repeated or `baseline` is not
/// a policy.
SweepResult SweepStatistics(std::vector<supervisor::RunResult> runs, const std::vector<std::uint64_t>& seeds,
                            const std::vector<std::string>& scenarios, const std::vector<std::string>& policies,
                            const std::string& baseline);

/// Runs the sweep (all runs of all seeds in one parallel pool) and writes
/// OUT as the file comment says. Before any run, checks what ComparePolicies
/// checks, the seeds and the baseline; then removes OUT's summary.* and
/// sweep.* and every OUT/seed_*/summary.* (an older sweep's or comparison's),
/// so that if a run fails no summary is left that looks like this sweep's
/// result. @throws std::invalid_argument, std::runtime_error.
SweepResult SeedSweep(const std::vector<scenarios::Scenario>& scenarios, const SweepOptions& options);

/// The Markdown of sweep.md.
std::string SweepTable(const SweepResult& sweep);

/// The statistics table's column headers and one row's cells, as sweep.md
/// and the sweep report (docs/report.md) show them: policy; IAE median,
/// mean ± sd; MO median, mean ± sd; switches median; then against the
/// baseline dIAE mean ± sd, lower/tie/higher, p, and the same for MO (the
/// baseline's row says "baseline" there and leaves the rest empty).
std::vector<std::string> SweepTableHeader();
std::vector<std::string> SweepTableCells(const SweepRow& row);
/// Where the two paired blocks (d mean ± sd, lower/tie/higher, p) start in
/// those cells.
inline constexpr std::size_t kSweepIaePairedCell = 6, kSweepMoPairedCell = 9;

/// Reads a sweep back from its folder: sweep.json for the seeds, scenarios,
/// policies, baselines, plant and accommodation, sweep.csv for the runs'
/// KPIs (exact: the CSV holds shortest round-trip numbers), and recomputes
/// the statistics from those runs with SweepStatistics, so that what is
/// drawn per seed and what is tabulated cannot disagree. The result's runs
/// carry only what sweep.csv holds (seed, scenario, policy, plant, the KPIs,
/// switch_count). @throws std::runtime_error naming the file and the key, or
/// the row (file line) and column of a bad cell; naming a run sweep.json
/// lists that sweep.csv lacks or repeats; or if a recorded baseline is not
/// the one the runs give.
SweepResult ReadSweep(const std::filesystem::path& dir);

}  // namespace hrsg::studies
