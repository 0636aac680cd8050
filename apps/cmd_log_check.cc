// hrsg log-check DIR: read a run's logs tolerantly (a killed run's .partial
// files too, and the replacement files of a log whose file failed, T32) and
// report records, sequence gaps, failed files and a truncated final record.
#include <iostream>
#include <memory>
#include <stdexcept>

#include "apps/commands.h"
#include "supervisor/log_reader.h"

namespace hrsg::apps {

void RegisterLogCheck(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("log-check",
                                 "Check a run folder's logs: records, seq gaps, truncated tail (exit 1 if inconsistent)");
  SetExample(cmd, "hrsg log-check out/run");
  cmd->add_option("dir", *dir,
                  "Run folder (timeseries.csv, events.csv, their .partial, .failed and replacement NAME.k.csv files)")
      ->required();
  cmd->callback([dir] {
    const supervisor::RunLogCheck c = supervisor::CheckRunLogs(*dir);
    std::cout << supervisor::FormatRunLogCheck(c);
    for (const auto& l : c.logs)
      if (!l.Consistent())
        throw std::runtime_error("log-check: " + (c.dir / l.name).string() + " is missing or inconsistent");
  });
}

}  // namespace hrsg::apps
