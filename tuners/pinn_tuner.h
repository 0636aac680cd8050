#pragma once
/// @file The PINN gain tuner (paper Section 3.2): a 3-256-128-64-32-3 tanh
/// network maps the current (e, y, T_gt) to (Kp, Ki, Kff) and learns online at
/// every control step,
///
///   theta <- theta - eta grad L_total,   L_total = L_data + mu L_physics + lambda L_leak,
///
/// with theta = (network weights and biases, a learnable leak f_learn >= 0).
/// The formulation, its derivation and which parameters each gradient reaches
/// are in docs/pinn.md; in short:
///   - L_data: predicted tracking error over a short horizon, from a
///     differentiable explicit-Euler rollout of the reduced model (f1, f2)
///     under the control law with the network's gains and the leak f_learn
///     (plus the filtered physics residual as a constant: offset-free), with
///     the spray valve's and the outlet thermocouple's first-order lags;
///   - L_physics: residual between the measured (filtered) state derivatives
///     and f1, f2 at the applied spray plus f_learn (default,
///     PinnPhysicsResidual::kApplied), or at the command the network's gains
///     give at this step plus f_learn (kCommand);
///   - L_leak: agreement of f_learn with the estimator's f_hat, weighted by
///     its sigma (only when the estimator reports one).
/// What trains the network's weights in the default (kApplied): L_data alone.
/// L_physics and L_leak there depend on f_learn only, so the physics reaches
/// the gains indirectly, through the leak f_learn that the rollout of L_data
/// carries. With kCommand the residual depends on the gains through the
/// would-be command, and its gradient reaches the weights as well (zero while
/// that command sits at a valve limit). docs/pinn.md measures both
/// ("Ablation: what trains the weights"): kCommand is worse on the paper
/// scenario and out of sample (the thermocouple noise, on both sides of its
/// gain gradient, drives Kp to the envelope's minimum), so kApplied stays
/// the default.
/// Reverse-mode gradients are hand-written; tests check them against finite
/// differences (tests/tuners/pinn_tuner_test.cc).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "plant/reduced_model.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/gains.h"
#include "tuners/loop_stability.h"
#include "tuners/mlp.h"
#include "tuners/tuner.h"

namespace hrsg::tuners {

/// Bounded map from the network's raw outputs z to gains, per gain j:
///   g_j = g0_j + (g_max_j - g_min_j) (sigmoid(z_j + c_j) - sigmoid(c_j)),
///   c_j = logit((g0_j - g_min_j) / (g_max_j - g_min_j)),
/// i.e. g_min + (g_max - g_min) sigmoid(z + c) written so that z = 0 gives the
/// centre g0 exactly. Every finite z lands in [g_min, g_max] (the result is
/// clamped there against the last ulp of rounding); dg_j/dz_j =
/// (g_max_j - g_min_j) sigmoid'(z_j + c_j) > 0.
class GainTransform {
 public:
  /// @throws std::invalid_argument if the envelope is invalid or `center` is
  /// not strictly inside it.
  GainTransform(const GainEnvelope& envelope, const Gains& center);
  /// Gains for raw outputs z[0..2] = (kp, ki, kff); `dg_dz` (may be null)
  /// receives the three diagonal derivatives.
  Gains Apply(const double* z, double* dg_dz) const;
  const GainEnvelope& envelope() const { return envelope_; }
  const Gains& center() const { return center_; }

 private:
  GainEnvelope envelope_;
  Gains center_;
  double lo_[3], span_[3], c_[3], sig_c_[3];
};

/// Optimiser of the network parameters.
enum class PinnOptimizer {
  kSgd,   ///< theta -= eta g (the paper); one rank-1 update per layer, no gradient buffer
  kAdam,  ///< Adam (Kingma & Ba) with bias correction; keeps g, m, v buffers
};

/// Which spray the physics residual L_physics is taken at (docs/pinn.md,
/// "L_physics: model residual").
enum class PinnPhysicsResidual {
  /// The applied command (filtered like the measured derivatives) plus
  /// f_learn: the measured derivatives were produced by it, so L_physics
  /// depends on f_learn only and gives the network's weights no gradient.
  kApplied,
  /// The command the network's gains give at this step, u_theta = u_0(g)
  /// (the law's output, clamped to the valve range), entered as its
  /// increment over the applied command on top of the filtered applied
  /// command: u_mid + (u_theta - u_applied) + f_learn. L_physics then
  /// depends on the gains through u_theta and its gradient reaches the
  /// weights (none while u_theta is clamped at a valve limit).
  kCommand,
};

/// Configuration of PinnTuner. Units in brackets; Validate() states the ranges.
struct PinnConfig {
  // --- network and transform
  std::uint64_t seed{1};  ///< initialisation seed of the hidden layers
  GainEnvelope envelope{};
  /// Gains proposed at z = 0 (the first proposal): the SIMC baseline
  /// (tuners/baseline_pi.h) unless set.
  Gains center{BaselinePiGains()};
  /// Output-layer weight scale at initialisation; 0 makes the first
  /// proposal exactly `center` for every input (the default).
  double output_init_scale{0.0};
  /// Input normalisation: n = (e / e_scale, (y - y_ref) / y_scale, (T_gt - tgt_ref) / tgt_scale).
  double input_e_scale_c{5.0};
  double input_y_ref_c{515.0};
  double input_y_scale_c{10.0};
  double input_tgt_ref_c{545.0};
  double input_tgt_scale_c{25.0};

  // --- online learning
  bool learning_enabled{true};  ///< false: frozen (proposals from the initial network only)
  PinnOptimizer optimizer{PinnOptimizer::kSgd};
  double learning_rate{1.0e-2};  ///< eta for the network [-] (losses are normalised)
  double adam_beta1{0.9};
  double adam_beta2{0.999};
  double adam_epsilon{1.0e-8};
  /// Gradient-norm clipping of the whole online gradient: scale it to this
  /// norm if above (0: off, the default).
  double clip_grad_norm{0.0};
  /// Exploding-gradient limit: a step whose gradient norm exceeds it is
  /// skipped, the last good parameters restored, health kDegraded.
  double max_grad_norm{1.0e4};
  /// Steps between checkpoints of the last good parameters (restored after
  /// a non-finite network output).
  int checkpoint_interval_steps{50};
  /// Steps health stays kDegraded after the last fault.
  int degraded_hold_steps{60};

  // --- losses (see docs/pinn.md)
  double mu{1.0};                    ///< weight of L_physics
  /// The spray L_physics is taken at: kApplied (default; the weights learn
  /// from L_data only) or kCommand (the weights learn from L_physics too).
  /// kCommand measured worse (docs/pinn.md, "Ablation: what trains the
  /// weights"); key pinn_physics_residual = "applied" | "command".
  PinnPhysicsResidual physics_residual{PinnPhysicsResidual::kApplied};
  double leak_prior_weight{1.0};     ///< lambda, weight of L_leak (used when leak_sigma > 0)
  double data_scale_c{0.1};          ///< sigma_e [degC] normalising the predicted error
  double physics_scale_x1_c_s{0.01}; ///< sigma_1 [degC/s] normalising the x1 residual
  double physics_scale_x2_c_s{0.01}; ///< sigma_2 [degC/s] normalising the x2 residual
  int horizon_steps{24};             ///< N, Euler steps of the rollout
  double horizon_step_s{5.0};        ///< h [s]
  double derivative_filter_s{10.0};  ///< tau of the first-order filter before differencing [s]
  double rate_filter_s{30.0};        ///< tau smoothing the T_gt and T_in rates used to extrapolate [s]
  /// Offset-free prediction: tau [s] of the filter on the physics residual
  /// (rho_1, rho_2) at the current f_learn, whose value is added to f1, f2 in
  /// the rollout as a constant, so that model mismatch does not appear to
  /// L_data as a predicted drift. 0: off.
  double rollout_bias_filter_s{60.0};
  /// Spray-valve lag in the rollout [s]: the delivered flow v follows the
  /// law's command u through a first-order lag, as the real valve does
  /// (plant/valve.h: pneumatic positioner, tau 3 s). Without it the rollout
  /// sees the spray act at once and underrates the loop's phase lag, which
  /// sets its stability margin at part load. 0: off (the spray of a rollout
  /// step is the command itself).
  double rollout_valve_tau_s{3.0};
  /// Outlet-thermocouple lag in the rollout [s]: the law inside the rollout
  /// acts on a lagged reading m of the predicted outlet x1, as the real loop
  /// does (plant/sensors.h: sheathed thermocouple in a thermowell, tau 5 s);
  /// L_data stays on x1 itself. 0: off (the law sees x1).
  double rollout_sensor_tau_s{5.0};
  /// Learning of f_learn: a Gauss-Newton-scaled projected step
  ///   f <- clamp(f - leak_rate g_f / H_f, 0, leak_max),  H_f = d2(mu L_phys + lambda L_leak)/df2,
  /// so leak_rate is the fraction of the way to the physics optimum per step.
  double leak_rate{0.05};
  double leak_max_kg_s{2.0};         ///< upper bound of f_learn [kg/s]
  /// Whether L_data's gradient also trains f_learn. Off by default: tracking
  /// must not bias fault identification (docs/pinn.md).
  bool data_loss_trains_leak{false};

  // --- stability projection (docs/pinn.md, "Stability projection")
  /// Gain margin the proposal must keep at the current operating point [-]
  /// (tuners/loop_stability.h, on `model` with stability_lags): when the
  /// network's (Kp, Ki) have less than stability_margin x
  /// stability_headroom, both are scaled by GM / (stability_margin x
  /// stability_headroom) (exact: GM(c g) = GM(g) / c), not below the
  /// envelope's minima; Kff is left alone (it does not enter the loop).
  /// 1.3: the supervisor's required margin (SupervisorConfig; MakeSupervisor
  /// sets it to the run's stability_gain_margin unless a pinn_ key sets it),
  /// so the learner does not learn its way into proposals the supervisor
  /// bars. 0: off (the network's gains as they are). [-]
  double stability_margin{1.3};
  /// 1.05: the projection aims 5 % above the margin, so that the
  /// supervisor's check, one slew and one operating point later (it
  /// linearises at the spray with f_hat, the tuner with max(f_hat, 0) too),
  /// does not bar a projected proposal on rounding. [-]
  double stability_headroom{1.05};
  /// The loop's lags for the projection: SupervisorConfig's defaults
  /// (valve 3 s, thermocouple 5 s, 2 transport lags of 5.6 s at a total
  /// flow of 65 kg/s); MakeSupervisor sets the run's.
  LoopLags stability_lags{3.0, 5.0, 2, 5.6, 65.0};

  plant::ReducedModelParams model{};   ///< reduced model used by both losses
  ControlLawParams law{};              ///< valve range and T_ff of the law

  /// Empty if valid, else "field: value (expected ...)".
  std::string Validate() const;
};

/// Everything one online step's losses need, built by the tuner from the
/// current and previous observations (exposed for tests).
struct PinnStepData {
  // rollout start (current measurements) and the law's increments
  double r_c{515.0}, y_c{515.0}, x2_c{0.0}, t_in_c{0.0}, t_gt_c{530.0}, steam_flow_kg_s{65.0};
  double e_c{0.0};           ///< r - y now [degC]
  double de_c{0.0};          ///< e_k - e_{k-1} [degC]
  double dt_gt_c{0.0};       ///< T_gt,k - T_gt,k-1 [degC]
  double dt_s{1.0};          ///< control step [s]
  double u_applied_kg_s{0.0};
  double t_gt_rate_c_s{0.0}; ///< filtered dT_gt/dt for extrapolation [degC/s]
  double t_in_rate_c_s{0.0}; ///< filtered dT_in/dt [degC/s]
  // physics residual (filtered signals, midpoint of the last step)
  double dx1_c_s{0.0}, dx2_c_s{0.0};  ///< measured derivatives of the filtered states [degC/s]
  double x1_mid_c{515.0}, x2_mid_c{0.0}, t_in_mid_c{0.0}, t_gt_mid_c{530.0}, flow_mid_kg_s{65.0};
  double u_mid_kg_s{0.0};             ///< filtered applied command at the midpoint [kg/s]
  // estimator
  double leak_estimate_kg_s{0.0}, leak_sigma_kg_s{0.0};
  // offset-free rollout: constant terms added to f1, f2 [degC/s] (not differentiated)
  double bias1_c_s{0.0}, bias2_c_s{0.0};
};

/// Loss values and gradients of one step.
struct PinnLossResult {
  double data{0.0}, physics{0.0}, leak{0.0}, total{0.0};
  /// dL_total/d(kp, ki, kff): L_data's part, plus mu L_physics's part with
  /// PinnPhysicsResidual::kCommand (L_leak never depends on the gains).
  double dtotal_dgains[3]{0.0, 0.0, 0.0};
  /// mu dL_physics/d(kp, ki, kff), the physics part of dtotal_dgains:
  /// exactly 0 with kApplied, and with kCommand while u_0 is clamped.
  double dphys_dgains[3]{0.0, 0.0, 0.0};
  double ddata_df{0.0};                    ///< dL_data/df_learn
  double dphys_df{0.0};                    ///< d(mu L_physics + lambda L_leak)/df_learn
  double phys_curvature_f{0.0};            ///< d2(mu L_physics + lambda L_leak)/df2 (Gauss-Newton)
  double u0_kg_s{0.0};                     ///< would-be command at this step
  double x1_end_c{0.0};                    ///< predicted x1 at the end of the horizon
  int saturated_steps{0};                  ///< rollout commands u_0..u_{N-1} clamped to a valve limit
};

/// The online objective (pure: no state). docs/pinn.md derives it.
class PinnObjective {
 public:
  /// @throws std::invalid_argument if the model parameters are invalid.
  explicit PinnObjective(const PinnConfig& config);
  /// Losses at gains g and leak f for the step data d, with reverse-mode
  /// gradients. Uses scratch buffers allocated once: not thread-safe.
  PinnLossResult Evaluate(const PinnStepData& d, const Gains& g, double f_learn_kg_s) const;
  /// Physics residuals at the applied spray, rho = measured derivative -
  /// f(x_mid, u_mid + f) [degC/s], whatever physics_residual says: the
  /// offset-free rollout bias estimates the model's mismatch, which does not
  /// depend on the gains.
  void Residual(const PinnStepData& d, double f_learn_kg_s, double* rho1, double* rho2) const;
  /// Network input for (e, y, T_gt) (normalisation in PinnConfig).
  Eigen::Vector3d NetworkInput(double e_c, double y_c, double t_gt_c) const;

 private:
  /// What the forward and reverse sweeps of the rollout share.
  struct Rollout {
    int n;                       ///< horizon steps N
    double h;                    ///< Euler step [s]
    double umin, umax;           ///< the law's valve range [kg/s]
    double r;                    ///< setpoint held over the horizon [degC]
    double inv_n_s2;             ///< 1 / (N sigma_e^2), L_data's normalisation
    bool valve_lag, sensor_lag;  ///< whether v and m are lagged states or aliases of u and x1
    double a_v, a_m;             ///< their per-step filter gains
  };
  Rollout RolloutOf(const PinnStepData& d) const;
  /// Forward sweep: fills the tape and res.data, u0_kg_s, x1_end_c, saturated_steps.
  void ForwardRollout(const Rollout& ro, const PinnStepData& d, const Gains& g, double f_learn_kg_s,
                      PinnLossResult& res) const;
  /// Reverse sweep over the tape: res.dtotal_dgains (L_data's part) and res.ddata_df.
  void ReverseRollout(const Rollout& ro, const PinnStepData& d, const Gains& g, PinnLossResult& res) const;
  /// L_physics and L_leak, res.total, and their gradients (after the sweeps:
  /// reads u_0 from the tape and adds to res.dtotal_dgains).
  void PhysicsAndLeak(const PinnStepData& d, double f_learn_kg_s, PinnLossResult& res) const;

  PinnConfig config_;
  plant::ReducedModel model_;
  // rollout tape, sized horizon_steps + 1 once: states x1, x2, command u,
  // delivered valve flow v and thermocouple reading m (copies of u and x1
  // when their lag is off)
  mutable std::vector<double> x1_, x2_, u_, v_, m_;
  mutable std::vector<char> unsat_;
  mutable std::vector<plant::ReducedJacobian> jac_;
};

/// Counters of what the online learner did.
struct PinnStats {
  long steps{0};             ///< DoPropose calls
  long updates{0};           ///< applied parameter updates
  long skipped_invalid{0};   ///< learning skipped: observation invalid or non-finite
  long skipped_faults{0};    ///< updates skipped for a NaN/Inf or exploding gradient
  long restores{0};          ///< checkpoint restores after a non-finite network output
  long projected{0};         ///< proposals scaled by the stability projection
  double last_projection{1.0};  ///< factor of the last proposal's (Kp, Ki) (1: untouched)
  double last_grad_norm{0.0};
  double max_grad_norm_seen{0.0};  ///< largest network-gradient norm of an applied update
  PinnLossResult last_loss{};
};

/// The PINN tuner. Propose() at step k: forward pass at theta_k on the current
/// (e, y, T_gt) -> proposal; then, if learning and the observation is valid,
/// losses and gradients at theta_k from the data of the last step and the
/// update to theta_{k+1}. Learns whether or not it is in control (the
/// observation carries the applied command). Never throws from Propose; a
/// proposal is always finite and inside the envelope.
class PinnTuner final : public GainTuner {
 public:
  /// @throws std::invalid_argument naming the field if config is invalid.
  explicit PinnTuner(PinnConfig config = {});

  std::string_view name() const override { return "pinn"; }
  TunerHealth health() const override;
  std::string health_detail() const override { return detail_; }

  const PinnConfig& config() const { return config_; }
  const PinnStats& stats() const { return stats_; }
  const Mlp& network() const { return net_; }
  /// Mutable access for tests and fault injection.
  Mlp& mutable_network() { return net_; }
  double leak_learned_kg_s() const { return f_learn_; }
  const GainTransform& transform() const { return transform_; }
  const PinnObjective& objective() const { return objective_; }
  /// The step data of the last learning step (valid when stats().updates or
  /// skipped_faults advanced on it).
  const PinnStepData& last_step_data() const { return step_; }
  /// Proposal the network gives now for (e, y, T_gt), without learning.
  Gains Peek(double e_c, double y_c, double t_gt_c);

 protected:
  Gains DoPropose(const Observation& obs) override;

 private:
  struct Filtered {
    double y{0.0}, x2{0.0}, t_in{0.0}, t_gt{0.0}, flow{0.0}, u{0.0};
  };
  bool ForwardGains(const Eigen::Vector3d& n, Gains* g, double* dg_dz);
  void Checkpoint();
  void Restore();
  void MarkFault(const std::string& what);
  Filtered FilterStep(const Observation& obs) const;
  void Learn(const Observation& obs, const Filtered& fn, double rate_gt, double rate_in, const double* dg_dz,
             const Gains& g);
  // The stages of Learn.
  /// step_ from this observation, its filtered signals fn and the previous ones (filt_).
  void FillStepData(const Observation& obs, const Filtered& fn, double rate_gt, double rate_in);
  /// Filters the physics residual into the offset-free rollout's bias (bias1_, bias2_ -> step_).
  void UpdateRolloutBias(double dt_s);
  /// Backpropagates `upstream` through the network; false (fault marked, no
  /// update) if the gradient norm, returned in *norm_out, is not finite or too large.
  bool BackwardChecked(const Eigen::Vector3d& upstream, double* norm_out);
  /// The optimiser's step on the network parameters (SGD or Adam), clipped to clip_grad_norm.
  void StepNetwork(double norm);
  /// The projected Gauss-Newton step of f_learn along its gradient gf.
  void StepLeak(const PinnLossResult& res, double gf);

  /// Scales (Kp, Ki) onto the admissible set at the observation's operating
  /// point (PinnConfig::stability_margin), or at the last usable one when
  /// `usable` is false; returns the factor (1: untouched).
  double Project(const Observation& obs, bool usable, Gains& g);

  PinnConfig config_;
  GainTransform transform_;
  PinnObjective objective_;
  LoopAnalyzer stability_;
  LoopOperatingPoint last_op_{};  ///< the last usable operating point (projection)
  double last_op_dt_s_{1.0};
  bool have_op_{false};
  Mlp net_;
  double f_learn_{0.0};
  // checkpoint of the last good parameters
  Mlp::Vector good_params_;
  double good_f_{0.0};
  long good_step_{0};
  long steps_since_checkpoint_{0};
  // Adam state
  Mlp::Vector grad_, adam_m_, adam_v_;
  long adam_t_{0};
  // memory of the previous valid observation
  bool have_prev_{false};
  double prev_e_{0.0}, prev_t_gt_{0.0};
  Filtered filt_{};
  double rate_gt_{0.0}, rate_in_{0.0};
  double bias1_{0.0}, bias2_{0.0};
  PinnStepData step_{};
  Gains last_proposal_{};
  PinnStats stats_{};
  long steps_since_fault_{-1};  // -1: never faulted
  std::string detail_;
};

}  // namespace hrsg::tuners
