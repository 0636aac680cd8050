// The progress reporter (studies/progress.h): its line, its estimate of the
// time left and when it writes, on an injected clock (no test waits), and
// the cell files' helpers (studies/cells.h).
#include "studies/progress.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "studies/cells.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

// A clock the test moves by hand [s].
struct FakeClock {
  double now_s{1000.0};
  Progress::Clock fn() {
    return [this] { return now_s; };
  }
};

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

TEST(Progress, DurationIsShownInTheLargestUsefulUnits) {
  EXPECT_EQ(Progress::Duration(0.0), "0 s");
  EXPECT_EQ(Progress::Duration(59.9), "59 s");
  EXPECT_EQ(Progress::Duration(60.0), "1 min 00 s");
  EXPECT_EQ(Progress::Duration(725.0), "12 min 05 s");
  EXPECT_EQ(Progress::Duration(3600.0 * 3 + 7 * 60 + 59), "3 h 07 min");
  EXPECT_EQ(Progress::Duration(-1.0), "-");
}

TEST(Progress, LineGivesCountRateElapsedAndTimeLeft) {
  // 12 of 1000 in 26 s: 0.4615 per s, 988 left -> 2140.7 s = 35 min 40 s.
  EXPECT_EQ(Progress::Line("campaign", "scripts", 12, 1000, 26.0),
            "campaign: 12/1000 scripts (1.2 %), 0.462 scripts/s, elapsed 26 s, left 35 min 40 s");
  // Nothing done yet: no rate, no estimate (not a division by zero).
  EXPECT_EQ(Progress::Line("soak", "days", 0, 30, 5.0), "soak: 0/30 days (0.0 %), - days/s, elapsed 5 s, left -");
  // Done: nothing left.
  EXPECT_EQ(Progress::Line("compare", "runs", 8, 8, 90.0),
            "compare: 8/8 runs (100.0 %), 0.0889 runs/s, elapsed 1 min 30 s, left 0 s");
  // Total unknown: the count and the time only.
  EXPECT_EQ(Progress::Line("x", "items", 3, 0, 2.0), "x: 3 items, elapsed 2 s");
  // A fast rate in whole numbers, not 3.31e+04.
  EXPECT_EQ(Progress::Line("lstm dataset", "segments", 3310, 6620, 0.1),
            "lstm dataset: 3310/6620 segments (50.0 %), 33100 segments/s, elapsed 0 s, left 0 s");
}

TEST(Progress, PlainFormWritesAtStartEveryIntervalAndAtTheEnd) {
  FakeClock clock;
  std::ostringstream out;
  Progress p("campaign", "scripts", out, /*terminal=*/false, clock.fn());
  p.Start(100);
  for (int i = 0; i < 50; ++i) {
    clock.now_s += 0.5;  // 25 s in all: lines at 10 s and 20 s of wall time
    p.Advance();
  }
  p.Finish();
  p.Finish();  // once only
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 4u) << out.str();
  EXPECT_EQ(lines[0], "campaign: 0/100 scripts (0.0 %), - scripts/s, elapsed 0 s, left -");
  EXPECT_EQ(lines[1], "campaign: 20/100 scripts (20.0 %), 2 scripts/s, elapsed 10 s, left 40 s");
  EXPECT_EQ(lines[2], "campaign: 40/100 scripts (40.0 %), 2 scripts/s, elapsed 20 s, left 30 s");
  EXPECT_EQ(lines[3], "campaign: 50/100 scripts (50.0 %), 2 scripts/s, elapsed 25 s, left 25 s");
  EXPECT_EQ(out.str().find('\r'), std::string::npos);
}

TEST(Progress, TerminalFormRewritesOneLineAndEndsIt) {
  FakeClock clock;
  std::ostringstream out;
  {
    Progress p("fdi-eval", "runs", out, /*terminal=*/true, clock.fn());
    p.Start(1000);
    p.Advance();  // no time passed: not redrawn
    clock.now_s += 1.0;
    p.Set(10);    // redrawn
    clock.now_s += 999.0;
    p.Set(1000);
    p.Finish();
  }
  const std::string s = out.str();
  // Start, Set(10), Set(1000) and Finish draw, each after '\r' (the
  // Advance with no time passed does not); one newline, at the very end.
  EXPECT_EQ(std::count(s.begin(), s.end(), '\r'), 4) << s;
  EXPECT_EQ(std::count(s.begin(), s.end(), '\n'), 1) << s;
  EXPECT_EQ(s.back(), '\n');
  EXPECT_NE(s.find("\rfdi-eval: 10/1000 runs (1.0 %), 10 runs/s, elapsed 1 s, left 1 min 39 s"), std::string::npos) << s;
  const std::string last = s.substr(s.rfind('\r') + 1);
  EXPECT_EQ(last.rfind("fdi-eval: 1000/1000 runs (100.0 %), 1 runs/s, elapsed 16 min 40 s, left 0 s", 0), 0u) << last;
}

TEST(Progress, TerminalFormPadsAShorterLineOverALongerOne) {
  FakeClock clock;
  std::ostringstream out;
  Progress p("lstm dataset", "segments", out, true, clock.fn());
  p.Start(100000);
  clock.now_s += 5.0;
  p.Set(99999);  // a long line
  p.Start(5);    // a shorter one drawn over it
  p.Finish();
  const std::string s = out.str();
  const size_t a = s.find('\r', 1), b = s.find('\r', a + 1);
  const std::string longer = s.substr(a + 1, b - a - 1);
  const std::string shorter = s.substr(b + 1, s.find('\r', b + 1) - b - 1);
  EXPECT_EQ(shorter.size(), longer.size()) << s;
  EXPECT_EQ(shorter.back(), ' ') << s;
  EXPECT_EQ(shorter.rfind("lstm dataset: 0/5 segments", 0), 0u) << s;
}

TEST(Progress, ATotalLearntLateKeepsTheStartTime) {
  FakeClock clock;
  std::ostringstream out;
  Progress p("lstm dataset", "segments", out, false, clock.fn());
  p.Start(0);  // total not known yet
  clock.now_s += 30.0;
  p.Set(32, 64);
  p.Finish();
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 3u) << out.str();
  EXPECT_EQ(lines[0], "lstm dataset: 0 segments, elapsed 0 s");
  EXPECT_EQ(lines[2], "lstm dataset: 32/64 segments (50.0 %), 1.07 segments/s, elapsed 30 s, left 30 s");
}

TEST(Progress, TerminalLineLeftOpenIsEndedWhenTheReporterGoes) {
  FakeClock clock;
  std::ostringstream out;
  {
    Progress p("soak", "days", out, true, clock.fn());
    p.Start(3);  // the study throws before Finish
  }
  EXPECT_EQ(out.str().back(), '\n');
}

TEST(Progress, CountsEveryAdvanceFromManyThreads) {
  FakeClock clock;  // never moves: only Start and Finish write
  std::ostringstream out;
  Progress p("compare", "runs", out, false, clock.fn());
  p.Start(8000);
  std::vector<std::thread> workers;
  for (int t = 0; t < 8; ++t)
    workers.emplace_back([&p] {
      for (int i = 0; i < 1000; ++i) p.Advance();
    });
  for (auto& w : workers) w.join();
  p.Finish();
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1].rfind("compare: 8000/8000 runs (100.0 %)", 0), 0u) << lines[1];
}

TEST(Cells, ResetEmptiesTheFolderAndWriteLeavesOnlyCompleteFiles) {
  namespace fs = std::filesystem;
  const test_support::ScratchDir scratch("cells_test");
  const fs::path dir = scratch.path();
  test_support::WriteFile(dir / "cells" / "old.json", "{}\n");
  const fs::path cells = ResetCells(dir);
  EXPECT_EQ(cells, dir / "cells");
  EXPECT_TRUE(fs::is_empty(cells));
  WriteCell(cells, "script_3", "{\"index\": 3}");
  EXPECT_EQ(test_support::Slurp(cells / "script_3.json"), "{\"index\": 3}\n");
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(cells)) names.push_back(e.path().filename().string());
  EXPECT_EQ(names, std::vector<std::string>{"script_3.json"});  // no .partial left
}

}  // namespace
}  // namespace hrsg::studies
