// The cell files of the campaign and the soak (studies/cells.h): each is the
// JSON the study's own function makes of that script or day, written as it
// ends, and docs/outputs.md's key tables ("Cell files") list exactly the
// keys the code writes, in its order. Two 600 s scripts and one 600 s day on
// the reduced plant under fixed:pi_paper (about a second in Release).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "formats/text.h"
#include "studies/campaign.h"
#include "studies/fdi_eval.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

namespace fs = std::filesystem;

// The `names` of the first column of the table after the line `heading`.
std::vector<std::string> DocKeys(const std::string& heading) {
  const std::vector<std::string> lines = test_support::ReadLines(fs::path(HRSG_SOURCE_DIR) / "docs" / "outputs.md");
  auto it = std::find(lines.begin(), lines.end(), heading);
  EXPECT_NE(it, lines.end()) << "docs/outputs.md has no line '" << heading << "'";
  std::vector<std::string> keys;
  bool in_table = false;
  for (; it != lines.end(); ++it) {
    if (it->empty() || (*it)[0] != '|') {
      if (in_table) break;
      continue;
    }
    in_table = true;
    const std::string cell = formats::TrimBlanks(it->substr(1, it->find('|', 1) - 1));
    if (cell.size() > 2 && cell.front() == '`' && cell.back() == '`') keys.push_back(cell.substr(1, cell.size() - 2));
  }
  return keys;
}

std::vector<std::string> Keys(const std::string& json) {
  std::vector<std::string> keys;
  const nlohmann::ordered_json j = nlohmann::ordered_json::parse(json);
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  return keys;
}

TEST(CellFiles, TheDocsListEveryKeyOfTheCampaignAndSoakCells) {
  EXPECT_EQ(Keys(CampaignScriptJson({})), DocKeys("### cells/script_<i>.json"));
  EXPECT_EQ(Keys(SoakDayJson(0, {}, {}, {}, 0)), DocKeys("### cells/day_<d>.json"));
}

TEST(CellFiles, EachCampaignScriptAndSoakDayIsWrittenAsItsOwnJson) {
  const test_support::ScratchDir scratch("hrsg_cell_files_test");
  CampaignOptions o;
  o.scripts = 2;
  o.script_s = 600.0;
  o.plant = "reduced";
  o.policies = {"fixed:pi_paper"};
  o.stall_ms = 0.0;
  o.threads = 2;
  o.out_dir = (scratch / "camp").string();
  fs::create_directories(scratch / "camp" / "cells");
  test_support::WriteFile(scratch / "camp" / "cells" / "script_7.json", "{}\n");  // an older campaign's
  const CampaignReport rep = RunCampaign(o);
  ASSERT_EQ(rep.scripts.size(), 2u);
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(scratch / "camp" / "cells")) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"script_0.json", "script_1.json"}));
  for (long i = 0; i < 2; ++i) {
    EXPECT_EQ(test_support::Slurp(scratch / "camp" / "cells" / ("script_" + std::to_string(i) + ".json")),
              CampaignScriptJson(rep.scripts[static_cast<size_t>(i)]) + "\n");
    EXPECT_EQ(rep.scripts[static_cast<size_t>(i)].invariants.steps, 600);
  }

  SoakOptions so;
  so.days = 600.0 / 86400.0;
  so.seed = 3;
  so.policy = "fixed:pi_paper";
  so.plant = "reduced";
  so.threads = 1;
  so.out_dir = (scratch / "soak").string();
  const SoakReport soak = RunSoak(so);
  const nlohmann::json day = nlohmann::json::parse(test_support::Slurp(scratch / "soak" / "cells" / "day_0.json"));
  EXPECT_EQ(day.at("day"), 0);
  EXPECT_EQ(day.at("seed"), 3);
  EXPECT_EQ(day.at("steps"), soak.invariants.steps);
  EXPECT_EQ(day.at("annunciated_alarms"), soak.alarms.annunciated);
  EXPECT_EQ(day.at("switches"), soak.alarms.switches);
  EXPECT_EQ(day.at("false_leak_alarms"), soak.leak_alarms);
}

}  // namespace
}  // namespace hrsg::studies
