#pragma once
/// @file The fixed-gain PI+feedforward baseline, tuned by SIMC on this plant.
///
/// Method (Skogestad 2003, "SIMC"): a valve step on the reduced plant at the
/// nominal point (T_gt 530 degC, 65 kg/s, y 515 degC), seen through the
/// thermocouple, is fitted by a first-order-plus-dead-time model
/// k exp(-theta s) / (tau s + 1) (NLopt LN_BOBYQA on the squared output error);
/// then with the closed-loop time constant tau_c = theta (SIMC's "tight but
/// robust" choice):
///   Kp = tau / (|k| (tau_c + theta)),   Ti = min(tau, 4 (tau_c + theta)),   Ki = Kp / Ti.
/// The feedforward is the static spray-per-exhaust-degree of the model between
/// 530 and 560 degC: Kff = (s_ss(560) - s_ss(530)) / 30.
/// The constants below are what DeriveSimcBaseline() returns for the default
/// plant; tests/tuners/baseline_pi_test.cc re-derives them and fails if the
/// model changes under them.

#include "plant/reduced_plant.h"
#include "tuners/gains.h"

namespace hrsg::tuners {

/// The baseline gains (fixed:pi): SIMC on the default reduced plant.
Gains BaselinePiGains();

/// The paper's PI gains (Kp = 1.2, Ki = 105, no feedforward), published
/// without units, in the first reading: Kp in kg/s per degC and Ki in kg/s
/// per (degC s). They are two orders of magnitude hotter than SIMC on this
/// plant and drive the valve from limit to limit (docs/control.md); kept as
/// the `fixed:pi_paper` policy.
Gains PaperPiGains();

/// The paper's PI in the second reading of its units, the one of an
/// industrial controller's faceplate: Kp = 1.2 % of the valve's range per
/// degC and Ki given as the integral time Ti = 105 s. On a valve of range
/// `valve_range_kg_s` (plant/valve.h: 0..2 kg/s) that is
///   Kp = 1.2 / 100 * valve_range_kg_s = 0.024 kg/s per degC (at 2 kg/s),
///   Ki = Kp / Ti = 0.024 / 105 = 2.286e-4 kg/s per (degC s),
/// and Kff = 0 (the paper gives none). About a fifth of SIMC's Kp with about
/// its integral time (98 s): a sluggish but stable loop (docs/control.md);
/// kept as the `fixed:pi_paper_pct` policy.
Gains PaperPiPercentGains(double valve_range_kg_s = 2.0);

struct FopdtFit {
  double gain_c_per_kg_s{0.0};  ///< k [degC per kg/s] (negative: spray cools)
  double tau_s{0.0};            ///< time constant [s]
  double dead_time_s{0.0};      ///< theta [s]
  double rms_error_c{0.0};      ///< fit residual [degC]
};

struct SimcResult {
  FopdtFit fit;
  double tau_c_s{0.0};
  Gains gains;
};

/// Runs the step test on `plant_params` and applies SIMC (see file comment).
/// `step_kg_s` is the valve step, `sensor_tau_s` the thermocouple lag.
/// @throws std::runtime_error if the plant fails to integrate or the fit fails.
SimcResult DeriveSimcBaseline(const plant::ReducedPlantParams& plant_params = {}, double step_kg_s = 0.1,
                              double sensor_tau_s = 5.0);

}  // namespace hrsg::tuners
