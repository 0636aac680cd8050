#pragma once
/// @file What every parameter table shares (the [supervisor] table,
/// supervisor/parameters.h; the [fallback] table,
/// estimators/fallback_parameters.h): a key as the scenario loader checks it,
/// the field of a struct it sets, the registry through which a table
/// declares its keys to the loader, and the Markdown rows of
/// docs/scenarios.md. The tables themselves belong to the components whose
/// structs the keys set; this library only reads their keys, so that it
/// never needs those structs.

#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

namespace hrsg::scenarios {

/// One key of a parameter table in a scenario, policy or fallback file: what
/// the loader checks a value against.
///
/// A key with `choices` (comma-separated names, e.g. "applied,command") is
/// written as one of those strings in TOML and held in a spec's values as
/// the name's index (an integer in [lo, hi] = [0, number of names - 1]); a
/// `boolean` key is written true or false and held as 1 or 0 (lo 0, hi 1,
/// integer); so specs, overlays and manifests stay numeric.
struct ParameterKey {
  const char* name;
  const char* unit;  ///< of the value: "s", "degC", "kg/s", "steps"; "-" for none
  double lo, hi;     ///< the valid range, both included
  bool integer;      ///< a whole number: a count, a 0/1 switch, a choice's index, a boolean
  const char* what;  ///< one-line meaning (in messages and docs/scenarios.md)
  const char* choices{nullptr};
  bool zero_is_off{false};  ///< 0 is valid too, outside [lo, hi]: the feature off
  bool boolean{false};      ///< TOML true or false (held as 1 or 0); lo 0, hi 1, integer
};
/// The names of a key with choices, in index order (empty for a numeric key).
std::vector<std::string> ParameterKeyChoices(const ParameterKey& key);
/// Empty if `value` is valid for `key`, else what is wrong with it, e.g.
/// "value 2 outside [0, 0.99] (predicted-cost: relative margin)".
std::string CheckParameterValue(const ParameterKey& key, double value);

/// The parameter tables a file may hold, each a TOML table of that name.
enum class ParameterSet {
  kSupervisor,  ///< [supervisor] (besides `policy`): supervisor/parameters.h
  kFallback,    ///< [fallback]: estimators/fallback_parameters.h
};
/// The TOML table's name: "supervisor", "fallback".
const char* ToString(ParameterSet set);

/// Every key the table `set` accepts, as its component declared them when
/// the program started (DeclareParameterKeys). A program without that
/// component (one of this library alone: its own tests) has none, and the
/// table may set none of them ([supervisor]: only `policy`).
const std::vector<ParameterKey>& DeclaredParameterKeys(ParameterSet set);
/// Makes DeclaredParameterKeys(set) return keys() (called on each use, so
/// that it may be a function-local static). The last declaration wins.
void DeclareParameterKeys(ParameterSet set, const std::vector<ParameterKey>& (*keys)());

/// A field of a struct T, read and written as a spec holds it: a number; an
/// int, a bool (0 or 1) or an enum (its choice's index) as a whole number.
template <class T>
struct ParameterField {
  double (*get)(const T&);
  void (*set)(T&, double);
};

namespace detail {
template <class V>
double ToParameterNumber(const V& v) {
  if constexpr (std::is_same_v<V, bool>) return v ? 1.0 : 0.0;
  else if constexpr (std::is_enum_v<V>) return static_cast<double>(static_cast<std::underlying_type_t<V>>(v));
  else return static_cast<double>(v);
}
template <class V>
V FromParameterNumber(double v) {
  if constexpr (std::is_floating_point_v<V>) return v;
  else if constexpr (std::is_same_v<V, bool>) return std::lround(v) != 0;
  else return static_cast<V>(std::lround(v));  // int, or an enum's index
}
}  // namespace detail

/// What a table's entry says of its key besides the field; whether the
/// value is a whole number follows from the field's type (MakeParameterKey).
struct ParameterRow {
  const char* name;
  const char* unit;
  double lo, hi;
  const char* what;
  const char* choices{nullptr};
  bool zero_is_off{false};
  bool boolean{false};  ///< TOML true/false: a bool field, lo 0, hi 1
};

/// The type of the field `Ref{}(t)` of a T.
template <class T, class Ref>
using ParameterFieldType = std::remove_cvref_t<decltype(Ref{}(std::declval<T&>()))>;

/// The ParameterField of the field `Ref{}(t)` of a T: `ref` is a captureless
/// lambda `[](auto& t) -> auto& { return t.field; }` (for a const T too).
/// The value set must be valid for the field's key (CheckParameterValue):
/// a whole number is rounded, not range-checked.
template <class T, class Ref>
ParameterField<T> MakeParameterField(Ref) {
  using V = ParameterFieldType<T, Ref>;
  static_assert(std::is_arithmetic_v<V> || std::is_enum_v<V>, "a parameter is a number, an int, a bool or an enum");
  return {[](const T& t) { return detail::ToParameterNumber(Ref{}(t)); },
          [](T& t, double v) { Ref{}(t) = detail::FromParameterNumber<V>(v); }};
}

/// The key of `row` for the field `Ref{}(t)` of a T (see MakeParameterField):
/// a whole number unless the field is a floating-point one.
/// @throws std::logic_error for a boolean row whose field is not a bool.
template <class T, class Ref>
ParameterKey MakeParameterKey(const ParameterRow& row, Ref) {
  using V = ParameterFieldType<T, Ref>;
  if (row.boolean && !(std::is_same_v<V, bool> && row.lo == 0.0 && row.hi == 1.0))
    throw std::logic_error(std::string(row.name) + ": a boolean key sets a bool field, range [0, 1]");
  return {row.name, row.unit, row.lo, row.hi, !std::is_floating_point_v<V>, row.what, row.choices, row.zero_is_off,
          row.boolean};
}

/// One entry of a parameter table: a key and the field it sets, in one of
/// the structs S... (distinct types) the table configures.
template <class... S>
struct ParameterEntry {
  ParameterKey key;
  std::variant<ParameterField<S>...> field;

  /// The value the field holds in `structs` (one of each S, in that order).
  double Get(const S&... structs) const {
    return std::visit(
        [&]<class T>(const ParameterField<T>& f) { return f.get(std::get<const T&>(std::tie(structs...))); }, field);
  }
  /// Sets the field in `structs` to `value` (valid for the key: see MakeParameterField).
  void Set(double value, S&... structs) const {
    std::visit([&]<class T>(const ParameterField<T>& f) { f.set(std::get<T&>(std::tie(structs...)), value); }, field);
  }
};

/// The entry of `name` in `table`, or nullptr.
template <class... S>
const ParameterEntry<S...>* FindParameter(const std::vector<ParameterEntry<S...>>& table, std::string_view name) {
  for (const auto& e : table)
    if (name == e.key.name) return &e;
  return nullptr;
}

/// The keys of `table` alone, in its order: what the table declares to the
/// loader (DeclareParameterKeys).
template <class... S>
std::vector<ParameterKey> ParameterKeys(const std::vector<ParameterEntry<S...>>& table) {
  std::vector<ParameterKey> keys;
  for (const auto& e : table) keys.push_back(e.key);
  return keys;
}

/// Empty if every field of `t` that a key of `table` sets is valid for its
/// key, else "KEY: <what is wrong>" for the first that is not.
template <class T, class... S>
std::string CheckParameterFields(const std::vector<ParameterEntry<S...>>& table, const T& t) {
  for (const auto& e : table) {
    const auto* f = std::get_if<ParameterField<T>>(&e.field);
    if (!f) continue;
    if (std::string err = CheckParameterValue(e.key, f->get(t)); !err.empty())
      return std::string(e.key.name) + ": " + err;
  }
  return {};
}

/// Sets every value of a spec of the table `set` in its field, each checked
/// against its entry first (the loader checked a loaded spec; one built in
/// code or read back from a manifest is checked here against the same entry).
/// @throws std::invalid_argument "<at>table 'SET': unknown key 'K'" or
/// "<at>key 'SET.K': <what is wrong>" (`at`: "FILE:LINE:COL: " or empty).
template <class... S>
void SetParameters(const std::vector<ParameterEntry<S...>>& table, ParameterSet set,
                   const std::map<std::string, double>& values, const std::string& at, S&... structs) {
  for (const auto& [name, v] : values) {
    const ParameterEntry<S...>* e = FindParameter(table, name);
    if (!e) throw std::invalid_argument(at + "table '" + ToString(set) + "': unknown key '" + name + "'");
    if (const std::string err = CheckParameterValue(e->key, v); !err.empty())
      throw std::invalid_argument(at + "key '" + ToString(set) + "." + name + "': " + err);
    e->Set(v, structs...);
  }
}

/// The two header lines of a key table in docs/scenarios.md.
std::string ParameterMarkdownHeader();
/// One row of it: key, type, range (with the unit), default, meaning.
std::string ParameterMarkdownRow(const ParameterKey& key, double default_value);
/// A row for every entry of `table`, the defaults being those of `structs`.
template <class... S>
std::string ParameterMarkdownRows(const std::vector<ParameterEntry<S...>>& table, const S&... structs) {
  std::string rows;
  for (const auto& e : table) rows += ParameterMarkdownRow(e.key, e.Get(structs...));
  return rows;
}

}  // namespace hrsg::scenarios
