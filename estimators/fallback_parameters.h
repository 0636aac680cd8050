#pragma once
/// @file The [fallback] parameter table: one entry per key a scenario's or a
/// fallback file's [fallback] table may set, each naming the key, its unit,
/// its valid range (and whether it is a whole number or true/false), its
/// one-line meaning and the field it sets, in FallbackConfig
/// (estimators/input_quality.h) or OutletSubstituteConfig
/// (estimators/outlet_substitute.h). It is the only place such a parameter
/// is declared; everything else comes from it:
///   - loading: the scenario loader checks every key against it
///     (scenarios::DeclaredParameterKeys(ParameterSet::kFallback), declared
///     from here when the program starts: scenarios/ knows the keys, never
///     the structs);
///   - applying: supervisor::ApplyFallbackSpec (supervisor/runner.h) sets each
///     field through it (SetFallbackParameters), then the rules between keys;
///   - validation: FallbackConfig::Validate and OutletSubstituteConfig::Validate
///     check every field it names against its entry (CheckParameterFields),
///     then the rules between fields;
///   - recording: a run's manifest writes and reads a [fallback] spec key by
///     key in its order (supervisor/manifest.cc);
///   - documentation: FallbackParametersMarkdown() (`hrsg policies
///     --fallback-keys`) is the key table of docs/scenarios.md; a test keeps
///     the two equal.
/// A new parameter is one entry in estimators/fallback_parameters.cc, and the
/// regenerated table in docs/scenarios.md.

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "scenarios/parameter_key.h"

namespace hrsg::estimators {

struct FallbackConfig;
struct OutletSubstituteConfig;

/// One [fallback] key and the field it sets: the fallback ladder's
/// (FallbackConfig) or the substitute for y's (OutletSubstituteConfig).
using FallbackParameter = scenarios::ParameterEntry<FallbackConfig, OutletSubstituteConfig>;

/// The table, in documentation order (the ladder, then the substitute).
const std::vector<FallbackParameter>& FallbackParameters();
/// The entry of `key`, or nullptr.
const FallbackParameter* FindFallbackParameter(std::string_view key);

/// Sets every value in its field, each checked against its entry first,
/// then checks the rules between the keys (a minimum below its maximum, with
/// the value in `substitute` of a key left out) and the rest of both
/// structs' Validate.
/// @throws std::invalid_argument "<at>table 'fallback': unknown key 'K'",
/// "<at>key 'fallback.K': <what is wrong>" or "<at>table 'fallback': <rule>",
/// e.g. "unit.toml:8:1: table 'fallback': substitute_min_flow_kg_s (90) must
/// be below substitute_max_flow_kg_s (78)" (`at`: "FILE:LINE:COL: " or empty).
void SetFallbackParameters(const std::map<std::string, double>& values, FallbackConfig& fallback,
                           OutletSubstituteConfig& substitute, const std::string& at);

/// Empty if every field of `fallback` (`substitute`) that a key sets is valid
/// for its entry, else "KEY: <what is wrong>" for the first that is not.
std::string CheckParameterFields(const FallbackConfig& fallback);
std::string CheckParameterFields(const OutletSubstituteConfig& substitute);

/// The key table of docs/scenarios.md ("The input fallback"), in Markdown:
/// key, type, range, default (the structs'), meaning.
std::string FallbackParametersMarkdown();

}  // namespace hrsg::estimators
