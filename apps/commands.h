#pragma once
/// @file Subcommands of the `hrsg` command line. Each lives in its own
/// apps/cmd_<name>.cc, registers itself on the root app, and calls one library
/// function; failures print one message to stderr and exit non-zero.

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "apps/cli.h"  // the conventions every subcommand follows

namespace hrsg::apps {

void RegisterRun(CLI::App& app);
void RegisterReplay(CLI::App& app);
void RegisterShadow(CLI::App& app);
void RegisterCalibrate(CLI::App& app);
void RegisterCompare(CLI::App& app);
void RegisterModelInfo(CLI::App& app);
void RegisterLstm(CLI::App& app);
void RegisterPolicies(CLI::App& app);
void RegisterReport(CLI::App& app);
void RegisterFdi(CLI::App& app);
void RegisterRerun(CLI::App& app);
void RegisterLogCheck(CLI::App& app);
void RegisterCampaign(CLI::App& app);
void RegisterTunePi(CLI::App& app);
void RegisterServe(CLI::App& app);

/// `--highlight POLICIES` of report and compare (cmd_report.cc):
/// studies::ReportOptions::highlight.
CLI::Option* AddHighlightOption(CLI::App* cmd, std::vector<std::string>& highlight);
/// @throws CLI::ValidationError (a usage error) if 'all' comes with other names.
void CheckHighlight(const std::vector<std::string>& highlight);

}  // namespace hrsg::apps
