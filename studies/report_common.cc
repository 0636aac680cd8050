#include "studies/report_common.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "supervisor/run_log.h"

extern char** environ;

namespace hrsg::studies::report_detail {

// ---------------------------------------------------------------- text helpers

std::string HtmlEscape(std::string_view s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&#39;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string Gp(std::string_view s) {
  std::string o = "'";
  for (char c : s) {
    if (c == '\'') o += '\'';
    if (c == '\n' || c == '\r') c = ' ';
    o += c;
  }
  return o + "'";
}

std::string Num(double v, int digits) {
  if (!std::isfinite(v)) return "NaN";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "—";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string Slug(std::string_view s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '-') ? c : '_';
  return o;
}

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("report: cannot read " + p.string());
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

void ReplaceAll(std::string& s, std::string_view from, std::string_view to) {
  for (size_t pos = s.find(from); pos != std::string::npos; pos = s.find(from, pos + to.size()))
    s.replace(pos, from.size(), to);
}

// ---------------------------------------------------------------- CSV

void ParseCsv(const std::string& data, const std::function<void(const std::vector<std::string>&)>& row) {
  std::vector<std::string> cells;
  std::string cell;
  size_t i = 0;
  const size_t n = data.size();
  while (i < n) {
    cells.clear();
    while (true) {
      cell.clear();
      if (i < n && data[i] == '"') {
        ++i;
        while (i < n) {
          if (data[i] == '"') {
            if (i + 1 < n && data[i + 1] == '"') {
              cell += '"';
              i += 2;
            } else {
              ++i;
              break;
            }
          } else {
            cell += data[i++];
          }
        }
      }
      while (i < n && data[i] != ',' && data[i] != '\n' && data[i] != '\r') cell += data[i++];
      cells.push_back(cell);
      if (i < n && data[i] == ',') {
        ++i;
        continue;
      }
      if (i < n && data[i] == '\r') ++i;
      if (i < n && data[i] == '\n') ++i;
      break;
    }
    if (!(cells.size() == 1 && cells[0].empty())) row(cells);
  }
}

double ParseNumber(const std::string& s) {
  if (s.empty()) return kNaN;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return (end && *end == '\0') ? v : kNaN;
}

ordered_json ReadJson(const fs::path& p) {
  try {
    return ordered_json::parse(ReadText(p));
  } catch (const ordered_json::exception& e) {
    throw std::runtime_error("report: " + p.string() + " is not valid JSON: " + e.what());
  }
}

// ---------------------------------------------------------------- decimation

std::vector<long> Decimate(const std::vector<double>& x, const std::vector<const std::vector<double>*>& ys,
                           size_t max_points) {
  const size_t n = x.size();
  std::vector<char> bad(n, 0);
  for (size_t i = 0; i < n; ++i) {
    bad[i] = !std::isfinite(x[i]);
    for (const auto* y : ys) bad[i] = bad[i] || !std::isfinite((*y)[i]);
  }
  std::vector<char> keep(n, 0);
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
  for (size_t i = 0; i < n; ++i)
    if (!bad[i]) x0 = std::min(x0, x[i]), x1 = std::max(x1, x[i]);
  if (!(x1 > x0)) {
    for (size_t i = 0; i < n; ++i) keep[i] = !bad[i];
  }
  for (const auto* yp : ys) {
    if (!(x1 > x0)) break;
    const auto& y = *yp;
    // Constant runs collapse to their ends; segment ends always stay.
    std::vector<size_t> pts;
    for (size_t i = 0; i < n; ++i) {
      if (bad[i]) continue;
      const bool first = i == 0 || bad[i - 1];
      const bool last = i + 1 == n || bad[i + 1];
      if (first || last || !(y[i] == y[i - 1] && y[i] == y[i + 1])) pts.push_back(i);
    }
    if (pts.size() <= max_points) {
      for (size_t i : pts) keep[i] = 1;
      continue;
    }
    const double buckets = static_cast<double>(std::max<size_t>(max_points / 2, 1));
    long cur = -1;
    size_t lo = 0, hi = 0;
    auto flush = [&] {
      if (cur >= 0) keep[lo] = keep[hi] = 1;
    };
    for (size_t k = 0; k < pts.size(); ++k) {
      const size_t i = pts[k];
      const bool end = k == 0 || k + 1 == pts.size() || bad[i - 1] || (i + 1 < n && bad[i + 1]);
      if (end) keep[i] = 1;
      const long b = static_cast<long>(std::min(buckets - 1, std::floor((x[i] - x0) / (x1 - x0) * buckets)));
      if (b != cur) {
        flush();
        cur = b;
        lo = hi = i;
      } else {
        if (y[i] < y[lo]) lo = i;
        if (y[i] > y[hi]) hi = i;
      }
    }
    flush();
  }
  std::vector<long> out;
  long prev = -1;
  for (size_t i = 0; i < n; ++i) {
    if (!keep[i] || bad[i]) continue;
    if (prev >= 0) {
      bool gap = false;
      for (long j = prev + 1; j < static_cast<long>(i) && !gap; ++j) gap = bad[static_cast<size_t>(j)];
      if (gap) out.push_back(-1);
    }
    out.push_back(static_cast<long>(i));
    prev = static_cast<long>(i);
  }
  return out;
}

// ---------------------------------------------------------------- colours

namespace {
// Tableau 10, then its light tints and two dark ones: 22 colours, one per
// policy of `--policies all` (six tuners since issue 19).
const char* const kPolicyColors[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                                     "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8", "#ffbb78",
                                     "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#c7c7c7",
                                     "#dbdb8d", "#9edae5", "#393b79", "#637939"};
}  // namespace

std::string PolicyColor(size_t i) { return kPolicyColors[i % std::size(kPolicyColors)]; }

namespace {
// Okabe & Ito (2008), "Color Universal Design": distinguishable under the
// common colour-vision deficiencies. Their yellow (#f0e442) is left out (it
// nearly vanishes on white) and their black too (the setpoint and the true
// leak are drawn black). Blue and vermillion first: the pair that differs
// most for every deficiency.
const char* const kPolicyBaseColors[] = {"#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9"};
// Solid, dashed, dotted, dash-dot [gnuplot dash segments, in line widths]:
// four patterns still told apart at the 1.3-2 px widths of the figures.
const char* const kPolicyDashes[] = {"1", "(9,4)", "(2,3)", "(10,3,2,3)"};
}  // namespace

size_t PolicyStyleCount() { return std::size(kPolicyBaseColors) * std::size(kPolicyDashes); }

LineStyle PolicyStyle(size_t i) {
  const size_t nc = std::size(kPolicyBaseColors), nd = std::size(kPolicyDashes);
  return {kPolicyBaseColors[i % nc], kPolicyDashes[(i / nc) % nd]};
}

std::string SvgRgb(const std::string& hex) {
  char buf[32];
  const long v = std::strtol(hex.c_str() + 1, nullptr, 16);
  std::snprintf(buf, sizeof buf, "rgb(%3ld, %3ld, %3ld)", (v >> 16) & 255, (v >> 8) & 255, v & 255);
  return buf;
}

// ---------------------------------------------------------------- gnuplot process

std::optional<fs::path> FindProgram(const std::string& name) {
  if (name.find('/') != std::string::npos) {
    if (::access(name.c_str(), X_OK) == 0) return fs::path(name);
    return std::nullopt;
  }
  const char* path = std::getenv("PATH");
  std::string p = path ? path : "/usr/local/bin:/usr/bin:/bin";
  std::istringstream is(p);
  std::string d;
  while (std::getline(is, d, ':')) {
    if (d.empty()) d = ".";
    const fs::path c = fs::path(d) / name;
    if (::access(c.c_str(), X_OK) == 0 && fs::is_regular_file(c)) return c;
  }
  return std::nullopt;
}

void RunGnuplot(const fs::path& program, const fs::path& script, const fs::path& log) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
  const std::string prog = program.string(), scr = script.string();
  std::vector<char*> argv{const_cast<char*>(prog.c_str()), const_cast<char*>("-d"), const_cast<char*>(scr.c_str()),
                          nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, prog.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("report: cannot start " + prog + ": " + std::strerror(rc));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw std::runtime_error("report: waiting for gnuplot failed");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string msg = fs::exists(log) ? ReadText(log) : "";
    if (msg.size() > 2000) msg = "..." + msg.substr(msg.size() - 2000);
    throw std::runtime_error("report: gnuplot failed (" + prog + " " + scr + "):\n" + msg);
  }
}

std::string InlineSvg(std::string svg, const std::string& prefix, const std::string& title) {
  const size_t start = svg.find("<svg");
  if (start == std::string::npos) throw std::runtime_error("report: gnuplot wrote no <svg> element");
  svg.erase(0, start);
  ReplaceAll(svg, "id='", "id='" + prefix + "-");
  ReplaceAll(svg, "id=\"", "id=\"" + prefix + "-");
  ReplaceAll(svg, "href='#", "href='#" + prefix + "-");
  ReplaceAll(svg, "href=\"#", "href=\"#" + prefix + "-");
  ReplaceAll(svg, "url(#", "url(#" + prefix + "-");
  ReplaceAll(svg, "<title>Gnuplot</title>", "<title>" + HtmlEscape(title) + "</title>");
  svg.replace(0, 4, "<svg class=\"plot\" role=\"img\"");
  return svg;
}

fs::path RequireGnuplot(const std::string& name, const std::string& skip_flag) {
  const std::optional<fs::path> gnuplot = FindProgram(name);
  if (!gnuplot)
    throw std::runtime_error("report: gnuplot ('" + name +
                             "') not found on PATH; install the Debian package gnuplot-nox "
                             "(scripts/install-deps.sh), or pass " + skip_flag);
  return *gnuplot;
}

std::string StripEmptyGroups(const std::string& svg) {
  std::string out;
  out.reserve(svg.size());
  size_t i = 0;
  while (i < svg.size()) {
    const size_t g = svg.find("<g ", i);
    if (g == std::string::npos) break;
    const size_t close = svg.find('>', g);
    if (close == std::string::npos || svg[close - 1] == '/') {
      out.append(svg, i, (close == std::string::npos ? svg.size() : close + 1) - i);
      i = close == std::string::npos ? svg.size() : close + 1;
      continue;
    }
    size_t k = close + 1;
    while (k < svg.size() && (svg[k] == ' ' || svg[k] == '\t' || svg[k] == '\n' || svg[k] == '\r')) ++k;
    if (svg.compare(k, 4, "</g>") == 0) {
      out.append(svg, i, g - i);  // drop "<g ...> </g>" and the line break after it
      i = k + 4;
      if (i < svg.size() && svg[i] == '\n') ++i;
    } else {
      out.append(svg, i, close + 1 - i);
      i = close + 1;
    }
  }
  out.append(svg, i, std::string::npos);
  return out;
}

void RenderFigures(const fs::path& gnuplot, const Script& script, const fs::path& partial,
                   std::vector<Figure>& figures) {
  if (figures.empty()) return;
  std::error_code ec;
  const fs::path script_path = partial / "report.gp", log_path = partial / "gnuplot.log";
  supervisor::WriteFileAtomically(script_path, script.text());
  RunGnuplot(gnuplot, script_path, log_path);
  fs::remove(script_path, ec);
  fs::remove(log_path, ec);
  for (auto& f : figures) {
    const fs::path p = partial / (f.id + ".svg");
    if (!fs::is_regular_file(p) || fs::file_size(p) == 0)
      throw std::runtime_error("report: gnuplot did not write " + p.string());
    std::string svg = StripEmptyGroups(ReadText(p));
    ReplaceAll(svg, "<title>Gnuplot</title>", "<title>" + HtmlEscape(f.title) + "</title>");
    supervisor::WriteFileAtomically(p, svg);
    f.svg = InlineSvg(std::move(svg), "f-" + f.id, f.title);
  }
}

// ---------------------------------------------------------------- page

const char* const kCss = R"(
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:0;color:#222;background:#fafafa}
main{max-width:1220px;margin:0 auto;padding:18px 24px 60px}
h1{font-size:1.6em;margin:0.4em 0 0.2em}h2{margin-top:1.8em;border-bottom:2px solid #d0d7e2;padding-bottom:4px}
h3{margin-top:1.4em;color:#334}
.meta{color:#555;margin:0 0 0.8em}.meta code{background:#eef;padding:0 4px;border-radius:3px}
nav{background:#fff;border:1px solid #ddd;border-radius:6px;padding:8px 16px;margin:12px 0;font-size:0.92em}
nav ul{margin:4px 0;padding-left:20px;columns:2}
.notes{background:#fff8e1;border:1px solid #f0d58c;border-radius:6px;padding:8px 16px;margin:12px 0}
figure.report-figure{background:#fff;border:1px solid #ddd;border-radius:6px;margin:16px 0;padding:10px}
figure.report-figure svg.plot{width:100%;height:auto;display:block}
figcaption{font-size:0.92em;color:#444;margin-top:6px}figcaption a{color:#1f5fa8}
table{border-collapse:collapse;font-size:0.9em;background:#fff}
th,td{border:1px solid #d9d9d9;padding:4px 8px;text-align:right;white-space:nowrap}
th{background:#e8eef6}td:nth-child(-n+2),th:nth-child(-n+2){text-align:left}
table.kpi td,table.kpi th{text-align:right}table.kpi td.name,table.kpi th.name{text-align:left}
td.best{font-weight:bold;background:#e5f5e0}
table.sweep td:nth-child(2){text-align:right}table.sweep tr.baseline td{font-style:italic}
td.better{background:#e5f5e0}td.worse{background:#fde0dd}
.scroll{overflow-x:auto}
details.run-figures{margin:6px 0}details.run-figures>summary{cursor:pointer;padding:4px 0}
details.run-figures>summary h3{display:inline;margin:0;font-size:1.05em}details.run-figures>summary span{color:#666;font-size:0.9em}
details.events>summary{cursor:pointer;margin:6px 0;color:#334}
table.kpi th.group{text-align:center;background:#d8e2ef}table.kpi svg.swatch{vertical-align:middle;margin-right:6px}
table.events td{text-align:left;white-space:normal}table.events td.num{text-align:right}
table.events code{font-size:0.85em;word-break:break-all}
)";

std::string PageStart(const std::string& title) {
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
         "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>" +
         HtmlEscape(title) + "</title>\n<style>" + kCss + "</style>\n</head>\n<body>\n<main>\n<h1>" +
         HtmlEscape(title) + "</h1>\n";
}

std::string FigureHtml(const Figure& f) {
  std::string h = "<figure class=\"report-figure\" id=\"fig-" + f.id + "\" data-figure=\"" + f.kind + "\">\n" +
                  f.svg + "\n<figcaption>" + f.caption + " <a href=\"figures/" + f.id + ".svg\">SVG</a></figcaption>\n";
  if (!f.extra_html.empty()) h += f.extra_html + "\n";
  return h + "</figure>\n";
}

std::vector<fs::path> CommitFigures(const fs::path& dir, const fs::path& partial, const std::vector<Figure>& figures) {
  std::error_code ec;
  const fs::path fig_dir = dir / "figures";
  fs::remove_all(fig_dir, ec);
  fs::rename(partial, fig_dir);
  std::vector<fs::path> out;
  for (const auto& f : figures) out.push_back(fig_dir / (f.id + ".svg"));
  return out;
}

void AddNote(std::vector<std::string>& notes, const std::string& n) {
  if (std::find(notes.begin(), notes.end(), n) == notes.end()) notes.push_back(n);
}

}  // namespace hrsg::studies::report_detail
