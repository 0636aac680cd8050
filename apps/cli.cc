// The command-line conventions of apps/cli.h.
#include "apps/cli.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <iostream>
#include <sstream>

#include "formats/text.h"
#include "supervisor/version.h"

namespace hrsg::apps {
namespace {

std::string Shown(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

/// The whole of `s` read as a finite double, or false.
bool ParseFinite(const std::string& s, double& v) {
  const char* first = s.data();
  const char* last = s.data() + s.size();
  if (first != last && *first == '+') ++first;  // from_chars takes no '+'
  const auto [end, ec] = std::from_chars(first, last, v);
  return ec == std::errc() && end == last && first != last && std::isfinite(v);
}

size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

/// The subcommand the user chose, deepest first (the root if none).
const CLI::App* Chosen(const CLI::App& app) {
  const CLI::App* at = &app;
  while (true) {
    const auto subs = at->get_subcommands();
    if (subs.empty()) return at;
    at = subs.front();
  }
}

/// "hrsg lstm train": the command path of `cmd`.
std::string CommandPath(const CLI::App* cmd) {
  std::string path;
  for (const CLI::App* at = cmd; at != nullptr; at = at->get_parent())
    path = at->get_parent() ? " " + at->get_name() + path : "hrsg" + path;
  return path;
}

std::vector<std::string> SubcommandNames(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; })) names.push_back(s->get_name());
  return names;
}

std::vector<std::string> LongOptionNames(const CLI::App* cmd) {
  std::vector<std::string> names;
  for (const CLI::App* at = cmd; at != nullptr; at = at->get_parent())
    for (const CLI::Option* o : at->get_options())
      for (const std::string& n : o->get_lnames()) names.push_back("--" + n);
  return names;
}

/// The first argument after the command's path that is no subcommand of
/// `app`, when one is expected: "bogus" in `hrsg bogus` or `hrsg lstm bogus`.
std::string UnknownCommand(const CLI::App& app, int argc, char** argv) {
  const CLI::App* at = &app;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.empty() || arg[0] == '-') return {};
    const CLI::App* next = nullptr;
    for (const CLI::App* s : at->get_subcommands([](const CLI::App*) { return true; }))
      if (s->check_name(arg)) next = s;
    if (!next) return at->get_require_subcommand_min() > 0 ? arg : std::string();
    at = next;
  }
  return {};
}

int UsageError(const std::string& message, const std::string& hint, const std::string& command) {
  std::cerr << "hrsg: error: " << message << "\n";
  if (!hint.empty()) std::cerr << hint << "\n";
  std::cerr << "Run '" << command << " --help' for usage.\n";
  return kUsageError;
}

}  // namespace

CLI::Validator Number(double lo, double hi, std::string_view unit, Ends ends) {
  const bool open_lo = ends == Ends::kAboveLo || ends == Ends::kOpen;
  const bool open_hi = ends == Ends::kBelowHi || ends == Ends::kOpen;
  const std::string u = unit == "-" ? std::string() : " " + std::string(unit);
  const std::string range =
      (open_lo ? "(" : "[") + Shown(lo) + ", " + Shown(hi) + (open_hi ? ")" : "]") + u;
  return CLI::Validator(
      [lo, hi, open_lo, open_hi, range](std::string& s) -> std::string {
        double v = 0.0;
        if (!ParseFinite(s, v)) return "'" + s + "' is not a number";
        const bool above_lo = open_lo ? v > lo : v >= lo;
        const bool below_hi = open_hi ? v < hi : v <= hi;
        if (!(above_lo && below_hi)) return s + " is outside " + range;
        return {};
      },
      "NUMBER in " + range);
}

CLI::Validator WholeNumber(std::int64_t lo, std::int64_t hi) {
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& s) -> std::string {
        std::int64_t v = 0;
        const char* first = s.data();
        const char* last = s.data() + s.size();
        if (first != last && *first == '+') ++first;
        const auto [end, ec] = std::from_chars(first, last, v);
        if (ec == std::errc::result_out_of_range) return s + " is outside " + range;
        if (ec != std::errc() || end != last || first == last) {
          double d = 0.0;
          if (ParseFinite(s, d)) return "'" + s + "' is not a whole number";
          return "'" + s + "' is not a number";
        }
        if (v < lo || v > hi) return s + " is outside " + range;
        return {};
      },
      "INTEGER in " + range);
}

CLI::Validator ThreadCount() { return WholeNumber(0, 1024).description("0 (every core) .. 1024"); }

CLI::Validator Trimmed() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        s = formats::TrimBlanks(s);
        if (s.empty()) return "an empty item";
        return {};
      },
      "");
}

void SetExample(CLI::App* cmd, std::string_view example) {
  cmd->footer("\nExample:\n  " + std::string(example) + "\n");
}

std::string VersionText() {
  return std::string("hrsg ") + supervisor::Version() + " (commit " + supervisor::SourceCommit() + ")";
}

std::string ClosestName(std::string_view word, const std::vector<std::string>& names) {
  const size_t limit = std::clamp<size_t>(word.size() / 3, 1, 3);
  std::string best;
  size_t best_d = limit + 1;
  for (const auto& n : names) {
    const size_t d = EditDistance(word, n);
    if (d < best_d) best_d = d, best = n;
  }
  return best;
}

int RunCommandLine(CLI::App& app, int argc, char** argv) {
  // An unknown command is named as such (CLI11 would say "A subcommand is
  // required"), with the closest known one.
  if (const std::string bad = UnknownCommand(app, argc, argv); !bad.empty()) {
    const CLI::App* parent = &app;
    for (int i = 1; i < argc && argv[i] != bad; ++i) parent = parent->get_subcommand(argv[i]);
    const std::vector<std::string> names = SubcommandNames(*parent);
    const std::string near = ClosestName(bad, names);
    std::string all;
    for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
    return UsageError("unknown command '" + bad + "'",
                      near.empty() ? "Commands: " + all : "Did you mean '" + near + "'?", CommandPath(parent));
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    const CLI::App* cmd = Chosen(app);
    // An unknown option is named first (CLI11 would report a missing
    // required option before it), with the closest option of the command.
    const std::vector<std::string> known = LongOptionNames(cmd);
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == "--") break;
      if (arg.rfind("--", 0) != 0) continue;
      const std::string name = arg.substr(0, arg.find('='));
      if (std::find(known.begin(), known.end(), name) != known.end()) continue;
      const std::string near = ClosestName(name, known);
      return UsageError("unknown option '" + name + "'", near.empty() ? "" : "Did you mean '" + near + "'?",
                        CommandPath(cmd));
    }
    if (cmd == &app) {
      std::string all;
      for (const auto& n : SubcommandNames(app)) all += (all.empty() ? "" : ", ") + n;
      return UsageError("no command given", "Commands: " + all, "hrsg");
    }
    return UsageError(e.what(), "", CommandPath(cmd));
  } catch (const std::exception& e) {
    std::cerr << "hrsg: error: " << e.what() << "\n";
    return kWorkError;
  }
  return 0;
}

}  // namespace hrsg::apps
