#pragma once
/// @file Reading a TOML file the way every hrsg file is read (scenarios, policy
/// and fallback files, model files, the tuned gains): a missing or unreadable
/// file and a TOML syntax error are a ScenarioError naming the file, line and
/// column, before any key is looked at.

#include <string>

#include <toml++/toml.h>

#include "scenarios/scenario.h"

namespace hrsg::scenarios {

/// The parsed document of `path`. @throws ScenarioError (a std::runtime_error)
/// "PATH:LINE:COL: not valid TOML: ..." or "PATH: cannot open the file".
toml::table ParseTomlFile(const std::string& path);

}  // namespace hrsg::scenarios
