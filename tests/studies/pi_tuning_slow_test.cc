// The shipped tuned PI (data/models/pi_tuned.toml, issue 19) is reproduced by
// re-running `hrsg tune-pi` on scenarios/training/*.toml with the default
// settings: the same gains bit for bit (the tuning is deterministic), the
// same per-start outcome. Slow: the whole tuning, 119 evaluations of the
// four truth-plant runs, 51 s on the shared 2-core machine (2 threads).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "studies/pi_tuning.h"
#include "tuners/gains_file.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

namespace fs = std::filesystem;

TEST(PiTuningSlow, ReproducesTheShippedGainsBitForBitFromTheTrainingSet) {
  const fs::path root(HRSG_SOURCE_DIR);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(root / "scenarios" / "training"))
    if (e.path().extension() == ".toml") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());  // the shell's order of scenarios/training/*.toml
  ASSERT_GE(files.size(), 3u);
  PiTuningConfig c;
  c.source_dir = root.string();
  c.threads = 2;  // the result does not depend on it (pi_tuning_test)
  const PiTuningResult r = TunePi(files, c);
  const tuners::Gains shipped = tuners::LoadPiTunedGains(PiTunedPath(root.string()));
  EXPECT_EQ(r.best.kp, shipped.kp);
  EXPECT_EQ(r.best.ki, shipped.ki);
  EXPECT_EQ(r.best.kff, shipped.kff);
  EXPECT_TRUE(r.restarts_agree()) << "spread " << r.restart_spread;
  for (const auto& s : r.starts) EXPECT_EQ(s.result, "SUCCESS") << "after " << s.evaluations;
  std::printf("[ pi_tuning ] %zu evaluations in %.1f s: kp %.17g ki %.17g kff %.17g J %.6f\n", r.evaluations.size(),
              r.wall_time_s, r.best.kp, r.best.ki, r.best.kff, r.best_objective);
}

}  // namespace
}  // namespace hrsg::studies
