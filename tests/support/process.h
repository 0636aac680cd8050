#pragma once
/// @file Running a program as the tests' user would (hrsg::test_support):
/// through the shell, its stdout and stderr captured in files and read back.

#include <filesystem>
#include <string>

namespace hrsg::test_support {

/// What a finished program left: its exit status (-1 if it did not exit
/// normally, e.g. was killed by a signal) and the bytes it wrote.
struct CliResult {
  int exit_code{-1};
  std::string out, err;
};

/// Runs `"program" args` with /bin/sh (`args` is shell text: quote paths in
/// it), stdout and stderr redirected to scratch/cli_stdout.txt and
/// scratch/cli_stderr.txt, which are read and then removed. `scratch` must
/// exist.
CliResult RunProgram(const std::string& program, const std::string& args, const std::filesystem::path& scratch);

/// `path` in double quotes, for the shell text of `args`. (Appended piece by
/// piece: GCC 12 warns -Wrestrict, falsely, on "\"" + s + "\"".)
inline std::string ShellQuoted(const std::filesystem::path& path) {
  std::string q = "\"";
  q += path.string();
  q += '"';
  return q;
}

#ifdef HRSG_CLI_PATH
/// The real `hrsg` (a test of hrsg_add_test(... RUNS_CLI) has its path).
inline CliResult RunCli(const std::string& args, const std::filesystem::path& scratch) {
  return RunProgram(HRSG_CLI_PATH, args, scratch);
}
#endif

}  // namespace hrsg::test_support
