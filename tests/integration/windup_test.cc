// docs/reliability.md T20 and T21 in closed loop (truth plant, fixed:pi): the
// control law's back-calculation against the naive-PI baseline
// (ControlLawParams::anti_windup = false, `hrsg run --no-anti-windup`) on the
// two scenarios of scenarios/reliability/. Measured per run: how much of the
// forcing window the valve sat at its limit (to show the limit was reached),
// how long it stays there once the forcing ends (the integrator's windup as
// the valve sees it), and the KPIs from the end of the forcing: overshoot,
// settling into +-1 degC, IAE. Prints the figure table docs/reliability.md
// quotes. The unit-level bounds on the integrator are in
// tests/tuners/control_law_test.cc.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "plant/csv_table.h"
#include "scenarios/scenario.h"
#include "supervisor/manifest.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;

constexpr double kForcingStartS = 1100.0;  // 100 s into the forcing: the loop has reached the limit
constexpr double kForcingEndS = 1600.0;    // setpoint restored (T20), leak stopped (T21)

struct Windup {
  RunResult run;
  double pinned_fraction{0.0};  ///< of [kForcingStartS, kForcingEndS) with u at the limit
  double at_limit_after_s{0.0}; ///< from kForcingEndS until u first leaves the limit
  double u_min_seen{0.0}, u_max_seen{0.0};
};

fs::path Root() { return fs::temp_directory_path() / ("hrsg_windup_test_" + std::to_string(::getpid())); }

Windup RunWindup(const std::string& file, bool anti_windup, double limit_kg_s) {
  const auto sc = scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/reliability/" + file);
  RunOptions o;
  o.policy = "fixed:pi";
  o.law.anti_windup = anti_windup;
  o.out_dir = (Root() / (sc.name + (anti_windup ? "_aw" : "_naive"))).string();
  Windup w;
  w.run = RunScenario(sc, o);
  const auto ts = plant::CsvTable::Read(o.out_dir + "/timeseries.csv");
  const auto t = ts.Numeric("t_s"), u = ts.Numeric("u_cmd_kg_s");
  int in_window = 0, pinned = 0;
  bool left = false;
  w.u_min_seen = w.u_max_seen = u.front();
  for (size_t k = 0; k < t.size(); ++k) {
    w.u_min_seen = std::min(w.u_min_seen, u[k]);
    w.u_max_seen = std::max(w.u_max_seen, u[k]);
    if (t[k] >= kForcingStartS && t[k] < kForcingEndS) {
      ++in_window;
      pinned += u[k] == limit_kg_s;
    }
    if (t[k] >= kForcingEndS && !left) {
      if (u[k] != limit_kg_s) left = true;
      else w.at_limit_after_s = t[k] + 1.0 - kForcingEndS;
    }
  }
  w.pinned_fraction = static_cast<double>(pinned) / in_window;
  EXPECT_TRUE(left) << file << ": the valve never left its limit";
  return w;
}

void Print(const std::string& test, const Windup& aw, const Windup& naive) {
  auto row = [&](const char* law, const Windup& w) {
    std::cout << "| " << test << " | " << law << " | " << std::fixed << std::setprecision(2) << w.pinned_fraction
              << " | " << std::setprecision(0) << w.at_limit_after_s << " | " << std::setprecision(2)
              << w.run.kpis.max_overshoot_c << " | " << std::setprecision(0)
              << (w.run.kpis.settling_time_s ? *w.run.kpis.settling_time_s : -1.0) << " | " << std::setprecision(1)
              << w.run.kpis.iae_c_s << " |\n";
  };
  row("back-calculation", aw);
  row("naive (no anti-windup)", naive);
}

TEST(Windup, T20UpperLimitTheValveLeavesTheLimitAtOnceAndSettlesWithoutOvershoot) {
  const Windup aw = RunWindup("t20_windup_upper.toml", true, 2.0);
  const Windup naive = RunWindup("t20_windup_upper.toml", false, 2.0);
  Print("T20", aw, naive);
  for (const Windup* w : {&aw, &naive}) {
    EXPECT_GE(w->pinned_fraction, 0.95) << "the setpoint must be out of reach: u pinned at u_max";
    EXPECT_GE(w->u_min_seen, 0.0);
    EXPECT_LE(w->u_max_seen, 2.0);
  }
  EXPECT_LE(aw.at_limit_after_s, 2.0) << "back-calculation: off the limit as soon as the error changes sign";
  EXPECT_GE(naive.at_limit_after_s, 300.0) << "the baseline must show the windup it is compared against";
  EXPECT_LE(aw.run.kpis.max_overshoot_c, 0.5);
  ASSERT_TRUE(aw.run.kpis.settling_time_s && naive.run.kpis.settling_time_s);
  EXPECT_LE(*aw.run.kpis.settling_time_s, 200.0);
  EXPECT_GE(*naive.run.kpis.settling_time_s, 3.0 * *aw.run.kpis.settling_time_s);
  EXPECT_GE(naive.run.kpis.iae_c_s, 5.0 * aw.run.kpis.iae_c_s);
}

TEST(Windup, T21LowerLimitWithLeakTheIntegratorDoesNotWindNegativeAndTheLeakIsAlarmed) {
  const Windup aw = RunWindup("t21_windup_lower_leak.toml", true, 0.0);
  const Windup naive = RunWindup("t21_windup_lower_leak.toml", false, 0.0);
  Print("T21", aw, naive);
  for (const Windup* w : {&aw, &naive}) {
    EXPECT_GE(w->pinned_fraction, 0.8) << "the leak alone must over-cool: u pinned at 0";
    EXPECT_TRUE(w->run.fault.detected) << "T21: leak alarm raised";
    EXPECT_GE(w->u_min_seen, 0.0);
    EXPECT_LE(w->u_max_seen, 2.0);
  }
  EXPECT_LE(aw.at_limit_after_s, 10.0);
  EXPECT_GE(naive.at_limit_after_s, 200.0);
  // The leak's end is itself a 1.5 kg/s step of less spray: some overshoot is
  // the disturbance's, not windup's; the baseline's is several times larger.
  EXPECT_LE(aw.run.kpis.max_overshoot_c, 1.5);
  EXPECT_GE(naive.run.kpis.max_overshoot_c, 5.0 * aw.run.kpis.max_overshoot_c);
  ASSERT_TRUE(aw.run.kpis.settling_time_s && naive.run.kpis.settling_time_s);
  EXPECT_LE(*aw.run.kpis.settling_time_s, 300.0);
  EXPECT_GE(*naive.run.kpis.settling_time_s, 2.0 * *aw.run.kpis.settling_time_s);
}

TEST(Windup, TheBaselineIsRecordedInTheRunFilesAndRerunsAsItself) {
  const Windup naive = RunWindup("t21_windup_lower_leak.toml", false, 0.0);
  const fs::path dir = Root() / "t21-windup-lower-leak_naive";
  std::ifstream k(dir / "kpis.json");
  const auto kpis = nlohmann::json::parse(k);
  EXPECT_EQ(kpis.at("anti_windup"), false);
  std::ifstream m(dir / "manifest.json");
  EXPECT_EQ(nlohmann::json::parse(m).at("config").at("law").at("anti_windup"), false);
  const RerunReport r = Rerun(dir, Root() / "naive_again");
  EXPECT_TRUE(r.Match()) << FormatRerun(r);
  // And a run with anti-windup has neither key: its files and hash are as before the option existed.
  const Windup aw = RunWindup("t21_windup_lower_leak.toml", true, 0.0);
  std::ifstream ka(Root() / "t21-windup-lower-leak_aw" / "kpis.json");
  EXPECT_FALSE(nlohmann::json::parse(ka).contains("anti_windup"));
  EXPECT_NE(naive.run.kpis.iae_c_s, aw.run.kpis.iae_c_s);
}

}  // namespace
}  // namespace hrsg::supervisor
