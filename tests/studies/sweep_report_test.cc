// WriteSweepReport (and WriteReport on a sweep folder), on hand-written
// sweep files whose statistics are known: the page holds one statistics
// table per scenario equal to sweep.md's cells, shaded exactly where the
// sign test rejects at 5 %; every seed's point is drawn (counted in the
// SVG), NaN values are left out with a note; ReadSweep's errors name the
// file, the line and the column (or the key, or the run), and a failed
// report leaves no report.html.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "studies/report.h"
#include "studies/sweep.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

namespace fs = std::filesystem;
using ::hrsg::test_support::Slurp;

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t pos = s.find(what); pos != std::string::npos; pos = s.find(what, pos + what.size())) ++n;
  return n;
}

void Write(const fs::path& p, const std::string& s) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << s;
}

const std::vector<std::string> kPolicies{"fixed:pi", "fixed:pinn", "transient:pinn"};
constexpr int kSeeds = 6;  // six seeds all one way: sign-test p = 2 / 2^6 = 0.03125

/// IAE and MO of (scenario, policy, seed), on both scenarios: transient:pinn's
/// IAE is below the baseline fixed:pinn's on every seed and fixed:pi's above
/// it; fixed:pi's overshoot is below, transient:pinn's alternates around the
/// baseline's (3 seeds each way: p = 1).
std::pair<double, double> Kpis(int scenario, size_t policy, int seed) {
  const double base_iae = 100.0 + 10.0 * scenario + seed;
  const double iae = policy == 0 ? base_iae + 50.0 + seed : policy == 1 ? base_iae : base_iae - 5.0 - 0.5 * seed;
  const double mo = 0.3 + (policy == 2 ? (seed % 2 ? 0.01 : -0.01) : 0.0) + (policy == 0 ? -0.2 : 0.0);
  return {iae, mo};
}

/// A sweep folder as SeedSweep writes it (the files ReadSweep reads).
fs::path WriteSweep(const std::string& leaf, const std::string& baseline = "fixed:pinn") {
  const fs::path dir = ::hrsg::test_support::FreshTestDir("hrsg_sweep_report_test", leaf);
  std::string csv = "seed,scenario,policy,plant,iae_c_s,max_overshoot_c,settling_time_s,control_effort_variance,"
                    "max_undershoot_c,time_outside_5c_s,switch_count\n";
  for (int seed = 1; seed <= kSeeds; ++seed)
    for (int sc = 0; sc < 2; ++sc)
      for (size_t p = 0; p < kPolicies.size(); ++p) {
        const auto [iae, mo] = Kpis(sc, p, seed);
        csv += std::to_string(seed) + "," + (sc ? "beta" : "alpha") + "," + kPolicies[p] + ",truth," +
               std::to_string(iae) + "," + std::to_string(mo) + ",0,0.001,0.5,0," + (p == 2 ? "2" : "0") + "\n";
      }
  Write(dir / "sweep.csv", csv);
  Write(dir / "sweep.json", R"({"seeds": [1, 2, 3, 4, 5, 6], "seed_list": "1-6", "plant": "truth",
    "accommodate": false, "policies": ["fixed:pi", "fixed:pinn", "transient:pinn"],
    "scenarios": [{"scenario": "alpha", "baseline": ")" + baseline + R"("},
                  {"scenario": "beta", "baseline": ")" + baseline + R"("}]})");
  return dir;
}

std::string ErrorOf(const fs::path& dir) {
  Write(dir / "report.html", "an older report");  // must not survive the failed one
  try {
    WriteReport(dir);
  } catch (const std::runtime_error& e) {
    EXPECT_FALSE(fs::exists(dir / "report.html")) << dir;
    return e.what();
  }
  ADD_FAILURE() << "no error for " << dir;
  return "";
}

TEST(SweepReport, TablesEqualTheStatisticsAndEverySeedIsDrawn) {
  const fs::path dir = WriteSweep("ok");
  Write(dir / "seed_2" / "report.html", "<html></html>");  // one seed's comparison already drawn
  const ReportResult r = WriteReport(dir);
  EXPECT_EQ(r.runs, kSeeds * 2 * 3);
  EXPECT_TRUE(r.notes.empty());
  ASSERT_EQ(r.figures.size(), 4u);
  const std::string html = Slurp(dir / "report.html");

  const SweepResult sw = ReadSweep(dir);
  EXPECT_EQ(sw.baselines, (std::vector<std::string>{"fixed:pinn", "fixed:pinn"}));
  // One table per scenario, with sweep.md's cells in order.
  EXPECT_EQ(Count(html, "<table class=\"kpi sweep\">"), 2u);
  for (const auto& row : sw.rows) {
    std::string cells;
    for (const auto& c : SweepTableCells(row)) cells += c + "|";
    std::string shown;  // the row's cell texts as the page has them
    const size_t at = html.find("<td>" + row.policy + "</td>", html.find("id=\"table-" + row.scenario + "\""));
    ASSERT_NE(at, std::string::npos) << row.scenario << " / " << row.policy;
    const std::string tr = html.substr(at, html.find("</tr>", at) - at);
    for (size_t p = tr.find("<td"); p != std::string::npos; p = tr.find("<td", p + 1)) {
      const size_t open = tr.find('>', p) + 1;
      shown += tr.substr(open, tr.find("</td>", open) - open) + "|";
    }
    EXPECT_EQ(shown, cells) << row.scenario << " / " << row.policy;
  }
  // Shaded exactly where p < 0.05, per scenario: green transient:pinn's IAE
  // block (3 cells, lower on 6 of 6 seeds) and fixed:pi's MO block (lower on
  // 6), red fixed:pi's IAE block (higher on 6); transient:pinn's MO (3 lower,
  // 3 higher: p = 1) not shaded.
  EXPECT_EQ(Count(html, "class=\"better\""), 2u * 6);
  EXPECT_EQ(Count(html, "class=\"worse\""), 2u * 3);
  EXPECT_NE(html.find("<td class=\"better\">6/0/0</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"worse\">0/0/6</td>"), std::string::npos);
  EXPECT_NE(html.find("<td>3/0/3</td>"), std::string::npos);

  // Every seed's value drawn (filled dots, gnuplot's gpPt6) on the left and
  // every difference on the right; the sign test printed beside its policy.
  const std::string iae = Slurp(dir / "figures" / "sweep_iae_alpha.svg");
  EXPECT_EQ(Count(iae, "xlink:href='#gpPt6'"), static_cast<size_t>(kSeeds * 3 + kSeeds * 2));
  EXPECT_NE(iae.find("6/0/0, p = 0.031"), std::string::npos);
  EXPECT_NE(iae.find("fixed:pinn (baseline)"), std::string::npos);
  EXPECT_NE(Slurp(dir / "figures" / "sweep_mo_beta.svg").find("3/0/3, p = 1.000"), std::string::npos);
  for (const char* id : {"sweep_iae_alpha", "sweep_mo_alpha", "sweep_iae_beta", "sweep_mo_beta"})
    EXPECT_NE(html.find(std::string("id=\"fig-") + id + "\""), std::string::npos) << id;
  EXPECT_NE(html.find("href=\"seed_2/report.html\""), std::string::npos);
  EXPECT_EQ(html.find("href=\"seed_3/report.html\""), std::string::npos);
}

TEST(SweepReport, NonFiniteValuesAreLeftOutWithANote) {
  const fs::path dir = WriteSweep("nan");
  std::string csv = Slurp(dir / "sweep.csv");
  const std::string row = "3,alpha,transient:pinn,truth,";
  const size_t at = csv.find(row) + row.size();
  csv.replace(at, csv.find(',', at) - at, "NaN");
  Write(dir / "sweep.csv", csv);
  const ReportResult r = WriteSweepReport(dir);
  ASSERT_EQ(r.notes.size(), 1u);
  EXPECT_NE(r.notes[0].find("alpha / transient:pinn: 1 non-finite IAE"), std::string::npos) << r.notes[0];
  // One dot fewer on each side.
  EXPECT_EQ(Count(Slurp(dir / "figures" / "sweep_iae_alpha.svg"), "xlink:href='#gpPt6'"),
            static_cast<size_t>(kSeeds * 3 + kSeeds * 2 - 2));
  EXPECT_NE(Slurp(dir / "report.html").find("5/0/0"), std::string::npos);  // the sign test over 5 seeds
}

TEST(SweepReport, BadFilesAreRefusedNamingFileLineAndColumn) {
  {
    const fs::path dir = WriteSweep("no_csv");
    fs::remove(dir / "sweep.csv");
    EXPECT_NE(ErrorOf(dir).find((dir / "sweep.csv").string() + " is missing"), std::string::npos);
  }
  {
    const fs::path dir = WriteSweep("bad_number");
    std::string csv = Slurp(dir / "sweep.csv");
    const size_t line3 = csv.find('\n', csv.find('\n') + 1) + 1;  // the file's line 3
    const size_t cell = csv.find(",truth,", line3) + 7;
    csv.replace(cell, csv.find(',', cell) - cell, "12.5x");
    Write(dir / "sweep.csv", csv);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("sweep.csv line 3, column iae_c_s: '12.5x' is not a number"), std::string::npos) << e;
  }
  {
    const fs::path dir = WriteSweep("short_row");
    Write(dir / "sweep.csv", Slurp(dir / "sweep.csv") + "7,alpha,fixed:pi\n");
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("sweep.csv line 38 has 3 cells (header has 11)"), std::string::npos) << e;
  }
  {
    const fs::path dir = WriteSweep("missing_run");
    std::string csv = Slurp(dir / "sweep.csv");
    const size_t at = csv.find("4,beta,fixed:pi,");
    csv.erase(at, csv.find('\n', at) + 1 - at);
    Write(dir / "sweep.csv", csv);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("no run of beta / fixed:pi with seed 4"), std::string::npos) << e;
  }
  {
    const fs::path dir = WriteSweep("wrong_baseline", "fixed:pi");  // recorded; the runs give fixed:pinn if auto
    // Named baselines are taken as recorded: the statistics pair against fixed:pi.
    EXPECT_EQ(ReadSweep(dir).baselines, (std::vector<std::string>{"fixed:pi", "fixed:pi"}));
    std::string j = Slurp(dir / "sweep.json");
    j.replace(j.rfind("fixed:pi\""), 9, "fixed:pinn\"");  // beta's: two different ones, so chosen by the runs
    Write(dir / "sweep.json", j);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("records baseline fixed:pi for alpha; the runs of"), std::string::npos) << e;
  }
  {
    // Written by SeedSweep without --baseline ("baseline_option": ""): the
    // runs choose, here fixed:pinn on both, so a recorded fixed:pi is refused
    // even when every scenario records the same one.
    const fs::path dir = WriteSweep("auto_baseline", "fixed:pi");
    std::string j = Slurp(dir / "sweep.json");
    j.replace(j.find("\"seeds\""), 7, "\"baseline_option\": \"\", \"seeds\"");
    Write(dir / "sweep.json", j);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("records baseline fixed:pi for alpha"), std::string::npos) << e;
  }
  {
    const fs::path dir = WriteSweep("unknown_baseline");
    std::string j = Slurp(dir / "sweep.json");
    j.replace(j.find("\"seeds\""), 7, "\"baseline_option\": \"fixed:nope\", \"seeds\"");
    Write(dir / "sweep.json", j);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("key 'baseline_option' names baseline 'fixed:nope', which is not one of its policies"),
              std::string::npos) << e;
  }
  {
    const fs::path dir = WriteSweep("twice");
    std::string j = Slurp(dir / "sweep.json");
    j.replace(j.find("[1, 2, 3, 4, 5, 6]"), 18, "[1, 2, 3, 4, 5, 5]");
    Write(dir / "sweep.json", j);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("key 'seeds' lists seed 5 twice"), std::string::npos) << e;
  }
  {
    const fs::path dir = WriteSweep("bad_key");
    std::string j = Slurp(dir / "sweep.json");
    j.replace(j.find("[1, 2, 3, 4, 5, 6]"), 18, "\"1-6\"");
    Write(dir / "sweep.json", j);
    const std::string e = ErrorOf(dir);
    EXPECT_NE(e.find("sweep.json: key 'seeds' is not a non-empty list"), std::string::npos) << e;
  }
}

}  // namespace
}  // namespace hrsg::studies
