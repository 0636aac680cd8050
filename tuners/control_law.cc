#include "tuners/control_law.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hrsg::tuners {

ControlLaw::ControlLaw(ControlLawParams params) : params_(params) {
  if (!std::isfinite(params_.u_min_kg_s) || !std::isfinite(params_.u_max_kg_s) ||
      params_.u_min_kg_s >= params_.u_max_kg_s)
    throw std::invalid_argument("ControlLawParams: u_min_kg_s < u_max_kg_s required");
  if (!std::isfinite(params_.feedforward_ref_c))
    throw std::invalid_argument("ControlLawParams: feedforward_ref_c must be finite");
  last_u_kg_s_ = params_.u_min_kg_s;
}

double ControlLaw::Evaluate(double e_c, double t_gt_c, const Gains& g, double integral_c_s) const {
  return g.kff * (t_gt_c - params_.feedforward_ref_c) - g.kp * e_c - g.ki * integral_c_s;
}

void ControlLaw::Track(double u_kg_s, double e_c, double t_gt_c, const Gains& g) {
  if (!std::isfinite(u_kg_s) || !std::isfinite(e_c) || !std::isfinite(t_gt_c) || !g.finite()) return;
  const double u = std::clamp(u_kg_s, params_.u_min_kg_s, params_.u_max_kg_s);
  // s* = u + f_hat = ff - kp e - ki I  =>  I = (ff - kp e - s*) / ki. With
  // ki = 0 the integrator carries nothing and is left as it is.
  const double demand = u + offset_kg_s_;
  const double integral =
      g.ki > 0.0 ? (g.kff * (t_gt_c - params_.feedforward_ref_c) - g.kp * e_c - demand) / g.ki : integral_c_s_;
  if (!std::isfinite(integral)) return;  // overflow from absurd (finite) gains: ignored like a NaN
  gains_ = g;
  has_gains_ = true;
  last_u_kg_s_ = u;
  integral_c_s_ = integral;
}

LawOutput ControlLaw::Step(double e_c, double t_gt_c, const Gains& g, double dt_s) {
  LawOutput out;
  if (!std::isfinite(e_c) || !std::isfinite(t_gt_c) || !g.finite() || !(dt_s > 0.0) || !std::isfinite(dt_s)) {
    out.u_kg_s = out.u_unsat_kg_s = last_u_kg_s_;
    out.held = true;
    return out;
  }
  const double integral_before = integral_c_s_;
  const Gains gains_before = gains_;
  if (has_gains_ && !(g == gains_) && g.ki > 0.0) {
    // Bumpless: the new gains reproduce the old gains' output at this (e, T_gt).
    const double u_old = Evaluate(e_c, t_gt_c, gains_, integral_c_s_);
    integral_c_s_ = (g.kff * (t_gt_c - params_.feedforward_ref_c) - g.kp * e_c - u_old) / g.ki;
  }
  gains_ = g;
  has_gains_ = true;
  integral_c_s_ += e_c * dt_s;
  // The law's output is the spray demand s*; saturation acts on it in
  // [u_min + f_hat, u_max + f_hat], the valve gets s* - f_hat.
  double s = Evaluate(e_c, t_gt_c, g, integral_c_s_);
  out.u_unsat_kg_s = s - offset_kg_s_;
  const double lo = params_.u_min_kg_s + offset_kg_s_, hi = params_.u_max_kg_s + offset_kg_s_;
  if (s > hi || s < lo) {
    const double limit = s > hi ? hi : lo;
    out.saturated = true;
    if (g.ki > 0.0 && params_.anti_windup)
      integral_c_s_ = (g.kff * (t_gt_c - params_.feedforward_ref_c) - g.kp * e_c - limit) / g.ki;
    s = limit;
  }
  double u = std::clamp(s - offset_kg_s_, params_.u_min_kg_s, params_.u_max_kg_s);
  if (!std::isfinite(u) || !std::isfinite(integral_c_s_)) {  // overflow from absurd (finite) gains
    integral_c_s_ = integral_before;
    gains_ = gains_before;
    out.u_kg_s = last_u_kg_s_;
    out.held = true;
    return out;
  }
  out.u_kg_s = u;
  last_u_kg_s_ = u;
  return out;
}

}  // namespace hrsg::tuners
