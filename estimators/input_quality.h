#pragma once
/// @file Input quality (docs/reliability.md R1, R3): every measurement validated
/// every step, a quality flag per channel with persistence and hysteresis,
/// and the ordered fallback the control loop takes from those flags.
///
/// Per sample, in this order (the first failing check is the cause):
///   present      a sample arrived (dropout / replay gap: no)          -> INPUT_GAP
///   timestamp    t strictly after the previous step, dt within
///                tolerance of the nominal step                        -> INPUT_GAP
///   finite       not NaN, not +-Inf                                   -> INPUT_NONFINITE
///   range        inside the channel's physical range                  -> INPUT_RANGE
///   rate         |v - v_last_accepted| <= max_rate * elapsed + allowance -> INPUT_RATE
///   frozen       value unchanged (|dv| <= freeze_band, 0: bit-identical) for
///                t_freeze_s on a channel whose noise must dither it    -> INPUT_FROZEN
///
/// A sample that fails a check is rejected at once: it is never usable, even
/// before its channel's flag changes. The flag (GOOD, BAD, FROZEN, GAP)
/// changes with persistence: a missing sample is GAP and a non-finite one BAD
/// at once; out-of-range needs n_bad_range and rate n_bad_rate consecutive
/// rejections (a single spike is rejected without flagging the channel);
/// FROZEN needs t_freeze_s of unchanged values. Back to GOOD (hysteresis)
/// only after n_good consecutive accepted samples; until then the channel's
/// samples are not usable either. Every flag change is an event with its
/// cause and evidence.
///
/// The fallback (FallbackLogic) is a latched, ordered state computed from
/// which channels are usable: see FallbackLevel.

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace hrsg::estimators {

enum class Quality { kGood, kBad, kFrozen, kGap };
const char* ToString(Quality q);  ///< "good", "bad", "frozen", "gap"

enum class QualityCause { kNone, kNonFinite, kRange, kRate, kFrozen, kGap };
/// Cause code for logs: "", "INPUT_NONFINITE", "INPUT_RANGE", "INPUT_RATE", "INPUT_FROZEN", "INPUT_GAP".
const char* ToString(QualityCause c);

/// The validated channels. kU is the applied command: in a simulated run the
/// loop's own (always good), in replay the recorded one.
enum class Channel { kY, kX2, kTin, kTgt, kSteamFlow, kU };
constexpr int kChannelCount = 6;
const char* ToString(Channel c);  ///< "y", "x2", "t_in", "t_gt", "steam_flow", "u"

/// Limits of one channel, in the channel's unit.
struct ChannelLimits {
  double min{-std::numeric_limits<double>::infinity()};  ///< physical range, lower end
  double max{std::numeric_limits<double>::infinity()};   ///< physical range, upper end
  /// Largest physically possible rate of change [unit/s] (spike gate).
  double max_rate_per_s{std::numeric_limits<double>::infinity()};
  /// Allowance added to max_rate * elapsed [unit]: noise of two samples.
  double rate_allowance{0.0};
  /// Whether the channel can be judged frozen: only where its noise dithers
  /// every sample (a noise-free channel, or a constant schedule, legitimately
  /// repeats values and must never be flagged).
  bool frozen_check{false};
  double freeze_band{0.0};  ///< |v - v_prev| <= this counts as unchanged [unit]; 0: bit-identical
  double t_freeze_s{20.0};  ///< unchanged this long [s] -> FROZEN
  std::string Validate() const;  ///< empty if valid
};

struct InputQualityConfig {
  /// Consecutive out-of-range samples before BAD: 3 (3 s). A transmitter
  /// passing through a saturation value (NE 43 3.8/20.5 mA) for a sample is
  /// rejected but not annunciated; a failed one (3.5/21.5 mA) is BAD in 3 s.
  int n_bad_range{3};
  /// Consecutive rate-gate rejections before BAD: 2. One spike is rejected
  /// (the sample is held out) without flagging the channel; a persistent jump
  /// is BAD at the second sample.
  int n_bad_rate{2};
  /// Consecutive accepted samples to return to GOOD (hysteresis): 10 (10 s,
  /// two thermocouple time constants: the reading must have settled).
  int n_good{10};
  /// Relative dt tolerance: a step whose time difference is off the nominal
  /// dt by more than this fraction is a GAP (0.1, as the replay reader).
  double dt_tolerance{0.1};
  std::array<ChannelLimits, kChannelCount> channels{};
  std::string Validate() const;  ///< empty if valid
};

/// The documented defaults for this plant (docs/reliability.md). The
/// noise standard deviations say which channels dither (frozen check on) and
/// set the rate allowances; pass the scenario's sensor noise in a simulated
/// run. In replay the defaults of plant/sensors.h are assumed.
InputQualityConfig DefaultInputQualityConfig(double temperature_noise_sd_c = 0.05, double exhaust_noise_sd_c = 0.2,
                                             double flow_noise_sd_kg_s = 0.1);

/// Quality of one channel after a step.
struct ChannelStatus {
  Quality flag{Quality::kGood};
  QualityCause cause{QualityCause::kNone};  ///< cause of the current flag (or of this sample's rejection)
  bool sample_ok{true};                     ///< this sample passed every check
  bool usable{true};                        ///< sample_ok and the channel GOOD (may feed control/estimator/learning)
  double value{0.0};                        ///< the raw sample (NaN if missing)
  double last_accepted{std::numeric_limits<double>::quiet_NaN()};
  int reject_run{0};     ///< consecutive rejected samples
  int accept_run{0};     ///< consecutive accepted samples
  double unchanged_s{0.0};  ///< time the value has been unchanged [s]
};

/// A flag transition.
struct QualityEvent {
  double t_s{0.0};
  Channel channel{Channel::kY};
  Quality from{Quality::kGood};
  Quality to{Quality::kGood};
  QualityCause cause{QualityCause::kNone};  ///< why it went bad (on a return to GOOD: the cause that ended)
  std::string evidence;  ///< JSON object text
};

/// One channel's validator.
class ChannelValidator {
 public:
  ChannelValidator(Channel channel, ChannelLimits limits, const InputQualityConfig& config);
  /// One sample at t_s; `step_gap` true when the step itself is a gap (bad
  /// timestamp). Appends a QualityEvent on a flag change.
  const ChannelStatus& Update(double t_s, double dt_s, double value, bool present, bool step_gap,
                              std::vector<QualityEvent>& events);
  const ChannelStatus& status() const { return st_; }
  Channel channel() const { return channel_; }

 private:
  QualityCause Check(double t_s, double dt_s, double value, bool present, bool step_gap);
  // The stages of Update after Check.
  /// The frozen check on a sample Check passed (kFrozen, else c); tracks unchanged_s and the previous value.
  QualityCause CheckFrozen(double dt_s, double value, bool present, QualityCause c);
  /// sample_ok, the accept and reject runs, the last accepted sample.
  void CountRuns(double t_s, double value, QualityCause c);
  /// The flag after this sample: persistence to bad, hysteresis back to good.
  Quality NextFlag(QualityCause c) const;
  /// The status's cause and usable after the flag is set.
  void SetCause(QualityCause c);
  Channel channel_;
  ChannelLimits lim_;
  int n_bad_range_, n_bad_rate_, n_good_;
  ChannelStatus st_;
  double last_accepted_t_s_{std::numeric_limits<double>::quiet_NaN()};
  double prev_value_{std::numeric_limits<double>::quiet_NaN()};
  QualityCause run_cause_{QualityCause::kNone};
  double bad_since_s_{0.0};
};

/// What the monitor reports for one step.
struct InputQualityStep {
  std::array<ChannelStatus, kChannelCount> ch{};
  bool timestamp_ok{true};
  bool usable(Channel c) const { return ch[static_cast<int>(c)].usable; }
  bool all_usable() const;
};

/// Every channel's validator plus the step's timestamp check.
class InputQualityMonitor {
 public:
  explicit InputQualityMonitor(InputQualityConfig config = DefaultInputQualityConfig());  ///< @throws std::invalid_argument
  /// `values` and `present` indexed by Channel. `dt_nominal_s` is the
  /// control step; the step's own dt comes from the timestamps.
  InputQualityStep Update(double t_s, double dt_nominal_s, const std::array<double, kChannelCount>& values,
                          const std::array<bool, kChannelCount>& present, std::vector<QualityEvent>& events);
  const InputQualityConfig& config() const { return config_; }

 private:
  InputQualityConfig config_;
  std::vector<ChannelValidator> v_;
  double t_prev_s_{std::numeric_limits<double>::quiet_NaN()};
};

/// Ordered fallback actions (R3, PX4 pattern), most severe wins; the actions
/// of every lower level still apply:
///   kNormal          every channel usable.
///   kWarn            x2, t_in, steam flow or the recorded u unusable: the leak
///                    estimator (whose inputs they are) is frozen and no tuner
///                    learns (Observation::valid false; without a valid
///                    observation the look-ahead has no start, so a policy with
///                    the Simplex check rejects every non-PI candidate).
///   kNoFeedforward   T_gt unusable: the laws' feedforward input is frozen at
///                    the last usable T_gt (PI acts alone on the error).
///   kHoldLastGood    y unusable: the laws cannot form an error; the valve
///                    command is held at the last command computed on good
///                    data (every law holds its state), at most t_hold_s.
///   kSubstitute      y unusable longer than t_hold_s, and the engineer has
///                    switched the substitute on (FallbackConfig::substitute)
///                    and it is available (estimators/outlet_substitute.h):
///                    the loop closes on the model estimate of y, with the PI
///                    baseline forced (no tuner learns or drives on a model
///                    value), for at most t_substitute_max_s.
///   kOperator        y unusable longer than t_hold_s without a substitute
///                    (cause HOLD_TIMEOUT), or longer than t_hold_s +
///                    t_substitute_max_s (SUBSTITUTE_TIMEOUT), or with the
///                    substitute switched on but not available
///                    (SUBSTITUTE_UNAVAILABLE): the command stays held (the
///                    safe action: the last command computed on good y, or,
///                    coming from kSubstitute, the last one computed on the
///                    substitute), and an operator alarm is raised.
/// Latched: a level is left only when its clear condition holds: every
/// channel that triggered it usable again (after a BAD, FROZEN or GAP flag
/// that needs n_good accepted samples; after a single rejected sample that
/// did not change the flag, e.g. one spike, the next accepted sample), and
/// for kOperator y usable for operator_clear_steps consecutive steps.
enum class FallbackLevel { kNormal = 0, kWarn = 1, kNoFeedforward = 2, kHoldLastGood = 3, kSubstitute = 4, kOperator = 5 };
/// "normal", "warn", "no_feedforward", "hold_last_good", "substitute", "operator"
const char* ToString(FallbackLevel l);

struct FallbackConfig {
  /// Longest hold of the last good command [s]: 60 s. The superheater's
  /// outlet responds to a held spray with a time constant of minutes, so a
  /// minute of hold at the 6 MW/min ramp moves y by a few degC at most
  /// (measured in tests/integration/sensor_fault_test.cc, T04).
  double t_hold_s{60.0};
  /// Clear condition of kOperator: y usable this many consecutive steps
  /// (60: a minute of good readings before the loop closes again).
  int operator_clear_steps{60};
  /// R3's engineer-defined substitute for y: off by default, because it is
  /// only as good as the reduced model's calibration to the unit; an engineer
  /// who has checked it on the unit's data switches it on (scenario key
  /// `fallback.substitute`).
  bool substitute{false};
  /// Longest time on the substitute [s], counted from the end of the hold:
  /// 1800 s. Over this long a loss of y the substitute stayed within
  /// 0.22 degC of the true outlet through the shipped load, leak and flow
  /// transients (its bias is frozen at the loss); across setpoint moves of
  /// 5-10 degC it drifted to 1.34 degC, the exhaust-heat map being
  /// linearised about one point (tests/integration/substitute_test.cc,
  /// docs/reliability.md "Substitute for y"). A longer loss goes to the
  /// operator.
  double t_substitute_max_s{1800.0};
  /// Empty if valid, else what is wrong, naming the [fallback] key of the
  /// field (estimators/fallback_parameters.h: every field is one).
  std::string Validate() const;
};

struct FallbackTransition {
  FallbackLevel from{FallbackLevel::kNormal};
  FallbackLevel to{FallbackLevel::kNormal};
  std::string cause;     ///< cause code of the channel that set the new level, or "CLEAR_CONDITION"
  std::string evidence;  ///< JSON object text
};

class FallbackLogic {
 public:
  explicit FallbackLogic(FallbackConfig config = {});  ///< @throws std::invalid_argument
  /// One step: the new level; a transition is appended when the level
  /// changes. `substitute_available`: the substitute for y can be used this
  /// step (ignored unless FallbackConfig::substitute); `substitute_note`:
  /// why not, quoted in the transitions' evidence as "substitute" while the
  /// substitute is switched on.
  FallbackLevel Update(double t_s, double dt_s, const InputQualityStep& q, std::vector<FallbackTransition>& out,
                       bool substitute_available = false, std::string_view substitute_note = {});
  FallbackLevel level() const { return level_; }
  double hold_time_s() const { return hold_s_; }
  const FallbackConfig& config() const { return config_; }

 private:
  /// The level the channels ask for now (before the kOperator latch); *why
  /// is set to the channel that asks for it when that is not y.
  FallbackLevel WantedLevel(const InputQualityStep& q, bool y_ok, bool past_hold, bool substitute_timed_out,
                            bool substitute_available, Channel* why) const;
  /// The cause code of a transition from level_ to `next`; `channel_cause`:
  /// that of the channel that sets the new level.
  const char* TransitionCause(FallbackLevel next, QualityCause channel_cause, bool substitute_timed_out,
                              bool substitute_available) const;

  FallbackConfig config_;
  FallbackLevel level_{FallbackLevel::kNormal};
  double hold_s_{0.0};
  int y_good_steps_{0};
};

}  // namespace hrsg::estimators
