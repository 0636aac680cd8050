// T38's floating-point check (docs/reliability.md#t38: a debug build that
// traps FE_INVALID), done at run time in the normal build: the IEEE exception
// flags FE_INVALID (0/0, inf - inf, sqrt(-1), an ordered comparison with a
// NaN), FE_DIVBYZERO and FE_OVERFLOW are cleared, a whole closed-loop run
// executes, and the flags must still be clear. Every shipped scenario but
// the 24 h one (sensor NaN/Inf/spike/frozen/dropout and drift faults and
// leaks included) runs under policies that exercise every tuner, the
// look-ahead, the Simplex guard and the transient detector; then the same
// with tuner faults (NaN, absurd and throwing proposals). A NaN that enters
// through a sensor must be caught by an isfinite test before any arithmetic
// or comparison touches it: a missed one raises FE_INVALID here.
// A last run enables the traps (feenableexcept), so that an exception kills
// the test with SIGFPE at the offending instruction (run it under gdb to
// see where).
#include <gtest/gtest.h>

#include <cfenv>
#include <cmath>
#include <algorithm>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "studies/fault_injection.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

using namespace hrsg::studies;  // the study drivers these targets are measured with

constexpr int kTrapped = FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW;

std::string Raised(int flags) {
  std::string s;
  if (flags & FE_INVALID) s += " FE_INVALID";
  if (flags & FE_DIVBYZERO) s += " FE_DIVBYZERO";
  if (flags & FE_OVERFLOW) s += " FE_OVERFLOW";
  return s.empty() ? "none" : s;
}

std::vector<std::filesystem::path> ShippedScenarios() {
  std::vector<std::filesystem::path> v;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(HRSG_SOURCE_DIR) / "scenarios"))
    if (e.path().extension() == ".toml" && e.path().stem() != "fault_free_24h") v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

/// Runs and returns the exception flags the run raised.
int FlagsOfRun(const scenarios::Scenario& sc, RunOptions o) {
  o.source_dir = HRSG_SOURCE_DIR;
  std::feclearexcept(FE_ALL_EXCEPT);
  const RunResult r = RunScenario(sc, o);
  const int flags = std::fetestexcept(kTrapped);
  EXPECT_EQ(r.steps, sc.steps()) << sc.name << " " << o.policy;
  return flags;
}

TEST(FloatingPointExceptions, TheFlagsSeeAnInvalidOperation) {
  // The instrument works: sqrt(-1) raises FE_INVALID, log(0) FE_DIVBYZERO
  // (a pole), exp(1000) FE_OVERFLOW, and comparing a NaN with < raises
  // FE_INVALID too (what a missed isfinite does). Library calls, not / by
  // zero, so that the sanitizer build's float-divide-by-zero check does not
  // stop the test at its own deliberate operation.
  volatile double minus_one = -1.0, zero = 0.0, big = 1000.0, nan = std::numeric_limits<double>::quiet_NaN();
  std::feclearexcept(FE_ALL_EXCEPT);
  volatile double r = std::sqrt(minus_one);
  EXPECT_EQ(Raised(std::fetestexcept(kTrapped)), " FE_INVALID");
  std::feclearexcept(FE_ALL_EXCEPT);
  r = std::log(zero);
  EXPECT_EQ(Raised(std::fetestexcept(kTrapped)), " FE_DIVBYZERO");
  std::feclearexcept(FE_ALL_EXCEPT);
  r = std::exp(big);
  EXPECT_NE(std::fetestexcept(kTrapped) & FE_OVERFLOW, 0);
  std::feclearexcept(FE_ALL_EXCEPT);
  volatile bool less = nan < 1.0;
  (void)less;
  (void)r;
  EXPECT_EQ(Raised(std::fetestexcept(kTrapped)), " FE_INVALID");
  std::feclearexcept(FE_ALL_EXCEPT);
}

TEST(FloatingPointExceptions, NoShippedScenarioRaisesInvalidDivideByZeroOrOverflow) {
  const auto files = ShippedScenarios();
  ASSERT_GE(files.size(), 7u);
  for (const auto& f : files) {
    const auto sc = scenarios::LoadScenario(f.string());
    for (const char* policy : {"fixed:pi", "fixed:pinn", "fixed:lstm", "transient:pinn", "predicted-cost", "simplex:lstm"}) {
      RunOptions o;
      o.policy = policy;
      EXPECT_EQ(Raised(FlagsOfRun(sc, o)), "none") << f.filename() << " under " << policy;
    }
  }
}

TEST(FloatingPointExceptions, TunerFaultsRaiseNone) {
  const auto sc = scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/paper_load_ramp_leak.toml");
  RunOptions o;
  o.policy = "transient:pinn";
  o.wrap_tuners = [](std::vector<TunerEntry>& tuners) {
    InjectTunerFaults(tuners, {{"pinn", TunerFaultKind::kNaN, 1010.0, 1030.0, 0.0},
                               {"pinn", TunerFaultKind::kAbsurd, 1500.0, 1520.0, 0.0},
                               {"lstm", TunerFaultKind::kThrow, 1200.0, 1210.0, 0.0},
                               {"lstm", TunerFaultKind::kNaN, 2000.0, 2100.0, 0.0}});
  };
  EXPECT_EQ(Raised(FlagsOfRun(sc, o)), "none");
  o.policy = "simplex:lstm";
  EXPECT_EQ(Raised(FlagsOfRun(sc, o)), "none");
}

TEST(FloatingPointExceptions, TrapsEnabledTheSensorFaultScenarioRunsToTheEnd) {
  const auto sc = scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/sensor_faults_load_change.toml");
  RunOptions o;
  o.policy = "transient:pinn";
  o.source_dir = HRSG_SOURCE_DIR;
  std::feclearexcept(FE_ALL_EXCEPT);
  ASSERT_NE(feenableexcept(kTrapped), -1);
  const RunResult r = RunScenario(sc, o);
  fedisableexcept(kTrapped);
  EXPECT_EQ(r.steps, sc.steps());
}

}  // namespace
}  // namespace hrsg::supervisor
