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

#include "supervisor/json_rule.h"
#include "supervisor/parameters.h"
#include "supervisor/run_log.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A JSON number, or "NaN" / "Infinity" / "-Infinity" (the one rule of
/// supervisor/json_rule.h, T37: events.csv's evidence is strict JSON and null
/// only ever means "no value", e.g. a tuner's score when nothing predicted it).
void Num(std::ostream& os, double v) {
  if (const char* name = NonFiniteName(v)) os << '"' << name << '"';
  else os << v;
}

/// A JSON string literal (tuner messages may carry quotes or control bytes).
std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += ' ';
    } else {
      out += c;
    }
  }
  out += '"';
  return out;
}

/// A latch of the loop monitor (oscillation or valve saturation): a hold of
/// oscillation_hold_steps that also waits for the stability dwell.
bool IsLoopLatch(const std::string& cause_code) {
  return cause_code == cause::kOscillation || cause_code == cause::kSaturation;
}

std::string GainsJson(const tuners::Gains& g) {
  std::ostringstream os;
  os.precision(9);
  os << "{\"kp\":";
  Num(os, g.kp);
  os << ",\"ki\":";
  Num(os, g.ki);
  os << ",\"kff\":";
  Num(os, g.kff);
  os << "}";
  return os.str();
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

/// What one call of a tuner gave: its proposal and health, read together.
struct CallResult {
  tuners::Gains gains{kNaN, kNaN, kNaN};
  tuners::TunerHealth health{tuners::TunerHealth::kOk};
  std::string detail;
  bool threw{false};  ///< an exception left the tuner (Propose guards DoPropose; health() etc. may not)
  bool late{false};   ///< over the time budget, or still running from an earlier step
  bool got{false};    ///< the tuner answered this step (false while a late call is outstanding)
  double elapsed_s{0.0};
  double cpu_s{-1.0};  ///< CPU time bound when the wall time was over the budget (-1: not measured)
};

CallResult Call(tuners::GainTuner& tuner, const tuners::Observation& obs) {
  CallResult r;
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
}  // namespace

StepOutput Supervisor::Step(const tuners::Observation& obs, const estimators::LeakEstimate& leak,
                            std::vector<Event>& events, std::optional<double> recorded_u_kg_s) {
  const size_t n = slots_.size();
  StepOutput out;
  out.slots.resize(n);
  Scoreboard board;
  board.t_s = obs.t_s;
  const tuners::Gains applied_before = slots_[std::clamp(state_.active, 0, static_cast<int>(n) - 1)].law.gains();

  // 1. Every tuner proposes, within its time budget.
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
  // last mark bounds the call's own from above; one system call per step.
  const std::function<double()>& clock = config_.clock;
  double cpu_mark = (!clock && (!async || n > 0)) ? ThreadCpuSeconds() : 0.0;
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

  // 2. Validation: exception, deadline, health, finite, envelope.
  std::vector<bool> passed(n, false);
  std::vector<std::string> causes(n);
  for (size_t i = 0; i < n; ++i) {
    Slot& s = slots_[i];
    const CallResult& c = calls[i];
    Proposal p;
    p.tuner = ids_[i];
    p.gains = c.gains;
    p.health = c.got ? c.health : s.last_health;
    std::ostringstream why;
    why.precision(6);
    std::string cause_code;
    if (c.threw) {
      cause_code = cause::kTunerException;
      why << "tuner threw: " << c.detail;
    } else if (c.late) {
      cause_code = cause::kTunerDeadline;
      if (c.got && c.cpu_s >= 0.0)
        why << "took " << c.cpu_s << " s CPU (" << c.elapsed_s << " s wall) > budget " << config_.tuner_budget_s << " s";
      else if (c.got) why << "took " << c.elapsed_s << " s > budget " << config_.tuner_budget_s << " s";
      else why << "no answer within the budget " << config_.tuner_budget_s << " s (call of t=" << s.busy_since_s << " s outstanding)";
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
    passed[i] = cause_code.empty();
    causes[i] = cause_code;
    p.rejection = why.str();
    if (c.got && c.health != s.last_health) {
      events.push_back({obs.t_s, "tuner_health", std::string(tuners::ToString(s.last_health)),
                        std::string(tuners::ToString(c.health)), ids_[i], "{\"detail\":" + Quote(c.detail) + "}"});
      s.last_health = c.health;
    }
    out.slots[i].gains = out.slots[i].proposed = p.gains;
    out.slots[i].valid = passed[i];
    out.slots[i].cause = cause_code;
    board.proposals.push_back(std::move(p));
  }
  // Gain motion over the policy's window, for a policy that weighs whether a
  // learner is still adapting (transient:<tuner>+<cover>).
  if (const double window_s = policy_->gain_motion_window_s(); window_s > 0.0)
    for (size_t i = 0; i < n; ++i) board.proposals[i].gain_motion = GainMotion(slots_[i], obs.t_s, passed[i], board.proposals[i].gains, window_s);
  // Fault accommodation: once the leak is sized, every law (and so every
  // look-ahead copy) takes f_hat off its spray demand. Latched from the first
  // step with the alarm up and the estimate converged until the alarm clears.
  if (config_.accommodate) {
    const bool finite = std::isfinite(leak.f_kg_s);
    const bool engaged = finite && leak.alarm && (accommodating_ || leak.converged);
    if (engaged != accommodating_) {
      std::ostringstream ev;
      ev.precision(6);
      ev << "{\"f_hat_kg_s\":";
      Num(ev, leak.f_kg_s);
      ev << ",\"f_hat_sd_kg_s\":";
      Num(ev, leak.sigma_kg_s);
      ev << "}";
      events.push_back({obs.t_s, engaged ? "accommodation_on" : "accommodation_off", "", "",
                        engaged ? "leak_sized" : (finite ? "alarm_cleared" : "estimate_not_finite"), ev.str()});
      accommodating_ = engaged;
    }
    for (auto& s : slots_) s.law.SetSprayOffset(engaged ? leak.f_kg_s : 0.0);
  }
  // Bumpless start (after Initialize): every law tracks the start command
  // with its tuner's first valid proposal (else the PI baseline's).
  if (pending_start_) {
    const tuners::Gains fallback = passed[0] ? board.proposals[0].gains : slots_[0].last_valid;
    for (size_t i = 0; i < n; ++i) {
      Slot& s = slots_[i];
      s.last_valid = passed[i] ? board.proposals[i].gains : fallback;
      s.law.Track(start_u_kg_s_, obs.e_c, obs.t_gt_c, s.last_valid);
    }
    pending_start_ = false;
  }
  // 3. Gain-rate limit: a valid proposal's law follows it at no more than
  //    gain_rate_per_s of the envelope width per second (slewed, not rejected).
  std::vector<tuners::Gains> law_gains(n);
  std::vector<bool> slewed(n, false);
  const double dt_rate = std::isfinite(obs.dt_s) && obs.dt_s > 0.0 ? obs.dt_s : 0.0;
  for (size_t i = 0; i < n; ++i) {
    Slot& s = slots_[i];
    if (!passed[i]) {
      law_gains[i] = s.last_valid;
      continue;
    }
    const tuners::GainEnvelope& env = s.entry.envelope;
    const tuners::Gains& want = board.proposals[i].gains;
    tuners::Gains g = want;
    auto slew = [&](double& v, double from, double lo, double hi) {
      const double step = config_.gain_rate_per_s * (hi - lo) * dt_rate;
      // Only from a previous value inside the envelope (the box is convex:
      // the slewed value stays inside it).
      if (!(from >= lo && from <= hi)) return;
      if (v > from + step) v = from + step, slewed[i] = true;
      else if (v < from - step) v = from - step, slewed[i] = true;
    };
    slew(g.kp, s.last_valid.kp, env.kp_min, env.kp_max);
    slew(g.ki, s.last_valid.ki, env.ki_min, env.ki_max);
    slew(g.kff, s.last_valid.kff, env.kff_min, env.kff_max);
    law_gains[i] = g;
    out.slots[i].gains = g;
    if (slewed[i] && !s.rate_episode) {
      std::ostringstream ev;
      ev.precision(9);
      ev << "{\"proposed\":" << GainsJson(want) << ",\"applied\":" << GainsJson(g)
         << ",\"rate_per_s\":" << config_.gain_rate_per_s << "}";
      events.push_back({obs.t_s, "gain_rate_limit", ids_[i], "", cause::kGainRate, ev.str()});
    }
    s.rate_episode = slewed[i];
  }
  // Oscillation monitor: the loop driven over the last step; latches the
  //    tuner that drove it (cleared below like any latch).
  MonitorOscillation(obs, passed, law_gains, recorded_u_kg_s.has_value(), events);
  // 4. Latched fallback with its clear condition (index 0, the fallback
  //    itself, is never latched out: there is nothing to fall back to).
  for (size_t i = 1; i < n; ++i) {
    Slot& s = slots_[i];
    if (!passed[i]) {
      // A real fault during an oscillation hold is latched as itself (its own
      // event and clear rule), keeping what is left of the hold.
      const bool escalate = s.latched && IsLoopLatch(s.latch_cause);
      const int hold_left = s.required_steps - std::max(s.clean_steps, 0);
      s.clean_steps = 0;
      if (escalate) s.latched = false;
      if (!s.latched) {
        const double window = config_.latch_repeat_window_s;
        s.trips_s.erase(std::remove_if(s.trips_s.begin(), s.trips_s.end(),
                                       [&](double t) { return !(obs.t_s - t < window); }),
                        s.trips_s.end());
        s.trips_s.push_back(obs.t_s);
        const int doublings = std::min(static_cast<int>(s.trips_s.size()) - 1, config_.latch_max_doublings);
        s.required_steps = config_.latch_clear_steps << doublings;
        if (escalate) s.required_steps = std::max(s.required_steps, hold_left);
        s.latched = true;
        s.latch_cause = causes[i];
        s.latched_since_s = obs.t_s;
        std::ostringstream ev;
        ev.precision(9);
        ev << "{\"rejection\":" << Quote(board.proposals[i].rejection) << ",\"gains\":" << GainsJson(calls[i].gains)
           << ",\"clear_steps_required\":" << s.required_steps << ",\"trips_in_window\":" << s.trips_s.size() << "}";
        events.push_back({obs.t_s, "tuner_latch", ids_[i], "", causes[i], ev.str()});
      }
    } else if (s.latched) {
      ++s.clean_steps;
      // An oscillation latch also waits for the stability check's dwell: the
      // tuner comes back only with proposals that have passed it for
      // stability_dwell_s (the check runs below; its timer is the last step's).
      const bool dwell_ok = !IsLoopLatch(s.latch_cause) || !policy_->checks_stability() ||
                            !config_.stability_check || s.stab_pass_s >= config_.stability_dwell_s;
      if (s.clean_steps >= s.required_steps && !slewed[i] && dwell_ok) {
        std::ostringstream ev;
        ev.precision(9);
        ev << "{\"clean_steps\":" << s.clean_steps << ",\"required\":" << s.required_steps
           << ",\"latched_for_s\":" << obs.t_s - s.latched_since_s << ",\"cause\":" << Quote(s.latch_cause)
           << ",\"gains\":" << GainsJson(law_gains[i]) << "}";
        events.push_back({obs.t_s, "tuner_clear", ids_[i], "", cause::kClearCondition, ev.str()});
        if (IsLoopLatch(s.latch_cause)) s.osc_last_clear_s = obs.t_s;
        s.latched = false;
        s.clean_steps = 0;
      }
    }
    out.slots[i].latched = s.latched;
    Proposal& p = board.proposals[i];
    p.valid = passed[i] && !s.latched;
    if (passed[i] && s.latched) {
      std::ostringstream why;
      why << "latched (" << s.latch_cause << "): " << s.clean_steps << "/" << s.required_steps << " clean steps";
      p.rejection = why.str();
    }
  }
  board.proposals[0].valid = passed[0];
  // 4b. Stability check of every non-PI proposal's loop at this operating point.
  CheckStability(obs, leak, passed, law_gains, board, events);
  // 5. Model look-ahead (nominal leak) of every valid proposal, when the
  //    policy scores by predicted cost.
  const LookaheadStart start{obs.y_c, obs.x2_c, obs.t_in_c, obs.t_gt_c, obs.steam_flow_kg_s, obs.r_c,
                             obs.u_applied_kg_s, std::max(0.0, leak.f_kg_s)};
  const bool start_ok = std::isfinite(obs.y_c) && std::isfinite(obs.x2_c) && std::isfinite(obs.t_in_c) &&
                        std::isfinite(obs.t_gt_c) && std::isfinite(obs.steam_flow_kg_s) && std::isfinite(obs.r_c) &&
                        std::isfinite(obs.u_applied_kg_s) && obs.valid;
  if (policy_->wants_prediction() && start_ok && std::isfinite(start.leak_kg_s)) {
    for (size_t i = 0; i < n; ++i) {
      Proposal& p = board.proposals[i];
      if (!passed[i]) continue;
      const LookaheadResult la = Lookahead(model_, start, slots_[i].law, p.gains, obs.dt_s, config_.lookahead);
      p.has_prediction = la.finite;
      p.predicted_cost = la.cost;
      p.predicted_y_min_c = la.y_min_c;
      p.predicted_y_max_c = la.y_max_c;
    }
  }
  // 6. The policy picks; an unusable pick falls back to the PI baseline
  //    (index 0) in the same step, with one event per episode.
  state_.t_now_s = obs.t_s;
  if (leak.alarm) state_.last_alarm_s = obs.t_s;
  if (std::isfinite(obs.r_c)) {
    if (std::isfinite(last_r_c_) && std::abs(obs.r_c - last_r_c_) > config_.setpoint_move_c)
      state_.last_setpoint_move_s = obs.t_s;
    last_r_c_ = obs.r_c;
  }
  UpdateDisturbance(obs, leak);
  Decision d = policy_->Decide(board, leak, state_);
  if (d.active < 0 || d.active >= static_cast<int>(n)) d = {0, cause::kBadIndex, d.detail};
  const int pick = d.active;
  if (pick != 0 && !board.proposals[pick].valid) {
    // A pick latched out by the oscillation monitor falls back with that cause
    // (logged, not annunciated: the supervisor's own remedy, campaign.h).
    const Slot& ps = slots_[pick];
    const std::string code = !passed[pick]                        ? causes[pick]
                             : !ps.latched && ps.stab_blocked     ? std::string(cause::kStability)
                             : IsLoopLatch(ps.latch_cause) ? ps.latch_cause
                                                           : std::string(cause::kLatched);
    const std::string why = board.proposals[pick].rejection;
    if (!slots_[pick].fallback_logged)
      events.push_back({obs.t_s, "fallback", ids_[pick], ids_[0], code,
                        "{\"rejection\":" + Quote(why) + ",\"gains\":" + GainsJson(board.proposals[pick].gains) + "}"});
    slots_[pick].fallback_logged = true;
    d = {0, code, why};
  }
  for (size_t i = 0; i < n; ++i)
    if (static_cast<int>(i) != pick || board.proposals[i].valid) slots_[i].fallback_logged = false;
  if (force_baseline_) d = {0, cause::kForced, "PI forced by the caller"};
  else if (force_for_inputs_) d = {0, cause::kForced, "PI forced by the input fallback (substitute for y)"};
  // 7. Simplex: a non-PI choice is rolled out with the worst-case leak and
  //    rejected before actuation if it would leave the envelope; latched
  //    until the clear condition holds.
  if (policy_->safety_lookahead() && d.active != 0) {
    const Proposal& p = board.proposals[d.active];
    const double band = config_.simplex_band_c;
    const double y_lo = obs.r_c - band, y_hi = std::min(obs.r_c + band, config_.t_max_c);
    const double x2_lo = config_.t_sat_c + config_.saturation_margin_c;
    const bool have_estimate = std::isfinite(leak.f_kg_s) && std::isfinite(leak.sigma_kg_s) && leak.sigma_kg_s >= 0.0;
    const double k = config_.simplex_leak_sigmas;
    const double f_lo = have_estimate ? std::max(0.0, leak.f_kg_s - k * leak.sigma_kg_s) : 0.0;
    const double f_hi = have_estimate ? std::max(0.0, leak.f_kg_s) + k * leak.sigma_kg_s : config_.simplex_f_max_kg_s;
    double y_min = kNaN, y_max = kNaN, x2_min = kNaN;
    bool inside = start_ok && std::isfinite(f_hi);
    if (inside) {
      LookaheadStart ws = start;
      ws.leak_kg_s = f_hi;  // most spray: the low limits
      const LookaheadResult hi = Lookahead(model_, ws, slots_[d.active].law, p.gains, obs.dt_s, config_.lookahead);
      ws.leak_kg_s = f_lo;  // least spray: the high limit
      const LookaheadResult lo = Lookahead(model_, ws, slots_[d.active].law, p.gains, obs.dt_s, config_.lookahead);
      y_min = std::min(hi.y_min_c, lo.y_min_c);
      y_max = std::max(hi.y_max_c, lo.y_max_c);
      x2_min = std::min(hi.x2_min_c, lo.x2_min_c);
      inside = hi.finite && lo.finite && y_min >= y_lo && y_max <= y_hi && x2_min >= x2_lo;
    }
    if (!inside && !simplex_latched_) {
      std::ostringstream ev;
      ev.precision(6);
      ev << "{\"y_min_c\":";
      Num(ev, y_min);
      ev << ",\"y_max_c\":";
      Num(ev, y_max);
      ev << ",\"x2_min_c\":";
      Num(ev, x2_min);
      ev << ",\"r_c\":";
      Num(ev, obs.r_c);
      ev << ",\"band_c\":" << band << ",\"y_low_c\":";
      Num(ev, y_lo);
      ev << ",\"y_high_c\":";
      Num(ev, y_hi);
      ev << ",\"x2_low_c\":" << x2_lo << ",\"f_low_kg_s\":" << f_lo << ",\"f_high_kg_s\":" << f_hi
         << ",\"leak_estimate\":" << (have_estimate ? "true" : "false") << ",\"gains\":" << GainsJson(p.gains) << "}";
      events.push_back({obs.t_s, "simplex_reject", ids_[d.active], ids_[0], cause::kSimplexUnsafe, ev.str()});
      simplex_latched_ = true;
      simplex_clear_count_ = 0;
    }
    if (simplex_latched_) {
      simplex_clear_count_ = inside ? simplex_clear_count_ + 1 : 0;
      if (simplex_clear_count_ >= config_.simplex_clear_steps) {
        simplex_latched_ = false;
        simplex_clear_count_ = 0;
        events.push_back({obs.t_s, "simplex_clear", ids_[0], ids_[d.active], cause::kClearCondition,
                          "{\"steps_inside\":" + std::to_string(config_.simplex_clear_steps) + "}"});
      } else {
        d = {0, cause::kSimplexUnsafe, "worst-case predicted trajectory outside the envelope"};
      }
    }
  } else if (policy_->safety_lookahead() && simplex_latched_ && pick == 0) {
    // The policy itself handed PI the valve (a servo hold, or transient:'s
    // rest): the rejection is moot and is not carried into the next time the
    // tuner is picked, which gets a fresh look-ahead (and is rejected again
    // if still unsafe).
    simplex_latched_ = false;
    simplex_clear_count_ = 0;
    events.push_back({obs.t_s, "simplex_clear", ids_[0], "", cause::kClearCondition,
                      "{\"released\":\"the policy chose PI\",\"reason\":" + Quote(d.reason) + "}"});
  }
  const int from = state_.active;
  if (d.active != state_.active) {
    state_.active = d.active;
    state_.active_since_s = obs.t_s;
  }
  // 8. Each valid proposal gives a would-be command through its own law.
  for (size_t i = 0; i < n; ++i) {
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
  // Every switch carries its evidence: time, from, to, cause, scores, gains
  // and command before and after.
  if (from != state_.active) {
    std::ostringstream ev;
    ev.precision(9);
    ev << "{\"detail\":" << Quote(d.detail) << ",\"cause\":" << Quote(d.reason) << ",\"f_hat_kg_s\":";
    Num(ev, leak.f_kg_s);
    ev << ",\"scores\":{";
    for (size_t i = 0; i < n; ++i) {
      ev << (i ? "," : "") << Quote(ids_[i]) << ":";
      if (board.proposals[i].has_prediction) Num(ev, board.proposals[i].predicted_cost);
      else ev << "null";
    }
    ev << "},\"gains_before\":" << GainsJson(applied_before) << ",\"gains_after\":" << GainsJson(out.applied_gains)
       << ",\"u_before_kg_s\":";
    Num(ev, last_u_kg_s_);
    ev << ",\"u_after_kg_s\":";
    Num(ev, out.u_kg_s);
    ev << "}";
    events.push_back({obs.t_s, "switch", ids_[from], ids_[state_.active], d.reason, ev.str()});
  }
  // 9. Every other law tracks the applied command (bumpless transfer later).
  const double applied = recorded_u_kg_s ? *recorded_u_kg_s : out.u_kg_s;
  for (size_t i = 0; i < n; ++i) {
    if (static_cast<int>(i) == state_.active && !recorded_u_kg_s) continue;
    // Replay of a run's own record: the active law already gave the recorded
    // command; re-basing its integrator would only add rounding, and the
    // replay must reproduce the live run bit for bit.
    if (static_cast<int>(i) == state_.active && *recorded_u_kg_s == out.u_kg_s) continue;
    slots_[i].law.Track(applied, obs.e_c, obs.t_gt_c, law_gains[i]);
  }
  last_u_kg_s_ = applied;
  last_active_u_kg_s_ = out.u_kg_s;
  out.active = state_.active;
  return out;
}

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
  auto restart = [&] {
    osc_.Reset();
    sat_window_.clear();
    sat_count_ = 0;
    std::fill(osc_drivers_.begin(), osc_drivers_.end(), false);
  };
  if (osc_drivers_.size() != slots_.size()) osc_drivers_.assign(slots_.size(), false);
  if (learner != osc_learner_) {
    restart();
    osc_learner_ = learner;
  }
  if (std::isfinite(obs.r_c) && std::isfinite(last_r_c_) && std::abs(obs.r_c - last_r_c_) > config_.setpoint_move_c)
    restart();
  // In replay the recorded commands drove the plant: the error is the active
  // tuner's loop only while the recorded command is the one its law gave.
  // Live, the applied command is the active law's except after a held
  // command (ControlLoop): the same test then, so that the release step is
  // treated alike live and in replay (before the first step there is no
  // active command to compare, live: NaN).
  if ((replaying || std::isfinite(last_active_u_kg_s_)) && !(obs.u_applied_kg_s == last_active_u_kg_s_)) {
    restart();
    return;
  }
  if (!obs.valid || !policy_->monitors_oscillation()) return;
  if (learner) osc_drivers_[static_cast<size_t>(state_.active)] = true;
  // The loop slows as the steam flow falls (residence time ~ 1 / w): the
  // monitor's period is stretched by ref / flow (slow filter of the measured
  // flow), between 1 and oscillation_max_period_scale.
  const double flow = detector_primed_ ? flow_slow_kg_s_ : obs.steam_flow_kg_s;
  const double scale = std::isfinite(flow) && flow > 0.0 ? config_.oscillation_ref_flow_kg_s / flow : 1.0;
  osc_.SetPeriodScale(std::min(scale, config_.oscillation_max_period_scale));
  const bool oscillating = osc_.Update(obs.t_s, obs.e_c, obs.dt_s);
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
  const bool full = obs.t_s - sat_window_.front().first >= config_.saturation_window_s;
  const double share = static_cast<double>(sat_count_) / static_cast<double>(sat_window_.size());
  const bool saturated = full && share >= config_.saturation_share;
  if (!oscillating && !saturated) return;
  if (!learner) {
    // PI (the fallback) is never latched; its oscillation or saturation is
    // for the report (a run's KPIs), not for the supervisor to act on.
    restart();
    return;
  }
  const char* code = oscillating ? cause::kOscillation : cause::kSaturation;
  nlohmann::ordered_json ev;
  if (oscillating) {
    nlohmann::ordered_json waves = nlohmann::ordered_json::array();
    for (const HalfWave& w : osc_.large_half_waves())
      waves.push_back({{"t_end_s", w.t_end_s}, {"duration_s", w.duration_s}, {"iae_c_s", w.iae_c_s}});
    ev["half_waves"] = waves;
    ev["iae_limit_c_s"] = osc_.iae_limit_c_s();
    ev["window_s"] = osc_.window_s();
    ev["amplitude_c"] = config_.oscillation.amplitude_c;
    ev["period_s"] = osc_.period_s();
  } else {
    ev["share_at_limit"] = share;
    ev["required_share"] = config_.saturation_share;
    ev["window_s"] = config_.saturation_window_s;
    ev["u_kg_s"] = obs.u_applied_kg_s;
  }
  ev["steam_flow_kg_s"] = flow;
  std::string drivers;
  for (size_t i = 1; i < slots_.size(); ++i)
    if (osc_drivers_[i]) drivers += (drivers.empty() ? "" : ",") + ids_[i];
  ev["drove"] = drivers;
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
    nlohmann::ordered_json e = ev;
    const tuners::Gains& g = passed[i] ? law_gains[i] : s.last_valid;
    e["gains"] = {{"kp", g.kp}, {"ki", g.ki}, {"kff", g.kff}};
    e["clear_steps_required"] = s.required_steps;
    e["repeat_level"] = s.osc_level;
    StringifyNonFinite(e);
    events.push_back({obs.t_s, "tuner_latch", ids_[i], "", code, e.dump()});
  }
  restart();
}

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
          const tuners::LoopMargins m = stability_.Assess(law_gains[i]);
          nlohmann::ordered_json ev;
          ev["gain_margin"] = m.gain_margin;
          ev["required"] = required;
          ev["spectral_radius"] = m.spectral_radius;
          ev["dominant_damping"] = m.dominant_damping;
          ev["dominant_period_s"] = m.dominant_period_s;
          ev["gains"] = {{"kp", law_gains[i].kp}, {"ki", law_gains[i].ki}, {"kff", law_gains[i].kff}};
          ev["operating_point"] = {{"y_c", op.y_c},
                                   {"x2_c", op.x2_c},
                                   {"t_in_c", op.t_in_c},
                                   {"t_gt_c", op.t_gt_c},
                                   {"steam_flow_kg_s", op.steam_flow_kg_s},
                                   {"spray_kg_s", op.spray_kg_s}};
          StringifyNonFinite(ev);
          events.push_back({obs.t_s, "stability_reject", ids_[i], "", cause::kStability, ev.dump()});
          s.stab_blocked = true;
        }
      } else {
        s.stab_pass_s += obs.dt_s;
        if (s.stab_blocked && s.stab_pass_s >= config_.stability_dwell_s) {
          nlohmann::ordered_json ev;
          ev["passed_for_s"] = s.stab_pass_s;
          ev["dwell_s"] = config_.stability_dwell_s;
          ev["gain_margin_at_least"] = required;
          ev["steam_flow_kg_s"] = op.steam_flow_kg_s;
          StringifyNonFinite(ev);
          events.push_back({obs.t_s, "stability_clear", ids_[i], "", cause::kClearCondition, ev.dump()});
          s.stab_blocked = false;
        }
      }
    }
    if (s.stab_blocked && p.valid) {
      p.valid = false;
      std::ostringstream why;
      why.precision(4);
      why << "stability (" << cause::kStability << "): gain margin below " << required << "; passed for "
          << s.stab_pass_s << "/" << config_.stability_dwell_s << " s";
      p.rejection = why.str();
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
