#include "tests/support/process.h"

#include <sys/wait.h>

#include <cstdlib>

#include "tests/support/files.h"

namespace hrsg::test_support {

namespace fs = std::filesystem;

CliResult RunProgram(const std::string& program, const std::string& args, const fs::path& scratch) {
  const fs::path o = scratch / "cli_stdout.txt", e = scratch / "cli_stderr.txt";
  const std::string cmd =
      "\"" + program + "\" " + args + " > \"" + o.string() + "\" 2> \"" + e.string() + "\"";
  const int status = std::system(cmd.c_str());
  CliResult c{WIFEXITED(status) ? WEXITSTATUS(status) : -1, Slurp(o), Slurp(e)};
  fs::remove(o);
  fs::remove(e);
  return c;
}

}  // namespace hrsg::test_support
