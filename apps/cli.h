#pragma once
/// @file The command-line conventions every `hrsg` subcommand follows
/// (docs/cli.md):
///   - a usage error (unknown command or option, a value that is not a
///     number or is out of range, a missing argument) prints
///     "hrsg: error: ..." and, where one is close, "did you mean ...?" to
///     stderr and exits with status 2 (kUsageError); an error of the work
///     itself (a bad scenario, an unreadable file) exits with status 1;
///   - every numeric option is checked at parse time against its range, and
///     "abc" is reported as not a number, never as out of range;
///   - the items of a comma-separated list are trimmed of spaces;
///   - every subcommand's help ends with an example.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace hrsg::apps {

inline constexpr int kUsageError = 2;  ///< exit status of a usage error
inline constexpr int kWorkError = 1;   ///< exit status of an error of the work itself

/// Which ends of a Number range belong to it: [lo, hi] (kClosed), (lo, hi]
/// (kAboveLo: lo itself is refused, e.g. a duration that must be > 0),
/// [lo, hi) (kBelowHi: e.g. a probability below 1) or (lo, hi) (kOpen).
enum class Ends { kClosed, kAboveLo, kBelowHi, kOpen };

/// A finite number in [lo, hi] (or the half-open or open interval `ends`
/// names); `unit` ("s", "kg/s", "-" for none) is named in the message.
/// "abc", "1x", "nan" and "inf" are not numbers.
CLI::Validator Number(double lo, double hi, std::string_view unit, Ends ends = Ends::kClosed);
/// A whole number (decimal digits, optional sign) in [lo, hi].
CLI::Validator WholeNumber(std::int64_t lo, std::int64_t hi);
/// --threads: 0 (every core) up to 1024.
CLI::Validator ThreadCount();
/// A list item (or a name) with the spaces around it removed; an item that
/// is empty after trimming is refused. Add it with ->transform(Trimmed()),
/// not ->check(): CLI11's check() hands a validator a copy of the text, so
/// the trimmed text would not reach the option; transform() also puts it
/// before every check of the option, which then sees the trimmed text.
CLI::Validator Trimmed();

/// The example appended to a subcommand's help ("Example:\n  hrsg ...").
void SetExample(CLI::App* cmd, std::string_view example);

/// "hrsg X.Y.Z (commit C)": what --version prints.
std::string VersionText();

/// The closest of `names` to `word` (edit distance at most about a third of
/// its length, at least 1, at most 3), or "" if none is that close.
std::string ClosestName(std::string_view word, const std::vector<std::string>& names);

/// Parses argv with `app` and runs the chosen subcommand, applying the
/// conventions above; returns the process's exit status.
int RunCommandLine(CLI::App& app, int argc, char** argv);

}  // namespace hrsg::apps
