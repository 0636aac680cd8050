#include "plant/sensor_faults.h"

#include <cmath>
#include <limits>

namespace hrsg::plant {

double& ChannelRef(Measurements& m, scenarios::SensorChannel c) {
  switch (c) {
    case scenarios::SensorChannel::kY: return m.y_c;
    case scenarios::SensorChannel::kX2: return m.x2_c;
    case scenarios::SensorChannel::kTin: return m.t_in_c;
    case scenarios::SensorChannel::kTgt: return m.t_gt_c;
    case scenarios::SensorChannel::kSteamFlow: return m.steam_flow_kg_s;
  }
  return m.y_c;
}

SensorFaultInjector::SensorFaultInjector(const std::vector<scenarios::FaultSpec>& faults) {
  for (const auto& f : faults)
    if (scenarios::IsSensorFault(f.kind)) faults_.push_back({f, false, 0.0});
}

FaultedMeasurements SensorFaultInjector::Apply(double t_s, double dt_s, const Measurements& clean) {
  using scenarios::FaultKind;
  FaultedMeasurements out;
  out.m = clean;
  for (Active& a : faults_) {
    const scenarios::FaultSpec& f = a.spec;
    const bool spike = f.kind == FaultKind::kSensorSpike;
    const bool on = spike ? (t_s >= f.start_s && t_s < f.start_s + dt_s) : (t_s >= f.start_s && t_s < f.end_s);
    if (!on) continue;
    out.any_fault = true;
    const int ci = static_cast<int>(f.channel);
    double& v = ChannelRef(out.m, f.channel);
    switch (f.kind) {
      case FaultKind::kSensorNaN: v = std::numeric_limits<double>::quiet_NaN(); break;
      case FaultKind::kSensorInf: v = f.sign < 0 ? -std::numeric_limits<double>::infinity()
                                                 : std::numeric_limits<double>::infinity(); break;
      case FaultKind::kSensorOutOfRange: v = f.value; break;
      case FaultKind::kSensorFrozen:
        if (!a.captured) {
          a.frozen_value = v;
          a.captured = true;
        }
        v = a.frozen_value;
        break;
      case FaultKind::kSensorSpike: v += f.size; break;
      case FaultKind::kSensorDrift: v += f.rate_per_s * (t_s - f.start_s); break;
      case FaultKind::kSensorDropout:
        v = std::numeric_limits<double>::quiet_NaN();
        out.present[static_cast<size_t>(ci)] = false;
        break;
      case FaultKind::kValveLeak: break;
    }
  }
  return out;
}

}  // namespace hrsg::plant
