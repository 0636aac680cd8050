#pragma once
/// @file Output folders that cannot mislead (docs/cli.md, "Output folders").
///
/// Every command with an output folder declares once, next to the code that
/// writes them, the names it writes there (an OutputSpec). Before it writes
/// anything, PrepareOutputFolder() uses that one list twice:
///   - the check: a folder holding an entry the command did not write (a
///     user's notes, another command's outputs) is refused, untouched, unless
///     the user forces it;
///   - the cleanup: the command's own entries left by an earlier run (a
///     report, figures, old run folders, .partial files) are removed first,
///     so the folder never shows two runs' outputs side by side. Forced,
///     foreign entries are left as they are.
/// Lives in formats/ (the lowest layer) so that plant/ (calibrate), tuners/
/// (lstm dataset), supervisor/ and studies/ can each declare their own list.

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace hrsg::formats {

/// The entries one command writes into its output folder.
struct OutputSpec {
  /// The command as the user types it ("run", "lstm dataset"), for messages.
  std::string command{};
  /// Names of files or folders directly in the folder; `*` matches any run of
  /// characters ("seed_*"). NAME.partial (a file being written, or a folder of
  /// figures being drawn) is owned with NAME. A folder named here is owned
  /// with everything in it (figures/, cells/).
  std::vector<std::string> names{};
  /// More owned file names that a pattern cannot say (a run's log files,
  /// supervisor::IsRunLogFileName), or empty.
  std::function<bool(const std::string&)> owns_name{};
  /// Other lists whose names are also this command's (a run's report).
  std::vector<const OutputSpec*> includes{};
  /// A subfolder not named above is this command's if every entry in it is
  /// owned by one of these lists (a comparison's <scenario>/<policy>/ run
  /// folders); otherwise it is foreign as a whole.
  std::vector<const OutputSpec*> folders{};
  /// A subfolder that this list owns in turn is this command's too (a
  /// study's runs at any depth, a sweep's seed_K/ comparisons).
  bool nested{false};
};

/// True if `filename` (an entry directly in the folder) is one of `spec`'s
/// names, by its names, owns_name or includes; subfolders are not looked into.
bool OwnsName(const OutputSpec& spec, const std::string& filename);

/// The entries of `dir` that `spec` does not own, as paths relative to `dir`
/// (a foreign folder as "NAME/"), sorted. Empty if `dir` does not exist.
std::vector<std::string> ForeignEntries(const std::filesystem::path& dir, const OutputSpec& spec);

/// Removes every entry of `dir` that `spec` owns (recursing into subfolders
/// through spec.folders, so an old run folder that also holds a foreign file
/// loses its run files and keeps that file), except `keep` and anything that
/// contains one of them (a replay's input may be DIR/timeseries.csv).
/// @throws std::runtime_error if an entry cannot be removed (a folder that
///   still holds an older run's files would mislead).
void RemoveOwnOutputs(const std::filesystem::path& dir, const OutputSpec& spec,
                      const std::vector<std::filesystem::path>& keep = {});

/// The check and the cleanup, in that order; `keep` (the command's inputs)
/// are neither foreign nor removed. Returns "" once `dir` is ready
/// (it does not exist, is empty, holds only `spec`'s own entries, now
/// removed, or `force` is set and the foreign ones stay), else the refusal,
/// with nothing in `dir` touched:
///   "--out DIR holds files hrsg CMD did not write: a.txt, notes/ (...)".
/// `option` names the folder's option in the message ("--out", "--work").
/// The caller reports a refusal as a usage error (exit status 2).
/// @throws std::runtime_error from RemoveOwnOutputs.
std::string PrepareOutputFolder(const std::filesystem::path& dir, const OutputSpec& spec, bool force,
                                const std::vector<std::filesystem::path>& keep = {},
                                std::string_view option = "--out");

}  // namespace hrsg::formats
