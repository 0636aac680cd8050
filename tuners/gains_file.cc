#include "tuners/gains_file.h"

#include <toml++/toml.h>

#include "scenarios/toml_file.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string_view>

namespace hrsg::tuners {

Gains LoadPiTunedGains(const std::string& path) {
  const toml::table doc = scenarios::ParseTomlFile(path);
  const toml::table* tbl = doc["gains"].as_table();
  if (!tbl) throw std::runtime_error(path + ": missing table [gains] (keys kp, ki, kff)");
  static const char* const kKeys[] = {"kp", "ki", "kff"};
  for (const auto& [key, node] : *tbl) {
    const std::string_view name = key.str();  // clang 14 cannot capture a structured binding
    if (std::find_if(std::begin(kKeys), std::end(kKeys), [&](const char* k) { return name == k; }) == std::end(kKeys))
      throw std::runtime_error(path + ":" + std::to_string(node.source().begin.line) + ": unknown key 'gains." +
                               std::string(name) + "'");
  }
  double v[3];
  for (int i = 0; i < 3; ++i) {
    const toml::node* node = tbl->get(kKeys[i]);
    const std::string key = std::string("gains.") + kKeys[i];
    if (!node) throw std::runtime_error(path + ": missing key '" + key + "'");
    const std::string at = path + ":" + std::to_string(node->source().begin.line) + ": key '" + key + "'";
    if (!(node->is_floating_point() || node->is_integer())) throw std::runtime_error(at + " must be a number");
    v[i] = *node->value<double>();
    if (!std::isfinite(v[i])) throw std::runtime_error(at + " must be finite");
  }
  const Gains g{v[0], v[1], v[2]};
  const GainEnvelope env{};
  if (!env.Contains(g)) {
    const std::string why = env.Violation(g);
    const std::string key = why.substr(0, why.find_first_of("=<> "));
    throw std::runtime_error(path + ": key 'gains." + key + "' outside the default gain envelope: " + why);
  }
  return g;
}

}  // namespace hrsg::tuners
