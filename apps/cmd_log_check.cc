// hrsg log-check DIR: read a run's logs tolerantly (a killed run's .partial
// files too, the replacement files of a log whose file failed, T32, and the
// files of a rotated log, docs/logging.md "Rotation") and
// report records, sequence gaps, failed files and a truncated final record;
// for a study's folder (compare, sweep, fdi-eval --keep-runs), of every run in it.
#include <filesystem>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "supervisor/log_reader.h"

namespace hrsg::apps {

void RegisterLogCheck(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("log-check",
                                 "Check a run folder's logs: records, seq gaps, truncated tail (exit 1 if inconsistent)");
  SetExample(cmd, "hrsg log-check out/run");
  cmd->add_option("dir", *dir,
                  "Run folder (timeseries.csv, events.csv, their .partial, .failed, replacement and rotated NAME.k.csv files), "
                  "or a comparison's, seed sweep's or fdi-eval's folder: every run folder in it")
      ->required();
  cmd->callback([dir] {
    // A comparison's, a sweep's or fdi-eval's folder: every run in it.
    std::vector<std::filesystem::path> runs;
    if (!supervisor::IsRunFolder(*dir)) runs = supervisor::RunFoldersIn(*dir);
    const bool study = !runs.empty();
    if (!study) runs = {std::filesystem::path(*dir)};  // a run folder, or nothing: its report says what is missing
    std::string first_bad;
    size_t bad = 0;
    for (const auto& run : runs) {
      const supervisor::RunLogCheck c = supervisor::CheckRunLogs(run);
      std::cout << supervisor::FormatRunLogCheck(c);
      for (const auto& l : c.logs)
        if (!l.Consistent()) {
          if (first_bad.empty()) first_bad = (c.dir / l.name).string();
          ++bad;
          break;
        }
    }
    if (study)
      std::cout << "log-check: " << runs.size() << " run folders under " << *dir << ", " << bad
                << (bad == 1 ? " with a log" : " with logs") << " missing or inconsistent\n";
    if (bad > 0)
      throw std::runtime_error("log-check: " + first_bad + " is missing or inconsistent" +
                               (bad > 1 ? " (and " + std::to_string(bad - 1) + " more run folders)" : ""));
  });
}

}  // namespace hrsg::apps
