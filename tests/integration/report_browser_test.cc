// The report of the paper comparison, rendered by a real browser (Debian's
// chromium, headless): `hrsg compare` writes report.html; chromium lays it
// out (--dump-dom of a copy with a probe script appended that measures every
// figure) and screenshots it (--screenshot of the report itself); every
// figure must be in the rendered DOM with a non-trivial size and drawn
// content, and its region of the decoded PNG must hold ink and colour.
// chromium missing is a failure, not a skip: CI installs it
// (scripts/install-deps.sh). The screenshot stays in the build folder
// (report_browser_test.png) for a human look.
#include <gtest/gtest.h>
#include <png.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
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
    var r = f.getBoundingClientRect(), drawn = 0, svg = f.querySelector('svg'), table = f.querySelector('table');
    if (svg) {
      var s = svg.getBoundingClientRect();
      svg.querySelectorAll('path, rect, text').forEach(function (e) {
        var b = e.getBBox();
        if (b.width > 0 || b.height > 0) drawn++;
      });
      if (s.width < 300 || s.height < 150) drawn = 0;
    } else if (table) {
      drawn = table.querySelectorAll('tbody tr').length;
    }
    lines.push(['FIG', f.id, f.dataset.figure, Math.round(r.left + window.scrollX), Math.round(r.top + window.scrollY),
                Math.round(r.width), Math.round(r.height), drawn].join(' '));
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
};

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

  // `hrsg compare` writes the report at its end. Seven policies, every family
  // (fixed twice): with all 13 the page is taller than the 32000 px chromium
  // screenshots at most.
  ASSERT_EQ(Shell(Quote(HRSG_CLI_PATH) + " compare " + Quote(paper.string()) +
                  " --policies fixed:pi,fixed:pinn,fault:pinn,predicted-cost,simplex:pinn,transient:pinn,"
                  "transient:pinn+lstm --out " +
                  Quote(out.string()) + " > " + Quote((tmp / "compare.log").string()) + " 2>&1"),
            0)
      << Slurp(tmp / "compare.log");
  const fs::path report = out / "report.html";
  ASSERT_TRUE(fs::exists(report)) << Slurp(tmp / "compare.log");
  const std::string html = Slurp(report);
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
      ls >> b.id >> b.kind >> b.x >> b.y >> b.w >> b.h >> b.drawn;
      boxes.push_back(b);
    } else if (tag == "PAGE") {
      ls >> page_w >> page_h;
    }
  }
  ASSERT_EQ(boxes.size(), expected_figures) << "every figure of report.html is in the rendered DOM";
  std::map<std::string, int> kinds;
  for (const auto& b : boxes) {
    SCOPED_TRACE(b.id);
    ++kinds[b.kind];
    EXPECT_GT(b.w, 600);
    EXPECT_GT(b.h, 100);
    if (b.kind == "kpi_table") {
      EXPECT_EQ(b.drawn, static_cast<int>(runs)) << "one table row per run";
    } else {
      EXPECT_GE(b.drawn, 20) << "SVG shapes with a non-empty bounding box";
    }
  }
  for (const char* k : {"kpi_table", "temperature", "valve", "timeline", "gains"}) EXPECT_GE(kinds[k], 1) << k;
  ASSERT_GT(page_h, 1000);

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
    ASSERT_LE(b.y + b.h, static_cast<int>(img.h)) << "figure inside the screenshot";
    const auto [ink, colour] = Ink(img, b);
    EXPECT_GT(ink, 0.02) << "ink in the figure's region";
    if (b.kind != "kpi_table") {
      EXPECT_GT(colour, 0.003) << "coloured traces in the figure's region";
    }
  }
  fs::remove_all(tmp);
}

}  // namespace
