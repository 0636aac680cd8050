#include "formats/evidence.h"

#include "formats/json_rule.h"

namespace hrsg::formats {

using nlohmann::ordered_json;

Evidence& Evidence::Num(std::string_view key, double v) {
  j_[std::string(key)] = NumberJson<ordered_json>(v);
  return *this;
}

Evidence& Evidence::Num(std::string_view key, std::optional<double> v) {
  j_[std::string(key)] = v ? NumberJson<ordered_json>(*v) : ordered_json(nullptr);
  return *this;
}

Evidence& Evidence::Int(std::string_view key, std::int64_t v) {
  j_[std::string(key)] = v;
  return *this;
}

Evidence& Evidence::Bool(std::string_view key, bool v) {
  j_[std::string(key)] = v;
  return *this;
}

Evidence& Evidence::Str(std::string_view key, std::string_view v) {
  j_[std::string(key)] = std::string(v);
  return *this;
}

Evidence& Evidence::Obj(std::string_view key, const Evidence& child) {
  j_[std::string(key)] = child.j_;
  return *this;
}

Evidence& Evidence::Objs(std::string_view key, std::span<const Evidence> children) {
  ordered_json a = ordered_json::array();
  for (const Evidence& c : children) a.push_back(c.j_);
  j_[std::string(key)] = std::move(a);
  return *this;
}

Evidence& Evidence::Nums(std::string_view key, std::span<const double> v) {
  ordered_json a = ordered_json::array();
  for (const double x : v) a.push_back(NumberJson<ordered_json>(x));
  j_[std::string(key)] = std::move(a);
  return *this;
}

std::string Evidence::Text() const { return DumpJson(j_); }

}  // namespace hrsg::formats
