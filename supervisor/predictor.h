#pragma once
/// @file Model look-ahead of a gain proposal: the proposal's own copy of the
/// control law drives the reduced model from the current measured state over
/// a horizon, with the leak estimate as a known uncommanded spray.
///
///   x1, x2: reduced model (plant/reduced_model.h), explicit Euler at dt
///   u_v:    first-order valve lag, u_v += (u - u_v) dt / tau_v
///   T_in, T_gt, m_s, r: held at their current values
///   J = (1/H) sum (r - x1_k)^2 dt  +  lambda_u sum (u_k - u_{k-1})^2
///
/// The rollout step is max(dt, H / 2000): at most 2000 steps whatever dt the
/// caller passes (dt = 1 s in every shipped scenario gives 120 steps, so the
/// cap never acts there); a dt that is not finite and positive gives no
/// prediction (finite = false).
///
/// Used by the predicted-cost policy (lowest J wins) and by the Simplex
/// safety check (the predicted x1 must stay inside [r - band, r + band]).

#include "plant/reduced_model.h"
#include "tuners/control_law.h"

namespace hrsg::supervisor {

struct LookaheadOptions {
  double horizon_s{120.0};        ///< H [s]: about one dominant time constant
  double valve_tau_s{3.0};        ///< valve lag used in the rollout [s]
  double lambda_u{10.0};          ///< weight on command moves [degC^2 per (kg/s)^2]
  std::string Validate() const;   ///< empty if valid
};

struct LookaheadStart {
  double y_c, x2_c, t_in_c, t_gt_c, steam_flow_kg_s, r_c;
  double u_applied_kg_s;  ///< command held over the last step (valve state proxy)
  double leak_kg_s;       ///< f_hat >= 0
};

struct LookaheadResult {
  double cost{0.0};
  double y_min_c{0.0}, y_max_c{0.0};
  double x2_min_c{0.0};  ///< lowest predicted desuperheater outlet [degC] (the saturation margin)
  bool finite{true};
};

/// Rolls `law` (copied: the caller's is untouched) forward with gains `g`.
LookaheadResult Lookahead(const plant::ReducedModel& model, const LookaheadStart& start, tuners::ControlLaw law,
                          const tuners::Gains& g, double dt_s, const LookaheadOptions& options);

}  // namespace hrsg::supervisor
