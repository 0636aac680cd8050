#include "scenarios/parameter_key.h"

#include <cstdio>
#include <sstream>
#include <string_view>

namespace hrsg::scenarios {

namespace {

using KeysFn = const std::vector<ParameterKey>& (*)();
constexpr int kParameterSets = 2;  // every ParameterSet, by index
static_assert(static_cast<int>(ParameterSet::kFallback) + 1 == kParameterSets, "one slot per ParameterSet");
constinit KeysFn g_declared_keys[kParameterSets] = {};  // set by DeclareParameterKeys

std::string NumberText(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

/// A number as the docs write it: 6 significant digits, exponents without
/// "+" or leading zeros (1e-6, 1e7).
std::string DocNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  std::string s(buf);
  const auto e = s.find('e');
  if (e == std::string::npos) return s;
  std::string mant = s.substr(0, e), exp = s.substr(e + 1);
  const bool neg = !exp.empty() && exp[0] == '-';
  if (!exp.empty() && (exp[0] == '-' || exp[0] == '+')) exp.erase(0, 1);
  while (exp.size() > 1 && exp[0] == '0') exp.erase(0, 1);
  return mant + "e" + (neg ? "-" : "") + exp;
}

std::string Quoted(const std::string& s) { return "`\"" + s + "\"`"; }

}  // namespace

std::vector<std::string> ParameterKeyChoices(const ParameterKey& key) {
  std::vector<std::string> names;
  if (!key.choices) return names;
  std::string_view rest(key.choices);
  while (true) {
    const auto comma = rest.find(',');
    names.emplace_back(rest.substr(0, comma));
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  return names;
}

std::string CheckParameterValue(const ParameterKey& key, double v) {
  const std::string what = std::string(" (") + key.what + ")";
  if (key.zero_is_off && v == 0.0) return {};
  if (!(v >= key.lo && v <= key.hi)) {
    std::string unit = std::string(key.unit) == "-" ? std::string() : std::string(" ") + key.unit;
    return "value " + NumberText(v) + " outside [" + NumberText(key.lo) + ", " + NumberText(key.hi) + "]" + unit +
           (key.zero_is_off ? " and not 0 (off)" : "") + what;
  }
  if (key.integer && v != std::round(v)) return "value " + NumberText(v) + " is not a whole number" + what;
  return {};
}

const char* ToString(ParameterSet set) {
  switch (set) {
    case ParameterSet::kSupervisor: return "supervisor";
    case ParameterSet::kFallback: return "fallback";
  }
  return "unknown";
}

const std::vector<ParameterKey>& DeclaredParameterKeys(ParameterSet set) {
  static const std::vector<ParameterKey> none;
  const KeysFn keys = g_declared_keys[static_cast<int>(set)];
  return keys ? keys() : none;
}

void DeclareParameterKeys(ParameterSet set, const std::vector<ParameterKey>& (*keys)()) {
  g_declared_keys[static_cast<int>(set)] = keys;
}

std::string ParameterMarkdownHeader() { return "| key | type | range | default | what |\n|---|---|---|---|---|\n"; }

std::string ParameterMarkdownRow(const ParameterKey& k, double def) {
  const std::string unit = std::string(k.unit) == "-" ? std::string() : std::string(" ") + k.unit;
  std::string type, range, def_text;
  if (k.choices) {
    const std::vector<std::string> names = ParameterKeyChoices(k);
    type = "string";
    for (size_t i = 0; i < names.size(); ++i)
      range += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + Quoted(names[i]);
    def_text = Quoted(names.at(static_cast<size_t>(std::lround(def))));
  } else if (k.boolean) {
    type = "boolean";
    range = "true, false";
    def_text = def != 0.0 ? "true" : "false";
  } else {
    type = k.integer ? "integer" : "number";
    range = k.integer && k.lo == 0.0 && k.hi == 1.0 ? "0 or 1" : DocNumber(k.lo) + ".." + DocNumber(k.hi) + unit;
    if (k.zero_is_off) range = "0, or " + range;
    def_text = DocNumber(def);
  }
  return "| `" + std::string(k.name) + "` | " + type + " | " + range + " | " + def_text + " | " + k.what + " |\n";
}

}  // namespace hrsg::scenarios
