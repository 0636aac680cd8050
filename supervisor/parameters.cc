#include "supervisor/parameters.h"

#include "supervisor/policy.h"
#include "supervisor/supervisor.h"
#include "tuners/pinn_tuner.h"

namespace hrsg::supervisor {

namespace {

static_assert(static_cast<int>(tuners::PinnPhysicsResidual::kApplied) == 0 &&
                  static_cast<int>(tuners::PinnPhysicsResidual::kCommand) == 1,
              "pinn_physics_residual's choices are \"applied,command\", in the enum's order");

using scenarios::ParameterRow;

/// An entry for the field `Ref{}(t)` of a T: `ref` is a captureless lambda
/// `[](auto& t) -> auto& { return t.field; }` (for a const T too).
template <class T, class Ref>
SupervisorParameter Entry(const ParameterRow& row, Ref ref) {
  return {scenarios::MakeParameterKey<T>(row, ref), scenarios::MakeParameterField<T>(ref)};
}
template <class Ref>
SupervisorParameter Policy(const ParameterRow& row, Ref ref) {
  return Entry<PolicyParams>(row, ref);
}
template <class Ref>
SupervisorParameter Config(const ParameterRow& row, Ref ref) {
  return Entry<SupervisorConfig>(row, ref);
}
template <class Ref>
SupervisorParameter Pinn(const ParameterRow& row, Ref ref) {
  return Entry<tuners::PinnConfig>(row, ref);
}

constexpr double kDay = 86400.0;

std::vector<SupervisorParameter> Table() {
  // Why each default is what it is: docs/supervisor.md and the comments of
  // the fields (supervisor/policy.h, supervisor/supervisor.h,
  // tuners/pinn_tuner.h). The ranges are physical: what a unit of this class
  // could need, wide enough for any sensible tuning, narrow enough that a
  // typo (a value in the wrong unit) is refused.
  return {
      // ---- the policies (PolicyParams)
      Policy({"hysteresis", "-", 0.0, 0.99, "predicted-cost: relative margin"},
             [](auto& p) -> auto& { return p.hysteresis; }),
      Policy({"min_dwell_s", "s", 0.0, kDay, "predicted-cost: minimum dwell"},
             [](auto& p) -> auto& { return p.min_dwell_s; }),
      Policy({"cost_floor", "-", 0.0, 1.0e6, "predicted-cost: absolute margin on J"},
             [](auto& p) -> auto& { return p.cost_floor; }),
      Policy({"servo_hold_s", "s", 0.0, kDay, "predicted-cost, simplex, transient: PI after a setpoint move"},
             [](auto& p) -> auto& { return p.servo_hold_s; }),
      Policy({"fault_hold_s", "s", 0.0, kDay, "fault: hold after the alarm clears"},
             [](auto& p) -> auto& { return p.fault_hold_s; }),
      Policy({"rest_s", "s", 1.0, kDay, "transient: rest before PI takes the valve back"},
             [](auto& p) -> auto& { return p.rest_s; }),
      Policy({"handback_tolerance_kg_s", "kg/s", 0.0, 2.0, "transient: quiet-step tolerance"},
             [](auto& p) -> auto& { return p.handback_tolerance_kg_s; }),
      Policy({"handback_max_wait_s", "s", 0.0, kDay, "transient: longest wait for a quiet step"},
             [](auto& p) -> auto& { return p.handback_max_wait_s; }),
      Policy({"cover_window_s", "s", 1.0, 3600.0,
              "transient:+cover: gain-motion window, and the least time the cover drives"},
             [](auto& p) -> auto& { return p.cover.window_s; }),
      Policy({"cover_enter", "-", 1.0e-6, 100.0, "transient:+cover: gain motion above which the learner is adapting"},
             [](auto& p) -> auto& { return p.cover.enter; }),
      Policy({"cover_exit", "-", 1.0e-6, 100.0,
              "transient:+cover: gain motion below which the learner has settled, at most cover_enter"},
             [](auto& p) -> auto& { return p.cover.exit; }),
      // ---- the supervisor (SupervisorConfig)
      Config({"simplex_band_c", "degC", 0.1, 100.0, "Simplex envelope around the setpoint"},
             [](auto& c) -> auto& { return c.simplex_band_c; }),
      Config({"simplex_clear_steps", "steps", 1.0, kDay, "Simplex clear condition"},
             [](auto& c) -> auto& { return c.simplex_clear_steps; }),
      Config({"t_max_c", "degC", 300.0, 700.0, "outlet design limit of the envelope"},
             [](auto& c) -> auto& { return c.t_max_c; }),
      Config({"t_sat_c", "degC", 100.0, 374.0, "drum saturation temperature (374 degC: water's critical point)"},
             [](auto& c) -> auto& { return c.t_sat_c; }),
      Config({"saturation_margin_c", "degC", 0.0, 200.0,
              "minimum superheat after the spray; t_sat_c + saturation_margin_c below t_max_c"},
             [](auto& c) -> auto& { return c.saturation_margin_c; }),
      Config({"setpoint_move_c", "degC", 1.0e-6, 10.0, "a setpoint change larger than this is a move"},
             [](auto& c) -> auto& { return c.setpoint_move_c; }),
      Config({"disturbance_error_c", "degC", 1.0e-6, 100.0, "transient: error band"},
             [](auto& c) -> auto& { return c.disturbance_error_c; }),
      Config({"disturbance_fast_s", "s", 1.0e-3, 3600.0, "transient: fast load-input filter, below disturbance_slow_s"},
             [](auto& c) -> auto& { return c.disturbance_fast_s; }),
      Config({"disturbance_slow_s", "s", 1.0e-3, kDay, "transient: slow load-input filter"},
             [](auto& c) -> auto& { return c.disturbance_slow_s; }),
      Config({"disturbance_exhaust_c", "degC", 1.0e-6, 100.0, "transient: exhaust threshold"},
             [](auto& c) -> auto& { return c.disturbance_exhaust_c; }),
      Config({"disturbance_flow_kg_s", "kg/s", 1.0e-6, 100.0, "transient: steam-flow threshold"},
             [](auto& c) -> auto& { return c.disturbance_flow_kg_s; }),
      Config({"handback_filter_s", "s", 1.0e-3, 3600.0, "transient: applied-command filter"},
             [](auto& c) -> auto& { return c.handback_filter_s; }),
      Config({"oscillation_filter_s", "s", 0.0, 600.0, "oscillation monitor: error filter"},
             [](auto& c) -> auto& { return c.oscillation.filter_s; }),
      Config({"oscillation_amplitude_c", "degC", 1.0e-6, 100.0, "oscillation monitor: acceptable amplitude"},
             [](auto& c) -> auto& { return c.oscillation.amplitude_c; }),
      Config({"oscillation_period_s", "s", 1.0, kDay, "oscillation monitor: period"},
             [](auto& c) -> auto& { return c.oscillation.period_s; }),
      Config({"oscillation_count", "-", 2.0, 1000.0, "oscillation monitor: large half-waves"},
             [](auto& c) -> auto& { return c.oscillation.count; }),
      Config({"oscillation_hold_steps", "steps", 1.0, 1.0e7, "oscillation latch"},
             [](auto& c) -> auto& { return c.oscillation_hold_steps; }),
      Config({"oscillation_max_doublings", "-", 0.0, 10.0, "oscillation latch: doublings of the hold on repeats"},
             [](auto& c) -> auto& { return c.oscillation_max_doublings; }),
      Config({"oscillation_repeat_window_s", "s", 1.0, 1.0e7,
              "oscillation latch: a repeat is a trip this soon after the last clear"},
             [](auto& c) -> auto& { return c.oscillation_repeat_window_s; }),
      Config({"latch_clear_steps", "steps", 1.0, 1.0e6, "a tuner latch's clear condition"},
             [](auto& c) -> auto& { return c.latch_clear_steps; }),
      Config({"oscillation_ref_flow_kg_s", "kg/s", 1.0e-3, 1.0e3,
              "oscillation monitor: the period is stretched by this over the measured flow"},
             [](auto& c) -> auto& { return c.oscillation_ref_flow_kg_s; }),
      Config({"oscillation_max_period_scale", "-", 1.0, 100.0, "oscillation monitor: largest stretch of the period"},
             [](auto& c) -> auto& { return c.oscillation_max_period_scale; }),
      Config({"saturation_window_s", "s", 1.0, kDay, "saturation monitor: window"},
             [](auto& c) -> auto& { return c.saturation_window_s; }),
      Config({"saturation_share", "-", 1.0e-3, 1.0,
              "saturation monitor: share of the window with the command at a valve limit that latches the learners"},
             [](auto& c) -> auto& { return c.saturation_share; }),
      Config({"stability_check", "-", 0.0, 1.0,
              "stability check of every proposal, 1 on, 0 off (docs/supervisor.md, \"Stability check\")"},
             [](auto& c) -> auto& { return c.stability_check; }),
      Config({"stability_gain_margin", "-", 1.0, 100.0, "stability check: gain margin a proposal's loop must have"},
             [](auto& c) -> auto& { return c.stability_gain_margin; }),
      Config({"stability_dwell_s", "s", 1.0e-3, kDay,
              "stability check: how long a barred tuner's proposals must pass before it may drive again"},
             [](auto& c) -> auto& { return c.stability_dwell_s; }),
      // ---- the PINN tuner (tuners::PinnConfig), for ablations
      Pinn({"pinn_learning", "-", 0.0, 1.0, "the PINN learns online, 1; 0: frozen at its initial network, the SIMC gains"},
           [](auto& n) -> auto& { return n.learning_enabled; }),
      Pinn({"pinn_mu", "-", 0.0, 1.0e6, "the PINN's weight of L_physics (docs/pinn.md)"},
           [](auto& n) -> auto& { return n.mu; }),
      Pinn({"pinn_leak_prior_weight", "-", 0.0, 1.0e6, "the PINN's weight of L_leak"},
           [](auto& n) -> auto& { return n.leak_prior_weight; }),
      Pinn({"pinn_rollout_valve_tau_s", "s", 0.0, 600.0,
            "the valve lag in the PINN's rollout, 0 off (unset: the run's valve's)"},
           [](auto& n) -> auto& { return n.rollout_valve_tau_s; }),
      Pinn({"pinn_rollout_sensor_tau_s", "s", 0.0, 600.0,
            "the thermocouple lag in the PINN's rollout, 0 off (unset: the run's sensor's)"},
           [](auto& n) -> auto& { return n.rollout_sensor_tau_s; }),
      Pinn({"pinn_stability_margin", "-", 1.0, 100.0,
            "the gain margin the PINN's proposals are projected onto, 0 off (unset: stability_gain_margin)", nullptr,
            true},
           [](auto& n) -> auto& { return n.stability_margin; }),
      Pinn({"pinn_physics_residual", "-", 0.0, 1.0,
            "the spray the PINN's L_physics is taken at: the applied one (its gradient reaches f_learn only) or the "
            "command the network's gains give at this step (it reaches the weights too); measured worse, see "
            "docs/pinn.md, \"Ablation: what trains the weights\"",
            "applied,command"},
           [](auto& n) -> auto& { return n.physics_residual; }),
  };
}

/// The keys alone, as the scenario loader reads them.
const std::vector<scenarios::ParameterKey>& LoaderKeys() {
  static const std::vector<scenarios::ParameterKey> keys = scenarios::ParameterKeys(SupervisorParameters());
  return keys;
}

// The loader's [supervisor] keys are this table's, from the start of every
// program that links it (every program that applies a [supervisor] table does:
// ApplySupervisorSpec is built on this file).
[[maybe_unused]] const bool kDeclared =
    (scenarios::DeclareParameterKeys(scenarios::ParameterSet::kSupervisor, &LoaderKeys), true);

}  // namespace

const std::vector<SupervisorParameter>& SupervisorParameters() {
  static const std::vector<SupervisorParameter> table = Table();
  return table;
}

const SupervisorParameter* FindSupervisorParameter(std::string_view key) {
  return scenarios::FindParameter(SupervisorParameters(), key);
}

void SetSupervisorParameters(const std::map<std::string, double>& values, SupervisorConfig& config,
                             PolicyParams& policy, tuners::PinnConfig& pinn, const std::string& at) {
  scenarios::SetParameters(SupervisorParameters(), scenarios::ParameterSet::kSupervisor, values, at, policy, config,
                           pinn);
}

std::string CheckParameterFields(const SupervisorConfig& config) {
  return scenarios::CheckParameterFields(SupervisorParameters(), config);
}
std::string CheckParameterFields(const PolicyParams& policy) {
  return scenarios::CheckParameterFields(SupervisorParameters(), policy);
}

std::string SupervisorParametersMarkdown() {
  return scenarios::ParameterMarkdownHeader() +
         "| `policy` | string | a name of `hrsg policies` | `fixed:pi` | the policy |\n" +
         scenarios::ParameterMarkdownRows(SupervisorParameters(), PolicyParams{}, SupervisorConfig{},
                                          tuners::PinnConfig{});
}

}  // namespace hrsg::supervisor
