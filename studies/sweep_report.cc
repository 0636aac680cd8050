// The report of a seed sweep (report.h, WriteSweepReport): per scenario, the
// statistics table of sweep.md and, for the IAE and the max overshoot, every
// seed's value per policy beside its difference from the baseline on the
// same seed. The points come from sweep.csv and the table is recomputed from
// the same runs (ReadSweep), so the two cannot disagree.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <tuple>

#include "studies/report.h"
#include "studies/report_common.h"
#include "supervisor/run_log.h"
#include "studies/sweep.h"

namespace hrsg::studies {

namespace {

using namespace report_detail;

/// The sign test's level below which a paired difference is marked.
constexpr double kMarkedP = 0.05;

struct KpiOf {
  const char* id;      ///< file stem part: iae, mo
  const char* label;   ///< axis text
  const char* name;    ///< in captions
  double (*value)(const supervisor::RunResult&);
  Spread SweepRow::*spread;  ///< its statistics in a row
  Paired SweepRow::*paired;  ///< its paired comparison in a row
  std::size_t paired_cell;   ///< where that block starts in SweepTableCells
};
const KpiOf kSweepKpis[] = {
    {"iae", "IAE [°C s]", "IAE", [](const supervisor::RunResult& r) { return r.kpis.iae_c_s; }, &SweepRow::iae_c_s,
     &SweepRow::iae_vs_baseline, kSweepIaePairedCell},
    {"mo", "max overshoot [°C]", "maximum overshoot", [](const supervisor::RunResult& r) { return r.kpis.max_overshoot_c; },
     &SweepRow::max_overshoot_c, &SweepRow::overshoot_vs_baseline, kSweepMoPairedCell},
};

/// The rows of one scenario, in policy order (one per policy: SweepStatistics).
std::vector<const SweepRow*> RowsOf(const SweepResult& sw, const std::string& scenario) {
  std::vector<const SweepRow*> rows(sw.policies.size(), nullptr);
  for (const auto& r : sw.rows)
    if (r.scenario == scenario)
      rows[static_cast<size_t>(std::find(sw.policies.begin(), sw.policies.end(), r.policy) - sw.policies.begin())] = &r;
  return rows;
}

/// The value of every (policy, seed) of one scenario, policies in sweep order.
std::vector<std::vector<double>> ValuesOf(const SweepResult& sw, const std::string& scenario, const KpiOf& kpi) {
  std::map<std::pair<std::string, std::uint64_t>, double> at;
  for (const auto& r : sw.runs)
    if (r.scenario == scenario) at[{r.policy, r.seed}] = kpi.value(r);
  std::vector<std::vector<double>> v(sw.policies.size());
  for (size_t p = 0; p < sw.policies.size(); ++p)
    for (const auto seed : sw.seeds) v[p].push_back(at.at({sw.policies[p], seed}));
  return v;
}

/// [lo, hi] of the finite values, padded by 6 %; includes `with` if given.
std::optional<std::pair<double, double>> RangeOf(const std::vector<std::vector<double>>& v,
                                                 std::optional<double> with = std::nullopt) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& row : v)
    for (double x : row)
      if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!(lo <= hi)) return std::nullopt;
  if (with) lo = std::min(lo, *with), hi = std::max(hi, *with);
  const double pad = hi > lo ? 0.06 * (hi - lo) : std::max(1e-3, 0.05 * std::abs(hi));
  return std::make_pair(lo - pad, hi + pad);
}

/// Small vertical offsets, centred on the row, so that a policy's seeds do
/// not hide one another (seed k of n).
double Jitter(size_t k, size_t n) {
  return 0.075 * (static_cast<double>(k % 7) - 0.5 * static_cast<double>(std::min<size_t>(n, 7) - 1));
}

std::string RgbInt(const std::string& hex) { return std::to_string(std::stol(hex.substr(1), nullptr, 16)); }

/// One figure: left, each seed's value per policy and the median; right, its
/// difference from the baseline on the same seed, with mean ± sd and the sign
/// test. Returns false (and notes why) if nothing finite can be drawn.
bool SweepKpiFigure(Script& s, const SweepResult& sw, size_t sc, const KpiOf& kpi, const fs::path& file,
                    std::vector<std::string>& notes) {
  const std::string& scenario = sw.scenarios[sc];
  const std::string& base = sw.baselines[sc];
  const auto v = ValuesOf(sw, scenario, kpi);
  const std::vector<const SweepRow*> rows = RowsOf(sw, scenario);
  const size_t np = sw.policies.size();
  const size_t b = static_cast<size_t>(std::find(sw.policies.begin(), sw.policies.end(), base) - sw.policies.begin());
  std::vector<std::vector<double>> d(np);
  for (size_t p = 0; p < np; ++p)
    if (p != b)
      for (size_t k = 0; k < sw.seeds.size(); ++k) d[p].push_back(v[p][k] - v[b][k]);
  const auto left = RangeOf(v);
  if (!left) {
    AddNote(notes, std::string(kpi.name) + " figure skipped for " + scenario + ": no finite value in sweep.csv");
    return false;
  }
  const auto right = np > 1 ? RangeOf(d, 0.0) : std::nullopt;
  if (np > 1 && !right)
    AddNote(notes, std::string(kpi.name) + " differences not drawn for " + scenario +
                       ": no finite difference from the baseline");
  auto row_y = [&](size_t p) { return static_cast<double>(np - 1 - p); };

  std::vector<std::vector<std::string>> dots, medians, diffs, means;
  for (size_t p = 0; p < np; ++p) {
    const std::string colour = RgbInt(PolicyColor(p));
    for (size_t k = 0; k < sw.seeds.size(); ++k) {
      if (std::isfinite(v[p][k])) dots.push_back({Num(v[p][k], 10), Num(row_y(p) + Jitter(k, sw.seeds.size()), 4), colour});
      if (p != b && std::isfinite(d[p][k]))
        diffs.push_back({Num(d[p][k], 10), Num(row_y(p) + Jitter(k, sw.seeds.size()), 4), colour});
    }
    const Spread& spread = rows[p]->*kpi.spread;
    if (std::isfinite(spread.median)) medians.push_back({Num(spread.median, 10), Num(row_y(p) - 0.34, 4), "0", "0.68"});
    if (p != b) {
      const Paired& pr = rows[p]->*kpi.paired;
      if (std::isfinite(pr.mean_diff))
        means.push_back({Num(pr.mean_diff, 10), Num(row_y(p), 4), std::isfinite(pr.sd_diff) ? Num(pr.sd_diff, 10) : "0"});
    }
  }
  const std::string b_dots = s.Rows(dots), b_med = s.Rows(medians);
  const std::string b_diffs = diffs.empty() ? "" : s.Rows(diffs), b_means = means.empty() ? "" : s.Rows(means);

  const int height = static_cast<int>(std::max<size_t>(230, 110 + 34 * np));
  s.Begin(file, 1160, height);
  s << "unset key\nset multiplot\nset bmargin 4\nset tmargin 2.5\n";
  std::string ytics = "set ytics (";
  for (size_t p = 0; p < np; ++p)
    ytics += (p ? ", " : "") + Gp(sw.policies[p] + (p == b ? " (baseline)" : "")) + " " + Num(row_y(p));
  ytics += ") scale 0\n";
  s << ytics << "set yrange [-0.6:" << Num(static_cast<double>(np) - 0.4) << "]\nset grid noytics xtics\n";
  // Left: the values.
  s << "set lmargin at screen 0.16\nset rmargin at screen " << (right ? "0.46" : "0.84") << "\n";
  s << "set xrange [" << Num(left->first, 10) << ":" << Num(left->second, 10) << "]\n";
  s << "set title " << Gp(std::string(kpi.name) + " per seed (dots), median (bar)") << "\n";
  s << "set xlabel " << Gp(kpi.label) << "\n";
  s << "plot " << b_dots << " using 1:2:3 with points pt 7 ps 0.6 lc rgb variable";
  if (!medians.empty()) s << ", " << b_med << " using 1:2:3:4 with vectors nohead lw 3 lc rgb '#222222'";
  s << "\n";
  if (right) {
    // Right: the paired differences, zero (no difference) dashed.
    s << "set lmargin at screen 0.62\nset rmargin at screen 0.84\n";
    s << "set xrange [" << Num(right->first, 10) << ":" << Num(right->second, 10) << "]\n";
    s << "set title " << Gp("minus the baseline's, same seed; mean ± sd (black ring and bar)") << "\n";
    s << "set xlabel " << Gp("difference in " + std::string(kpi.label) + " (negative: better)") << "\n";
    s << "set arrow 1 from 0, graph 0 to 0, graph 1 nohead dt 2 lw 1.2 lc rgb '#555555'\n";
    for (size_t p = 0; p < np; ++p) {
      if (p == b) continue;
      const Paired& pr = rows[p]->*kpi.paired;
      const std::vector<std::string> cells = SweepTableCells(*rows[p]);
      const size_t at = kpi.paired_cell + 1;  // lower/tie/higher, then p
      s << "set label " << std::to_string(p + 2) << " " << Gp(cells[at] + ", p " + (pr.sign_test_p < 0.001 ? "" : "= ") +
                                                    cells[at + 1])
        << " at graph 1.02, first " << Num(row_y(p)) << " left font ',11'\n";
    }
    s << "plot ";
    bool first = true;
    if (!b_diffs.empty()) {
      s << b_diffs << " using 1:2:3 with points pt 7 ps 0.6 lc rgb variable";
      first = false;
    }
    if (!b_means.empty())
      s << (first ? "" : ", ") << b_means << " using 1:2:3 with xerrorbars pt 6 ps 1.5 lw 1.6 lc rgb '#222222'";
    s << "\n";
  }
  s.End();
  return true;
}

std::string TableHtml(const SweepResult& sw, const std::string& scenario) {
  std::ostringstream os;
  os << "<table class=\"kpi sweep\">\n<thead><tr>";
  for (const auto& h : SweepTableHeader()) os << "<th>" << HtmlEscape(h) << "</th>";
  os << "</tr></thead>\n<tbody>\n";
  for (const auto& r : sw.rows) {
    if (r.scenario != scenario) continue;
    const std::vector<std::string> cells = SweepTableCells(r);
    // Marks a paired block when the sign test rejects "no difference".
    auto mark = [&](size_t i) -> const char* {
      if (r.is_baseline || i < kSweepIaePairedCell) return "";
      const Paired& p = i < kSweepMoPairedCell ? r.iae_vs_baseline : r.overshoot_vs_baseline;
      if (!(p.sign_test_p < kMarkedP)) return "";
      return p.lower > p.higher ? " class=\"better\"" : " class=\"worse\"";
    };
    os << "<tr" << (r.is_baseline ? " class=\"baseline\"" : "") << ">";
    for (size_t i = 0; i < cells.size(); ++i) os << "<td" << mark(i) << ">" << HtmlEscape(cells[i]) << "</td>";
    os << "</tr>\n";
  }
  os << "</tbody>\n</table>\n";
  return os.str();
}

}  // namespace

ReportResult WriteSweepReport(const fs::path& dir, const ReportOptions& options) {
  if (const std::string e = options.Validate(); !e.empty()) throw std::invalid_argument("report options: " + e);
  const fs::path html_path = dir / "report.html";
  std::error_code ec;
  fs::remove(html_path, ec);  // a failed report leaves none
  const SweepResult sw = ReadSweep(dir);
  const fs::path gnuplot = RequireGnuplot(options.gnuplot);
  ReportResult result;
  result.html = html_path;
  result.runs = static_cast<int>(sw.runs.size());
  std::vector<std::string>& notes = result.notes;
  for (const auto& r : sw.rows)
    for (const auto& [what, spread] : {std::pair<const char*, const Spread*>{"IAE", &r.iae_c_s},
                                       std::pair<const char*, const Spread*>{"MO", &r.max_overshoot_c}})
      if (spread->nonfinite > 0)
        AddNote(notes, r.scenario + " / " + r.policy + ": " + std::to_string(spread->nonfinite) + " non-finite " +
                           what + " value(s), not drawn and left out of the statistics");

  const fs::path partial = dir / "figures.partial";
  fs::remove_all(partial, ec);
  fs::create_directories(partial);
  Script script(static_cast<size_t>(options.max_points_per_trace));
  std::vector<Figure> figures;
  std::vector<std::vector<size_t>> scenario_figs(sw.scenarios.size());
  for (size_t sc = 0; sc < sw.scenarios.size(); ++sc) {
    const std::string& name = sw.scenarios[sc];
    for (const KpiOf& kpi : kSweepKpis) {
      Figure f{std::string("sweep_") + kpi.id, std::string("sweep_") + kpi.id + "_" + Slug(name),
               std::string(kpi.name) + " over the seeds — " + name, "", "", ""};
      if (!SweepKpiFigure(script, sw, sc, kpi, partial / (f.id + ".svg"), notes)) continue;
      f.caption = "Left: the " + std::string(kpi.name) + " of every seed's run (one dot per seed, in the policy's "
                  "colour; small vertical offsets keep seeds apart) and the median (bar). Right: each policy's value "
                  "minus the baseline's (" + HtmlEscape(sw.baselines[sc]) +
                  ") on the same seed, so that both runs share their noise realisation; black ring and bar: mean ± sample sd of "
                  "the differences; at the right, seeds lower/tied/higher than the baseline and the exact sign "
                  "test's two-sided p.";
      scenario_figs[sc].push_back(figures.size());
      figures.push_back(f);
    }
  }
  RenderFigures(gnuplot, script, partial, figures);

  // ---- The page.
  std::ostringstream h;
  const std::string title = "hrsg seed-sweep report";
  const std::string seeds = FormatSeedList(sw.seeds);
  h << PageStart(title);
  h << "<p class=\"meta\">Folder <code>" << HtmlEscape(fs::absolute(dir).lexically_normal().string()) << "</code> · "
    << sw.runs.size() << " runs · seeds " << HtmlEscape(seeds) << " (n = " << sw.seeds.size() << ") · plant "
    << HtmlEscape(sw.plant) << (sw.accommodate ? " · fault accommodation on" : "") << " · scenarios: ";
  for (size_t i = 0; i < sw.scenarios.size(); ++i) h << (i ? ", " : "") << HtmlEscape(sw.scenarios[i]);
  h << " · policies: ";
  for (size_t i = 0; i < sw.policies.size(); ++i) h << (i ? ", " : "") << HtmlEscape(sw.policies[i]);
  h << ". Every figure is also a standalone SVG in <code>figures/</code>.</p>\n";
  h << "<p>Each seed replaces the scenarios' own seed (sensor noise, the PINN's initialisation), so one run is one "
       "draw. Policies are compared seed by seed against each scenario's baseline: d is the policy's value minus "
       "the baseline's on the same seed (negative is better for both KPIs); lower/tie/higher counts the seeds and "
       "p is the two-sided exact sign test, ties dropped. Paired cells are shaded where p &lt; "
    << Num(kMarkedP) << ": green when the policy is lower, red when higher.</p>\n";
  h << "<nav><b>Contents</b><ul>\n";
  for (size_t sc = 0; sc < sw.scenarios.size(); ++sc) {
    h << "<li><a href=\"#table-" << Slug(sw.scenarios[sc]) << "\">Statistics — " << HtmlEscape(sw.scenarios[sc])
      << "</a></li>\n";
    for (size_t i : scenario_figs[sc])
      h << "<li><a href=\"#fig-" << figures[i].id << "\">" << HtmlEscape(figures[i].title) << "</a></li>\n";
  }
  h << "<li><a href=\"#seeds\">The seeds' comparisons</a></li>\n</ul></nav>\n";
  if (!notes.empty()) {
    h << "<div class=\"notes\" id=\"notes\"><b>Not shown</b>:<ul>\n";
    for (const auto& n : notes) h << "<li>" << HtmlEscape(n) << "</li>\n";
    h << "</ul></div>\n";
  }
  for (size_t sc = 0; sc < sw.scenarios.size(); ++sc) {
    const std::string& name = sw.scenarios[sc];
    h << "<h2>Scenario " << HtmlEscape(name) << ", paired against " << HtmlEscape(sw.baselines[sc]) << "</h2>\n";
    h << "<figure class=\"report-figure\" id=\"table-" << Slug(name) << "\" data-figure=\"sweep_table\">\n"
      << "<div class=\"scroll\">" << TableHtml(sw, name) << "</div>\n<figcaption>Over seeds " << HtmlEscape(seeds)
      << ": median and mean ± sample sd of each KPI, and the paired comparison with the baseline (sweep.md's "
         "table).</figcaption>\n</figure>\n";
    for (size_t i : scenario_figs[sc]) h << FigureHtml(figures[i]);
  }
  h << "<h2 id=\"seeds\">The seeds' comparisons</h2>\n<p>Each seed's runs are a complete comparison in "
       "<code>seed_K/</code>; <code>hrsg report "
    << HtmlEscape((dir / "seed_K").string()) << "</code> draws one.";
  std::vector<std::uint64_t> drawn;
  for (const auto seed : sw.seeds)
    if (fs::is_regular_file(dir / ("seed_" + std::to_string(seed)) / "report.html")) drawn.push_back(seed);
  if (!drawn.empty()) {
    h << " Drawn:";
    for (const auto seed : drawn)
      h << " <a href=\"seed_" << seed << "/report.html\">" << seed << "</a>";
  }
  h << "</p>\n<p class=\"meta\">Written by <code>hrsg report</code> (docs/report.md) from sweep.json and sweep.csv; "
       "figures rendered by gnuplot.</p>\n</main>\n</body>\n</html>\n";

  // ---- Commit: figures first, the page last (its presence marks a complete report).
  result.figures = CommitFigures(dir, partial, figures);
  supervisor::WriteFileAtomically(html_path, h.str());
  return result;
}

}  // namespace hrsg::studies
