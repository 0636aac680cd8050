#pragma once
/// @file Small-signal stability of the closed loop that a set of gains would
/// make at the current operating point: the calibrated reduced model
/// (plant/reduced_model.h) linearised at the measured state and inputs, with
/// the spray valve's and the outlet thermocouple's first-order lags, sampled
/// at the control period (zero-order hold on the command, the thermocouple
/// lag as the discrete filter plant/sensors.h applies), closed by the
/// discrete PI law of tuners/control_law.h. Pure and cheap: one 4x4 matrix
/// exponential per operating point, one (5 + n)-square eigenvalue problem per gain test.
///
/// The discrete loop. State z_k = [dx1, dx2, dv, dl_1..dl_n, dm, dq]
/// (deviations at the sample t_k, before the control computation): x1, x2
/// the model's states [degC], v the valve's delivered flow [kg/s], l_i the
/// optional transport lags of x1 (LoopLags::transport_lags, n >= 0) [degC],
/// m the thermocouple reading [degC], q the law's integral of e = r - m
/// after step k-1 [degC s]. With the law's order (integrate, then output)
/// and e's deviation -dm:
///   dq_k   = dq_{k-1} - dt dm_k
///   du_k   = Kp dm_k - Ki dq_k = (Kp + Ki dt) dm_k - Ki dq_{k-1}
///   dxv_{k+1} = Ad dxv_k + Bd du_k                       (x1, x2, v; ZOH)
///   dl_1,k+1 = (1 - b) dl_1,k + b dx1_{k+1}, ... (each lag of the one before)
///   dm_{k+1}  = (1 - a) dm_k + a dl_n,k+1,   a = 1 - exp(-dt / tau_tc)
/// The feedforward Kff acts on a measured input and does not enter the loop.
/// The gains enter through one row, so scaling (Kp, Ki) by k scales the loop
/// gain by k: the **gain margin** GM is the largest k for which the loop with
/// (k Kp, k Ki) is stable (spectral radius < 1). Spray cools (df1/ds < 0 in
/// the linearisation), so positive gains are the reverse-acting direction;
/// for this plant the stable set in k is an interval (0, GM) (checked in
/// tests/tuners/loop_stability_test.cc by scanning), so "GM >= g" is
/// "stable at k = 1 and at k = g".
///
/// Why the gain margin (docs/supervisor.md, "Stability check"): the
/// uncertainty that destabilises this loop off the nominal point is the
/// process gain, which roughly doubles from 65 to 30 kg/s of steam flow
/// (dy/ds ~ (x2 - x1) / w), while the lags that set the phase (valve 3 s,
/// thermocouple 5 s, desuperheater M2 / w) are known; a multiplicative gain
/// margin covers the model's gain error at the operating point directly,
/// and it is exact and scale-invariant (GM(c g) = GM(g) / c), so a tuner can
/// project its own proposal onto the admissible set in closed form.

#include <string>

#include <Eigen/Core>

#include "plant/reduced_model.h"
#include "tuners/gains.h"

namespace hrsg::tuners {

/// First-order lags of the loop that the reduced model does not contain.
struct LoopLags {
  /// Spray valve positioner [s] (plant/valve.h: 3 s).
  double valve_tau_s{3.0};
  /// Outlet thermocouple [s] (plant/sensors.h and the scenarios: 5 s).
  double sensor_tau_s{5.0};
  /// Transport lag the two-state model lacks: the thermal front's travel
  /// through the distributed final superheater and its piping, as a cascade
  /// of `transport_lags` equal first-order lags of transport_tau_s each at a
  /// total flow w = m_s + s of transport_ref_flow_kg_s, scaled as 1 / w
  /// (residence time). In series
  /// with the plant, so it adds phase and no steady gain. 0 lags: the paper's
  /// model as it is. The values that SupervisorConfig ships are identified
  /// from the truth plant's ultimate gain (docs/supervisor.md).
  int transport_lags{0};
  double transport_tau_s{0.0};
  double transport_ref_flow_kg_s{65.0};
  /// Empty if valid, else "field: value (expected ...)".
  std::string Validate() const;
};

/// Where the loop is linearised: measurements of this step.
struct LoopOperatingPoint {
  double y_c{515.0};              ///< outlet temperature x1 [degC]
  double x2_c{480.0};             ///< desuperheater outlet x2 [degC]
  double t_in_c{495.0};           ///< desuperheater inlet [degC]
  double t_gt_c{530.0};           ///< exhaust temperature [degC]
  double steam_flow_kg_s{65.0};   ///< steam flow m_s [kg/s]
  double spray_kg_s{0.85};        ///< total spray s = valve + leak [kg/s]
  bool finite() const;
};

/// What the analysis found for one set of gains.
struct LoopMargins {
  bool ok{false};                 ///< the operating point and gains were usable (finite)
  double spectral_radius{0.0};    ///< of the closed loop at the gains as given [-]
  double gain_margin{0.0};        ///< largest stable scaling of (Kp, Ki) [-]; < 1: unstable as given
  /// Dominant pole (largest modulus) as an equivalent continuous pole
  /// s = ln(z) / dt: its damping ratio -Re(s)/|s| [-] (1 for a real pole) and
  /// the period 2 pi / Im(s) [s] (infinite for a real pole).
  double dominant_damping{0.0};
  double dominant_period_s{0.0};
};

/// Responses of the sampled loop (deviations from the operating point) to
/// two probes, each from rest over the same number of samples: an
/// unmeasured spray offset entering with the command, through the valve's
/// lag (a valve bias; a leak bypasses the valve's lag, which at 3 s against
/// the loop's minutes barely matters), and a set-point step. IAE of the true
/// outlet x1 over samples 1..N after the step (sample 0, before the loop can
/// act, is left out), and the total variation of the law's command
/// sum |du_k - du_{k-1}| (valve travel).
struct LoopResponses {
  double iae_disturbance_c_s{0.0};  ///< sum |x1| dt after the spray step [degC s]
  double iae_setpoint_c_s{0.0};     ///< sum |r - x1| dt after the set-point step [degC s]
  double travel_disturbance_kg_s{0.0};  ///< total variation of the command, spray step [kg/s]
  double travel_setpoint_kg_s{0.0};     ///< total variation of the command, set-point step [kg/s]
  bool finite() const;
};

/// Linearises and samples the plant once per operating point; then tests any
/// number of gains against it. SetOperatingPoint changes it; the const tests
/// may run concurrently. Cheap to copy. A failed SetOperatingPoint leaves it
/// not ready.
class LoopAnalyzer {
 public:
  /// @throws std::invalid_argument if the model parameters or lags are invalid.
  LoopAnalyzer(plant::ReducedModelParams model, LoopLags lags = {});

  /// Linearises at `op` and samples at `dt_s` [s]. False (and every later
  /// test unusable) if `op` or dt is not finite or dt <= 0.
  bool SetOperatingPoint(const LoopOperatingPoint& op, double dt_s);
  bool ready() const { return ready_; }

  /// Spectral radius of the closed loop with (scale Kp, scale Ki).
  double SpectralRadius(const Gains& g, double scale = 1.0) const;
  /// Stable (spectral radius < 1) with (scale Kp, scale Ki).
  bool StableAt(const Gains& g, double scale = 1.0) const { return SpectralRadius(g, scale) < 1.0; }
  /// True if the gain margin is at least `required` (>= 1): stable as given
  /// and at `required` times the gains. Two eigenvalue problems.
  bool MeetsMargin(const Gains& g, double required) const;
  /// The gain margin by bracketing and bisection to `rel_tol`, capped at
  /// `k_cap` (a loop that is stable up to k_cap reports k_cap); below 1 for
  /// a loop unstable as given (the scaling that would stabilise it); 0 if
  /// the gains are not positive or no scaling down to 1e-6 is stable.
  double GainMargin(const Gains& g, double rel_tol = 1e-3, double k_cap = 1e3) const;
  /// Everything above for the report and the evidence.
  LoopMargins Assess(const Gains& g) const;
  /// The two probe responses over `steps` samples (>= 1): a spray step of
  /// `disturbance_kg_s` added to the delivered command (through the valve
  /// lag) and a set-point step of `setpoint_step_c`, each alone, from rest,
  /// under the discrete law of the file comment with (Kp, Ki) (Kff does not
  /// enter). Non-finite fields if not ready or the gains are not finite.
  LoopResponses StepResponses(const Gains& g, int steps, double disturbance_kg_s, double setpoint_step_c) const;

  /// At most 8 transport lags: the closed loop has at most 13 states, so its
  /// matrix lives on the stack (no allocation per test).
  static constexpr int kMaxStates = 13;
  using LoopMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxStates, kMaxStates>;
  /// The sampled closed loop (for tests): z_{k+1} = Phi(g) z_k.
  LoopMatrix ClosedLoopMatrix(const Gains& g, double scale = 1.0) const;
  int states() const { return 5 + lags_.transport_lags; }
  double dt_s() const { return dt_s_; }
  const LoopLags& lags() const { return lags_; }

 private:
  plant::ReducedModel model_;
  LoopLags lags_;
  bool ready_{false};
  double dt_s_{1.0};
  Eigen::Matrix3d ad_;   // sampled (x1, x2, v)
  Eigen::Vector3d bd_;   // input: the valve command
  double a_tc_{0.0};     // thermocouple filter gain per sample
  double b_tr_{0.0};     // transport lags' filter gain per sample
};

}  // namespace hrsg::tuners
