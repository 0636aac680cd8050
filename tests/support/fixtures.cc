#include "tests/support/fixtures.h"

#include "tests/support/files.h"

#ifndef HRSG_TEST_SOURCE_DIR
#error "HRSG_TEST_SOURCE_DIR must name the repository root"
#endif

namespace hrsg::test_support {

namespace fs = std::filesystem;

fs::path SourceDir() { return fs::path(HRSG_TEST_SOURCE_DIR); }
fs::path FixturesDir() { return SourceDir() / "tests" / "data" / "fixtures"; }
fs::path GoldenDir() { return SourceDir() / "tests" / "data" / "golden"; }
fs::path ScenarioPath(const std::string& relative) { return SourceDir() / "scenarios" / relative; }

scenarios::Scenario LoadShippedScenario(const std::string& relative) {
  return scenarios::LoadScenario(ScenarioPath(relative).string());
}

tuners::Observation NominalObservation(double t_s) {
  tuners::Observation o;
  o.t_s = t_s;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.y_c = 515.2;
  o.e_c = -0.2;
  o.x2_c = 490.9;
  o.t_in_c = 495.0;
  o.t_gt_c = 530.0;
  o.steam_flow_kg_s = 65.0;
  o.u_applied_kg_s = 0.86;
  return o;
}

scenarios::Scenario SteadyScenario(double duration_s, std::uint64_t seed, double t_gt_c, double steam_flow_kg_s) {
  scenarios::Scenario sc;
  sc.name = "test-steady";
  sc.duration_s = duration_s;
  sc.dt_s = 1.0;
  sc.seed = seed;
  sc.setpoint_c = scenarios::Schedule({{0.0, 515.0}});
  sc.exhaust_temp_c = scenarios::Schedule({{0.0, t_gt_c}});
  sc.steam_flow_kg_s = scenarios::Schedule({{0.0, steam_flow_kg_s}});
  return sc;
}

void AddLeak(scenarios::Scenario& sc, double start_s, double size_kg_s, double ramp_s) {
  scenarios::FaultSpec f;
  f.kind = scenarios::FaultKind::kValveLeak;
  f.start_s = start_s;
  f.size = size_kg_s;
  f.ramp_s = ramp_s;
  sc.faults.push_back(f);
}

scenarios::Scenario SetpointStepScenario(double duration_s, double r0_c, double r1_c, double t_gt_c,
                                         double steam_flow_kg_s, std::uint64_t seed) {
  scenarios::Scenario sc = SteadyScenario(duration_s, seed, t_gt_c, steam_flow_kg_s);
  sc.name = "test-setpoint-step";
  sc.setpoint_c = scenarios::Schedule({{0.0, r0_c}, {sc.dt_s, r1_c}});
  return sc;
}

plant::SensorParams NoiseFreeSensors(double thermocouple_tau_s) {
  plant::SensorParams sp;
  sp.thermocouple_tau_s = thermocouple_tau_s;
  sp.temperature_noise_sd_c = 0.0;
  sp.exhaust_noise_sd_c = 0.0;
  sp.flow_noise_sd_kg_s = 0.0;
  return sp;
}

void MakeNoiseFree(scenarios::Scenario& sc) {
  sc.sensors.temperature_noise_sd_c = 0.0;
  sc.sensors.exhaust_noise_sd_c = 0.0;
  sc.sensors.flow_noise_sd_kg_s = 0.0;
}

std::optional<std::string> GeneratedBlock(const std::string& doc, const std::string& begin, const std::string& end) {
  const std::string text = Slurp(SourceDir() / doc);
  const size_t a = text.find(begin);
  if (a == std::string::npos) return std::nullopt;
  const size_t b = text.find(end, a + begin.size());
  if (b == std::string::npos) return std::nullopt;
  return text.substr(a + begin.size(), b - a - begin.size());
}

std::string KeysDiffer(const std::vector<scenarios::ParameterKey>& declared,
                       const std::vector<scenarios::ParameterKey>& table) {
  if (declared.size() != table.size())
    return "the loader has " + std::to_string(declared.size()) + " keys, the table " + std::to_string(table.size());
  auto same_text = [](const char* x, const char* y) { return (x == nullptr) == (y == nullptr) && (!x || std::string(x) == y); };
  for (size_t i = 0; i < table.size(); ++i) {
    const scenarios::ParameterKey& d = declared[i];
    const scenarios::ParameterKey& t = table[i];
    if (!same_text(d.name, t.name) || !same_text(d.unit, t.unit) || d.lo != t.lo || d.hi != t.hi ||
        d.integer != t.integer || d.boolean != t.boolean || d.zero_is_off != t.zero_is_off ||
        !same_text(d.choices, t.choices))
      return std::string("key ") + std::to_string(i) + " (" + t.name + ") differs";
  }
  return {};
}

}  // namespace hrsg::test_support
