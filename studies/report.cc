#include "studies/report.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "studies/compare.h"
#include "formats/json_rule.h"
#include "studies/report_common.h"
#include "supervisor/run_log.h"

namespace hrsg::studies {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

std::string ReportOptions::Validate() const {
  if (gnuplot.empty()) return "gnuplot: empty (expected a program name or path)";
  if (max_points_per_trace < 100)
    return "max_points_per_trace: " + std::to_string(max_points_per_trace) + " (expected >= 100)";
  for (const auto& h : highlight)
    if (h.empty()) return "highlight: an empty policy name (expected policy names or 'all')";
  if (highlight.size() > 1 && std::find(highlight.begin(), highlight.end(), "all") != highlight.end())
    return "highlight: 'all' with other names (expected 'all' alone)";
  return {};
}

namespace {

using namespace report_detail;  // the helpers shared with the sweep report

/// timeseries.csv: numeric columns, plus the text of the "active" column.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<double>> num;
  std::vector<std::string> active;  ///< empty if there is no "active" column
  size_t rows{0};

  int Col(std::string_view name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  }
  bool Has(std::string_view name) const { return Col(name) >= 0; }
  const std::vector<double>& N(std::string_view name) const { return num.at(static_cast<size_t>(Col(name))); }
};

Table ReadTimeseries(const fs::path& p) {
  const std::string data = ReadText(p);
  Table t;
  int active_col = -1;
  bool first = true;
  size_t line = 1;
  ParseCsv(data, [&](const std::vector<std::string>& cells) {
    if (first) {
      t.header = cells;
      t.num.assign(cells.size(), {});
      const auto it = std::find(cells.begin(), cells.end(), "active");
      if (it != cells.end()) active_col = static_cast<int>(it - cells.begin());
      first = false;
      return;
    }
    ++line;
    if (cells.size() != t.header.size())
      throw std::runtime_error("report: " + p.string() + " line " + std::to_string(line) + " has " +
                               std::to_string(cells.size()) + " cells (header has " +
                               std::to_string(t.header.size()) + ")");
    for (size_t c = 0; c < cells.size(); ++c) t.num[c].push_back(ParseNumber(cells[c]));
    if (active_col >= 0) t.active.push_back(cells[static_cast<size_t>(active_col)]);
    ++t.rows;
  });
  if (first) throw std::runtime_error("report: " + p.string() + " is empty (expected a header row)");
  return t;
}

struct EventRow {
  double t_s{0.0};
  std::string kind, from, to, reason, evidence;
};

std::vector<EventRow> ReadEvents(const fs::path& p) {
  std::vector<EventRow> out;
  std::vector<std::string> header;
  ParseCsv(ReadText(p), [&](const std::vector<std::string>& cells) {
    if (header.empty()) {
      header = cells;
      return;
    }
    auto get = [&](std::string_view name) -> std::string {
      const auto it = std::find(header.begin(), header.end(), name);
      const size_t c = static_cast<size_t>(it - header.begin());
      return (it == header.end() || c >= cells.size()) ? std::string() : cells[c];
    };
    out.push_back({ParseNumber(get("t_s")), get("kind"), get("from"), get("to"), get("reason"), get("evidence")});
  });
  return out;
}

// ---------------------------------------------------------------- runs

/// Names of the estimator's columns, discovered from the header (the
/// estimator's engineers choose them; docs/report.md lists what is matched).
struct EstimatorCols {
  std::string f_hat, f_sd, residual, statistic, threshold, test_ratio, alarm;
};

std::string FindColumn(const std::vector<std::string>& header, std::initializer_list<std::string_view> exact,
                       std::initializer_list<std::string_view> prefixes,
                       std::initializer_list<std::string_view> excluded = {}) {
  for (auto e : exact)
    for (const auto& h : header)
      if (h == e) return h;
  for (auto p : prefixes)
    for (const auto& h : header) {
      if (!h.starts_with(p)) continue;
      bool bad = false;
      for (auto x : excluded) bad = bad || h.find(x) != std::string::npos;
      if (!bad) return h;
    }
  return {};
}

EstimatorCols DiscoverEstimator(const std::vector<std::string>& h) {
  EstimatorCols c;
  c.f_hat = FindColumn(h, {"f_hat_kg_s"}, {"f_hat_kg"}, {"sd", "sigma"});
  c.f_sd = FindColumn(h, {"f_hat_sd_kg_s", "f_hat_sigma_kg_s"}, {"f_hat_sd", "f_hat_sigma", "f_sd"});
  c.residual = FindColumn(h, {"residual_kg_s", "residual"}, {"residual", "rho"}, {"sigma", "sd", "norm"});
  c.threshold = FindColumn(h, {"threshold", "detector_threshold", "cusum_threshold", "cusum_h"},
                           {"threshold", "detector_threshold", "cusum_thresh", "stat_threshold"});
  c.statistic = FindColumn(h, {"statistic", "detector_statistic", "cusum", "cusum_s", "cusum_stat"},
                           {"statistic", "detector_stat", "cusum", "stat_"}, {"threshold", "thresh", "_h"});
  c.test_ratio = FindColumn(h, {"test_ratio"}, {"test_ratio", "detector_test_ratio"});
  c.alarm = FindColumn(h, {"alarm", "leak_alarm"}, {"alarm"});
  return c;
}

struct Run {
  fs::path dir;
  std::string scenario, policy, slug;  ///< slug: file-name suffix of the run's figures
  ordered_json kpis;
  Table ts;
  std::vector<EventRow> events;
  std::vector<std::string> tuners;  ///< from the <id>_kp columns, in column order
  EstimatorCols est;
  double dt{1.0}, t_end{0.0};
};

void RequireFile(const fs::path& p, const std::string& why) {
  if (!fs::is_regular_file(p)) throw std::runtime_error("report: " + p.string() + " is missing (" + why + ")");
}

Run LoadRun(const fs::path& dir, const std::string& why) {
  for (const char* f : {"kpis.json", "timeseries.csv", "events.csv"}) RequireFile(dir / f, why);
  Run r;
  r.dir = dir;
  r.kpis = ReadJson(dir / "kpis.json");
  if (!r.kpis.is_object()) throw std::runtime_error("report: " + (dir / "kpis.json").string() + " is not an object");
  r.scenario = r.kpis.value("scenario", std::string("scenario"));
  r.policy = r.kpis.value("policy", std::string("policy"));
  r.ts = ReadTimeseries(dir / "timeseries.csv");
  for (const char* col : {"t_s", "r_c", "y_c", "u_cmd_kg_s"})
    if (!r.ts.Has(col))
      throw std::runtime_error("report: " + (dir / "timeseries.csv").string() + " has no column '" + col + "'");
  if (r.ts.rows < 2)
    throw std::runtime_error("report: " + (dir / "timeseries.csv").string() + " has fewer than 2 rows");
  // A replay has no true outlet temperature (y_c is NaN throughout): the
  // figures then show the measured one, which is what the KPIs used too.
  if (r.ts.Has("y_meas_c")) {
    const auto& y = r.ts.N("y_c");
    if (std::all_of(y.begin(), y.end(), [](double v) { return std::isnan(v); }))
      r.ts.num.at(static_cast<size_t>(r.ts.Col("y_c"))) = r.ts.N("y_meas_c");
  }
  r.events = ReadEvents(dir / "events.csv");
  for (const auto& h : r.ts.header)
    if (h.size() > 3 && h.ends_with("_kp")) r.tuners.push_back(h.substr(0, h.size() - 3));
  r.est = DiscoverEstimator(r.ts.header);
  const auto& t = r.ts.N("t_s");
  r.dt = t[1] - t[0];
  r.t_end = t.back() + r.dt;
  return r;
}

// ---------------------------------------------------------------- gnuplot script

const char* const kTunerColors[] = {"#0072b2", "#e69f00", "#009e73", "#cc79a7", "#d55e00", "#56b4e9", "#000000"};

std::vector<double> Masked(const std::vector<double>& y, const std::vector<char>& on) {
  std::vector<double> o(y.size(), kNaN);
  for (size_t i = 0; i < y.size(); ++i)
    if (on[i]) o[i] = y[i];
  return o;
}

double FirstLeakTime(const Run& r) {
  if (!r.ts.Has("leak_true_kg_s")) return kNaN;
  const auto& f = r.ts.N("leak_true_kg_s");
  const auto& t = r.ts.N("t_s");
  for (size_t i = 0; i < f.size(); ++i)
    if (f[i] > 0.0) return t[i];
  return kNaN;
}

void LeakOnsetMarker(Script& s, double t_leak) {
  if (!std::isfinite(t_leak)) return;
  s << "set arrow from " + Num(t_leak) + ", graph 0 to " + Num(t_leak) +
           ", graph 1 nohead dt 3 lw 1.2 lc rgb '#666666' back\n";
  s << "set label 'leak onset' at " + Num(t_leak) + ", graph 0.96 offset 0.6,0 tc rgb '#555555' font ',11'\n";
}

/// The time window of the zoom panels: around the first leak onset, else the
/// first move of the exhaust temperature or the setpoint; none if nothing moves.
std::optional<std::pair<double, double>> ZoomWindow(const Run& r) {
  const auto& t = r.ts.N("t_s");
  double t0 = FirstLeakTime(r);
  for (const char* col : {"tgt_c", "r_c"}) {
    if (std::isfinite(t0) || !r.ts.Has(col)) continue;
    const auto& v = r.ts.N(col);
    for (size_t i = 1; i < v.size(); ++i)
      if (std::abs(v[i] - v[0]) > 1e-9) {
        t0 = t[i];
        break;
      }
  }
  if (!std::isfinite(t0) || t0 <= t.front()) return std::nullopt;
  const double span = r.t_end - t.front();
  const double a = std::max(t.front(), t0 - 0.05 * span), b = std::min(r.t_end, t0 + 0.3 * span);
  if (!(b > a)) return std::nullopt;
  return std::make_pair(a, b);
}

double Median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// The y range of a zoom panel: the median run's extremes in the window, so
/// that one oscillating run does not flatten the others (it is clipped).
/// With `envelope`, the extremes over all `runs` instead (the highlighted
/// runs, none of which is to be clipped).
std::pair<double, double> ZoomRange(const std::vector<const Run*>& runs, const std::pair<double, double>& w,
                                    const char* col, double pad, double min_half_range, const char* ref = nullptr,
                                    bool envelope = false) {
  std::vector<double> lows, highs;
  for (const Run* r : runs) {
    const auto& t = r->ts.N("t_s");
    const auto& y = r->ts.N(col);
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (size_t i = 0; i < t.size(); ++i)
      if (t[i] >= w.first && t[i] <= w.second && std::isfinite(y[i])) {
        lo = std::min(lo, y[i]);
        hi = std::max(hi, y[i]);
        if (ref) {
          lo = std::min(lo, r->ts.N(ref)[i] - min_half_range);
          hi = std::max(hi, r->ts.N(ref)[i] + min_half_range);
        }
      }
    if (std::isfinite(lo)) lows.push_back(lo), highs.push_back(hi);
  }
  double lo = Median(lows), hi = Median(highs);
  if (envelope && !lows.empty()) {
    lo = *std::min_element(lows.begin(), lows.end());
    hi = *std::max_element(highs.begin(), highs.end());
  }
  if (!std::isfinite(lo)) return {0.0, 1.0};
  const double p = std::max(pad * (hi - lo), 1e-6);
  return {lo - p, hi + p};
}

/// Line width of the i-th of n overlaid runs: earlier runs wider, so that
/// identical traces show as a core inside a halo.
std::string Width(size_t i, size_t n) { return Num(1.3 + 0.35 * static_cast<double>(n - 1 - i), 3); }

/// Points per trace of the figures a reader sees only on demand (each run's
/// own, folded away) and of the grey traces behind the highlighted ones: an
/// eighth of --max-points (250 of the default 2000), at least 100. The
/// min/max decimation keeps their peaks and envelopes; the page of the paper
/// scenario under all 22 policies shrinks from 12 MB to the size stated in
/// docs/report.md, most of which these figures were.
size_t SecondaryPoints(size_t max_points) { return std::max<size_t>(100, max_points / 8); }

/// How each run of a scenario is drawn in the overlaid figures: its style if
/// highlighted (styles in run order, so the first six differ in colour), or
/// none (thin grey, behind the highlighted ones).
using RunStyles = std::map<const Run*, std::optional<LineStyle>>;

/// The runs of `runs` that are highlighted in `styles`, in order.
std::vector<const Run*> Highlighted(const std::vector<const Run*>& runs, const RunStyles& styles) {
  std::vector<const Run*> out;
  for (const Run* r : runs)
    if (const auto it = styles.find(r); it != styles.end() && it->second) out.push_back(r);
  return out;
}

/// The plot clauses of the runs' traces `blocks` (one per run): the muted
/// ones first (thin grey, one key entry for all), then the highlighted ones
/// on top in their styles, each with `label(run)` as its key entry.
std::string RunClauses(const std::vector<const Run*>& runs, const std::vector<std::string>& blocks,
                       const RunStyles& styles, bool key, const std::function<std::string(const Run&)>& label) {
  std::string p;
  size_t muted = 0, shown = 0;
  for (size_t i = 0; i < runs.size(); ++i) {
    if (styles.at(runs[i])) continue;
    p += ", " + blocks[i] + " using 1:2 with lines lw 0.9 lc rgb '" + kMutedColor + "' notitle";
    ++muted;
  }
  if (key && muted > 0)
    p += ", NaN with lines lw 0.9 lc rgb '" + std::string(kMutedColor) + "' title " +
         Gp(std::to_string(muted) + (muted == 1 ? " other policy" : " other policies") + " (grey)");
  const size_t n = runs.size() - muted;
  for (size_t i = 0; i < runs.size(); ++i) {
    const auto& st = styles.at(runs[i]);
    if (!st) continue;
    p += ", " + blocks[i] + " using 1:2 with lines lw " + Width(shown++, n) + " dt " + st->dash + " lc rgb '" +
         st->color + "' " + (key ? "title " + Gp(label(*runs[i])) : std::string("notitle"));
  }
  return p;
}

/// Title and axis ranges of a figure's lower zoom panel on [t0, t1] x [ylo, yhi].
void ZoomPanelAxes(Script& s, const std::pair<double, double>& zoom, double ylo, double yhi) {
  s << "set title " + Gp("zoom on t = " + Fixed(zoom.first, 0) + " … " + Fixed(zoom.second, 0) +
                         " s (runs beyond the axis are clipped)") +
           " font ',12'\n";
  s << "set xrange [" + Num(zoom.first) + ":" + Num(zoom.second) + "]\nset yrange [" + Num(ylo) + ":" + Num(yhi) +
           "]\n";
}

/// Fig. 6: outlet temperature of every run of one scenario against the
/// setpoint and its +-1 C band; the full run, then a zoom on the fault.
void TemperatureFigure(Script& s, const std::vector<const Run*>& runs, const RunStyles& styles, const fs::path& file) {
  const Run& r0 = *runs.front();
  const auto& t = r0.ts.N("t_s");
  std::vector<double> lo = r0.ts.N("r_c"), hi = lo;
  for (auto& v : lo) v -= 1.0;
  for (auto& v : hi) v += 1.0;
  const auto zoom = ZoomWindow(r0);
  s.Begin(file, 1150, zoom ? 860 : 500);
  const std::string band = s.Block(t, {lo, hi});
  const std::string ref = s.Block(t, {r0.ts.N("r_c")});
  std::vector<std::string> ys;
  const size_t full = s.max_points();
  for (const Run* r : runs) {
    s.set_max_points(styles.at(r) ? full : SecondaryPoints(full));
    ys.push_back(s.Block(r->ts.N("t_s"), {r->ts.N("y_c")}));
  }
  s.set_max_points(full);
  auto plot = [&](bool key) {
    std::string p = "plot " + band + " using 1:2:3 with filledcurves fc rgb '#cfe2f3' " +
                    (key ? "title 'setpoint ±1 °C band'" : "notitle") + ", " + ref +
                    " using 1:2 with lines dt 2 lw 1.8 lc rgb '#000000' " + (key ? "title 'setpoint r'" : "notitle");
    return p + RunClauses(runs, ys, styles, key, [](const Run& r) { return r.policy; }) + "\n";
  };
  const std::vector<const Run*> shown = Highlighted(runs, styles);
  const bool subset = shown.size() < runs.size();
  if (zoom) s << "set multiplot layout 2,1\n";
  s << "set title " + Gp("Outlet temperature y against setpoint r — " + r0.scenario) + " font ',15'\n";
  s << "set xlabel 'time t [s]'\nset ylabel 'outlet temperature y [°C]'\n";
  s << "set xrange [0:" + Num(r0.t_end) + "]\n";
  if (subset) {  // the full run's axis follows the coloured runs too; a grey one beyond it is clipped
    const auto [ylo, yhi] = ZoomRange(shown, {r0.ts.N("t_s").front(), r0.t_end}, "y_c", 0.1, 1.3, "r_c", true);
    s << "set yrange [" + Num(ylo) + ":" + Num(yhi) + "]\n";
  }
  LeakOnsetMarker(s, FirstLeakTime(r0));
  s << plot(true);
  if (zoom) {
    const auto [ylo, yhi] = ZoomRange(subset ? shown : runs, *zoom, "y_c", 0.1, 1.3, "r_c", subset);
    ZoomPanelAxes(s, *zoom, ylo, yhi);
    s << plot(false);
  }
  s.End();
}

/// Fig. 7: the valve command of every run of one scenario, with the true
/// leak; the full run, then a zoom on the fault.
void ValveFigure(Script& s, const std::vector<const Run*>& runs, const RunStyles& styles, const fs::path& file) {
  const Run& r0 = *runs.front();
  const auto zoom = ZoomWindow(r0);
  s.Begin(file, 1150, zoom ? 860 : 500);
  std::vector<std::string> us;
  const size_t full = s.max_points();
  for (const Run* r : runs) {
    s.set_max_points(styles.at(r) ? full : SecondaryPoints(full));
    us.push_back(s.Block(r->ts.N("t_s"), {r->ts.N("u_cmd_kg_s")}));
  }
  s.set_max_points(full);
  std::string leak;
  if (r0.ts.Has("leak_true_kg_s")) leak = s.Block(r0.ts.N("t_s"), {r0.ts.N("leak_true_kg_s")});
  auto plot = [&](bool key) {
    // RunClauses starts each clause with ", ": the first one drops it.
    std::string p = "plot " + RunClauses(runs, us, styles, key, [](const Run& r) { return "u — " + r.policy; }).substr(2);
    if (!leak.empty())
      p += ", " + leak + " using 1:2 with lines dt 2 lw 2 lc rgb '#000000' " +
           (key ? "title 'true leak f'" : "notitle");
    return p + "\n";
  };
  const std::vector<const Run*> shown = Highlighted(runs, styles);
  const bool subset = shown.size() < runs.size();
  if (zoom) s << "set multiplot layout 2,1\n";
  s << "set title " + Gp("Spray valve command u — " + r0.scenario) + " font ',15'\n";
  s << "set xlabel 'time t [s]'\nset ylabel 'valve command u, leak f [kg/s]'\n";
  s << "set xrange [0:" + Num(r0.t_end) + "]\n";
  if (subset) {
    auto [ylo, yhi] = ZoomRange(shown, {r0.ts.N("t_s").front(), r0.t_end}, "u_cmd_kg_s", 0.1, 0.0, nullptr, true);
    s << "set yrange [" + Num(std::min(ylo, 0.0)) + ":" + Num(yhi) + "]\n";
  }
  LeakOnsetMarker(s, FirstLeakTime(r0));
  s << plot(true);
  if (zoom) {
    auto [ylo, yhi] = ZoomRange(subset ? shown : runs, *zoom, "u_cmd_kg_s", 0.1, 0.0, nullptr, subset);
    ylo = std::min(ylo, 0.0);
    ZoomPanelAxes(s, *zoom, ylo, yhi);
    s << plot(false);
  }
  s.End();
}

/// Fig. 8: every tuner's gains over time in one run, the active tuner drawn thick.
void GainsFigure(Script& s, const Run& r, const fs::path& file) {
  const auto& t = r.ts.N("t_s");
  const size_t n = r.ts.rows;
  s.Begin(file, 1150, 820);
  struct Panel {
    const char* suffix;
    const char* label;
  };
  const Panel panels[] = {{"_kp", "Kp [kg/s per °C]"}, {"_ki", "Ki [kg/s per (°C s)]"}, {"_kff", "Kff [kg/s per °C]"}};
  std::vector<std::vector<std::pair<std::string, std::string>>> blocks(3);  // (thin, thick) per tuner
  std::vector<char> log_scale(3, 0);
  for (int p = 0; p < 3; ++p) {
    double mn = std::numeric_limits<double>::infinity(), mx = 0.0;
    bool all_positive = true;
    for (const auto& id : r.tuners) {
      if (!r.ts.Has(id + panels[p].suffix)) continue;
      std::vector<double> y = r.ts.N(id + panels[p].suffix);
      if (r.ts.Has(id + "_valid")) {
        const auto& valid = r.ts.N(id + "_valid");
        for (size_t i = 0; i < n; ++i)
          if (!(valid[i] > 0.5)) y[i] = kNaN;
      }
      std::vector<char> on(n, 0);
      for (size_t i = 0; i < n && !r.ts.active.empty(); ++i) on[i] = r.ts.active[i] == id;
      for (double v : y)
        if (std::isfinite(v)) {
          all_positive = all_positive && v > 0.0;
          mn = std::min(mn, v);
          mx = std::max(mx, v);
        }
      blocks[p].emplace_back(s.Block(t, {y}), s.Block(t, {Masked(y, on)}));
    }
    log_scale[p] = all_positive && mn > 0.0 && mx / mn > 8.0;
  }
  s << "set multiplot layout 3,1 title " +
           Gp("Gains of every tuner (shadow mode), active tuner drawn thick — " + r.scenario + " / " + r.policy) +
           " font ',15'\n";
  s << "set tmargin 1.5\nset bmargin 2.5\n";
  for (int p = 0; p < 3; ++p) {
    s << "set ylabel " + Gp(panels[p].label) + "\n";
    s << (log_scale[p] ? "set logscale y\nset format y '%.0e'\n" : "unset logscale y\nset format y '% g'\n");
    s << "set xrange [0:" + Num(r.t_end) + "]\n";
    s << (p == 2 ? "set xlabel 'time t [s]'\nset bmargin 4\n" : "unset xlabel\n");
    std::string plot = "plot ";
    size_t k = 0;
    for (size_t ti = 0; ti < r.tuners.size(); ++ti) {
      if (!r.ts.Has(r.tuners[ti] + panels[p].suffix)) continue;
      const std::string c = kTunerColors[ti % std::size(kTunerColors)];
      const auto& [thin, thick] = blocks[p][k++];
      plot += std::string(k > 1 ? ", " : "") + thin + " using 1:2 with lines lw 1.2 lc rgb '" + c + "' title " +
              (p == 0 ? Gp(r.tuners[ti]) : std::string("''")) + ", " + thick + " using 1:2 with lines lw 4.5 lc rgb '" + c + "' notitle";
    }
    if (p == 0) plot += ", NaN with lines lw 4.5 lc rgb '#888888' title 'active (thick)'";
    if (k == 0) plot = "plot NaN notitle";
    s << plot + "\n";
  }
  s.End();
}

/// Alarm raise times: from the alarm column (0 -> 1) or, without it, from alarm events.
std::vector<double> AlarmTimes(const Run& r) {
  std::vector<double> out;
  if (!r.est.alarm.empty()) {
    const auto& a = r.ts.N(r.est.alarm);
    const auto& t = r.ts.N("t_s");
    for (size_t i = 0; i < a.size(); ++i)
      if (a[i] > 0.5 && (i == 0 || !(a[i - 1] > 0.5))) out.push_back(t[i]);
    return out;
  }
  for (const auto& e : r.events)
    if (e.kind.find("alarm") != std::string::npos && e.kind.find("clear") == std::string::npos &&
        std::isfinite(e.t_s))
      out.push_back(e.t_s);
  return out;
}

/// True leak against f_hat with its +-2 sigma band, alarm markers, and the detector statistic.
void LeakFigure(Script& s, const Run& r, const fs::path& file, std::vector<std::string>& notes) {
  const auto& t = r.ts.N("t_s");
  const EstimatorCols& c = r.est;
  const bool has_stat = !c.statistic.empty() || !c.test_ratio.empty();
  const int panels = 1 + (c.residual.empty() ? 0 : 1) + (has_stat ? 1 : 0);
  s.Begin(file, 1150, 160 + 260 * panels);
  const std::vector<double> alarms = AlarmTimes(r);
  std::string band;
  if (!c.f_sd.empty()) {
    std::vector<double> lo = r.ts.N(c.f_hat), hi = lo;
    const auto& sd = r.ts.N(c.f_sd);
    for (size_t i = 0; i < lo.size(); ++i) lo[i] -= 2.0 * sd[i], hi[i] += 2.0 * sd[i];
    band = s.Block(t, {lo, hi});
  } else {
    notes.push_back("leak figure: no f_hat_sd_kg_s column, so no ±2σ band");
  }
  const std::string fhat = s.Block(t, {r.ts.N(c.f_hat)});
  std::string truth;
  if (r.ts.Has("leak_true_kg_s")) truth = s.Block(t, {r.ts.N("leak_true_kg_s")});
  std::string resid, stat, thr;
  if (!c.residual.empty()) resid = s.Block(t, {r.ts.N(c.residual)});
  std::string stat_label, thr_label;
  if (!c.statistic.empty()) {
    stat = s.Block(t, {r.ts.N(c.statistic)});
    stat_label = c.statistic == "statistic" ? "statistic S" : "statistic S (" + c.statistic + ")";
    if (!c.threshold.empty()) {
      thr = s.Block(t, {r.ts.N(c.threshold)});
      thr_label = c.threshold == "threshold" ? "threshold h" : "threshold h (" + c.threshold + ")";
    } else {
      notes.push_back("leak figure: a detector statistic but no threshold column");
    }
  } else if (!c.test_ratio.empty()) {
    stat = s.Block(t, {r.ts.N(c.test_ratio)});
    stat_label = "test ratio S/h (" + c.test_ratio + ")";
    thr_label = "threshold (test ratio 1)";
  }
  std::string markers;
  for (double a : alarms)
    markers += "set arrow from " + Num(a) + ", graph 0 to " + Num(a) +
               ", graph 1 nohead lw 1.8 dt (8,4) lc rgb '#ff7f00' front\n";
  const std::string alarm_key =
      alarms.empty() ? "" : ", NaN with lines lw 1.8 dt (8,4) lc rgb '#ff7f00' title 'alarm raised'";
  s << "set multiplot layout " + std::to_string(panels) + ",1 title " +
           Gp("Leak estimate and detector — " + r.scenario + " / " + r.policy) + " font ',15'\n";
  s << "set tmargin 1.5\nset bmargin 2.5\nset xrange [0:" + Num(r.t_end) + "]\n" + markers;
  int p = 0;
  auto xlabel = [&] { s << (++p == panels ? "set xlabel 'time t [s]'\nset bmargin 4\n" : "unset xlabel\n"); };
  xlabel();
  // The axis follows f and f_hat (f >= 0); a wide band while the estimator warms up is clipped.
  double f_max = 0.05;
  for (const std::string& col : {c.f_hat, std::string("leak_true_kg_s")})
    if (r.ts.Has(col))
      for (double v : r.ts.N(col))
        if (std::isfinite(v)) f_max = std::max(f_max, v);
  s << "set ylabel 'leak flow f [kg/s]'\nset yrange [" + Num(-0.05 * f_max) + ":" + Num(1.3 * f_max) + "]\n";
  std::string plot = "plot ";
  if (!band.empty()) plot += band + " using 1:2:3 with filledcurves fc rgb '#c6dbef' title 'f_hat ± 2σ', ";
  plot += fhat + " using 1:2 with lines lw 2 lc rgb '#08519c' title 'estimate f_hat'";
  if (!truth.empty()) plot += ", " + truth + " using 1:2 with lines lw 2 dt 2 lc rgb '#000000' title 'true leak f'";
  s << plot + alarm_key + "\n";
  if (!resid.empty()) {
    xlabel();
    s << "set autoscale y\nset ylabel " + Gp(c.residual.ends_with("_kg_s") ? "residual [kg/s]" : "residual") + "\n";
    s << "plot " + resid + " using 1:2 with lines lw 1 lc rgb '#6a51a3' title " + Gp("residual r (" + c.residual + ")") +
             alarm_key + "\n";
  }
  if (!stat.empty()) {
    xlabel();
    s << "set autoscale y\nset ylabel 'detector statistic [-]'\n";
    std::string sp = "plot " + stat + " using 1:2 with lines lw 1.5 lc rgb '#31a354' title " + Gp(stat_label);
    if (!thr.empty()) sp += ", " + thr + " using 1:2 with lines lw 2 dt 2 lc rgb '#a50f15' title " + Gp(thr_label);
    else if (!c.test_ratio.empty() && c.statistic.empty())
      sp += ", 1 with lines lw 2 dt 2 lc rgb '#a50f15' title " + Gp(thr_label);
    s << sp + alarm_key + "\n";
  }
  s.End();
}

struct Segment {
  double t0, t1;
  std::string id;
};

std::vector<Segment> ActiveSegments(const Run& r) {
  std::vector<Segment> out;
  const auto& t = r.ts.N("t_s");
  for (size_t i = 0; i < r.ts.active.size(); ++i) {
    const double t1 = i + 1 < t.size() ? t[i + 1] : t[i] + r.dt;
    if (!out.empty() && out.back().id == r.ts.active[i]) out.back().t1 = t1;
    else out.push_back({t[i], t1, r.ts.active[i]});
  }
  return out;
}

/// supervisor::Event markers of the timeline: kind -> (point type, colour, legend).
struct MarkerStyle {
  const char* pt;
  const char* color;
  const char* label;
};
MarkerStyle StyleOf(const std::string& kind) {
  if (kind == "switch") return {"7", "#000000", "switch"};
  if (kind.find("fallback") != std::string::npos) return {"9", "#d62728", "fallback"};
  if (kind.find("alarm") != std::string::npos) return {"13", "#e6550d", "alarm"};
  return {"6", "#636363", "other event"};
}

/// The active tuner of every run of one scenario as a timeline, events numbered.
void TimelineFigure(Script& s, const std::vector<const Run*>& runs, const std::vector<std::string>& tuners,
                    const fs::path& file, const std::vector<std::vector<int>>& numbers) {
  const int n = static_cast<int>(runs.size());
  s.Begin(file, 1150, 150 + 46 * n);
  std::map<std::string, std::vector<std::vector<std::string>>> bars;
  for (int k = 0; k < n; ++k)
    for (const auto& seg : ActiveSegments(*runs[static_cast<size_t>(k)]))
      bars[seg.id].push_back({Num(0.5 * (seg.t0 + seg.t1)), std::to_string(k), Num(seg.t0), Num(seg.t1),
                              Num(k - 0.32), Num(k + 0.32)});
  std::map<std::string, std::vector<std::vector<std::string>>> points;
  std::vector<std::vector<std::string>> labels;
  for (int k = 0; k < n; ++k) {
    const auto& ev = runs[static_cast<size_t>(k)]->events;
    for (size_t e = 0; e < ev.size(); ++e) {
      if (!std::isfinite(ev[e].t_s)) continue;
      points[StyleOf(ev[e].kind).label].push_back({Num(ev[e].t_s), std::to_string(k)});
      const int num = numbers[static_cast<size_t>(k)][e];
      if (num > 0 && num <= 60) labels.push_back({Num(ev[e].t_s), Num(k - 0.42), std::to_string(num)});
    }
  }
  std::string ytics;
  for (int k = 0; k < n; ++k)
    ytics += std::string(k ? ", " : "") + Gp(runs[static_cast<size_t>(k)]->policy) + " " + std::to_string(k);
  s << "set title " + Gp("Active tuner over time, with the supervisor's events — " + runs.front()->scenario) +
           " font ',15'\n";
  s << "set xlabel 'time t [s]'\nset ylabel ''\nset ytics (" + ytics + ")\nunset grid\nset grid xtics\n";
  s << "set lmargin 20\nset yrange [" + Num(n - 0.5) + ":-0.9]\nset xrange [0:" + Num(runs.front()->t_end) + "]\n";
  LeakOnsetMarker(s, FirstLeakTime(*runs.front()));
  std::string plot = "plot ";
  bool first = true;
  auto sep = [&] {
    const std::string r = first ? "" : ", ";
    first = false;
    return r;
  };
  for (size_t ti = 0; ti < tuners.size(); ++ti) {
    const auto it = bars.find(tuners[ti]);
    if (it == bars.end()) continue;
    plot += sep() + s.Rows(it->second) + " using 1:2:3:4:5:6 with boxxyerror fc rgb '" +
            kTunerColors[ti % std::size(kTunerColors)] + "' fs solid 0.85 noborder title " +
            Gp("active: " + tuners[ti]);
  }
  for (const auto& [id, rows] : bars) {
    if (std::find(tuners.begin(), tuners.end(), id) != tuners.end()) continue;
    plot += sep() + s.Rows(rows) + " using 1:2:3:4:5:6 with boxxyerror fc rgb '#bbbbbb' fs solid 0.85 noborder title " +
            Gp("active: " + id);
  }
  for (const auto& [label, rows] : points) {
    const MarkerStyle st = StyleOf(label);
    plot += sep() + s.Rows(rows) + " using 1:2 with points pt " + st.pt + " ps 1.3 lc rgb '" + st.color +
            "' title " + Gp(label);
  }
  if (!labels.empty()) plot += sep() + s.Rows(labels) +  " using 1:2:3 with labels font ',11' tc rgb '#000000' notitle";
  if (first) plot += "NaN notitle";
  s << plot + "\n";
  s.End();
}

// ---------------------------------------------------------------- KPI table

struct KpiColumn {
  std::string header;                                      ///< with unit, never a raw kpis.json key
  std::function<std::optional<double>(const Run&)> value;  ///< empty: "—"
  int decimals;
  bool lower_is_better;
  std::function<std::string(const Run&)> text{};           ///< overrides value when set
  std::string group{};                                     ///< the header row above (Table 3, response, ...)
};

/// A KPI: a JSON number, or "NaN"/"Infinity"/"-Infinity" (json_rule.h, T37).
std::optional<double> JsonNumber(const ordered_json& j, const std::string& key) {
  if (!j.is_object() || !j.contains(key)) return std::nullopt;
  return formats::DoubleFromJson(j[key]);
}

/// A header for a kpis.json key the table has no name for: words, and the
/// unit of its suffix in brackets ("sizing_time_s" -> "sizing time [s]"),
/// so that a new KPI shows up legibly before it is given a name here.
std::string HeaderOfKey(const std::string& key) {
  static const std::pair<const char*, const char*> kUnits[] = {
      {"_kg_s", "kg/s"}, {"_kg", "kg"}, {"_c_s", "°C s"}, {"_c", "°C"}, {"_s", "s"}, {"_pct", "%"}};
  std::string stem = key, unit;
  for (const auto& [suffix, u] : kUnits)
    if (key.size() > std::strlen(suffix) && key.ends_with(suffix)) {
      stem = key.substr(0, key.size() - std::strlen(suffix));
      unit = u;
      break;
    }
  std::replace(stem.begin(), stem.end(), '_', ' ');
  return unit.empty() ? stem : stem + " [" + unit + "]";
}

/// The time each tuner was active, as shares of the run, largest first
/// ("pinn 81 %, pi 19 %"): one column instead of one per tuner.
std::string ActiveShares(const Run& r) {
  if (!r.kpis.contains("time_active_s") || !r.kpis["time_active_s"].is_object()) return "—";
  std::vector<std::pair<double, std::string>> shares;
  double total = 0.0;
  for (const auto& [id, v] : r.kpis["time_active_s"].items()) {
    const auto t = formats::DoubleFromJson(v);
    if (t && std::isfinite(*t) && *t > 0.0) shares.emplace_back(*t, id), total += *t;
  }
  if (shares.empty() || !(total > 0.0)) return "—";
  std::stable_sort(shares.begin(), shares.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::string out;
  for (const auto& [t, id] : shares) {
    const double pct = 100.0 * t / total;
    if (pct < 0.5) continue;
    out += (out.empty() ? "" : ", ") + id + " " + Fixed(pct, 0) + " %";
  }
  return out;
}

std::vector<KpiColumn> KpiColumns(const std::vector<Run>& runs) {
  std::vector<KpiColumn> cols;
  auto k = [](std::string key) { return [key](const Run& r) { return JsonNumber(r.kpis, key); }; };
  const std::string paper = "Table 3 of the paper", response = "response", supervisor = "supervisor",
                    fault = "leak detection and sizing";
  cols.push_back({"IAE [°C s]", k("iae_c_s"), 1, true, {}, paper});
  cols.push_back({"MO [°C]", k("max_overshoot_c"), 3, true, {}, paper});
  cols.push_back({"Ts [s]", k("settling_time_s"), 0, true,
                  [](const Run& r) {
                    const auto v = JsonNumber(r.kpis, "settling_time_s");
                    if (v && formats::NonFiniteName(*v)) return std::string(formats::NonFiniteName(*v));
                    return v ? Fixed(*v, 0) : std::string("never");
                  },
                  paper});
  cols.push_back({"CEV [(kg/s)²]", k("control_effort_variance"), 5, true, {}, paper});
  bool any_under = false, any_outside = false, any_switch = false, any_active = false;
  std::vector<std::string> fault_keys;
  for (const auto& r : runs) {
    any_under = any_under || r.kpis.contains("max_undershoot_c");
    any_outside = any_outside || r.kpis.contains("time_outside_5c_s");
    any_switch = any_switch || r.kpis.contains("switch_count");
    any_active = any_active || (r.kpis.contains("time_active_s") && r.kpis["time_active_s"].is_object());
    if (r.kpis.contains("fault") && r.kpis["fault"].is_object())
      for (const auto& [key, v] : r.kpis["fault"].items())
        if (std::find(fault_keys.begin(), fault_keys.end(), key) == fault_keys.end()) fault_keys.push_back(key);
  }
  if (any_under) cols.push_back({"max undershoot [°C]", k("max_undershoot_c"), 3, true, {}, response});
  if (any_outside) cols.push_back({"outside ±5 °C [s]", k("time_outside_5c_s"), 0, true, {}, response});
  if (any_switch) cols.push_back({"switches", k("switch_count"), 0, false, {}, supervisor});
  if (any_active)
    cols.push_back({"time active [% of run]", [](const Run&) { return std::nullopt; }, 0, false, ActiveShares,
                    supervisor});
  // The fault object's fields, in this order, under names with units. Left
  // out of the table (they stay in summary.csv and kpis.json): onset_s (the
  // scenario's, the same in every row: it is in the caption), alarm_time_s
  // (onset + delay), f_hat_sd_final_kg_s (shown with f_hat final as its ±)
  // and f_true_sizing_kg_s (the true leak again, unless it grows).
  struct FaultField {
    const char* key;
    const char* header;
    int decimals;
    bool lower_is_better;
  };
  static const FaultField kFault[] = {{"detected", "detected", 0, false},
                                      {"detection_delay_s", "delay [s]", 0, true},
                                      {"false_alarms", "false alarms", 0, true},
                                      {"alarms", "alarms", 0, false},
                                      {"f_true_kg_s", "true f [kg/s]", 3, false},
                                      {"f_hat_final_kg_s", "f̂ at the end [kg/s]", 3, false},
                                      {"sizing_time_s", "sized at [s]", 0, false},
                                      {"f_hat_sizing_kg_s", "f̂ when sized [kg/s]", 3, false}};
  // ground_truth, first_alarm_s and verdict (a replay's) are read by the
  // "detected" cell, which shows the verdict when there is no ground truth.
  static const char* const kFaultHidden[] = {"onset_s",          "alarm_time_s", "f_hat_sd_final_kg_s",
                                             "f_true_sizing_kg_s", "ground_truth", "first_alarm_s",
                                             "verdict"};
  auto fault_text = [](const std::string& key, int dec, const std::string& sd_key) {
    return [key, dec, sd_key](const Run& r) -> std::string {
      const ordered_json f = r.kpis.value("fault", ordered_json());
      // A replay without ground truth (fault.ground_truth false): its verdict
      // ("alarm at 1008 s, no ground truth"), never "detected: no" with a
      // NaN true leak beside it; what needs the truth is not shown.
      if (f.is_object() && f.contains("ground_truth") && f["ground_truth"].is_boolean() &&
          !f["ground_truth"].get<bool>()) {
        if (key == "detected") return f.value("verdict", std::string("no ground truth"));
        if (key == "detection_delay_s" || key == "false_alarms") return "—";
        if (key == "f_true_kg_s") return "unknown";
      }
      if (!f.is_object() || !f.contains(key) || f[key].is_null()) return "—";
      if (f[key].is_boolean()) return f[key].get<bool>() ? "yes" : "no";
      if (f[key].is_string() && !formats::DoubleFromJson(f[key])) return f[key].get<std::string>();
      if (!f[key].is_number() && !f[key].is_string()) return f[key].dump();
      const auto v = formats::DoubleFromJson(f[key]);
      if (!v) return "—";
      if (formats::NonFiniteName(*v)) return formats::NonFiniteName(*v);
      std::string out = Fixed(*v, dec);
      if (!sd_key.empty() && f.contains(sd_key)) {
        const auto sd = formats::DoubleFromJson(f[sd_key]);
        if (sd && std::isfinite(*sd)) out += " ± " + Fixed(*sd, dec);
      }
      return out;
    };
  };
  auto add_fault = [&](const std::string& key, const std::string& header, int dec, bool lower) {
    const std::string sd_key = key == "f_hat_final_kg_s" ? "f_hat_sd_final_kg_s" : "";
    cols.push_back({header, [key](const Run& r) { return JsonNumber(r.kpis.value("fault", ordered_json()), key); },
                    dec, lower, fault_text(key, dec, sd_key), fault});
  };
  for (const auto& f : kFault)
    if (std::find(fault_keys.begin(), fault_keys.end(), f.key) != fault_keys.end())
      add_fault(f.key, f.header, f.decimals, f.lower_is_better);
  for (const auto& key : fault_keys) {
    const bool named = std::any_of(std::begin(kFault), std::end(kFault), [&](const FaultField& f) { return key == f.key; });
    const bool hidden = std::find(std::begin(kFaultHidden), std::end(kFaultHidden), key) != std::end(kFaultHidden);
    if (!named && !hidden) add_fault(key, HeaderOfKey(key), key.ends_with("_s") && !key.ends_with("_kg_s") ? 0 : 3, false);
  }
  return cols;
}

std::string CellText(const KpiColumn& c, const Run& r) {
  if (c.text) return c.text(r);
  const auto v = c.value(r);
  if (v && formats::NonFiniteName(*v)) return formats::NonFiniteName(*v);  // shown as such, never as a missing value
  return v ? Fixed(*v, c.decimals) : "—";
}

/// A short sample of the run's line style, for the table's policy cell.
std::string Swatch(const std::optional<LineStyle>& st) {
  std::string dash;
  if (st && st->dash != "1") {
    dash = st->dash.substr(1, st->dash.size() - 2);  // "(9,4)" -> "9,4": gnuplot's units are about 1 px here
    dash = " stroke-dasharray=\"" + dash + "\"";
  }
  return "<svg class=\"swatch\" width=\"30\" height=\"10\" aria-hidden=\"true\"><line x1=\"1\" y1=\"5\" x2=\"29\" "
         "y2=\"5\" stroke=\"" +
         std::string(st ? st->color : kMutedColor) + "\" stroke-width=\"" + (st ? "2.5" : "1.2") + "\"" + dash +
         "/></svg>";
}

std::string KpiTableHtml(const std::vector<Run>& runs, const std::vector<KpiColumn>& cols, const RunStyles& styles) {
  std::ostringstream os;
  os << "<table class=\"kpi\" id=\"kpi-table\">\n<thead>";
  // The group row: Table 3, response, supervisor, leak detection.
  // One scenario: its name is in the heading, not in every row.
  bool one_scenario = true;
  for (const auto& r : runs) one_scenario = one_scenario && r.scenario == runs.front().scenario;
  os << "<tr><th colspan=\"" << (one_scenario ? 1 : 2) << "\" class=\"group\"></th>";
  for (size_t c = 0; c < cols.size();) {
    size_t e = c;
    while (e < cols.size() && cols[e].group == cols[c].group) ++e;
    os << "<th colspan=\"" << (e - c) << "\" class=\"group\">" << HtmlEscape(cols[c].group) << "</th>";
    c = e;
  }
  os << "</tr>\n<tr>" << (one_scenario ? "" : "<th class=\"name\">scenario</th>") << "<th class=\"name\">policy</th>";
  for (const auto& c : cols) os << "<th>" << HtmlEscape(c.header) << "</th>";
  os << "</tr></thead>\n<tbody>\n";
  for (const auto& r : runs) {
    const auto st = styles.find(&r);
    os << "<tr class=\"run\">";
    if (!one_scenario) os << "<td class=\"name\">" << HtmlEscape(r.scenario) << "</td>";
    os << "<td class=\"name\">" << Swatch(st == styles.end() ? std::nullopt : st->second) << HtmlEscape(r.policy)
       << "</td>";
    for (const auto& c : cols) {
      bool best = false;
      const auto v = c.value(r);
      // Only finite values compete: a NaN is never "best" (every comparison
      // with it is false), nor is -Infinity.
      if (c.lower_is_better && v && std::isfinite(*v) && runs.size() > 1) {
        best = true;
        for (const auto& o : runs)
          if (o.scenario == r.scenario) {
            const auto w = c.value(o);
            if (w && std::isfinite(*w) && *w < *v) best = false;
          }
      }
      os << (best ? "<td class=\"best\">" : "<td>") << HtmlEscape(CellText(c, r)) << "</td>";
    }
    os << "</tr>\n";
  }
  os << "</tbody>\n</table>\n";
  return os.str();
}

/// The KPI table as a standalone SVG (text on a grid).
std::string KpiTableSvg(const std::vector<Run>& runs, const std::vector<KpiColumn>& cols) {
  std::vector<std::vector<std::string>> grid;
  std::vector<std::string> head{"scenario", "policy"};
  for (const auto& c : cols) head.push_back(c.header);
  grid.push_back(head);
  for (const auto& r : runs) {
    std::vector<std::string> row{r.scenario, r.policy};
    for (const auto& c : cols) row.push_back(CellText(c, r));
    grid.push_back(row);
  }
  auto chars = [](const std::string& s) {
    size_t n = 0;
    for (unsigned char ch : s) n += (ch & 0xC0) != 0x80;
    return n;
  };
  std::vector<double> width(head.size(), 0.0);
  for (const auto& row : grid)
    for (size_t i = 0; i < row.size(); ++i) width[i] = std::max(width[i], 7.4 * static_cast<double>(chars(row[i])) + 18);
  const double row_h = 24, total_w = [&] {
    double w = 0;
    for (double x : width) w += x;
    return w;
  }();
  const double total_h = row_h * static_cast<double>(grid.size()) + 8;
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 "
     << Num(total_w + 8) << ' ' << Num(total_h) << "\" width=\"" << Num(total_w + 8) << "\" height=\"" << Num(total_h)
     << "\" font-family=\"sans-serif\" font-size=\"12.5\">\n<title>KPIs (Table 3)</title>\n"
     << "<rect x=\"0\" y=\"0\" width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  for (size_t r = 0; r < grid.size(); ++r) {
    const double y = 4 + row_h * static_cast<double>(r);
    if (r == 0) os << "<rect x=\"4\" y=\"" << Num(y) << "\" width=\"" << Num(total_w) << "\" height=\"" << row_h
                   << "\" fill=\"#e8eef6\"/>\n";
    else if (r % 2 == 0)
      os << "<rect x=\"4\" y=\"" << Num(y) << "\" width=\"" << Num(total_w) << "\" height=\"" << row_h
         << "\" fill=\"#f6f6f6\"/>\n";
    double x = 4;
    for (size_t c = 0; c < grid[r].size(); ++c) {
      const bool left = c < 2;
      os << "<text x=\"" << Num(left ? x + 8 : x + width[c] - 8) << "\" y=\"" << Num(y + 16.5) << "\""
         << (left ? "" : " text-anchor=\"end\"") << (r == 0 ? " font-weight=\"bold\"" : "") << ">"
         << HtmlEscape(grid[r][c]) << "</text>\n";
      x += width[c];
    }
  }
  os << "<line x1=\"4\" y1=\"" << Num(4 + row_h) << "\" x2=\"" << Num(4 + total_w) << "\" y2=\"" << Num(4 + row_h)
     << "\" stroke=\"#444444\"/>\n</svg>\n";
  return os.str();
}

// ---------------------------------------------------------------- the report's stages

/// The runs a report draws: a comparison's (summary.json lists them) or a
/// run folder's one.
struct ReportRuns {
  std::vector<Run> runs;
  bool comparison{false};
};

/// What DIR holds, loaded: a comparison's runs (each named by summary.json
/// and found in DIR/<scenario>/<policy folder>) or a run folder's run.
/// @throws std::runtime_error naming the missing or unreadable file.
ReportRuns LoadReportRuns(const fs::path& dir) {
  ReportRuns loaded;
  if (fs::is_regular_file(dir / "summary.json")) {
    loaded.comparison = true;
    const ordered_json list = ReadJson(dir / "summary.json");
    if (!list.is_array() || list.empty())
      throw std::runtime_error("report: " + (dir / "summary.json").string() + " is not a non-empty list of runs");
    for (const auto& e : list) {
      const std::string sc = e.value("scenario", std::string()), po = e.value("policy", std::string());
      if (sc.empty() || po.empty())
        throw std::runtime_error("report: an entry of " + (dir / "summary.json").string() +
                                 " lacks its scenario or policy");
      Run r = LoadRun(dir / sc / PolicyFolder(po), "listed in " + (dir / "summary.json").string());
      r.slug = Slug(sc) + "_" + Slug(PolicyFolder(po));
      loaded.runs.push_back(std::move(r));
    }
  } else if (fs::is_regular_file(dir / "kpis.json")) {
    loaded.runs.push_back(LoadRun(dir, "a run folder holds kpis.json, timeseries.csv and events.csv"));
    loaded.runs.back().slug = "";
  } else if (!fs::is_directory(dir)) {
    throw std::runtime_error("report: " + dir.string() + " is not a folder");
  } else {
    throw std::runtime_error("report: " + (dir / "summary.json").string() + " and " + (dir / "kpis.json").string() +
                             " are both missing (expected a comparison or a run folder)");
  }
  return loaded;
}

/// The runs by scenario, scenarios in first-seen order, and the tuners over
/// all runs in first-seen order (the timeline's colours follow them).
struct RunIndex {
  std::vector<std::string> scenarios;
  std::map<std::string, std::vector<const Run*>> by_scenario;
  std::vector<std::string> tuners;
};

/// Indexes `runs` (which must outlive the index); notes the scenarios whose
/// runs differ in length.
RunIndex IndexRuns(const std::vector<Run>& runs, std::vector<std::string>& notes) {
  RunIndex index;
  for (const auto& r : runs) {
    if (!index.by_scenario.count(r.scenario)) index.scenarios.push_back(r.scenario);
    index.by_scenario[r.scenario].push_back(&r);
    for (const auto& id : r.tuners)
      if (std::find(index.tuners.begin(), index.tuners.end(), id) == index.tuners.end()) index.tuners.push_back(id);
  }
  for (const auto& [sc, rs] : index.by_scenario)
    for (const Run* r : rs)
      if (r->ts.N("t_s").size() != rs.front()->ts.N("t_s").size())
        AddNote(notes, "runs of " + sc + " have different lengths; each is drawn over its own time axis");
  return index;
}

/// The policy name without a variant's "@LABEL" (compare --policy-file).
std::string BasePolicy(const std::string& policy) { return policy.substr(0, policy.find('@')); }

/// Which runs of each scenario are drawn in colour (ReportOptions::highlight)
/// and in which style, with one line per scenario for ReportResult.
/// @throws std::runtime_error for a highlighted name no run has.
RunStyles ChooseStyles(const RunIndex& index, const std::vector<std::string>& highlight,
                       std::vector<std::string>& described) {
  RunStyles styles;
  const bool all = highlight.size() == 1 && highlight[0] == "all";
  for (const auto& name : highlight) {
    if (all) break;
    bool found = false;
    for (const auto& [sc, rs] : index.by_scenario)
      for (const Run* r : rs) found = found || r->policy == name;
    if (!found) {
      std::string known;
      for (const auto& sc : index.scenarios)
        for (const Run* r : index.by_scenario.at(sc))
          if (known.find("'" + r->policy + "'") == std::string::npos)
            known += (known.empty() ? "'" : ", '") + r->policy + "'";
      throw std::runtime_error("report: --highlight: no run has the policy '" + name + "' (the runs': " + known + ")");
    }
  }
  for (const auto& sc : index.scenarios) {
    const std::vector<const Run*>& rs = index.by_scenario.at(sc);
    std::vector<char> on(rs.size(), 0);
    if (all || (highlight.empty() && rs.size() <= kDefaultHighlights)) {
      on.assign(rs.size(), 1);
    } else if (!highlight.empty()) {
      for (size_t i = 0; i < rs.size(); ++i)
        on[i] = std::find(highlight.begin(), highlight.end(), rs[i]->policy) != highlight.end();
    } else {
      // The default: the recommendation, the baseline, then by IAE.
      auto iae = [&](size_t i) {
        const auto v = rs[i]->kpis.contains("iae_c_s") ? formats::DoubleFromJson(rs[i]->kpis["iae_c_s"]) : std::nullopt;
        return v && std::isfinite(*v) ? *v : std::numeric_limits<double>::infinity();
      };
      std::vector<size_t> order(rs.size());
      for (size_t i = 0; i < rs.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return iae(a) < iae(b); });
      for (size_t i = 0; i < rs.size(); ++i)
        for (const char* rec : kRecommendedPolicies) on[i] = on[i] || BasePolicy(rs[i]->policy) == rec;
      for (size_t i : order)
        if (rs[i]->policy.starts_with("fixed:")) {
          on[i] = 1;
          break;
        }
      size_t count = static_cast<size_t>(std::count(on.begin(), on.end(), 1));
      for (size_t i : order)
        if (count < kDefaultHighlights && !on[i]) on[i] = 1, ++count;
    }
    std::string line = sc + ":";
    size_t k = 0;
    for (size_t i = 0; i < rs.size(); ++i) {
      if (on[i]) {
        styles[rs[i]] = PolicyStyle(k++);
        line += (k == 1 ? " " : ", ") + rs[i]->policy;
      } else {
        styles[rs[i]] = std::nullopt;
      }
    }
    if (k == 0) line += " none";
    described.push_back(line);
  }
  return styles;
}

/// The figures of the page, in page order, with the one gnuplot script that
/// draws them all, and where each is shown.
struct FigureSet {
  explicit FigureSet(size_t max_points) : script(max_points) {}
  Script script;
  std::vector<Figure> figures;
  std::map<std::string, std::vector<size_t>> scenario_figs;  ///< scenario -> figure indices
  std::map<const Run*, std::vector<size_t>> run_figs;        ///< run -> figure indices
  std::map<std::string, std::string> events_html;  ///< scenario -> its events table, where no timeline shows it
};

/// Appends `f` to the set and its index to `shown_in` (a scenario's or a run's list).
void AddFigure(FigureSet& set, std::vector<size_t>& shown_in, const Figure& f) {
  shown_in.push_back(set.figures.size());
  set.figures.push_back(f);
}

/// A figure's id: its kind, then the scenario's or the run's suffix if any.
std::string FigureId(const std::string& kind, const std::string& suffix) {
  return suffix.empty() ? kind : kind + "_" + suffix;
}

/// A scenario's events, numbered over its runs for the timeline's markers
/// and the table: per run its events' numbers; the table (the first 200).
struct EventsTable {
  std::vector<std::vector<int>> numbers;
  std::string html;
};

EventsTable EventsTableOf(const std::vector<const Run*>& rs) {
  EventsTable table;
  std::ostringstream et;
  int num = 0;
  size_t shown = 0;
  for (const Run* r : rs) {
    table.numbers.emplace_back(r->events.size(), 0);
    for (size_t e = 0; e < r->events.size(); ++e) {
      table.numbers.back()[e] = ++num;
      if (++shown > 200) continue;
      const auto& ev = r->events[e];
      et << "<tr><td class=\"num\">" << num << "</td><td class=\"num\">" << Fixed(ev.t_s, 0) << "</td><td>"
         << HtmlEscape(r->policy) << "</td><td>" << HtmlEscape(ev.kind) << "</td><td>" << HtmlEscape(ev.from)
         << " → " << HtmlEscape(ev.to) << "</td><td>" << HtmlEscape(ev.reason) << "</td><td><code>"
         << HtmlEscape(ev.evidence) << "</code></td></tr>\n";
    }
  }
  if (num == 0) {
    table.html = "<p class=\"events-none\">No switches, fallbacks or alarms were logged (events.csv is empty).</p>";
  } else {
    // A comparison logs hundreds of events (8000 px of table for 22
    // policies): past a screenful they are folded away like the runs' figures.
    table.html = "<details class=\"events\"" + std::string(num <= 12 ? " open" : "") + "><summary>" +
                 std::to_string(num) + (num == 1 ? " event" : " events") +
                 " of events.csv, numbered as on the timeline</summary>\n"
                 "<div class=\"scroll\"><table class=\"events\"><thead><tr><th>#</th><th>t [s]</th><th>policy</th>"
                 "<th>kind</th><th>from → to</th><th>reason</th><th>evidence</th></tr></thead><tbody>\n" +
                 et.str() + "</tbody></table></div>";
    if (shown > 200)
      table.html += "<p>" + std::to_string(shown - 200) + " more events are in the runs' events.csv.</p>";
    table.html += "</details>";
  }
  return table;
}

/// One run's own figures into `partial`: the gains of every tuner and the
/// leak estimate, each skipped with a note if the run did not log it.
void DrawRunFigures(FigureSet& set, const Run& r, const fs::path& partial, std::vector<std::string>& notes) {
  if (!r.tuners.empty()) {
    Figure f{"gains", FigureId("gains", r.slug), "Gains — " + r.scenario + " / " + r.policy, "", "", ""};
    f.caption = "Kp, Ki and Kff proposed by every tuner (" + HtmlEscape([&] {
      std::string s;
      for (const auto& id : r.tuners) s += (s.empty() ? "" : ", ") + id;
      return s;
    }()) + ") in shadow mode; the line is thick while that tuner is active (gaps: proposal invalid). "
           "A logarithmic axis is used when the gains span more than a factor of 8; the paper's Fig. 8.";
    GainsFigure(set.script, r, partial / (f.id + ".svg"));
    AddFigure(set, set.run_figs[&r], f);
  } else {
    AddNote(notes, "gains figure skipped: timeseries.csv has no <tuner>_kp columns");
  }
  if (!r.est.f_hat.empty()) {
    Figure f{"leak", FigureId("leak", r.slug), "Leak estimate — " + r.scenario + " / " + r.policy, "", "", ""};
    f.caption = "True leak f against the estimate f_hat with its ±2σ band (clipped to the axis); dashed orange lines "
                "mark alarms; "
                "below, the residual and the detector statistic against its threshold, as logged.";
    LeakFigure(set.script, r, partial / (f.id + ".svg"), notes);
    AddFigure(set, set.run_figs[&r], f);
    if (r.est.statistic.empty() && r.est.test_ratio.empty())
      AddNote(notes, "leak figure: no detector statistic column (statistic/cusum/test_ratio), panel skipped");
  } else {
    AddNote(notes,
            "leak-estimate figure skipped: timeseries.csv has no f_hat_kg_s column (no estimator outputs logged)");
  }
}

/// A scenario's figures into `partial`: its runs' outlet temperature and
/// valve command overlaid, the active-tuner timeline with the events table
/// (without an "active" column, the table alone), then each run's own.
/// `suffix` tells its figures from another scenario's.
void DrawScenarioFigures(FigureSet& set, const std::string& sc, const std::vector<const Run*>& rs,
                         const RunStyles& styles, const std::string& suffix, const std::vector<std::string>& tuners,
                         const fs::path& partial, std::vector<std::string>& notes) {
  const size_t muted = rs.size() - Highlighted(rs, styles).size();
  const std::string grey = muted == 0 ? "" : "; " + std::to_string(muted) + " of the " + std::to_string(rs.size()) +
                                                 " policies thin and grey (not highlighted: --highlight)";
  const std::string policies = rs.size() == 1 ? "the policy " + rs.front()->policy : "each policy";
  {
    Figure f{"temperature", FigureId("temperature", suffix), "Outlet temperature — " + sc, "", "", ""};
    f.caption = "Outlet temperature y (true, the KPIs are computed on it) under " + HtmlEscape(policies) +
                ", the setpoint r (dashed) and its ±1 °C band" + grey +
                (muted ? "; both y axes follow the coloured runs (a grey one beyond them is clipped)" : "") +
                ". The paper's Fig. 6.";
    TemperatureFigure(set.script, rs, styles, partial / (f.id + ".svg"));
    AddFigure(set, set.scenario_figs[sc], f);
  }
  {
    Figure f{"valve", FigureId("valve", suffix), "Valve command — " + sc, "", "", ""};
    f.caption = "Spray valve command u_cmd under " + HtmlEscape(policies) +
                ", with the true (unmeasured) leak flow f dashed" + grey + "; the paper's Fig. 7.";
    ValveFigure(set.script, rs, styles, partial / (f.id + ".svg"));
    AddFigure(set, set.scenario_figs[sc], f);
  }
  const EventsTable events = EventsTableOf(rs);
  bool has_active = true;
  for (const Run* r : rs) has_active = has_active && !r->ts.active.empty();
  if (has_active) {
    Figure f{"timeline", FigureId("timeline", suffix), "Active tuner — " + sc, "", "", events.html};
    f.caption = "The active tuner of " + HtmlEscape(policies) +
                " over time (colour), with the supervisor's logged events as markers, numbered as in the table "
                "below (time, from → to, reason and evidence from events.csv).";
    TimelineFigure(set.script, rs, tuners, partial / (f.id + ".svg"), events.numbers);
    AddFigure(set, set.scenario_figs[sc], f);
  } else {
    AddNote(notes, "timeline skipped for " + sc + ": timeseries.csv has no 'active' column");
    set.events_html[sc] = events.html;
  }
  // Folded away when the scenario has more than one run (ReportPage).
  const size_t full = set.script.max_points();
  if (rs.size() > 1) set.script.set_max_points(SecondaryPoints(full));
  for (const Run* r : rs) DrawRunFigures(set, *r, partial, notes);
  set.script.set_max_points(full);
}

/// Every figure's gnuplot commands, scenario by scenario, into one script
/// whose files go to a fresh `partial` folder (committed only when the whole
/// report is written).
FigureSet DrawFigures(const ReportRuns& loaded, const RunIndex& index, const RunStyles& styles,
                      const fs::path& partial, size_t max_points, std::vector<std::string>& notes) {
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial);
  FigureSet set(max_points);
  for (const auto& sc : index.scenarios)
    DrawScenarioFigures(set, sc, index.by_scenario.at(sc), styles, loaded.comparison ? Slug(sc) : "", index.tuners,
                        partial, notes);
  return set;
}

/// The KPI table's columns (the page shows it as HTML), with notes on the
/// columns no run provides, and its SVG into `partial` beside the figures.
std::vector<KpiColumn> WriteKpiTable(const std::vector<Run>& runs, const fs::path& partial,
                                     std::vector<std::string>& notes) {
  std::vector<KpiColumn> cols = KpiColumns(runs);
  bool any_fault = false, any_switch = false;
  for (const auto& r : runs) {
    any_fault = any_fault || r.kpis.contains("fault");
    any_switch = any_switch || r.kpis.contains("switch_count");
  }
  if (!any_fault) AddNote(notes, "KPI table: no 'fault' object in kpis.json, so no fault-detection columns");
  if (!any_switch) AddNote(notes, "KPI table: no switch_count in kpis.json");
  supervisor::WriteFileAtomically(partial / "kpi_table.svg", KpiTableSvg(runs, cols));
  return cols;
}

/// The leak onsets of the scenarios (kpis.json fault.onset_s), which the
/// table leaves out since every row of a scenario has the same.
std::string OnsetNote(const std::vector<Run>& runs) {
  std::map<std::string, double> onset;
  std::vector<std::string> order;
  for (const auto& r : runs) {
    const auto v = JsonNumber(r.kpis.value("fault", ordered_json()), "onset_s");
    if (v && std::isfinite(*v) && !onset.count(r.scenario)) onset[r.scenario] = *v, order.push_back(r.scenario);
  }
  if (order.empty()) return {};
  std::string out = "Leak onset: ";
  for (size_t i = 0; i < order.size(); ++i)
    out += (i ? ", " : "") + HtmlEscape(order[i]) + " t = " + Fixed(onset[order[i]], 0) + " s";
  return out + ". ";
}

/// The page: what was drawn from where, the contents, the notes, the KPI
/// table, then per scenario its figures (and events table) and its runs'.
std::string ReportPage(const fs::path& dir, const ReportRuns& loaded, const RunIndex& index, const RunStyles& styles,
                       const FigureSet& set, const std::vector<KpiColumn>& cols, const std::vector<std::string>& notes) {
  const std::vector<Run>& runs = loaded.runs;
  std::ostringstream h;
  const std::string title = loaded.comparison ? "hrsg comparison report" : "hrsg run report — " +
                                                                              runs.front().scenario + " / " +
                                                                              runs.front().policy;
  h << PageStart(title);
  h << "<p class=\"meta\">Folder <code>" << HtmlEscape(fs::absolute(dir).lexically_normal().string())
    << "</code> · " << runs.size() << (runs.size() == 1 ? " run" : " runs") << " · scenarios: ";
  for (size_t i = 0; i < index.scenarios.size(); ++i) h << (i ? ", " : "") << HtmlEscape(index.scenarios[i]);
  h << " · tuners: ";
  for (size_t i = 0; i < index.tuners.size(); ++i) h << (i ? ", " : "") << HtmlEscape(index.tuners[i]);
  if (index.tuners.empty()) h << "none";
  h << ". Every figure is also a standalone SVG in <code>figures/</code>.</p>\n";
  h << "<nav><b>Contents</b><ul>\n<li><a href=\"#fig-kpi_table\">KPI table (Table 3)</a></li>\n";
  for (const auto& sc : index.scenarios) {
    for (size_t i : set.scenario_figs.at(sc))
      h << "<li><a href=\"#fig-" << set.figures[i].id << "\">" << HtmlEscape(set.figures[i].title) << "</a></li>\n";
    std::string run_links;
    for (const Run* r : index.by_scenario.at(sc))
      if (const auto it = set.run_figs.find(r); it != set.run_figs.end() && !it->second.empty())
        run_links += std::string(run_links.empty() ? "" : " · ") + "<a href=\"#run-" +
                     HtmlEscape(r->slug.empty() ? "run" : r->slug) + "\">" + HtmlEscape(r->policy) + "</a>";
    if (!run_links.empty()) h << "<li>Runs of " << HtmlEscape(sc) << ": " << run_links << "</li>\n";
  }
  h << "</ul></nav>\n";
  if (!notes.empty()) {
    h << "<div class=\"notes\" id=\"notes\"><b>Not shown</b> (absent from the run files):<ul>\n";
    for (const auto& n : notes) h << "<li>" << HtmlEscape(n) << "</li>\n";
    h << "</ul></div>\n";
  }
  h << "<h2>Key performance indicators" << (index.scenarios.size() == 1 ? " — " + HtmlEscape(index.scenarios[0]) : "")
    << "</h2>\n<figure class=\"report-figure\" id=\"fig-kpi_table\" "
       "data-figure=\"kpi_table\">\n<div class=\"scroll\">"
    << KpiTableHtml(runs, cols, styles)
    << "</div>\n<figcaption>The paper's Table 3 (IAE, maximum overshoot MO, settling time Ts into ±1 °C, "
       "control-effort variance CEV), computed from the KPI start time of each scenario, plus the columns the "
       "runs provide (undershoot, switches, each tuner's share of the run, leak detection: delay from the onset, "
       "f̂ with its σ at the end). Bold: best of the scenario. The line beside a policy is its style in the "
       "figures (grey: not highlighted). Every KPI under its kpis.json key: summary.csv, docs/outputs.md. "
    << OnsetNote(runs) << "<a href=\"figures/kpi_table.svg\">SVG</a></figcaption>\n</figure>\n";
  for (const auto& sc : index.scenarios) {
    h << "<h2>Scenario " << HtmlEscape(sc) << "</h2>\n";
    for (size_t i : set.scenario_figs.at(sc)) h << FigureHtml(set.figures[i]);
    if (const auto it = set.events_html.find(sc); it != set.events_html.end()) h << it->second << "\n";
    // Each run's own figures are folded away: with 20 runs they are 40
    // figures, which the reader opens one run at a time (a comparison of
    // one run shows them open).
    const bool fold = index.by_scenario.at(sc).size() > 1;
    for (const Run* r : index.by_scenario.at(sc)) {
      const auto it = set.run_figs.find(r);
      if (it == set.run_figs.end() || it->second.empty()) continue;
      std::string kinds;
      for (size_t i : it->second) kinds += (kinds.empty() ? "" : " and ") + set.figures[i].kind;
      h << "<details class=\"run-figures\" id=\"run-" << HtmlEscape(r->slug.empty() ? "run" : r->slug) << "\""
        << (fold ? "" : " open") << "><summary><h3>Run " << HtmlEscape(r->policy) << "</h3> <span>("
        << HtmlEscape(kinds) << ")</span></summary>\n";
      for (size_t i : it->second) h << FigureHtml(set.figures[i]);
      h << "</details>\n";
    }
  }
  h << "<p class=\"meta\">Written by <code>hrsg report</code> (docs/report.md) from kpis.json, timeseries.csv and "
       "events.csv; figures rendered by gnuplot.</p>\n</main>\n</body>\n</html>\n";
  return h.str();
}

}  // namespace

ReportResult WriteReport(const fs::path& dir, const ReportOptions& options) {
  if (const std::string e = options.Validate(); !e.empty()) throw std::invalid_argument("report options: " + e);
  const fs::path html_path = dir / "report.html";
  std::error_code ec;
  fs::remove(html_path, ec);  // a failed report leaves none
  if (fs::is_regular_file(dir / "sweep.json")) return WriteSweepReport(dir, options);
  const ReportRuns loaded = LoadReportRuns(dir);
  const fs::path gnuplot = RequireGnuplot(options.gnuplot);

  ReportResult result;
  result.html = html_path;
  result.runs = static_cast<int>(loaded.runs.size());
  const RunIndex index = IndexRuns(loaded.runs, result.notes);
  const RunStyles styles = ChooseStyles(index, options.highlight, result.highlighted);
  // Figures, rendered by one gnuplot process into a partial folder; then the KPI table's SVG beside them.
  const fs::path partial = dir / "figures.partial";
  FigureSet set =
      DrawFigures(loaded, index, styles, partial, static_cast<size_t>(options.max_points_per_trace), result.notes);
  RenderFigures(gnuplot, set.script, partial, set.figures);
  const std::vector<KpiColumn> cols = WriteKpiTable(loaded.runs, partial, result.notes);
  const std::string page = ReportPage(dir, loaded, index, styles, set, cols, result.notes);

  // Commit: figures first, the page last (its presence marks a complete report).
  result.figures = CommitFigures(dir, partial, set.figures);
  result.figures.push_back(dir / "figures" / "kpi_table.svg");
  supervisor::WriteFileAtomically(html_path, page);
  return result;
}

const formats::OutputSpec& ReportOutputs() {
  static const formats::OutputSpec spec{.command = "report", .names = {"report.html", "figures"}};
  return spec;
}

}  // namespace hrsg::studies
