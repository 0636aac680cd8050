// libFuzzer target (T11): the scenario loader on arbitrary bytes. Pass: the
// text either loads into a scenario that satisfies the loader's documented
// invariants, or is refused with one ScenarioError naming the source and a
// line/column; nothing else escapes and nothing crashes. Built with
// HRSG_FUZZ_PARAMETER_TABLES=1 (the normal build's corpus replay), the loader
// knows the [supervisor] and [fallback] keys as every program that runs a
// loop does: from the parameter tables, declared when the program starts
// (supervisor/parameters.h, estimators/fallback_parameters.h), which this
// target links and references so that their declarations are linked in, and
// every loaded value is checked against its key. The libFuzzer build links
// the loader alone (tests/fuzz/CMakeLists.txt): no keys are declared there.
#include <cmath>
#include <map>
#include <string>
#include <string_view>

#include "scenarios/scenario.h"
#include "tests/fuzz/fuzz_target.h"

#if HRSG_FUZZ_PARAMETER_TABLES
#include "estimators/fallback_parameters.h"
#include "supervisor/parameters.h"

namespace {

/// Every value of a loaded table is one its key accepts, by the same entry.
template <class Find>
bool EveryValueValid(const std::map<std::string, double>& values, Find find) {
  for (const auto& [key, v] : values) {
    const auto* entry = find(key);
    if (!entry || !hrsg::scenarios::CheckParameterValue(entry->key, v).empty()) return false;
  }
  return true;
}

}  // namespace
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string source = "fuzz.toml";
#if HRSG_FUZZ_PARAMETER_TABLES
  HRSG_FUZZ_CHECK(!hrsg::supervisor::SupervisorParameters().empty() &&
                      hrsg::scenarios::DeclaredParameterKeys(hrsg::scenarios::ParameterSet::kSupervisor).size() ==
                          hrsg::supervisor::SupervisorParameters().size(),
                  "the loader knows the [supervisor] keys");
  HRSG_FUZZ_CHECK(!hrsg::estimators::FallbackParameters().empty() &&
                      hrsg::scenarios::DeclaredParameterKeys(hrsg::scenarios::ParameterSet::kFallback).size() ==
                          hrsg::estimators::FallbackParameters().size(),
                  "the loader knows the [fallback] keys");
#endif
  try {
    const hrsg::scenarios::Scenario sc = hrsg::scenarios::ParseScenario(text, source);
    HRSG_FUZZ_CHECK(!sc.name.empty(), "a loaded scenario has a name");
    HRSG_FUZZ_CHECK(std::isfinite(sc.duration_s) && sc.duration_s > 0.0, "duration_s > 0");
    HRSG_FUZZ_CHECK(std::isfinite(sc.dt_s) && sc.dt_s > 0.0, "dt_s > 0");
    HRSG_FUZZ_CHECK(sc.steps() >= 1, "at least one step");
    for (const auto* s : {&sc.setpoint_c, &sc.exhaust_temp_c, &sc.steam_flow_kg_s}) {
      HRSG_FUZZ_CHECK(!s->empty(), "every signal has a breakpoint");
      HRSG_FUZZ_CHECK(std::isfinite(s->At(0.0)) && std::isfinite(s->At(sc.duration_s)), "signals finite");
    }
    for (const auto& f : sc.faults) {
      HRSG_FUZZ_CHECK(std::isfinite(f.size) && f.size >= 0.0, "leak size finite, >= 0");
      HRSG_FUZZ_CHECK(f.end_s > f.start_s, "end after start");
    }
    HRSG_FUZZ_CHECK(std::isfinite(sc.LeakAt(0.5 * sc.duration_s)), "leak finite");
#if HRSG_FUZZ_PARAMETER_TABLES
    HRSG_FUZZ_CHECK(EveryValueValid(sc.supervisor.values, hrsg::supervisor::FindSupervisorParameter),
                    "every [supervisor] value valid for its key");
    HRSG_FUZZ_CHECK(EveryValueValid(sc.fallback.values, hrsg::estimators::FindFallbackParameter),
                    "every [fallback] value valid for its key");
#endif
  } catch (const hrsg::scenarios::ScenarioError& e) {
    const std::string what = e.what();
    HRSG_FUZZ_CHECK(what.rfind(source + ":", 0) == 0, "the error names the source");
    HRSG_FUZZ_CHECK(!e.message().empty(), "the error says what is wrong");
  }
  // Any other exception type escapes and aborts: the loader documents only ScenarioError.
  return 0;
}
