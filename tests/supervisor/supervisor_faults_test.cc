// Tuner faults in the supervisor (docs/supervisor.md, "Tuner faults";
// docs/reliability.md T13, T14, T15, T19, T22), with scripted fake tuners and no
// plant (the observations are synthetic; the closed-loop versions are in
// arbitration_test and supervisor_simplex_test):
//   T13 NaN gains for 10 s while active: rejected the same step
//       (GAIN_NONFINITE), PI takes over bumplessly, latched until the clear
//       condition, events;
//   T14 absurd gains (Kp 1e6, Ki < 0, Ti -> 0, sign flip): rejected naming
//       the bound; a plausible tuner jumping between envelope corners is
//       slewed; no applied gain outside the envelope;
//   T15 a tuner over its time budget (injected clock, synchronous mode; a
//       real sleep, asynchronous mode) and a throwing tuner: the step
//       completes with PI, the exception is contained, each logged once;
//   T19 latched fallback: no re-admission before N clean steps and settled
//       gains; repeated trips within 10 min extend the latch;
//   T22 bumpless transfer PI -> lstm -> pinn -> PI at steady state and
//       mid-ramp.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <ctime>
#include <mutex>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "supervisor/policy.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const tuners::Gains kAlt{0.3, 1.0e-3, 0.04};  // inside the default envelope
const tuners::Gains kAlt2{0.2, 1.5e-3, 0.03};

double ThreadCpuS() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// Computes (burns this thread's CPU) for `cpu_s` seconds of CPU time.
void SpinCpu(double cpu_s) {
  const double until = ThreadCpuS() + cpu_s;
  volatile double x = 1.0;
  while (ThreadCpuS() < until) {
    for (int i = 0; i < 1000; ++i) x = x * 1.0000001;
  }
}

/// A tuner whose every step is a script: what it returns, whether it throws,
/// how long it "takes" (on an injected clock or a real sleep), its health.
class ScriptTuner final : public tuners::GainTuner {
 public:
  struct Step {
    tuners::Gains gains{kAlt};
    bool throws{false};
    double advance_clock_s{0.0};  ///< added to the injected clock during the call
    double sleep_s{0.0};          ///< real sleep during the call
    double spin_s{0.0};           ///< thread CPU time burnt during the call
  };
  ScriptTuner(std::string name, std::function<Step(double t_s)> script, double* clock = nullptr)
      : name_(std::move(name)), script_(std::move(script)), clock_(clock) {}
  std::string_view name() const override { return name_; }
  tuners::TunerHealth health() const override { return threw_ ? tuners::TunerHealth::kFailed : tuners::TunerHealth::kOk; }
  std::string health_detail() const override { return threw_ ? exception_what_ : std::string(); }
  int calls() const { return calls_; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    ++calls_;
    threw_ = false;  // recovers at once (GainTuner::Propose also clears threw_ after a normal return)
    const Step s = script_(obs.t_s);
    if (clock_) *clock_ += s.advance_clock_s;
    if (s.sleep_s > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(s.sleep_s));
    if (s.spin_s > 0.0) SpinCpu(s.spin_s);
    if (s.throws) throw std::runtime_error("scripted \"failure\"");
    return s.gains;
  }

 private:
  std::string name_;
  std::function<Step(double)> script_;
  double* clock_;
  int calls_{0};
};

/// Picks tuner index by time from a table {(from_s, index)}.
class ScheduledPolicy final : public ArbitrationPolicy {
 public:
  explicit ScheduledPolicy(std::vector<std::pair<double, int>> table) : table_(std::move(table)) {}
  std::string name() const override { return "test:scheduled"; }
  Decision Decide(const Scoreboard& board, const estimators::LeakEstimate&, const SupervisorState&) const override {
    int idx = 0;
    for (const auto& [from, i] : table_)
      if (board.t_s >= from) idx = i;
    return {idx, "policy", "scheduled"};
  }

 private:
  std::vector<std::pair<double, int>> table_;
};

/// A slowly varying, noisy operating point (seeded, deterministic).
tuners::Observation Obs(int k, double ramp_c_per_s = 0.0, double noise_c = 0.05) {
  tuners::Observation o;
  o.t_s = k;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.e_c = -0.6 + 0.4 * std::sin(k / 37.0) + noise_c * std::sin(k * 1.7);
  o.y_c = o.r_c - o.e_c;
  o.x2_c = 430.0;
  o.t_in_c = 470.0;
  o.t_gt_c = 540.0 + ramp_c_per_s * k;
  o.steam_flow_kg_s = 65.0;
  o.u_applied_kg_s = 1.0;
  return o;
}

std::vector<TunerEntry> Set(std::vector<std::unique_ptr<tuners::GainTuner>> others) {
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  for (auto& t : others) v.push_back({std::move(t), tuners::GainEnvelope{}});
  return v;
}

std::vector<std::unique_ptr<tuners::GainTuner>> One(std::unique_ptr<tuners::GainTuner> t) {
  std::vector<std::unique_ptr<tuners::GainTuner>> v;
  v.push_back(std::move(t));
  return v;
}

struct Trace {
  std::vector<StepOutput> out;
  std::vector<Event> events;
  int Count(const std::string& kind, const std::string& reason = "") const {
    int n = 0;
    for (const auto& e : events) n += e.kind == kind && (reason.empty() || e.reason == reason);
    return n;
  }
  std::vector<const Event*> Of(const std::string& kind) const {
    std::vector<const Event*> v;
    for (const auto& e : events)
      if (e.kind == kind) v.push_back(&e);
    return v;
  }
};

Trace Drive(Supervisor& sup, int n, double ramp = 0.0, std::function<void(int, const StepOutput&)> each = {},
            double noise_c = 0.05) {
  Trace r;
  sup.Initialize(Obs(0, ramp, noise_c), 1.0);
  double u_prev = 1.0;
  for (int k = 0; k < n; ++k) {
    tuners::Observation o = Obs(k, ramp, noise_c);
    o.u_applied_kg_s = u_prev;
    r.out.push_back(sup.Step(o, {}, r.events));
    u_prev = r.out.back().u_kg_s;
    if (each) each(k, r.out.back());
  }
  return r;
}

void ExpectCommandsValid(const Trace& r) {
  for (size_t k = 0; k < r.out.size(); ++k) {
    ASSERT_TRUE(std::isfinite(r.out[k].u_kg_s)) << "k " << k;
    ASSERT_GE(r.out[k].u_kg_s, 0.0) << "k " << k;
    ASSERT_LE(r.out[k].u_kg_s, 2.0) << "k " << k;
  }
}

double MaxMoveWithoutSwitch(const Trace& r) {
  double m = 0.0;
  for (size_t k = 1; k < r.out.size(); ++k)
    if (r.out[k].active == r.out[k - 1].active) m = std::max(m, std::abs(r.out[k].u_kg_s - r.out[k - 1].u_kg_s));
  return m;
}

// ---------------------------------------------------------------- T13 ----
TEST(SupervisorFaults, T13NaNGainsWhileActiveRejectedSameStepBumplessAndLatched) {
  const int bad_from = 200, bad_to = 210;  // 10 s of NaN gains
  auto tuner = std::make_unique<ScriptTuner>("lstm", [&](double t) {
    ScriptTuner::Step s;
    if (t >= bad_from && t < bad_to) s.gains = {kNaN, kNaN, kNaN};
    return s;
  });
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("lstm", 1), {});
  const Trace r = Drive(sup, 500);
  ExpectCommandsValid(r);
  const SupervisorConfig cfg;
  const int clear_at = bad_to + cfg.latch_clear_steps - 1;  // the 60th clean step re-admits
  for (int k = 1; k < 500; ++k) {
    const StepOutput& o = r.out[k];
    const bool bad = k >= bad_from && k < bad_to, latched = k >= bad_from && k < clear_at;
    EXPECT_EQ(o.active, latched ? 0 : 1) << "k " << k;
    EXPECT_EQ(o.slots[1].latched, latched) << "k " << k;
    EXPECT_EQ(o.slots[1].valid, !bad) << "k " << k;
    if (bad) {
      EXPECT_EQ(o.slots[1].cause, cause::kGainNonfinite);
      EXPECT_TRUE(std::isnan(o.slots[1].u_would_kg_s));
      EXPECT_EQ(o.applied_gains, tuners::BaselinePiGains());
    }
  }
  // Bumpless: PI tracked the applied command, so the takeover moves u by
  // PI's own one-step increment only (constant T_gt), no more than a step
  // without a switch does.
  const tuners::Gains pi = tuners::BaselinePiGains();
  const double de = Obs(bad_from).e_c - Obs(bad_from - 1).e_c;
  const double du = r.out[bad_from].u_kg_s - r.out[bad_from - 1].u_kg_s;
  EXPECT_NEAR(du, -pi.kp * de - pi.ki * Obs(bad_from).e_c, 1e-12);
  EXPECT_LE(std::abs(du), MaxMoveWithoutSwitch(r) + 1e-12);
  const double du_back = r.out[clear_at].u_kg_s - r.out[clear_at - 1].u_kg_s;
  EXPECT_LE(std::abs(du_back), MaxMoveWithoutSwitch(r) + 1e-12);
  // Events: one latch, one fallback, two switches, one clear; causes named.
  ASSERT_EQ(r.Count("tuner_latch", cause::kGainNonfinite), 1);
  ASSERT_EQ(r.Count("fallback", cause::kGainNonfinite), 1);
  ASSERT_EQ(r.Count("tuner_clear", cause::kClearCondition), 1);
  ASSERT_EQ(r.Count("switch"), 2);
  EXPECT_EQ(r.Of("tuner_latch")[0]->t_s, bad_from);
  EXPECT_EQ(r.Of("fallback")[0]->t_s, bad_from);
  EXPECT_EQ(r.Of("tuner_clear")[0]->t_s, clear_at);
  EXPECT_NE(r.Of("tuner_clear")[0]->evidence.find("\"latched_for_s\":" + std::to_string(clear_at - bad_from)),
            std::string::npos)
      << r.Of("tuner_clear")[0]->evidence;
  const auto sw = r.Of("switch");
  EXPECT_EQ(sw[0]->t_s, bad_from);
  EXPECT_EQ(sw[0]->reason, cause::kGainNonfinite);
  EXPECT_EQ(sw[1]->t_s, clear_at);
  EXPECT_EQ(sw[1]->from, "pi");
  EXPECT_EQ(sw[1]->to, "lstm");
  // T36: every switch carries t, from, to, cause, scores, gains and u before/after.
  for (const Event* e : sw)
    for (const char* key : {"\"cause\":", "\"scores\":", "\"gains_before\":", "\"gains_after\":", "\"u_before_kg_s\":",
                            "\"u_after_kg_s\":"})
      EXPECT_NE(e->evidence.find(key), std::string::npos) << key << " in " << e->evidence;
  // T37: every event's evidence passes a strict JSON parser, and the NaN
  // gains of the rejected proposal are spelled "NaN", not null.
  for (const Event& e : r.events) EXPECT_TRUE(nlohmann::json::accept(e.evidence)) << e.kind << ": " << e.evidence;
  const nlohmann::json latch = nlohmann::json::parse(r.Of("tuner_latch")[0]->evidence);
  ASSERT_TRUE(latch.contains("gains")) << latch.dump();
  EXPECT_EQ(latch["gains"]["kp"], "NaN") << latch.dump();
}

// ---------------------------------------------------------------- T14 ----
TEST(SupervisorFaults, T14AbsurdGainsRejectedNamingTheBoundAndNoAppliedGainOutside) {
  struct Case {
    tuners::Gains g;
    const char* bound;
  };
  const std::vector<Case> cases{{{1.0e6, 1e-3, 0.03}, "kp_max"},
                                {{0.2, -1e-3, 0.03}, "ki_min"},
                                {{0.05, 1.0e3, 0.03}, "ki_max"},  // Ti = kp/ki -> 0
                                {{-0.2, -1e-3, -0.03}, "kp_min"}};  // sign flip
  for (const Case& c : cases) {
    auto tuner = std::make_unique<ScriptTuner>("pinn", [&](double t) {
      ScriptTuner::Step s;
      if (t >= 50 && t < 60) s.gains = c.g;
      return s;
    });
    Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("pinn", 1), {});
    const tuners::GainEnvelope env;
    const Trace r = Drive(sup, 200, 0.0, [&](int k, const StepOutput& o) {
      EXPECT_TRUE(env.Contains(o.applied_gains)) << "k " << k;  // the PI baseline is inside too
      if (k >= 50 && k < 60) {
        EXPECT_EQ(o.active, 0);
        EXPECT_EQ(o.slots[1].cause, cause::kGainEnvelope);
      }
    });
    ExpectCommandsValid(r);
    ASSERT_EQ(r.Count("tuner_latch", cause::kGainEnvelope), 1) << c.bound;
    EXPECT_NE(r.Of("tuner_latch")[0]->evidence.find(c.bound), std::string::npos) << r.Of("tuner_latch")[0]->evidence;
    EXPECT_EQ(r.Count("fallback", cause::kGainEnvelope), 1);
  }
}

TEST(SupervisorFaults, T14GainsJumpingBetweenEnvelopeCornersAreSlewedAtTheRateLimit) {
  const tuners::GainEnvelope env;
  const tuners::Gains lo{env.kp_min, env.ki_min, env.kff_min}, hi{env.kp_max, env.ki_max, env.kff_max};
  auto tuner = std::make_unique<ScriptTuner>("pinn", [&](double t) {
    ScriptTuner::Step s;
    s.gains = (static_cast<long>(t) / 3) % 2 ? hi : lo;  // plausible values, implausible behaviour
    return s;
  });
  SupervisorConfig cfg;
  cfg.gain_rate_per_s = 0.1;  // cross the envelope in 10 s
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("pinn", 1), {}, cfg);
  const double rate = sup.config().gain_rate_per_s;  // dt = 1 s
  tuners::Gains prev{};
  int limited = 0;
  const Trace r = Drive(sup, 300, 0.0, [&](int k, const StepOutput& o) {
    EXPECT_TRUE(env.Contains(o.applied_gains)) << "k " << k;
    EXPECT_EQ(o.active, 1) << "k " << k;  // slewed, not rejected
    if (k > 0) {
      EXPECT_LE(std::abs(o.applied_gains.kp - prev.kp), rate * (env.kp_max - env.kp_min) * (1 + 1e-12)) << k;
      EXPECT_LE(std::abs(o.applied_gains.ki - prev.ki), rate * (env.ki_max - env.ki_min) * (1 + 1e-12)) << k;
      EXPECT_LE(std::abs(o.applied_gains.kff - prev.kff), rate * (env.kff_max - env.kff_min) * (1 + 1e-12)) << k;
      limited += !(o.applied_gains == o.slots[1].proposed);
    }
    prev = o.applied_gains;
  });
  ExpectCommandsValid(r);
  EXPECT_GT(limited, 250);  // the corners are never reached: 3 s per corner < 10 s to cross
  EXPECT_EQ(r.Count("gain_rate_limit", cause::kGainRate), 1);  // one episode: it never settles
  EXPECT_EQ(r.Count("tuner_latch"), 0);
}

// ---------------------------------------------------------------- T15 ----
TEST(SupervisorFaults, T15OverBudgetOnTheInjectedClockIsRejectedAndLatched) {
  double now = 1000.0;
  auto tuner = std::make_unique<ScriptTuner>(
      "pinn",
      [&](double t) {
        ScriptTuner::Step s;
        if (t >= 100 && t < 103) s.advance_clock_s = 2.0;  // "sleeps" 2 s
        return s;
      },
      &now);
  SupervisorConfig cfg;
  cfg.clock = [&now] { return now; };
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("pinn", 1), {}, cfg);
  const auto wall0 = std::chrono::steady_clock::now();
  const Trace r = Drive(sup, 300, 0.0, [&](int k, const StepOutput& o) {
    if (k >= 100 && k < 103) {
      EXPECT_EQ(o.active, 0) << k;
      EXPECT_EQ(o.slots[1].cause, cause::kTunerDeadline);
      EXPECT_FALSE(o.slots[1].valid);
    }
    if (k >= 103 && k < 103 + cfg.latch_clear_steps - 1) {
      EXPECT_EQ(o.active, 0) << k;
    }
    if (k >= 103 + cfg.latch_clear_steps - 1) {
      EXPECT_EQ(o.active, 1) << k;
    }
  });
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(), 5.0);
  ExpectCommandsValid(r);
  ASSERT_EQ(r.Count("tuner_latch", cause::kTunerDeadline), 1);
  EXPECT_NE(r.Of("tuner_latch")[0]->evidence.find("took 2 s > budget 0.2 s"), std::string::npos)
      << r.Of("tuner_latch")[0]->evidence;
  EXPECT_EQ(r.Count("fallback", cause::kTunerDeadline), 1);
}

TEST(SupervisorFaults, T15ThrowingTunerIsContainedAndCounted) {
  int injected = 0;
  auto tuner = std::make_unique<ScriptTuner>("lstm", [&](double t) {
    ScriptTuner::Step s;
    s.throws = (t >= 40 && t < 45) || t == 300;
    injected += s.throws;
    return s;
  });
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("lstm", 1), {});
  Trace r;
  int contained = 0;
  ASSERT_NO_THROW(r = Drive(sup, 400, 0.0, [&](int k, const StepOutput& o) {
                    if (o.slots[1].cause == cause::kTunerException) {
                      ++contained;
                      EXPECT_EQ(o.active, 0) << k;
                    }
                  }));
  ExpectCommandsValid(r);
  EXPECT_EQ(injected, 6);
  EXPECT_EQ(contained, injected);
  EXPECT_EQ(r.Count("tuner_latch", cause::kTunerException), 2);  // two episodes
  EXPECT_EQ(r.Count("fallback", cause::kTunerException), 2);
  // The second trip is 260 s after the first (within 10 min): twice the steps.
  const auto latches = r.Of("tuner_latch");
  EXPECT_NE(latches[1]->evidence.find("\"clear_steps_required\":120"), std::string::npos) << latches[1]->evidence;
  // The message (with its quotes) is in strict JSON.
  EXPECT_NE(latches[0]->evidence.find("scripted \\\"failure\\\""), std::string::npos) << latches[0]->evidence;
}

// The synchronous budget on the real clocks: a call over the budget in wall
// time is rejected only if it computed for longer than the budget (its CPU
// time), so a call that is slow because it waited (here: slept, as a
// preempted thread would) keeps its proposal. The CPU mark is renewed at a
// step's start once it is older than 1/200 of the budget: the test's own
// computing between two steps is not charged to the next call.
TEST(SupervisorFaults, SynchronousBudgetIsJudgedOnTheCallsOwnCpuTime) {
  auto tuner = std::make_unique<ScriptTuner>("pinn", [&](double t) {
    ScriptTuner::Step s;
    if (t == 10 || t == 15) s.sleep_s = 0.12;  // 2.4x the budget in wall time, no CPU
    if (t == 20) s.spin_s = 0.12;              // 2.4x the budget in CPU time
    return s;
  });
  SupervisorConfig cfg;
  cfg.tuner_budget_s = 0.05;
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("pinn", 1), {}, cfg);
  const Trace r = Drive(sup, 40, 0.0, [](int k, const StepOutput&) {
    if (k == 14) SpinCpu(0.12);  // the caller computes between two steps
  });
  ExpectCommandsValid(r);
  for (int k = 1; k < 40; ++k) {
    if (k == 20) continue;
    EXPECT_TRUE(r.out[k].slots[1].valid) << "k " << k << ": " << r.out[k].slots[1].cause;
  }
  EXPECT_EQ(r.out[20].slots[1].cause, cause::kTunerDeadline);
  EXPECT_EQ(r.out[20].active, 0);
  const auto latches = r.Of("tuner_latch");
  ASSERT_EQ(latches.size(), 1u);
  EXPECT_EQ(latches[0]->t_s, 20.0);
  EXPECT_NE(latches[0]->evidence.find(" s CPU ("), std::string::npos) << latches[0]->evidence;
}

TEST(SupervisorFaults, T15AsynchronousModeNeverWaitsMoreThanTheBudget) {
  std::mutex m;
  std::vector<double> called;  // observation times the tuner was called with
  const double sleep_s = 0.6;
  auto tuner = std::make_unique<ScriptTuner>("pinn", [&](double t) {
    {
      std::lock_guard<std::mutex> lk(m);
      called.push_back(t);
    }
    ScriptTuner::Step s;
    if (t == 20) s.sleep_s = sleep_s;  // one stalled update, 30x the budget
    return s;
  });
  SupervisorConfig cfg;
  cfg.timing = TunerTiming::kAsynchronous;
  cfg.tuner_budget_s = 0.02;
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("pinn", 1), {}, cfg);
  std::vector<Event> events;
  sup.Initialize(Obs(0), 1.0);
  double worst_step_s = 0.0;
  int late_steps = 0, resumed_at = -1;
  const auto w_start = std::chrono::steady_clock::now();
  for (int k = 0; k < 1000; ++k) {
    const auto w0 = std::chrono::steady_clock::now();
    const StepOutput o = sup.Step(Obs(k), {}, events);
    worst_step_s = std::max(worst_step_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count());
    ASSERT_TRUE(std::isfinite(o.u_kg_s));
    ASSERT_GE(o.u_kg_s, 0.0);
    ASSERT_LE(o.u_kg_s, 2.0);
    if (o.slots[1].cause == cause::kTunerDeadline) {
      ++late_steps;
      EXPECT_EQ(o.active, 0) << "k " << k;
      EXPECT_GE(k, 20);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));  // the stalled call runs out in ~120 steps
    } else if (late_steps > 0) {
      resumed_at = k;
      break;
    }
  }
  // Every step completed within the budget plus scheduling slack, while the
  // stalled call took 30x the budget; the step that found it still running
  // did not call it again.
  EXPECT_LT(worst_step_s, 0.25);
  EXPECT_GE(late_steps, 2);
  ASSERT_GT(resumed_at, 20);
  EXPECT_GE(std::chrono::duration<double>(std::chrono::steady_clock::now() - w_start).count(), sleep_s * 0.9);
  {
    std::lock_guard<std::mutex> lk(m);
    ASSERT_GE(called.size(), 2u);
    EXPECT_EQ(called[called.size() - 2], 20.0) << "called again before the late call returned";
    EXPECT_EQ(called.back(), resumed_at);
  }
  int deadline_latches = 0;
  for (const auto& e : events) deadline_latches += e.kind == "tuner_latch" && e.reason == cause::kTunerDeadline;
  EXPECT_EQ(deadline_latches, 1);
  EXPECT_TRUE(sup.latched(1));  // re-admission only after the clear condition
}

TEST(SupervisorFaults, T15AsynchronousModeWithAPromptTunerIsBitIdenticalToSynchronous) {
  auto run = [](TunerTiming timing) {
    SupervisorConfig cfg;
    cfg.timing = timing;
    cfg.tuner_budget_s = 5.0;  // never reached: the result must not depend on timing
    auto t1 = std::make_unique<ScriptTuner>("pinn", [](double t) {
      ScriptTuner::Step s;
      s.gains = {0.2 + 0.05 * std::sin(t / 9.0), 1.5e-3, 0.03};
      return s;
    });
    Supervisor sup(Set(One(std::move(t1))), std::make_unique<ScheduledPolicy>(std::vector<std::pair<double, int>>{{0, 0}, {50, 1}}), {}, cfg);
    std::vector<double> u;
    Drive(sup, 200, 0.0, [&](int, const StepOutput& o) { u.push_back(o.u_kg_s); });
    return u;
  };
  const auto a = run(TunerTiming::kSynchronous), b = run(TunerTiming::kAsynchronous);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) ASSERT_EQ(a[k], b[k]) << "k " << k;
}

// ---------------------------------------------------------------- T19 ----
TEST(SupervisorFaults, T19NoReadmissionBeforeTheRuleAndRepeatedTripsExtendTheLatch) {
  // NaN bursts at 100, 150 (before the 60 clean steps are up: the count
  // restarts), 400 (within 10 min of the previous trip: 120 steps needed)
  // and 2000 (a quiet hour later: back to 60).
  auto burst = [](double t) {
    for (double b : {100.0, 150.0, 400.0, 2000.0})
      if (t >= b && t < b + 3) return true;
    return false;
  };
  auto tuner = std::make_unique<ScriptTuner>("lstm", [&](double t) {
    ScriptTuner::Step s;
    if (burst(t)) s.gains = {kNaN, kNaN, kNaN};
    return s;
  });
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("lstm", 1), {});
  const Trace r = Drive(sup, 2300);
  ExpectCommandsValid(r);
  std::vector<double> clears;
  std::vector<std::string> required;
  for (const auto& e : r.events) {
    if (e.kind == "tuner_clear") clears.push_back(e.t_s);
    if (e.kind == "tuner_latch") {
      const auto p = e.evidence.find("\"clear_steps_required\":");
      required.push_back(e.evidence.substr(p + 23, 3));
    }
  }
  // Trips: 100 (60), 400 (within 600 s of 100: 120), 2000 (alone: 60). The
  // burst at 150 falls inside the first latch: same episode, count restarts.
  ASSERT_EQ(required.size(), 3u);
  EXPECT_EQ(required[0], "60,");
  EXPECT_EQ(required[1], "120");
  EXPECT_EQ(required[2], "60,");
  ASSERT_EQ(clears.size(), 3u);
  EXPECT_EQ(clears[0], 153 + 59);
  EXPECT_EQ(clears[1], 403 + 119);
  EXPECT_EQ(clears[2], 2003 + 59);
  for (int k = 0; k < 2300; ++k) {
    const bool latched = (k >= 100 && k < clears[0]) || (k >= 400 && k < clears[1]) || (k >= 2000 && k < clears[2]);
    ASSERT_EQ(r.out[k].active, latched ? 0 : 1) << "k " << k;
  }
  // Re-admissions that failed again within 10 min: the one at 212 (tripped
  // again at 400); reported, not hidden.
  EXPECT_EQ(r.Count("switch"), 6);
}

TEST(SupervisorFaults, T19NoReadmissionWhileTheGainsAreStillBeingSlewed) {
  const tuners::GainEnvelope env;
  auto tuner = std::make_unique<ScriptTuner>("pinn", [&](double t) {
    ScriptTuner::Step s;
    if (t >= 10 && t < 12) s.gains = {kNaN, kNaN, kNaN};
    else if (t >= 12 && t < 200)  // valid, but flipping between the corners: always being slewed
      s.gains = static_cast<long>(t) % 2 ? tuners::Gains{env.kp_max, env.ki_max, env.kff_max}
                                         : tuners::Gains{env.kp_min, env.ki_min, env.kff_min};
    else s.gains = kAlt2;
    return s;
  });
  SupervisorConfig cfg;
  cfg.gain_rate_per_s = 0.1;
  Supervisor sup(Set(One(std::move(tuner))), std::make_unique<FixedPolicy>("pinn", 1), {}, cfg);
  const Trace r = Drive(sup, 400);
  ASSERT_EQ(r.Count("tuner_clear"), 1);
  const double t_clear = r.Of("tuner_clear")[0]->t_s;
  EXPECT_GE(t_clear, 200.0);  // valid for 188 steps, but never settled before 200
  EXPECT_LT(t_clear, 210.0);
}

// ---------------------------------------------------------------- T22 ----
TEST(SupervisorFaults, T22BumplessAcrossEverySwitchAtSteadyStateAndMidRamp) {
  for (double ramp : {0.0, 0.05}) {  // steady; exhaust ramping 3 degC/min
    std::vector<std::unique_ptr<tuners::GainTuner>> two;
    two.push_back(std::make_unique<tuners::FixedGainTuner>("lstm", kAlt));
    two.push_back(std::make_unique<tuners::FixedGainTuner>("pinn", kAlt2));
    Supervisor sup(Set(std::move(two)),
                   std::make_unique<ScheduledPolicy>(std::vector<std::pair<double, int>>{{0, 0}, {100, 1}, {200, 2}, {300, 0}}),
                   {});
    const Trace r = Drive(sup, 400, ramp, {}, 0.0);  // no measurement noise: the bump is the switch's alone
    ExpectCommandsValid(r);
    ASSERT_EQ(r.Count("switch"), 3);
    for (int ks : {100, 200, 300}) {
      const StepOutput &a = r.out[ks - 1], &b = r.out[ks];
      const tuners::Gains& gn = b.applied_gains;
      const double de = Obs(ks, ramp, 0.0).e_c - Obs(ks - 1, ramp, 0.0).e_c, dtgt = ramp;
      const double du = b.u_kg_s - a.u_kg_s;
      // Exactly the incoming law's own one-step increment (its integrator
      // was back-calculated to the applied command)...
      EXPECT_NEAR(du, gn.kff * dtgt - gn.kp * de - gn.ki * Obs(ks, ramp, 0.0).e_c, 1e-12) << "ramp " << ramp << " t " << ks;
      // ...within T22's epsilon, and no larger than a step without a switch.
      EXPECT_LE(std::abs(du), 0.01) << "ramp " << ramp << " t " << ks;
      EXPECT_LE(std::abs(du), MaxMoveWithoutSwitch(r) + 1e-12) << "ramp " << ramp << " t " << ks;
    }
  }
}

}  // namespace
}  // namespace hrsg::supervisor
