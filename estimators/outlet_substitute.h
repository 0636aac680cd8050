#pragma once
/// @file Engineer-defined substitute for the outlet temperature y
/// (docs/reliability.md R3, fourth level): a model estimate the loop can close on
/// when the outlet thermocouple is lost for longer than the hold.
///
/// The reduced model's first equation (plant/reduced_model.h), driven by the
/// measured desuperheater outlet x2, exhaust T_gt and steam flow:
///
///   dx1/dt = K2 [ K1 (T_gt - T_ref) + w (x2 - x1) ],   w = m_s + s
///
/// With the inputs held over a step (zero-order hold, as the loop applies
/// them) the equation is linear in x1 with a constant coefficient, so the
/// step is its exact solution, not a numerical integration:
///
///   x1_ss = x2 + K1 (T_gt - T_ref) / w,   a = K2 w
///   x1(t + dt) = x1_ss + (x1(t) - x1_ss) exp(-a dt)
///
/// The model's offset from the plant (calibration mismatch, the thermocouple's
/// bias) is tracked while y is usable by a first-order filter of the
/// difference, b += (1 - exp(-dt / tau_b)) ((y_meas - x1) - b), and frozen
/// while y is not: the substitute is x1 + b.
///
/// Sign convention: as the model's, spray cools (s > 0 raises w and pulls x1
/// towards x2, which the spray has already lowered).
///
/// Availability: the model needs x2, T_gt and the steam flow every step,
/// inside the envelope it was calibrated in (OutletSubstituteConfig). A
/// sample of one of them that is not usable (a rejected spike, a dropout) is
/// coasted over: the last usable inputs stay held, for at most max_coast_s in
/// a row. Beyond that, or outside the envelope, the state is unknown, and the
/// substitute is unavailable until y is usable again to restart it
/// (x1 = y_meas - b). The
/// first start is at the model's steady state with the bias taking up the
/// difference to y, so that no start transient is mistaken for plant motion.
/// A non-finite state or bias (which finite inputs inside the envelope cannot
/// produce) is dropped and restarted from y.
///
/// The inputs are the measured values, held over the step: x2 is itself a
/// lagged, noisy plant state rather than a true zero-order-hold input, so the
/// step is exact for the model as driven, not for the plant.

#include <limits>
#include <string>

#include "plant/reduced_model.h"

namespace hrsg::estimators {

struct OutletSubstituteConfig {
  /// Time constant tau_b of the bias filter [s]: 600 s. Long against the
  /// final superheater's 90 s lag, so the bias holds the steady mismatch and
  /// not a transient's, and it averages the outlet noise down by
  /// sqrt(dt / 2 tau_b) (0.05 degC -> 0.0014 degC at dt = 1 s).
  double bias_filter_s{600.0};
  /// The envelope in which the model is trusted: steam flow [kg/s] and
  /// exhaust temperature [degC]. Outside it the substitute is unavailable.
  /// The exhaust-heat term K1 (T_gt - T_ref) / w is linearised about the
  /// calibration point and grows without bound as w -> 0 (about +2180 degC
  /// at 1 kg/s), so far from the data it was fitted to the estimate is
  /// meaningless. Defaults: the shipped calibration's experiment
  /// (plant/calibration.cc) spans 58-72 kg/s and 530-575 degC; with a margin
  /// of 6 kg/s and 10-15 degC, the substitute's error over a 30 min loss
  /// through a ramp to just inside each edge stayed within 0.18 degC
  /// (tests/integration/substitute_test.cc), against 0.29 degC at 45 kg/s
  /// and 2.14 degC at 15 kg/s.
  double min_steam_flow_kg_s{52.0};
  double max_steam_flow_kg_s{78.0};
  double min_exhaust_c{520.0};
  double max_exhaust_c{590.0};
  /// The substitute's own range [degC]: y's physical range (the outlet
  /// validator's, estimators/input_quality.cc); a value outside it is not used.
  double min_value_c{250.0};
  double max_value_c{650.0};
  /// Longest run of steps [s] over which a missing input (x2, T_gt or the
  /// steam flow not usable) is replaced by its last usable value: 5 s, 0..60
  /// (0: none). x1 follows x2 with the final superheater's ~90 s lag, so an
  /// x2 held 5 s off by d moves x1 by about d 5 / 90 (0.06 degC per degC);
  /// one rejected spike then does not end the substitute, a lost channel does.
  double max_coast_s{5.0};
  /// Empty if valid, else what is wrong, naming the [fallback] key of the
  /// field (estimators/fallback_parameters.h), e.g. "substitute_min_flow_kg_s
  /// (90) must be below substitute_max_flow_kg_s (78)", or the field for
  /// min_value_c and max_value_c, which no key sets.
  std::string Validate() const;
};

/// One step's inputs; a quantity that is not usable this step is NaN.
struct OutletSubstituteInputs {
  double dt_s{1.0};               ///< time since the previous step [s], > 0
  double y_meas_c{std::numeric_limits<double>::quiet_NaN()};  ///< measured outlet [degC], NaN if not usable
  double x2_c{std::numeric_limits<double>::quiet_NaN()};      ///< measured desuperheater outlet [degC]
  double t_gt_c{std::numeric_limits<double>::quiet_NaN()};    ///< measured exhaust temperature [degC]
  double steam_flow_kg_s{std::numeric_limits<double>::quiet_NaN()};  ///< measured steam flow [kg/s]
  /// Total spray [kg/s]: the applied valve command plus the sized leak
  /// (0 if it is not finite); it only enters w = m_s + s, ~1 of 65 kg/s.
  double spray_kg_s{0.0};
};

class OutletSubstitute {
 public:
  /// @throws std::invalid_argument naming the field if the model or the config is invalid.
  OutletSubstitute(plant::ReducedModelParams model, OutletSubstituteConfig config = {});

  /// Advances the model from the previous step (with that step's inputs
  /// held) to this one, then updates the bias if y is usable. Never throws.
  void Update(const OutletSubstituteInputs& in);

  /// Whether value_c() can be used this step: the model is started, its
  /// inputs were usable on this step and the previous one and inside the
  /// envelope, and the value is finite and inside its range.
  bool available() const { return available_; }
  /// Available, on inputs held over a missing sample (see max_coast_s).
  bool coasting() const { return coast_s_ > 0.0; }
  /// Why not, when not available ("" when it is): e.g. "x2 not usable",
  /// "steam flow 45 kg/s outside [52, 78]", "not started".
  const std::string& unavailable_reason() const { return why_; }
  /// The substitute x1 + b [degC]; NaN when not available.
  double value_c() const;
  double model_c() const { return x1_c_; }  ///< the model state x1 [degC] (NaN before the start)
  double bias_c() const { return bias_c_; }  ///< the tracked offset b = y - x1 [degC]
  const OutletSubstituteConfig& config() const { return config_; }

 private:
  // The stages of Update.
  /// Moves x1 over dt_s on the held inputs (the exact step); loses the state without them.
  void Advance(double dt_s, bool dt_ok);
  /// Drops a non-finite state (restart from y) or bias (relearnt from y).
  void DropNonFinite();
  /// (Re)starts x1 on y: at x1_ss_c the first time, on y - b after.
  void Start(double x1_ss_c, double y_meas_c);
  /// Holds this step's inputs over the next, or counts the coast over a missing one.
  void HoldInputs(bool coast, double dt_s, bool inputs_ok, double x1_ss_c, double w_kg_s);
  /// The unavailable_reason() of usable inputs: not started, or the value out of range ("" if neither).
  std::string StateReason(double value_c) const;

  plant::ReducedModelParams model_;
  OutletSubstituteConfig config_;
  double x1_c_{std::numeric_limits<double>::quiet_NaN()};
  double bias_c_{0.0};
  bool started_{false};      // x1 follows the plant (advanced every step since its start)
  bool bias_known_{false};   // b has been set once: a restart keeps it
  bool available_{false};
  std::string why_{"not started"};
  // The previous step's inputs, held over the step now being advanced.
  bool held_ok_{false};
  double held_x1_ss_c_{0.0};
  double held_rate_per_s_{0.0};
  double coast_s_{0.0};  // time the held inputs have stood in for missing ones [s]
};

}  // namespace hrsg::estimators
