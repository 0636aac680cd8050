// Tests of the reading side of replay (supervisor/record_reader): ISO 8601
// and day/month-first timestamps replay to exactly the decisions of numeric
// seconds; a bad or non-increasing timestamp names file, line, column; the
// nominal step comes from the first rows; a header 200,000 columns wide is
// read (its cost is measured in bench/record_reader_bench.cc, not here).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>

#include "supervisor/record_reader.h"
#include "supervisor/replay.h"
#include "tests/support/files.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
using test_support::Slurp;
using test_support::WriteFile;

/// A fresh folder under this process's scratch folder, removed at exit
/// (the 200,000-column files and the replays' outputs are megabytes).
fs::path TestDir(const std::string& leaf) {
  static const test_support::ScratchDir root("hrsg_replay_input_test");
  const fs::path d = root / leaf;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

constexpr const char* kHeader = "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s\n";

/// A recording of `rows` rows, row k at time text `time(k)`; smooth signals
/// that move the loop (the error is never zero), deterministic.
std::string Record(int rows, const std::function<std::string(int)>& time, int skip_from = -1, int skip_to = -1) {
  std::string s = kHeader;
  char buf[256];
  for (int k = 0; k < rows; ++k) {
    if (k >= skip_from && k < skip_to) continue;  // a gap
    std::snprintf(buf, sizeof buf, ",515,%.3f,%.3f,560,%.3f,65,%.4f\n", 515 + 2 * std::sin(k / 50.0),
                  420 + std::sin(k / 40.0), 530 + 5 * std::sin(k / 300.0), 0.5 + 0.05 * std::sin(k / 60.0));
    s += time(k);
    s += buf;
  }
  return s;
}

std::string Numeric(int k) { return std::to_string(k); }

/// 2026-12-21T10:00:00Z plus k seconds, in ISO 8601; odd rows with the
/// +01:00 offset (the same instant, an hour later on the clock).
std::string Iso(int k, bool mixed_offsets, const char* frac = "") {
  const int s = k % 60, m = (k / 60) % 60, h = 10 + k / 3600;
  char buf[64];
  if (mixed_offsets && k % 2 == 1)
    std::snprintf(buf, sizeof buf, "2026-12-21T%02d:%02d:%02d%s+01:00", h + 1, m, s, frac);
  else
    std::snprintf(buf, sizeof buf, "2026-12-21T%02d:%02d:%02d%sZ", h, m, s, frac);
  return buf;
}

ReplayOptions Options(const fs::path& out, TimeFormat fmt = TimeFormat::kAuto) {
  ReplayOptions o;
  o.policy = "fixed:pi_paper";  // one cheap policy: the test is about the input
  o.estimator_model = "reduced";
  o.out_dir = out.string();
  o.time_format = fmt;
  return o;
}

/// events.csv with the recording's path replaced (its data events cite it).
std::string EventsOf(const fs::path& out, const fs::path& data) {
  std::string e = Slurp(out / "events.csv");
  const std::string p = data.string();
  for (size_t at = e.find(p); at != std::string::npos; at = e.find(p, at)) e.replace(at, p.size(), "DATA");
  return e;
}

/// Replays `text` as DIR/leaf/rec.csv into DIR/leaf/out.
RunResult ReplayText(const fs::path& dir, const std::string& text, TimeFormat fmt = TimeFormat::kAuto) {
  fs::create_directories(dir);
  WriteFile(dir / "rec.csv", text);
  return ReplayRecording((dir / "rec.csv").string(), Options(dir / "out", fmt));
}

TEST(ReplayInput, IsoTimestampsReplayToTheDecisionsOfNumericSeconds) {
  const fs::path d = TestDir("iso");
  // 900 rows with a gap of 5 rows (a data_gap event, held steps) in each.
  const RunResult num = ReplayText(d / "num", Record(900, Numeric, 400, 405));
  ASSERT_TRUE(num.replay);
  EXPECT_EQ(num.replay->gaps, 1);
  const std::string ts = Slurp(d / "num" / "out" / "timeseries.csv");
  const std::string ev = EventsOf(d / "num" / "out", d / "num" / "rec.csv");
  ASSERT_GT(ts.size(), 900u * 100u);
  struct Variant {
    const char* leaf;
    std::function<std::string(int)> time;
    TimeFormat fmt;
  };
  const Variant variants[] = {
      {"iso_z", [](int k) { return Iso(k, false); }, TimeFormat::kAuto},
      {"iso_mixed_offsets", [](int k) { return Iso(k, true); }, TimeFormat::kIso},
      {"iso_fraction", [](int k) { return Iso(k, true, ".250"); }, TimeFormat::kAuto},
      {"space",
       [](int k) {
         std::string s = Iso(k, false);
         s[10] = ' ';
         s.pop_back();  // no Z: taken as UTC as written
         return s;
       },
       TimeFormat::kAuto},
      {"dmy",
       [](int k) {
         const std::string s = Iso(k, false);  // 2026-12-21THH:MM:SSZ
         return "21/12/2026 " + s.substr(11, 8);
       },
       TimeFormat::kDmy},
      {"mdy", [](int k) { return "12/21/2026 " + Iso(k, false).substr(11, 8); }, TimeFormat::kMdy},
  };
  for (const Variant& v : variants) {
    SCOPED_TRACE(v.leaf);
    const RunResult r = ReplayText(d / v.leaf, Record(900, v.time, 400, 405), v.fmt);
    ASSERT_TRUE(r.replay);
    EXPECT_EQ(r.replay->rows, num.replay->rows);
    EXPECT_EQ(r.replay->steps, num.replay->steps);
    // Byte for byte: every decision, command and alarm, and t_s itself.
    EXPECT_EQ(Slurp(d / v.leaf / "out" / "timeseries.csv"), ts);
    EXPECT_EQ(EventsOf(d / v.leaf / "out", d / v.leaf / "rec.csv"), ev);
  }
}

TEST(ReplayInput, DateTimesParseStrictly) {
  const std::int64_t s = 1'000'000'000;
  const std::int64_t t = 1797847200LL * s;  // 2026-12-21T10:00:00Z (Python's datetime.timestamp)
  EXPECT_EQ(ParseDateTimeNs("1970-01-01T00:00:00Z", TimeFormat::kIso), 0);
  EXPECT_EQ(ParseDateTimeNs("2026-12-21T10:00:00Z", TimeFormat::kIso), t);
  EXPECT_EQ(ParseDateTimeNs(" 2026-12-21 10:00:00 ", TimeFormat::kIso), t);
  EXPECT_EQ(ParseDateTimeNs("2026-12-21T11:00:00.250+01:00", TimeFormat::kIso), t + s / 4);
  EXPECT_EQ(ParseDateTimeNs("2026-12-21T05:30:00.000000001-0430", TimeFormat::kIso), t + 1);
  EXPECT_EQ(ParseDateTimeNs("2026-12-21T12:00:00+02", TimeFormat::kIso), t);
  EXPECT_EQ(ParseDateTimeNs("21/12/2026 10:00:00", TimeFormat::kDmy), t);
  EXPECT_EQ(ParseDateTimeNs("12/21/2026 10:00:00.5", TimeFormat::kMdy), t + s / 2);
  EXPECT_EQ(ParseDateTimeNs("2024-02-29T23:59:59Z", TimeFormat::kIso), 1709251199LL * s);
  for (const char* bad : {"2026-02-29T00:00:00Z", "2026-13-01T00:00:00Z", "2026-12-21T24:00:00Z",
                          "2026-12-31T23:59:60Z", "2026-12-21T10:00Z", "2026-12-21T10:00:00.", "2026-12-21T10:00:00+1",
                          "2026-12-21T10:00:00+01:00x", "2026-12-21", "2026-12-21X10:00:00", "1797847200",
                          "2026-12-21T10:00:00.1234567890Z", "26-12-21T10:00:00Z", ""}) {
    std::string why;
    EXPECT_FALSE(ParseDateTimeNs(bad, TimeFormat::kIso, &why)) << bad;
    EXPECT_FALSE(why.empty()) << bad;
  }
  EXPECT_FALSE(ParseDateTimeNs("21/12/2026 10:00:00", TimeFormat::kMdy));  // month 21
  EXPECT_FALSE(ParseDateTimeNs("2026-12-21T10:00:00Z", TimeFormat::kDmy));
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(ReplayInput, BadAndNonIncreasingTimestampsNameFileLineAndColumn) {
  const fs::path d = TestDir("bad");
  // Row 6 (file line 7) is not a time of the format the first row set.
  const std::string bad = ErrorOf([&] {
    ReplayText(d / "bad", Record(20, [](int k) { return k == 5 ? std::string("2026-12-21T10:00:5Z") : Iso(k, false); }));
  });
  EXPECT_NE(bad.find("rec.csv:7:1: column 't_s': time is not an ISO 8601 date and time (time of day is not HH:MM:SS): "
                     "'2026-12-21T10:00:5Z'"), std::string::npos) << bad;
  const std::string mixed = ErrorOf([&] {
    ReplayText(d / "mixed", Record(20, [](int k) { return k == 3 ? Iso(k, false) : Numeric(k); }));
  });
  EXPECT_NE(mixed.find("rec.csv:5:1: column 't_s': time is not a finite number"), std::string::npos) << mixed;
  // Under "refuse" a backward time is an error with its line and column name.
  const std::string back = ErrorOf([&] {
    fs::create_directories(d / "back");
    WriteFile(d / "back" / "rec.csv", Record(20, [](int k) { return Iso(k == 8 ? 6 : k, false); }));
    ReplayOptions o = Options(d / "back" / "out");
    o.gaps = GapPolicy::kRefuse;
    ReplayRecording((d / "back" / "rec.csv").string(), o);
  });
  EXPECT_NE(back.find("rec.csv:10: column 't_s': time 6 s is not after the previous row's 7 s"), std::string::npos)
      << back;
  // A slash date is ambiguous unless named.
  const std::string slash = ErrorOf([&] {
    ReplayText(d / "slash", Record(20, [](int k) { return "01/02/2026 10:00:" + std::to_string(10 + k); }));
  });
  EXPECT_NE(slash.find("rec.csv:2:1: column 't_s': a date with slashes is ambiguous"), std::string::npos) << slash;
  EXPECT_NE(slash.find("--time-format dmy or mdy"), std::string::npos) << slash;
}

TEST(ReplayInput, TheNominalStepComesFromTheFirstRows) {
  const fs::path d = TestDir("step");
  // 120 rows 1 s apart, then 300 rows 2 s apart: the median over every
  // row would be 2 s; the first 101 rows make it 1 s, so each 2-s step
  // after them is a gap of one missing step.
  const RunResult r = ReplayText(d, Record(420, [](int k) { return std::to_string(k < 120 ? k : 119 + 2 * (k - 119)); }));
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->gaps, 300);
  EXPECT_EQ(r.replay->gap_steps, 300);
  EXPECT_EQ(r.replay->rows, 420);
}

TEST(ReplayInput, AHeaderOf200000ColumnsIsReadAndItsDuplicatesNamed) {
  const fs::path d = TestDir("wide");
  constexpr int kExtra = 200000;
  std::string header = "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s";
  std::string pad;
  for (int i = 0; i < kExtra; ++i) {
    header += ",tag_" + std::to_string(i);
    pad += ",0";
  }
  std::string text = header + "\n";
  for (int k = 0; k < 3; ++k) text += std::to_string(k) + ",515,515.5,420,560,530,65,0.5" + pad + "\n";
  const RunResult r = ReplayText(d / "ok", text);
  ASSERT_TRUE(r.replay);
  EXPECT_EQ(r.replay->steps, 3);
  // The last name repeats field 3: named with both field numbers.
  std::string dup = header + ",y_meas_c\n" + "0,515,515.5,420,560,530,65,0.5" + pad + ",1\n";
  const std::string e = ErrorOf([&] { ReplayText(d / "dup", dup); });
  EXPECT_NE(e.find("duplicate column 'y_meas_c' (also field 3)"), std::string::npos) << e.substr(0, 300);
}

}  // namespace
}  // namespace hrsg::supervisor
