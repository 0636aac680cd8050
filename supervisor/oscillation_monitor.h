#pragma once
/// @file Oscillation monitor of the control loop (Hagglund's load-disturbance
/// and oscillation detector, "A control-loop performance monitor", Control
/// Eng. Practice 3(11), 1995). The measured error is low-pass filtered; the
/// integral of its absolute value between two zero crossings (one half-wave)
/// is compared with the IAE of a half-wave of a sine of the acceptable
/// amplitude a at the loop's oscillation period T,
///
///   IAE_lim = integral over T/2 of a |sin(2 pi t / T)| dt = a T / pi;
///
/// a half-wave above it is a "large" one, and `count` large half-waves within
/// count x T (at least half the rate of a sustained oscillation, two per
/// period) is an oscillation. One disturbance gives one or two large
/// half-waves (the excursion and, in a well-damped loop, a smaller
/// overshoot), so disturbances are not oscillations. Sign convention: e = r -
/// y_meas; only |e| enters.

#include <deque>
#include <string>

namespace hrsg::supervisor {

/// Parameters (docs/supervisor.md, "Oscillation monitor", gives each value's reason).
struct OscillationMonitorParams {
  double filter_s{10.0};      ///< first-order filter of the measured error [s]
  double amplitude_c{0.03};   ///< acceptable oscillation amplitude a [degC]
  double period_s{100.0};     ///< oscillation period T the limit is scaled to [s]
  int count{6};               ///< large half-waves within count x T that make an oscillation
  /// Empty if valid, else "field: value (expected ...)".
  std::string Validate() const;
};

/// One large half-wave.
struct HalfWave {
  double t_end_s{0.0};     ///< time of the zero crossing that ended it [s]
  double duration_s{0.0};  ///< from the previous crossing [s]
  double iae_c_s{0.0};     ///< integral of |filtered e| over it [degC s]
};

class OscillationMonitor {
 public:
  /// @throws std::invalid_argument if the parameters are invalid.
  explicit OscillationMonitor(OscillationMonitorParams params = {});
  /// One sample of the measured error at t_s, held over dt_s; a non-finite
  /// sample or step is skipped (the filter keeps its value). True while the
  /// large half-waves in the window number at least `count` (the caller acts
  /// and calls Reset()).
  bool Update(double t_s, double e_c, double dt_s);
  /// Forget everything (a new loop: another tuner drives, or the setpoint moved).
  void Reset();
  /// Stretches the period the limit and the window are scaled to by
  /// `scale` >= 1 (the loop slows as the steam flow falls: the supervisor
  /// passes ref_flow / flow, docs/supervisor.md); 1 restores the parameters'
  /// period. A non-finite or smaller value is taken as 1. Half-waves already
  /// counted stay counted.
  void SetPeriodScale(double scale);
  double period_s() const { return period_s_; }
  /// Large half-waves within the window, oldest first.
  const std::deque<HalfWave>& large_half_waves() const { return waves_; }
  double iae_limit_c_s() const { return iae_limit_c_s_; }
  double window_s() const { return params_.count * period_s_; }
  const OscillationMonitorParams& params() const { return params_; }

 private:
  OscillationMonitorParams params_;
  double iae_limit_c_s_{0.0};
  double period_s_{0.0};  ///< params_.period_s x the period scale
  bool primed_{false};
  double filtered_c_{0.0};
  int sign_{0};
  double iae_c_s_{0.0};
  double since_crossing_s_{0.0};
  std::deque<HalfWave> waves_;
};

}  // namespace hrsg::supervisor
