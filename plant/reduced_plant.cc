#include "plant/reduced_plant.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::plant {

std::string PrimarySuperheaterParams::Validate() const {
  std::ostringstream os;
  if (!std::isfinite(t_in_nominal_c) || t_in_nominal_c < 200.0 || t_in_nominal_c > 650.0)
    os << "t_in_nominal_c: " << t_in_nominal_c << " (expected 200..650 degC)";
  else if (!std::isfinite(gain_per_tgt) || std::abs(gain_per_tgt) > 2.0)
    os << "gain_per_tgt: " << gain_per_tgt << " (expected |.| <= 2)";
  else if (!std::isfinite(gain_per_flow_c_per_kg_s) || std::abs(gain_per_flow_c_per_kg_s) > 20.0)
    os << "gain_per_flow_c_per_kg_s: " << gain_per_flow_c_per_kg_s << " (expected |.| <= 20)";
  else if (!std::isfinite(tau_s) || tau_s <= 0.0 || tau_s > 3600.0)
    os << "tau_s: " << tau_s << " (expected 0 < tau_s <= 3600 s)";
  return os.str();
}

namespace {
ReducedPlantParams Validated(ReducedPlantParams p) {
  for (auto [what, err] : {std::pair{"primary.", p.primary.Validate()}, std::pair{"valve.", p.valve.Validate()}})
    if (!err.empty()) throw std::invalid_argument(std::string("ReducedPlantParams: ") + what + err);
  return p;  // model params are validated by ReducedModel
}
}  // namespace

ReducedPlant::ReducedPlant(ReducedPlantParams params) : params_(Validated(params)), model_(params_.model) {
  auto rhs = [this](double, const double* x, double* xdot) {
    Rhs(x, xdot);
    return 0;
  };
  if (params_.integrator == ReducedIntegrator::kErk) {
    erk_ = std::make_unique<ErkIntegrator>(kStates, rhs, params_.erk);
  } else {
    bdf_ = std::make_unique<CvodeIntegrator>(
        kStates, rhs,
        [this](double, const double* x, double* jac) {
          Jac(x, jac);
          return 0;
        },
        params_.cvode);
  }
}

void ReducedPlant::Rhs(const double* x, double* xdot) const {
  const auto& in = held_;
  const double tin_rate = (params_.primary.SteadyInlet(in.t_gt_c, in.steam_flow_kg_s) - x[kTin]) / params_.primary.tau_s;
  ReducedInputs ri;
  ri.spray_kg_s = x[kValve] + in.leak_kg_s;
  ri.steam_flow_kg_s = in.steam_flow_kg_s;
  ri.t_gt_c = in.t_gt_c;
  ri.t_in_c = x[kTin];
  ri.dt_in_dt_c_s = tin_rate;
  const ReducedState d = model_.Derivatives({x[kX1], x[kX2]}, ri);
  xdot[kX1] = d.x1_c;
  xdot[kX2] = d.x2_c;
  xdot[kTin] = tin_rate;
  xdot[kValve] = ValveRate(params_.valve, x[kValve], u_cmd_held_);
}

void ReducedPlant::Jac(const double* x, double* jac) const {
  const auto& in = held_;
  const auto& p = params_.model;
  const double tau_p = params_.primary.tau_s;
  const double tin_rate = (params_.primary.SteadyInlet(in.t_gt_c, in.steam_flow_kg_s) - x[kTin]) / tau_p;
  ReducedInputs ri{x[kValve] + in.leak_kg_s, in.steam_flow_kg_s, in.t_gt_c, x[kTin], tin_rate};
  const ReducedJacobian j = model_.Jacobian({x[kX1], x[kX2]}, ri);
  const double w = ri.steam_flow_kg_s + ri.spray_kg_s;
  auto at = [jac](int row, int col) -> double& { return jac[row + kStates * col]; };
  std::fill(jac, jac + kStates * kStates, 0.0);
  at(kX1, kX1) = j.df1_dx1;
  at(kX1, kX2) = j.df1_dx2;
  at(kX1, kValve) = j.df1_ds;
  at(kX2, kX2) = j.df2_dx2;
  at(kX2, kValve) = j.df2_ds;
  // d f2 / d T_in: w - s from the two spray terms, and M_in d(rate)/dT_in = -M_in / tau_p.
  at(kX2, kTin) = p.k3_per_kg * (w - ri.spray_kg_s - p.inlet_rate_mass_kg / tau_p);
  at(kTin, kTin) = -1.0 / tau_p;
  at(kValve, kValve) = ValveRateDerivative(params_.valve, x[kValve], u_cmd_held_);
}

double ReducedPlant::InitializeSteady(double t0_s, const ExogenousInputs& in, double y_target_c) {
  const double t_in = params_.primary.SteadyInlet(in.t_gt_c, in.steam_flow_kg_s);
  ReducedInputs ri{0.0, in.steam_flow_kg_s, in.t_gt_c, t_in, 0.0};
  const double spray = model_.SteadySprayFor(y_target_c, ri);
  const double u = std::clamp(spray - in.leak_kg_s, params_.valve.u_min_kg_s, params_.valve.u_max_kg_s);
  ri.spray_kg_s = u + in.leak_kg_s;
  const ReducedState xs = model_.SteadyState(ri);
  SetState(t0_s, {xs.x1_c, xs.x2_c, t_in, u}, in, u);
  return u;
}

void ReducedPlant::SetState(double t_s, const std::array<double, kStates>& x, const ExogenousInputs& in,
                            double u_cmd_kg_s) {
  t_s_ = t_s;
  x_ = x;
  held_ = in;
  u_cmd_held_ = ClampValveCommand(params_.valve, u_cmd_kg_s, params_.valve.u_min_kg_s);
  // A state set from outside starts afresh: the next Advance must not depend
  // on what this plant integrated before (as CVODE's ReInit never did).
  if (erk_) erk_->ForgetStep();
}

IntegratorStatus ReducedPlant::Advance(double u_cmd_kg_s, const ExogenousInputs& in, double dt_s) {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) return {-200, "ReducedPlant::Advance: dt_s must be positive"};
  held_ = in;
  held_.leak_kg_s = std::isfinite(in.leak_kg_s) ? std::max(0.0, in.leak_kg_s) : 0.0;
  u_cmd_held_ = ClampValveCommand(params_.valve, u_cmd_kg_s, u_cmd_held_);
  if (auto s = erk_ ? erk_->Reset(t_s_, x_) : bdf_->Reset(t_s_, x_); !s.ok()) return s;
  std::array<double, kStates> next{};
  auto s = erk_ ? erk_->StepTo(t_s_ + dt_s, next) : bdf_->StepTo(t_s_ + dt_s, next);
  if (!s.ok()) return s;  // state left at the start of the step
  x_ = next;
  t_s_ += dt_s;
  return s;
}

PlantOutputs ReducedPlant::Outputs() const {
  PlantOutputs o;
  o.t_s = t_s_;
  o.y_c = x_[kX1];
  o.x2_c = x_[kX2];
  o.t_in_c = x_[kTin];
  o.t_gt_c = held_.t_gt_c;
  o.steam_flow_kg_s = held_.steam_flow_kg_s;
  o.valve_flow_kg_s = x_[kValve];
  o.leak_kg_s = held_.leak_kg_s;
  o.spray_kg_s = x_[kValve] + held_.leak_kg_s;
  return o;
}

}  // namespace hrsg::plant
