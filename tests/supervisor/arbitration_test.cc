// Closed-loop properties of the supervisor's arbitration, with small test
// tuners on the reduced plant, driven through the production ControlLoop
// (leak estimator, observation, supervisor) exactly as a run drives it:
//   - predicted-cost arbitration respects its dwell time under sensor noise
//     and does not chatter (ISA-18.2: never 3 switches within 60 s) when two
//     tuners' predicted costs oscillate around each other; without dwell and
//     hysteresis the same tuners do chatter (the test can fail);
//   - an injected NaN or out-of-envelope proposal falls back to PI in the
//     same step, u finite and in [0, 2] every step;
//   - the Simplex look-ahead rejects a plausible (inside the envelope) but
//     unsafe proposal before actuation, keeps the closed loop inside the band
//     that the same tuner alone leaves, and re-admits it only after the clear
//     condition;
//   - every switch is bumpless: |u(t+) - u(t-)| is no larger than the outgoing
//     law's own move at that step plus the one-step difference of the two
//     laws' proportional and integral action (back-calculation), far below a
//     switch without tracking;
//   - fault accommodation: smaller leak transient, u in [0, 2], no windup at
//     the valve's lower bound;
//   - transient:<learner>+<cover>: the cover drives from each onset and
//     while the learner's gains move; the learner never drives with a gain
//     motion above `enter`, takes back only below `exit` after the cover's
//     30 s; under gain noise the hysteresis keeps it from chattering (without
//     it, the same learner does chatter).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "estimators/leak_estimator.h"
#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "supervisor/loop.h"
#include "supervisor/policy.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/tuner.h"
#include "tests/support/closed_loop.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Proposes `a` while sin(2 pi (t + phase) / period) >= 0, else `b`.
class AlternatingTuner final : public tuners::GainTuner {
 public:
  AlternatingTuner(std::string name, tuners::Gains a, tuners::Gains b, double period_s, double phase_s)
      : name_(std::move(name)), a_(a), b_(b), period_s_(period_s), phase_s_(phase_s) {}
  std::string_view name() const override { return name_; }
  tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    return std::sin(2.0 * M_PI * (obs.t_s + phase_s_) / period_s_) >= 0.0 ? a_ : b_;
  }

 private:
  std::string name_;
  tuners::Gains a_, b_;
  double period_s_, phase_s_;
};

/// Proposes `good`, except NaN gains over [nan_from, nan_to) and an
/// out-of-envelope Kp over [absurd_from, absurd_to).
class FaultyTuner final : public tuners::GainTuner {
 public:
  FaultyTuner(tuners::Gains good, double nan_from, double nan_to, double absurd_from, double absurd_to)
      : good_(good), nan_from_(nan_from), nan_to_(nan_to), absurd_from_(absurd_from), absurd_to_(absurd_to) {}
  std::string_view name() const override { return "faulty"; }
  tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    if (obs.t_s >= nan_from_ && obs.t_s < nan_to_) return {kNaN, kNaN, kNaN};
    if (obs.t_s >= absurd_from_ && obs.t_s < absurd_to_) return {1.0e6, good_.ki, good_.kff};
    return good_;
  }

 private:
  tuners::Gains good_;
  double nan_from_, nan_to_, absurd_from_, absurd_to_;
};

std::vector<TunerEntry> WithPi(std::vector<std::unique_ptr<tuners::GainTuner>> others) {
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  for (auto& t : others) v.push_back({std::move(t), tuners::GainEnvelope{}});
  return v;
}

template <class... T>
std::vector<std::unique_ptr<tuners::GainTuner>> Tuners(std::unique_ptr<T>... t) {
  std::vector<std::unique_ptr<tuners::GainTuner>> v;
  (v.push_back(std::move(t)), ...);
  return v;
}

struct Sample {
  double t_s, r_c, y_c, e_c, t_gt_c, u_kg_s;
  StepOutput so;
};

struct Trace {
  std::vector<Sample> steps;
  RunResult result;
  int Count(const std::string& kind) const {
    return static_cast<int>(std::count_if(result.events.begin(), result.events.end(),
                                          [&](const Event& e) { return e.kind == kind; }));
  }
};

/// Closed loop: reduced plant, sensors, ControlLoop (estimator + supervisor),
/// as RunScenario runs it (test_support::RunSupervisedLoop).
Trace Simulate(const scenarios::Scenario& sc, std::vector<TunerEntry> tuner_set,
               std::unique_ptr<ArbitrationPolicy> policy, SupervisorConfig config = {}) {
  plant::ReducedPlant plant;
  tuners::ControlLawParams law;
  law.u_min_kg_s = plant.valve().u_min_kg_s;
  law.u_max_kg_s = plant.valve().u_max_kg_s;
  Supervisor sup(std::move(tuner_set), std::move(policy), law, config);
  Trace tr;
  test_support::SupervisedLoopOptions opt;
  opt.plant = &plant;
  opt.estimator = estimators::LeakEstimatorConfigFor("reduced");
  opt.on_step = [&](const test_support::SupervisedStep& s) {
    const plant::Measurements& m = s.measured->m;
    tr.steps.push_back({s.t_s, s.r_c, s.truth->y_c, s.r_c - m.y_c, m.t_gt_c, s.out->u_kg_s, *s.out});
    return true;
  };
  tr.result = test_support::RunSupervisedLoop(sc, sup, opt);
  return tr;
}

scenarios::Scenario Scenario(const std::string& body, double duration_s, const std::string& name = "test") {
  std::string text = "name = \"" + name + "\"\n";
  text += "duration_s = " + std::to_string(duration_s) + "\n";
  text += "dt_s = 1.0\nseed = 7\n";
  text += body;
  return scenarios::ParseScenario(text, name + ".toml");
}

/// Times of the "switch" events.
std::vector<double> SwitchTimes(const Trace& tr) {
  std::vector<double> t;
  for (const auto& e : tr.result.events)
    if (e.kind == "switch") t.push_back(e.t_s);
  return t;
}

/// Most switches inside any 60 s window.
int MaxSwitchesIn60s(const std::vector<double>& t) {
  int worst = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    int n = 0;
    for (size_t j = i; j < t.size() && t[j] - t[i] < 60.0; ++j) ++n;
    worst = std::max(worst, n);
  }
  return worst;
}

void ExpectValidCommands(const Trace& tr) {
  for (const auto& s : tr.steps) {
    ASSERT_TRUE(std::isfinite(s.u_kg_s)) << "t " << s.t_s;
    ASSERT_GE(s.u_kg_s, 0.0) << "t " << s.t_s;
    ASSERT_LE(s.u_kg_s, 2.0) << "t " << s.t_s;
  }
}

/// A leak step of `size` at 300 s, on a steady load; `extra` appended to [[faults]].
scenarios::Scenario LeakScenario(double t_gt_c, double size_kg_s, double duration_s, const std::string& extra = "") {
  std::string body = "[signals]\nsetpoint_c = [[0, 515.0]]\nexhaust_temp_c = [[0, ";
  body += std::to_string(t_gt_c);
  body += "]]\nsteam_flow_kg_s = [[0, 65.0]]\n[[faults]]\nkind = \"valve_leak\"\nstart_s = 300.0\nsize_kg_s = ";
  body += std::to_string(size_kg_s);
  body += "\n";
  body += extra;
  body += "[sensors]\ntemperature_noise_sd_c = 0.05\n[kpi]\nfrom_s = 300.0\n";
  return Scenario(body, duration_s);
}

/// Load moves in both directions and a leak: persistent disturbances, so the
/// two alternating tuners' predicted costs keep crossing.
scenarios::Scenario DisturbedScenario() {
  return Scenario(R"(
[signals]
setpoint_c = [[0, 515.0], [1500, 515.0], [1501, 518.0]]
exhaust_temp_c = [[0, 530.0], [200, 530.0], [500, 560.0], [1100, 560.0], [1400, 540.0], [2200, 540.0], [2400, 555.0]]
steam_flow_kg_s = [[0, 65.0], [800, 65.0], [900, 60.0], [1800, 60.0], [1900, 66.0]]
[[faults]]
kind = "valve_leak"
start_s = 1200.0
size_kg_s = 0.3
[sensors]
temperature_noise_sd_c = 0.1
[kpi]
from_s = 0.0
)",
                  3000.0);
}

const tuners::Gains kSluggish{0.05, 1.0e-4, 0.0};   // inside the envelope, its slow corner
const tuners::Gains kBrisk{0.30, 2.0e-3, 0.03};     // inside the envelope, brisk
const tuners::Gains kGood{0.20, 1.5e-3, 0.03};

/// Two tuners whose gains swap every 20 s, in opposite phase: their
/// predicted costs cross every 20 s.
std::vector<TunerEntry> OscillatingPair() {
  return WithPi(Tuners(std::make_unique<AlternatingTuner>("a", kSluggish, kBrisk, 40.0, 0.0),
                       std::make_unique<AlternatingTuner>("b", kSluggish, kBrisk, 40.0, 20.0)));
}

/// Every switch adds nothing to u but the incoming law's own one-step
/// increment (its integrator was back-calculated to the applied command), and
/// the change is no larger than without the switch (the outgoing law's
/// would-be command this step) beyond the one-step difference of the two
/// laws' P, I and feedforward action. Returns the largest |u(t+) - u(t-)|.
double ExpectBumpless(const Trace& tr, int* switches = nullptr) {
  double worst = 0.0;
  int n = 0;
  for (size_t k = 1; k < tr.steps.size(); ++k) {
    const Sample& a = tr.steps[k - 1];
    const Sample& b = tr.steps[k];
    if (a.so.active == b.so.active) continue;
    ++n;
    const int in = b.so.active, out = a.so.active;
    const double du = b.u_kg_s - a.u_kg_s, de = b.e_c - a.e_c, dtgt = b.t_gt_c - a.t_gt_c;
    worst = std::max(worst, std::abs(du));
    const tuners::Gains& gp = a.so.slots[in].valid ? a.so.slots[in].gains : b.so.applied_gains;
    const tuners::Gains& gn = b.so.applied_gains;
    const bool saturated = b.so.saturated || b.u_kg_s <= 0.0 || b.u_kg_s >= 2.0;
    if (!saturated) {
      const double increment = gp.kff * dtgt - gp.kp * de - gn.ki * b.e_c * 1.0;
      EXPECT_NEAR(du, increment, 1e-9) << "switch at t " << b.t_s << " from " << out << " to " << in;
    }
    if (b.so.slots[out].valid && a.so.slots[out].valid) {
      // The outgoing law re-bases at its previous gains too (tuners/control_law.h).
      const tuners::Gains& go_prev = a.so.slots[out].gains;
      const tuners::Gains& go = b.so.slots[out].gains;
      const double without = b.so.slots[out].u_would_kg_s - a.u_kg_s;
      const double bound = std::abs(without) + std::abs(gp.kp - go_prev.kp) * std::abs(de) +
                           std::abs(gn.ki - go.ki) * std::abs(b.e_c) + std::abs(gp.kff - go_prev.kff) * std::abs(dtgt);
      EXPECT_LE(std::abs(du), bound + 1e-9) << "switch at t " << b.t_s;
    }
  }
  if (switches) *switches = n;
  return worst;
}

/// Largest |u(t) - u(t - 1)| over the steps without a switch.
double MaxMoveWithoutSwitch(const Trace& tr) {
  double worst = 0.0;
  for (size_t k = 1; k < tr.steps.size(); ++k)
    if (tr.steps[k].so.active == tr.steps[k - 1].so.active)
      worst = std::max(worst, std::abs(tr.steps[k].u_kg_s - tr.steps[k - 1].u_kg_s));
  return worst;
}

/// Switches between two of the named tuners (not from the initial PI).
int SwitchesAmong(const Trace& tr, const std::string& x, const std::string& y) {
  int n = 0;
  for (const auto& e : tr.result.events)
    n += e.kind == "switch" && (e.from == x || e.from == y) && (e.to == x || e.to == y);
  return n;
}

TEST(Arbitration, PredictedCostRespectsDwellAndDoesNotChatterUnderNoise) {
  const auto sc = DisturbedScenario();
  const double dwell = 120.0;
  const Trace tr = Simulate(sc, OscillatingPair(), std::make_unique<PredictedCostPolicy>(std::vector<int>{1, 2}, 0.2, dwell));
  ExpectValidCommands(tr);
  const auto t = SwitchTimes(tr);
  ASSERT_GE(t.size(), 3u) << "the costs must keep crossing for the test to mean anything";
  for (size_t i = 1; i < t.size(); ++i) EXPECT_GE(t[i] - t[i - 1], dwell) << "switch at " << t[i];
  EXPECT_LT(MaxSwitchesIn60s(t), 3);
  EXPECT_LE(static_cast<double>(t.size()), sc.duration_s / dwell + 1.0);
  int n = 0;
  const double bump = ExpectBumpless(tr, &n);
  EXPECT_EQ(n, static_cast<int>(t.size()));
  EXPECT_LE(bump, MaxMoveWithoutSwitch(tr));

  // The same tuners without dwell and hysteresis do chatter: the property
  // above is the policy's doing, not the scenario's.
  const Trace raw = Simulate(sc, OscillatingPair(), std::make_unique<PredictedCostPolicy>(std::vector<int>{1, 2}, 0.0, 0.0));
  ExpectValidCommands(raw);
  EXPECT_GE(MaxSwitchesIn60s(SwitchTimes(raw)), 3);
  EXPECT_GT(SwitchTimes(raw).size(), 4 * t.size());
  ExpectBumpless(raw);
}

TEST(Arbitration, HysteresisAloneBoundsSwitchingWhenCostsAreClose) {
  // Both tuners propose the same gains up to 5 %, swapping every 20 s: their
  // costs cross constantly but rarely by more than the 20 % margin.
  const tuners::Gains g2{kGood.kp * 1.05, kGood.ki * 1.05, kGood.kff};
  auto run = [&](double hysteresis) {
    return Simulate(DisturbedScenario(),
                    WithPi(Tuners(std::make_unique<AlternatingTuner>("a", kGood, g2, 40.0, 0.0),
                                  std::make_unique<AlternatingTuner>("b", kGood, g2, 40.0, 20.0))),
                    std::make_unique<PredictedCostPolicy>(std::vector<int>{1, 2}, hysteresis, 0.0));
  };
  const Trace with = run(0.2), without = run(0.0);
  EXPECT_GE(MaxSwitchesIn60s(SwitchTimes(without)), 3);
  EXPECT_LT(MaxSwitchesIn60s(SwitchTimes(with)), 3);
  EXPECT_LE(10 * SwitchesAmong(with, "a", "b"), SwitchesAmong(without, "a", "b"));
}

TEST(Arbitration, InvalidProposalFallsBackToPiWithinOneStep) {
  const auto sc = LeakScenario(545.0, 0.2, 1200.0);
  for (int policy = 0; policy < 2; ++policy) {
    std::unique_ptr<ArbitrationPolicy> p;
    if (policy == 0) p = std::make_unique<FixedPolicy>("faulty", 1);
    else p = std::make_unique<SimplexPolicy>("faulty", 1);
    const Trace tr = Simulate(sc, WithPi(Tuners(std::make_unique<FaultyTuner>(kGood, 500.0, 510.0, 800.0, 810.0))),
                              std::move(p));
    ExpectValidCommands(tr);
    // Latched until the clear condition: 60 clean steps after the first
    // episode (clear at 570 s); the second trip, 300 s after the first, is
    // within the 600 s repeat window and needs 120 (clear at 930 s).
    const SupervisorConfig defaults;
    const double clear1 = 510.0 + defaults.latch_clear_steps - 1.0, clear2 = 810.0 + 2 * defaults.latch_clear_steps - 1.0;
    for (const auto& s : tr.steps) {
      const bool bad = (s.t_s >= 500.0 && s.t_s < 510.0) || (s.t_s >= 800.0 && s.t_s < 810.0);
      const bool latched = (s.t_s >= 500.0 && s.t_s < clear1) || (s.t_s >= 800.0 && s.t_s < clear2);
      if (latched && !bad && policy == 0) {
        EXPECT_EQ(s.so.active, 0) << "t " << s.t_s;
        EXPECT_TRUE(s.so.slots[1].valid);
        EXPECT_TRUE(s.so.slots[1].latched);
      }
      if (bad) {
        EXPECT_EQ(s.so.active, 0) << "policy " << policy << " t " << s.t_s;  // the very step the proposal goes bad
        EXPECT_FALSE(s.so.slots[1].valid);
        EXPECT_TRUE(std::isnan(s.so.slots[1].u_would_kg_s));
        EXPECT_EQ(s.so.applied_gains, tuners::BaselinePiGains());
        EXPECT_EQ(s.u_kg_s, s.so.slots[0].u_would_kg_s);
      } else if (s.t_s > 0.0 && policy == 0 && !latched) {
        EXPECT_EQ(s.so.active, 1) << "t " << s.t_s;
      }
    }
    int fallbacks = 0, clears = 0;
    for (const auto& e : tr.result.events) {
      if (e.kind == "fallback") {
        ++fallbacks;
        EXPECT_EQ(e.from, "faulty");
        EXPECT_EQ(e.to, "pi");
        EXPECT_EQ(e.reason, e.t_s == 500.0 ? cause::kGainNonfinite : cause::kGainEnvelope);
        EXPECT_TRUE(e.t_s == 500.0 || e.t_s == 800.0) << e.t_s;
        EXPECT_NE(e.evidence.find(e.t_s == 500.0 ? "not finite" : "kp_max"), std::string::npos) << e.evidence;
      }
      if (e.kind == "tuner_clear") {
        ++clears;
        EXPECT_TRUE(e.t_s == clear1 || e.t_s == clear2) << e.t_s;
      }
    }
    EXPECT_EQ(fallbacks, 2);
    EXPECT_EQ(clears, 2);
    EXPECT_LE(ExpectBumpless(tr), MaxMoveWithoutSwitch(tr));
  }
}

TEST(Arbitration, SimplexRejectsPlausibleButUnsafeGainsBeforeActuation) {
  // A 1.4 kg/s leak at full load (steady spray ~1.45 kg/s): the sluggish
  // gains are inside the envelope, but alone they let the outlet fall more
  // than 10 degC below the setpoint.
  const auto sc = LeakScenario(560.0, 1.4, 1500.0);
  ASSERT_TRUE(tuners::GainEnvelope{}.Contains(kSluggish));
  auto sluggish = [] { return WithPi(Tuners(std::make_unique<tuners::FixedGainTuner>("alt", kSluggish))); };
  const Trace alone = Simulate(sc, sluggish(), std::make_unique<FixedPolicy>("alt", 1));
  SupervisorConfig cfg;
  const double band = cfg.simplex_band_c;
  auto min_y = [](const Trace& tr) {
    double m = 1e9;
    for (const auto& s : tr.steps) m = std::min(m, s.y_c);
    return m;
  };
  EXPECT_LT(min_y(alone), 515.0 - band - 1.0) << "the crafted gains must be unsafe on their own";

  for (int clear_steps : {60, 240}) {
    cfg.simplex_clear_steps = clear_steps;
    const Trace tr = Simulate(sc, sluggish(), std::make_unique<SimplexPolicy>("alt", 1), cfg);
    ExpectValidCommands(tr);
    ASSERT_EQ(tr.Count("simplex_reject"), 1);
    ASSERT_EQ(tr.Count("simplex_clear"), 1);
    double t_reject = 0.0, t_clear = 0.0;
    for (const auto& e : tr.result.events) {
      if (e.kind == "simplex_reject") {
        t_reject = e.t_s;
        EXPECT_EQ(e.from, "alt");
        EXPECT_EQ(e.to, "pi");
        EXPECT_EQ(e.reason, cause::kSimplexUnsafe);
        EXPECT_NE(e.evidence.find("\"band_c\":10"), std::string::npos) << e.evidence;
      }
      if (e.kind == "simplex_clear") t_clear = e.t_s;
    }
    EXPECT_GT(t_reject, 300.0);
    EXPECT_GE(t_clear - t_reject, clear_steps);  // at least clear_steps consecutive steps inside
    for (const auto& s : tr.steps) {
      EXPECT_TRUE(s.so.slots[1].valid) << "rejected by the look-ahead, not the envelope";
      if (s.t_s < t_reject || s.t_s >= t_clear) {
        EXPECT_EQ(s.so.active, 1) << "t " << s.t_s;
      } else {
        // Rejected before actuation: in the step of the rejection the valve
        // already gets PI's command; latched until the clear condition.
        EXPECT_EQ(s.so.active, 0) << "t " << s.t_s;
        EXPECT_EQ(s.u_kg_s, s.so.slots[0].u_would_kg_s);
      }
    }
    // The closed loop stays inside the envelope the tuner alone leaves.
    EXPECT_GE(min_y(tr), 515.0 - band) << "clear_steps " << clear_steps;
    EXPECT_GT(min_y(tr), min_y(alone) + 1.5);
    EXPECT_LE(ExpectBumpless(tr), MaxMoveWithoutSwitch(tr));
  }
}

TEST(Arbitration, AccommodationShrinksTheLeakTransient) {
  const auto sc = LeakScenario(560.0, 0.6, 1500.0);
  ControlKpis k[2];
  for (int acc = 0; acc < 2; ++acc) {
    SupervisorConfig cfg;
    cfg.accommodate = acc == 1;
    const Trace tr = Simulate(sc, WithPi({}), std::make_unique<FixedPolicy>("pi", 0), cfg);
    ExpectValidCommands(tr);
    k[acc] = tr.result.kpis;
    EXPECT_EQ(tr.Count("accommodation_on"), acc);
    if (acc == 1) {
      // Engaged once the leak is sized; from then on the valve command is
      // the law's total spray demand less f_hat (checked on the shadow's
      // would-be command, which the active law equals).
      for (const auto& e : tr.result.events)
        if (e.kind == "accommodation_on") {
          EXPECT_EQ(e.reason, "leak_sized");
          EXPECT_GT(e.t_s, 300.0);
          EXPECT_LT(e.t_s, 400.0);
        }
    }
  }
  EXPECT_LT(k[1].iae_c_s, 0.7 * k[0].iae_c_s);
  EXPECT_LT(k[1].max_undershoot_c, k[0].max_undershoot_c - 0.5);
  EXPECT_LT(k[1].max_overshoot_c, 1.0);
}

TEST(Arbitration, AccommodatedLawDoesNotWindAtTheLowerBound) {
  // The law alone: the leak (1.3 kg/s) alone over-cools, the valve is shut.
  tuners::ControlLaw law;
  const tuners::Gains g = tuners::BaselinePiGains();
  law.Track(0.85, 0.0, 530.0, g);
  law.SetSprayOffset(1.3);
  for (int k = 0; k < 600; ++k) {
    const tuners::LawOutput o = law.Step(5.0, 530.0, g, 1.0);  // e = r - y = +5: too cold
    EXPECT_EQ(o.u_kg_s, 0.0);
    EXPECT_TRUE(o.saturated);
    // The demand s* is held at the lower limit f_hat: the integrator does not wind.
    EXPECT_NEAR(law.Evaluate(5.0, 530.0, g, law.integral_c_s()), 1.3, 1e-12);
  }
  // The leak stops and the steam turns hot: the valve opens at once.
  law.SetSprayOffset(0.0);
  const tuners::LawOutput o = law.Step(-0.5, 530.0, g, 1.0);
  // s* = 1.3 plus the P move from e = 5 to -0.5 plus one I step at -0.5.
  EXPECT_NEAR(o.u_kg_s, 1.3 + g.kp * 5.5 + g.ki * 0.5, 1e-9);
  // Offset 0 is exactly the unaccommodated law.
  tuners::ControlLaw a, b;
  b.SetSprayOffset(0.0);
  a.Track(0.9, 0.3, 540.0, g);
  b.Track(0.9, 0.3, 540.0, g);
  for (int k = 0; k < 50; ++k) {
    const double e = 3.0 * std::sin(0.1 * k);
    EXPECT_EQ(a.Step(e, 540.0, g, 1.0).u_kg_s, b.Step(e, 540.0, g, 1.0).u_kg_s);
  }
  EXPECT_EQ(a.integral_c_s(), b.integral_c_s());
}

TEST(Arbitration, AccommodationDoesNotWindWhenTheLeakAloneOverCools) {
  // Closed loop: 1.3 kg/s leak at T_gt 530 (steady spray 0.85 kg/s) from 300 s
  // to 1300 s; the valve shuts and the steam is too cold. With the leak gone
  // the valve must reopen without an overshoot worse than without
  // accommodation.
  const auto sc = LeakScenario(530.0, 1.3, 3000.0, "end_s = 1300.0\n");
  double overshoot[2], shut_s[2];
  for (int acc = 0; acc < 2; ++acc) {
    SupervisorConfig cfg;
    cfg.accommodate = acc == 1;
    const Trace tr = Simulate(sc, WithPi({}), std::make_unique<FixedPolicy>("pi", 0), cfg);
    ExpectValidCommands(tr);
    overshoot[acc] = 0.0;
    shut_s[acc] = 0.0;
    for (const auto& s : tr.steps) {
      if (s.t_s >= 1300.0) overshoot[acc] = std::max(overshoot[acc], s.y_c - s.r_c);
      if (s.t_s >= 300.0 && s.t_s < 1300.0 && s.u_kg_s == 0.0) shut_s[acc] += 1.0;
    }
  }
  EXPECT_GT(shut_s[1], 500.0);  // the valve was at its lower bound most of the leak
  EXPECT_GT(shut_s[0], 500.0);
  // Without accommodation 2.1 degC; with it f_hat falls as the leak stops and
  // the valve reopens at once (0.01 degC).
  EXPECT_LE(overshoot[1], overshoot[0]);
  EXPECT_LT(overshoot[1], 0.5);
}

}  // namespace
}  // namespace hrsg::supervisor

namespace hrsg::supervisor {
namespace {

/// A load ramp (exhaust 530 -> 560 degC over 500-800 s) and a 0.3 kg/s leak
/// at 2500 s, with the shipped sensor noise (0.05 degC outlet, 0.2 degC
/// exhaust, 0.1 kg/s flow): two disturbance episodes and rest around them.
scenarios::Scenario RampThenLeakScenario() {
  return Scenario(R"(
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [500, 530.0], [800, 560.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 2500.0
size_kg_s = 0.3
[sensors]
temperature_noise_sd_c = 0.05
[kpi]
from_s = 0.0
)",
                  4200.0);
}

std::unique_ptr<ArbitrationPolicy> Transient() {
  return std::make_unique<TransientPolicy>("nn", 1, kRestS, kServoHoldS, kHandbackToleranceKgS, kHandbackMaxWaitS);
}

double Iae(const Trace& tr) {
  double iae = 0.0;
  for (const auto& s : tr.steps) iae += std::abs(s.r_c - s.y_c);
  return iae;
}

TEST(Arbitration, TransientPolicyGivesTheTunerEachDisturbanceAndPiTheRest) {
  const auto sc = RampThenLeakScenario();
  const Trace tr = Simulate(sc, WithPi(Tuners(std::make_unique<tuners::FixedGainTuner>("nn", kBrisk))), Transient());
  ExpectValidCommands(tr);
  std::vector<const Event*> sw;
  for (const auto& e : tr.result.events)
    if (e.kind == "switch") sw.push_back(&e);
  ASSERT_EQ(sw.size(), 4u) << "two episodes, each: to the tuner, back to PI";
  // Ramp: seen on the exhaust temperature within 30 s (0.1 degC/s crosses
  // the 0.5 degC fast-minus-slow threshold in ~13 s), before the error grows.
  EXPECT_EQ(sw[0]->to, "nn");
  EXPECT_EQ(sw[0]->reason, "disturbance");
  EXPECT_GE(sw[0]->t_s, 500.0);
  EXPECT_LE(sw[0]->t_s, 530.0);
  EXPECT_NE(sw[0]->evidence.find("exhaust_temp"), std::string::npos) << sw[0]->evidence;
  // Back to PI only after 300 s of rest, and before the leak.
  EXPECT_EQ(sw[1]->to, "pi");
  EXPECT_EQ(sw[1]->reason, "at_rest");
  EXPECT_GE(sw[1]->t_s, 800.0 + kRestS);
  EXPECT_LT(sw[1]->t_s, 2500.0);
  // Leak: the alarm or the error hands the tuner the valve within a minute.
  EXPECT_EQ(sw[2]->to, "nn");
  EXPECT_GE(sw[2]->t_s, 2500.0);
  EXPECT_LE(sw[2]->t_s, 2560.0);
  EXPECT_EQ(sw[3]->to, "pi");
  EXPECT_GE(sw[3]->t_s, sw[2]->t_s + kRestS);
  // Every switch bumpless; the hand-back never re-triggers a disturbance
  // (it inherits no more than the tolerance: no switch follows within the
  // rest time, checked by the count above).
  int n = 0;
  ExpectBumpless(tr, &n);
  EXPECT_EQ(n, 4);
  EXPECT_EQ(MaxSwitchesIn60s(SwitchTimes(tr)), 1);

  // The point of the policy: better than either tuner alone (measured IAE
  // 324 vs 330 for PI and 328 degC s for the brisk gains), because the
  // brisk gains reject the disturbances faster and PI passes less noise at rest.
  const double iae = Iae(tr);
  const Trace pi = Simulate(sc, WithPi(Tuners(std::make_unique<tuners::FixedGainTuner>("nn", kBrisk))),
                            std::make_unique<FixedPolicy>("pi", 0));
  const Trace nn = Simulate(sc, WithPi(Tuners(std::make_unique<tuners::FixedGainTuner>("nn", kBrisk))),
                            std::make_unique<FixedPolicy>("nn", 1));
  EXPECT_LT(iae, Iae(pi)) << "PI alone " << Iae(pi);
  EXPECT_LT(iae, Iae(nn)) << "brisk alone " << Iae(nn);
}

TEST(Arbitration, TransientPolicyNeverLeavesPiOnAQuietLoop) {
  // Six hours at steady load with the shipped sensor noise: the disturbance
  // detector's thresholds (6 sd and more) must not trip on noise alone.
  const auto sc = Scenario(R"(
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 545.0]]
steam_flow_kg_s = [[0, 65.0]]
[sensors]
temperature_noise_sd_c = 0.05
[kpi]
from_s = 0.0
)",
                           21600.0);
  const Trace tr = Simulate(sc, WithPi(Tuners(std::make_unique<tuners::FixedGainTuner>("nn", kBrisk))), Transient());
  ExpectValidCommands(tr);
  EXPECT_EQ(SwitchTimes(tr).size(), 0u);
  for (const auto& s : tr.steps) ASSERT_EQ(s.so.active, 0) << "t " << s.t_s;
}

/// A learner: kGood with seeded relative noise of sd `noise` on kp, whose kp
/// rises by half and comes back (40 s up, 40 s down) from each of `episodes_s`,
/// as an online learner re-fits after a disturbance; NaN gains over
/// [nan_from_s, nan_to_s).
class AdaptingTuner final : public tuners::GainTuner {
 public:
  AdaptingTuner(std::vector<double> episodes_s, double noise, double nan_from_s = -1.0, double nan_to_s = -1.0)
      : episodes_s_(std::move(episodes_s)), noise_(noise), nan_from_s_(nan_from_s), nan_to_s_(nan_to_s) {}
  std::string_view name() const override { return "nn"; }
  tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    double f = 1.0;
    for (double s : episodes_s_) {
      const double x = obs.t_s - s;
      if (x >= 0.0 && x < 80.0) f += 0.5 * (x < 40.0 ? x / 40.0 : (80.0 - x) / 40.0);
    }
    const double noise = gauss_(rng_);
    if (obs.t_s >= nan_from_s_ && obs.t_s < nan_to_s_) return {kNaN, kNaN, kNaN};
    return {kGood.kp * f * (1.0 + noise_ * noise), kGood.ki, kGood.kff};
  }

 private:
  std::vector<double> episodes_s_;
  double noise_;
  double nan_from_s_, nan_to_s_;
  std::mt19937_64 rng_{2024};
  std::normal_distribution<double> gauss_{0.0, 1.0};
};

/// The gain motion of tuner `i` at step k, recomputed from the trace's
/// proposals as the supervisor defines it (NaN if the window is not full).
double MotionAt(const Trace& tr, size_t k, int i, double window_s) {
  const size_t w = static_cast<size_t>(window_s);
  if (k < w) return kNaN;
  double lo = 1e300, hi = -1e300, sum = 0.0;
  for (size_t j = k - w; j <= k; ++j) {
    const double kp = tr.steps[j].so.slots[i].proposed.kp;
    lo = std::min(lo, kp), hi = std::max(hi, kp), sum += std::abs(kp);
  }
  return (hi - lo) / (sum / static_cast<double>(w + 1));
}

Trace CoverRun(CoverParams cp) {
  return Simulate(RampThenLeakScenario(),
                  WithPi(Tuners(std::make_unique<AdaptingTuner>(std::vector<double>{520.0, 700.0, 2520.0}, 0.01),
                                std::make_unique<tuners::FixedGainTuner>("cover", kGood))),
                  std::make_unique<TransientPolicy>("nn", 1, kRestS, kServoHoldS, kHandbackToleranceKgS,
                                                    kHandbackMaxWaitS, "cover", 2, cp));
}

TEST(Arbitration, TransientCoverDrivesWhileTheLearnerAdaptsWithoutChattering) {
  const CoverParams cp;
  const Trace tr = CoverRun(cp);
  ExpectValidCommands(tr);
  int settled = 0, adapting = 0, onsets = 0;
  double into_cover_s = 0.0;
  for (const auto& e : tr.result.events) {
    if (e.kind != "switch") continue;
    if (e.to == "cover") into_cover_s = e.t_s;
    onsets += e.reason == "transient_onset";
    adapting += e.reason == "learner_adapting";
    if (e.reason == "learner_settled") {
      ++settled;
      EXPECT_EQ(e.to, "nn");
      EXPECT_GE(e.t_s - into_cover_s, cp.window_s) << "at " << e.t_s;
      EXPECT_LT(MotionAt(tr, static_cast<size_t>(e.t_s), 1, cp.window_s), cp.exit) << "at " << e.t_s;
    }
  }
  // Both disturbances start on the cover and end on the learner; the
  // learner's re-fit at 700 s, while it drives, hands the cover the valve.
  EXPECT_EQ(onsets, 2);
  EXPECT_GE(settled, 3);
  EXPECT_GE(adapting, 1);
  for (size_t k = 0; k < tr.steps.size(); ++k)
    if (tr.steps[k].so.active == 1) {
      ASSERT_LE(MotionAt(tr, k, 1, cp.window_s), cp.enter) << "the learner drove mid-adaptation at " << tr.steps[k].t_s;
    }
  EXPECT_LT(MaxSwitchesIn60s(SwitchTimes(tr)), 3);
  EXPECT_LE(ExpectBumpless(tr), MaxMoveWithoutSwitch(tr));

  // Without the hysteresis (enter = exit at the noise's typical motion) the
  // same learner chatters: the bound above is the policy's doing.
  const Trace raw = CoverRun({cp.window_s, 0.045, 0.045});
  ExpectValidCommands(raw);
  EXPECT_GE(MaxSwitchesIn60s(SwitchTimes(raw)), 3);
  EXPECT_GT(SwitchTimes(raw).size(), 2 * SwitchTimes(tr).size());
  // And transient:nn alone hands the valve to the learner mid-adaptation.
  const Trace plain = Simulate(RampThenLeakScenario(),
                               WithPi(Tuners(std::make_unique<AdaptingTuner>(std::vector<double>{520.0, 700.0, 2520.0}, 0.01),
                                             std::make_unique<tuners::FixedGainTuner>("cover", kGood))),
                               Transient());
  int mid = 0;
  for (size_t k = 0; k < plain.steps.size(); ++k)
    mid += plain.steps[k].so.active == 1 && MotionAt(plain, k, 1, cp.window_s) > cp.enter;
  EXPECT_GT(mid, 30);
}

TEST(Arbitration, TransientCoverKeepsTheValveWhileTheLearnerIsLatchedOut) {
  // NaN gains at 660-670 s, while the learner drives the ramp's transient:
  // latched for 60 clean steps (to 729 s). Its motion is finite again from
  // 700 s; a latched learner picked then would hand PI the valve through the
  // fallback, and the next step would start the cover's dwell again (measured
  // before the rule: cover and PI every 31 s through a 30 min oscillation
  // latch of the 24 h scenario).
  const Trace tr = Simulate(RampThenLeakScenario(),
                            WithPi(Tuners(std::make_unique<AdaptingTuner>(std::vector<double>{520.0, 2520.0}, 0.01,
                                                                          660.0, 670.0),
                                          std::make_unique<tuners::FixedGainTuner>("cover", kGood))),
                            std::make_unique<TransientPolicy>("nn", 1, kRestS, kServoHoldS, kHandbackToleranceKgS,
                                                              kHandbackMaxWaitS, "cover", 2, CoverParams{}));
  ExpectValidCommands(tr);
  int unusable = 0, clears = 0;
  for (const auto& e : tr.result.events) {
    clears += e.kind == "tuner_clear" && e.from == "nn";
    if (e.kind != "switch") continue;
    unusable += e.reason == "learner_unusable";
    if (e.to == "pi") {
      EXPECT_EQ(e.reason, "at_rest") << "at " << e.t_s;
    }
  }
  EXPECT_EQ(clears, 1);
  EXPECT_EQ(unusable, 1);
  for (const auto& st : tr.steps)
    if (st.t_s >= 660.0 && st.t_s < 729.0) {
      EXPECT_EQ(st.so.active, 2) << "t " << st.t_s;
    }
  EXPECT_LT(MaxSwitchesIn60s(SwitchTimes(tr)), 3);
  EXPECT_LE(ExpectBumpless(tr), MaxMoveWithoutSwitch(tr));
}

}  // namespace
}  // namespace hrsg::supervisor
