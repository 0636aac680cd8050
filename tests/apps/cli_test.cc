// The command-line conventions of apps/cli.h (docs/cli.md) on the real
// `hrsg`: exit statuses 0/1/2, "hrsg: error: ..." with a did-you-mean, numbers
// checked at parse time, list items trimmed, an example in every help, and
// no output folder left by a usage error. Every case is a usage error, a
// help text or a run of a few steps: the whole test takes under 2 s.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "supervisor/version.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

#ifndef HRSG_CLI_PATH
#error "HRSG_CLI_PATH must name the hrsg executable (tests/apps/CMakeLists.txt)"
#endif

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using test_support::CliResult;

std::string Quote(const fs::path& path) { return test_support::ShellQuoted(path); }

const std::string kPaper = Quote(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "paper_load_ramp_leak.toml");

using test_support::Has;

class Cli : public ::testing::Test {
 protected:
  Cli() : scratch_("hrsg_cli_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {}
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  std::string Quoted(const std::string& leaf) const { return Quote(scratch_ / leaf); }
  /// A usage error: status 2, "hrsg: error: " first on stderr, nothing on stdout.
  static void ExpectUsageError(const CliResult& c, const std::string& args) {
    EXPECT_EQ(c.exit_code, 2) << args << "\n" << c.err;
    EXPECT_EQ(c.err.rfind("hrsg: error: ", 0), 0u) << args << "\n" << c.err;
    EXPECT_EQ(c.out, "") << args;
  }
  test_support::ScratchDir scratch_;
};

/// The names listed under "Subcommands:" in a help text.
std::vector<std::string> Subcommands(const std::string& help) {
  std::vector<std::string> names;
  std::istringstream in(help);
  bool in_list = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("Subcommands:", 0) == 0) {
      in_list = true;
      continue;
    }
    if (!in_list) continue;
    if (line.rfind("  ", 0) != 0 || line.size() < 3 || line[2] == ' ') break;
    names.push_back(line.substr(2, line.find(' ', 2) - 2));
  }
  return names;
}

TEST_F(Cli, VersionPrintsTheVersionAndTheCommit) {
  const CliResult c = Run("--version");
  EXPECT_EQ(c.exit_code, 0) << c.err;
  EXPECT_EQ(c.out.rfind(std::string("hrsg ") + supervisor::Version() + " (commit ", 0), 0u) << c.out;
  EXPECT_TRUE(c.out.size() >= 2 && c.out.substr(c.out.size() - 2) == ")\n") << c.out;
  EXPECT_EQ(c.err, "");
}

TEST_F(Cli, AnUnknownCommandIsNamedWithTheClosestOne) {
  const CliResult bogus = Run("bogus");
  ExpectUsageError(bogus, "bogus");
  EXPECT_TRUE(Has(bogus.err, "hrsg: error: unknown command 'bogus'")) << bogus.err;
  EXPECT_TRUE(Has(bogus.err, "Commands: run, replay")) << bogus.err;  // nothing is close: the list
  const CliResult rn = Run("rn");
  ExpectUsageError(rn, "rn");
  EXPECT_TRUE(Has(rn.err, "unknown command 'rn'")) << rn.err;
  EXPECT_TRUE(Has(rn.err, "Did you mean 'run'?")) << rn.err;
  const CliResult sub = Run("lstm tran");
  ExpectUsageError(sub, "lstm tran");
  EXPECT_TRUE(Has(sub.err, "Did you mean 'train'?")) << sub.err;
}

TEST_F(Cli, AnUnknownOptionIsNamedWithTheClosestOne) {
  const CliResult c = Run("run " + kPaper + " --sed 3 --out " + Quoted("out"));
  ExpectUsageError(c, "--sed");
  EXPECT_TRUE(Has(c.err, "unknown option '--sed'")) << c.err;
  EXPECT_TRUE(Has(c.err, "Did you mean '--seed'?")) << c.err;
  EXPECT_TRUE(Has(c.err, "Run 'hrsg run --help' for usage.")) << c.err;
}

TEST_F(Cli, ANumberIsCheckedAtParseTime) {
  const std::string run = "run " + kPaper + " --out " + Quoted("out") + " ";
  const CliResult abc = Run(run + "--seed abc");
  ExpectUsageError(abc, "--seed abc");
  EXPECT_TRUE(Has(abc.err, "--seed: 'abc' is not a number")) << abc.err;
  const CliResult frac = Run(run + "--seed 1.5");
  ExpectUsageError(frac, "--seed 1.5");
  EXPECT_TRUE(Has(frac.err, "--seed: '1.5' is not a whole number")) << frac.err;
  const CliResult neg = Run(run + "--seed -1");
  ExpectUsageError(neg, "--seed -1");
  EXPECT_TRUE(Has(neg.err, "--seed: -1 is outside [0, 9223372036854775807]")) << neg.err;

  for (const std::string& cmd : {"compare " + kPaper, std::string("campaign")}) {
    const CliResult t = Run(cmd + " --threads -3 --out " + Quoted("out"));
    ExpectUsageError(t, cmd + " --threads -3");
    EXPECT_TRUE(Has(t.err, "--threads: -3 is outside [0, 1024]")) << t.err;
  }
  // A half-open range names its open end; a unit is named.
  const CliResult band = Run("replay data.csv --band 0 --out " + Quoted("out"));
  ExpectUsageError(band, "--band 0");
  EXPECT_TRUE(Has(band.err, "--band: 0 is outside (0, 50] C")) << band.err;
  // Each item of a numeric list.
  const CliResult sizes = Run("fdi-eval --sizes 0.1,3 --out " + Quoted("out"));
  ExpectUsageError(sizes, "--sizes 0.1,3");
  EXPECT_TRUE(Has(sizes.err, "--sizes: 3 is outside [0.0001, 2] kg/s")) << sizes.err;
  // "inf" and "nan" are not numbers.
  const CliResult inf = Run("lstm train --dataset d --out m.json --lr inf");
  ExpectUsageError(inf, "--lr inf");
  EXPECT_TRUE(Has(inf.err, "--lr: 'inf' is not a number")) << inf.err;
}

TEST_F(Cli, ListItemsAreTrimmed) {
  const fs::path sc = scratch_ / "short.toml";
  test_support::WriteFile(sc,
                          "name = \"short\"\nduration_s = 20.0\ndt_s = 1.0\nseed = 3\n[signals]\n"
                          "setpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, 530.0]]\nsteam_flow_kg_s = [[0, 65.0]]\n");
  const fs::path out = scratch_ / "cmp";
  const CliResult c =
      Run("compare " + Quote(sc) + " --policies \"fixed:pi, fixed:pi_paper \" --threads 1 --no-report --out " + Quote(out));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_TRUE(Has(c.out, "| short | fixed:pi |")) << c.out;
  EXPECT_TRUE(Has(c.out, "| short | fixed:pi_paper |")) << c.out;
  EXPECT_TRUE(fs::exists(out / "short" / "fixed_pi_paper" / "kpis.json"));
  // An item empty after trimming is a usage error.
  const CliResult empty = Run("compare " + Quote(sc) + " --policies \"fixed:pi, \" --out " + Quoted("empty"));
  ExpectUsageError(empty, "--policies \"fixed:pi, \"");
  EXPECT_TRUE(Has(empty.err, "--policies")) << empty.err;
}

TEST_F(Cli, EveryCommandsHelpEndsWithAnExample) {
  const CliResult top = Run("--help");
  ASSERT_EQ(top.exit_code, 0) << top.err;
  EXPECT_TRUE(Has(top.out, "Example:\n  hrsg ")) << top.out;
  std::vector<std::string> commands = Subcommands(top.out);
  ASSERT_GE(commands.size(), 14u) << top.out;  // run ... tune-pi
  const CliResult lstm = Run("lstm --help");
  ASSERT_EQ(lstm.exit_code, 0) << lstm.err;
  const std::vector<std::string> lstm_commands = Subcommands(lstm.out);
  EXPECT_EQ(lstm_commands, (std::vector<std::string>{"dataset", "train", "pipeline", "predict"})) << lstm.out;
  for (const auto& s : lstm_commands) commands.push_back("lstm " + s);
  for (const auto& cmd : commands) {
    const CliResult h = Run(cmd + " --help");
    EXPECT_EQ(h.exit_code, 0) << cmd << "\n" << h.err;
    EXPECT_TRUE(Has(h.out, "\nExample:\n  hrsg " + cmd)) << cmd << "\n" << h.out;
  }
}

/// A range as docs/cli.md and --help write it: "[0, 1024]", "(0, 0.9)".
struct Range {
  char open{'['}, close{']'};
  double lo{0.0}, hi{0.0};
  bool operator==(const Range& o) const {
    auto same = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b)); };
    return open == o.open && close == o.close && same(lo, o.lo) && same(hi, o.hi);
  }
};
std::ostream& operator<<(std::ostream& os, const Range& r) {
  return os << r.open << r.lo << ", " << r.hi << r.close;
}
double Bound(std::string text) {
  if (text == "2^63 - 1") return 9223372036854775807.0;
  return std::strtod(text.c_str(), nullptr);
}

/// Option -> range of every numeric option in `hrsg CMD --help`.
std::map<std::string, Range> HelpRanges(const std::string& help) {
  static const std::regex number(R"(^\s+(?:-\w,)?(--[\w-]+) \S+:(?:NUMBER|INTEGER) in ([\[(])([^,]+), ([^\])]+)([\])]))");
  static const std::regex threads(R"(^\s+(--[\w-]+) INT:0 \(every core\) \.\. (\d+))");
  std::map<std::string, Range> out;
  std::istringstream in(help);
  for (std::string line; std::getline(in, line);) {
    std::smatch m;
    if (std::regex_search(line, m, number))
      out[m[1]] = {m[2].str()[0], m[5].str()[0], Bound(m[3]), Bound(m[4])};
    else if (std::regex_search(line, m, threads))
      out[m[1]] = {'[', ']', 0.0, Bound(m[2])};
  }
  return out;
}

/// Command -> option -> range of the tables of docs/cli.md's "### CMD[, CMD] (...)" sections.
std::map<std::string, std::map<std::string, Range>> DocRanges(const std::string& doc) {
  static const std::regex row(R"(^\| ([^|]*) \| ([\[(])([^,]+), ([^\])]+)([\])]) \|)");
  static const std::regex option(R"(`(--[\w-]+)`)");
  std::map<std::string, std::map<std::string, Range>> out;
  std::vector<std::string> commands;
  std::istringstream in(doc);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("## ", 0) == 0) commands.clear();
    if (line.rfind("### ", 0) == 0) {
      commands.clear();
      std::stringstream names(line.substr(4, line.find(" (") - 4));
      for (std::string n; std::getline(names, n, ',');) commands.push_back(n.substr(n.find_first_not_of(' ')));
      continue;
    }
    std::smatch m;
    if (commands.empty() || !std::regex_search(line, m, row)) continue;
    const Range r{m[2].str()[0], m[5].str()[0], Bound(m[3]), Bound(m[4])};
    const std::string names = m[1];
    for (std::sregex_iterator o(names.begin(), names.end(), option), end; o != end; ++o)
      for (const auto& c : commands) out[c][(*o)[1]] = r;
  }
  return out;
}

// docs/cli.md's tables are what the code checks: every numeric option of
// every subcommand is listed with the range its --help shows, and no other.
TEST_F(Cli, TheDocsListEveryNumericOptionWithItsRange) {
  const auto docs = DocRanges(test_support::Slurp(fs::path(HRSG_SOURCE_DIR) / "docs" / "cli.md"));
  ASSERT_FALSE(docs.empty());
  std::vector<std::string> commands = Subcommands(Run("--help").out);
  for (const auto& s : Subcommands(Run("lstm --help").out)) commands.push_back("lstm " + s);
  ASSERT_GE(commands.size(), 18u);
  for (const auto& cmd : commands) {
    const auto help = HelpRanges(Run(cmd + " --help").out);
    const auto it = docs.find(cmd);
    const std::map<std::string, Range> doc = it == docs.end() ? std::map<std::string, Range>{} : it->second;
    for (const auto& [opt, range] : help) {
      const auto d = doc.find(opt);
      if (d == doc.end()) {
        ADD_FAILURE() << "docs/cli.md: " << cmd << " " << opt << " " << range << " is not listed";
        continue;
      }
      EXPECT_EQ(d->second, range) << "docs/cli.md: " << cmd << " " << opt;
    }
    for (const auto& [opt, range] : doc)
      EXPECT_TRUE(help.count(opt)) << "docs/cli.md lists " << cmd << " " << opt << " " << range
                                   << ", which its --help does not show with a range";
  }
}

TEST_F(Cli, AUsageErrorCreatesNoOutputFolder) {
  const std::string out = Quoted("out");
  const std::vector<std::string> errors = {
      "run " + kPaper + " --seed abc --out " + out,
      "run " + kPaper + " --policy \"\" --out " + out,
      "compare " + kPaper + " --threads -3 --out " + out,
      "compare " + kPaper + " --seeds 3-1 --out " + out,
      "replay data.csv --substitute-max 60 --out " + out,  // needs --substitute: found in the command's callback
      "replay data.csv --column y --out " + out,
      "calibrate data.csv --holdout-fraction 0.9 --out " + out,
      "fdi-eval --onsets \"steady, sideways\" --out " + out,
      "campaign --scripts 0 --out " + out,
      "soak --days 0 --out " + out,
      "tune-pi " + kPaper + " --start 1,2,3 --out " + out,
      "tune-pi " + kPaper + " --threads 0 --out " + out,
      "lstm pipeline --dropout 1 --out " + Quoted("out/model.json"),
      "report " + out + " --max-points 99",
  };
  for (const auto& args : errors) {
    const CliResult c = Run(args);
    ExpectUsageError(c, args);
    EXPECT_FALSE(fs::exists(scratch_ / "out")) << args;
  }
}

TEST_F(Cli, AnErrorOfTheWorkExitsOne) {
  const CliResult c = Run("run " + Quoted("missing.toml") + " --out " + Quoted("out"));
  EXPECT_EQ(c.exit_code, 1) << c.err;
  EXPECT_EQ(c.err.rfind("hrsg: error: ", 0), 0u) << c.err;
  EXPECT_TRUE(Has(c.err, "missing.toml")) << c.err;
}

}  // namespace
}  // namespace hrsg::apps
