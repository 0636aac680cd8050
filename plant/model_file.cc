#include "plant/model_file.h"

#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <toml++/toml.h>

#include "scenarios/toml_file.h"

namespace hrsg::plant {
namespace {

struct Field {
  const char* key;
  double ReducedModelParams::*member;
};

constexpr std::array<Field, 7> kFields{{
    {"k1_kg_s", &ReducedModelParams::k1_kg_s},
    {"t_ref_c", &ReducedModelParams::t_ref_c},
    {"k2_per_kg", &ReducedModelParams::k2_per_kg},
    {"k3_per_kg", &ReducedModelParams::k3_per_kg},
    {"theta_evap_c", &ReducedModelParams::theta_evap_c},
    {"inlet_rate_mass_kg", &ReducedModelParams::inlet_rate_mass_kg},
    {"t_spray_c", &ReducedModelParams::t_spray_c},
}};

std::string Where(const std::string& path, const toml::source_region& src) {
  return path + ":" + std::to_string(src.begin.line);
}

}  // namespace

ReducedModelParams LoadReducedModelParams(const std::string& path) {
  const toml::table doc = scenarios::ParseTomlFile(path);
  const toml::table* tbl = doc["reduced_model"].as_table();
  if (!tbl) throw std::runtime_error(path + ": missing table [reduced_model]");
  for (const auto& [key, node] : *tbl) {
    bool known = false;
    for (const auto& f : kFields) known = known || key.str() == f.key;
    if (!known)
      throw std::runtime_error(Where(path, node.source()) + ": unknown key 'reduced_model." + std::string(key.str()) +
                               "'");
  }
  ReducedModelParams p;
  for (const auto& f : kFields) {
    const toml::node* node = tbl->get(f.key);
    if (!node) throw std::runtime_error(path + ": missing key 'reduced_model." + f.key + "'");
    const auto v = node->value<double>();  // integers convert too
    if (!v || !(node->is_floating_point() || node->is_integer()))
      throw std::runtime_error(Where(path, node->source()) + ": key 'reduced_model." + f.key + "' must be a number");
    p.*(f.member) = *v;
  }
  if (const std::string err = p.Validate(); !err.empty()) {
    const std::string key = err.substr(0, err.find(':'));
    const toml::node* node = tbl->get(key);
    throw std::runtime_error((node ? Where(path, node->source()) : path) + ": reduced_model." + err);
  }
  return p;
}

void WriteReducedModelParams(const std::string& path, const ReducedModelParams& params, const std::string& comment) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot write file");
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) out << "# " << line << "\n";
  out << "[reduced_model]\n";
  char buf[64];
  for (const auto& f : kFields) {
    std::snprintf(buf, sizeof buf, "%.17g", params.*(f.member));
    std::string v = buf;
    if (v.find_first_of(".eEn") == std::string::npos) v += ".0";  // keep TOML floats floats
    out << f.key << " = " << v << "\n";
  }
  if (!out) throw std::runtime_error(path + ": write failed");
}

}  // namespace hrsg::plant
