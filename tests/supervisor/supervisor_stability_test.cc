// The supervisor's stability check and loop monitor across the operating
// envelope (docs/supervisor.md, "Stability check" and "Loop monitor"): the
// shipped lags and margin accept the SIMC baseline and bar the learners'
// part-load gains at every truth-plant operating point from 30 to 70 kg/s;
// the model's margins agree with the truth plant's closed loop; a barred
// proposal falls back with its margins and returns after the dwell; an
// injected limit-cycling learner is handed to PI within a stated time; two
// oscillating learners are not alternated between.

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "plant/model_file.h"
#include "plant/sensors.h"
#include "plant/truth_plant.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/loop_stability.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"

namespace hrsg::supervisor {
namespace {

plant::ReducedModelParams Calibrated() {
  return plant::LoadReducedModelParams(std::string(HRSG_SOURCE_DIR) + "/data/reduced_model_calibrated.toml");
}

/// The truth plant at steady state (outlet 515 degC) at a steam flow and
/// exhaust temperature; nullopt where the valve cannot hold it there.
struct Steady {
  plant::PlantOutputs out;
  double u_kg_s{0.0};
};
std::optional<Steady> TruthSteady(double ms_kg_s, double t_gt_c) {
  plant::TruthPlant p;
  plant::ExogenousInputs in;
  in.steam_flow_kg_s = ms_kg_s;
  in.t_gt_c = t_gt_c;
  Steady s;
  s.u_kg_s = p.InitializeSteady(0.0, in, 515.0);
  s.out = p.Outputs();
  if (!(std::abs(s.out.y_c - 515.0) < 0.01) || s.u_kg_s <= 0.05 || s.u_kg_s >= 1.95) return std::nullopt;
  return s;
}

tuners::LoopOperatingPoint PointOf(const Steady& s) {
  return {s.out.y_c, s.out.x2_c, s.out.t_in_c, s.out.t_gt_c, s.out.steam_flow_kg_s, s.u_kg_s + s.out.leak_kg_s};
}

/// The measurements of a steady point, noise-free, on the setpoint.
tuners::Observation ObservationAt(const Steady& s) {
  tuners::Observation o;
  o.dt_s = 1.0;
  o.r_c = 515.0;
  o.y_c = s.out.y_c;
  o.e_c = o.r_c - o.y_c;
  o.x2_c = s.out.x2_c;
  o.t_in_c = s.out.t_in_c;
  o.t_gt_c = s.out.t_gt_c;
  o.steam_flow_kg_s = s.out.steam_flow_kg_s;
  o.u_applied_kg_s = s.u_kg_s;
  return o;
}

/// The analyzer exactly as the supervisor builds it (shipped config).
tuners::LoopAnalyzer ShippedAnalyzer() {
  const SupervisorConfig c;
  return tuners::LoopAnalyzer(Calibrated(), c.stability_lags);
}

constexpr tuners::Gains kCorner{0.5, 3.0e-3, 0.0};     // the PINN's envelope corner
constexpr tuners::Gains kLstm30{0.329, 2.40e-3, 0.0};  // the shipped LSTM's proposal at 30 kg/s

TEST(StabilityCheck, ShippedMarginAcceptsSimcAndBarsTheLearnersPartLoadGainsAcrossTheEnvelope) {
  const double required = SupervisorConfig{}.stability_gain_margin;
  tuners::LoopAnalyzer a = ShippedAnalyzer();
  int points = 0;
  for (double ms = 30.0; ms <= 70.0; ms += 5.0)
    for (double tgt : {520.0, 530.0, 545.0, 560.0}) {
      const auto s = TruthSteady(ms, tgt);
      if (!s) continue;
      ++points;
      ASSERT_TRUE(a.SetOperatingPoint(PointOf(*s), 1.0));
      const double gm = a.GainMargin(tuners::BaselinePiGains());
      EXPECT_GE(gm, required) << ms << " kg/s, " << tgt << " degC";
      EXPECT_TRUE(a.MeetsMargin(tuners::BaselinePiGains(), required));
      // The PINN's corner lacks the margin everywhere on the truth plant
      // (its true margin is 1.08 at 65 kg/s, 0.57 at 30).
      EXPECT_FALSE(a.MeetsMargin(kCorner, required)) << ms << " kg/s, " << tgt << " degC";
      if (ms <= 35.0) {
        // Below 35 kg/s the corner and the LSTM's gains are unstable outright.
        EXPECT_LT(a.GainMargin(kCorner), 1.0) << ms;
        EXPECT_LT(a.GainMargin(kLstm30), 1.0) << ms;
      }
    }
  EXPECT_GE(points, 25);  // of 36: the valve cannot hold 515 degC at every corner
}

// The truth plant's closed loop (noise-free sensors) under the law with the
// gains scaled by k, after a 0.3 degC setpoint step: true if the error's
// peak-to-peak over the last 1500 s of 8000 s is under 10 % of the step.
bool TruthSettles(double ms_kg_s, const tuners::Gains& g, double k) {
  const int n = 8000;
  scenarios::Scenario sc = test_support::SetpointStepScenario(n, 515.0, 515.3, 545.0, ms_kg_s);
  test_support::MakeNoiseFree(sc);
  plant::TruthPlant p;
  double lo = 1e9, hi = -1e9;
  try {
    for (const auto& r : test_support::RunClosedLoop(sc, {.plant = &p, .fixed = tuners::Gains{k * g.kp, k * g.ki, g.kff}}))
      if (r.k >= n - 1500) lo = std::min(lo, r.obs.e_c), hi = std::max(hi, r.obs.e_c);
  } catch (const std::runtime_error&) {
    return false;  // the plant failed: not settled
  }
  return hi - lo < 0.03;
}

TEST(StabilityCheck, ModelMarginsAgreeWithTheTruthPlantsClosedLoop) {
  // The check's margin is the model's (calibrated reduced model plus the
  // identified lags); against the truth plant it is within -15 %..+12 %
  // (docs/supervisor.md). So the truth loop settles at 0.8 x the model's
  // margin and does not at 1.25 x, at part, mid and full load, for the
  // baseline's and the PINN corner's gain directions.
  tuners::LoopAnalyzer a = ShippedAnalyzer();
  for (double ms : {30.0, 45.0, 65.0})
    for (const tuners::Gains& g : {tuners::BaselinePiGains(), kCorner}) {
      const auto s = TruthSteady(ms, 545.0);
      ASSERT_TRUE(s);
      ASSERT_TRUE(a.SetOperatingPoint(PointOf(*s), 1.0));
      const double gm = a.GainMargin(g);
      EXPECT_TRUE(TruthSettles(ms, g, 0.8 * gm)) << ms << " kg/s, kp " << g.kp << ", model GM " << gm;
      EXPECT_FALSE(TruthSettles(ms, g, 1.25 * gm)) << ms << " kg/s, kp " << g.kp << ", model GM " << gm;
    }
}

/// A tuner whose gains the test sets (shared, so it can change them mid-run).
class SettableTuner final : public tuners::GainTuner {
 public:
  SettableTuner(std::string name, std::function<tuners::Gains(const tuners::Observation&)> f)
      : name_(std::move(name)), f_(std::move(f)) {}
  std::string_view name() const override { return name_; }
  tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& o) override { return f_(o); }

 private:
  std::string name_;
  std::function<tuners::Gains(const tuners::Observation&)> f_;
};

/// Picks tuner `pick(t)` (an arbitrating policy: the check and the monitor apply).
class PickPolicy final : public ArbitrationPolicy {
 public:
  explicit PickPolicy(std::function<int(double)> pick) : pick_(std::move(pick)) {}
  std::string name() const override { return "test:pick"; }
  Decision Decide(const Scoreboard& b, const estimators::LeakEstimate&, const SupervisorState&) const override {
    return {pick_(b.t_s), "policy", "test"};
  }

 private:
  std::function<int(double)> pick_;
};

std::vector<TunerEntry> PiPlus(std::vector<std::unique_ptr<tuners::GainTuner>> others) {
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  for (auto& t : others) v.push_back({std::move(t), tuners::GainEnvelope{}});
  return v;
}

std::vector<const Event*> Kind(const std::vector<Event>& ev, const std::string& kind) {
  std::vector<const Event*> v;
  for (const auto& e : ev)
    if (e.kind == kind) v.push_back(&e);
  return v;
}

TEST(StabilityCheck, ABarredProposalFallsBackWithItsMarginsAndReturnsAfterTheDwell) {
  const auto s = TruthSteady(30.0, 530.0);
  ASSERT_TRUE(s);
  tuners::Gains proposal = kCorner;
  std::vector<std::unique_ptr<tuners::GainTuner>> others;
  others.push_back(std::make_unique<SettableTuner>("pinn", [&](const tuners::Observation&) { return proposal; }));
  SupervisorConfig cfg;
  cfg.model = Calibrated();
  Supervisor sup(PiPlus(std::move(others)), std::make_unique<PickPolicy>([](double) { return 1; }), {}, cfg);
  tuners::Observation o = ObservationAt(*s);
  sup.Initialize(o, s->u_kg_s);
  std::vector<Event> events;
  std::vector<int> active;
  const double half = 0.5;  // half the SIMC gains: margin ~3 at 30 kg/s
  for (int k = 0; k < 400; ++k) {
    o.t_s = k;
    if (k == 100) proposal = {half * tuners::BaselinePiGains().kp, half * tuners::BaselinePiGains().ki, 0.02};
    const StepOutput out = sup.Step(o, {}, events);
    o.u_applied_kg_s = out.u_kg_s;
    active.push_back(out.active);
    ASSERT_TRUE(std::isfinite(out.u_kg_s) && out.u_kg_s >= 0.0 && out.u_kg_s <= 2.0);
  }
  // Barred from the first step, with its margins and the operating point.
  const auto rejects = Kind(events, "stability_reject");
  ASSERT_EQ(rejects.size(), 1u);
  EXPECT_EQ(rejects[0]->t_s, 0.0);
  EXPECT_EQ(rejects[0]->from, "pinn");
  EXPECT_EQ(rejects[0]->reason, cause::kStability);
  const auto ev = nlohmann::json::parse(rejects[0]->evidence);
  EXPECT_LT(ev.at("gain_margin").get<double>(), 1.0);  // unstable outright at 30 kg/s
  EXPECT_EQ(ev.at("required").get<double>(), 1.3);
  EXPECT_GT(ev.at("spectral_radius").get<double>(), 1.0);
  EXPECT_NEAR(ev.at("operating_point").at("steam_flow_kg_s").get<double>(), 30.0, 1e-9);
  EXPECT_EQ(ev.at("gains").at("kp").get<double>(), 0.5);
  const auto fallbacks = Kind(events, "fallback");
  ASSERT_EQ(fallbacks.size(), 1u);
  EXPECT_EQ(fallbacks[0]->reason, cause::kStability);
  for (int k = 0; k < 100; ++k) ASSERT_EQ(active[k], 0) << k;
  // Passing from step 100: readmitted after exactly the 60 s dwell (the
  // 60th passing step, before the policy decides), and it drives from then.
  const auto clears = Kind(events, "stability_clear");
  ASSERT_EQ(clears.size(), 1u);
  EXPECT_EQ(clears[0]->t_s, 159.0);
  for (int k = 100; k < 159; ++k) ASSERT_EQ(active[k], 0) << k;
  for (int k = 159; k < 400; ++k) ASSERT_EQ(active[k], 1) << k;
  EXPECT_FALSE(sup.stability_blocked(1));
}

TEST(StabilityCheck, AFixedPolicyIsTheTunerAsItIsAndTheCheckCanBeSwitchedOff) {
  const auto s = TruthSteady(30.0, 530.0);
  ASSERT_TRUE(s);
  auto run = [&](std::unique_ptr<ArbitrationPolicy> policy, bool check) {
    std::vector<std::unique_ptr<tuners::GainTuner>> others;
    others.push_back(std::make_unique<tuners::FixedGainTuner>("pinn", kCorner));
    SupervisorConfig cfg;
    cfg.model = Calibrated();
    cfg.stability_check = check;
    Supervisor sup(PiPlus(std::move(others)), std::move(policy), {}, cfg);
    const tuners::Observation o = ObservationAt(*s);
    sup.Initialize(o, s->u_kg_s);
    std::vector<Event> events;
    const int a = sup.Step(o, {}, events).active;
    return std::make_pair(a, Kind(events, "stability_reject").size());
  };
  EXPECT_EQ(run(std::make_unique<FixedPolicy>("pinn", 1), true), std::make_pair(1, size_t{0}));
  EXPECT_EQ(run(std::make_unique<PickPolicy>([](double) { return 1; }), false), std::make_pair(1, size_t{0}));
  EXPECT_EQ(run(std::make_unique<PickPolicy>([](double) { return 1; }), true), std::make_pair(0, size_t{1}));
  SupervisorConfig bad;
  bad.stability_gain_margin = 0.9;
  EXPECT_NE(bad.Validate().find("stability_gain_margin"), std::string::npos);
  bad = {};
  bad.stability_lags.transport_lags = 2;
  bad.stability_lags.transport_tau_s = 0.0;
  EXPECT_NE(bad.Validate().find("stability_lags.transport_tau_s"), std::string::npos);
}

// ---------------------------------------------------------------- loop monitor, closed loop

struct ClosedLoop {
  std::vector<int> active;
  std::vector<double> u;
  std::vector<Event> events;
};

/// The truth plant at `ms_kg_s` steam flow and exhaust 545 degC (noise
/// 0.05 degC), closed by the supervisor for `n` steps.
ClosedLoop RunTruth(Supervisor& sup, double ms_kg_s, int n) {
  plant::TruthPlant p;
  plant::ExogenousInputs in;
  in.steam_flow_kg_s = ms_kg_s;
  in.t_gt_c = 545.0;
  const double u0 = p.InitializeSteady(0.0, in, 515.0);
  plant::SensorParams sp;
  plant::SensorSuite sensors(sp, 7);
  sensors.Initialize(p.Outputs());
  ClosedLoop r;
  double u = u0;
  for (int k = 0; k < n; ++k) {
    const plant::Measurements m = sensors.Sample(p.Outputs(), 1.0);
    tuners::Observation o;
    o.t_s = k;
    o.dt_s = 1.0;
    o.r_c = 515.0;
    o.y_c = m.y_c;
    o.e_c = o.r_c - m.y_c;
    o.x2_c = m.x2_c;
    o.t_in_c = m.t_in_c;
    o.t_gt_c = m.t_gt_c;
    o.steam_flow_kg_s = m.steam_flow_kg_s;
    o.u_applied_kg_s = u;
    if (k == 0) sup.Initialize(o, u0);
    const StepOutput out = sup.Step(o, {}, r.events);
    u = out.u_kg_s;
    EXPECT_TRUE(std::isfinite(u) && u >= 0.0 && u <= 2.0) << k;
    r.active.push_back(out.active);
    r.u.push_back(u);
    EXPECT_TRUE(p.Advance(u, in, 1.0).ok());
  }
  return r;
}

/// A check whose model is wrong: the paper's two-state model without the
/// identified transport lags over-states the margin 2.2-3.5x (tuners/
/// loop_stability.h), so at 45 kg/s it passes the PINN's corner (model
/// margin 2.25) although the truth plant's loop with it limit-cycles (true
/// margin 0.82). Every gain change is bumpless, so a tuner cannot force an
/// oscillation through its gains: the loop monitor's case is a loop the
/// check misjudged.
SupervisorConfig WrongModelCheck() {
  SupervisorConfig cfg;
  cfg.model = Calibrated();
  cfg.stability_lags.transport_lags = 0;
  return cfg;
}

TEST(LoopMonitor, AnInjectedLimitCyclingLearnerIsHandedToPiWithin1200Seconds) {
  // 45 kg/s: the monitor's period is 100 s x 65/45 = 144 s, its window
  // 6 x 144 = 867 s.
  std::vector<std::unique_ptr<tuners::GainTuner>> others;
  others.push_back(std::make_unique<tuners::FixedGainTuner>("pinn", kCorner));
  Supervisor sup(PiPlus(std::move(others)), std::make_unique<PickPolicy>([](double) { return 1; }), {},
                 WrongModelCheck());
  const ClosedLoop r = RunTruth(sup, 45.0, 3000);
  EXPECT_TRUE(Kind(r.events, "stability_reject").empty());  // the wrong model passes it
  std::vector<const Event*> latches;
  for (const Event* e : Kind(r.events, "tuner_latch"))
    if (e->reason == cause::kOscillation) latches.push_back(e);
  // (Back after the 30 min hold, it trips again: a learner the check
  // misjudges keeps being caught, docs/supervisor.md.)
  ASSERT_GE(latches.size(), 1u);
  // Within 1200 s of the start (measured: 525 s; the limit cycle builds up
  // from the noise), and
  // PI from that step for the hold (1800 steps).
  const int t = static_cast<int>(latches[0]->t_s);
  RecordProperty("latched_at_s", t);
  EXPECT_LE(t, 1200);
  for (int k = 0; k < t; ++k) ASSERT_EQ(r.active[k], 1) << k;
  for (int k = t; k < std::min(3000, t + 1800); ++k) ASSERT_EQ(r.active[k], 0) << k;
  const auto ev = nlohmann::json::parse(latches[0]->evidence);
  EXPECT_NEAR(ev.at("period_s").get<double>(), 100.0 * 65.0 / 45.0, 2.0);  // flow measured with noise
  EXPECT_EQ(ev.at("drove").get<std::string>(), "pinn");
}

TEST(LoopMonitor, AnUnstableLearnerWithTheCheckOffIsLatchedAndWithItNeverDrives) {
  // The PINN's corner at 30 kg/s: a limit cycle on the truth plant.
  auto run = [](bool check) {
    std::vector<std::unique_ptr<tuners::GainTuner>> others;
    others.push_back(std::make_unique<tuners::FixedGainTuner>("pinn", kCorner));
    SupervisorConfig cfg;
    cfg.model = Calibrated();
    cfg.stability_check = check;
    Supervisor sup(PiPlus(std::move(others)), std::make_unique<PickPolicy>([](double) { return 1; }), {}, cfg);
    return RunTruth(sup, 30.0, 3000);
  };
  const ClosedLoop off = run(false);
  int t_latch = -1;
  for (const Event* e : Kind(off.events, "tuner_latch"))
    if (t_latch < 0 && (e->reason == cause::kOscillation || e->reason == cause::kSaturation))
      t_latch = static_cast<int>(e->t_s);
  ASSERT_GE(t_latch, 0) << "the limit cycle was never latched";
  RecordProperty("latched_at_s", t_latch);
  EXPECT_LE(t_latch, 1200);  // measured: 603 s
  for (int k = t_latch; k < std::min(3000, t_latch + 1800); ++k) ASSERT_EQ(off.active[k], 0) << k;
  const ClosedLoop on = run(true);
  for (int a : on.active) ASSERT_EQ(a, 0);
}

TEST(LoopMonitor, TwoOscillatingLearnersAreNotAlternatedBetween) {
  // A policy that hands the valve from one learner to the other every 150 s
  // (as transient:pinn+lstm did at 30 kg/s between two learners that both
  // oscillated): each drives less than six half-waves, so a monitor that
  // restarted at every switch never tripped. Watched as one loop, both are
  // latched at one step and PI drives for the whole hold.
  std::vector<std::unique_ptr<tuners::GainTuner>> others;
  others.push_back(std::make_unique<tuners::FixedGainTuner>("pinn", kCorner));
  others.push_back(std::make_unique<tuners::FixedGainTuner>("lstm", kCorner));
  auto alternate = [](double t) { return 1 + static_cast<int>(t / 150.0) % 2; };
  Supervisor sup(PiPlus(std::move(others)), std::make_unique<PickPolicy>(alternate), {}, WrongModelCheck());
  const ClosedLoop r = RunTruth(sup, 45.0, 3000);
  std::vector<const Event*> latches;
  for (const Event* e : Kind(r.events, "tuner_latch"))
    if (e->reason == cause::kOscillation) latches.push_back(e);
  ASSERT_GE(latches.size(), 2u);
  EXPECT_EQ(latches[0]->t_s, latches[1]->t_s);
  EXPECT_EQ(nlohmann::json::parse(latches[0]->evidence).at("drove").get<std::string>(), "pinn,lstm");
  const int t = static_cast<int>(latches[0]->t_s);
  RecordProperty("latched_at_s", t);
  EXPECT_LE(t, 1200);
  const int end = std::min(3000, t + 1800);
  int switches_in_hold = 0;
  for (int k = t + 1; k < end; ++k) switches_in_hold += r.active[k] != r.active[k - 1];
  EXPECT_EQ(switches_in_hold, 0);
  for (int k = t; k < end; ++k) ASSERT_EQ(r.active[k], 0) << k;
}

TEST(LoopMonitor, AValveAtALimitForHalfTheWindowUnderALearnerLatchesIt) {
  // Made-up observations (the stability check off): the outlet held 5 degC
  // below the setpoint drives the learner's law onto the valve's lower limit
  // within a few steps and keeps it there (no zero crossing: no
  // oscillation). Latched once the 600 s window is full; with the outlet on
  // the setpoint the valve stays mid-range and nothing is latched.
  auto run = [](double e_c) {
    std::vector<std::unique_ptr<tuners::GainTuner>> others;
    others.push_back(std::make_unique<tuners::FixedGainTuner>("pinn", tuners::BaselinePiGains()));
    SupervisorConfig cfg;
    cfg.stability_check = false;
    Supervisor sup(PiPlus(std::move(others)), std::make_unique<PickPolicy>([](double) { return 1; }), {}, cfg);
    std::vector<Event> events;
    tuners::Observation o;
    o.r_c = 515.0;
    o.e_c = e_c;
    o.y_c = o.r_c - e_c;
    o.x2_c = 480.0;
    o.t_in_c = 495.0;
    sup.Initialize(o, 1.0);
    double u = 1.0;
    for (int k = 0; k < 1500; ++k) {
      o.t_s = k;
      o.u_applied_kg_s = u;
      u = sup.Step(o, {}, events).u_kg_s;
    }
    std::vector<Event> latches;
    for (const auto& e : events)
      if (e.kind == "tuner_latch" && e.reason == cause::kSaturation) latches.push_back(e);
    return latches;
  };
  const auto low = run(5.0);
  ASSERT_EQ(low.size(), 1u);  // then PI drives for the 1800-step hold
  // The law reaches the limit after ~160 steps (its integral takes Ki x 5 x
  // 1 s = 0.0063 kg/s off per step): the first full window is 600 s, with
  // 440 of its steps at the limit.
  EXPECT_EQ(low[0].t_s, 600.0);
  const auto ev = nlohmann::json::parse(low[0].evidence);
  EXPECT_GE(ev.at("share_at_limit").get<double>(), 0.5);
  EXPECT_LE(ev.at("share_at_limit").get<double>(), 0.8);
  EXPECT_EQ(ev.at("u_kg_s").get<double>(), 0.0);
  EXPECT_TRUE(run(0.0).empty());
}

}  // namespace
}  // namespace hrsg::supervisor
