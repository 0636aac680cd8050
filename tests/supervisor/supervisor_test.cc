// Tests of supervisor/supervisor: an invalid proposal (NaN gains, a throwing
// tuner) falls back to the PI baseline in the same step with one logged
// event and a finite, bounded command; a switch between two valid tuners is
// bumpless; the gain motion a policy asks for is the closed-form relative
// range of a ramping proposal over the window, NaN until the window is full
// and again after a rejected proposal.
#include "supervisor/supervisor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "supervisor/policy.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A tuner that proposes `gains` until `bad_from_s`, then NaN gains or throws.
class ScriptedTuner final : public tuners::GainTuner {
 public:
  enum class Failure { kNaNGains, kThrow };
  ScriptedTuner(std::string name, tuners::Gains gains, double bad_from_s, Failure failure)
      : name_(std::move(name)), gains_(gains), bad_from_s_(bad_from_s), failure_(failure) {}
  std::string_view name() const override { return name_; }
  tuners::TunerHealth health() const override { return threw_ ? tuners::TunerHealth::kFailed : tuners::TunerHealth::kOk; }
  std::string health_detail() const override { return threw_ ? exception_what_ : std::string(); }
  int calls() const { return calls_; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    ++calls_;
    if (obs.t_s < bad_from_s_) return gains_;
    if (failure_ == Failure::kThrow) throw std::runtime_error("scripted failure");
    return {kNaN, kNaN, kNaN};
  }

 private:
  std::string name_;
  tuners::Gains gains_;
  double bad_from_s_;
  Failure failure_;
  int calls_{0};
};

/// Drives tuner 0 before `switch_s`, tuner 1 from then on.
class SwitchAtPolicy final : public ArbitrationPolicy {
 public:
  explicit SwitchAtPolicy(double switch_s) : switch_s_(switch_s) {}
  std::string name() const override { return "test:switch_at"; }
  Decision Decide(const Scoreboard& board, const estimators::LeakEstimate&, const SupervisorState&) const override {
    return board.t_s < switch_s_ ? Decision{0, "policy", "before"} : Decision{1, "policy", "after"};
  }

 private:
  double switch_s_;
};

const tuners::Gains kAltGains{0.3, 1.0e-3, 0.04};  // inside the default envelope, unlike the baseline

tuners::Observation Obs(int k) {
  tuners::Observation o;
  o.t_s = k;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.e_c = -0.8 + 0.002 * k;  // steam too hot, slowly recovering
  o.y_c = o.r_c - o.e_c;
  o.t_gt_c = 540.0;
  return o;
}

std::vector<TunerEntry> Entries(std::unique_ptr<tuners::GainTuner> second) {
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  v.push_back({std::move(second), tuners::GainEnvelope{}});
  return v;
}

int Count(const std::vector<Event>& events, const std::string& kind) {
  int n = 0;
  for (const auto& e : events) n += e.kind == kind;
  return n;
}

TEST(Supervisor, NaNGainsFallBackToPiInTheSameStepWithOneEvent) {
  ASSERT_TRUE(tuners::GainEnvelope{}.Contains(kAltGains));
  const int bad_from = 40;
  Supervisor sup(Entries(std::make_unique<ScriptedTuner>("alt", kAltGains, bad_from, ScriptedTuner::Failure::kNaNGains)),
                 std::make_unique<FixedPolicy>("alt", 1), {});
  sup.Initialize(Obs(0), 1.0);
  // Reference: the alternative tuner's law alone, from the same start.
  tuners::ControlLaw alt_alone;
  alt_alone.Track(1.0, Obs(0).e_c, Obs(0).t_gt_c, kAltGains);
  std::vector<Event> events;
  double u_prev = 1.0;
  for (int k = 0; k < 120; ++k) {
    const StepOutput out = sup.Step(Obs(k), {}, events);
    ASSERT_TRUE(std::isfinite(out.u_kg_s)) << "k " << k;
    EXPECT_GE(out.u_kg_s, 0.0);
    EXPECT_LE(out.u_kg_s, 2.0);
    if (k < bad_from) {
      EXPECT_EQ(out.active, 1) << "k " << k;
      EXPECT_NEAR(out.u_kg_s, alt_alone.Step(Obs(k).e_c, Obs(k).t_gt_c, kAltGains, 1.0).u_kg_s, 1e-12);
      EXPECT_TRUE(out.slots[1].valid);
    } else {
      EXPECT_EQ(out.active, 0) << "k " << k;  // fallback in the very step the gains go bad
      EXPECT_FALSE(out.slots[1].valid);
      EXPECT_TRUE(std::isnan(out.slots[1].u_would_kg_s));
      EXPECT_EQ(out.applied_gains, tuners::BaselinePiGains());
    }
    if (k == bad_from) {
      // PI tracked the applied command: the fallback itself does not bump u
      // beyond one step of the PI law (constant T_gt, e moving 0.002 C/step).
      const tuners::Gains pi = tuners::BaselinePiGains();
      EXPECT_LE(std::abs(out.u_kg_s - u_prev), pi.kp * 0.002 + pi.ki * std::abs(Obs(k).e_c) + 1e-12);
    }
    u_prev = out.u_kg_s;
  }
  EXPECT_EQ(Count(events, "fallback"), 1);
  EXPECT_EQ(Count(events, "switch"), 1);
  for (const auto& e : events)
    if (e.kind == "fallback") {
      EXPECT_EQ(e.t_s, bad_from);
      EXPECT_EQ(e.from, "alt");
      EXPECT_EQ(e.to, "pi");
      EXPECT_FALSE(e.reason.empty());
      EXPECT_NE(e.evidence.find("not finite"), std::string::npos) << e.evidence;
    }
}

TEST(Supervisor, NaNGainsFromTheFirstStepNeverReachTheValve) {
  Supervisor sup(Entries(std::make_unique<ScriptedTuner>("alt", kAltGains, -1.0, ScriptedTuner::Failure::kNaNGains)),
                 std::make_unique<FixedPolicy>("alt", 1), {});
  sup.Initialize(Obs(0), 0.9);
  std::vector<Event> events;
  for (int k = 0; k < 50; ++k) {
    const StepOutput out = sup.Step(Obs(k), {}, events);
    ASSERT_TRUE(std::isfinite(out.u_kg_s));
    EXPECT_GE(out.u_kg_s, 0.0);
    EXPECT_LE(out.u_kg_s, 2.0);
    EXPECT_EQ(out.active, 0);
  }
  EXPECT_EQ(Count(events, "fallback"), 1);
}

TEST(Supervisor, ThrowingTunerIsContained) {
  auto tuner = std::make_unique<ScriptedTuner>("alt", kAltGains, 30, ScriptedTuner::Failure::kThrow);
  ScriptedTuner* raw = tuner.get();
  Supervisor sup(Entries(std::move(tuner)), std::make_unique<FixedPolicy>("alt", 1), {});
  sup.Initialize(Obs(0), 1.0);
  std::vector<Event> events;
  for (int k = 0; k < 80; ++k) {
    StepOutput out;
    ASSERT_NO_THROW(out = sup.Step(Obs(k), {}, events)) << "k " << k;
    ASSERT_TRUE(std::isfinite(out.u_kg_s));
    EXPECT_GE(out.u_kg_s, 0.0);
    EXPECT_LE(out.u_kg_s, 2.0);
    EXPECT_EQ(out.active, k < 30 ? 1 : 0) << "k " << k;
  }
  EXPECT_EQ(raw->health(), tuners::TunerHealth::kFailed);
  EXPECT_GT(raw->calls(), 50);  // still asked every step (shadow), never trusted
  EXPECT_EQ(Count(events, "fallback"), 1);
  bool health_event = false;
  for (const auto& e : events)
    if (e.kind == "tuner_health" && e.to == "failed") {
      health_event = true;
      EXPECT_EQ(e.t_s, 30.0);
      EXPECT_NE(e.evidence.find("scripted failure"), std::string::npos) << e.evidence;
    }
  EXPECT_TRUE(health_event);
}

/// u over a run of n steps under the given policy, both tuners valid.
std::vector<double> URun(std::unique_ptr<ArbitrationPolicy> policy, int n, std::vector<Event>* events) {
  Supervisor sup(Entries(std::make_unique<tuners::FixedGainTuner>("alt", kAltGains)), std::move(policy), {});
  sup.Initialize(Obs(0), 1.0);
  std::vector<double> u;
  for (int k = 0; k < n; ++k) u.push_back(sup.Step(Obs(k), {}, *events).u_kg_s);
  return u;
}

TEST(Supervisor, SwitchBetweenValidTunersIsBumpless) {
  const int ks = 60;
  std::vector<Event> ev_switch, ev_none;
  const std::vector<double> with = URun(std::make_unique<SwitchAtPolicy>(ks), 120, &ev_switch);
  const std::vector<double> without = URun(std::make_unique<FixedPolicy>("pi", 0), 120, &ev_none);
  for (int k = 0; k < ks; ++k) ASSERT_EQ(with[k], without[k]);
  const double jump_with = std::abs(with[ks] - with[ks - 1]);
  const double jump_without = std::abs(without[ks] - without[ks - 1]);
  EXPECT_LE(jump_with, jump_without + 1e-12) << "with " << jump_with << " without " << jump_without;
  // The switched-to law's own increment, and nothing more: u(t+) - u(t-) =
  // -kp de - ki e dt at constant T_gt.
  EXPECT_NEAR(with[ks] - with[ks - 1], -kAltGains.kp * 0.002 - kAltGains.ki * Obs(ks).e_c, 1e-12);
  // Without tracking, the switch would have stepped u by the two laws'
  // difference in proportional and integral terms: far larger.
  tuners::ControlLaw cold;
  const double cold_u = cold.Step(Obs(ks).e_c, Obs(ks).t_gt_c, kAltGains, 1.0).u_kg_s;
  EXPECT_GT(std::abs(cold_u - with[ks - 1]), 100.0 * (jump_with + 1e-6));
  EXPECT_EQ(Count(ev_switch, "switch"), 1);
  EXPECT_EQ(Count(ev_none, "switch"), 0);
  for (const auto& e : ev_switch)
    if (e.kind == "switch") {
      EXPECT_EQ(e.t_s, ks);
      EXPECT_EQ(e.from, "pi");
      EXPECT_EQ(e.to, "alt");
    }
}

/// Proposes kp = kp0 + slope t (ki, kff fixed), NaN gains at t = nan_at_s.
class RampTuner final : public tuners::GainTuner {
 public:
  RampTuner(double kp0, double slope_per_s, double nan_at_s) : kp0_(kp0), slope_(slope_per_s), nan_at_s_(nan_at_s) {}
  std::string_view name() const override { return "ramp"; }
  tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    if (obs.t_s == nan_at_s_) return {kNaN, kNaN, kNaN};
    return {kp0_ + slope_ * obs.t_s, kAltGains.ki, kAltGains.kff};
  }

 private:
  double kp0_, slope_, nan_at_s_;
};

/// PI always; records every proposal's gain motion over a window of window_s.
class MotionRecorder final : public ArbitrationPolicy {
 public:
  MotionRecorder(double window_s, std::vector<std::vector<double>>* seen) : window_s_(window_s), seen_(seen) {}
  std::string name() const override { return "test:motion"; }
  double gain_motion_window_s() const override { return window_s_; }
  Decision Decide(const Scoreboard& board, const estimators::LeakEstimate&, const SupervisorState&) const override {
    if (board.proposals.empty()) return {0, "policy", "pi"};  // Initialize's call
    std::vector<double> m;
    for (const auto& p : board.proposals) m.push_back(p.gain_motion);
    seen_->push_back(std::move(m));
    return {0, "policy", "pi"};
  }

 private:
  double window_s_;
  std::vector<std::vector<double>>* seen_;
};

TEST(Supervisor, GainMotionIsTheRelativeRangeOverTheWindow) {
  const double kp0 = 0.2, slope = 1.0e-3, window = 30.0, nan_at = 100.0;
  std::vector<std::vector<double>> seen;
  Supervisor sup(Entries(std::make_unique<RampTuner>(kp0, slope, nan_at)),
                 std::make_unique<MotionRecorder>(window, &seen), {});
  sup.Initialize(Obs(0), 0.5);
  std::vector<Event> events;
  for (int k = 0; k < 200; ++k) sup.Step(Obs(k), {}, events);
  ASSERT_EQ(seen.size(), 200u);
  for (int k = 0; k < 200; ++k) {
    // PI's gains never move: 0 once its window is full.
    const bool full = k >= window;
    if (full) {
      EXPECT_EQ(seen[k][0], 0.0) << k;
    } else {
      EXPECT_TRUE(std::isnan(seen[k][0])) << k;
    }
    // The ramp: the window [k - 30, k] holds 31 proposals whose kp range is
    // slope x 30 and whose mean is kp at k - 15; ki does not move. A
    // rejected proposal (t = 100) empties the window: NaN again through 130.
    const bool ramp_full = full && (k < nan_at || k >= nan_at + 1 + window);
    if (ramp_full) {
      const double expected = slope * window / (kp0 + slope * (k - window / 2.0));
      EXPECT_NEAR(seen[k][1], expected, 1e-12) << k;
    } else {
      EXPECT_TRUE(std::isnan(seen[k][1])) << k << ": " << seen[k][1];
    }
  }
  // A policy that does not ask gets no motion computed.
  std::vector<std::vector<double>> none;
  class NoWindow final : public ArbitrationPolicy {
   public:
    explicit NoWindow(std::vector<std::vector<double>>* seen) : seen_(seen) {}
    std::string name() const override { return "test:none"; }
    Decision Decide(const Scoreboard& board, const estimators::LeakEstimate&, const SupervisorState&) const override {
      if (!board.proposals.empty()) seen_->push_back({board.proposals[1].gain_motion});
      return {0, "policy", "pi"};
    }

   private:
    std::vector<std::vector<double>>* seen_;
  };
  Supervisor plain(Entries(std::make_unique<RampTuner>(kp0, slope, nan_at)), std::make_unique<NoWindow>(&none), {});
  plain.Initialize(Obs(0), 0.5);
  for (int k = 0; k < 60; ++k) plain.Step(Obs(k), {}, events);
  ASSERT_EQ(none.size(), 60u);
  for (const auto& m : none) EXPECT_TRUE(std::isnan(m[0]));
}

TEST(Supervisor, GainMotionSpansTheWindowWhateverTheControlPeriod) {
  const double kp0 = 0.2, slope = 1.0e-3, window = 30.0;
  // A 7 s period does not divide the 30 s window: the window runs from the
  // newest proposal at least 30 s old, t - 35, over 6 proposals whose mean
  // kp is kp at t - 17.5. Defined from t = 35 on.
  {
    std::vector<std::vector<double>> seen;
    Supervisor sup(Entries(std::make_unique<RampTuner>(kp0, slope, -1.0)),
                   std::make_unique<MotionRecorder>(window, &seen), {});
    sup.Initialize(Obs(0), 0.5);
    std::vector<Event> events;
    for (int k = 0; k < 40; ++k) {
      tuners::Observation o = Obs(7 * k);
      o.dt_s = 7.0;
      sup.Step(o, {}, events);
    }
    ASSERT_EQ(seen.size(), 40u);
    for (int k = 0; k < 40; ++k) {
      const double t = 7.0 * k;
      if (t < 35.0) {
        EXPECT_TRUE(std::isnan(seen[k][1])) << t;
      } else {
        EXPECT_NEAR(seen[k][1], slope * 35.0 / (kp0 + slope * (t - 17.5)), 1e-12) << t;
      }
    }
  }
  // 0.1 s steps with the time summed step by step, as the plants keep it
  // (0.1 is not exact in binary): the window still fills, 301 proposals.
  {
    std::vector<std::vector<double>> seen;
    Supervisor sup(Entries(std::make_unique<RampTuner>(kp0, slope, -1.0)),
                   std::make_unique<MotionRecorder>(window, &seen), {});
    sup.Initialize(Obs(0), 0.5);
    std::vector<Event> events;
    double t = 0.0;
    for (int k = 0; k < 2000; ++k, t += 0.1) {
      tuners::Observation o = Obs(0);
      o.t_s = t;
      o.dt_s = 0.1;
      sup.Step(o, {}, events);
    }
    ASSERT_EQ(seen.size(), 2000u);
    for (int k = 301; k < 2000; ++k) {
      const double tk = 0.1 * k;
      ASSERT_TRUE(std::isfinite(seen[k][1])) << "step " << k;
      EXPECT_NEAR(seen[k][1], slope * window / (kp0 + slope * (tk - window / 2.0)), 1e-6) << "step " << k;
    }
  }
}

TEST(Supervisor, RefusesAnEmptyTunerSetOrNoPolicy) {
  EXPECT_THROW(Supervisor({}, std::make_unique<FixedPolicy>("pi", 0), {}), std::invalid_argument);
  EXPECT_THROW(Supervisor(Entries(std::make_unique<tuners::FixedGainTuner>("alt", kAltGains)), nullptr, {}),
               std::invalid_argument);
}

TEST(MakePolicy, KnownAndUnknownNames) {
  const std::vector<std::string> ids{"pi", "pi_paper"};
  EXPECT_EQ(MakePolicy("fixed:pi_paper", ids)->name(), "fixed:pi_paper");
  try {
    MakePolicy("fixed:lstm", ids);
    ADD_FAILURE() << "accepted an unknown policy";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fixed:lstm"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("fixed:pi"), std::string::npos);
  }
}

}  // namespace
}  // namespace hrsg::supervisor
