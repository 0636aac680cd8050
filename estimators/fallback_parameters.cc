#include "estimators/fallback_parameters.h"

#include <stdexcept>

#include "estimators/input_quality.h"
#include "estimators/outlet_substitute.h"

namespace hrsg::estimators {

namespace {

using scenarios::ParameterRow;

/// An entry for the field `Ref{}(t)` of a T: `ref` is a captureless lambda
/// `[](auto& t) -> auto& { return t.field; }` (for a const T too).
template <class T, class Ref>
FallbackParameter Entry(const ParameterRow& row, Ref ref) {
  return {scenarios::MakeParameterKey<T>(row, ref), scenarios::MakeParameterField<T>(ref)};
}
template <class Ref>
FallbackParameter Ladder(const ParameterRow& row, Ref ref) {
  return Entry<FallbackConfig>(row, ref);
}
template <class Ref>
FallbackParameter Substitute(const ParameterRow& row, Ref ref) {
  return Entry<OutletSubstituteConfig>(row, ref);
}

constexpr double kDay = 86400.0;

std::vector<FallbackParameter> Table() {
  // Why each default is what it is: the comments of the fields
  // (estimators/input_quality.h FallbackConfig, estimators/outlet_substitute.h
  // OutletSubstituteConfig) and docs/reliability.md R3. The ranges are
  // physical, as the [supervisor] table's: what a unit of this class could
  // need, narrow enough that a value in the wrong unit is refused.
  return {
      // ---- the ladder (FallbackConfig)
      // Up to a day: a hold of the last good command (0: none) that long is
      // no longer a hold but an unattended loop.
      Ladder({"t_hold_s", "s", 0.0, kDay, "longest hold of the last good command before the next level"},
             [](auto& f) -> auto& { return f.t_hold_s; }),
      // At least the one step that shows y good again; at most a day of 1 s steps.
      Ladder({"operator_clear_steps", "steps", 1.0, kDay,
              "consecutive usable y steps before the operator level clears"},
             [](auto& f) -> auto& { return f.operator_clear_steps; }),
      Ladder({"substitute", "-", 0.0, 1.0,
              "after the hold, close the loop on the reduced model's estimate of y (PI forced) instead of calling the "
              "operator",
              nullptr, false, true},
             [](auto& f) -> auto& { return f.substitute; }),
      // Up to a day, as the hold (0: straight to the operator after the hold).
      Ladder({"substitute_max_s", "s", 0.0, kDay, "longest time on the substitute, from the end of the hold"},
             [](auto& f) -> auto& { return f.t_substitute_max_s; }),
      // ---- the substitute for y (OutletSubstituteConfig)
      // At least the 1 s control step (a shorter one only follows the noise),
      // at most a day.
      Substitute({"substitute_bias_filter_s", "s", 1.0, kDay, "time constant of the substitute's bias filter"},
                 [](auto& s) -> auto& { return s.bias_filter_s; }),
      // The envelope lies inside what the scenario's signals may be (the
      // loader's steam-flow and exhaust ranges, docs/scenarios.md): 5..150
      // kg/s keeps the model's division by the flow away from 0.
      Substitute({"substitute_min_flow_kg_s", "kg/s", 5.0, 150.0,
                  "the steam-flow envelope the model is trusted in: its lower end, below substitute_max_flow_kg_s"},
                 [](auto& s) -> auto& { return s.min_steam_flow_kg_s; }),
      Substitute({"substitute_max_flow_kg_s", "kg/s", 5.0, 150.0,
                  "the steam-flow envelope the model is trusted in: its upper end"},
                 [](auto& s) -> auto& { return s.max_steam_flow_kg_s; }),
      Substitute({"substitute_min_exhaust_c", "degC", 300.0, 700.0,
                  "the exhaust envelope the model is trusted in: its lower end, below substitute_max_exhaust_c"},
                 [](auto& s) -> auto& { return s.min_exhaust_c; }),
      Substitute({"substitute_max_exhaust_c", "degC", 300.0, 700.0,
                  "the exhaust envelope the model is trusted in: its upper end"},
                 [](auto& s) -> auto& { return s.max_exhaust_c; }),
      // Up to a minute: against the final superheater's ~90 s lag a longer
      // held input is a lost channel, not a missing sample.
      Substitute({"substitute_max_coast_s", "s", 0.0, 60.0,
                  "longest run of steps over which a missing x2, T_gt or flow sample is replaced by its last usable "
                  "value (0: none)"},
                 [](auto& s) -> auto& { return s.max_coast_s; }),
  };
}

/// The keys alone, as the scenario loader reads them.
const std::vector<scenarios::ParameterKey>& LoaderKeys() {
  static const std::vector<scenarios::ParameterKey> keys = scenarios::ParameterKeys(FallbackParameters());
  return keys;
}

// The loader's [fallback] keys are this table's, from the start of every
// program that links it (every program that builds the fallback does:
// FallbackConfig::Validate is built on this file).
[[maybe_unused]] const bool kDeclared =
    (scenarios::DeclareParameterKeys(scenarios::ParameterSet::kFallback, &LoaderKeys), true);

}  // namespace

const std::vector<FallbackParameter>& FallbackParameters() {
  static const std::vector<FallbackParameter> table = Table();
  return table;
}

const FallbackParameter* FindFallbackParameter(std::string_view key) {
  return scenarios::FindParameter(FallbackParameters(), key);
}

void SetFallbackParameters(const std::map<std::string, double>& values, FallbackConfig& fallback,
                           OutletSubstituteConfig& substitute, const std::string& at) {
  scenarios::SetParameters(FallbackParameters(), scenarios::ParameterSet::kFallback, values, at, fallback,
                           substitute);
  // The rules between keys (a minimum below its maximum, with the value of a
  // key left out), and the fields no key sets, named at the table.
  if (auto e = fallback.Validate(); !e.empty()) throw std::invalid_argument(at + "table 'fallback': " + e);
  if (auto e = substitute.Validate(); !e.empty()) throw std::invalid_argument(at + "table 'fallback': " + e);
}

std::string CheckParameterFields(const FallbackConfig& fallback) {
  return scenarios::CheckParameterFields(FallbackParameters(), fallback);
}
std::string CheckParameterFields(const OutletSubstituteConfig& substitute) {
  return scenarios::CheckParameterFields(FallbackParameters(), substitute);
}

std::string FallbackParametersMarkdown() {
  return scenarios::ParameterMarkdownHeader() +
         scenarios::ParameterMarkdownRows(FallbackParameters(), FallbackConfig{}, OutletSubstituteConfig{});
}

}  // namespace hrsg::estimators
