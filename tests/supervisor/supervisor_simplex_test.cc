// T16 and T18 (docs/reliability.md):
//   T16 the Simplex look-ahead with the worst-case leak rejects, every time
//       and before actuation, gains that pass the envelope but whose
//       prediction leaves the envelope ([r - band, min(r + band, T_max)] for
//       the outlet, T_sat + margin for the desuperheater outlet), with the
//       leak at f_hat + 2 sd (or f_max with no estimate); accepted candidates
//       whose worst-case prediction violates the envelope: 0; some are safe
//       at f_hat alone and rejected only by the worst case.
//   T18 a tuner whose predicted cost oscillates around the switch threshold
//       under sensor noise, for an hour on the reduced plant: switches per
//       hour bounded by the dwell time; no episode of >= 3 switches in 60 s
//       (ISA-18.2 chattering); the same tuners without dwell and hysteresis
//       do chatter (the test can fail).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "plant/reduced_model.h"
#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "supervisor/policy.h"
#include "supervisor/predictor.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/control_law.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {
namespace {

std::vector<TunerEntry> PiAnd(std::unique_ptr<tuners::GainTuner> t) {
  std::vector<TunerEntry> v;
  v.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  v.push_back({std::move(t), tuners::GainEnvelope{}});
  return v;
}

struct Verdict {
  bool unsafe;          ///< worst-case prediction leaves the envelope
  bool unsafe_nominal;  ///< prediction at f_hat alone leaves it
};

/// The rule, computed independently of the supervisor from the predictor.
Verdict Predict(const SupervisorConfig& cfg, const tuners::Observation& o, double u0, const tuners::Gains& g,
                double f_hat, double sd, bool have_estimate) {
  plant::ReducedModel model(cfg.model);
  tuners::ControlLaw law;
  law.Track(u0, o.e_c, o.t_gt_c, g);  // the supervisor's bumpless start
  LookaheadStart st{o.y_c, o.x2_c, o.t_in_c, o.t_gt_c, o.steam_flow_kg_s, o.r_c, o.u_applied_kg_s, 0.0};
  auto violates = [&](double f) {
    st.leak_kg_s = f;
    const LookaheadResult r = Lookahead(model, st, law, g, o.dt_s, cfg.lookahead);
    return !r.finite || r.y_min_c < o.r_c - cfg.simplex_band_c ||
           r.y_max_c > std::min(o.r_c + cfg.simplex_band_c, cfg.t_max_c) ||
           r.x2_min_c < cfg.t_sat_c + cfg.saturation_margin_c;
  };
  const double k = cfg.simplex_leak_sigmas;
  const double hi = have_estimate ? std::max(0.0, f_hat) + k * sd : cfg.simplex_f_max_kg_s;
  const double lo = have_estimate ? std::max(0.0, f_hat - k * sd) : 0.0;
  return {violates(hi) || violates(lo), violates(have_estimate ? std::max(0.0, f_hat) : 0.0)};
}

TEST(SupervisorSimplex, T16WorstCaseLookaheadRejectsEveryUnsafeCandidateBeforeActuation) {
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const tuners::GainEnvelope env;
  // The Simplex alone: these states are drawn at random, not a plant's
  // operating points, so the stability check (supervisor_stability_test)
  // would bar some picks before the look-ahead sees them.
  const SupervisorConfig cfg = [] {
    SupervisorConfig c;
    c.stability_check = false;
    return c;
  }();
  int unsafe = 0, safe = 0, only_worst_case = 0, accepted_unsafe = 0, rejected_safe = 0, no_estimate = 0;
  for (int c = 0; c < 400; ++c) {
    // Gains inside the envelope (plausible), states around the operating
    // range, leaks up to 1.5 kg/s with an estimate or none.
    const tuners::Gains g{env.kp_min + u01(rng) * (env.kp_max - env.kp_min), env.ki_min + u01(rng) * (env.ki_max - env.ki_min),
                          env.kff_min + u01(rng) * (env.kff_max - env.kff_min)};
    ASSERT_TRUE(env.Contains(g));
    tuners::Observation o;
    o.t_s = 0.0;
    o.dt_s = 1.0;
    o.r_c = 515.0;
    o.y_c = 515.0 + 12.0 * (u01(rng) - 0.5);
    o.e_c = o.r_c - o.y_c;
    o.t_gt_c = 530.0 + 30.0 * u01(rng);
    o.steam_flow_kg_s = 55.0 + 12.0 * u01(rng);
    o.t_in_c = 460.0 + 20.0 * u01(rng);
    o.x2_c = 380.0 + 80.0 * u01(rng);
    o.u_applied_kg_s = 2.0 * u01(rng);
    const double u0 = o.u_applied_kg_s;
    estimators::LeakEstimate leak;
    const bool have = u01(rng) < 0.85;
    leak.f_kg_s = have ? 1.5 * u01(rng) * u01(rng) : std::numeric_limits<double>::quiet_NaN();
    leak.sigma_kg_s = have ? 0.15 * u01(rng) : std::numeric_limits<double>::quiet_NaN();
    no_estimate += !have;
    const Verdict v = Predict(cfg, o, u0, g, leak.f_kg_s, leak.sigma_kg_s, have);
    Supervisor sup(PiAnd(std::make_unique<tuners::FixedGainTuner>("nn", g)), std::make_unique<SimplexPolicy>("nn", 1), {}, cfg);
    sup.Initialize(o, u0);
    std::vector<Event> events;
    const StepOutput out = sup.Step(o, leak, events);
    const bool rejected = std::count_if(events.begin(), events.end(), [](const Event& e) { return e.kind == "simplex_reject"; }) == 1;
    EXPECT_EQ(rejected, out.active == 0) << "case " << c;
    if (rejected) {
      EXPECT_EQ(out.u_kg_s, out.slots[0].u_would_kg_s) << "case " << c;  // PI's command, this very step
    }
    if (v.unsafe) {
      ++unsafe;
      accepted_unsafe += !rejected;
      only_worst_case += !v.unsafe_nominal;
    } else {
      ++safe;
      rejected_safe += rejected;
    }
  }
  EXPECT_EQ(accepted_unsafe, 0);  // rejected every time
  EXPECT_EQ(rejected_safe, 0);    // and only those: the rule is the documented one
  EXPECT_GE(unsafe, 40);          // both outcomes are well represented
  EXPECT_GE(safe, 40);
  EXPECT_GE(only_worst_case, 5);  // the worst case catches what f_hat alone would let through
  EXPECT_GE(no_estimate, 20);
  std::printf("T16: %d unsafe (%d only under the worst-case leak), %d safe; accepted unsafe %d\n", unsafe,
              only_worst_case, safe, accepted_unsafe);
}

TEST(SupervisorSimplex, T16HardLimitsBindWhateverTheSetpoint) {
  // T_max below r + band: T_max binds. The outlet is 0.2 degC above it and
  // nothing but a prompt law brings it back within the horizon: inside
  // [r - band, r + band] all along, so only the hard limit rejects it.
  SupervisorConfig cfg;
  cfg.t_max_c = 519.5;
  tuners::Observation o;
  o.r_c = 515.0;
  o.y_c = 519.7;
  o.e_c = o.r_c - o.y_c;
  o.t_gt_c = 560.0;
  o.steam_flow_kg_s = 65.0;
  o.t_in_c = 470.0;
  o.x2_c = 440.0;
  o.u_applied_kg_s = 0.2;
  const tuners::Gains sluggish{0.05, 1.0e-4, 0.0};
  const Verdict v = Predict(cfg, o, 0.2, sluggish, 0.0, 0.0, true);
  ASSERT_TRUE(v.unsafe) << "the case must violate T_max for the test to mean anything";
  SupervisorConfig wide = cfg;
  wide.t_max_c = 600.0;
  ASSERT_FALSE(Predict(wide, o, 0.2, sluggish, 0.0, 0.0, true).unsafe) << "and only T_max";
  Supervisor sup(PiAnd(std::make_unique<tuners::FixedGainTuner>("nn", sluggish)), std::make_unique<SimplexPolicy>("nn", 1),
                 {}, cfg);
  sup.Initialize(o, 0.2);
  std::vector<Event> events;
  EXPECT_EQ(sup.Step(o, {}, events).active, 0);
  ASSERT_FALSE(events.empty());
  bool found = false;
  for (const auto& e : events)
    if (e.kind == "simplex_reject") {
      found = true;
      EXPECT_EQ(e.reason, cause::kSimplexUnsafe);
      EXPECT_NE(e.evidence.find("\"y_high_c\":519.5"), std::string::npos) << e.evidence;
    }
  EXPECT_TRUE(found);
}

// ---------------------------------------------------------------- T18 ----

/// Gains that wander around a centre with seeded noise: its predicted cost
/// crosses the PI's again and again.
class WanderingTuner final : public tuners::GainTuner {
 public:
  WanderingTuner(std::string name, std::uint64_t seed, double phase_s)
      : name_(std::move(name)), rng_(seed), phase_s_(phase_s) {}
  std::string_view name() const override { return name_; }
  tuners::TunerHealth health() const override { return tuners::TunerHealth::kOk; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override {
    const double w = std::sin(2.0 * M_PI * (obs.t_s + phase_s_) / 90.0) + 0.5 * noise_(rng_);
    const double s = std::clamp(1.0 + 0.6 * w, 0.45, 2.2);
    return {std::clamp(0.124 * s, 0.05, 0.5), std::clamp(1.26e-3 * s, 1e-4, 3e-3), 0.0203};
  }

 private:
  std::string name_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  double phase_s_;
};

std::vector<double> SwitchTimesOverAnHour(std::unique_ptr<ArbitrationPolicy> policy) {
  plant::ReducedPlant plant;
  tuners::ControlLawParams law;
  std::vector<TunerEntry> set;
  set.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  set.push_back({std::make_unique<WanderingTuner>("a", 18, 0.0), tuners::GainEnvelope{}});
  set.push_back({std::make_unique<WanderingTuner>("b", 19, 45.0), tuners::GainEnvelope{}});
  Supervisor sup(std::move(set), std::move(policy), law);
  plant::SensorParams sp;
  sp.temperature_noise_sd_c = 0.2;
  plant::SensorSuite sensors(sp, 18);
  auto in = [](double t) { return plant::ExogenousInputs{545.0 + 10.0 * std::sin(2.0 * M_PI * t / 600.0), 65.0, 0.0}; };
  double u = plant.InitializeSteady(0.0, in(0.0), 515.0);
  sensors.Initialize(plant.Outputs());
  std::vector<Event> events;
  std::vector<double> t_sw;
  for (int k = 0; k < 3600; ++k) {
    const double t = k;
    const plant::Measurements m = sensors.Sample(plant.Outputs(), 1.0);
    tuners::Observation o;
    o.t_s = t;
    o.r_c = 515.0;
    o.y_c = m.y_c;
    o.e_c = o.r_c - m.y_c;
    o.x2_c = m.x2_c;
    o.t_in_c = m.t_in_c;
    o.t_gt_c = m.t_gt_c;
    o.steam_flow_kg_s = m.steam_flow_kg_s;
    o.u_applied_kg_s = u;
    if (k == 0) sup.Initialize(o, u);
    events.clear();
    const StepOutput so = sup.Step(o, {}, events);
    for (const auto& e : events)
      if (e.kind == "switch") t_sw.push_back(e.t_s);
    u = so.u_kg_s;
    EXPECT_TRUE(plant.Advance(u, in(t), 1.0).ok());
  }
  return t_sw;
}

int MaxIn60s(const std::vector<double>& t) {
  int worst = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    int n = 0;
    for (size_t j = i; j < t.size() && t[j] - t[i] < 60.0; ++j) ++n;
    worst = std::max(worst, n);
  }
  return worst;
}

TEST(SupervisorSimplex, T18ScoresOscillatingAroundTheThresholdDoNotChatter) {
  const std::vector<int> candidates{0, 1, 2};
  const auto raw = SwitchTimesOverAnHour(std::make_unique<PredictedCostPolicy>(candidates, 0.0, 0.0));
  const auto guarded = SwitchTimesOverAnHour(std::make_unique<PredictedCostPolicy>(candidates));  // shipped defaults
  std::printf("T18: %zu switches/h without dwell and hysteresis (worst 60 s: %d), %zu/h with them (worst 60 s: %d)\n",
              raw.size(), MaxIn60s(raw), guarded.size(), MaxIn60s(guarded));
  EXPECT_GE(MaxIn60s(raw), 3) << "the scores must cross often for the test to mean anything";
  EXPECT_GT(raw.size(), 60u);
  EXPECT_LT(MaxIn60s(guarded), 3);
  EXPECT_LE(static_cast<double>(guarded.size()), 3600.0 / 300.0 + 1.0);  // dwell 300 s bounds the rate
}

}  // namespace
}  // namespace hrsg::supervisor
