#pragma once
/// @file The one rule for non-finite numbers in every JSON file hrsg writes
/// (reliability test T37, docs/logging.md "Non-finite values"): a finite
/// double is a JSON number (shortest round trip); NaN, +Inf and -Inf are the
/// strings "NaN", "Infinity" and "-Infinity" (NonFiniteName(), the same
/// tokens as the CSV logs), so every file passes a strict JSON parser and no
/// value is silently turned into null. null keeps one meaning only: "no
/// value" (an empty optional: a run that never settled, no alarm raised).
///
/// Writers build nlohmann JSON as usual and call StringifyNonFinite() on the
/// root just before dump() (nlohmann itself would write null), or DumpJson(),
/// which does both. Readers take a number through DoubleFromJson(), which
/// accepts both forms.

#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "formats/text.h"

namespace hrsg::formats {

/// v as JSON under the rule: a number, or "NaN" / "Infinity" / "-Infinity".
template <class Json = nlohmann::ordered_json>
Json NumberJson(double v) {
  if (const char* name = NonFiniteName(v)) return Json(name);
  return Json(v);
}

/// Replaces every non-finite floating-point value in `j` (recursively) by
/// its string name. Finite numbers, strings, null, booleans are unchanged.
template <class Json>
void StringifyNonFinite(Json& j) {
  if (j.is_object() || j.is_array()) {
    for (auto& child : j) StringifyNonFinite(child);
  } else if (j.is_number_float()) {
    if (const char* name = NonFiniteName(j.template get<double>())) j = name;
  }
}

/// `j` as text under the rule (a copy with StringifyNonFinite applied), with
/// invalid UTF-8 in strings replaced by U+FFFD. indent < 0: one line.
template <class Json>
std::string DumpJson(Json j, int indent = -1) {
  StringifyNonFinite(j);
  return j.dump(indent, ' ', false, Json::error_handler_t::replace);
}

/// A number read under the rule: a JSON number, or one of the three names.
/// nullopt for null, a missing value or anything else (another string, a bool).
template <class Json>
std::optional<double> DoubleFromJson(const Json& j) {
  if (j.is_number()) return j.template get<double>();
  if (j.is_string()) {
    const std::string& s = j.template get_ref<const std::string&>();
    if (s == "NaN") return std::numeric_limits<double>::quiet_NaN();
    if (s == "Infinity") return std::numeric_limits<double>::infinity();
    if (s == "-Infinity") return -std::numeric_limits<double>::infinity();
  }
  return std::nullopt;
}

}  // namespace hrsg::formats
