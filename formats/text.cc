#include "formats/text.h"

#include <charconv>
#include <cmath>

#include <nlohmann/json.hpp>

namespace hrsg::formats {

const char* NonFiniteName(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
  return nullptr;
}

void AppendNumber(std::string& out, double v) {
  if (const char* name = NonFiniteName(v)) {
    out += name;
    return;
  }
  char buf[32];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  if (ec != std::errc()) {  // cannot happen for a finite double in 32 bytes
    out += "NaN";
    return;
  }
  out.append(buf, ptr);
}

void AppendCsvField(std::string& out, std::string_view s) {
  if (s.find_first_of(",\"\r\n") == std::string_view::npos) {
    out += s;
    return;
  }
  out += '"';
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

std::string CsvField(std::string_view s) {
  std::string out;
  AppendCsvField(out, s);
  return out;
}

std::string JsonString(std::string_view s) {
  // nlohmann's serializer does the escaping; error_handler_t::replace turns
  // invalid UTF-8 into U+FFFD instead of throwing.
  return nlohmann::json(std::string(s)).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string TrimBlanks(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return std::string(s.substr(b, e - b + 1));
}

}  // namespace hrsg::formats
