#pragma once
/// @file The leak estimator: residual -> normalised statistic -> CUSUM gate
/// -> alarm logic -> size.
///
///   r_k    = unexplained spray of the desuperheater balance [kg/s] (residual.h)
///   eps_k  = A(q) r_k / A(1)      whitened, DC-normalised [kg/s], sd sigma_eps
///   z_k    = clamp(eps_k / sigma_eps, -c, c)     c = kappa + clip_fraction h
///   S_k    = max(0, S_{k-1} + z_k - kappa)       kappa = delta / 2,  delta = f_design / sigma_eps
///   h      from the target ARL0 (cusum.h, default exact, 30 days at 1 s)
///   f_hat  = random-walk Kalman filter on eps (leak_sizer.h)
///
/// Alarm logic: raised when S crosses h (the CUSUM then restarts, as in the
/// ARL convention, and keeps running); held at least min_alarm_duration_s;
/// cleared when f_hat + 2 sd stays below clear_level_kg_s for clear_delay_s
/// (and, when require_acknowledge, after Acknowledge()). At a raise the sizer
/// variance is inflated so that f_hat converges on the new level quickly.
///
/// Invalid input (flag false, non-finite or implausible values, dt off the
/// nominal step) freezes the statistic, the sizer and the alarm timers: no
/// bad sample ever feeds them, and after the gap the residual re-warms.

#include <optional>
#include <string>
#include <string_view>

#include "estimators/cusum.h"
#include "estimators/leak_estimate.h"
#include "estimators/leak_sizer.h"
#include "estimators/residual.h"
#include "estimators/variance_monitor.h"

namespace hrsg::estimators {

struct LeakEstimatorConfig {
  ResidualConfig residual;
  LeakSizerConfig sizer;
  /// Target mean time between false alarms [samples] (2.592e6: 30 days at 1 s), > 10.
  double target_arl0_samples{2.592e6};
  /// Smallest leak the detector is designed for f_design [kg/s], > 0: sets
  /// delta = f_design / sigma_eps and kappa = delta / 2. Slow model-mismatch
  /// biases well below f_design / 2 cannot accumulate in S.
  double design_shift_kg_s{0.05};
  ThresholdMethod threshold_method{ThresholdMethod::kExact};
  /// Influence clip of one sample, as a fraction of h (0..1]: no single
  /// sample moves S by more than clip_fraction * h, so a spike needs 1 /
  /// clip_fraction consecutive samples to alarm. Clipping only shortens
  /// upward excursions: ARL0 can only grow.
  double clip_fraction_of_h{1.0 / 3.0};
  double min_alarm_duration_s{300.0};  ///< hold: an alarm stays at least this long [s], >= 0
  double clear_level_kg_s{0.025};      ///< clear when f_hat + 2 sd below this [kg/s], > 0
  double clear_delay_s{300.0};         ///< ... continuously for this long [s], >= 0
  /// Latched alarm (ISA-18.2): clearing also needs an operator Acknowledge().
  bool require_acknowledge{false};
  /// Online monitor of eps's noise level (T29, estimators/variance_monitor.h),
  /// fed at rest: sigma_eps,k within rest_gate of its rest value.
  VarianceMonitorConfig variance;
  double variance_rest_gate{1.05};  ///< [-], 1..2: the storage budget adds at most 5 % to sigma_eps

  std::string Validate() const;  ///< empty if valid, else "field: value (expected ...)"
};

/// One sample of the loop, at time t_s.
struct LeakEstimatorInput {
  double t_s{0.0};              ///< sample time [s]
  double dt_s{1.0};             ///< time since the previous sample [s]
  double x2_c{0.0};             ///< measured desuperheater outlet [degC]
  double t_in_c{0.0};           ///< measured desuperheater inlet [degC]
  double steam_flow_kg_s{0.0};  ///< measured steam flow [kg/s]
  double u_applied_kg_s{0.0};   ///< command applied over [t - dt, t] [kg/s]
  bool valid{true};             ///< false: measurements bad, must not feed the statistics
};

enum class EstimatorStatus {
  kWarmingUp,    ///< after a start or a gap: residual or whitening not ready, nothing fed
  kOk,           ///< statistics fed this step
  kInputInvalid, ///< input rejected: statistics frozen
};

struct LeakEstimatorOutput {
  double t_s{0.0};
  EstimatorStatus status{EstimatorStatus::kWarmingUp};
  Residual residual;        ///< raw r [kg/s]
  Residual whitened;        ///< eps [kg/s]
  double z{0.0};            ///< clipped normalised statistic input [sigma]
  DetectorStatus detector;  ///< S, h, S / h, alarm
  LeakEstimate leak;        ///< f_hat, sd, converged, alarm
  AlarmEvent event{AlarmEvent::kNone};
  /// Threshold crossings of the CUSUM since the start (alarmed or not): the
  /// count an ARL check compares with samples / ARL0.
  long crossings{0};
  /// At a raise: the CUSUM's change-time estimate (last time S was 0) [s]; NaN otherwise.
  double change_time_s{0.0};
  /// The noise-level monitor (T29): sigma_hat / sigma_dc and its alarm.
  VarianceStatus variance;
};

class LeakEstimator {
 public:
  /// @throws std::invalid_argument if config.Validate() fails.
  explicit LeakEstimator(LeakEstimatorConfig config = {});

  /// One step. Never throws; every internal state stays finite.
  LeakEstimatorOutput Update(const LeakEstimatorInput& in) noexcept;
  /// Operator acknowledgement of a raised alarm (only matters with require_acknowledge).
  void Acknowledge() { acknowledged_ = true; }
  void Reset();

  const LeakEstimatorConfig& config() const { return config_; }
  const CusumDesign& design() const { return cusum_.design(); }
  const ResidualNoiseModel& noise_model() const { return residual_.noise_model(); }
  /// Design shift in sigma of the whitened residual: delta = f_design / sigma_eps.
  double design_shift_sigma() const { return delta_; }
  bool alarm() const { return alarm_; }

 private:
  LeakEstimatorConfig config_;
  ResidualGenerator residual_;
  double delta_{1.0};
  Cusum cusum_;
  LeakSizer sizer_;
  VarianceMonitor variance_;
  double clip_{1.0};
  bool alarm_{false};
  bool acknowledged_{false};
  double alarm_on_s_{0.0};      ///< time the alarm has been on [s]
  double clear_ok_s_{0.0};      ///< time the clear condition has held [s]
  LeakEstimatorOutput last_{};
};

/// Balance parameters for the truth plant (plant/truth_plant.h): the default
/// reduced model with theta_evap, k3 and M_in replaced by FitBalanceParameters
/// on two fault-free records with sensor noise, joined by a gap: the first
/// 40,000 s of scenarios/fault_free_24h.toml under the baseline PI (load
/// range, for c) and scenarios/setpoint_steps.toml under 3x the baseline PI
/// gains (a bump test, for M2: on the quiet day alone the thermocouple noise
/// in pF[x2] biases M2 25 % low, errors in variables, and every fast valve
/// move then leaves a spurious residual). tests/estimators/
/// leak_estimator_slow_test.cc re-fits them and fails if the plant changes.
plant::ReducedModelParams TruthPlantBalanceParams();

/// Estimator configuration for a named plant: "truth" uses
/// TruthPlantBalanceParams(); anything else the reduced model's defaults.
LeakEstimatorConfig LeakEstimatorConfigFor(std::string_view plant_name);

/// Shortest and longest sampling period [s] ConfigForPeriod adapts the
/// estimator to. Below 0.5 s the thermocouple inversion's gain beta =
/// 1 / (e^{dt/tau_c} - 1) exceeds 9 and amplifies the sensor noise tenfold;
/// above 10 s one sample spans a whole state-variable filter time constant
/// (tau_f = 10 s), the valve model's held-command integration misses the
/// loop's own moves between samples, and the residual is no longer the
/// balance it is designed on (docs/estimator.md "Records sampled slower
/// than the control step").
constexpr double kMinAdaptedPeriodS = 0.5;
constexpr double kMaxAdaptedPeriodS = 10.0;

/// `config` (designed for its residual.dt_s) run at the sampling period
/// `dt_s` instead, with the same mean time between false alarms in seconds:
///   residual.dt_s = sizer.dt_s = dt_s  (the thermocouple inversion, the
///     filter's discretisation, the warm-up in samples, the noise model and
///     the AR whitening filter are all re-derived from dt_s by the residual
///     generator; everything else is stated in seconds already);
///   target_arl0_samples = target_arl0_samples * config.residual.dt_s / dt_s
///     (ARL0 counts samples; 30 days at 1 s is 2.592e6 samples, at 5 s 5.184e5);
///   the threshold h is then designed for the new ARL0 and the new
///   delta = f_design / sigma_eps(dt_s) by CusumDesign::FromTarget, as at 1 s.
/// Returns nullopt when dt_s is outside [kMinAdaptedPeriodS, kMaxAdaptedPeriodS]
/// or not finite (the caller keeps `config`, which then rejects every sample,
/// and must say so).
std::optional<LeakEstimatorConfig> ConfigForPeriod(const LeakEstimatorConfig& config, double dt_s);

/// Name of a status or event for logs ("ok", "raised", ...).
const char* ToString(EstimatorStatus s);
const char* ToString(AlarmEvent e);

}  // namespace hrsg::estimators
