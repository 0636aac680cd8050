#pragma once
/// @file --fallback-file FILE, --substitute and --substitute-max S: the input
/// fallback's settings on the commands that run the loop on measurements they
/// did not simulate (replay, shadow; docs/cli.md). The flags win over the
/// file's [fallback] table (docs/scenarios.md).

#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "scenarios/scenario.h"

namespace hrsg::apps {

struct FallbackOptions {
  std::string file;             ///< --fallback-file (empty: not given)
  bool substitute{false};       ///< --substitute
  double substitute_max_s{1800.0};  ///< --substitute-max [s]
  CLI::Option* substitute_max_option{nullptr};  ///< set by AddFallbackOptions: was it given?
  /// The file's [fallback] table with the flags over it.
  /// @throws CLI::ValidationError if --substitute-max is given without the
  /// substitute switched on (by the flag or the file); what LoadFallbackFile
  /// throws for a bad file (FILE:LINE: KEY).
  scenarios::FallbackSpec Spec() const;
};

/// Adds the three options to `cmd`, filling `*fallback`. --substitute-max is
/// checked against the range of the [fallback] key it sets
/// (estimators/fallback_parameters.h) when it is parsed.
void AddFallbackOptions(CLI::App* cmd, const std::shared_ptr<FallbackOptions>& fallback);

}  // namespace hrsg::apps
