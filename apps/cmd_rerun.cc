// hrsg rerun DIR [--out NEW] [--force]: repeat a run from DIR/manifest.json alone
// and compare the SHA-256 of its timeseries.csv and events.csv (docs/logging.md);
// for a study's folder, every run in it.
#include <filesystem>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "supervisor/log_reader.h"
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
  cmd->add_option("dir", args->dir,
                  "Folder of the original run (has manifest.json), or a comparison's, seed sweep's or fdi-eval's "
                  "folder: every run in it, each rerun into the same place under --out")
      ->required();
  cmd->add_option("--out", args->out, "Folder for the repeated run (default: DIR.rerun)");
  cmd->add_flag("--force", args->force,
                "Rerun even if the configuration rebuilt from this tree has another SHA-256, and into an --out "
                "folder that holds files hrsg rerun did not write (they are left as they are)");
  cmd->callback([args] {
    namespace fs = std::filesystem;
    const fs::path dir(args->dir);
    const fs::path out = args->out.empty() ? fs::path(args->dir + ".rerun") : fs::path(args->out);
    const std::vector<fs::path> runs = supervisor::IsRunFolder(dir) ? std::vector<fs::path>{} : supervisor::RunFoldersIn(dir);
    // One --force for both: each is "I know, do it anyway", and neither can
    // lose a file (foreign files stay; the original DIR is an input, kept).
    PrepareOutFolder(out.string(), supervisor::RerunOutputs(), args->force, {dir});
    if (runs.empty()) {  // a run folder, or nothing to rerun: Rerun says what is missing
      const supervisor::RerunReport r = supervisor::Rerun(dir, out, args->force);
      std::cout << supervisor::FormatRerun(r);
      if (!r.Match()) throw std::runtime_error("rerun: the repeated run's logs differ from the original's");
      return;
    }
    // A comparison's, a sweep's or fdi-eval's folder: every run in it, each
    // into the same place under OUT; one that cannot be rerun is reported
    // and the others still are.
    size_t differ = 0, failed = 0;
    for (const auto& run : runs) {
      const fs::path rel = fs::relative(run, dir);
      try {
        const supervisor::RerunReport r = supervisor::Rerun(run, out / rel, args->force);
        std::cout << rel.string() << ":\n" << supervisor::FormatRerun(r);
        if (!r.Match()) ++differ;
      } catch (const std::exception& e) {
        std::cout << rel.string() << ": cannot be rerun: " << e.what() << "\n";
        ++failed;
      }
    }
    std::cout << "rerun: " << runs.size() << " runs under " << dir.string() << ": " << runs.size() - differ - failed
              << " identical, " << differ << " differ, " << failed << " could not be rerun\n";
    if (differ + failed > 0)
      throw std::runtime_error("rerun: " + std::to_string(differ + failed) + " of " + std::to_string(runs.size()) +
                               " runs did not reproduce");
  });
}

}  // namespace hrsg::apps
