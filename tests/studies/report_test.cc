// WriteReport: the report of a comparison of the paper scenario (generated
// here with ComparePolicies) has every figure, drawn with many points, the
// KPI table has one row per run, nothing refers to the network, and every
// figure is also a file; a synthetic run with the estimator's columns and an
// extra tuner gets the leak figure, the tuner and the fault columns; folders
// missing their files are refused with the file's name and no report.html.
#include "studies/report.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <cctype>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/compare.h"
#include "studies/report_common.h"
#include "supervisor/policy.h"
#include "supervisor/tuner_registry.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

namespace fs = std::filesystem;

using ::hrsg::test_support::Slurp;

void Write(const fs::path& p, const std::string& s) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << s;
}

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t pos = s.find(what); pos != std::string::npos; pos = s.find(what, pos + what.size())) ++n;
  return n;
}

/// The <figure> elements of the page: (data-figure kind, element text).
/// (Plain string search: std::regex recurses per character and overflows
/// the stack on megabyte pages.)
std::vector<std::pair<std::string, std::string>> Figures(const std::string& html) {
  std::vector<std::pair<std::string, std::string>> out;
  const std::string open = "<figure class=\"report-figure\" id=\"", kind = "data-figure=\"";
  for (size_t start = html.find(open); start != std::string::npos; start = html.find(open, start + 1)) {
    const size_t k = html.find(kind, start) + kind.size();
    const size_t end = html.find("</figure>", start);
    out.emplace_back(html.substr(k, html.find('"', k) - k), html.substr(start, end - start));
  }
  return out;
}

/// The largest number of vertices in one <path ... d='...'> of `svg`.
size_t MaxPathVertices(const std::string& svg) {
  size_t best = 0;
  for (size_t p = svg.find("<path"); p != std::string::npos; p = svg.find("<path", p + 1)) {
    const size_t close = svg.find('>', p);
    const size_t d = svg.find(" d='", p);
    if (d == std::string::npos || d > close) continue;
    const size_t e = svg.find('\'', d + 4);
    const std::string path = svg.substr(d + 4, e - d - 4);
    best = std::max(best, Count(path, "L") + Count(path, "M"));
  }
  return best;
}

/// Attributes and CSS that would make the browser fetch something:
/// src/href/... = "http(s)://" or "//", url(http...), @import.
std::vector<std::string> NetworkReferences(const std::string& text) {
  std::string low = text;
  for (char& c : low) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::vector<std::string> hits;
  auto remote = [&](size_t v) {
    while (v < low.size() && (low[v] == ' ' || low[v] == '"' || low[v] == '\'' || low[v] == '(')) ++v;
    return low.compare(v, 7, "http://") == 0 || low.compare(v, 8, "https://") == 0 || low.compare(v, 2, "//") == 0;
  };
  for (const char* attr : {"src=", "href=", "srcset=", "action=", "poster=", "data=", "url("})
    for (size_t p = low.find(attr); p != std::string::npos; p = low.find(attr, p + 1))
      if (remote(p + std::strlen(attr))) hits.push_back(text.substr(p, 80));
  if (low.find("@import") != std::string::npos) hits.push_back("@import");
  return hits;
}

class ReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("hrsg_report_test_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(root_);
  }
  fs::path root_;
};

TEST_F(ReportTest, ComparisonOfThePaperScenarioHasEveryFigureDrawn) {
  const auto sc = scenarios::LoadScenario(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "paper_load_ramp_leak.toml");
  CompareOptions opt;
  opt.out_dir = (root_ / "cmp").string();
  // Four policies of the eleven: a fixed one of each tuner and two that
  // switch (this test runs under the sanitizers too, where a run of the
  // paper scenario costs about 5 s).
  opt.policies = {"fixed:pi", "fixed:lstm", "transient:pinn", "simplex:pinn"};
  const std::vector<RunResult> results = ComparePolicies({sc}, opt);
  ASSERT_EQ(results.size(), 4u);

  const ReportResult rep = WriteReport(root_ / "cmp");
  ASSERT_TRUE(fs::exists(root_ / "cmp" / "report.html"));
  EXPECT_EQ(rep.runs, static_cast<int>(results.size()));
  const std::string html = Slurp(root_ / "cmp" / "report.html");
  EXPECT_TRUE(html.starts_with("<!DOCTYPE html>"));
  EXPECT_EQ(Count(html, "<script"), 0u) << "the page needs no script";
  EXPECT_EQ(Count(html, "<link"), 0u) << "the page loads no stylesheet or font";
  EXPECT_EQ(Count(html, "<img"), 0u) << "figures are inline SVG";
  const auto refs = NetworkReferences(html);
  EXPECT_TRUE(refs.empty()) << refs.front();

  // Every figure: scenario-level ones once, per-run ones once per run.
  const auto figs = Figures(html);
  std::map<std::string, int> kinds;
  for (const auto& [kind, text] : figs) ++kinds[kind];
  EXPECT_EQ(kinds["kpi_table"], 1);
  EXPECT_EQ(kinds["temperature"], 1);
  EXPECT_EQ(kinds["valve"], 1);
  EXPECT_EQ(kinds["timeline"], 1);
  EXPECT_EQ(kinds["gains"], static_cast<int>(results.size()));
  const bool has_estimator = Slurp(root_ / "cmp" / sc.name / PolicyFolder(results[0].policy) / "timeseries.csv")
                                 .substr(0, 4000)
                                 .find("f_hat_kg_s") != std::string::npos;
  if (has_estimator) {
    EXPECT_EQ(kinds["leak"], static_cast<int>(results.size()));
  } else {
    EXPECT_EQ(kinds["leak"], 0);
    EXPECT_NE(html.find("f_hat_kg_s"), std::string::npos) << "a note says why the leak figure is missing";
  }

  for (const auto& [kind, text] : figs) {
    if (kind == "kpi_table") continue;
    SCOPED_TRACE(kind);
    EXPECT_NE(text.find("<svg"), std::string::npos);
    EXPECT_NE(text.find("time t [s]"), std::string::npos) << "time axis labelled with its unit";
    EXPECT_NE(text.find("<figcaption>"), std::string::npos);
    if (kind == "timeline") {
      EXPECT_GE(Count(text, "<path"), results.size()) << "one bar per run at least";
      EXPECT_NE(text.find("switch"), std::string::npos);
    } else if (kind == "gains" || kind == "leak") {
      // Folded away (<details>), so drawn with an eighth of the points.
      EXPECT_GE(MaxPathVertices(text), 150u) << "a trace with many points";
      EXPECT_LE(MaxPathVertices(text), 2u * 250u + 10u) << "folded figures are decimated further";
    } else {
      EXPECT_GE(MaxPathVertices(text), 500u) << "a trace with many points";
      EXPECT_LE(MaxPathVertices(text), 2u * 2000u + 10u) << "traces are decimated";
    }
  }
  for (const auto& [kind, text] : figs)
    if (kind == "temperature") {
      EXPECT_NE(text.find("outlet temperature y [°C]"), std::string::npos);
      EXPECT_NE(text.find("setpoint ±1 °C band"), std::string::npos);
      for (const auto& r : results) EXPECT_NE(text.find(">" + r.policy + "<"), std::string::npos) << r.policy;
    } else if (kind == "valve") {
      EXPECT_NE(text.find("[kg/s]"), std::string::npos);
    } else if (kind == "gains") {
      EXPECT_NE(text.find("Kp [kg/s per °C]"), std::string::npos);
      EXPECT_NE(text.find("Ki [kg/s per (°C s)]"), std::string::npos);
      for (const char* id : {">pi<", ">pinn<"}) EXPECT_NE(text.find(id), std::string::npos) << id;
    }

  // Each run's figures are folded away, one <details> per run.
  EXPECT_EQ(Count(html, "<details class=\"run-figures\""), results.size());
  EXPECT_EQ(Count(html, "<details class=\"run-figures\" id=\"run-paper-load-ramp-leak_fixed_pi\" open>"), 0u);

  // The KPI table: one row per run, the paper's columns.
  EXPECT_EQ(Count(html, "<tr class=\"run\">"), results.size());
  for (const char* h : {"IAE [°C s]", "MO [°C]", "Ts [s]", "CEV [(kg/s)²]", "switches"})
    EXPECT_NE(html.find(h), std::string::npos) << h;
  // The timeline's events table lists the switches of events.csv.
  int switches = 0;
  for (const auto& r : results) switches += r.switch_count;
  EXPECT_GE(Count(html, "<td>switch</td>"), static_cast<size_t>(switches));

  // Every figure is also a standalone SVG file, linked from the page.
  EXPECT_EQ(rep.figures.size(), figs.size());
  for (const auto& f : rep.figures) {
    ASSERT_TRUE(fs::is_regular_file(f)) << f;
    const std::string svg = Slurp(f);
    EXPECT_NE(svg.find("<svg"), std::string::npos) << f;
    EXPECT_GT(svg.size(), 2000u) << f;
    EXPECT_NE(html.find("href=\"figures/" + f.filename().string() + "\""), std::string::npos) << f;
    EXPECT_TRUE(NetworkReferences(svg).empty()) << f;
  }
  EXPECT_FALSE(fs::exists(root_ / "cmp" / "figures.partial"));
}

/// A run folder written by hand, with columns other engineers are adding: an
/// "lstm" tuner, the estimator's outputs, and a fault object in kpis.json.
void WriteSyntheticRun(const fs::path& dir) {
  std::ostringstream ts;
  ts << "t_s,r_c,y_c,u_cmd_kg_s,leak_true_kg_s,active,kp,ki,kff,"
        "pi_kp,pi_ki,pi_kff,pi_u_kg_s,pi_valid,lstm_kp,lstm_ki,lstm_kff,lstm_u_kg_s,lstm_valid,"
        "f_hat_kg_s,f_hat_sd_kg_s,residual_kg_s,cusum_s,cusum_threshold,alarm\n";
  for (int k = 0; k < 1200; ++k) {
    const double t = k, leak = t >= 400 ? 0.2 : 0.0, f_hat = t >= 420 ? 0.2 + 0.01 * std::sin(t / 7) : 0.0;
    const bool lstm = t >= 450;
    ts << t << ",515," << 515 - (t >= 400 ? 0.8 * std::exp(-(t - 400) / 80) : 0) << ","
       << 0.86 + (t >= 400 ? 0.2 : 0) + 0.01 * std::sin(t / 3) << "," << leak << "," << (lstm ? "lstm" : "pi") << ","
       << "0.12,0.0013,0.02,0.1242,0.001261,0.02034,0.86,1," << 0.2 + 0.05 * std::sin(t / 50) << ",0.002,0.02,0.87,1,"
       << f_hat << ",0.02," << leak + 0.01 * std::cos(t) << "," << (t >= 400 && t < 430 ? (t - 400) * 0.6 : 0.0)
       << ",15," << (t >= 425 ? 1 : 0) << "\n";
  }
  Write(dir / "timeseries.csv", ts.str());
  Write(dir / "events.csv",
        "t_s,kind,from,to,reason,evidence\n"
        "425,alarm_raise,,,cusum,\"{\"\"statistic\"\":15.1}\"\n"
        "450,switch,pi,lstm,leak_alarm,\"{\"\"detail\"\":\"\"alarm raised\"\",\"\"f_hat_kg_s\"\":0.2}\"\n");
  Write(dir / "kpis.json",
        R"({"scenario":"synthetic","policy":"fault:lstm","iae_c_s":10.5,"max_overshoot_c":0.0,"settling_time_s":null,)"
        R"("control_effort_variance":0.001,"max_undershoot_c":0.8,"switch_count":1,)"
        R"("time_active_s":{"pi":450.0,"lstm":750.0},)"
        R"("fault":{"detected":true,"alarm_time_s":425.0,"detection_delay_s":25.0,"false_alarms":0,)"
        R"("f_hat_final_kg_s":0.2,"f_true_kg_s":0.2}})");
}

TEST_F(ReportTest, DrawsWhatTheRunFilesHold) {
  WriteSyntheticRun(root_ / "run");
  const ReportResult rep = WriteReport(root_ / "run");
  const std::string html = Slurp(root_ / "run" / "report.html");
  std::map<std::string, std::string> figs;
  for (const auto& [kind, text] : Figures(html)) figs[kind] = text;
  for (const char* k : {"kpi_table", "temperature", "valve", "timeline", "gains", "leak"})
    EXPECT_TRUE(figs.count(k)) << k;
  EXPECT_NE(figs["gains"].find(">lstm<"), std::string::npos) << "tuners come from the <id>_kp columns";
  EXPECT_NE(figs["timeline"].find("active: lstm"), std::string::npos);
  EXPECT_NE(figs["timeline"].find("leak_alarm"), std::string::npos) << "the switch reason is listed";
  const std::string& leak = figs["leak"];
  for (const char* s : {"estimate f_hat", "f_hat ± 2σ", "true leak f", "alarm raised", "cusum_threshold", "cusum_s",
                        "residual [kg/s]"})
    EXPECT_NE(leak.find(s), std::string::npos) << s;
  EXPECT_GE(MaxPathVertices(leak), 100u);
  for (const char* h : {">detected<", ">delay [s]<", ">false alarms<", ">f̂ at the end [kg/s]<", ">true f [kg/s]<",
                        ">time active [% of run]<", ">leak detection and sizing<", ">Table 3 of the paper<"})
    EXPECT_NE(figs["kpi_table"].find(h), std::string::npos) << h;
  EXPECT_NE(figs["kpi_table"].find("<td>lstm 62 %, pi 38 %</td>"), std::string::npos) << "shares, largest first";
  EXPECT_NE(figs["kpi_table"].find("<td>yes</td>"), std::string::npos);
  EXPECT_NE(figs["kpi_table"].find("<td>never</td>"), std::string::npos) << "settling_time_s null";
  EXPECT_TRUE(fs::exists(root_ / "run" / "figures" / "leak.svg"));
  EXPECT_EQ(Count(html, "<tr class=\"run\">"), 1u);
  for (const auto& n : rep.notes) EXPECT_EQ(n.find("leak"), std::string::npos) << n;
}

TEST_F(ReportTest, ReadsNonFiniteKpisWrittenAsStringsAndShowsThemAsSuch) {
  // T37: kpis.json writes a non-finite KPI as "NaN"/"Infinity"/"-Infinity"
  // (formats/json_rule.h); the report reads it as that number and shows
  // its name, not a missing value.
  WriteSyntheticRun(root_ / "run");
  Write(root_ / "run" / "kpis.json",
        R"({"scenario":"synthetic","policy":"fault:lstm","iae_c_s":"NaN","max_overshoot_c":"Infinity",)"
        R"("settling_time_s":null,"control_effort_variance":0.001,"max_undershoot_c":"-Infinity","switch_count":1,)"
        R"("time_active_s":{"pi":450.0,"lstm":750.0},)"
        R"("fault":{"detected":true,"alarm_time_s":425.0,"detection_delay_s":25.0,"false_alarms":0,)"
        R"("f_hat_final_kg_s":"NaN","f_true_kg_s":"-Infinity"}})");
  WriteReport(root_ / "run");
  std::map<std::string, std::string> figs;
  for (const auto& [kind, text] : Figures(Slurp(root_ / "run" / "report.html"))) figs[kind] = text;
  const std::string& table = figs["kpi_table"];
  EXPECT_EQ(Count(table, "<td>NaN</td>"), 2u) << table;  // IAE, f_hat final
  EXPECT_EQ(Count(table, "<td>Infinity</td>"), 1u) << table;
  EXPECT_EQ(Count(table, "<td>-Infinity</td>"), 2u) << table;  // max undershoot, f true
  EXPECT_NE(table.find("<td>never</td>"), std::string::npos) << "null is still 'no value'";
}

// A replay of a record without ground truth (kpis.json fault.ground_truth
// false): the table shows the replay's verdict, not "detected: no" beside a
// NaN true leak, and leaves out what needs the truth.
TEST_F(ReportTest, AReplayWithoutGroundTruthShowsItsVerdict) {
  WriteSyntheticRun(root_ / "run");
  Write(root_ / "run" / "kpis.json",
        R"({"scenario":"synthetic","policy":"fault:lstm","iae_c_s":10.5,"max_overshoot_c":0.0,"settling_time_s":null,)"
        R"("control_effort_variance":0.001,"max_undershoot_c":0.8,"switch_count":1,)"
        R"("time_active_s":{"pi":450.0,"lstm":750.0},)"
        R"("fault":{"detected":false,"alarm_time_s":"NaN","detection_delay_s":"NaN","false_alarms":0,)"
        R"("f_hat_final_kg_s":0.2,"f_true_kg_s":"NaN","ground_truth":false,"first_alarm_s":425.0,)"
        R"("verdict":"alarm at 425 s, no ground truth"}})");
  WriteReport(root_ / "run");
  std::map<std::string, std::string> figs;
  for (const auto& [kind, text] : Figures(Slurp(root_ / "run" / "report.html"))) figs[kind] = text;
  const std::string& table = figs["kpi_table"];
  EXPECT_NE(table.find("<td>alarm at 425 s, no ground truth</td>"), std::string::npos) << table;
  EXPECT_NE(table.find("<td>unknown</td>"), std::string::npos) << "the true leak is not known" << table;
  EXPECT_EQ(table.find("<td>no</td>"), std::string::npos) << table;
  EXPECT_EQ(Count(table, "<td>NaN</td>"), 0u) << table;
}

TEST_F(ReportTest, LongSeriesAreDecimatedButKeepTheirPeaks) {
  WriteSyntheticRun(root_ / "run");
  ReportOptions opt;
  opt.max_points_per_trace = 100;
  WriteReport(root_ / "run", opt);
  const std::string svg = Slurp(root_ / "run" / "figures" / "valve.svg");
  EXPECT_LE(MaxPathVertices(svg), 2u * 100u + 10u);
  EXPECT_GE(MaxPathVertices(svg), 50u);
  EXPECT_EQ(opt.Validate(), "");
  opt.max_points_per_trace = 10;
  EXPECT_NE(opt.Validate(), "");
  EXPECT_THROW(WriteReport(root_ / "run", opt), std::invalid_argument);
}

TEST(ReportPalette, NoRepeatedStyleForTheShippedPolicies) {
  using report_detail::LineStyle;
  using report_detail::PolicyStyle;
  const size_t n = PolicyNames(TunerIds()).size();  // --policies all
  ASSERT_GE(n, 13u);
  ASSERT_GE(report_detail::PolicyStyleCount(), std::max<size_t>(n, 16));
  for (size_t i = 0; i < n; ++i) {
    const LineStyle a = PolicyStyle(i);
    ASSERT_EQ(a.color.size(), 7u) << i;
    EXPECT_NE(a.color, report_detail::kMutedColor) << "grey is for the policies not highlighted";
    EXPECT_NE(a.color, "#000000") << "black is the setpoint's";
    for (size_t j = 0; j < i; ++j) EXPECT_FALSE(a == PolicyStyle(j)) << "styles " << i << " and " << j << " repeat";
  }
  // The first six are told apart by colour alone (all solid): the default highlight.
  for (size_t i = 0; i < kDefaultHighlights; ++i) {
    EXPECT_EQ(PolicyStyle(i).dash, "1") << i;
    for (size_t j = 0; j < i; ++j) EXPECT_NE(PolicyStyle(i).color, PolicyStyle(j).color) << i << " " << j;
  }
  EXPECT_EQ(report_detail::SvgRgb("#0072b2"), "rgb(  0, 114, 178)");  // as gnuplot writes a stroke
}

/// A comparison folder of synthetic runs (WriteSyntheticRun) under `policies`,
/// the i-th with IAE 10 + i.
void WriteSyntheticComparison(const fs::path& dir, const std::vector<std::string>& policies) {
  std::string summary = "[";
  for (size_t i = 0; i < policies.size(); ++i) {
    const fs::path run = dir / "synthetic" / PolicyFolder(policies[i]);
    WriteSyntheticRun(run);
    std::string kpis = Slurp(run / "kpis.json");
    kpis.replace(kpis.find("fault:lstm"), 10, policies[i]);
    kpis.replace(kpis.find("10.5"), 4, std::to_string(10 + i));
    Write(run / "kpis.json", kpis);
    summary += std::string(i ? "," : "") + R"({"scenario":"synthetic","policy":")" + policies[i] + "\"}";
  }
  Write(dir / "summary.json", summary + "]");
}

/// The strokes of the <path>s of `svg` in `color` ("#rrggbb").
size_t Strokes(const std::string& svg, const std::string& color) {
  return Count(svg, "stroke='" + report_detail::SvgRgb(color) + "'");
}

TEST_F(ReportTest, HighlightDrawsTheOtherPoliciesGrey) {
  using report_detail::PolicyStyle;
  const std::vector<std::string> policies{"fixed:pi", "fixed:lstm", "transient:pinn"};
  WriteSyntheticComparison(root_ / "cmp", policies);

  // Three runs: all in colour by default, each in its own style.
  ReportResult rep = WriteReport(root_ / "cmp");
  ASSERT_EQ(rep.highlighted.size(), 1u);
  EXPECT_EQ(rep.highlighted[0], "synthetic: fixed:pi, fixed:lstm, transient:pinn");
  std::string svg = Slurp(root_ / "cmp" / "figures" / "temperature_synthetic.svg");
  for (size_t i = 0; i < policies.size(); ++i) EXPECT_GE(Strokes(svg, PolicyStyle(i).color), 2u) << policies[i];
  EXPECT_EQ(Strokes(svg, report_detail::kMutedColor), 0u);

  // One highlighted: it takes the first style; the two others are grey in both
  // panels of both overlaid figures, with one key entry for them.
  ReportOptions opt;
  opt.highlight = {"transient:pinn"};
  rep = WriteReport(root_ / "cmp", opt);
  EXPECT_EQ(rep.highlighted[0], "synthetic: transient:pinn");
  for (const char* fig : {"temperature_synthetic.svg", "valve_synthetic.svg"}) {
    SCOPED_TRACE(fig);
    svg = Slurp(root_ / "cmp" / "figures" / fig);
    EXPECT_GE(Strokes(svg, PolicyStyle(0).color), 2u) << "the highlighted run, full and zoom panels";
    EXPECT_EQ(Strokes(svg, PolicyStyle(1).color), 0u);
    EXPECT_EQ(Strokes(svg, PolicyStyle(2).color), 0u);
    EXPECT_GE(Strokes(svg, report_detail::kMutedColor), 2u * 2u + 1u) << "two runs, two panels, and the key";
    EXPECT_EQ(Count(svg, "2 other policies (grey)"), 1u);
  }
  // The table shows each policy's style beside its name: grey for the two.
  const std::string html = Slurp(root_ / "cmp" / "report.html");
  EXPECT_EQ(Count(html, "<svg class=\"swatch\""), 3u);
  EXPECT_EQ(Count(html, "stroke=\"" + std::string(report_detail::kMutedColor) + "\" stroke-width=\"1.2\""), 2u);

  // A name no run has is refused, naming it, with no report left; 'all' stands alone.
  opt.highlight = {"fixed:pinn"};
  try {
    WriteReport(root_ / "cmp", opt);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'fixed:pinn'"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(root_ / "cmp" / "report.html"));
  opt.highlight = {"all", "fixed:pi"};
  EXPECT_THROW(WriteReport(root_ / "cmp", opt), std::invalid_argument);
}

TEST_F(ReportTest, KpiTableHeadersHaveUnitsAndNoRawKeys) {
  WriteSyntheticRun(root_ / "run");
  // A fault field the table has no name for yet, and the hidden ones.
  std::string kpis = Slurp(root_ / "run" / "kpis.json");
  kpis.replace(kpis.find("\"f_true_kg_s\""), 0,
               R"("onset_s":400.0,"f_hat_sd_final_kg_s":0.004,"leak_volume_kg":12.5,"recovery_time_s":80.0,)");
  Write(root_ / "run" / "kpis.json", kpis);
  WriteReport(root_ / "run");
  const std::string html = Slurp(root_ / "run" / "report.html");
  const size_t t0 = html.find("<table class=\"kpi\""), t1 = html.find("</thead>", t0);
  ASSERT_NE(t0, std::string::npos);
  const std::string head = html.substr(t0, t1 - t0);
  for (size_t p = head.find("<th"); p != std::string::npos; p = head.find("<th", p + 1)) {
    const size_t a = head.find('>', p) + 1, b = head.find("</th>", a);
    const std::string text = head.substr(a, b - a);
    EXPECT_EQ(text.find('_'), std::string::npos) << "a raw kpis.json key as a header: " << text;
  }
  EXPECT_NE(head.find(">leak volume [kg]<"), std::string::npos) << head;
  EXPECT_NE(head.find(">recovery time [s]<"), std::string::npos) << head;
  EXPECT_EQ(head.find("onset"), std::string::npos) << "the onset is in the caption, the same in every row";
  EXPECT_NE(html.find("Leak onset: synthetic t = 400 s"), std::string::npos);
  EXPECT_NE(html.find("<td>0.200 ± 0.004</td>"), std::string::npos) << "f̂ at the end with its σ";
}

void ExpectRefused(const fs::path& dir, const std::string& must_name) {
  try {
    WriteReport(dir);
    ADD_FAILURE() << "no error for " << dir;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(must_name), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "report.html"));
}

TEST_F(ReportTest, RefusesFoldersMissingTheirFiles) {
  fs::create_directories(root_ / "empty");
  ExpectRefused(root_ / "empty", "kpis.json");
  ExpectRefused(root_ / "absent", "absent");

  WriteSyntheticRun(root_ / "run");
  WriteReport(root_ / "run");
  ASSERT_TRUE(fs::exists(root_ / "run" / "report.html"));
  fs::remove(root_ / "run" / "timeseries.csv");
  ExpectRefused(root_ / "run", "timeseries.csv");  // and the older report.html is gone

  WriteSyntheticRun(root_ / "run2");
  fs::remove(root_ / "run2" / "events.csv");
  ExpectRefused(root_ / "run2", "events.csv");

  // A comparison whose summary lists a run folder that is not there.
  WriteSyntheticRun(root_ / "cmp" / "synthetic" / "fault_lstm");
  Write(root_ / "cmp" / "summary.json",
        R"([{"scenario":"synthetic","policy":"fault:lstm"},{"scenario":"synthetic","policy":"fixed:pi"}])");
  ExpectRefused(root_ / "cmp", (fs::path("synthetic") / "fixed_pi" / "kpis.json").string());
}

TEST_F(ReportTest, NamesGnuplotAndItsPackageWhenItIsMissing) {
  WriteSyntheticRun(root_ / "run");
  ReportOptions opt;
  opt.gnuplot = "/nonexistent/gnuplot";
  try {
    WriteReport(root_ / "run", opt);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot-nox"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(root_ / "run" / "report.html"));
}

}  // namespace
}  // namespace hrsg::studies
