#pragma once
/// @file Policy comparison: every policy on every scenario, in parallel over
/// cores (OpenMP), each run exactly as `hrsg run` would do it alone (runs
/// share nothing, so the results are identical to separate runs).
///
/// Writes OUT/<scenario>/<policy>/{timeseries.csv,events.csv,kpis.json} and
/// OUT/summary.json (the list of kpis.json objects), OUT/summary.csv and
/// OUT/summary.md (a Table-3-style table), all atomically.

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

/// @throws std::invalid_argument for an unknown policy or invalid
/// [supervisor] parameters of a scenario or the policy file (before any run),
/// std::runtime_error naming the scenario and policy of a run that failed
/// (after all runs ended; no summary is written then).
std::vector<RunResult> ComparePolicies(const std::vector<scenarios::Scenario>& scenarios, const CompareOptions& options);

}  // namespace hrsg::supervisor
