#pragma once
/// @file The supervisor: every step, every tuner observes the same
/// measurements and proposes gains; each proposal is validated (the tuner
/// answered within its time budget without an exception, gains finite and
/// inside its envelope, changing no faster than the gain-rate limit) and
/// turned into a would-be command through that tuner's own copy of the
/// control law; a tuner that failed a check is latched out until its clear
/// condition holds; the policy picks which drives; a Simplex policy's pick
/// must also pass a look-ahead with the worst-case leak; the chosen command
/// is applied and every other law tracks it (so a shadow tuner takes over
/// without a bump). The decision module is the only writer of u, and u is
/// always finite and inside the valve range. docs/supervisor.md has the
/// design, every cause code and every parameter's reason.

#include <cstddef>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "plant/reduced_model.h"
#include "supervisor/oscillation_monitor.h"
#include "supervisor/policy.h"
#include "supervisor/predictor.h"
#include "supervisor/tuner_registry.h"
#include "tuners/control_law.h"
#include "tuners/loop_stability.h"

namespace hrsg::supervisor {

/// A logged event: switch decisions, fallbacks, alarms.
struct Event {
  double t_s{0.0};
  std::string kind;      ///< "switch", "fallback", "tuner_health", "alarm_raise", ...
  std::string from;
  std::string to;
  std::string reason;    ///< cause code
  std::string evidence;  ///< JSON object text with the numbers behind the decision
};

/// Cause codes the supervisor itself gives (events' `reason`; a policy's own
/// switch reasons are lower-case, e.g. "policy", "predicted_cost").
namespace cause {
inline constexpr const char* kGainNonfinite = "GAIN_NONFINITE";    ///< a gain is NaN or infinite
inline constexpr const char* kGainEnvelope = "GAIN_ENVELOPE";      ///< outside the envelope (bound named)
inline constexpr const char* kGainRate = "GAIN_RATE";              ///< faster than the rate limit: slewed
inline constexpr const char* kTunerException = "TUNER_EXCEPTION";  ///< Propose threw (contained)
inline constexpr const char* kTunerFailed = "TUNER_FAILED";        ///< the tuner reports kFailed
inline constexpr const char* kTunerDeadline = "TUNER_DEADLINE";    ///< over its time budget (or still running)
inline constexpr const char* kLatched = "LATCHED";                 ///< valid again, clear condition not yet met
inline constexpr const char* kSimplexUnsafe = "SIMPLEX_UNSAFE";    ///< worst-case look-ahead leaves the envelope
inline constexpr const char* kBadIndex = "BAD_INDEX";              ///< the policy picked no tuner
inline constexpr const char* kForced = "FORCED";                   ///< ForceBaseline() (e.g. bad inputs)
inline constexpr const char* kClearCondition = "CLEAR_CONDITION";  ///< a latch released
inline constexpr const char* kOscillation = "OSCILLATION";         ///< the loop it drove oscillates (latch, and the fallback it causes)
inline constexpr const char* kStability = "STABILITY_MARGIN";      ///< its gains' loop at this operating point lacks the gain margin
inline constexpr const char* kSaturation = "VALVE_SATURATION";     ///< the valve sat at a limit for most of a window under it
}  // namespace cause

/// One tuner's row this step.
struct SlotOutput {
  tuners::Gains gains;        ///< what its law used: the proposal, slewed by the rate limit (the raw proposal if invalid)
  tuners::Gains proposed;     ///< as proposed
  double u_would_kg_s{0.0};   ///< NaN if the proposal was invalid
  bool valid{false};          ///< the proposal passed every check (it may still be latched out)
  bool latched{false};        ///< latched out: the policy may not hand it the valve
  std::string cause;          ///< the check that failed this step (empty if valid)
};

struct StepOutput {
  double u_kg_s{0.0};        ///< applied command, finite, in [u_min, u_max]
  int active{0};
  tuners::Gains applied_gains;
  bool saturated{false};
  std::vector<SlotOutput> slots;
};

/// How the tuners' time budget is enforced (docs/supervisor.md, "Time budget").
enum class TunerTiming {
  /// Default (simulation, replay): every tuner is called in the control
  /// thread; each call is timed (on `SupervisorConfig::clock` if injected,
  /// else on the steady clock, and a call over the budget there is confirmed
  /// on the thread's CPU time, so that preemption on a loaded machine never
  /// rejects a proposal); a call over the budget has its proposal rejected
  /// (TUNER_DEADLINE) and latched. The step is as late as the call was: this
  /// mode detects CPU overruns, it cannot preempt, and a tuner that blocks
  /// without computing (sleep, I/O) is the asynchronous mode's case.
  /// Deterministic: the outcome depends on time only if a call really
  /// computes for longer than 99.5 % of the budget (the CPU mark is renewed
  /// once it is 1/200 of the budget old, docs/supervisor.md).
  kSynchronous,
  /// Live use: every tuner but the PI baseline proposes on its own worker
  /// thread; the control thread waits at most the budget (measured from the
  /// start of the step on the steady clock), discards a late proposal
  /// (TUNER_DEADLINE) and does not call that tuner again until the late call
  /// has returned. A step is never later than the budget.
  kAsynchronous,
};

struct SupervisorConfig {
  /// The model the look-ahead rolls out (the calibrated reduced model).
  plant::ReducedModelParams model{};
  LookaheadOptions lookahead{};
  /// Simplex envelope [degC]: a non-PI choice whose predicted outlet leaves
  /// [r - band, r + band] within the horizon is rejected before actuation.
  /// 10 degC: twice the paper's alarm-worthy +9 degC excursion is far outside
  /// any acceptable transient; the steam is never allowed near saturation.
  double simplex_band_c{10.0};
  /// Clear condition of a Simplex rejection: this many consecutive steps of
  /// the rejected tuner's predictions inside the envelope before re-admission.
  int simplex_clear_steps{60};
  /// Hard limits of the Simplex envelope, whatever the setpoint. Outlet
  /// (x1) at most t_max_c [degC]: 540 degC, 25 degC above the 515 degC
  /// rated outlet, taken as the design limit of the final superheater outlet
  /// header (set it from the unit's data). Desuperheater outlet (x2) at least
  /// t_sat_c + saturation_margin_c: 311 degC is the saturation temperature at
  /// the HP drum pressure of the truth plant (plant/truth_plant.h, ~99 bar);
  /// 28 degC (50 degF) is the customary minimum superheat after a spray
  /// attemperator, so that no water reaches the downstream tubes (ASME TDP-1).
  double t_max_c{540.0};
  double t_sat_c{311.0};
  double saturation_margin_c{28.0};
  /// Worst-case leak of the Simplex look-ahead [kg/s]: the pick is rolled out
  /// twice, with f_hat + k sd (more spray: the low limits) and
  /// max(0, f_hat - k sd) (the high limits). k = 2: a two-sided 95 % band of
  /// the estimate (R2). With no estimate (f_hat or sd not finite, sd < 0) the
  /// bounds are 0 and simplex_f_max_kg_s.
  double simplex_leak_sigmas{2.0};
  /// 2.0 kg/s, the valve's full range: a seat that has failed completely
  /// passes at most the valve's rated flow. With no estimate the Simplex then
  /// in effect keeps PI (the verified baseline) in control, which is the intent.
  double simplex_f_max_kg_s{2.0};
  /// Time budget of one tuner's Propose [s] and how it is enforced. 0.2 s:
  /// the control period is 1 s and, in the synchronous mode, the three
  /// learning tuners run one after the other; 3 x 0.2 s leaves 0.4 s for the
  /// rest of the step. The shipped tuners take ~10-40 us, four orders of
  /// magnitude below, so no fault-free step comes near it.
  double tuner_budget_s{0.2};
  TunerTiming timing{TunerTiming::kSynchronous};
  /// Monotonic clock [s] for the synchronous budget check; empty: the steady
  /// clock. Injected by tests (a tuner that "sleeps" by advancing it).
  std::function<double()> clock;
  /// Gain-rate limit: no gain of the law moves by more than this fraction of
  /// its envelope's width per second of dt; a faster proposal is followed at
  /// that rate (slewed, event GAIN_RATE), not rejected (docs/supervisor.md).
  /// Default 1.0 /s: one envelope width per 1 s step, so with dt <= 1 s it
  /// never binds for a proposal inside the envelope. Measured: 0.1 /s (cross
  /// the envelope in 10 s) turns fixed:pinn on setpoint-steps from IAE 2705
  /// to 10490 degC s, because the PINN jumps between envelope corners there
  /// and its learning feeds on the slewed loop; the smoothing belongs in the
  /// tuner. Set it lower for tuners without that coupling (tested at 0.1).
  double gain_rate_per_s{1.0};
  /// Latched fallback (clear condition): after a rejection for a non-finite
  /// or out-of-envelope gain, an exception, a kFailed health or a deadline
  /// miss, the tuner is re-admitted only after this many consecutive steps
  /// whose proposals pass every check and whose gains are not being slewed.
  /// 60 steps: one minute, the ISA-18.2 chattering window, as the Simplex
  /// clear condition.
  int latch_clear_steps{60};
  /// A trip within latch_repeat_window_s of the tuner's previous trip doubles
  /// the steps required (x2 per trip in the window, at most
  /// 2^latch_max_doublings): 600 s is ISA-18.2's 10-minute window; 4
  /// doublings cap the latch at 16 min of clean proposals.
  double latch_repeat_window_s{600.0};
  int latch_max_doublings{4};
  /// A setpoint change larger than this between two steps is a setpoint
  /// move (SupervisorState::last_setpoint_move_s) [degC]: 0.05 degC, above
  /// any rounding, below any deliberate move (an operator's smallest is
  /// ~0.5 degC; a ramp of 3 degC/min is 0.05 degC per 1 s step).
  double setpoint_move_c{0.05};
  /// Disturbance detector (SupervisorState::last_error_excursion_s,
  /// last_load_disturbance_s; policy `transient:<tuner>`), on valid
  /// observations only. Error band [degC]: |r - y_meas| above 0.3 degC is a
  /// disturbance; 6 sd of the 0.05 degC outlet thermocouple noise of the
  /// shipped scenarios (a false trip per ~10^9 samples), well below the ~1 degC
  /// dip of the smallest leak worth sizing. Set it to >= 6 x the unit's noise.
  double disturbance_error_c{0.3};
  /// Load inputs: each of the measured exhaust temperature and steam flow is
  /// filtered by a fast and a slow first-order filter (time constants [s]);
  /// the input is moving while |fast - slow| exceeds its threshold. 10 s
  /// averages the sensor noise down by a factor ~4.5; 120 s is longer than
  /// any ramp's onset, so a ramp of rate v shows as ~v x 110 s. Thresholds:
  /// 0.5 degC, 11 sd of the fast filter's noise at the 0.2 degC exhaust
  /// noise (a 0.1 degC/s load ramp crosses it in ~13 s); 0.3 kg/s, 13 sd at
  /// the 0.1 kg/s flow noise, 0.5 % of the 65 kg/s rated flow.
  double disturbance_fast_s{10.0};
  double disturbance_slow_s{120.0};
  double disturbance_exhaust_c{0.5};
  double disturbance_flow_kg_s{0.3};
  /// Time constant of the applied command's filter [s]
  /// (SupervisorState::command_deviation_kg_s): 60 s averages the command
  /// noise down by a factor ~11 and is shorter than the rest time (300 s),
  /// so at rest the filter has settled on the command's mean.
  double handback_filter_s{60.0};
  /// Oscillation monitor of the driven loop (docs/supervisor.md,
  /// "Oscillation monitor"): with a policy that arbitrates, a non-PI tuner
  /// under which the loop oscillates is latched out (cause OSCILLATION) for
  /// oscillation_hold_steps clean proposals, doubled when it trips again
  /// within oscillation_repeat_window_s of its previous oscillation latch's
  /// clear (at most 2^oscillation_max_doublings). Filter 10 s: the measured error's 0.05
  /// degC noise falls to ~0.011 degC sd, the ~100 s oscillation passes.
  /// Amplitude 0.03 degC: ~3 sd of that filtered noise; at rest the PI
  /// baseline holds the outlet to ~0.005 degC sd, and a loop that turns its
  /// noise into a 0.03 degC oscillation at its natural period is poorly
  /// damped (the PINN at its envelope corner on the truth plant: 0.04-0.1
  /// degC, growing). Period 100 s: the oscillations measured on the truth
  /// plant (the PINN at kp 0.5, the paper's gains: 95-110 s). Count 6: three
  /// periods of a sustained oscillation, three times what one disturbance
  /// gives. Hold 1800 steps (30 min at 1 s). Repeats: no doubling by
  /// default, the simplest rule; the 24 h scenario does not favour one
  /// (simplex:pinn IAE 2164.1 degC s flat, 1897.3 with 1 doubling, 2511.6
  /// with 3, every one below PI's 2581.6: which load moves fall inside a hold
  /// decides it). With doublings, a repeat is a trip within the window (2 h)
  /// after the previous oscillation latch's clear.
  OscillationMonitorParams oscillation{};
  int oscillation_hold_steps{1800};
  double oscillation_repeat_window_s{7200.0};
  int oscillation_max_doublings{0};
  /// The monitor's period is stretched by oscillation_ref_flow_kg_s / flow
  /// (the slow filter of the measured steam flow), at most
  /// oscillation_max_period_scale: the loop's residence times grow as 1 / w,
  /// and the limit cycles measured at 30 kg/s have periods of 170-250 s
  /// (medians 182-208 s: zero crossings of the filtered error of fixed:pinn
  /// and fixed:lstm on the part-load ramp) against 95-110 s at 65 kg/s,
  /// which a fixed 600 s window of six half-waves could not hold. 65 kg/s (the nominal flow, where the
  /// period above was measured; above it the scale is 1, so nominal runs are
  /// unchanged) and 3 (the scale at ~22 kg/s, a third of the rated flow, the
  /// lowest load the scenarios reach with margin).
  double oscillation_ref_flow_kg_s{65.0};
  double oscillation_max_period_scale{3.0};  ///< [-]
  /// Valve saturation under a learner: the command at a valve limit for at
  /// least saturation_share of the last saturation_window_s latches every
  /// learner that drove (cause VALVE_SATURATION, the oscillation latch's hold
  /// and dwell). 600 s, the six-half-wave window of the oscillation monitor;
  /// 0.5: a loop banging between the limits sits on them most of the time,
  /// while a disturbance the valve has to ride out at a limit (the windup
  /// scenarios pin it for 600 s, under PI) is a single excursion; the remedy
  /// is harmless when PI would saturate too.
  double saturation_window_s{600.0};
  double saturation_share{0.5};  ///< [-]
  /// Fault accommodation (docs/supervisor.md), for any policy. Off: the
  /// supervisor behaves exactly as without it. On: once the leak is sized
  /// (alarm raised and estimate converged; released when the alarm clears)
  /// every law, shadows and look-ahead copies included, is given f_hat as a
  /// known spray (tuners::ControlLaw::SetSprayOffset): the laws compute the
  /// total spray demand s* and the valve gets clamp(s* - f_hat, u_min, u_max).
  bool accommodate{false};
  /// Stability check (docs/supervisor.md, "Stability check"), for a policy
  /// that arbitrates (ArbitrationPolicy::checks_stability()): every step,
  /// before the policy decides, each non-PI proposal's loop at the measured
  /// operating point (tuners/loop_stability.h: the calibrated reduced model
  /// `model` linearised at the measured y, x2, T_in, T_gt, steam flow and the
  /// spray u_applied + max(0, f_hat), with stability_lags, sampled at dt) must
  /// have a gain margin of at least stability_gain_margin; a proposal that
  /// has not is invalid (STABILITY_MARGIN, a `stability_reject` event with its
  /// margins once per episode) until its proposals have passed for
  /// stability_dwell_s without a break (`stability_clear`).
  bool stability_check{true};
  /// Required gain margin: 1.3 [-]. With the identified transport lags the
  /// model's margin is within -15 %..+12 % of the truth plant's ultimate gain
  /// over 30-65 kg/s (docs/supervisor.md), so 1.3 keeps the true margin
  /// above ~1.15 at the worst measured error; the PINN drives the nominal
  /// leak transients at 1.34-1.6 (a textbook 2 would hand the nominal point
  /// to PI), and the SIMC baseline has 1.43 at 30 kg/s.
  double stability_gain_margin{1.3};
  /// Dwell before a rejected tuner may drive again [s]: 60 s, the latches'
  /// one-minute clear rule (ISA-18.2's chattering window): a minute of
  /// passing proposals without a break, so a proposal at the edge of the
  /// admissible set does not flip in and out of control step by step.
  double stability_dwell_s{60.0};
  /// The loop's lags the reduced model lacks: valve 3 s (plant/valve.h) and
  /// thermocouple 5 s (set from the run's sensors by the runner); transport:
  /// 2 lags of 5.6 s at 65 kg/s, scaled 1 / w, identified by one least-squares
  /// fit of nine ultimate-gain experiments on the truth plant (30, 45, 65 kg/s
  /// x three gain directions; bench/ and docs/supervisor.md).
  /// (The transport lags' tau is at a total flow w = m_s + s of 65 kg/s.)
  tuners::LoopLags stability_lags{3.0, 5.0, 2, 5.6, 65.0};
  std::string Validate() const;
};

class Supervisor {
 public:
  /// @throws std::invalid_argument if `tuners` is empty or the config is invalid.
  Supervisor(std::vector<TunerEntry> tuners, std::unique_ptr<ArbitrationPolicy> policy,
             tuners::ControlLawParams law_params, SupervisorConfig config = {});
  ~Supervisor();
  Supervisor(Supervisor&&) noexcept;
  Supervisor& operator=(Supervisor&&) noexcept;
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  /// Bumpless start: the first Step tracks every law to `u0_kg_s` (the
  /// command held before it) with that step's proposals. Proposes nothing.
  void Initialize(const tuners::Observation& obs, double u0_kg_s);

  /// One control step. Appends any events to `events`. With `recorded_u_kg_s`
  /// (replay, where nothing is actuated; or a live loop holding its command,
  /// ControlLoop) the returned u is the policy's would-be command and every
  /// law, the active one included, tracks the recorded one.
  StepOutput Step(const tuners::Observation& obs, const estimators::LeakEstimate& leak, std::vector<Event>& events,
                  std::optional<double> recorded_u_kg_s = std::nullopt);

  /// While set, the PI baseline drives whatever the policy says (cause
  /// FORCED; a switch event on entry and on release). For callers that judge
  /// the inputs themselves (e.g. input quality in ControlLoop). Tuners keep
  /// proposing in shadow; latches and the Simplex state are unaffected.
  void ForceBaseline(bool on) { force_baseline_ = on; }
  bool baseline_forced() const { return force_baseline_ || force_for_inputs_; }
  /// The same force, held apart for the control loop's input fallback (the
  /// substitute for y): PI drives while either is set, so neither caller can
  /// release the other's.
  void ForceBaselineForInputs(bool on) { force_for_inputs_ = on; }

  const std::vector<std::string>& tuner_ids() const { return ids_; }
  const ArbitrationPolicy& policy() const { return *policy_; }
  const SupervisorConfig& config() const { return config_; }
  int active() const { return state_.active; }
  /// True while tuner `index` is latched out (waiting for its clear condition).
  bool latched(int index) const;
  /// True while tuner `index` is barred by the stability check (rejected,
  /// or passing but within its dwell).
  bool stability_blocked(int index) const;

  struct Slot;  // per-tuner state (supervisor.cc)
  struct Async;  // a tuner's worker thread (supervisor.cc)
  struct CallResult;  // what one call of a tuner gave (supervisor.cc)
  struct LoopWatch;   // the loop monitor's findings in a step (supervisor.cc)

 private:
  // The stages of Step, in order (supervisor.cc has each one's contract and
  // defines the stage outputs).
  struct Verdicts;   // stage 2: which proposals passed every check, and the cause of each failure
  struct LawGains;   // stage 3: the gains each law uses this step, and which were slewed
  struct Pick;       // stage 6: the policy's own pick and the decision after fallback and force
  std::vector<CallResult> CallTuners(const tuners::Observation& obs);
  Verdicts ValidateProposals(const tuners::Observation& obs, const std::vector<CallResult>& calls, Scoreboard& board,
                             StepOutput& out, std::vector<Event>& events);
  void ScoreGainMotion(double t_s, const std::vector<bool>& passed, Scoreboard& board);
  void Accommodate(double t_s, const estimators::LeakEstimate& leak, std::vector<Event>& events);
  void StartBumpless(const tuners::Observation& obs, const std::vector<bool>& passed, const Scoreboard& board);
  LawGains LimitGainRate(const tuners::Observation& obs, const std::vector<bool>& passed, const Scoreboard& board,
                         StepOutput& out, std::vector<Event>& events);
  void UpdateLatches(const tuners::Observation& obs, const Verdicts& checked, const LawGains& laws,
                     const std::vector<CallResult>& calls, Scoreboard& board, StepOutput& out,
                     std::vector<Event>& events);
  void TripLatch(size_t i, double t_s, const std::string& cause_code, const std::string& rejection,
                 const tuners::Gains& proposed, std::vector<Event>& events);
  void CountCleanStep(size_t i, double t_s, bool slewed, const tuners::Gains& law_gains, std::vector<Event>& events);
  void Predict(const tuners::Observation& obs, const LookaheadStart& start, bool start_ok,
               const std::vector<bool>& passed, Scoreboard& board);
  void UpdatePolicyState(const tuners::Observation& obs, const estimators::LeakEstimate& leak);
  Pick Arbitrate(const tuners::Observation& obs, const estimators::LeakEstimate& leak, const Verdicts& checked,
                 const Scoreboard& board, std::vector<Event>& events);
  void GuardSimplex(const tuners::Observation& obs, const estimators::LeakEstimate& leak, const LookaheadStart& start,
                    bool start_ok, const Scoreboard& board, Pick& pick, std::vector<Event>& events);
  int Activate(int active, double t_s);
  void RunLaws(const tuners::Observation& obs, const std::vector<bool>& passed,
               const std::vector<tuners::Gains>& law_gains, StepOutput& out);
  void TrackApplied(const tuners::Observation& obs, const std::vector<tuners::Gains>& law_gains,
                    std::optional<double> recorded_u_kg_s, const StepOutput& out);

  std::vector<Slot> slots_;
  std::vector<std::string> ids_;
  std::unique_ptr<ArbitrationPolicy> policy_;
  SupervisorConfig config_;
  /// The thread-CPU mark of the synchronous budget check (CallTuners): CPU
  /// time [s] of `cpu_mark_thread_` at steady time `cpu_mark_steady_s_`.
  double cpu_mark_s_{0.0};
  double cpu_mark_steady_s_{-std::numeric_limits<double>::infinity()};
  std::thread::id cpu_mark_thread_{};
  plant::ReducedModel model_;
  SupervisorState state_;
  bool simplex_latched_{false};
  bool pending_start_{false};
  double start_u_kg_s_{0.0};
  int simplex_clear_count_{0};
  bool accommodating_{false};
  bool force_baseline_{false};
  bool force_for_inputs_{false};
  double last_u_kg_s_{0.0};
  double last_r_c_{std::numeric_limits<double>::quiet_NaN()};
  // Disturbance detector: fast and slow filters of exhaust temperature and
  // steam flow (primed by the first valid observation), the alarm's last level.
  void UpdateDisturbance(const tuners::Observation& obs, const estimators::LeakEstimate& leak);
  bool detector_primed_{false};
  double tgt_fast_c_{0.0}, tgt_slow_c_{0.0}, flow_fast_kg_s_{0.0}, flow_slow_kg_s_{0.0};
  double u_filtered_kg_s_{std::numeric_limits<double>::quiet_NaN()};
  bool last_alarm_{false};
  // Oscillation and saturation monitor of the loop the learners drive.
  void MonitorOscillation(const tuners::Observation& obs, const std::vector<bool>& passed,
                          const std::vector<tuners::Gains>& law_gains, bool replaying, std::vector<Event>& events);
  void RestartLoopMonitor();
  LoopWatch WatchLoop(const tuners::Observation& obs);
  void LatchLoopDrivers(const tuners::Observation& obs, const LoopWatch& watch, const std::vector<bool>& passed,
                        const std::vector<tuners::Gains>& law_gains, std::vector<Event>& events);
  OscillationMonitor osc_;
  // Stability check: marks proposals whose loop lacks the margin invalid.
  void CheckStability(const tuners::Observation& obs, const estimators::LeakEstimate& leak,
                      const std::vector<bool>& passed, const std::vector<tuners::Gains>& law_gains, Scoreboard& board,
                      std::vector<Event>& events);
  tuners::LoopAnalyzer stability_;
  bool osc_learner_{false};              ///< a learner drove the loop the monitor watches
  std::vector<bool> osc_drivers_;        ///< the learners that drove it since it restarted
  std::deque<std::pair<double, bool>> sat_window_;  ///< (t, command at a valve limit)
  int sat_count_{0};  ///< entries of sat_window_ at a limit
  double last_active_u_kg_s_{std::numeric_limits<double>::quiet_NaN()};  ///< the active law's last command
};

}  // namespace hrsg::supervisor
