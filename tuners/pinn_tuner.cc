#include "tuners/pinn_tuner.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::tuners {

namespace {

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

bool Finite(std::initializer_list<double> v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

double FilterGain(double dt_s, double tau_s) { return tau_s > 0.0 ? 1.0 - std::exp(-dt_s / tau_s) : 1.0; }

}  // namespace

// ---------------------------------------------------------------- GainTransform

GainTransform::GainTransform(const GainEnvelope& envelope, const Gains& center) : envelope_(envelope), center_(center) {
  if (auto err = envelope_.Validate(); !err.empty()) throw std::invalid_argument("GainTransform: envelope " + err);
  const double lo[3] = {envelope_.kp_min, envelope_.ki_min, envelope_.kff_min};
  const double hi[3] = {envelope_.kp_max, envelope_.ki_max, envelope_.kff_max};
  const double g0[3] = {center_.kp, center_.ki, center_.kff};
  const char* names[3] = {"kp", "ki", "kff"};
  for (int j = 0; j < 3; ++j) {
    if (!std::isfinite(g0[j]) || !(g0[j] > lo[j]) || !(g0[j] < hi[j])) {
      std::ostringstream os;
      os << "GainTransform: center." << names[j] << " = " << g0[j] << " (expected strictly inside (" << lo[j] << ", "
         << hi[j] << "))";
      throw std::invalid_argument(os.str());
    }
    lo_[j] = lo[j];
    span_[j] = hi[j] - lo[j];
    const double p = (g0[j] - lo[j]) / span_[j];
    c_[j] = std::log(p / (1.0 - p));
    sig_c_[j] = Sigmoid(c_[j]);
  }
}

Gains GainTransform::Apply(const double* z, double* dg_dz) const {
  const double g0[3] = {center_.kp, center_.ki, center_.kff};
  double g[3];
  for (int j = 0; j < 3; ++j) {
    const double s = Sigmoid(z[j] + c_[j]);
    const double v = g0[j] + span_[j] * (s - sig_c_[j]);
    g[j] = std::clamp(v, lo_[j], lo_[j] + span_[j]);
    if (dg_dz) dg_dz[j] = span_[j] * s * (1.0 - s);
  }
  return {g[0], g[1], g[2]};
}

// ---------------------------------------------------------------- PinnConfig

std::string PinnConfig::Validate() const {
  std::ostringstream os;
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  auto bad = [&os](const char* field, double v, const char* expected) {
    os << field << ": " << v << " (expected " << expected << ")";
  };
  if (auto err = envelope.Validate(); !err.empty()) os << "envelope." << err;
  else if (!envelope.Contains(center)) os << "center: " << envelope.Violation(center);
  else if (!in(output_init_scale, 0.0, 10.0)) bad("output_init_scale", output_init_scale, "0..10");
  else if (!in(input_e_scale_c, 1e-6, 1e6)) bad("input_e_scale_c", input_e_scale_c, "> 0 degC");
  else if (!in(input_y_scale_c, 1e-6, 1e6)) bad("input_y_scale_c", input_y_scale_c, "> 0 degC");
  else if (!in(input_tgt_scale_c, 1e-6, 1e6)) bad("input_tgt_scale_c", input_tgt_scale_c, "> 0 degC");
  else if (!std::isfinite(input_y_ref_c)) bad("input_y_ref_c", input_y_ref_c, "finite degC");
  else if (!std::isfinite(input_tgt_ref_c)) bad("input_tgt_ref_c", input_tgt_ref_c, "finite degC");
  else if (!in(learning_rate, 0.0, 1.0)) bad("learning_rate", learning_rate, "0..1");
  else if (!in(adam_beta1, 0.0, 0.999999)) bad("adam_beta1", adam_beta1, "0 <= beta1 < 1");
  else if (!in(adam_beta2, 0.0, 0.999999999)) bad("adam_beta2", adam_beta2, "0 <= beta2 < 1");
  else if (!in(adam_epsilon, 1e-300, 1.0)) bad("adam_epsilon", adam_epsilon, "0 < eps <= 1");
  else if (!in(clip_grad_norm, 0.0, 1e300)) bad("clip_grad_norm", clip_grad_norm, ">= 0 (0: off)");
  else if (!in(max_grad_norm, 1e-300, 1e300)) bad("max_grad_norm", max_grad_norm, "> 0");
  else if (checkpoint_interval_steps < 1) bad("checkpoint_interval_steps", checkpoint_interval_steps, ">= 1");
  else if (degraded_hold_steps < 0) bad("degraded_hold_steps", degraded_hold_steps, ">= 0");
  else if (!in(mu, 0.0, 1e6)) bad("mu", mu, "0..1e6");
  else if (!in(leak_prior_weight, 0.0, 1e6)) bad("leak_prior_weight", leak_prior_weight, "0..1e6");
  else if (physics_residual != PinnPhysicsResidual::kApplied && physics_residual != PinnPhysicsResidual::kCommand)
    bad("physics_residual", static_cast<double>(physics_residual), "kApplied (0) or kCommand (1)");
  else if (!in(data_scale_c, 1e-6, 1e6)) bad("data_scale_c", data_scale_c, "> 0 degC");
  else if (!in(physics_scale_x1_c_s, 1e-9, 1e6)) bad("physics_scale_x1_c_s", physics_scale_x1_c_s, "> 0 degC/s");
  else if (!in(physics_scale_x2_c_s, 1e-9, 1e6)) bad("physics_scale_x2_c_s", physics_scale_x2_c_s, "> 0 degC/s");
  else if (horizon_steps < 1 || horizon_steps > 1000) bad("horizon_steps", horizon_steps, "1..1000");
  else if (!in(horizon_step_s, 1e-3, 60.0)) bad("horizon_step_s", horizon_step_s, "0 < h <= 60 s");
  else if (!in(derivative_filter_s, 0.0, 600.0)) bad("derivative_filter_s", derivative_filter_s, "0..600 s");
  else if (!in(rollout_bias_filter_s, 0.0, 36000.0)) bad("rollout_bias_filter_s", rollout_bias_filter_s, "0..36000 s");
  else if (!in(rollout_valve_tau_s, 0.0, 600.0)) bad("rollout_valve_tau_s", rollout_valve_tau_s, "0..600 s (0: off)");
  else if (!in(rollout_sensor_tau_s, 0.0, 600.0))
    bad("rollout_sensor_tau_s", rollout_sensor_tau_s, "0..600 s (0: off)");
  else if (!(stability_margin == 0.0 || in(stability_margin, 1.0, 100.0)))
    bad("stability_margin", stability_margin, "0 (off) or 1..100");
  else if (!in(stability_headroom, 1.0, 2.0)) bad("stability_headroom", stability_headroom, "1..2");
  else if (auto lerr = stability_lags.Validate(); !lerr.empty()) os << "stability_lags." << lerr;
  else if (!in(rate_filter_s, 0.0, 3600.0)) bad("rate_filter_s", rate_filter_s, "0..3600 s");
  else if (!in(leak_rate, 0.0, 1.0)) bad("leak_rate", leak_rate, "0..1");
  else if (!in(leak_max_kg_s, 1e-6, 10.0)) bad("leak_max_kg_s", leak_max_kg_s, "0 < f_max <= 10 kg/s");
  else if (auto merr = model.Validate(); !merr.empty()) os << "model." << merr;
  else if (!Finite({law.u_min_kg_s, law.u_max_kg_s, law.feedforward_ref_c}) || !(law.u_min_kg_s < law.u_max_kg_s))
    bad("law.u_max_kg_s", law.u_max_kg_s, "finite, > law.u_min_kg_s");
  return os.str();
}

// ---------------------------------------------------------------- PinnObjective

PinnObjective::PinnObjective(const PinnConfig& config) : config_(config), model_(config.model) {
  const auto n = static_cast<std::size_t>(std::max(config_.horizon_steps, 1)) + 1;
  x1_.assign(n, 0.0);
  x2_.assign(n, 0.0);
  u_.assign(n, 0.0);
  v_.assign(n, 0.0);
  m_.assign(n, 0.0);
  unsat_.assign(n, 0);
  jac_.assign(n, plant::ReducedJacobian{});
}

Eigen::Vector3d PinnObjective::NetworkInput(double e_c, double y_c, double t_gt_c) const {
  const auto& c = config_;
  return {e_c / c.input_e_scale_c, (y_c - c.input_y_ref_c) / c.input_y_scale_c,
          (t_gt_c - c.input_tgt_ref_c) / c.input_tgt_scale_c};
}

PinnLossResult PinnObjective::Evaluate(const PinnStepData& d, const Gains& g, double f) const {
  const Rollout ro = RolloutOf(d);
  PinnLossResult res;
  ForwardRollout(ro, d, g, f, res);
  ReverseRollout(ro, d, g, res);
  PhysicsAndLeak(d, f, res);
  return res;
}

PinnObjective::Rollout PinnObjective::RolloutOf(const PinnStepData& d) const {
  const auto& c = config_;
  const int n = c.horizon_steps;
  const double h = c.horizon_step_s;
  Rollout ro;
  ro.n = n;
  ro.h = h;
  ro.umin = c.law.u_min_kg_s;
  ro.umax = c.law.u_max_kg_s;
  ro.r = d.r_c;
  ro.inv_n_s2 = 1.0 / (n * c.data_scale_c * c.data_scale_c);
  // Lags of the loop (off: tau = 0, v := u and m := x1, which is exactly the
  // lag-free rollout): exact discretisation of a first-order lag for an input
  // held over the step, a = 1 - exp(-h / tau).
  ro.valve_lag = c.rollout_valve_tau_s > 0.0;
  ro.sensor_lag = c.rollout_sensor_tau_s > 0.0;
  ro.a_v = FilterGain(h, c.rollout_valve_tau_s);
  ro.a_m = FilterGain(h, c.rollout_sensor_tau_s);
  return ro;
}

void PinnObjective::ForwardRollout(const Rollout& ro, const PinnStepData& d, const Gains& g, double f,
                                   PinnLossResult& res) const {
  const int n = ro.n;
  const double h = ro.h;
  const double umin = ro.umin, umax = ro.umax;
  const double r = ro.r;
  const double inv_n_s2 = ro.inv_n_s2;
  const bool valve_lag = ro.valve_lag, sensor_lag = ro.sensor_lag;
  const double a_v = ro.a_v, a_m = ro.a_m;
  // ---- forward: the law's would-be command now (velocity form of the
  // bumpless law with these gains), then N Euler steps of (f1, f2) under the
  // law with the gains held, T_gt and T_in extrapolated at their rates; the
  // spray is the valve's delivered flow v, the law reads the thermocouple m.
  const double u0 = d.u_applied_kg_s + g.kff * d.dt_gt_c - g.kp * d.de_c - g.ki * d.e_c * d.dt_s;
  unsat_[0] = u0 >= umin && u0 <= umax;
  u_[0] = std::clamp(u0, umin, umax);
  x1_[0] = d.y_c;
  x2_[0] = d.x2_c;
  v_[0] = valve_lag ? d.u_applied_kg_s : u_[0];  // the valve has been following the applied command
  m_[0] = d.y_c;                                 // the measurement is the thermocouple's
  res.u0_kg_s = u_[0];
  int saturated = unsat_[0] ? 0 : 1;
  double data = 0.0;
  for (int j = 0; j < n; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (!valve_lag) v_[k] = u_[k];
    plant::ReducedInputs in;
    in.spray_kg_s = v_[k] + f;
    in.steam_flow_kg_s = d.steam_flow_kg_s;
    in.t_gt_c = d.t_gt_c + j * h * d.t_gt_rate_c_s;
    in.t_in_c = d.t_in_c + j * h * d.t_in_rate_c_s;
    in.dt_in_dt_c_s = d.t_in_rate_c_s;
    const plant::ReducedState x{x1_[k], x2_[k]};
    const plant::ReducedState dx = model_.Derivatives(x, in);
    jac_[k] = model_.Jacobian(x, in);
    x1_[k + 1] = x1_[k] + h * (dx.x1_c + d.bias1_c_s);
    x2_[k + 1] = x2_[k] + h * (dx.x2_c + d.bias2_c_s);
    if (valve_lag) v_[k + 1] = v_[k] + a_v * (u_[k] - v_[k]);
    m_[k + 1] = sensor_lag ? m_[k] + a_m * (x1_[k + 1] - m_[k]) : x1_[k + 1];
    const double e_next = r - x1_[k + 1];
    data += 0.5 * e_next * e_next * inv_n_s2;
    if (j + 1 < n) {
      const double em_next = r - m_[k + 1];  // the error the law sees (= e_next without the sensor lag)
      const double ut = u_[k] + g.kff * h * d.t_gt_rate_c_s + g.kp * (m_[k + 1] - m_[k]) - g.ki * h * em_next;
      unsat_[k + 1] = ut >= umin && ut <= umax;
      u_[k + 1] = std::clamp(ut, umin, umax);
      if (!unsat_[k + 1]) ++saturated;
    }
  }
  res.data = data;
  res.x1_end_c = x1_[static_cast<std::size_t>(n)];
  res.saturated_steps = saturated;
}

void PinnObjective::ReverseRollout(const Rollout& ro, const PinnStepData& d, const Gains& g,
                                   PinnLossResult& res) const {
  const int n = ro.n;
  const double h = ro.h;
  const double r = ro.r;
  const double inv_n_s2 = ro.inv_n_s2;
  const bool valve_lag = ro.valve_lag, sensor_lag = ro.sensor_lag;
  const double a_v = ro.a_v, a_m = ro.a_m;
  // ---- reverse: adjoints (a1, a2, au, av, am) of (x1_{j+1}, x2_{j+1},
  // u_{j+1}, v_{j+1}, m_{j+1}). Without a lag, its state is an alias (v = u,
  // m = x1) and its adjoint is folded into au or a1 as it arises, so the
  // lag-free sweep is the same arithmetic as before the lags existed.
  double a1 = 0.0, a2 = 0.0, au = 0.0, av = 0.0, am = 0.0;
  double gkp = 0.0, gki = 0.0, gkff = 0.0, gf = 0.0;
  for (int j = n - 1; j >= 0; --j) {
    const auto k = static_cast<std::size_t>(j);
    a1 += -(r - x1_[k + 1]) * inv_n_s2;  // direct loss on x1_{j+1}
    double au_from_law = 0.0, a1_from_law = 0.0, am_from_law = 0.0;
    if (j + 1 < n) {
      // u_{j+1} = clamp(u_j + Kff h rate + Kp (m_{j+1} - m_j) - Ki h (r - m_{j+1}))
      const double aut = unsat_[k + 1] ? au : 0.0;  // through the clamp
      if (sensor_lag) {
        am += aut * (g.kp + g.ki * h);
        am_from_law = -g.kp * aut;
      } else {
        a1 += aut * (g.kp + g.ki * h);
        a1_from_law = -g.kp * aut;
      }
      au_from_law = aut;
      gkff += aut * h * d.t_gt_rate_c_s;
      gkp += aut * (m_[k + 1] - m_[k]);
      gki += aut * (-h * (r - m_[k + 1]));
    }
    if (sensor_lag) {  // m_{j+1} = (1 - a_m) m_j + a_m x1_{j+1}
      a1 += a_m * am;
      am = (1.0 - a_m) * am + am_from_law;
    }
    const plant::ReducedJacobian& jc = jac_[k];
    const double as = a1 * h * jc.df1_ds + a2 * h * jc.df2_ds;  // adjoint of the spray s_j = v_j + f
    const double na1 = a1 * (1.0 + h * jc.df1_dx1) + a2 * h * jc.df2_dx1 + a1_from_law;
    const double na2 = a1 * h * jc.df1_dx2 + a2 * (1.0 + h * jc.df2_dx2);
    gf += as;
    a1 = na1;
    a2 = na2;
    if (valve_lag) {  // v_{j+1} = (1 - a_v) v_j + a_v u_j
      au = au_from_law + a_v * av;
      av = (1.0 - a_v) * av + as;
    } else {
      au = au_from_law + as;
    }
  }
  const double au0 = unsat_[0] ? au : 0.0;
  gkff += au0 * d.dt_gt_c;
  gkp += au0 * (-d.de_c);
  gki += au0 * (-d.e_c * d.dt_s);
  res.dtotal_dgains[0] = gkp;
  res.dtotal_dgains[1] = gki;
  res.dtotal_dgains[2] = gkff;
  res.ddata_df = gf;
}

void PinnObjective::PhysicsAndLeak(const PinnStepData& d, double f, PinnLossResult& res) const {
  const auto& c = config_;
  // ---- physics residual at the midpoint of the last step: the applied spray
  // + f (kApplied), or the network's command + f (kCommand), the command
  // entering as its increment over the applied one on top of the filtered
  // applied spray, so that both sides of x' = f(x, u) keep the same filter.
  const bool command_residual = c.physics_residual == PinnPhysicsResidual::kCommand;
  plant::ReducedInputs pin;
  pin.spray_kg_s = command_residual ? d.u_mid_kg_s + (u_[0] - d.u_applied_kg_s) + f : d.u_mid_kg_s + f;
  pin.steam_flow_kg_s = d.flow_mid_kg_s;
  pin.t_gt_c = d.t_gt_mid_c;
  pin.t_in_c = d.t_in_mid_c;
  pin.dt_in_dt_c_s = d.t_in_rate_c_s;
  const plant::ReducedState xm{d.x1_mid_c, d.x2_mid_c};
  const plant::ReducedState fm = model_.Derivatives(xm, pin);
  const plant::ReducedJacobian jm = model_.Jacobian(xm, pin);
  const double s1 = c.physics_scale_x1_c_s, s2 = c.physics_scale_x2_c_s;
  const double rho1 = d.dx1_c_s - fm.x1_c, rho2 = d.dx2_c_s - fm.x2_c;
  res.physics = 0.5 * ((rho1 / s1) * (rho1 / s1) + (rho2 / s2) * (rho2 / s2));
  double dphys = -(rho1 / (s1 * s1)) * jm.df1_ds - (rho2 / (s2 * s2)) * jm.df2_ds;
  double curv = (jm.df1_ds / s1) * (jm.df1_ds / s1) + (jm.df2_ds / s2) * (jm.df2_ds / s2);
  double dleak = 0.0, curv_leak = 0.0;
  const double sf = d.leak_sigma_kg_s;
  // sf^2 > 0, not sf > 0: a sigma below 1.5e-154 kg/s squares to 0 and the
  // prior's curvature would divide by zero (the tuner contract's absurd inputs).
  if (std::isfinite(sf) && sf * sf > 0.0 && std::isfinite(d.leak_estimate_kg_s)) {
    const double q = (f - d.leak_estimate_kg_s) / sf;
    res.leak = 0.5 * q * q;
    dleak = q / sf;
    curv_leak = 1.0 / (sf * sf);
  }
  res.total = res.data + c.mu * res.physics + c.leak_prior_weight * res.leak;
  if (command_residual && unsat_[0]) {
    // dL_phys/dg = dL_phys/ds du_0/dg, du_0/d(kp, ki, kff) = (-de, -e dt,
    // dT_gt) off the valve's limits; dL_phys/ds = dL_phys/df = dphys. A
    // clamped u_0 has du_0/dg = 0: the physics then says nothing to the gains.
    const double du0_dg[3] = {-d.de_c, -d.e_c * d.dt_s, d.dt_gt_c};
    for (int j = 0; j < 3; ++j) {
      res.dphys_dgains[j] = c.mu * dphys * du0_dg[j];
      res.dtotal_dgains[j] += res.dphys_dgains[j];
    }
  }
  res.dphys_df = c.mu * dphys + c.leak_prior_weight * dleak;
  res.phys_curvature_f = c.mu * curv + c.leak_prior_weight * curv_leak;
}

void PinnObjective::Residual(const PinnStepData& d, double f, double* rho1, double* rho2) const {
  plant::ReducedInputs pin;
  pin.spray_kg_s = d.u_mid_kg_s + f;
  pin.steam_flow_kg_s = d.flow_mid_kg_s;
  pin.t_gt_c = d.t_gt_mid_c;
  pin.t_in_c = d.t_in_mid_c;
  pin.dt_in_dt_c_s = d.t_in_rate_c_s;
  const plant::ReducedState fm = model_.Derivatives({d.x1_mid_c, d.x2_mid_c}, pin);
  *rho1 = d.dx1_c_s - fm.x1_c;
  *rho2 = d.dx2_c_s - fm.x2_c;
}

// ---------------------------------------------------------------- PinnTuner

namespace {
PinnConfig ValidatedConfig(PinnConfig c) {
  if (auto err = c.Validate(); !err.empty()) throw std::invalid_argument("PinnConfig: " + err);
  return c;
}
}  // namespace

PinnTuner::PinnTuner(PinnConfig config)
    : config_(ValidatedConfig(std::move(config))),
      transform_(config_.envelope, config_.center),
      objective_(config_),
      stability_(config_.model, config_.stability_lags),
      net_(PinnLayerSizes()) {
  net_.InitializeUniform(config_.seed, config_.output_init_scale);
  good_params_ = net_.params();
  good_f_ = f_learn_;
  if (config_.optimizer == PinnOptimizer::kAdam) {
    grad_ = Mlp::Vector::Zero(net_.num_params());
    adam_m_ = grad_;
    adam_v_ = grad_;
  }
  last_proposal_ = config_.center;
  detail_ = "ok";
}

TunerHealth PinnTuner::health() const {
  if (threw_) return TunerHealth::kFailed;
  if (steps_since_fault_ >= 0 && steps_since_fault_ < config_.degraded_hold_steps) return TunerHealth::kDegraded;
  return TunerHealth::kOk;
}

bool PinnTuner::ForwardGains(const Eigen::Vector3d& n, Gains* g, double* dg_dz) {
  const Mlp::Vector& z = net_.Forward(n);
  if (!z.allFinite()) return false;
  *g = transform_.Apply(z.data(), dg_dz);
  return g->finite();
}

Gains PinnTuner::Peek(double e_c, double y_c, double t_gt_c) {
  Gains g = last_proposal_;
  double dg[3];
  if (!Finite({e_c, y_c, t_gt_c}) || !ForwardGains(objective_.NetworkInput(e_c, y_c, t_gt_c), &g, dg))
    return last_proposal_;
  return g;
}

void PinnTuner::Checkpoint() {
  good_params_ = net_.params();
  good_f_ = f_learn_;
  good_step_ = stats_.steps;
  steps_since_checkpoint_ = 0;
}

void PinnTuner::Restore() {
  net_.params() = good_params_;
  f_learn_ = good_f_;
  ++stats_.restores;
  if (config_.optimizer == PinnOptimizer::kAdam) {
    adam_m_.setZero();
    adam_v_.setZero();
    adam_t_ = 0;
  }
}

void PinnTuner::MarkFault(const std::string& what) {
  steps_since_fault_ = 0;
  std::ostringstream os;
  os << "step " << stats_.steps << ": " << what;
  detail_ = os.str();
}

PinnTuner::Filtered PinnTuner::FilterStep(const Observation& obs) const {
  if (!have_prev_) return {obs.y_c, obs.x2_c, obs.t_in_c, obs.t_gt_c, obs.steam_flow_kg_s, obs.u_applied_kg_s};
  const double a = FilterGain(obs.dt_s, config_.derivative_filter_s);
  Filtered f = filt_;
  f.y += a * (obs.y_c - f.y);
  f.x2 += a * (obs.x2_c - f.x2);
  f.t_in += a * (obs.t_in_c - f.t_in);
  f.t_gt += a * (obs.t_gt_c - f.t_gt);
  f.flow += a * (obs.steam_flow_kg_s - f.flow);
  f.u += a * (obs.u_applied_kg_s - f.u);
  return f;
}

Gains PinnTuner::DoPropose(const Observation& obs) {
  ++stats_.steps;
  if (steps_since_fault_ >= 0) ++steps_since_fault_;
  if (steps_since_fault_ == config_.degraded_hold_steps) detail_ = "ok (recovered)";

  if (!Finite({obs.e_c, obs.y_c, obs.t_gt_c})) {
    ++stats_.skipped_invalid;
    have_prev_ = false;
    return last_proposal_;
  }
  const Eigen::Vector3d n = objective_.NetworkInput(obs.e_c, obs.y_c, obs.t_gt_c);
  Gains g;
  double dg_dz[3];
  if (!ForwardGains(n, &g, dg_dz)) {
    Restore();
    std::ostringstream os;
    os << "non-finite network output; parameters restored from the checkpoint of step " << good_step_;
    MarkFault(os.str());
    if (!ForwardGains(n, &g, dg_dz)) {
      MarkFault("non-finite network output after restore; proposing the centre gains");
      last_proposal_ = config_.center;
      have_prev_ = false;
      return last_proposal_;
    }
  }
  // Parameters that just gave a finite output are the checkpoint candidates.
  if (steps_since_checkpoint_ >= config_.checkpoint_interval_steps) Checkpoint();

  const bool finite_obs = obs.valid && std::isfinite(obs.dt_s) && obs.dt_s > 0.0 &&
                          Finite({obs.r_c, obs.x2_c, obs.t_in_c, obs.steam_flow_kg_s, obs.u_applied_kg_s});
  // The stability projection: the loss and the proposal both see the
  // projected gains; the network's gradient passes the factor as a constant
  // (docs/pinn.md, "Stability projection").
  const double c = Project(obs, finite_obs, g);
  dg_dz[0] *= c;
  dg_dz[1] *= c;
  last_proposal_ = g;
  if (!finite_obs) {
    if (config_.learning_enabled) ++stats_.skipped_invalid;
    have_prev_ = false;
    return g;
  }
  const Filtered fn = FilterStep(obs);
  double rate_gt = 0.0, rate_in = 0.0;
  if (have_prev_) {
    const double b = FilterGain(obs.dt_s, config_.rate_filter_s);
    rate_gt = rate_gt_ + b * ((fn.t_gt - filt_.t_gt) / obs.dt_s - rate_gt_);
    rate_in = rate_in_ + b * ((fn.t_in - filt_.t_in) / obs.dt_s - rate_in_);
    if (config_.learning_enabled) Learn(obs, fn, rate_gt, rate_in, dg_dz, g);
  }
  filt_ = fn;
  rate_gt_ = rate_gt;
  rate_in_ = rate_in;
  prev_e_ = obs.e_c;
  prev_t_gt_ = obs.t_gt_c;
  have_prev_ = true;
  return g;
}

double PinnTuner::Project(const Observation& obs, bool usable, Gains& g) {
  stats_.last_projection = 1.0;
  if (config_.stability_margin <= 0.0) return 1.0;
  // Linearised at this step's operating point when its measurements are
  // usable, else at the last usable one: a proposal is never left
  // unprojected because a channel dropped out.
  if (usable) {
    const double f = std::isfinite(obs.leak_estimate_kg_s) ? std::max(0.0, obs.leak_estimate_kg_s) : 0.0;
    const LoopOperatingPoint op{obs.y_c, obs.x2_c, obs.t_in_c, obs.t_gt_c, obs.steam_flow_kg_s, obs.u_applied_kg_s + f};
    if (op.finite()) {
      last_op_ = op;
      last_op_dt_s_ = obs.dt_s;
      have_op_ = true;
    }
  }
  if (!have_op_ || !stability_.SetOperatingPoint(last_op_, last_op_dt_s_)) return 1.0;
  const double target = config_.stability_margin * config_.stability_headroom;
  // One eigenvalue problem: the stable set in the gains' scaling is an
  // interval (0, GM) for this plant (tuners/loop_stability.h), so stable at
  // target >= 1 means a margin of at least target; the supervisor's check,
  // which is the guard, tests k = 1 as well.
  if (stability_.StableAt(g, target)) return 1.0;
  const double gm = stability_.GainMargin(g, 1e-3);
  // Not below the envelope's minima (a proposal outside the envelope would
  // be rejected outright); the supervisor bars what is still short.
  const double c_min = std::max(config_.envelope.kp_min / g.kp, config_.envelope.ki_min / g.ki);
  const double c = std::clamp(gm / target, std::min(c_min, 1.0), 1.0);
  if (c >= 1.0) return 1.0;
  // Clamped against the last ulp so the scaled gains stay inside the box.
  g.kp = std::clamp(c * g.kp, config_.envelope.kp_min, config_.envelope.kp_max);
  g.ki = std::clamp(c * g.ki, config_.envelope.ki_min, config_.envelope.ki_max);
  ++stats_.projected;
  stats_.last_projection = c;
  return c;
}

void PinnTuner::Learn(const Observation& obs, const Filtered& fn, double rate_gt, double rate_in,
                      const double* dg_dz, const Gains& g) {
  FillStepData(obs, fn, rate_gt, rate_in);
  if (config_.rollout_bias_filter_s > 0.0) UpdateRolloutBias(obs.dt_s);
  const PinnLossResult res = objective_.Evaluate(step_, g, f_learn_);
  stats_.last_loss = res;
  Eigen::Vector3d upstream;
  for (int j = 0; j < 3; ++j) upstream(j) = res.dtotal_dgains[j] * dg_dz[j];
  const double gf = res.dphys_df + (config_.data_loss_trains_leak ? res.ddata_df : 0.0);
  if (!std::isfinite(res.total) || !upstream.allFinite() || !std::isfinite(gf) ||
      !std::isfinite(res.phys_curvature_f)) {
    ++stats_.skipped_faults;
    MarkFault("non-finite loss or gradient; update skipped, parameters kept at the last good values");
    return;
  }
  double norm = 0.0;
  if (!BackwardChecked(upstream, &norm)) return;
  StepNetwork(norm);
  StepLeak(res, gf);
  ++stats_.updates;
  ++steps_since_checkpoint_;
}

void PinnTuner::FillStepData(const Observation& obs, const Filtered& fn, double rate_gt, double rate_in) {
  PinnStepData& d = step_;
  d.r_c = obs.r_c;
  d.y_c = obs.y_c;
  d.x2_c = obs.x2_c;
  d.t_in_c = obs.t_in_c;
  d.t_gt_c = obs.t_gt_c;
  d.steam_flow_kg_s = obs.steam_flow_kg_s;
  d.e_c = obs.e_c;
  d.de_c = obs.e_c - prev_e_;
  d.dt_gt_c = obs.t_gt_c - prev_t_gt_;
  d.dt_s = obs.dt_s;
  d.u_applied_kg_s = obs.u_applied_kg_s;
  d.t_gt_rate_c_s = rate_gt;
  d.t_in_rate_c_s = rate_in;
  d.dx1_c_s = (fn.y - filt_.y) / obs.dt_s;
  d.dx2_c_s = (fn.x2 - filt_.x2) / obs.dt_s;
  d.x1_mid_c = 0.5 * (fn.y + filt_.y);
  d.x2_mid_c = 0.5 * (fn.x2 + filt_.x2);
  d.t_in_mid_c = 0.5 * (fn.t_in + filt_.t_in);
  d.t_gt_mid_c = 0.5 * (fn.t_gt + filt_.t_gt);
  d.flow_mid_kg_s = 0.5 * (fn.flow + filt_.flow);
  d.u_mid_kg_s = 0.5 * (fn.u + filt_.u);
  d.leak_estimate_kg_s = std::isfinite(obs.leak_estimate_kg_s) ? obs.leak_estimate_kg_s : 0.0;
  d.leak_sigma_kg_s = std::isfinite(obs.leak_sigma_kg_s) ? obs.leak_sigma_kg_s : 0.0;
}

void PinnTuner::UpdateRolloutBias(double dt_s) {
  PinnStepData& d = step_;
  double rho1 = 0.0, rho2 = 0.0;
  objective_.Residual(d, f_learn_, &rho1, &rho2);
  if (std::isfinite(rho1) && std::isfinite(rho2)) {
    const double b = FilterGain(dt_s, config_.rollout_bias_filter_s);
    bias1_ += b * (rho1 - bias1_);
    bias2_ += b * (rho2 - bias2_);
  }
  d.bias1_c_s = bias1_;
  d.bias2_c_s = bias2_;
}

bool PinnTuner::BackwardChecked(const Eigen::Vector3d& upstream, double* norm_out) {
  net_.Backward(upstream, /*with_input_grad=*/false);
  const double norm = std::sqrt(net_.GradNormSquared());
  stats_.last_grad_norm = norm;
  if (!std::isfinite(norm) || norm > config_.max_grad_norm) {
    ++stats_.skipped_faults;
    std::ostringstream os;
    os << "exploding gradient |g| = " << norm << " > max_grad_norm = " << config_.max_grad_norm
       << "; update skipped, parameters kept at the last good values";
    MarkFault(os.str());
    return false;
  }
  stats_.max_grad_norm_seen = std::max(stats_.max_grad_norm_seen, norm);
  *norm_out = norm;
  return true;
}

void PinnTuner::StepNetwork(double norm) {
  const double scale = (config_.clip_grad_norm > 0.0 && norm > config_.clip_grad_norm) ? config_.clip_grad_norm / norm
                                                                                        : 1.0;
  if (config_.optimizer == PinnOptimizer::kSgd) {
    net_.ApplySgd(config_.learning_rate * scale);
  } else {
    grad_.setZero();
    net_.AddGradientTo(grad_, scale);
    ++adam_t_;
    const double b1 = config_.adam_beta1, b2 = config_.adam_beta2;
    adam_m_ = b1 * adam_m_ + (1.0 - b1) * grad_;
    adam_v_ = b2 * adam_v_ + (1.0 - b2) * grad_.cwiseProduct(grad_);
    const double c1 = 1.0 - std::pow(b1, static_cast<double>(adam_t_));
    const double c2 = 1.0 - std::pow(b2, static_cast<double>(adam_t_));
    net_.params().array() -=
        config_.learning_rate * (adam_m_.array() / c1) / ((adam_v_.array() / c2).sqrt() + config_.adam_epsilon);
  }
}

void PinnTuner::StepLeak(const PinnLossResult& res, double gf) {
  double f_step = 0.0;
  if (res.phys_curvature_f > 0.0) f_step = config_.leak_rate * gf / res.phys_curvature_f;
  else f_step = config_.learning_rate * gf;
  f_learn_ = std::clamp(f_learn_ - f_step, 0.0, config_.leak_max_kg_s);
}

}  // namespace hrsg::tuners
