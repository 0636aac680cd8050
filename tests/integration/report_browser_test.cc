// The report of the paper comparison, rendered by a real browser (Debian's
// chromium, headless): `hrsg compare` writes report.html; chromium lays it
// out (--dump-dom of a copy with a probe script appended that measures every
// figure) and screenshots it (--screenshot of the report itself); every
// figure must be in the rendered DOM with a non-trivial size and drawn
// content, and its region of the decoded PNG must hold ink and colour.
// chromium missing is a failure, not a skip: CI installs it
// (scripts/install-deps.sh). The screenshot stays in the build folder
// (report_browser_test.png) for a human look.
//
// Issue 22 item 4, a legible page for many policies: the comparison runs every
// policy (--policies all), so the page's size bounds are checked where they
// matter (kMaxPageBytes, kMaxPageHeightPx, docs/report.md); each run's own
// figures are folded away (closed <details>); the highlighted policies' styles
// do not repeat, and their colours are in the screenshot's pixels of the
// temperature figure, beside the grey of the others.
#include <gtest/gtest.h>
#include <png.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/files.h"

#ifndef HRSG_CLI_PATH
#error "HRSG_CLI_PATH must name the hrsg executable (tests/integration/CMakeLists.txt)"
#endif
#ifndef HRSG_TEST_OUTPUT_DIR
#error "HRSG_TEST_OUTPUT_DIR must name a folder for the screenshot"
#endif

namespace {

namespace fs = std::filesystem;

/// The page of the paper scenario under --policies all (22 policies), at
/// most [bytes]: measured 3.96 MB (docs/report.md, "Size"; 12.4 MB before
/// issue 22), with a margin for a policy or a tuner more.
constexpr long kMaxPageBytes = 4'500'000;
/// Its height in chromium at 1400 px wide, at most [px]: measured
/// 5,257 (56,816 before issue 22); the same margin.
constexpr int kMaxPageHeightPx = 6'500;

using ::hrsg::test_support::Slurp;

std::string Quote(const std::string& s) { return "'" + s + "'"; }

int Shell(const std::string& cmd) {
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string FindChromium() {
  if (const char* env = std::getenv("HRSG_CHROMIUM")) return env;
  const char* path = std::getenv("PATH");
  std::istringstream is(path ? path : "/usr/bin:/bin");
  std::string d;
  while (std::getline(is, d, ':'))
    for (const char* name : {"chromium", "chromium-browser"})
      if (::access((fs::path(d) / name).c_str(), X_OK) == 0) return (fs::path(d) / name).string();
  return {};
}

/// Measures every figure once laid out: id, kind, page box, count of drawn
/// (non-empty bounding box) SVG shapes or table rows.
const char* kProbe = R"(<script>
(function () {
  var lines = [];
  document.querySelectorAll('figure.report-figure').forEach(function (f) {
    var r = f.getBoundingClientRect(), drawn = 0, svg = f.querySelector('svg.plot'), table = f.querySelector('table.kpi');
    var folded = f.closest('details:not([open])') ? 1 : 0;
    if (table) {
      drawn = table.querySelectorAll('tbody tr').length;
    } else if (svg) {
      var s = svg.getBoundingClientRect();
      svg.querySelectorAll('path, rect, text').forEach(function (e) {
        var b = e.getBBox();
        if (b.width > 0 || b.height > 0) drawn++;
      });
      if (s.width < 300 || s.height < 150) drawn = 0;
    }
    lines.push(['FIG', f.id, f.dataset.figure, Math.round(r.left + window.scrollX), Math.round(r.top + window.scrollY),
                Math.round(r.width), Math.round(r.height), drawn, folded].join(' '));
  });
  lines.push('PAGE ' + document.documentElement.scrollWidth + ' ' + document.documentElement.scrollHeight);
  var pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = 'PROBE-BEGIN\n' + lines.join('\n') + '\nPROBE-END';
  document.body.appendChild(pre);
})();
</script>)";

struct Box {
  std::string id, kind;
  int x, y, w, h, drawn;
  int folded{0};  ///< inside a closed <details>: not laid out
};

/// A highlighted policy as the KPI table's swatch shows it.
struct Swatch {
  std::string policy, color, dash;
};

/// The KPI table's policy cells with a coloured (highlighted) swatch: the
/// swatch's stroke and dash, then the policy's name up to "</td>".
std::vector<Swatch> HighlightedSwatches(const std::string& html) {
  std::vector<Swatch> out;
  const std::string open = "<svg class=\"swatch\"";
  for (size_t p = html.find(open); p != std::string::npos; p = html.find(open, p + 1)) {
    const size_t end = html.find("</svg>", p);
    const std::string svg = html.substr(p, end - p);
    if (svg.find("stroke-width=\"2.5\"") == std::string::npos) continue;  // grey: not highlighted
    auto attr = [&](const std::string& name) {
      const size_t a = svg.find(name + "=\"");
      if (a == std::string::npos) return std::string("none");
      const size_t b = a + name.size() + 2;
      return svg.substr(b, svg.find('"', b) - b);
    };
    const size_t name = end + 6;
    out.push_back({html.substr(name, html.find("</td>", name) - name), attr("stroke"), attr("stroke-dasharray")});
  }
  return out;
}

/// "#rrggbb" as gnuplot's SVG writes a stroke.
std::string SvgRgb(const std::string& hex) {
  const long v = std::strtol(hex.c_str() + 1, nullptr, 16);
  char buf[32];
  std::snprintf(buf, sizeof buf, "rgb(%3ld, %3ld, %3ld)", (v >> 16) & 255, (v >> 8) & 255, v & 255);
  return buf;
}

struct Rgba {
  unsigned w{0}, h{0};
  std::vector<unsigned char> px;
};

Rgba DecodePng(const fs::path& p) {
  Rgba img;
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, p.c_str())) return img;
  image.format = PNG_FORMAT_RGBA;
  img.px.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, img.px.data(), 0, nullptr)) {
    png_image_free(&image);
    return {};
  }
  img.w = image.width;
  img.h = image.height;
  return img;
}

/// Pixels in the box drawn in `hex` over white with at least half coverage:
/// p = 255 - a (255 - q) per channel for one a >= 0.5, within `tol`. Thin
/// antialiased lines (1.3 px) have few pixels of the pure colour.
long PixelsOf(const Rgba& img, const Box& b, const std::string& hex, double tol) {
  const long v = std::strtol(hex.c_str() + 1, nullptr, 16);
  const double q[3] = {static_cast<double>((v >> 16) & 255), static_cast<double>((v >> 8) & 255),
                       static_cast<double>(v & 255)};
  long n = 0;
  const int x1 = std::min<int>(b.x + b.w, static_cast<int>(img.w)), y1 = std::min<int>(b.y + b.h, static_cast<int>(img.h));
  for (int y = std::max(b.y, 0); y < y1; ++y)
    for (int x = std::max(b.x, 0); x < x1; ++x) {
      const unsigned char* p = &img.px[(static_cast<size_t>(y) * img.w + static_cast<size_t>(x)) * 4];
      double num = 0.0, den = 0.0;
      for (int c = 0; c < 3; ++c) num += (255.0 - p[c]) * (255.0 - q[c]), den += (255.0 - q[c]) * (255.0 - q[c]);
      const double a = den > 0.0 ? num / den : 0.0;
      if (a < 0.5 || a > 1.1) continue;
      double worst = 0.0;
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(p[c] - (255.0 - a * (255.0 - q[c]))));
      n += worst <= tol;
    }
  return n;
}

/// Share of pixels in the box that are not near-white, and of strongly
/// coloured ones (chroma > 60): ink, and more than black text on white.
std::pair<double, double> Ink(const Rgba& img, const Box& b) {
  long ink = 0, colour = 0, n = 0;
  const int x1 = std::min<int>(b.x + b.w, static_cast<int>(img.w)), y1 = std::min<int>(b.y + b.h, static_cast<int>(img.h));
  for (int y = std::max(b.y, 0); y < y1; ++y)
    for (int x = std::max(b.x, 0); x < x1; ++x) {
      const unsigned char* p = &img.px[(static_cast<size_t>(y) * img.w + static_cast<size_t>(x)) * 4];
      const int mx = std::max({p[0], p[1], p[2]}), mn = std::min({p[0], p[1], p[2]});
      ++n;
      if (mn < 235) ++ink;
      if (mx - mn > 60) ++colour;
    }
  return n == 0 ? std::make_pair(0.0, 0.0)
                : std::make_pair(static_cast<double>(ink) / static_cast<double>(n),
                                 static_cast<double>(colour) / static_cast<double>(n));
}

TEST(ReportBrowser, ChromiumRendersEveryFigureOfThePaperComparison) {
  const std::string chromium = FindChromium();
  ASSERT_FALSE(chromium.empty()) << "chromium not found on PATH: install the Debian package chromium "
                                    "(scripts/install-deps.sh); this test does not skip";
  const fs::path tmp = fs::temp_directory_path() / ("hrsg_report_browser_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  const fs::path out = tmp / "cmp";
  const fs::path paper = fs::path(HRSG_SOURCE_DIR) / "scenarios" / "paper_load_ramp_leak.toml";

  // `hrsg compare` writes the report at its end: every policy (22 since
  // issue 19), the many-policy page of issue 22 (about 90 s of runs on one core).
  ASSERT_EQ(Shell(Quote(HRSG_CLI_PATH) + " compare " + Quote(paper.string()) + " --policies all --out " +
                  Quote(out.string()) + " > " + Quote((tmp / "compare.log").string()) + " 2>&1"),
            0)
      << Slurp(tmp / "compare.log");
  const fs::path report = out / "report.html";
  ASSERT_TRUE(fs::exists(report)) << Slurp(tmp / "compare.log");
  const std::string html = Slurp(report);
  EXPECT_LE(static_cast<long>(fs::file_size(report)), kMaxPageBytes) << "the page's size in bytes";

  // The highlighted policies (the default): a few, each in a style of its own,
  // and the temperature figure's key draws each in its swatch's colour.
  const std::vector<Swatch> swatches = HighlightedSwatches(html);
  ASSERT_GE(swatches.size(), 2u);
  EXPECT_LE(swatches.size(), 6u) << "the default highlights at most six of the many";
  for (size_t i = 0; i < swatches.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      EXPECT_FALSE(swatches[i].color == swatches[j].color && swatches[i].dash == swatches[j].dash)
          << swatches[i].policy << " and " << swatches[j].policy << " share a style";
  const size_t temp_at = html.find("data-figure=\"temperature\"");
  ASSERT_NE(temp_at, std::string::npos);
  const std::string temp_svg = html.substr(temp_at, html.find("</figure>", temp_at) - temp_at);
  for (const auto& sw : swatches) {
    SCOPED_TRACE(sw.policy);
    const size_t key = temp_svg.find("<text>" + sw.policy + "</text>");
    ASSERT_NE(key, std::string::npos) << "a key entry of the temperature figure";
    const size_t stroke = temp_svg.find("<path stroke='", key);
    ASSERT_NE(stroke, std::string::npos);
    EXPECT_EQ(temp_svg.compare(stroke + 14, 18, SvgRgb(sw.color)), 0) << temp_svg.substr(stroke, 60);
  }
  size_t expected_figures = 0;
  for (size_t p = html.find("<figure class=\"report-figure\""); p != std::string::npos;
       p = html.find("<figure class=\"report-figure\"", p + 1))
    ++expected_figures;
  ASSERT_GE(expected_figures, 5u);
  size_t runs = 0;
  for (size_t p = html.find("<tr class=\"run\">"); p != std::string::npos; p = html.find("<tr class=\"run\">", p + 1))
    ++runs;
  ASSERT_GE(runs, 2u);

  const std::string flags =
      " --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update"
      " --disable-sync --no-first-run --disable-extensions --hide-scrollbars";
  auto chrome = [&](const std::string& args, const fs::path& stdout_file, const std::string& tag) {
    const fs::path profile = tmp / ("profile_" + tag);
    fs::create_directories(profile);
    return Shell("timeout 120 " + Quote(chromium) + flags + " --user-data-dir=" + Quote(profile.string()) + " " +
                 args + " > " + Quote(stdout_file.string()) + " 2> " + Quote((tmp / (tag + ".err")).string()));
  };

  // 1. Layout: a copy of the page with the probe, dumped after load.
  std::string probed = html;
  const size_t body_end = probed.rfind("</body>");
  ASSERT_NE(body_end, std::string::npos);
  probed.insert(body_end, kProbe);
  const fs::path probe_page = out / "report_probe.html";
  std::ofstream(probe_page, std::ios::binary) << probed;
  ASSERT_EQ(chrome("--window-size=1400,4000 --dump-dom " + Quote("file://" + probe_page.string()), tmp / "dom.html",
                   "dom"),
            0)
      << Slurp(tmp / "dom.err");
  const std::string dom = Slurp(tmp / "dom.html");
  // The last PROBE-BEGIN is the probe's output (the first is in its script).
  const size_t begin = dom.rfind("PROBE-BEGIN"), end = dom.find("PROBE-END", begin == std::string::npos ? 0 : begin);
  ASSERT_NE(begin, std::string::npos) << "the probe did not run; chromium said:\n" << Slurp(tmp / "dom.err");
  std::vector<Box> boxes;
  int page_w = 0, page_h = 0;
  std::istringstream lines(dom.substr(begin, end - begin));
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "FIG") {
      Box b;
      ls >> b.id >> b.kind >> b.x >> b.y >> b.w >> b.h >> b.drawn >> b.folded;
      boxes.push_back(b);
    } else if (tag == "PAGE") {
      ls >> page_w >> page_h;
    }
  }
  ASSERT_EQ(boxes.size(), expected_figures) << "every figure of report.html is in the rendered DOM";
  std::map<std::string, int> kinds, folded;
  for (const auto& b : boxes) {
    SCOPED_TRACE(b.id);
    ++kinds[b.kind];
    if (b.folded) {
      ++folded[b.kind];
      continue;  // not laid out until opened
    }
    EXPECT_GT(b.w, 600);
    EXPECT_GT(b.h, 100);
    if (b.kind == "kpi_table") {
      EXPECT_EQ(b.drawn, static_cast<int>(runs)) << "one table row per run";
    } else {
      EXPECT_GE(b.drawn, 20) << "SVG shapes with a non-empty bounding box";
    }
  }
  for (const char* k : {"kpi_table", "temperature", "valve", "timeline", "gains"}) EXPECT_GE(kinds[k], 1) << k;
  // Each run's own figures are folded away; the scenario's are open.
  EXPECT_EQ(folded["gains"], kinds["gains"]);
  EXPECT_EQ(folded["gains"], static_cast<int>(runs));
  EXPECT_EQ(folded["leak"], kinds["leak"]);
  for (const char* k : {"kpi_table", "temperature", "valve", "timeline"}) EXPECT_EQ(folded[k], 0) << k;
  ASSERT_GT(page_h, 1000);
  EXPECT_LE(page_h, kMaxPageHeightPx) << "the page's height in the browser";

  // 2. Pixels: the report itself, at the full page height so that every figure is in the picture.
  const int shot_h = std::min(page_h + 16, 32000);
  const fs::path png = fs::path(HRSG_TEST_OUTPUT_DIR) / "report_browser_test.png";
  fs::remove(png);
  ASSERT_EQ(chrome("--window-size=1400," + std::to_string(shot_h) + " --screenshot=" + Quote(png.string()) + " " +
                       Quote("file://" + report.string()),
                   tmp / "shot.out", "shot"),
            0)
      << Slurp(tmp / "shot.err");
  ASSERT_TRUE(fs::exists(png)) << Slurp(tmp / "shot.err");
  EXPECT_GT(fs::file_size(png), 100000u) << "a blank page compresses to a few kB";
  const Rgba img = DecodePng(png);
  ASSERT_EQ(img.w, 1400u);
  ASSERT_GE(static_cast<int>(img.h), std::min(page_h, shot_h) - 16);
  const auto [page_ink, page_colour] = Ink(img, {"page", "", 0, 0, static_cast<int>(img.w), static_cast<int>(img.h), 0});
  EXPECT_GT(page_ink, 0.03) << "not a blank page";
  for (const auto& b : boxes) {
    SCOPED_TRACE(b.id);
    if (b.folded) continue;
    ASSERT_LE(b.y + b.h, static_cast<int>(img.h)) << "figure inside the screenshot";
    const auto [ink, colour] = Ink(img, b);
    EXPECT_GT(ink, 0.02) << "ink in the figure's region";
    if (b.kind != "kpi_table") {
      EXPECT_GT(colour, 0.003) << "coloured traces in the figure's region";
    }
  }
  // Every highlighted colour is drawn in the temperature figure (its key
  // sample alone is a line 46 px long on white), and so is the grey of the others.
  for (const auto& b : boxes) {
    if (b.kind != "temperature") continue;
    for (const auto& sw : swatches)
      EXPECT_GE(PixelsOf(img, b, sw.color, 14.0), 40) << sw.policy << " " << sw.color << " in the screenshot";
    EXPECT_GE(PixelsOf(img, b, "#b8b8b8", 14.0), 300) << "the policies not highlighted, grey";
    EXPECT_LT(PixelsOf(img, b, "#7f00ff", 14.0), 40) << "a colour no series has is not found: the count discriminates";
  }
  fs::remove_all(tmp);
}

}  // namespace
