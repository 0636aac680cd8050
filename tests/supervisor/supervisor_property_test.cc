// T17: property-based test of the supervisor (docs/reliability.md T17; R5). A
// seeded generator (RapidCheck is not installed) drives fresh supervisors
// with arbitrary sequences: observations with NaN/Inf/huge values, arbitrary
// dt, arbitrary leak estimates and alarm flags, and scripted fake tuners
// whose every step is drawn at random (valid gains, NaN, Inf, huge, negative,
// a throw, a budget overrun on the injected clock, a kFailed health), under
// every policy kind and a policy that returns arbitrary indices. Properties,
// every step:
//   P1 u finite and in [u_min, u_max];
//   P2 exactly one active tuner: a valid index, the supervisor's own;
//   P3 a non-PI active tuner's proposal passed every check and is not
//      latched; the applied gains are inside its envelope;
//   P4 every event has a kind and a non-empty cause, and evidence that is
//      strict JSON (no bare nan);
//   P5 no switch without an event and no switch event without a switch
//      (from/to the tuners before and after).
// A failure prints the case seed and step: rerun with that seed to shrink
// by hand, and keep the case here as a regression test.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "supervisor/policy.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Every step a random behaviour, from its own seeded stream.
class ChaosTuner final : public tuners::GainTuner {
 public:
  /// `p_fault`: probability that a step is one of the faults (else valid gains).
  ChaosTuner(std::string name, std::uint64_t seed, double* clock, double p_fault)
      : name_(std::move(name)), rng_(seed), clock_(clock), p_fault_(p_fault) {}
  std::string_view name() const override { return name_; }
  tuners::TunerHealth health() const override { return threw_ || failed_ ? tuners::TunerHealth::kFailed : health_; }
  std::string health_detail() const override { return threw_ ? exception_what_ : std::string("chaos"); }

 protected:
  tuners::Gains DoPropose(const tuners::Observation&) override {
    threw_ = false;
    failed_ = false;
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const double roll = u01(rng_) < p_fault_ ? 0.55 + 0.32 * u01(rng_) : 0.55 * u01(rng_);
    const tuners::GainEnvelope env;
    auto inside = [&] {
      return tuners::Gains{env.kp_min + u01(rng_) * (env.kp_max - env.kp_min),
                           env.ki_min + u01(rng_) * (env.ki_max - env.ki_min),
                           env.kff_min + u01(rng_) * (env.kff_max - env.kff_min)};
    };
    health_ = u01(rng_) < 0.1 ? tuners::TunerHealth::kWarmingUp : tuners::TunerHealth::kOk;
    if (roll < 0.35) last_ = inside();
    else if (roll < 0.55) {  // keep the last
    } else if (roll < 0.62) last_ = {kNaN, last_.ki, last_.kff};
    else if (roll < 0.66) last_ = {kInf, -kInf, kNaN};
    else if (roll < 0.70) last_ = {1e300, 1e300, 1e300};
    else if (roll < 0.74) last_ = {-0.2, -1e-3, -0.01};
    else if (roll < 0.78) throw std::runtime_error("chaos \"throw\"\n");
    else if (roll < 0.82) {
      *clock_ += 1.0;  // over the budget
      last_ = inside();
    } else if (roll < 0.85) {
      failed_ = true;
      last_ = inside();
    } else if (roll < 0.87) throw 42;  // not a std::exception
    else last_ = inside();
    return last_;
  }

 private:
  std::string name_;
  std::mt19937_64 rng_;
  double* clock_;
  double p_fault_;
  tuners::Gains last_{0.2, 1.5e-3, 0.03};
  tuners::TunerHealth health_{tuners::TunerHealth::kOk};
  bool failed_{false};
};

/// Returns arbitrary indices, valid or not.
class ChaosPolicy final : public ArbitrationPolicy {
 public:
  ChaosPolicy(int n, std::uint64_t seed) : n_(n), rng_(seed) {}
  std::string name() const override { return "test:chaos"; }
  bool wants_prediction() const override { return true; }
  Decision Decide(const Scoreboard&, const estimators::LeakEstimate&, const SupervisorState&) const override {
    std::uniform_int_distribution<int> pick(-2, n_ + 1);
    const int i = pick(rng_);
    return {i, "chaos", "index " + std::to_string(i)};
  }

 private:
  int n_;
  mutable std::mt19937_64 rng_;
};

double Weird(std::mt19937_64& rng, double nominal, double sd, double p_weird) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  if (u01(rng) >= p_weird) return nominal + sd * std::normal_distribution<double>(0.0, 1.0)(rng);
  static const double kWeird[] = {kNaN, kInf, -kInf, 1e300, -1e300, 0.0, 1e6, -50.0};
  return kWeird[std::uniform_int_distribution<int>(0, 7)(rng)];
}

struct Totals {
  long steps{0}, switches{0}, fallbacks{0}, latches{0}, clears{0}, simplex_rejects{0}, non_pi_steps{0};
};

/// One generated case; returns false (after reporting) on the first property violation.
bool RunCase(std::uint64_t seed, int n_steps, Totals& tot) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  double clock = 0.0;
  const int n = std::uniform_int_distribution<int>(2, 5)(rng);
  std::vector<TunerEntry> set;
  set.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  std::vector<std::string> ids{"pi"};
  for (int i = 1; i < n; ++i) {
    std::string id = "t";
    id += std::to_string(i);
    ids.push_back(id);
    static const double kFaultRate[] = {0.005, 0.03, 0.2, 0.6};
    const double p_fault = kFaultRate[std::uniform_int_distribution<int>(0, 3)(rng)];
    set.push_back({std::make_unique<ChaosTuner>(ids.back(), seed * 31 + i, &clock, p_fault), tuners::GainEnvelope{}});
  }
  std::unique_ptr<ArbitrationPolicy> policy;
  const int kind = std::uniform_int_distribution<int>(0, 4)(rng);
  const int target = std::uniform_int_distribution<int>(1, n - 1)(rng);
  if (kind == 0) policy = std::make_unique<FixedPolicy>(ids[target], target);
  else if (kind == 1) policy = std::make_unique<SimplexPolicy>(ids[target], target);
  else if (kind == 2) {
    std::vector<int> c;
    for (int i = 0; i < n; ++i) c.push_back(i);
    policy = std::make_unique<PredictedCostPolicy>(c, u01(rng) * 0.3, u01(rng) < 0.5 ? 0.0 : 30.0);
  } else if (kind == 3) policy = std::make_unique<FaultTriggeredPolicy>(ids[target], target, 20.0);
  else policy = std::make_unique<ChaosPolicy>(n, seed ^ 0x9e3779b97f4a7c15ULL);
  SupervisorConfig cfg;
  cfg.clock = [&clock] { return clock; };
  cfg.accommodate = u01(rng) < 0.3;
  cfg.gain_rate_per_s = u01(rng) < 0.5 ? 0.1 : 1.0;
  cfg.latch_clear_steps = std::uniform_int_distribution<int>(1, 20)(rng);
  cfg.simplex_clear_steps = std::uniform_int_distribution<int>(1, 20)(rng);
  // The stability check in every other case: its bar is one more way a pick
  // falls back, and without it the other paths get the picks it would bar.
  cfg.stability_check = seed % 2 == 0;
  tuners::ControlLawParams law;
  Supervisor sup(std::move(set), std::move(policy), law, cfg);

  auto fail = [&](int k, const char* what, const std::string& detail = {}) {
    ADD_FAILURE() << "seed " << seed << " step " << k << ": " << what << detail;
    return false;
  };
  double t = 0.0, u = 1.0;
  std::vector<Event> events;
  const double p_weird = u01(rng) * 0.2;
  for (int k = 0; k < n_steps; ++k) {
    tuners::Observation o;
    const double dt_roll = u01(rng);
    static const double kDt[] = {0.5, 2.0, 0.0, -1.0, kNaN, kInf, 1e-3, 1e6};
    o.dt_s = dt_roll < 0.9 ? 1.0 : kDt[std::uniform_int_distribution<int>(0, 7)(rng)];
    t += std::isfinite(o.dt_s) && o.dt_s > 0.0 && o.dt_s < 10.0 ? o.dt_s : 1.0;
    o.t_s = t;
    o.r_c = Weird(rng, 515.0, 2.0, p_weird * 0.3);
    o.y_c = Weird(rng, 515.0, 3.0, p_weird);
    o.e_c = o.r_c - o.y_c;
    o.x2_c = Weird(rng, 440.0, 10.0, p_weird);
    o.t_in_c = Weird(rng, 470.0, 5.0, p_weird);
    o.t_gt_c = Weird(rng, 545.0, 10.0, p_weird);
    o.steam_flow_kg_s = Weird(rng, 65.0, 3.0, p_weird);
    o.u_applied_kg_s = u;
    o.valid = u01(rng) < 0.1 ? u01(rng) < 0.5
                             : std::isfinite(o.y_c) && std::isfinite(o.x2_c) && std::isfinite(o.t_in_c) &&
                                   std::isfinite(o.t_gt_c) && std::isfinite(o.steam_flow_kg_s);
    estimators::LeakEstimate leak;
    leak.f_kg_s = Weird(rng, 0.2, 0.2, p_weird + 0.05);
    leak.sigma_kg_s = std::abs(Weird(rng, 0.0, 0.05, p_weird));
    leak.alarm = u01(rng) < 0.3;
    leak.converged = u01(rng) < 0.5;
    o.leak_estimate_kg_s = leak.f_kg_s;
    o.leak_sigma_kg_s = leak.sigma_kg_s;
    if (k == 0) sup.Initialize(o, u);
    if (u01(rng) < 0.01) sup.ForceBaseline(!sup.baseline_forced());
    const int before = sup.active();
    const size_t ev0 = events.size();
    StepOutput out;
    try {
      out = sup.Step(o, leak, events);
    } catch (const std::exception& e) {
      return fail(k, "Step threw: ", e.what());
    }
    ++tot.steps;
    // P1
    if (!std::isfinite(out.u_kg_s) || out.u_kg_s < law.u_min_kg_s || out.u_kg_s > law.u_max_kg_s)
      return fail(k, "u = ", std::to_string(out.u_kg_s));
    // P2
    if (out.active < 0 || out.active >= n || out.active != sup.active()) return fail(k, "active index");
    // P3
    if (out.active != 0) {
      ++tot.non_pi_steps;
      const SlotOutput& s = out.slots[out.active];
      if (!s.valid || s.latched) return fail(k, "an invalid or latched tuner drives");
      if (!tuners::GainEnvelope{}.Contains(out.applied_gains)) return fail(k, "applied gains outside the envelope");
    } else if (!(out.applied_gains == tuners::BaselinePiGains())) {
      return fail(k, "PI drives with gains other than its own");
    }
    if (sup.baseline_forced() && out.active != 0) return fail(k, "forced baseline ignored");
    // P4, P5
    int switch_events = 0;
    for (size_t i = ev0; i < events.size(); ++i) {
      const Event& e = events[i];
      if (e.kind.empty() || e.reason.empty()) return fail(k, "event without kind or cause: ", e.kind);
      if (!nlohmann::json::accept(e.evidence)) return fail(k, "evidence is not strict JSON: ", e.evidence);
      if (e.kind == "switch") {
        ++switch_events;
        if (e.from != ids[before] || e.to != ids[out.active]) return fail(k, "switch event from/to");
      }
      tot.fallbacks += e.kind == "fallback";
      tot.latches += e.kind == "tuner_latch";
      tot.clears += e.kind == "tuner_clear";
      tot.simplex_rejects += e.kind == "simplex_reject";
    }
    if (switch_events != (out.active != before ? 1 : 0)) return fail(k, "switch without exactly one event");
    tot.switches += switch_events;
    u = out.u_kg_s;
    if (events.size() > 4096) events.clear();
  }
  return true;
}

TEST(SupervisorProperty, T17InvariantsHoldOverGeneratedSequences) {
  const int cases = 600, steps = 200;  // 1.2e5 generated steps
  Totals tot;
  const auto w0 = std::chrono::steady_clock::now();
  int failed = 0;
  for (int c = 0; c < cases && failed < 3; ++c) failed += !RunCase(0x5eed0000ULL + static_cast<std::uint64_t>(c), steps, tot);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  EXPECT_EQ(failed, 0);
  EXPECT_GE(tot.steps, 100000);
  // The generator must reach the interesting states, or the properties say little.
  EXPECT_GT(tot.switches, 1000);
  EXPECT_GT(tot.fallbacks, 100);
  EXPECT_GT(tot.latches, 1000);
  EXPECT_GT(tot.clears, 100);
  EXPECT_GT(tot.simplex_rejects, 10);
  EXPECT_GT(tot.non_pi_steps, 5000);
  std::printf("T17: %ld steps in %d cases, %.2f s; switches %ld, fallbacks %ld, latches %ld, clears %ld, "
              "simplex rejects %ld, steps with a non-PI tuner %ld\n",
              tot.steps, cases, wall, tot.switches, tot.fallbacks, tot.latches, tot.clears, tot.simplex_rejects,
              tot.non_pi_steps);
}

}  // namespace
}  // namespace hrsg::supervisor
