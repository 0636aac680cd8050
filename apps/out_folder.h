#pragma once
/// @file The output-folder rule of every subcommand with an --out folder
/// (docs/cli.md, "Output folders"): a folder holding files the command did
/// not write is a usage error unless --force; the command's own older
/// outputs are removed before it writes (formats/output_folder.h).

#include <CLI/CLI.hpp>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "formats/output_folder.h"

namespace hrsg::apps {

/// The help of every --force that lets a command write beside foreign files.
inline std::string ForceHelp(std::string_view command) {
  return "Write into an output folder that holds files hrsg " + std::string(command) +
         " did not write (they are left as they are; its own older outputs are removed either way)";
}

/// The help of every --resume of a study (studies/distributed.h).
inline std::string ResumeHelp(std::string_view command) {
  return "Complete a stopped hrsg " + std::string(command) +
         " in --out: run only the cells without a file in OUT/cells/ (same options; refused if they differ), "
         "then write the summaries as an uninterrupted run would";
}

/// Checks `dir` against `own` and removes own older outputs (never `keep`,
/// the command's inputs). Call it after every other usage check and before
/// the command writes anything.
/// @throws CLI::ValidationError (exit status 2) if `dir` holds foreign files
///   and `force` is not set; nothing in `dir` is touched then.
inline void PrepareOutFolder(const std::string& dir, const formats::OutputSpec& own, bool force,
                             const std::vector<std::filesystem::path>& keep = {},
                             std::string_view option = "--out") {
  if (const std::string why = formats::PrepareOutputFolder(dir, own, force, keep, option); !why.empty())
    throw CLI::ValidationError(why);
}

}  // namespace hrsg::apps
