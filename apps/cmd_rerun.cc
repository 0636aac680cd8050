// hrsg rerun DIR [--out NEW] [--force]: repeat a run from DIR/manifest.json alone
// and compare the SHA-256 of its timeseries.csv and events.csv (docs/logging.md).
#include <iostream>
#include <memory>
#include <stdexcept>

#include "apps/commands.h"
#include "supervisor/manifest.h"

namespace hrsg::apps {

void RegisterRerun(CLI::App& app) {
  struct Args {
    std::string dir, out;
    bool force{false};
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("rerun", "Repeat a run from its manifest.json and compare the logs bit for bit");
  SetExample(cmd, "hrsg rerun out/run --out out/run.rerun");
  cmd->add_option("dir", args->dir, "Folder of the original run (has manifest.json)")->required();
  cmd->add_option("--out", args->out, "Folder for the repeated run (default: DIR.rerun)");
  cmd->add_flag("--force", args->force, "Rerun even if the configuration rebuilt from this tree has another SHA-256");
  cmd->callback([args] {
    const std::string out = args->out.empty() ? args->dir + ".rerun" : args->out;
    const supervisor::RerunReport r = supervisor::Rerun(args->dir, out, args->force);
    std::cout << supervisor::FormatRerun(r);
    if (!r.Match()) throw std::runtime_error("rerun: the repeated run's logs differ from the original's");
  });
}

}  // namespace hrsg::apps
