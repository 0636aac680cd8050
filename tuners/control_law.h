#pragma once
/// @file The one control law every tuner parametrises (paper Eq. 4), with
/// anti-windup at the valve limits and bumpless gain changes.
///
/// Sign convention. The paper writes u = Kp e + Ki int(e) + Kff T_gt with
/// e = r - y. Spray cools, so the loop is reverse-acting: with positive gains
/// that literal form is positive feedback. We keep e = r - y (the paper's
/// error, logged as e_c) and write the law reverse-acting:
///
///   u = Kff (T_gt - T_ff) - Kp e - Ki I,    I = int e dt   [degC s]
///
/// T_ff (feedforward_ref_c, default 530 degC) makes the feedforward act on the
/// deviation of the exhaust temperature from nominal; with T_ff = 0 the term
/// is the paper's literal Kff T_gt and the integrator carries the offset.
///
/// Anti-windup (clamping by back-calculation): when the unsaturated output
/// leaves [u_min, u_max], I is recomputed so the unsaturated output equals the
/// limit; the integrator never winds beyond the valve range, and the loop
/// comes off the limit as soon as the error changes sign.
///
/// Bumpless gain change: when the gains change, I is recomputed first so the
/// new gains give the same output as the old ones at the current error and
/// exhaust temperature; only the new error's integration then moves u.
///
/// Fault accommodation (SetSprayOffset, off by default): with a known
/// uncommanded spray f_hat >= 0 (a sized valve leak) the law's output is the
/// total spray demand s* and the valve gets what the leak does not deliver:
///
///   s* = Kff (T_gt - T_ff) - Kp e - Ki I,   u = clamp(s* - f_hat, u_min, u_max)
///
/// so saturation, anti-windup and Track() act on s* in [u_min + f_hat,
/// u_max + f_hat]: with the valve shut and the leak alone over-cooling, I is
/// held where s* = f_hat and does not wind. I then carries the total spray,
/// not the valve's share. With f_hat = 0 the law is exactly the one above.

#include <cmath>

#include "tuners/gains.h"

namespace hrsg::tuners {

struct ControlLawParams {
  double u_min_kg_s{0.0};          ///< valve lower bound [kg/s]
  double u_max_kg_s{2.0};          ///< valve upper bound [kg/s]
  double feedforward_ref_c{530.0}; ///< T_ff [degC]: nominal exhaust temperature
  /// Back-calculation at the valve limits (the file comment). false lets the
  /// integrator integrate through saturation, the output still clamped: the
  /// naive PI that docs/reliability.md T20/T21 compare against (`hrsg run
  /// --no-anti-windup`); never for a plant.
  bool anti_windup{true};
};

/// What one evaluation of the law did.
struct LawOutput {
  double u_kg_s{0.0};        ///< saturated command, always finite, in [u_min, u_max]
  double u_unsat_kg_s{0.0};  ///< before saturation (s* - f_hat with a spray offset)
  bool saturated{false};
  bool held{false};          ///< inputs were non-finite: the last command was held
};

class ControlLaw {
 public:
  explicit ControlLaw(ControlLawParams params = {});

  /// Sets the integrator so that the law outputs `u_kg_s` for this error,
  /// exhaust temperature and gains (bumpless start, or tracking the applied
  /// command while in shadow mode).
  void Track(double u_kg_s, double e_c, double t_gt_c, const Gains& gains);

  /// One control step: bumpless re-basing if the gains changed, integration
  /// of e over dt_s, saturation with back-calculation. Non-finite e, T_gt or
  /// gains hold the last command and leave the state untouched.
  LawOutput Step(double e_c, double t_gt_c, const Gains& gains, double dt_s);

  /// Sets the known uncommanded spray f_hat [kg/s] taken off the output from
  /// the next Step/Track on (fault accommodation, see the file comment).
  /// Negative or non-finite values set 0 (no accommodation).
  void SetSprayOffset(double f_kg_s) { offset_kg_s_ = std::isfinite(f_kg_s) && f_kg_s > 0.0 ? f_kg_s : 0.0; }
  double spray_offset_kg_s() const { return offset_kg_s_; }

  /// The law's output without stepping (no state change): the total spray
  /// demand s*, equal to the valve command when the spray offset is 0.
  double Evaluate(double e_c, double t_gt_c, const Gains& gains, double integral_c_s) const;

  double integral_c_s() const { return integral_c_s_; }
  const Gains& gains() const { return gains_; }
  double last_u_kg_s() const { return last_u_kg_s_; }
  const ControlLawParams& params() const { return params_; }

 private:
  ControlLawParams params_;
  Gains gains_{};
  double integral_c_s_{0.0};
  double last_u_kg_s_{0.0};
  bool has_gains_{false};
  double offset_kg_s_{0.0};
};

}  // namespace hrsg::tuners
