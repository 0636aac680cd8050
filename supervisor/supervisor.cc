#include "supervisor/supervisor.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "formats/evidence.h"
#include "formats/json_rule.h"
#include "supervisor/parameters.h"
#include "supervisor/run_log.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A latch of the loop monitor (oscillation or valve saturation): a hold of
/// oscillation_hold_steps that also waits for the stability dwell.
bool IsLoopLatch(const std::string& cause_code) {
  return cause_code == cause::kOscillation || cause_code == cause::kSaturation;
}

/// Gains as evidence: {"kp", "ki", "kff"}, each under the JSON number rule.
formats::Evidence GainsEvidence(const tuners::Gains& g) {
  return formats::Evidence().Num("kp", g.kp).Num("ki", g.ki).Num("kff", g.kff);
}

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// CPU time of the calling thread [s] (POSIX): unaffected by preemption.
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

/// What one call of a tuner gave: its proposal and health, read together.
struct Supervisor::CallResult {
  tuners::Gains gains{kNaN, kNaN, kNaN};
  tuners::TunerHealth health{tuners::TunerHealth::kOk};
  std::string detail;
  bool threw{false};  ///< an exception left the tuner (Propose guards DoPropose; health() etc. may not)
  bool late{false};   ///< over the time budget, or still running from an earlier step
  bool got{false};    ///< the tuner answered this step (false while a late call is outstanding)
  double elapsed_s{0.0};
  double cpu_s{-1.0};  ///< CPU time bound when the wall time was over the budget (-1: not measured)
};

namespace {

Supervisor::CallResult Call(tuners::GainTuner& tuner, const tuners::Observation& obs) {
  Supervisor::CallResult r;
  try {
    r.gains = tuner.Propose(obs);
    r.health = tuner.health();
    r.detail = tuner.health_detail();
    // GainTuner::Propose contains DoPropose's exceptions; it says so.
    if (tuner.threw()) {
      r.threw = true;
      r.detail = tuner.last_exception();
    }
  } catch (const std::exception& e) {
    r.threw = true;
    r.detail = e.what();
    r.gains = {kNaN, kNaN, kNaN};
  } catch (...) {
    r.threw = true;
    r.detail = "non-standard exception";
    r.gains = {kNaN, kNaN, kNaN};
  }
  r.got = true;
  return r;
}

}  // namespace

/// One tuner's worker thread (TunerTiming::kAsynchronous). The control thread
/// posts an observation and waits for the answer until a deadline; the tuner
/// object is touched only by the worker while a call is outstanding.
struct Supervisor::Async {
  explicit Async(tuners::GainTuner* t) : tuner(t), worker([this] { Run(); }) {}
  ~Async() {
    {
      std::lock_guard<std::mutex> lk(m);
      stop = true;
    }
    cv.notify_all();
    worker.join();  // a stuck tuner holds the destructor: a thread cannot be killed safely
  }
  Async(const Async&) = delete;
  Async& operator=(const Async&) = delete;

  void Post(const tuners::Observation& o) {
    {
      std::lock_guard<std::mutex> lk(m);
      obs = o;
      job = true;
      done = false;
    }
    cv.notify_all();
  }
  /// True (and the result) if the call finished by `deadline`.
  bool WaitUntil(std::chrono::steady_clock::time_point deadline, CallResult& out) {
    std::unique_lock<std::mutex> lk(m);
    if (!cv.wait_until(lk, deadline, [&] { return done; })) return false;
    out = result;
    done = false;
    return true;
  }
  /// True if an outstanding late call has returned (its result is dropped).
  bool Returned() {
    std::lock_guard<std::mutex> lk(m);
    if (!done) return false;
    done = false;
    return true;
  }

 private:
  void Run() {
    std::unique_lock<std::mutex> lk(m);
    for (;;) {
      cv.wait(lk, [&] { return stop || job; });
      if (stop) return;
      const tuners::Observation o = obs;
      job = false;
      lk.unlock();
      CallResult r = Call(*tuner, o);
      lk.lock();
      result = std::move(r);
      done = true;
      cv.notify_all();
    }
  }

  tuners::GainTuner* tuner;
  std::mutex m;
  std::condition_variable cv;
  bool job{false}, done{false}, stop{false};
  tuners::Observation obs;
  CallResult result;
  std::thread worker;  // last: started once every other member is constructed
};

struct Supervisor::Slot {
  TunerEntry entry;
  tuners::ControlLaw law;
  tuners::Gains last_valid{};  ///< the gains its law last used from a valid proposal
  tuners::TunerHealth last_health{tuners::TunerHealth::kOk};
  // Latched fallback (clear condition).
  bool latched{false};
  std::string latch_cause;
  double latched_since_s{0.0};
  int clean_steps{0};
  int required_steps{0};
  std::vector<double> trips_s;   ///< trip times within the repeat window
  int osc_level{0};                 ///< doublings of the oscillation hold now in force
  double osc_last_clear_s{-1e300};  ///< when its last oscillation latch cleared
  bool fallback_logged{false};   ///< this fallback episode's event is out
  bool rate_episode{false};      ///< a GAIN_RATE episode is going on (logged once)
  // Stability check.
  bool stab_blocked{false};      ///< rejected by the check, or within its dwell
  double stab_pass_s{0.0};       ///< time its proposals have passed the check without a break [s]
  /// Proposals of the gain-motion window (time, kp, ki), oldest first; only
  /// kept for a policy with ArbitrationPolicy::gain_motion_window_s() > 0.
  std::deque<std::array<double, 3>> motion;
  // Asynchronous mode.
  std::unique_ptr<Async> async;
  bool busy{false};              ///< a late call is still outstanding
  double busy_since_s{0.0};
};

std::string SupervisorConfig::Validate() const {
  if (auto e = lookahead.Validate(); !e.empty()) return "lookahead." + e;
  // The monitor's own preconditions, named by its fields (oscillation.filter_s).
  if (auto e = oscillation.Validate(); !e.empty()) return "oscillation." + e;
  // Every field a [supervisor] key sets, against its key's range (supervisor/parameters.h).
  if (auto e = CheckParameterFields(*this); !e.empty()) return e;
  // The fields no key sets (set in code).
  std::ostringstream os;
  auto positive = [&os](const char* name, double v) {
    if (os.str().empty() && (!std::isfinite(v) || v <= 0.0)) os << name << ": " << v << " (expected > 0)";
  };
  positive("tuner_budget_s", tuner_budget_s);
  positive("gain_rate_per_s", gain_rate_per_s);
  positive("latch_repeat_window_s", latch_repeat_window_s);
  positive("simplex_f_max_kg_s", simplex_f_max_kg_s);
  if (!os.str().empty()) return os.str();
  if (!std::isfinite(simplex_leak_sigmas) || simplex_leak_sigmas < 0.0) return "simplex_leak_sigmas: expected >= 0";
  if (latch_max_doublings < 0 || latch_max_doublings > 10)
    return "latch_max_doublings: " + std::to_string(latch_max_doublings) + " (expected 0..10)";
  if (auto e = stability_lags.Validate(); !e.empty()) return "stability_lags." + e;
  // The rules between fields.
  if (oscillation_hold_steps > (std::numeric_limits<int>::max() >> oscillation_max_doublings))
    return "oscillation_hold_steps: " + std::to_string(oscillation_hold_steps) + " (expected <= INT_MAX >> " +
           std::to_string(oscillation_max_doublings) + ", the most doubled hold must fit)";
  if (latch_clear_steps > (std::numeric_limits<int>::max() >> latch_max_doublings))
    return "latch_clear_steps: " + std::to_string(latch_clear_steps) + " (expected <= INT_MAX >> " +
           std::to_string(latch_max_doublings) + ", the most doubled latch must fit)";
  if (t_sat_c + saturation_margin_c >= t_max_c) return "t_sat_c + saturation_margin_c must be below t_max_c";
  if (disturbance_fast_s >= disturbance_slow_s) return "disturbance_fast_s must be below disturbance_slow_s";
  return {};
}

namespace {
const SupervisorConfig& Validated(const SupervisorConfig& c) {
  if (auto e = c.Validate(); !e.empty()) throw std::invalid_argument("SupervisorConfig: " + e);
  return c;
}
}  // namespace

Supervisor::Supervisor(std::vector<TunerEntry> tuners, std::unique_ptr<ArbitrationPolicy> policy,
                       tuners::ControlLawParams law_params, SupervisorConfig config)
    : policy_(std::move(policy)),
      config_(Validated(config)),
      model_(config_.model),
      osc_(config_.oscillation),
      stability_(config_.model, config_.stability_lags) {
  if (tuners.empty()) throw std::invalid_argument("Supervisor: no tuners");
  if (!policy_) throw std::invalid_argument("Supervisor: no policy");
  for (auto& t : tuners) {
    if (!t.tuner) throw std::invalid_argument("Supervisor: null tuner");
    ids_.emplace_back(t.tuner->name());
    Slot s;
    s.entry = std::move(t);
    s.law = tuners::ControlLaw(law_params);
    slots_.push_back(std::move(s));
  }
  // The PI baseline (index 0) always runs in the control thread: it is the
  // fallback and is always computed (R2).
  if (config_.timing == TunerTiming::kAsynchronous)
    for (size_t i = 1; i < slots_.size(); ++i) slots_[i].async = std::make_unique<Async>(slots_[i].entry.tuner.get());
}

Supervisor::~Supervisor() = default;
Supervisor::Supervisor(Supervisor&&) noexcept = default;
Supervisor& Supervisor::operator=(Supervisor&&) noexcept = default;

bool Supervisor::latched(int index) const {
  return index >= 0 && index < static_cast<int>(slots_.size()) && slots_[index].latched;
}

bool Supervisor::stability_blocked(int index) const {
  return index >= 0 && index < static_cast<int>(slots_.size()) && slots_[index].stab_blocked;
}

void Supervisor::Initialize(const tuners::Observation& obs, double u0_kg_s) {
  // Nothing is proposed here: every tuner sees each observation once, in
  // Step, whose first call tracks every law to u0 with that step's proposals.
  start_u_kg_s_ = u0_kg_s;
  last_u_kg_s_ = u0_kg_s;
  pending_start_ = true;
  for (auto& slot : slots_) {
    slot.motion.clear();
    slot.stab_blocked = false;
    slot.stab_pass_s = 0.0;
  }
  sat_window_.clear();
  sat_count_ = 0;
  std::fill(osc_drivers_.begin(), osc_drivers_.end(), false);
  osc_.Reset();
  osc_learner_ = false;
  Scoreboard board;
  const Decision d = policy_->Decide(board, {}, state_);
  state_.active = (d.active >= 0 && d.active < static_cast<int>(slots_.size())) ? d.active : 0;
  state_.active_since_s = obs.t_s;
}

void Supervisor::UpdateDisturbance(const tuners::Observation& obs, const estimators::LeakEstimate& leak) {
  const double t = obs.t_s;
  auto mark = [&](double& last_s, const char* what, double value) {
    last_s = t;
    state_.disturbance = what;
    state_.disturbance_value = value;
  };
  if (leak.alarm && !last_alarm_) mark(state_.last_load_disturbance_s, "leak_alarm", leak.f_kg_s);
  last_alarm_ = leak.alarm;
  if (std::isfinite(obs.u_applied_kg_s) && std::isfinite(obs.dt_s) && obs.dt_s > 0.0) {
    if (!std::isfinite(u_filtered_kg_s_)) u_filtered_kg_s_ = obs.u_applied_kg_s;
    state_.command_deviation_kg_s = obs.u_applied_kg_s - u_filtered_kg_s_;
    u_filtered_kg_s_ += (1.0 - std::exp(-obs.dt_s / config_.handback_filter_s)) * (obs.u_applied_kg_s - u_filtered_kg_s_);
  } else {
    state_.command_deviation_kg_s = kNaN;  // unknown: no wait for a quiet step
  }
  if (!obs.valid) return;
  if (std::isfinite(obs.e_c) && std::abs(obs.e_c) > config_.disturbance_error_c)
    mark(state_.last_error_excursion_s, "error", obs.e_c);
  if (!std::isfinite(obs.t_gt_c) || !std::isfinite(obs.steam_flow_kg_s) || !std::isfinite(obs.dt_s) || obs.dt_s <= 0.0)
    return;
  if (!detector_primed_) {
    tgt_fast_c_ = tgt_slow_c_ = obs.t_gt_c;
    flow_fast_kg_s_ = flow_slow_kg_s_ = obs.steam_flow_kg_s;
    detector_primed_ = true;
    return;
  }
  const double a_fast = 1.0 - std::exp(-obs.dt_s / config_.disturbance_fast_s);
  const double a_slow = 1.0 - std::exp(-obs.dt_s / config_.disturbance_slow_s);
  tgt_fast_c_ += a_fast * (obs.t_gt_c - tgt_fast_c_);
  tgt_slow_c_ += a_slow * (obs.t_gt_c - tgt_slow_c_);
  flow_fast_kg_s_ += a_fast * (obs.steam_flow_kg_s - flow_fast_kg_s_);
  flow_slow_kg_s_ += a_slow * (obs.steam_flow_kg_s - flow_slow_kg_s_);
  if (std::abs(tgt_fast_c_ - tgt_slow_c_) > config_.disturbance_exhaust_c)
    mark(state_.last_load_disturbance_s, "exhaust_temp", tgt_fast_c_ - tgt_slow_c_);
  if (std::abs(flow_fast_kg_s_ - flow_slow_kg_s_) > config_.disturbance_flow_kg_s)
    mark(state_.last_load_disturbance_s, "steam_flow", flow_fast_kg_s_ - flow_slow_kg_s_);
}

namespace {
/// Proposal::gain_motion of one tuner: the window takes this step's proposal
/// (a rejected one empties it) and drops what is older than window_s; NaN
/// until it spans window_s.
double GainMotion(Supervisor::Slot& s, double t_s, bool passed, const tuners::Gains& g, double window_s);

// ---- Evidence of the supervisor's events: one function per event (kind),
// each returning the JSON object text exactly as logged.

/// tuner_health: the tuner's own detail.
std::string HealthEvidence(const std::string& detail) { return formats::Evidence().Str("detail", detail).Text(); }

/// accommodation_on / accommodation_off: the estimate at the change.
std::string AccommodationEvidence(const estimators::LeakEstimate& leak) {
  return formats::Evidence().Num("f_hat_kg_s", leak.f_kg_s).Num("f_hat_sd_kg_s", leak.sigma_kg_s).Text();
}

/// gain_rate_limit: the proposal, what the law follows instead, the limit.
std::string GainRateEvidence(const tuners::Gains& proposed, const tuners::Gains& applied, double rate_per_s) {
  return formats::Evidence()
      .Obj("proposed", GainsEvidence(proposed))
      .Obj("applied", GainsEvidence(applied))
      .Num("rate_per_s", rate_per_s)
      .Text();
}

/// tuner_latch (a failed check): the rejection, the proposed gains, the clear rule.
std::string LatchEvidence(const std::string& rejection, const tuners::Gains& proposed, int clear_steps_required,
                          size_t trips_in_window) {
  return formats::Evidence()
      .Str("rejection", rejection)
      .Obj("gains", GainsEvidence(proposed))
      .Int("clear_steps_required", clear_steps_required)
      .Int("trips_in_window", static_cast<std::int64_t>(trips_in_window))
      .Text();
}

/// tuner_clear: the clean steps counted against those required, the latch.
std::string LatchClearEvidence(int clean_steps, int required, double latched_for_s, const std::string& latch_cause,
                               const tuners::Gains& law_gains) {
  return formats::Evidence()
      .Int("clean_steps", clean_steps)
      .Int("required", required)
      .Num("latched_for_s", latched_for_s)
      .Str("cause", latch_cause)
      .Obj("gains", GainsEvidence(law_gains))
      .Text();
}

/// stability_reject: the margins of the rejected gains' loop at the operating point.
std::string StabilityRejectEvidence(const tuners::LoopMargins& m, double required, const tuners::Gains& g,
                                    const tuners::LoopOperatingPoint& op) {
  return formats::Evidence()
      .Num("gain_margin", m.gain_margin)
      .Num("required", required)
      .Num("spectral_radius", m.spectral_radius)
      .Num("dominant_damping", m.dominant_damping)
      .Num("dominant_period_s", m.dominant_period_s)
      .Obj("gains", GainsEvidence(g))
      .Obj("operating_point", formats::Evidence()
                                  .Num("y_c", op.y_c)
                                  .Num("x2_c", op.x2_c)
                                  .Num("t_in_c", op.t_in_c)
                                  .Num("t_gt_c", op.t_gt_c)
                                  .Num("steam_flow_kg_s", op.steam_flow_kg_s)
                                  .Num("spray_kg_s", op.spray_kg_s))
      .Text();
}

/// stability_clear: how long the proposals passed against the dwell.
std::string StabilityClearEvidence(double passed_for_s, double dwell_s, double required, double steam_flow_kg_s) {
  return formats::Evidence()
      .Num("passed_for_s", passed_for_s)
      .Num("dwell_s", dwell_s)
      .Num("gain_margin_at_least", required)
      .Num("steam_flow_kg_s", steam_flow_kg_s)
      .Text();
}

/// fallback: why the pick may not drive, and its gains.
std::string FallbackEvidence(const std::string& rejection, const tuners::Gains& gains) {
  return formats::Evidence().Str("rejection", rejection).Obj("gains", GainsEvidence(gains)).Text();
}

/// simplex_clear when the policy itself chose PI.
std::string SimplexReleasedEvidence(const std::string& reason) {
  return formats::Evidence().Str("released", "the policy chose PI").Str("reason", reason).Text();
}

/// simplex_clear when the clear condition held.
std::string SimplexClearEvidence(int steps_inside) { return formats::Evidence().Int("steps_inside", steps_inside).Text(); }

/// switch: time, from, to, cause, scores, gains and command before and after.
std::string SwitchEvidence(const Decision& d, double f_hat_kg_s, const Scoreboard& board,
                           const std::vector<std::string>& ids, const tuners::Gains& gains_before,
                           const tuners::Gains& gains_after, double u_before_kg_s, double u_after_kg_s) {
  formats::Evidence scores;  // null: the tuner predicted nothing this step
  for (size_t i = 0; i < ids.size(); ++i)
    scores.Num(ids[i], board.proposals[i].has_prediction ? std::optional<double>(board.proposals[i].predicted_cost)
                                                         : std::nullopt);
  return formats::Evidence()
      .Str("detail", d.detail)
      .Str("cause", d.reason)
      .Num("f_hat_kg_s", f_hat_kg_s)
      .Obj("scores", scores)
      .Obj("gains_before", GainsEvidence(gains_before))
      .Obj("gains_after", GainsEvidence(gains_after))
      .Num("u_before_kg_s", u_before_kg_s)
      .Num("u_after_kg_s", u_after_kg_s)
      .Text();
}

// ---- Pure parts of the stages.

/// Stage 2's checks of one answer, first failure wins: the cause code (empty:
/// the proposal passed) and the rejection text.
struct Check {
  std::string cause;
  std::string why;
};

Check CheckCall(const Supervisor::CallResult& c, const Supervisor::Slot& s, double budget_s) {
  // The usual case, a proposal that passes, builds no text (a stream per
  // tuner per step was ~2 % of a control step).
  if (!c.threw && !c.late && c.health != tuners::TunerHealth::kFailed && c.gains.finite() &&
      s.entry.envelope.Contains(c.gains))
    return {};
  std::ostringstream why;
  why.precision(6);
  std::string cause_code;
  if (c.threw) {
    cause_code = cause::kTunerException;
    why << "tuner threw: " << c.detail;
  } else if (c.late) {
    cause_code = cause::kTunerDeadline;
    if (c.got && c.cpu_s >= 0.0)
      why << "took " << c.cpu_s << " s CPU (" << c.elapsed_s << " s wall) > budget " << budget_s << " s";
    else if (c.got) why << "took " << c.elapsed_s << " s > budget " << budget_s << " s";
    else why << "no answer within the budget " << budget_s << " s (call of t=" << s.busy_since_s << " s outstanding)";
  } else if (c.health == tuners::TunerHealth::kFailed) {
    cause_code = cause::kTunerFailed;
    why << "tuner failed: " << c.detail;
  } else if (!c.gains.finite()) {
    cause_code = cause::kGainNonfinite;
    why << s.entry.envelope.Violation(c.gains);
  } else if (!s.entry.envelope.Contains(c.gains)) {
    cause_code = cause::kGainEnvelope;
    why << s.entry.envelope.Violation(c.gains);
  }
  return {cause_code, why.str()};
}

/// The rejection text of a proposal that passed but whose tuner is latched out.
std::string LatchedRejection(const Supervisor::Slot& s) {
  std::ostringstream why;
  why << "latched (" << s.latch_cause << "): " << s.clean_steps << "/" << s.required_steps << " clean steps";
  return why.str();
}

/// The rejection text of a proposal barred by the stability check.
std::string StabilityRejection(double required, double passed_for_s, double dwell_s) {
  std::ostringstream why;
  why.precision(4);
  why << "stability (" << cause::kStability << "): gain margin below " << required << "; passed for " << passed_for_s
      << "/" << dwell_s << " s";
  return why.str();
}

/// Where every look-ahead starts: the measured state, the command applied over
/// the last step and max(0, f_hat) as a known spray.
LookaheadStart LookaheadStartOf(const tuners::Observation& obs, const estimators::LeakEstimate& leak) {
  return {obs.y_c,   obs.x2_c, obs.t_in_c, obs.t_gt_c, obs.steam_flow_kg_s, obs.r_c, obs.u_applied_kg_s,
          std::max(0.0, leak.f_kg_s)};
}

/// A look-ahead can start only from a valid observation with every value finite.
bool LookaheadStartUsable(const tuners::Observation& obs) {
  return std::isfinite(obs.y_c) && std::isfinite(obs.x2_c) && std::isfinite(obs.t_in_c) && std::isfinite(obs.t_gt_c) &&
         std::isfinite(obs.steam_flow_kg_s) && std::isfinite(obs.r_c) && std::isfinite(obs.u_applied_kg_s) &&
         obs.valid;
}

/// The Simplex envelope at this step and the pick's worst-case rollouts in it.
struct WorstCase {
  double y_lo, y_hi, x2_lo;            ///< the envelope [degC]
  bool have_estimate;                  ///< the leak estimate is usable (else the bounds are 0 and f_max)
  double f_lo, f_hi;                   ///< the leak bounds rolled out [kg/s]
  double y_min{kNaN}, y_max{kNaN}, x2_min{kNaN};  ///< the predicted extremes over both rollouts (NaN: none)
  bool inside{false};                  ///< both rollouts finite and inside the envelope
};

WorstCase RollOutWorstCase(const plant::ReducedModel& model, const SupervisorConfig& config,
                           const tuners::ControlLaw& law, const tuners::Gains& gains, const LookaheadStart& start,
                           bool start_ok, const tuners::Observation& obs, const estimators::LeakEstimate& leak) {
  const double band = config.simplex_band_c;
  WorstCase w{};
  w.y_lo = obs.r_c - band;
  w.y_hi = std::min(obs.r_c + band, config.t_max_c);
  w.x2_lo = config.t_sat_c + config.saturation_margin_c;
  w.have_estimate = std::isfinite(leak.f_kg_s) && std::isfinite(leak.sigma_kg_s) && leak.sigma_kg_s >= 0.0;
  const double k = config.simplex_leak_sigmas;
  w.f_lo = w.have_estimate ? std::max(0.0, leak.f_kg_s - k * leak.sigma_kg_s) : 0.0;
  w.f_hi = w.have_estimate ? std::max(0.0, leak.f_kg_s) + k * leak.sigma_kg_s : config.simplex_f_max_kg_s;
  w.inside = start_ok && std::isfinite(w.f_hi);
  if (w.inside) {
    LookaheadStart ws = start;
    ws.leak_kg_s = w.f_hi;  // most spray: the low limits
    const LookaheadResult hi = Lookahead(model, ws, law, gains, obs.dt_s, config.lookahead);
    ws.leak_kg_s = w.f_lo;  // least spray: the high limit
    const LookaheadResult lo = Lookahead(model, ws, law, gains, obs.dt_s, config.lookahead);
    w.y_min = std::min(hi.y_min_c, lo.y_min_c);
    w.y_max = std::max(hi.y_max_c, lo.y_max_c);
    w.x2_min = std::min(hi.x2_min_c, lo.x2_min_c);
    w.inside = hi.finite && lo.finite && w.y_min >= w.y_lo && w.y_max <= w.y_hi && w.x2_min >= w.x2_lo;
  }
  return w;
}

/// simplex_reject: the worst-case extremes against the envelope, the leak bounds, the gains.
std::string SimplexRejectEvidence(const WorstCase& w, double r_c, double band_c, const tuners::Gains& gains) {
  return formats::Evidence()
      .Num("y_min_c", w.y_min)
      .Num("y_max_c", w.y_max)
      .Num("x2_min_c", w.x2_min)
      .Num("r_c", r_c)
      .Num("band_c", band_c)
      .Num("y_low_c", w.y_lo)
      .Num("y_high_c", w.y_hi)
      .Num("x2_low_c", w.x2_lo)
      .Num("f_low_kg_s", w.f_lo)
      .Num("f_high_kg_s", w.f_hi)
      .Bool("leak_estimate", w.have_estimate)
      .Obj("gains", GainsEvidence(gains))
      .Text();
}
}  // namespace

// ---- One control step, stage by stage.

struct Supervisor::Verdicts {
  std::vector<bool> passed;         ///< the proposal passed every check of stage 2 (it may still be latched out)
  std::vector<std::string> causes;  ///< the check it failed (empty if passed)
};

struct Supervisor::LawGains {
  std::vector<tuners::Gains> gains;  ///< what each law uses: the slewed proposal, or its last valid gains
  std::vector<bool> slewed;          ///< the gain-rate limit bound this step
};

struct Supervisor::Pick {
  int policy_pick{0};  ///< the policy's own pick (a bad index made 0)
  Decision decision;   ///< after the fallback of an unusable pick and a forced baseline (the Simplex may still veto)
};

/// One control step (docs/supervisor.md, "Architecture of one step"). Stages, in order:
///  1. CallTuners          every tuner proposes on the observation, within its time budget (shadow mode);
///  2. ValidateProposals   each answer checked (exception, deadline, health, finite, envelope) into the
///                         scoreboard; ScoreGainMotion for a policy that weighs it; Accommodate gives every
///                         law f_hat once the leak is sized; StartBumpless after Initialize;
///  3. LimitGainRate       each valid proposal's law follows it at no more than the gain-rate limit;
///                         MonitorOscillation latches the learners under which the loop oscillated or
///                         the valve saturated;
///  4. UpdateLatches       latched fallback and its clear condition; CheckStability bars the proposals
///                         whose loop lacks the gain margin;
///  5. Predict             model look-ahead of every valid proposal (a policy that scores by predicted cost);
///  6. Arbitrate           the policy picks (after UpdatePolicyState); an unusable pick falls back to PI
///                         in the same step; a forced baseline;
///  7. GuardSimplex        a non-PI pick's worst-case look-ahead may veto it; Activate the choice;
///  8. RunLaws             every law's would-be command, the active one's applied; a switch event;
///  9. TrackApplied        every other law tracks the applied command (bumpless transfer).
StepOutput Supervisor::Step(const tuners::Observation& obs, const estimators::LeakEstimate& leak,
                            std::vector<Event>& events, std::optional<double> recorded_u_kg_s) {
  const size_t n = slots_.size();
  StepOutput out;
  out.slots.resize(n);
  Scoreboard board;
  board.t_s = obs.t_s;
  const tuners::Gains applied_before = slots_[std::clamp(state_.active, 0, static_cast<int>(n) - 1)].law.gains();

  const std::vector<CallResult> calls = CallTuners(obs);
  const Verdicts checked = ValidateProposals(obs, calls, board, out, events);
  ScoreGainMotion(obs.t_s, checked.passed, board);
  Accommodate(obs.t_s, leak, events);
  StartBumpless(obs, checked.passed, board);
  const LawGains laws = LimitGainRate(obs, checked.passed, board, out, events);
  MonitorOscillation(obs, checked.passed, laws.gains, recorded_u_kg_s.has_value(), events);
  UpdateLatches(obs, checked, laws, calls, board, out, events);
  CheckStability(obs, leak, checked.passed, laws.gains, board, events);
  const LookaheadStart start = LookaheadStartOf(obs, leak);
  const bool start_ok = LookaheadStartUsable(obs);
  Predict(obs, start, start_ok, checked.passed, board);
  UpdatePolicyState(obs, leak);
  Pick pick = Arbitrate(obs, leak, checked, board, events);
  GuardSimplex(obs, leak, start, start_ok, board, pick, events);
  const Decision& d = pick.decision;
  const int from = Activate(d.active, obs.t_s);
  RunLaws(obs, checked.passed, laws.gains, out);
  if (from != state_.active)
    events.push_back({obs.t_s, "switch", ids_[from], ids_[state_.active], d.reason,
                      SwitchEvidence(d, leak.f_kg_s, board, ids_, applied_before, out.applied_gains, last_u_kg_s_,
                                     out.u_kg_s)});
  TrackApplied(obs, laws.gains, recorded_u_kg_s, out);
  out.active = state_.active;
  return out;
}

/// Stage 1 (shadow mode): every tuner's answer to this observation, within its
/// time budget. Synchronous: each call timed in this thread; asynchronous: PI
/// here, the others posted to their workers and waited for until the deadline.
std::vector<Supervisor::CallResult> Supervisor::CallTuners(const tuners::Observation& obs) {
  const size_t n = slots_.size();
  std::vector<CallResult> calls(n);
  const bool async = config_.timing == TunerTiming::kAsynchronous;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                                std::chrono::duration<double>(config_.tuner_budget_s));
  std::vector<bool> posted(n, false);
  if (async) {
    for (size_t i = 1; i < n; ++i) {
      Slot& s = slots_[i];
      if (s.busy && s.async->Returned()) s.busy = false;  // the late answer is dropped
      if (!s.busy) {
        s.async->Post(obs);
        posted[i] = true;
      }
    }
  }
  // Synchronous budget check. With an injected clock: its time. Otherwise a
  // call over the budget on the (cheap) steady clock is confirmed on the
  // thread's CPU time, so that preemption on a loaded machine never rejects a
  // proposal: a simulated run stays deterministic. The CPU time since the
  // mark bounds the call's own from above. The mark (a system call, ~4 us
  // on this VM, ~8 % of a step) is renewed when it is more than 1/200 of the
  // budget old on the steady clock (or was taken on another thread), so the
  // bound exceeds the call's own CPU time by at most that (1 ms of the
  // default 0.2 s) plus the calls before it in this step: a call is rejected
  // only if it computed for more than 99.5 % of the budget.
  const std::function<double()>& clock = config_.clock;
  if (!clock && (!async || n > 0)) {
    const double now_s = SteadySeconds();
    const std::thread::id self = std::this_thread::get_id();
    if (!(now_s - cpu_mark_steady_s_ <= config_.tuner_budget_s / 200.0) || self != cpu_mark_thread_) {
      cpu_mark_s_ = ThreadCpuSeconds();
      cpu_mark_steady_s_ = now_s;
      cpu_mark_thread_ = self;
    }
  }
  double cpu_mark = cpu_mark_s_;
  for (size_t i = 0; i < n; ++i) {
    if (async && i > 0) continue;
    const double t0 = clock ? clock() : SteadySeconds();
    calls[i] = Call(*slots_[i].entry.tuner, obs);
    const double t1 = clock ? clock() : SteadySeconds();
    calls[i].elapsed_s = t1 - t0;
    if (!clock && !(calls[i].elapsed_s <= config_.tuner_budget_s)) {
      const double cpu = ThreadCpuSeconds();
      calls[i].cpu_s = cpu - cpu_mark;
      cpu_mark = cpu;
      cpu_mark_s_ = cpu;
      cpu_mark_steady_s_ = t1;
      calls[i].late = !(calls[i].cpu_s <= config_.tuner_budget_s);
    } else {
      calls[i].late = !(calls[i].elapsed_s <= config_.tuner_budget_s);
    }
  }
  if (async) {
    for (size_t i = 1; i < n; ++i) {
      Slot& s = slots_[i];
      if (posted[i] && s.async->WaitUntil(deadline, calls[i])) continue;
      if (posted[i]) {
        s.busy = true;
        s.busy_since_s = obs.t_s;
      }
      calls[i] = CallResult{};
      calls[i].late = true;
    }
  }
  return calls;
}

/// Stage 2 (validation): each answer checked (exception, deadline, health,
/// finite, envelope); a health change is an event. Fills the scoreboard's
/// proposals (as proposed, not yet marked valid) and each row's proposal.
Supervisor::Verdicts Supervisor::ValidateProposals(const tuners::Observation& obs, const std::vector<CallResult>& calls,
                                                   Scoreboard& board, StepOutput& out, std::vector<Event>& events) {
  const size_t n = slots_.size();
  Verdicts v{std::vector<bool>(n, false), std::vector<std::string>(n)};
  for (size_t i = 0; i < n; ++i) {
    Slot& s = slots_[i];
    const CallResult& c = calls[i];
    Proposal p;
    p.tuner = ids_[i];
    p.gains = c.gains;
    p.health = c.got ? c.health : s.last_health;
    Check check = CheckCall(c, s, config_.tuner_budget_s);
    v.passed[i] = check.cause.empty();
    v.causes[i] = check.cause;
    p.rejection = std::move(check.why);
    if (c.got && c.health != s.last_health) {
      events.push_back({obs.t_s, "tuner_health", std::string(tuners::ToString(s.last_health)),
                        std::string(tuners::ToString(c.health)), ids_[i], HealthEvidence(c.detail)});
      s.last_health = c.health;
    }
    out.slots[i].gains = out.slots[i].proposed = p.gains;
    out.slots[i].valid = v.passed[i];
    out.slots[i].cause = check.cause;
    board.proposals.push_back(std::move(p));
  }
  return v;
}

/// Gain motion over the policy's window, for a policy that weighs whether a
/// learner is still adapting (transient:<tuner>+<cover>).
void Supervisor::ScoreGainMotion(double t_s, const std::vector<bool>& passed, Scoreboard& board) {
  if (const double window_s = policy_->gain_motion_window_s(); window_s > 0.0)
    for (size_t i = 0; i < slots_.size(); ++i)
      board.proposals[i].gain_motion = GainMotion(slots_[i], t_s, passed[i], board.proposals[i].gains, window_s);
}

/// Fault accommodation: once the leak is sized, every law (and so every
/// look-ahead copy) takes f_hat off its spray demand. Latched from the first
/// step with the alarm up and the estimate converged until the alarm clears.
void Supervisor::Accommodate(double t_s, const estimators::LeakEstimate& leak, std::vector<Event>& events) {
  if (!config_.accommodate) return;
  const bool finite = std::isfinite(leak.f_kg_s);
  const bool engaged = finite && leak.alarm && (accommodating_ || leak.converged);
  if (engaged != accommodating_) {
    events.push_back({t_s, engaged ? "accommodation_on" : "accommodation_off", "", "",
                      engaged ? "leak_sized" : (finite ? "alarm_cleared" : "estimate_not_finite"),
                      AccommodationEvidence(leak)});
    accommodating_ = engaged;
  }
  for (auto& s : slots_) s.law.SetSprayOffset(engaged ? leak.f_kg_s : 0.0);
}

/// Bumpless start (the first step after Initialize): every law tracks the
/// start command with its tuner's first valid proposal (else the PI baseline's).
void Supervisor::StartBumpless(const tuners::Observation& obs, const std::vector<bool>& passed, const Scoreboard& board) {
  if (!pending_start_) return;
  const tuners::Gains fallback = passed[0] ? board.proposals[0].gains : slots_[0].last_valid;
  for (size_t i = 0; i < slots_.size(); ++i) {
    Slot& s = slots_[i];
    s.last_valid = passed[i] ? board.proposals[i].gains : fallback;
    s.law.Track(start_u_kg_s_, obs.e_c, obs.t_gt_c, s.last_valid);
  }
  pending_start_ = false;
}

/// Stage 3 (gain-rate limit): a valid proposal's law follows it at no more
/// than gain_rate_per_s of the envelope width per second (slewed, not
/// rejected; one event per episode); an invalid one's law keeps its last
/// valid gains.
Supervisor::LawGains Supervisor::LimitGainRate(const tuners::Observation& obs, const std::vector<bool>& passed,
                                               const Scoreboard& board, StepOutput& out, std::vector<Event>& events) {
  const size_t n = slots_.size();
  LawGains laws{std::vector<tuners::Gains>(n), std::vector<bool>(n, false)};
  const double dt_rate = std::isfinite(obs.dt_s) && obs.dt_s > 0.0 ? obs.dt_s : 0.0;
  for (size_t i = 0; i < n; ++i) {
    Slot& s = slots_[i];
    if (!passed[i]) {
      laws.gains[i] = s.last_valid;
      continue;
    }
    const tuners::GainEnvelope& env = s.entry.envelope;
    const tuners::Gains& want = board.proposals[i].gains;
    tuners::Gains g = want;
    bool slewed = false;
    auto slew = [&](double& v, double from, double lo, double hi) {
      const double step = config_.gain_rate_per_s * (hi - lo) * dt_rate;
      // Only from a previous value inside the envelope (the box is convex:
      // the slewed value stays inside it).
      if (!(from >= lo && from <= hi)) return;
      if (v > from + step) v = from + step, slewed = true;
      else if (v < from - step) v = from - step, slewed = true;
    };
    slew(g.kp, s.last_valid.kp, env.kp_min, env.kp_max);
    slew(g.ki, s.last_valid.ki, env.ki_min, env.ki_max);
    slew(g.kff, s.last_valid.kff, env.kff_min, env.kff_max);
    laws.gains[i] = g;
    laws.slewed[i] = slewed;
    out.slots[i].gains = g;
    if (slewed && !s.rate_episode)
      events.push_back({obs.t_s, "gain_rate_limit", ids_[i], "", cause::kGainRate,
                        GainRateEvidence(want, g, config_.gain_rate_per_s)});
    s.rate_episode = slewed;
  }
  return laws;
}

/// Stage 4 (latched fallback): a tuner that failed a check is latched out
/// until its clear condition holds; a passing proposal of a latched tuner is
/// not valid. Index 0, the fallback itself, is never latched out: there is
/// nothing to fall back to.
void Supervisor::UpdateLatches(const tuners::Observation& obs, const Verdicts& checked, const LawGains& laws,
                               const std::vector<CallResult>& calls, Scoreboard& board, StepOutput& out,
                               std::vector<Event>& events) {
  for (size_t i = 1; i < slots_.size(); ++i) {
    Slot& s = slots_[i];
    const bool passed = checked.passed[i];
    if (!passed) TripLatch(i, obs.t_s, checked.causes[i], board.proposals[i].rejection, calls[i].gains, events);
    else if (s.latched) CountCleanStep(i, obs.t_s, laws.slewed[i], laws.gains[i], events);
    out.slots[i].latched = s.latched;
    Proposal& p = board.proposals[i];
    p.valid = passed && !s.latched;
    if (passed && s.latched) p.rejection = LatchedRejection(s);
  }
  board.proposals[0].valid = checked.passed[0];
}

/// A failed check: the latch (if not already latched), its clear rule doubled
/// per trip within the repeat window, and its event. A real fault during an
/// oscillation hold is latched as itself (its own event and clear rule),
/// keeping what is left of the hold.
void Supervisor::TripLatch(size_t i, double t_s, const std::string& cause_code, const std::string& rejection,
                           const tuners::Gains& proposed, std::vector<Event>& events) {
  Slot& s = slots_[i];
  const bool escalate = s.latched && IsLoopLatch(s.latch_cause);
  const int hold_left = s.required_steps - std::max(s.clean_steps, 0);
  s.clean_steps = 0;
  if (escalate) s.latched = false;
  if (s.latched) return;
  const double window = config_.latch_repeat_window_s;
  s.trips_s.erase(std::remove_if(s.trips_s.begin(), s.trips_s.end(), [&](double t) { return !(t_s - t < window); }),
                  s.trips_s.end());
  s.trips_s.push_back(t_s);
  const int doublings = std::min(static_cast<int>(s.trips_s.size()) - 1, config_.latch_max_doublings);
  s.required_steps = config_.latch_clear_steps << doublings;
  if (escalate) s.required_steps = std::max(s.required_steps, hold_left);
  s.latched = true;
  s.latch_cause = cause_code;
  s.latched_since_s = t_s;
  events.push_back({t_s, "tuner_latch", ids_[i], "", cause_code,
                    LatchEvidence(rejection, proposed, s.required_steps, s.trips_s.size())});
}

/// A clean step of a latched tuner; at the required count (and not slewed)
/// the latch clears. An oscillation latch also waits for the stability
/// check's dwell: the tuner comes back only with proposals that have passed it
/// for stability_dwell_s (the check runs after this; its timer is the last step's).
void Supervisor::CountCleanStep(size_t i, double t_s, bool slewed, const tuners::Gains& law_gains,
                                std::vector<Event>& events) {
  Slot& s = slots_[i];
  ++s.clean_steps;
  const bool dwell_ok = !IsLoopLatch(s.latch_cause) || !policy_->checks_stability() || !config_.stability_check ||
                        s.stab_pass_s >= config_.stability_dwell_s;
  if (!(s.clean_steps >= s.required_steps && !slewed && dwell_ok)) return;
  events.push_back({t_s, "tuner_clear", ids_[i], "", cause::kClearCondition,
                    LatchClearEvidence(s.clean_steps, s.required_steps, t_s - s.latched_since_s, s.latch_cause,
                                       law_gains)});
  if (IsLoopLatch(s.latch_cause)) s.osc_last_clear_s = t_s;
  s.latched = false;
  s.clean_steps = 0;
}

/// Stage 5: model look-ahead (nominal leak) of every valid proposal, when the
/// policy scores by predicted cost.
void Supervisor::Predict(const tuners::Observation& obs, const LookaheadStart& start, bool start_ok,
                         const std::vector<bool>& passed, Scoreboard& board) {
  if (!(policy_->wants_prediction() && start_ok && std::isfinite(start.leak_kg_s))) return;
  for (size_t i = 0; i < slots_.size(); ++i) {
    Proposal& p = board.proposals[i];
    if (!passed[i]) continue;
    const LookaheadResult la = Lookahead(model_, start, slots_[i].law, p.gains, obs.dt_s, config_.lookahead);
    p.has_prediction = la.finite;
    p.predicted_cost = la.cost;
    p.predicted_y_min_c = la.y_min_c;
    p.predicted_y_max_c = la.y_max_c;
  }
}

/// What the policy reads besides the scoreboard: the time, the last alarm,
/// the last setpoint move and the disturbance detector.
void Supervisor::UpdatePolicyState(const tuners::Observation& obs, const estimators::LeakEstimate& leak) {
  state_.t_now_s = obs.t_s;
  if (leak.alarm) state_.last_alarm_s = obs.t_s;
  if (std::isfinite(obs.r_c)) {
    if (std::isfinite(last_r_c_) && std::abs(obs.r_c - last_r_c_) > config_.setpoint_move_c)
      state_.last_setpoint_move_s = obs.t_s;
    last_r_c_ = obs.r_c;
  }
  UpdateDisturbance(obs, leak);
}

/// Stage 6 (decision): the policy picks; an unusable pick falls back to the PI
/// baseline (index 0) in the same step, with one event per episode; a forced
/// baseline overrides the policy.
Supervisor::Pick Supervisor::Arbitrate(const tuners::Observation& obs, const estimators::LeakEstimate& leak,
                                       const Verdicts& checked, const Scoreboard& board, std::vector<Event>& events) {
  const size_t n = slots_.size();
  Decision d = policy_->Decide(board, leak, state_);
  if (d.active < 0 || d.active >= static_cast<int>(n)) d = {0, cause::kBadIndex, d.detail};
  const int pick = d.active;
  if (pick != 0 && !board.proposals[pick].valid) {
    // A pick latched out by the oscillation monitor falls back with that cause
    // (logged, not annunciated: the supervisor's own remedy, campaign.h).
    const Slot& ps = slots_[pick];
    const std::string code = !checked.passed[pick]                 ? checked.causes[pick]
                             : !ps.latched && ps.stab_blocked     ? std::string(cause::kStability)
                             : IsLoopLatch(ps.latch_cause) ? ps.latch_cause
                                                           : std::string(cause::kLatched);
    const std::string why = board.proposals[pick].rejection;
    if (!slots_[pick].fallback_logged)
      events.push_back({obs.t_s, "fallback", ids_[pick], ids_[0], code,
                        FallbackEvidence(why, board.proposals[pick].gains)});
    slots_[pick].fallback_logged = true;
    d = {0, code, why};
  }
  for (size_t i = 0; i < n; ++i)
    if (static_cast<int>(i) != pick || board.proposals[i].valid) slots_[i].fallback_logged = false;
  if (force_baseline_) d = {0, cause::kForced, "PI forced by the caller"};
  else if (force_for_inputs_) d = {0, cause::kForced, "PI forced by the input fallback (substitute for y)"};
  return {pick, d};
}

/// Stage 7 (Simplex): a non-PI choice is rolled out with the worst-case leak
/// and rejected before actuation if it would leave the envelope; latched on
/// PI until the clear condition holds.
void Supervisor::GuardSimplex(const tuners::Observation& obs, const estimators::LeakEstimate& leak,
                              const LookaheadStart& start, bool start_ok, const Scoreboard& board, Pick& pick,
                              std::vector<Event>& events) {
  if (!policy_->safety_lookahead()) return;
  Decision& d = pick.decision;
  if (d.active != 0) {
    const Proposal& p = board.proposals[d.active];
    const WorstCase w =
        RollOutWorstCase(model_, config_, slots_[d.active].law, p.gains, start, start_ok, obs, leak);
    if (!w.inside && !simplex_latched_) {
      events.push_back({obs.t_s, "simplex_reject", ids_[d.active], ids_[0], cause::kSimplexUnsafe,
                        SimplexRejectEvidence(w, obs.r_c, config_.simplex_band_c, p.gains)});
      simplex_latched_ = true;
      simplex_clear_count_ = 0;
    }
    if (simplex_latched_) {
      simplex_clear_count_ = w.inside ? simplex_clear_count_ + 1 : 0;
      if (simplex_clear_count_ >= config_.simplex_clear_steps) {
        simplex_latched_ = false;
        simplex_clear_count_ = 0;
        events.push_back({obs.t_s, "simplex_clear", ids_[0], ids_[d.active], cause::kClearCondition,
                          SimplexClearEvidence(config_.simplex_clear_steps)});
      } else {
        d = {0, cause::kSimplexUnsafe, "worst-case predicted trajectory outside the envelope"};
      }
    }
  } else if (simplex_latched_ && pick.policy_pick == 0) {
    // The policy itself handed PI the valve (a servo hold, or transient:'s
    // rest): the rejection is moot and is not carried into the next time the
    // tuner is picked, which gets a fresh look-ahead (and is rejected again
    // if still unsafe).
    simplex_latched_ = false;
    simplex_clear_count_ = 0;
    events.push_back({obs.t_s, "simplex_clear", ids_[0], "", cause::kClearCondition, SimplexReleasedEvidence(d.reason)});
  }
}

/// The chosen tuner becomes the active one; returns the one active before.
int Supervisor::Activate(int active, double t_s) {
  const int from = state_.active;
  if (active != state_.active) {
    state_.active = active;
    state_.active_since_s = t_s;
  }
  return from;
}

/// Stage 8: each valid proposal gives a would-be command through its own law;
/// the active law's command is the step's output.
void Supervisor::RunLaws(const tuners::Observation& obs, const std::vector<bool>& passed,
                         const std::vector<tuners::Gains>& law_gains, StepOutput& out) {
  for (size_t i = 0; i < slots_.size(); ++i) {
    Slot& s = slots_[i];
    if (passed[i]) s.last_valid = law_gains[i];
    const tuners::Gains& g = law_gains[i];
    const tuners::LawOutput lo = s.law.Step(obs.e_c, obs.t_gt_c, g, obs.dt_s);
    out.slots[i].u_would_kg_s = passed[i] ? lo.u_kg_s : kNaN;
    if (static_cast<int>(i) == state_.active) {
      out.u_kg_s = lo.u_kg_s;
      out.saturated = lo.saturated;
      out.applied_gains = g;
    }
  }
}

/// Stage 9: every other law tracks the applied command (bumpless transfer
/// later); in replay every law tracks the recorded one.
void Supervisor::TrackApplied(const tuners::Observation& obs, const std::vector<tuners::Gains>& law_gains,
                              std::optional<double> recorded_u_kg_s, const StepOutput& out) {
  const double applied = recorded_u_kg_s ? *recorded_u_kg_s : out.u_kg_s;
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (static_cast<int>(i) == state_.active && !recorded_u_kg_s) continue;
    // Replay of a run's own record: the active law already gave the recorded
    // command; re-basing its integrator would only add rounding, and the
    // replay must reproduce the live run bit for bit.
    if (static_cast<int>(i) == state_.active && *recorded_u_kg_s == out.u_kg_s) continue;
    slots_[i].law.Track(applied, obs.e_c, obs.t_gt_c, law_gains[i]);
  }
  last_u_kg_s_ = applied;
  last_active_u_kg_s_ = out.u_kg_s;
}

// ---- The loop monitor (oscillation and valve saturation).

struct Supervisor::LoopWatch {
  bool oscillating{false};  ///< the oscillation monitor tripped
  bool saturated{false};    ///< the valve sat at a limit for saturation_share of a full window
  double share{0.0};        ///< the window's share of steps at a limit
  double u_kg_s{0.0};       ///< the applied command sampled
  double flow_kg_s{0.0};    ///< the steam flow that scales the monitor's period
};

namespace {
/// tuner_latch (OSCILLATION or VALVE_SATURATION) of one learner that drove:
/// the monitor's findings, the learners that drove, its gains and hold.
std::string LoopLatchEvidence(const Supervisor::LoopWatch& w, const OscillationMonitor& osc,
                              const SupervisorConfig& config, const std::string& drove, const tuners::Gains& g,
                              int clear_steps_required, int repeat_level) {
  formats::Evidence e;
  if (w.oscillating) {
    std::vector<formats::Evidence> waves;
    for (const HalfWave& hw : osc.large_half_waves())
      waves.push_back(formats::Evidence()
                          .Num("t_end_s", hw.t_end_s)
                          .Num("duration_s", hw.duration_s)
                          .Num("iae_c_s", hw.iae_c_s));
    e.Objs("half_waves", waves)
        .Num("iae_limit_c_s", osc.iae_limit_c_s())
        .Num("window_s", osc.window_s())
        .Num("amplitude_c", config.oscillation.amplitude_c)
        .Num("period_s", osc.period_s());
  } else {
    e.Num("share_at_limit", w.share)
        .Num("required_share", config.saturation_share)
        .Num("window_s", config.saturation_window_s)
        .Num("u_kg_s", w.u_kg_s);
  }
  return e.Num("steam_flow_kg_s", w.flow_kg_s)
      .Str("drove", drove)
      .Obj("gains", GainsEvidence(g))
      .Int("clear_steps_required", clear_steps_required)
      .Int("repeat_level", repeat_level)
      .Text();
}
}  // namespace

/// Oscillation monitor of the loop driven over the last step: latches every
/// learner that drove it when it oscillates or the valve saturates (the
/// latch is cleared in UpdateLatches like any other).
void Supervisor::MonitorOscillation(const tuners::Observation& obs, const std::vector<bool>& passed,
                                    const std::vector<tuners::Gains>& law_gains, bool replaying,
                                    std::vector<Event>& events) {
  // A new loop starts the count afresh when the valve passes between PI and
  // the learners, or the setpoint moved (last_r_c_ still holds the previous
  // step's setpoint). A hand-over from one learner to another continues it:
  // the learners' loop is watched as one, so that alternating between two
  // that both misbehave cannot hide the oscillation (each switch used to
  // restart the count), and a trip latches every learner that drove since.
  const bool learner = state_.active != 0;
  if (osc_drivers_.size() != slots_.size()) osc_drivers_.assign(slots_.size(), false);
  if (learner != osc_learner_) {
    RestartLoopMonitor();
    osc_learner_ = learner;
  }
  if (std::isfinite(obs.r_c) && std::isfinite(last_r_c_) && std::abs(obs.r_c - last_r_c_) > config_.setpoint_move_c)
    RestartLoopMonitor();
  // In replay the recorded commands drove the plant: the error is the active
  // tuner's loop only while the recorded command is the one its law gave.
  // Live, the applied command is the active law's except after a held
  // command (ControlLoop): the same test then, so that the release step is
  // treated alike live and in replay (before the first step there is no
  // active command to compare, live: NaN).
  if ((replaying || std::isfinite(last_active_u_kg_s_)) && !(obs.u_applied_kg_s == last_active_u_kg_s_)) {
    RestartLoopMonitor();
    return;
  }
  if (!obs.valid || !policy_->monitors_oscillation()) return;
  if (learner) osc_drivers_[static_cast<size_t>(state_.active)] = true;
  const LoopWatch watch = WatchLoop(obs);
  if (!watch.oscillating && !watch.saturated) return;
  // PI (the fallback) is never latched; its oscillation or saturation is
  // for the report (a run's KPIs), not for the supervisor to act on.
  if (learner) LatchLoopDrivers(obs, watch, passed, law_gains, events);
  RestartLoopMonitor();
}

void Supervisor::RestartLoopMonitor() {
  osc_.Reset();
  sat_window_.clear();
  sat_count_ = 0;
  std::fill(osc_drivers_.begin(), osc_drivers_.end(), false);
}

/// This step's sample into the oscillation monitor and the saturation window.
Supervisor::LoopWatch Supervisor::WatchLoop(const tuners::Observation& obs) {
  LoopWatch w;
  // The loop slows as the steam flow falls (residence time ~ 1 / w): the
  // monitor's period is stretched by ref / flow (slow filter of the measured
  // flow), between 1 and oscillation_max_period_scale.
  w.flow_kg_s = detector_primed_ ? flow_slow_kg_s_ : obs.steam_flow_kg_s;
  const double scale =
      std::isfinite(w.flow_kg_s) && w.flow_kg_s > 0.0 ? config_.oscillation_ref_flow_kg_s / w.flow_kg_s : 1.0;
  osc_.SetPeriodScale(std::min(scale, config_.oscillation_max_period_scale));
  w.oscillating = osc_.Update(obs.t_s, obs.e_c, obs.dt_s);
  // Valve saturation: the share of the last saturation_window_s with the
  // applied command at a limit (over a full window only).
  const tuners::ControlLawParams& lp = slots_[0].law.params();
  const bool at_limit = obs.u_applied_kg_s <= lp.u_min_kg_s || obs.u_applied_kg_s >= lp.u_max_kg_s;
  // A running count of the window's steps at a limit (O(1) a step).
  sat_window_.push_back({obs.t_s, at_limit});
  sat_count_ += at_limit ? 1 : 0;
  while (sat_window_.size() > 1 && obs.t_s - sat_window_[1].first >= config_.saturation_window_s) {
    sat_count_ -= sat_window_.front().second ? 1 : 0;
    sat_window_.pop_front();
  }
  w.u_kg_s = obs.u_applied_kg_s;
  const bool full = obs.t_s - sat_window_.front().first >= config_.saturation_window_s;
  w.share = static_cast<double>(sat_count_) / static_cast<double>(sat_window_.size());
  w.saturated = full && w.share >= config_.saturation_share;
  return w;
}

/// Latches every learner that drove the loop since the monitor restarted
/// (one tuner_latch event each).
void Supervisor::LatchLoopDrivers(const tuners::Observation& obs, const LoopWatch& watch,
                                  const std::vector<bool>& passed, const std::vector<tuners::Gains>& law_gains,
                                  std::vector<Event>& events) {
  const char* code = watch.oscillating ? cause::kOscillation : cause::kSaturation;
  std::string drivers;
  for (size_t i = 1; i < slots_.size(); ++i)
    if (osc_drivers_[i]) drivers += (drivers.empty() ? "" : ",") + ids_[i];
  for (size_t i = 1; i < slots_.size(); ++i) {
    if (!osc_drivers_[i] || slots_[i].latched) continue;
    Slot& s = slots_[i];
    // A trip within the repeat window after the previous loop latch cleared
    // doubles that latch's hold (counted from the clear, so that the holds
    // themselves do not age the earlier trips out).
    s.osc_level = obs.t_s - s.osc_last_clear_s < config_.oscillation_repeat_window_s
                      ? std::min(s.osc_level + 1, config_.oscillation_max_doublings)
                      : 0;
    s.required_steps = config_.oscillation_hold_steps << s.osc_level;
    s.latched = true;
    s.latch_cause = code;
    s.latched_since_s = obs.t_s;
    s.clean_steps = -1;  // the latch loop counts this step: the hold starts with the next one
    const tuners::Gains& g = passed[i] ? law_gains[i] : s.last_valid;
    events.push_back({obs.t_s, "tuner_latch", ids_[i], "", code,
                      LoopLatchEvidence(watch, osc_, config_, drivers, g, s.required_steps, s.osc_level)});
  }
}

/// Stage 4b (stability check): every non-PI proposal's loop at this operating
/// point must have the gain margin; one that has not is invalid (an event
/// once per episode) until its proposals have passed for the dwell.
void Supervisor::CheckStability(const tuners::Observation& obs, const estimators::LeakEstimate& leak,
                                const std::vector<bool>& passed, const std::vector<tuners::Gains>& law_gains,
                                Scoreboard& board, std::vector<Event>& events) {
  if (!config_.stability_check || !policy_->checks_stability()) return;
  const double f_hat = std::isfinite(leak.f_kg_s) ? std::max(0.0, leak.f_kg_s) : 0.0;
  const tuners::LoopOperatingPoint op{obs.y_c,           obs.x2_c, obs.t_in_c, obs.t_gt_c, obs.steam_flow_kg_s,
                                      obs.u_applied_kg_s + f_hat};
  // Linearised at this step's operating point when its measurements are
  // usable; otherwise the last usable linearisation judges the proposals
  // (a learner's gains may change while a channel is out), and with none
  // yet the verdicts stand as they were.
  if (obs.valid && op.finite() && std::isfinite(obs.dt_s) && obs.dt_s > 0.0) stability_.SetOperatingPoint(op, obs.dt_s);
  const bool usable = stability_.ready();
  const double required = config_.stability_gain_margin;
  for (size_t i = 1; i < slots_.size(); ++i) {
    Slot& s = slots_[i];
    Proposal& p = board.proposals[i];
    if (usable) {
      if (!passed[i]) {
        s.stab_pass_s = 0.0;
      } else if (!stability_.MeetsMargin(law_gains[i], required)) {
        s.stab_pass_s = 0.0;
        if (!s.stab_blocked) {
          events.push_back({obs.t_s, "stability_reject", ids_[i], "", cause::kStability,
                            StabilityRejectEvidence(stability_.Assess(law_gains[i]), required, law_gains[i], op)});
          s.stab_blocked = true;
        }
      } else {
        s.stab_pass_s += obs.dt_s;
        if (s.stab_blocked && s.stab_pass_s >= config_.stability_dwell_s) {
          events.push_back({obs.t_s, "stability_clear", ids_[i], "", cause::kClearCondition,
                            StabilityClearEvidence(s.stab_pass_s, config_.stability_dwell_s, required,
                                                   op.steam_flow_kg_s)});
          s.stab_blocked = false;
        }
      }
    }
    if (s.stab_blocked && p.valid) {
      p.valid = false;
      p.rejection = StabilityRejection(required, s.stab_pass_s, config_.stability_dwell_s);
    }
  }
}

namespace {
double GainMotion(Supervisor::Slot& s, double t_s, bool passed, const tuners::Gains& g, double window_s) {
  if (!passed || !std::isfinite(t_s)) {
    s.motion.clear();
    return kNaN;
  }
  s.motion.push_back({t_s, g.kp, g.ki});
  // Keep the newest proposal at least window_s old as the front, so the
  // window spans window_s whatever the step (a period that does not divide
  // it, a time summed step by step, a replay's irregular rows); the
  // tolerance absorbs the rounding of a summed time.
  const double edge = window_s * (1.0 - 1e-9);
  while (s.motion.size() > 1 && t_s - s.motion[1][0] >= edge) s.motion.pop_front();
  if (t_s - s.motion.front()[0] < edge) return kNaN;
  double motion = 0.0;
  for (int k : {1, 2}) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum_abs = 0.0;
    for (const auto& m : s.motion) lo = std::min(lo, m[k]), hi = std::max(hi, m[k]), sum_abs += std::abs(m[k]);
    const double mean_abs = sum_abs / static_cast<double>(s.motion.size());
    const double range = hi - lo;
    // range > 0 means some value is non-zero, so mean_abs > 0.
    if (range > 0.0) motion = std::max(motion, range / mean_abs);
  }
  return motion;
}
}  // namespace

}  // namespace hrsg::supervisor
