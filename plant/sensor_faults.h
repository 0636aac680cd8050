#pragma once
/// @file Sensor faults of a scenario (scenarios/scenario.h, kinds sensor_*)
/// applied to the clean measurements of one step. Each fault acts on one
/// channel while start_s <= t < end_s:
///   sensor_nan           the reading is NaN
///   sensor_inf           the reading is sign * Inf
///   sensor_out_of_range  the reading is `value` (the channel's unit)
///   sensor_frozen        the reading stays at the clean value of the first
///                        faulty step (a stuck sample-and-hold)
///   sensor_spike         `size` is added to one sample: the first step at or
///                        after start_s (start_s <= t < start_s + dt)
///   sensor_drift         rate_per_s * (t - start_s) is added
///   sensor_dropout       no sample: the reading is missing (NaN, present false)
/// Several faults on one channel apply in file order. Valve leaks are not
/// sensor faults and are ignored here. Deterministic: the only state is the
/// value each frozen fault captured.

#include <array>
#include <vector>

#include "plant/sensors.h"
#include "scenarios/scenario.h"

namespace hrsg::plant {

/// Channels in the order of scenarios::SensorChannel: y, x2, t_in, t_gt, steam_flow.
constexpr int kSensorChannels = 5;

struct FaultedMeasurements {
  Measurements m;
  std::array<bool, kSensorChannels> present{true, true, true, true, true};  ///< false: no sample this step
  bool any_fault{false};  ///< some sensor fault acted this step
};

class SensorFaultInjector {
 public:
  /// Keeps the sensor faults of `faults` (others ignored).
  explicit SensorFaultInjector(const std::vector<scenarios::FaultSpec>& faults);
  /// The measurements the controller receives at t_s, a step of dt_s.
  FaultedMeasurements Apply(double t_s, double dt_s, const Measurements& clean);
  bool empty() const { return faults_.empty(); }

 private:
  struct Active {
    scenarios::FaultSpec spec;
    bool captured{false};
    double frozen_value{0.0};
  };
  std::vector<Active> faults_;
};

/// The channel's value in a Measurements (by scenarios::SensorChannel).
double& ChannelRef(Measurements& m, scenarios::SensorChannel c);

}  // namespace hrsg::plant
