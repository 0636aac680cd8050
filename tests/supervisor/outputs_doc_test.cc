// docs/outputs.md is the dictionary of the output files (issue 22 item 5).
// These tests keep it complete: the column tables of timeseries.csv,
// events.csv, summary.csv and sweep.csv and the key table of kpis.json must
// list exactly what the code writes, in the order it writes it. The headers
// come from the code itself: a short closed loop written to a scratch folder
// (timeseries.csv, events.csv, kpis.json), KpisJson of a result that has
// every optional part (kpis.json's conditional keys), SummaryCsvHeader()
// (summary.csv, and sweep.csv = seed + summary.csv's columns).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "formats/text.h"
#include "scenarios/scenario.h"
#include "studies/compare.h"
#include "supervisor/manifest.h"
#include "supervisor/runner.h"
#include "supervisor/tuner_registry.h"
#include "tests/support/files.h"
#include "tests/support/fixtures.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
using test_support::ReadLines;
using test_support::ScratchDir;
using test_support::SplitCsvLine;

constexpr const char* kIdToken = "<id>";

std::vector<std::string> DocLines() {
  const std::vector<std::string> lines = ReadLines(fs::path(HRSG_SOURCE_DIR) / "docs" / "outputs.md");
  EXPECT_FALSE(lines.empty()) << "docs/outputs.md is missing or empty";
  return lines;
}

/// The names in the first column of the first Markdown table after the line
/// `heading`: a row whose first cell is one `backticked` name gives that
/// name; the header and separator rows (no backticks) give none.
std::vector<std::string> DocTable(const std::vector<std::string>& lines, const std::string& heading) {
  const auto at = std::find(lines.begin(), lines.end(), heading);
  EXPECT_NE(at, lines.end()) << "docs/outputs.md has no heading line '" << heading << "'";
  std::vector<std::string> names;
  if (at == lines.end()) return names;
  bool in_table = false;
  for (auto it = at + 1; it != lines.end(); ++it) {
    const bool row = !it->empty() && (*it)[0] == '|';
    if (!row) {
      if (in_table) break;
      if (it->rfind("#", 0) == 0) break;  // the next section: the heading has no table
      continue;
    }
    in_table = true;
    const auto end = it->find('|', 1);
    const std::string cell = formats::TrimBlanks(it->substr(1, end == std::string::npos ? std::string::npos : end - 1));
    if (cell.size() > 2 && cell.front() == '`' && cell.back() == '`' &&
        std::count(cell.begin(), cell.end(), '`') == 2)
      names.push_back(cell.substr(1, cell.size() - 2));
  }
  EXPECT_FALSE(names.empty()) << "no table of `names` under '" << heading << "' in docs/outputs.md";
  return names;
}

/// Replaces each run of consecutive rows naming <id> by those rows for every
/// id in turn (id-major: pi_kp, pi_ki, ..., pi_paper_kp, ...).
std::vector<std::string> ExpandIds(const std::vector<std::string>& names, const std::vector<std::string>& ids) {
  std::vector<std::string> out;
  for (size_t i = 0; i < names.size();) {
    if (names[i].find(kIdToken) == std::string::npos) {
      out.push_back(names[i++]);
      continue;
    }
    size_t j = i;
    while (j < names.size() && names[j].find(kIdToken) != std::string::npos) ++j;
    for (const auto& id : ids)
      for (size_t k = i; k < j; ++k) {
        std::string n = names[k];
        n.replace(n.find(kIdToken), std::string(kIdToken).size(), id);
        out.push_back(n);
      }
    i = j;
  }
  return out;
}

/// Fails naming every column the file has and the doc lacks, every one the
/// doc lists and the file lacks, and, if the sets agree, the first place the
/// order differs.
void ExpectSameColumns(const std::vector<std::string>& file, const std::vector<std::string>& doc,
                       const std::string& what) {
  const std::set<std::string> in_file(file.begin(), file.end()), in_doc(doc.begin(), doc.end());
  std::string missing, extra;
  for (const auto& c : file)
    if (!in_doc.count(c)) missing += " " + c;
  for (const auto& c : doc)
    if (!in_file.count(c)) extra += " " + c;
  EXPECT_TRUE(missing.empty()) << what << ": written by the code but not in docs/outputs.md's table:" << missing;
  EXPECT_TRUE(extra.empty()) << what << ": in docs/outputs.md's table but not written by the code:" << extra;
  if (!missing.empty() || !extra.empty()) return;
  EXPECT_EQ(file.size(), doc.size()) << what << ": a name is listed twice in docs/outputs.md's table";
  for (size_t i = 0; i < std::min(file.size(), doc.size()); ++i)
    if (file[i] != doc[i]) {
      ADD_FAILURE() << what << ": docs/outputs.md lists '" << doc[i] << "' at position " << i + 1
                    << " where the file has '" << file[i] << "' (the table follows the file's order)";
      return;
    }
}

/// Leaf keys of a JSON object, nested ones as "object.key", in file order.
void FlattenKeys(const nlohmann::ordered_json& j, const std::string& prefix, std::vector<std::string>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string name = prefix + it.key();
    if (it.value().is_object() && !it.value().empty()) FlattenKeys(it.value(), name + ".", out);
    else out.push_back(name);
  }
}

/// A 5 s closed loop on the reduced plant, written to a scratch folder.
class OutputsDocRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("hrsg_outputs_doc_test");
    scenarios::Scenario sc = test_support::SteadyScenario(5.0, 3);
    sc.name = "outputs-doc";
    RunOptions o;
    o.policy = "fixed:pi";
    o.plant = "reduced";
    o.out_dir = (*dir_ / "run").string();
    RunScenario(sc, o);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::vector<std::string> Header(const std::string& file) {
    const std::vector<std::string> lines = ReadLines(*dir_ / "run" / file);
    EXPECT_FALSE(lines.empty()) << file << " was not written";
    return lines.empty() ? std::vector<std::string>{} : SplitCsvLine(lines.front());
  }
  static ScratchDir* dir_;
};
ScratchDir* OutputsDocRun::dir_ = nullptr;

TEST(OutputsDoc, ListsTheTunerIdsInRegistryOrder) {
  const std::vector<std::string> lines = DocLines();
  const std::string marker = "Tuner ids, in column order:";
  const auto at = std::find_if(lines.begin(), lines.end(), [&](const std::string& l) { return l.rfind(marker, 0) == 0; });
  ASSERT_NE(at, lines.end()) << "docs/outputs.md has no line starting '" << marker << "'";
  std::vector<std::string> ids;
  for (size_t b = at->find('`'); b != std::string::npos; b = at->find('`', b + 1)) {
    const size_t e = at->find('`', b + 1);
    if (e == std::string::npos) break;
    ids.push_back(at->substr(b + 1, e - b - 1));
    b = e;
  }
  EXPECT_EQ(ids, TunerIds()) << "the tuner ids of docs/outputs.md (timeseries.csv) are not the registry's";
}

TEST_F(OutputsDocRun, TimeseriesColumnsAreExactlyThoseOfTheTable) {
  const std::vector<std::string> doc = ExpandIds(DocTable(DocLines(), "### timeseries.csv"), TunerIds());
  ExpectSameColumns(Header("timeseries.csv"), doc, "timeseries.csv");
}

TEST_F(OutputsDocRun, EventsColumnsAreExactlyThoseOfTheTable) {
  ExpectSameColumns(Header("events.csv"), DocTable(DocLines(), "### events.csv"), "events.csv");
}

TEST_F(OutputsDocRun, EveryKeyOfARunsKpisJsonIsInTheTable) {
  std::vector<std::string> ids = TunerIds();
  std::sort(ids.begin(), ids.end());  // time_active_s is a map: its keys in sorted order
  const std::vector<std::string> doc = ExpandIds(DocTable(DocLines(), "### kpis.json"), ids);
  const nlohmann::ordered_json j =
      nlohmann::ordered_json::parse(test_support::Slurp(*dir_ / "run" / "kpis.json"));
  std::vector<std::string> keys;
  FlattenKeys(j, "", keys);
  ASSERT_FALSE(keys.empty());
  std::string missing;
  for (const auto& k : keys)
    if (std::find(doc.begin(), doc.end(), k) == doc.end()) missing += " " + k;
  EXPECT_TRUE(missing.empty()) << "kpis.json of a run has keys docs/outputs.md does not list:" << missing;
}

// Every conditional key too: accommodation on, anti-windup off, a replay's counts.
/// Every `name` in the first cell of each row of the table under `heading`
/// (a row may name several, `a`, `b`), cut at the first '.': the top-level keys.
std::set<std::string> DocTopKeys(const std::vector<std::string>& lines, const std::string& heading) {
  std::set<std::string> keys;
  const auto at = std::find(lines.begin(), lines.end(), heading);
  EXPECT_NE(at, lines.end()) << "docs/outputs.md has no heading line '" << heading << "'";
  if (at == lines.end()) return keys;
  bool in_table = false;
  for (auto it = at + 1; it != lines.end(); ++it) {
    if (it->empty() || (*it)[0] != '|') {
      if (in_table) break;
      continue;
    }
    in_table = true;
    const std::string cell = it->substr(1, it->find('|', 1) - 1);
    for (size_t b = cell.find('`'); b != std::string::npos; b = cell.find('`', b + 1)) {
      const size_t e = cell.find('`', b + 1);
      if (e == std::string::npos) break;
      const std::string name = cell.substr(b + 1, e - b - 1);
      keys.insert(name.substr(0, name.find('.')));
      b = e;
    }
  }
  return keys;
}

// The manifest's key table lists exactly the keys a run's and a replay's
// manifest.json have (the models record among them).
TEST_F(OutputsDocRun, ManifestKeysAreExactlyThoseOfTheTable) {
  // Each parsed document held in a variable: items() refers to it.
  const auto run = nlohmann::ordered_json::parse(test_support::Slurp(*dir_ / "run" / "manifest.json"));
  const auto replay =
      nlohmann::ordered_json::parse(ReplayManifestJson((*dir_ / "run" / "timeseries.csv").string(), ReplayOptions{}));
  std::set<std::string> code;
  for (const auto& doc : {run, replay})
    for (auto it = doc.begin(); it != doc.end(); ++it) code.insert(it.key());
  EXPECT_TRUE(code.count("models"));
  EXPECT_EQ(DocTopKeys(DocLines(), "### manifest.json"), code);
}

TEST(OutputsDoc, KpisJsonKeysAreExactlyThoseOfTheTable) {
  RunResult r;
  r.scenario = "s";
  r.policy = "fixed:pi";
  r.plant = "replay";
  r.accommodate = true;
  r.anti_windup = false;
  r.kpis.settling_time_s = 0.0;
  for (const auto& id : TunerIds()) r.time_active_s[id] = 0.0;
  r.replay = ReplayStats{};
  r.replay->gap_policy = "hold";
  std::vector<std::string> keys;
  FlattenKeys(nlohmann::ordered_json::parse(KpisJson(r)), "", keys);
  std::vector<std::string> ids = TunerIds();
  std::sort(ids.begin(), ids.end());
  ExpectSameColumns(keys, ExpandIds(DocTable(DocLines(), "### kpis.json"), ids), "kpis.json");
}

std::vector<std::string> SummaryColumns() { return SplitCsvLine(studies::SummaryCsvHeader()); }

TEST(OutputsDoc, SummaryCsvColumnsAreExactlyThoseOfTheTable) {
  ExpectSameColumns(SummaryColumns(), DocTable(DocLines(), "### summary.csv"), "summary.csv");
}

TEST(OutputsDoc, SweepCsvColumnsAreExactlyThoseOfTheTable) {
  std::vector<std::string> cols{"seed"};  // studies/sweep.cc: "seed," + SummaryCsvHeader()
  for (const auto& c : SummaryColumns()) cols.push_back(c);
  ExpectSameColumns(cols, DocTable(DocLines(), "### sweep.csv"), "sweep.csv");
}

}  // namespace
}  // namespace hrsg::supervisor
