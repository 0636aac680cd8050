#pragma once
/// @file Shared test fixtures (hrsg::test_support): where the repository's
/// data lives, observations, and the small scenarios the closed-loop tests
/// are built on.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "tuners/tuner.h"

namespace hrsg::test_support {

/// The repository root the tests were built from (HRSG_SOURCE_DIR).
std::filesystem::path SourceDir();
/// tests/data/fixtures (reference data: IAPWS-97 tables, network references).
std::filesystem::path FixturesDir();
/// tests/data/golden (the committed golden traces, tests/data/golden/README.md).
std::filesystem::path GoldenDir();
/// scenarios/<relative> under the root, e.g. ScenarioPath("leak_step.toml").
std::filesystem::path ScenarioPath(const std::string& relative);
/// The shipped scenario scenarios/<relative>, loaded.
scenarios::Scenario LoadShippedScenario(const std::string& relative);

/// The nominal operating point, measured, at t_s: setpoint 515 degC, outlet
/// 515.2 (e = -0.2), x2 490.9, t_in 495, T_gt 530, 65 kg/s, u 0.86 kg/s, dt 1 s,
/// no leak estimate, valid.
tuners::Observation NominalObservation(double t_s = 1.0);

/// A scenario with constant setpoint 515 degC, constant inputs and no fault,
/// dt 1 s, the default [sensors].
scenarios::Scenario SteadyScenario(double duration_s, std::uint64_t seed, double t_gt_c = 530.0,
                                   double steam_flow_kg_s = 65.0);

/// Adds a valve leak of `size_kg_s` from `start_s`, grown over `ramp_s`.
void AddLeak(scenarios::Scenario& sc, double start_s, double size_kg_s, double ramp_s = 0.0);

/// SteadyScenario with a setpoint step: the loop starts settled on `r0_c`
/// at t = 0 and the setpoint is `r1_c` from the next step (t = dt) on, as a
/// shipped scenario's setpoint step reaches the run loop.
scenarios::Scenario SetpointStepScenario(double duration_s, double r0_c, double r1_c, double t_gt_c = 530.0,
                                         double steam_flow_kg_s = 65.0, std::uint64_t seed = 1);

/// Sensors without noise (the thermocouple lag kept, `tau_s`).
plant::SensorParams NoiseFreeSensors(double thermocouple_tau_s = 5.0);

/// Puts noise-free sensors into the scenario's [sensors] (the lag kept).
void MakeNoiseFree(scenarios::Scenario& sc);

/// The text of the repository file `doc` (e.g. "docs/scenarios.md") between
/// the marker `begin` and the marker `end` (both excluded), the block a
/// command generates and a test compares; nullopt if a marker is missing.
std::optional<std::string> GeneratedBlock(const std::string& doc, const std::string& begin, const std::string& end);

/// Empty if the keys the scenario loader was given (`declared`) are the
/// table's (`table`: scenarios::ParameterKeys of it), field by field, in
/// order; else the first difference.
std::string KeysDiffer(const std::vector<scenarios::ParameterKey>& declared,
                       const std::vector<scenarios::ParameterKey>& table);

}  // namespace hrsg::test_support
