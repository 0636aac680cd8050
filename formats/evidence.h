#pragma once
/// @file The evidence of one logged event (events.csv's `evidence` column,
/// docs/logging.md): a JSON object built key by key on nlohmann-json, its
/// numbers under the rule of formats/json_rule.h ("NaN", "Infinity",
/// "-Infinity" as strings; null only for "no value"), its strings escaped by
/// the serializer (control characters as \n or \u00XX, invalid UTF-8 as
/// U+FFFD). Keys keep the order they were added in, so a decision log's
/// bytes depend only on the decision.
///
///   const std::string ev = formats::Evidence()
///       .Num("f_hat_kg_s", f).Num("threshold", h).Str("cause", why).Text();

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace hrsg::formats {

class Evidence {
 public:
  /// A number: finite as a JSON number, else its name as a string.
  Evidence& Num(std::string_view key, double v);
  /// A number that may not exist: null when empty.
  Evidence& Num(std::string_view key, std::optional<double> v);
  Evidence& Int(std::string_view key, std::int64_t v);
  Evidence& Bool(std::string_view key, bool v);
  Evidence& Str(std::string_view key, std::string_view v);
  /// A nested object.
  Evidence& Obj(std::string_view key, const Evidence& child);
  /// An array of objects.
  Evidence& Objs(std::string_view key, std::span<const Evidence> children);
  /// An array of numbers, each under the rule.
  Evidence& Nums(std::string_view key, std::span<const double> v);

  /// The object as one line of strict JSON.
  std::string Text() const;

 private:
  nlohmann::ordered_json j_ = nlohmann::ordered_json::object();
};

}  // namespace hrsg::formats
