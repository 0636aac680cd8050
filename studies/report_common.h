#pragma once
/// @file Internal to supervisor/: the pieces the run/comparison report
/// (report.cc) and the seed-sweep report (sweep_report.cc) share. Text and
/// CSV helpers, the gnuplot script builder with its trace decimation, the
/// gnuplot process, and the page's style sheet. Not part of the public API.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace hrsg::studies::report_detail {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------- text

std::string HtmlEscape(std::string_view s);
/// A gnuplot single-quoted string literal (the only escape is '' for ').
std::string Gp(std::string_view s);
/// %.{digits}g; "NaN" for a non-finite value (gnuplot reads it as missing).
std::string Num(double v, int digits = 7);
/// %.{decimals}f; an em dash for a non-finite value.
std::string Fixed(double v, int decimals);
/// A folder- and id-safe slug.
std::string Slug(std::string_view s);
/// @throws std::runtime_error naming the file if it cannot be read.
std::string ReadText(const fs::path& p);
void ReplaceAll(std::string& s, std::string_view from, std::string_view to);

// ---------------------------------------------------------------- files

/// RFC 4180 reader: calls `row` with the cells of every record.
void ParseCsv(const std::string& data, const std::function<void(const std::vector<std::string>&)>& row);
/// The whole cell as a number, else NaN (an empty cell too).
double ParseNumber(const std::string& s);
/// @throws std::runtime_error naming the file if it is not valid JSON.
ordered_json ReadJson(const fs::path& p);

// ---------------------------------------------------------------- gnuplot

/// Indices of the samples to draw, -1 where a line must break. Each series
/// keeps its constant-run ends and, if still too long, its min and max per
/// time bucket; the union is drawn. A row where x or any series is not finite
/// breaks the line.
std::vector<long> Decimate(const std::vector<double>& x, const std::vector<const std::vector<double>*>& ys,
                           size_t max_points);

/// The i-th policy's colour (a 22-colour cycle: one per policy of `--policies all`).
/// The seed sweep's and fdi-eval's dot figures use it; the report's line
/// figures use PolicyStyle.
std::string PolicyColor(size_t i);

/// A line series' style: colour and dash pattern together.
struct LineStyle {
  std::string color;  ///< "#rrggbb"
  std::string dash;   ///< gnuplot dash type: "1" (solid) or "(a,b,...)"
  bool operator==(const LineStyle&) const = default;
};

/// Distinct (colour, dash) styles before PolicyStyle repeats one:
/// kPolicyBaseColors x kPolicyDashes.
size_t PolicyStyleCount();
/// The i-th highlighted policy's style: the colour cycles first (colour is
/// the stronger cue, so the first six series differ in colour and are all
/// solid), then the dash; no pair repeats below PolicyStyleCount() (24).
/// Colours: Okabe & Ito's colour-blind-safe set without its yellow (too
/// faint on white) and its black (the setpoint's), docs/report.md.
LineStyle PolicyStyle(size_t i);
/// The style of the policies that are not highlighted: thin, light grey.
inline constexpr const char* kMutedColor = "#b8b8b8";
/// "#rrggbb" as gnuplot's SVG writes it in a stroke: "rgb(  0, 114, 178)".
std::string SvgRgb(const std::string& hex);

struct Figure {
  std::string kind;     ///< temperature, valve, gains, leak, timeline, kpi_table
  std::string id;       ///< HTML id and file stem
  std::string title;
  std::string caption;  ///< HTML
  std::string svg;      ///< filled after rendering
  std::string extra_html;  ///< shown under the figure (e.g. the events table)
};

class Script {
 public:
  explicit Script(size_t max_points) : max_points_(max_points) {}

  /// A datablock of the given columns at the decimated rows of `x` (breaks as blank lines).
  std::string Block(const std::vector<double>& x, const std::vector<std::vector<double>>& cols) {
    std::vector<const std::vector<double>*> ys;
    for (const auto& c : cols) ys.push_back(&c);
    const std::vector<long> idx = Decimate(x, ys, max_points_);
    const std::string name = "$d" + std::to_string(blocks_++);
    text_ += name + " << EOD\n";
    for (long i : idx) {
      if (i < 0) {
        text_ += "\n";
        continue;
      }
      text_ += Num(x[static_cast<size_t>(i)]);
      for (const auto& c : cols) text_ += ' ' + Num(c[static_cast<size_t>(i)]);
      text_ += '\n';
    }
    text_ += "EOD\n";
    return name;
  }
  /// A datablock of raw rows.
  std::string Rows(const std::vector<std::vector<std::string>>& rows) {
    const std::string name = "$d" + std::to_string(blocks_++);
    text_ += name + " << EOD\n";
    for (const auto& r : rows) {
      for (size_t i = 0; i < r.size(); ++i) text_ += (i ? " " : "") + r[i];
      text_ += '\n';
    }
    text_ += "EOD\n";
    return name;
  }
  void Begin(const fs::path& file, int width, int height) {
    text_ += "reset\nset terminal svg size " + std::to_string(width) + "," + std::to_string(height) +
             " dynamic noenhanced font 'sans-serif,13' linewidth 1 background rgb 'white'\n";
    text_ += "set output " + Gp(file.string()) + "\n";
    text_ += "set encoding utf8\nset grid back lc rgb '#dddddd' lw 1 dt 1\nset border 3 lc rgb '#444444'\n";
    text_ += "set tics nomirror out\nset key outside right top vertical Left reverse noautotitle\n";
    text_ += "set lmargin 12\nset rmargin 30\nset style fill solid 1.0 noborder\n";
  }
  void End() { text_ += "unset multiplot\nset output\n"; }
  Script& operator<<(const std::string& s) {
    text_ += s;
    return *this;
  }
  const std::string& text() const { return text_; }
  size_t max_points() const { return max_points_; }
  /// The bound of the blocks that follow (the report draws its folded and
  /// grey traces with fewer points than the rest).
  void set_max_points(size_t n) { max_points_ = n; }

 private:
  size_t max_points_;
  int blocks_{0};
  std::string text_;
};

/// `name` if it holds a '/' and is executable, else the first executable
/// `name` on PATH.
std::optional<fs::path> FindProgram(const std::string& name);
/// Runs `program -d script`, output to `log`. @throws std::runtime_error with
/// the log's tail if gnuplot fails.
void RunGnuplot(const fs::path& program, const fs::path& script, const fs::path& log);
/// `svg` without the empty groups gnuplot writes for every style change
/// (`<g ...>` and `</g>` with only blanks between): a third of a figure with
/// many panels, and nothing drawn.
std::string StripEmptyGroups(const std::string& svg);
/// gnuplot's SVG made fit for inlining: no prolog, ids prefixed (several
/// figures share one page), the figure's own title.
std::string InlineSvg(std::string svg, const std::string& prefix, const std::string& title);

/// The gnuplot to run: FindProgram(name). @throws std::runtime_error naming
/// the program, its Debian package and the command's flag that does without.
fs::path RequireGnuplot(const std::string& name, const std::string& skip_flag = "--no-report");
/// Runs `script` (its figures' files are in `partial`) with `gnuplot`, then
/// reads every figure's SVG back: titled, rewritten in place, and inlined
/// into Figure::svg. @throws std::runtime_error if gnuplot fails or leaves a
/// figure unwritten.
void RenderFigures(const fs::path& gnuplot, const Script& script, const fs::path& partial,
                   std::vector<Figure>& figures);

// ---------------------------------------------------------------- page

/// The pages' style sheet.
extern const char* const kCss;
/// The page up to and including its <h1>: head, inline style, title.
std::string PageStart(const std::string& title);
/// One figure element: the inline SVG, its caption with a link to the file,
/// and its extra HTML.
std::string FigureHtml(const Figure& f);
/// Moves `partial` to DIR/figures (replacing an older one) and returns the
/// paths of `figures` there. The page is to be written after this, last.
std::vector<fs::path> CommitFigures(const fs::path& dir, const fs::path& partial, const std::vector<Figure>& figures);
/// Appends `n` to `notes` unless it is already there.
void AddNote(std::vector<std::string>& notes, const std::string& n);

}  // namespace hrsg::studies::report_detail
