#pragma once
/// @file Arbitration policies: which tuner's gains drive the valve. A policy is
/// a pure function of the scoreboard (every tuner's proposal this step), the
/// leak estimate and the supervisor's state; a decision is data.

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "estimators/leak_estimate.h"
#include "tuners/gains.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {

/// One tuner's entry this step.
struct Proposal {
  std::string tuner;           ///< tuner id, e.g. "pi"
  tuners::Gains gains;         ///< as proposed (may be invalid)
  bool valid{false};           ///< finite, inside the envelope, tuner not failed
  std::string rejection;       ///< why not valid (empty if valid)
  tuners::TunerHealth health{tuners::TunerHealth::kOk};
  /// Model look-ahead (supervisor/predictor.h), when the policy or the safety
  /// check asked for it and the proposal is valid.
  bool has_prediction{false};
  double predicted_cost{0.0};
  double predicted_y_min_c{0.0};
  double predicted_y_max_c{0.0};
  /// How far the tuner's proposal moved over the policy's
  /// gain_motion_window_s() (computed by the supervisor only for a policy
  /// that asks for it): the larger of kp's and ki's range over the window,
  /// each relative to its mean magnitude, (max - min) / mean|.| [-]. NaN
  /// until the window holds gain_motion_window_s of consecutive proposals
  /// that passed validation (a rejected proposal restarts it). The window
  /// runs from the newest proposal at least that old, so it spans the time
  /// whatever the control period.
  double gain_motion{std::numeric_limits<double>::quiet_NaN()};
};

struct Scoreboard {
  double t_s{0.0};
  std::vector<Proposal> proposals;  ///< index 0 is always the PI baseline
};

struct SupervisorState {
  int active{0};                 ///< index into the scoreboard
  double active_since_s{0.0};    ///< time of the last switch
  double last_alarm_s{-1e300};   ///< last step the leak alarm was up [s]
  double t_now_s{0.0};           ///< time of the step being decided [s]
  /// Last step the setpoint moved by more than Supervisor's threshold [s].
  double last_setpoint_move_s{-1e300};
  /// Disturbance detector (SupervisorConfig::disturbance_*), for policies
  /// that tell transients from rest. Last step the measured control error
  /// exceeded disturbance_error_c [s]:
  double last_error_excursion_s{-1e300};
  /// Last step a measured load input moved (exhaust temperature or steam flow,
  /// fast-minus-slow filter beyond its threshold) or the leak alarm was raised
  /// (its rising edge) [s]:
  double last_load_disturbance_s{-1e300};
  /// What was seen at the later of the two: "error", "exhaust_temp",
  /// "steam_flow" or "leak_alarm" (static strings), and its value (degC,
  /// degC, kg/s, kg/s f_hat).
  const char* disturbance{""};
  double disturbance_value{0.0};
  /// Applied command of the previous step minus its filtered value
  /// (SupervisorConfig::handback_filter_s) [kg/s]: the part of the command a
  /// bumpless hand-over would make the incoming law's integrator inherit.
  double command_deviation_kg_s{0.0};
};

struct Decision {
  int active{0};
  std::string reason;  ///< machine-readable cause code, e.g. "policy", "fallback_invalid"
  std::string detail;  ///< human-readable evidence
};

class ArbitrationPolicy {
 public:
  virtual ~ArbitrationPolicy() = default;
  virtual std::string name() const = 0;
  virtual Decision Decide(const Scoreboard& board, const estimators::LeakEstimate& leak,
                          const SupervisorState& state) const = 0;
  /// True if Decide needs Proposal::predicted_cost.
  virtual bool wants_prediction() const { return false; }
  /// True if the supervisor must reject, before actuation, a non-PI choice
  /// whose predicted trajectory leaves the temperature envelope (Simplex).
  virtual bool safety_lookahead() const { return false; }
  /// Whether the supervisor's oscillation monitor may latch the driving
  /// tuner out (docs/supervisor.md, "Oscillation monitor"): every policy
  /// that arbitrates; a fixed policy is the tuner as it is.
  virtual bool monitors_oscillation() const { return true; }
  /// Whether the supervisor's stability check may bar a proposal from
  /// driving (docs/supervisor.md, "Stability check"): every policy that
  /// arbitrates; a fixed policy is the tuner as it is.
  virtual bool checks_stability() const { return monitors_oscillation(); }
  /// Window of Proposal::gain_motion [s]; 0: the policy does not use it (and
  /// the supervisor does not compute it).
  virtual double gain_motion_window_s() const { return 0.0; }
};

/// `fixed:<tuner>`: that tuner always drives (unless its proposal is invalid,
/// in which case the supervisor's safety fallback to PI applies).
class FixedPolicy final : public ArbitrationPolicy {
 public:
  FixedPolicy(std::string tuner, int index) : tuner_(std::move(tuner)), index_(index) {}
  std::string name() const override { return "fixed:" + tuner_; }
  Decision Decide(const Scoreboard&, const estimators::LeakEstimate&, const SupervisorState&) const override {
    return {index_, "policy", "fixed:" + tuner_};
  }
  bool monitors_oscillation() const override { return false; }

 private:
  std::string tuner_;
  int index_;
};

/// `fault:<tuner>`: the PI baseline drives until the leak alarm is raised,
/// then <tuner>; back to PI once the alarm has been clear for hold_s.
class FaultTriggeredPolicy final : public ArbitrationPolicy {
 public:
  FaultTriggeredPolicy(std::string tuner, int index, double hold_s = 600.0)
      : tuner_(std::move(tuner)), index_(index), hold_s_(hold_s) {}
  std::string name() const override { return "fault:" + tuner_; }
  Decision Decide(const Scoreboard& board, const estimators::LeakEstimate& leak,
                  const SupervisorState& state) const override;

 private:
  std::string tuner_;
  int index_;
  double hold_s_;
};

/// `predicted-cost`: every candidate's proposal is rolled out over the
/// look-ahead horizon; the lowest predicted cost wins, but only if it beats
/// the active tuner's by the hysteresis fraction and the active tuner has
/// driven for at least min_dwell_s (estimator-based supervisory control,
/// Morse/Hespanha style: dwell time and hysteresis prevent chattering).
///
/// With servo_hold_s > 0 (MakePolicy: 300 s) the PI baseline drives for
/// servo_hold_s after every setpoint move (reason "setpoint_move"): the SIMC
/// baseline is tuned for the servo response, the learning tuners adapt to
/// disturbances and leaks (docs/supervisor.md, "Setpoint moves").
class PredictedCostPolicy final : public ArbitrationPolicy {
 public:
  /// A candidate replaces the active tuner when J_active - J_best exceeds
  /// max(hysteresis x J_active, cost_floor): the relative margin alone is a
  /// vanishing one when every cost is near zero (at rest).
  PredictedCostPolicy(std::vector<int> candidates, double hysteresis = 0.2, double min_dwell_s = 300.0,
                      double servo_hold_s = 0.0, double cost_floor = 0.0)
      : candidates_(std::move(candidates)), hysteresis_(hysteresis), min_dwell_s_(min_dwell_s),
        servo_hold_s_(servo_hold_s), cost_floor_(cost_floor) {}
  std::string name() const override { return "predicted-cost"; }
  bool wants_prediction() const override { return true; }
  Decision Decide(const Scoreboard& board, const estimators::LeakEstimate& leak,
                  const SupervisorState& state) const override;

 private:
  std::vector<int> candidates_;
  double hysteresis_;
  double min_dwell_s_;
  double servo_hold_s_;
  double cost_floor_;
};

/// `simplex:<tuner>`: <tuner> drives, guarded by the supervisor's look-ahead
/// (the PI baseline takes over when the predicted trajectory would leave the
/// temperature envelope, and hands back after the clear condition).
/// With servo_hold_s > 0 (MakePolicy: 300 s) PI drives for servo_hold_s
/// after every setpoint move, as in PredictedCostPolicy.
class SimplexPolicy final : public ArbitrationPolicy {
 public:
  SimplexPolicy(std::string tuner, int index, double servo_hold_s = 0.0)
      : tuner_(std::move(tuner)), index_(index), servo_hold_s_(servo_hold_s) {}
  std::string name() const override { return "simplex:" + tuner_; }
  bool safety_lookahead() const override { return true; }
  Decision Decide(const Scoreboard&, const estimators::LeakEstimate&, const SupervisorState& state) const override {
    if (servo_hold_s_ > 0.0 && state.t_now_s - state.last_setpoint_move_s < servo_hold_s_)
      return {0, "setpoint_move", "PI for the servo response"};
    return {index_, "policy", "simplex:" + tuner_};
  }

 private:
  std::string tuner_;
  int index_;
  double servo_hold_s_;
};

/// Cover of `transient:<learner>+<cover>` while the learner adapts
/// (docs/supervisor.md, "Cover while the learner adapts"). The online
/// learner's gains are its answer to what it has seen; right after a
/// disturbance they are moving (the PINN's kp goes 0.14 -> 0.43 -> 0.23 within
/// 200 s of the paper's leak), and a law driven by gains in mid-adaptation
/// winds its integrator on gains it is about to drop: the overshoot after the
/// dip. So another tuner, one whose map is fixed (the offline-trained LSTM),
/// drives from the onset until the learner has settled.
struct CoverParams {
  /// Window of the gain motion, and the least time the cover drives before
  /// the learner may take the valve back [s]: 30 s, a third of the final
  /// superheater's ~90 s dominant lag, so the learner can take back within a
  /// transient (a leak's dip lasts ~100 s); 30 of its updates at 1 s, so a
  /// single update does not read as settled. Since the cover drives at least
  /// that long, the motion the learner is judged on is all from the transient.
  double window_s{30.0};
  /// Thresholds on Proposal::gain_motion [-]: the learner is adapting above
  /// `enter` and settled below `exit` (hysteresis between). Measured on the
  /// shipped scenarios while PI regulates at rest (the PINN in shadow): the
  /// PINN's motion over 30 s is 0.000-0.007 at the median, at most 0.014 at
  /// the 90th percentile, above 0.10 in at most 0.43 % of the steps; after a
  /// 0.25 kg/s leak it peaks at 1.04-1.09. Exit 0.05, 3.5 times the 90th
  /// percentile at rest, reads a settled learner as settled; enter 0.10 is a
  /// tenth of a leak's motion.
  double enter{0.10};
  double exit{0.05};
};

/// `transient:<tuner>`: <tuner> drives disturbance transients, the PI
/// baseline regulates at rest. A transient starts when the measured error
/// leaves the disturbance band or a measured load input moves or the leak
/// alarm is raised (SupervisorState::last_*, computed by the supervisor) and
/// ends rest_s after the last such sign. Why: the learning tuners reject load
/// disturbances and leaks faster (higher, adapted gains and feedforward) but
/// pass more measurement noise to the valve at rest, where the SIMC PI is the
/// better regulator (docs/supervisor.md, "Transient and rest"). Guarded by the
/// Simplex look-ahead like `simplex:<tuner>`; PI for servo_hold_s after a
/// setpoint move, and error excursions inside that hold are the servo
/// response, not a disturbance.
///
/// `transient:<tuner>+<cover>`: the same, but inside a transient <cover>
/// drives while <tuner>'s gains are moving (CoverParams): from the onset
/// (the learner has not answered the disturbance yet) until <tuner>'s gain
/// motion is below `exit` and <cover> has driven for `window_s`; and again
/// whenever <tuner>'s motion rises above `enter`, or while <tuner> is
/// unusable (invalid or latched out). An unusable cover leaves the transient
/// to <tuner>.
class TransientPolicy final : public ArbitrationPolicy {
 public:
  /// The shipped values: PolicyParams (kRestS, kServoHoldS,
  /// kHandbackToleranceKgS, kHandbackMaxWaitS). cover_index < 0: no cover.
  TransientPolicy(std::string tuner, int index, double rest_s, double servo_hold_s, double handback_tolerance_kg_s,
                  double handback_max_wait_s, std::string cover = {}, int cover_index = -1,
                  CoverParams cover_params = {})
      : tuner_(std::move(tuner)), index_(index), rest_s_(rest_s), servo_hold_s_(servo_hold_s),
        handback_tolerance_kg_s_(handback_tolerance_kg_s), handback_max_wait_s_(handback_max_wait_s),
        cover_(std::move(cover)), cover_index_(cover_index), cover_params_(cover_params) {}
  std::string name() const override { return "transient:" + tuner_ + (cover_index_ >= 0 ? "+" + cover_ : ""); }
  bool safety_lookahead() const override { return true; }
  double gain_motion_window_s() const override { return cover_index_ >= 0 ? cover_params_.window_s : 0.0; }
  Decision Decide(const Scoreboard& board, const estimators::LeakEstimate& leak,
                  const SupervisorState& state) const override;

 private:
  /// Inside a transient: <tuner>, or <cover> while <tuner> adapts.
  Decision DecideTransient(const Scoreboard& board, const SupervisorState& state, std::string why) const;
  std::string tuner_;
  int index_;
  double rest_s_;
  double servo_hold_s_;
  double handback_tolerance_kg_s_;
  double handback_max_wait_s_;
  std::string cover_;
  int cover_index_;
  CoverParams cover_params_;
};

/// Hand-back tolerance of `transient:<tuner>` [kg/s]: at rest, the valve goes
/// back to PI only on a step whose applied command is within 0.005 kg/s of
/// its filtered value. The bumpless hand-over re-bases PI's integrator on the
/// applied command, so PI keeps whatever the learning tuner's last move added
/// to it; at rest that is measurement noise (the PINN's command noise is
/// ~0.02 kg/s sd), and PI, integrating slowly, then spends a minute working
/// an offset off (measured: 0.03 kg/s inherited gave a 0.13 degC excursion
/// on the paper scenario). 0.005 kg/s, 0.25 % of the valve range, bounds the
/// inherited offset to a ~0.02 degC shift; with that noise a step within it
/// comes every few seconds.
inline constexpr double kHandbackToleranceKgS = 0.005;
/// Longest wait for such a step after rest begins [s]: 60 s, a fifth of the
/// rest time; a command that has not come within the tolerance of its mean by
/// then is trending, and PI takes the valve anyway.
inline constexpr double kHandbackMaxWaitS = 60.0;

/// Rest time of `transient:<tuner>` [s]: 300 s without a sign of disturbance,
/// about three dominant time constants of the final superheater (~90 s), so a
/// disturbance's effect has settled before PI takes the valve back (the same
/// reasoning as the dwell time and the servo hold).
inline constexpr double kRestS = 300.0;

/// Hold of the PI baseline after a setpoint move in the shipped arbitrating
/// policies [s]: 300 s, about 3 dominant time constants of the final
/// superheater (~90 s), by which the servo transient has largely decayed (the
/// same reasoning as the dwell time).
inline constexpr double kServoHoldS = 300.0;

/// Absolute floor of the predicted-cost margin in the shipped
/// `predicted-cost` policy (J: mean squared error [degC^2] + 10 x sum of
/// squared moves [(kg/s)^2]): 0.05, a mean squared error of (0.22 degC)^2.
/// At rest the rollout starts from a measurement with 0.05 degC of noise and
/// every tuner's J lies in 0.001-0.035 (setpoint-steps, the switch events'
/// scores), so a 20 % margin there is a coin toss between near-zero costs: 12
/// switches among three tuners at rest, 6.6 % more IAE than PI. A disturbance
/// worth a switch (a leak's ~1 degC dip) costs 0.3 and more.
inline constexpr double kCostFloor = 0.05;

/// Parameters of the shipped policies (the defaults are the constants above;
/// a scenario's or a policy file's [supervisor] table may set them:
/// docs/scenarios.md). Units in the names.
struct PolicyParams {
  double hysteresis{0.2};            ///< predicted-cost: relative margin (20 %)
  double min_dwell_s{300.0};         ///< predicted-cost: minimum dwell (~3 x the 90 s lag)
  double cost_floor{kCostFloor};     ///< predicted-cost: absolute margin on J
  double servo_hold_s{kServoHoldS};  ///< predicted-cost, simplex:, transient:: PI after a setpoint move
  double fault_hold_s{600.0};        ///< fault:: hold after the alarm clears (ISA-18.2's 10 min)
  double rest_s{kRestS};             ///< transient:: rest before the hand-back
  double handback_tolerance_kg_s{kHandbackToleranceKgS};
  double handback_max_wait_s{kHandbackMaxWaitS};
  CoverParams cover{};               ///< transient:<tuner>+<cover>: gain motion window and thresholds
  /// Empty if every field is inside its [supervisor] key's range
  /// (supervisor/parameters.h) and cover.exit <= cover.enter, else what is
  /// wrong. MakePolicy does not call it (a policy built in code may go outside
  /// the ranges); ApplySupervisorSpec does.
  std::string Validate() const;
};

/// Builds a policy by name against the tuner ids in `tuner_ids` (index order).
/// @throws std::invalid_argument naming the policy and the known ones.
std::unique_ptr<ArbitrationPolicy> MakePolicy(const std::string& name, const std::vector<std::string>& tuner_ids,
                                              const PolicyParams& params = {});

/// Every policy name MakePolicy accepts for these tuners.
std::vector<std::string> PolicyNames(const std::vector<std::string>& tuner_ids);

}  // namespace hrsg::supervisor
