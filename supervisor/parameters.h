#pragma once
/// @file The [supervisor] parameter table: one entry per key a scenario's or
/// a policy file's [supervisor] table may set (besides `policy`), each naming
/// the key, its unit, its valid range (and whether it is a whole number), its
/// one-line meaning and the field it sets. It is the only place a parameter
/// is declared; everything else comes from it:
///   - loading: the scenario loader checks every key against it
///     (scenarios::DeclaredParameterKeys(ParameterSet::kSupervisor), declared
///     from here when the program starts: scenarios/ knows the keys, never
///     the structs);
///   - applying: ApplySupervisorSpec (supervisor/runner.h) sets each field
///     through it (SetSupervisorParameters);
///   - validation: SupervisorConfig::Validate and PolicyParams::Validate check
///     every field it names against its entry (CheckParameterFields), then
///     the rules between fields;
///   - documentation: SupervisorParametersMarkdown() (`hrsg policies --keys`)
///     is the key table of docs/scenarios.md; a test keeps the two equal.
/// A new parameter is one entry in supervisor/parameters.cc, and the
/// regenerated table in docs/scenarios.md.

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "scenarios/parameter_key.h"

namespace hrsg::tuners {
struct PinnConfig;
}

namespace hrsg::supervisor {

struct SupervisorConfig;
struct PolicyParams;

using scenarios::ParameterField;

/// One [supervisor] key and the field it sets, in one of the structs a
/// [supervisor] table configures: the policies' (PolicyParams), the
/// supervisor's (SupervisorConfig) or the PINN tuner's (tuners::PinnConfig,
/// for ablations).
using SupervisorParameter = scenarios::ParameterEntry<PolicyParams, SupervisorConfig, tuners::PinnConfig>;

/// The table, in documentation order (policies, supervisor, PINN).
const std::vector<SupervisorParameter>& SupervisorParameters();
/// The entry of `key`, or nullptr.
const SupervisorParameter* FindSupervisorParameter(std::string_view key);

/// Sets every value in its field, each checked against its entry first.
/// @throws std::invalid_argument "<at>table 'supervisor': unknown key 'K'" or
/// "<at>key 'supervisor.K': <what is wrong>" (`at`: "FILE:LINE:COL: " or empty).
void SetSupervisorParameters(const std::map<std::string, double>& values, SupervisorConfig& config,
                             PolicyParams& policy, tuners::PinnConfig& pinn, const std::string& at);

/// Empty if every field of `config` (`policy`) that a key sets is valid for
/// its entry, else "KEY: <what is wrong>" for the first that is not.
std::string CheckParameterFields(const SupervisorConfig& config);
std::string CheckParameterFields(const PolicyParams& policy);

/// The key table of docs/scenarios.md ("The policy and its parameters"), in
/// Markdown: key, type, range, default, meaning; `policy` first.
std::string SupervisorParametersMarkdown();

}  // namespace hrsg::supervisor
