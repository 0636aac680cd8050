#pragma once
/// @file `--column ROLE=NAME`: the one way replay, calibrate and lstm predict
/// are told which column of a CSV holds what (docs/cli.md "Column roles").
/// The same roles, the same parser and the same messages everywhere:
///   - an item that is not ROLE=NAME, or a role the command does not use, is
///     a usage error (exit 2) naming the item and the command's roles;
///   - a role's column missing from the file is a work error (exit 1)
///     naming the file, the column and the role (plant::MissingColumnMessage).

#include <CLI/CLI.hpp>
#include <map>
#include <string>
#include <vector>

namespace hrsg::apps {

/// Adds `--column ROLE=NAME` (repeatable, or comma-separated) to `cmd`,
/// collecting the items in `items`; `roles` are the command's roles with
/// their default column names, listed in the help.
CLI::Option* AddColumnOption(CLI::App* cmd, std::vector<std::string>& items,
                             const std::map<std::string, std::string>& roles);

/// The roles `items` (ROLE=NAME) map, to their columns (the defaults of
/// the others are the caller's). A later item for the same role wins. @throws CLI::ValidationError for an item that is
/// not ROLE=NAME or a role not in `roles`.
std::map<std::string, std::string> ParseColumnOption(const std::vector<std::string>& items,
                                                     const std::map<std::string, std::string>& roles,
                                                     const std::string& command);

}  // namespace hrsg::apps
