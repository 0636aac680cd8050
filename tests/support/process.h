#pragma once
/// @file Running a program as the tests' user would (hrsg::test_support):
/// through the shell, its stdout and stderr captured in files and read back.

#include <filesystem>
#include <string>
#include <string_view>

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

/// `part` occurs in `text` (what the CLI tests ask of stdout and stderr).
inline bool Has(std::string_view text, std::string_view part) { return text.find(part) != std::string_view::npos; }

/// The CLI tests' short scenario: 60 s at 65 kg/s on setpoint, the exhaust
/// stepping 530 -> 540 degC over 20-50 s (a second of Release time a run).
inline constexpr const char* kShortScenarioToml = R"(name = "short"
duration_s = 60.0
dt_s = 1.0
seed = 5
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [20, 530.0], [50, 540.0]]
steam_flow_kg_s = [[0, 65.0]]
)";

}  // namespace hrsg::test_support
