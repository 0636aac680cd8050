#pragma once
/// @file The tests' closed-loop drivers (hrsg::test_support), each fed
/// exactly as the run loop (supervisor/runner.cc, RunScenario) feeds it:
/// at step k (t = k dt) the plant's outputs are sampled by the scenario's
/// sensors (seeded by the scenario), the observation is built from those
/// measurements with the command applied over [t - dt, t], the command
/// computed at t is applied over [t, t + dt] with the scenario's inputs at t.
/// The plant starts at the steady state of the inputs at t = 0 on the
/// setpoint at t = 0 and the law tracks that steady command at k = 0.
///
///  - RunClosedLoop: a plant, the control law (tuners/control_law.h) and its
///    gains, fixed, scheduled per step or proposed by one tuner, with an
///    optional leak estimator; no supervisor, no input-quality monitor (the
///    loop of the estimator, tuner and law tests).
///  - RunSupervisedLoop: a plant and supervisor::ControlLoop around a
///    Supervisor the caller built (estimator, input quality, fallbacks,
///    events, logs), with the scenario's sensor faults: RunScenario's loop
///    with every step visible.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "estimators/leak_estimator.h"
#include "plant/plant.h"
#include "plant/sensor_faults.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "supervisor/loop.h"
#include "supervisor/runner.h"
#include "supervisor/supervisor.h"
#include "tuners/control_law.h"
#include "tuners/gains.h"
#include "tuners/tuner.h"

namespace hrsg::test_support {

/// What one step of RunClosedLoop saw and did.
struct LoopRecord {
  long k{0};
  double t_s{0.0};
  double r_c{0.0};                ///< setpoint at t_s
  plant::PlantOutputs truth;      ///< the plant at t_s (before this step's command acts)
  plant::Measurements m;          ///< sampled at t_s
  tuners::Observation obs;        ///< the observation at t_s (leak fields from the estimator, if any)
  tuners::Gains gains;            ///< gains the law used at t_s
  tuners::LawOutput law;          ///< the law's output at t_s
  double u_cmd_kg_s{0.0};         ///< command computed at t_s, applied over [t_s, t_s + dt]
  double leak_true_kg_s{0.0};     ///< truth.leak_kg_s: the leak acting over the step that ended at t_s
  double y_c{0.0};                ///< truth.y_c: the true outlet temperature at t_s
  double y_next_c{0.0};           ///< the true outlet temperature at t_s + dt (after the advance)
  estimators::LeakEstimatorOutput est;  ///< the estimator's output (default when there is none)
};

/// Per-step gains for step k (e.g. an aggressive or wandering schedule).
using GainSchedule = std::function<tuners::Gains(long k)>;
/// Changes the estimator's input before it is fed (fault injection).
using EstimatorInputHook = std::function<void(estimators::LeakEstimatorInput&)>;
/// Changes the observation before the tuner sees it (e.g. a stand-in estimate).
using ObservationHook = std::function<void(tuners::Observation&)>;

struct LoopOptions {
  /// The plant (kept by the caller; nullptr: a default plant::ReducedPlant).
  plant::Plant* plant{nullptr};
  /// Sensor parameters (default: the scenario's [sensors]); seeded by sc.seed.
  std::optional<plant::SensorParams> sensors{};
  /// The leak estimator, fed every step before the tuner (none: the
  /// observation's leak fields stay 0).
  std::optional<estimators::LeakEstimatorConfig> estimator{};
  EstimatorInputHook estimator_hook{};
  /// Where the gains come from, first set wins: a tuner (Propose on every
  /// step's observation, in control or not), a schedule, else `fixed`.
  tuners::GainTuner* tuner{nullptr};
  GainSchedule schedule{};
  std::optional<tuners::Gains> fixed{};  ///< default: tuners::BaselinePiGains()
  ObservationHook observe{};
  /// The law's parameters (default: ControlLawParams with the plant valve's range).
  std::optional<tuners::ControlLawParams> law{};
  /// Called after every step (the record is complete); false stops the run.
  std::function<bool(const LoopRecord&)> on_step{};
  /// false: records are passed to on_step only (long runs).
  bool keep_records{true};
};

/// Runs `sc` as the file comment says, one record per step.
/// @throws std::runtime_error naming the time on a plant failure.
std::vector<LoopRecord> RunClosedLoop(const scenarios::Scenario& sc, const LoopOptions& options = {});

/// What one step of RunSupervisedLoop saw and did.
struct SupervisedStep {
  long k{0};
  double t_s{0.0};
  double r_c{0.0};
  const plant::PlantOutputs* truth{nullptr};
  const plant::FaultedMeasurements* measured{nullptr};  ///< after the scenario's sensor faults
  const supervisor::StepOutput* out{nullptr};
  const supervisor::ControlLoop* loop{nullptr};          ///< quality(), estimator_output(), events() ...
};

struct SupervisedLoopOptions {
  /// The plant (kept by the caller; nullptr: a default plant::ReducedPlant).
  plant::Plant* plant{nullptr};
  /// Estimator configuration (RunScenario: LeakEstimatorConfigFor(plant name)).
  estimators::LeakEstimatorConfig estimator{};
  /// Output folder of the loop's logs ("": nothing written).
  std::string out_dir{};
  /// Called after every step, before the plant advances; false stops the run
  /// (the loop is still finished).
  std::function<bool(const SupervisedStep&)> on_step{};
};

/// RunScenario's loop (sensors and sensor faults of the scenario, input
/// quality from its noise, its [fallback] table) around `sup`; returns what
/// ControlLoop::Finish fills (events, KPIs, switch counts).
/// @throws std::runtime_error naming the time on a plant failure.
supervisor::RunResult RunSupervisedLoop(const scenarios::Scenario& sc, supervisor::Supervisor& sup,
                                        const SupervisedLoopOptions& options = {});

}  // namespace hrsg::test_support
