// Fault injection decorator, ISA-18.2 alarm-rate figures, and a small fault
// campaign whose every step must satisfy the supervisor's invariants.
#include "studies/campaign.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>

#include "studies/fault_injection.h"
#include "studies/fdi_eval.h"
#include "supervisor/runner.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

std::unique_ptr<tuners::GainTuner> Fixed(const char* name) {
  return std::make_unique<tuners::FixedGainTuner>(name, tuners::Gains{0.2, 1e-3, 0.02});
}

tuners::Observation At(double t) {
  tuners::Observation o;
  o.t_s = t;
  return o;
}

TEST(FaultyTuner, CorruptsOnlyInsideItsWindow) {
  FaultyTuner nan(Fixed("pinn"), {{"pinn", TunerFaultKind::kNaN, 10.0, 20.0, 0.0}});
  EXPECT_DOUBLE_EQ(nan.Propose(At(9.0)).kp, 0.2);
  EXPECT_TRUE(std::isnan(nan.Propose(At(10.0)).kp));
  EXPECT_TRUE(std::isnan(nan.Propose(At(19.0)).ki));
  EXPECT_DOUBLE_EQ(nan.Propose(At(20.0)).ki, 1e-3);  // window is half-open
  EXPECT_EQ(nan.faulty_calls(), 2);
  EXPECT_EQ(nan.name(), "pinn");

  FaultyTuner absurd(Fixed("lstm"), {{"lstm", TunerFaultKind::kAbsurd, 0.0, 5.0, 0.0}});
  const tuners::Gains g = absurd.Propose(At(1.0));
  EXPECT_EQ(g.kp, 1e6);
  EXPECT_LT(g.ki, 0.0);
  EXPECT_LT(g.kff, 0.0);  // sign flipped
  EXPECT_TRUE(tuners::GainEnvelope{}.Violation(g).size() > 0);
}

TEST(FaultyTuner, AThrowIsContainedByTheTunerGuard) {
  FaultyTuner t(Fixed("lstm"), {{"lstm", TunerFaultKind::kThrow, 5.0, 6.0, 0.0}});
  EXPECT_EQ(t.health(), tuners::TunerHealth::kOk);
  const tuners::Gains g = t.Propose(At(5.0));  // must not throw
  EXPECT_TRUE(std::isnan(g.kp));
  EXPECT_EQ(t.health(), tuners::TunerHealth::kFailed);
  EXPECT_NE(t.health_detail().find("injected exception"), std::string::npos);
}

TEST(FaultyTuner, AStallBlocksTheCallForItsDuration) {
  FaultyTuner t(Fixed("pinn"), {{"pinn", TunerFaultKind::kStall, 0.0, 1.0, 30.0}});
  const auto t0 = std::chrono::steady_clock::now();
  const tuners::Gains g = t.Propose(At(0.0));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(ms, 30.0);
  EXPECT_DOUBLE_EQ(g.kp, 0.2);  // a late tuner still proposes its own gains
}

TEST(InjectTunerFaults, RefusesThePiBaselineUnknownTunersAndBadWindows) {
  auto make = [] {
    std::vector<TunerEntry> v;
    v.push_back({Fixed("pi"), {}});
    v.push_back({Fixed("pinn"), {}});
    return v;
  };
  auto v = make();
  EXPECT_THROW(InjectTunerFaults(v, {{"pi", TunerFaultKind::kNaN, 0.0, 1.0, 0.0}}), std::invalid_argument);
  EXPECT_THROW(InjectTunerFaults(v, {{"nope", TunerFaultKind::kNaN, 0.0, 1.0, 0.0}}), std::invalid_argument);
  EXPECT_THROW(InjectTunerFaults(v, {{"pinn", TunerFaultKind::kNaN, 2.0, 1.0, 0.0}}), std::invalid_argument);
  InjectTunerFaults(v, {{"pinn", TunerFaultKind::kNaN, 0.0, 1.0, 0.0}});
  EXPECT_NE(dynamic_cast<FaultyTuner*>(v[1].tuner.get()), nullptr);
  EXPECT_EQ(dynamic_cast<FaultyTuner*>(v[0].tuner.get()), nullptr);
  EXPECT_EQ(TunerFaultKindFromString("stall"), TunerFaultKind::kStall);
  EXPECT_THROW(TunerFaultKindFromString("sleep"), std::invalid_argument);
}

TEST(AlarmRates, OscillationLatchesAndTheirFallbacksAreLoggedNotAnnunciated) {
  EXPECT_FALSE(IsAnnunciated({0.0, "tuner_latch", "pinn", "", "OSCILLATION", "{}"}));
  EXPECT_FALSE(IsAnnunciated({0.0, "fallback", "pinn", "pi", "OSCILLATION", "{}"}));
  EXPECT_TRUE(IsAnnunciated({0.0, "tuner_latch", "pinn", "", "GAIN_NONFINITE", "{}"}));
  EXPECT_TRUE(IsAnnunciated({0.0, "fallback", "pinn", "pi", "LATCHED", "{}"}));
}

TEST(AlarmRates, TheOperatorIsToldOfTheHoldTimeoutAndOfTheSubstituteButNotOfTheirClears) {
  EXPECT_TRUE(IsAnnunciated({0.0, "input_fallback", "hold_last_good", "operator", "HOLD_TIMEOUT", "{}"}));
  EXPECT_TRUE(IsAnnunciated({0.0, "input_fallback", "hold_last_good", "substitute", "HOLD_TIMEOUT", "{}"}));
  EXPECT_TRUE(IsAnnunciated({0.0, "input_fallback", "substitute", "operator", "SUBSTITUTE_TIMEOUT", "{}"}));
  EXPECT_FALSE(IsAnnunciated({0.0, "input_fallback", "normal", "hold_last_good", "INPUT_NONFINITE", "{}"}));
  EXPECT_FALSE(IsAnnunciated({0.0, "input_fallback", "substitute", "normal", "CLEAR_CONDITION", "{}"}));
}

TEST(CampaignScript, EveryOtherScriptHasTheSubstituteSwitchedOn) {
  CampaignOptions o;
  const std::vector<std::string> policies{"fixed:pi"};
  for (long i = 0; i < 6; ++i) {
    const CampaignScript s = MakeCampaignScript(o, i, policies);
    EXPECT_EQ(s.scenario.fallback.values.count("substitute") == 1 && s.scenario.fallback.values.at("substitute") == 1.0,
              i % 2 == 1)
        << i;
  }
}

TEST(AlarmRates, FloodsChatteringAndWindowsFollowIsa182) {
  std::vector<Event> ev;
  // 12 leak alarms 25 s apart from t = 1000: one flood, 4 chattering episodes
  // (3 within 60 s, not counted twice), 12 in the worst 10-minute window.
  for (int i = 0; i < 12; ++i) ev.push_back({1000.0 + 25.0 * i, "alarm_raise", "", "", "leak_detector", "{}"});
  // A lone fallback much later; a health change and the end of an input fault
  // are not annunciated.
  ev.push_back({50000.0, "fallback", "pinn", "pi", "proposal_invalid", "{}"});
  ev.push_back({50001.0, "tuner_health", "ok", "degraded", "pinn", "{}"});
  ev.push_back({50002.0, "input_quality", "y:bad", "y:good", "INPUT_NONFINITE", "{}"});
  // Switches: three within 60 s (one episode), then one an hour later.
  for (double t : {2000.0, 2020.0, 2040.0, 5640.0}) ev.push_back({t, "switch", "pi", "pinn", "cost", "{}"});
  const AlarmRates r = ComputeAlarmRates(ev, 86400.0);
  EXPECT_EQ(r.annunciated, 13);
  EXPECT_DOUBLE_EQ(r.per_day, 13.0);
  EXPECT_EQ(r.max_per_10min, 12);
  EXPECT_EQ(r.floods, 1);
  EXPECT_EQ(r.chattering, 4);
  EXPECT_EQ(r.switches, 4);
  EXPECT_EQ(r.switch_chattering, 1);
  EXPECT_NEAR(r.switches_per_hour, 4.0 / 24.0, 1e-12);
  EXPECT_EQ(r.by_kind.at("alarm_raise"), 12);
  EXPECT_EQ(r.by_kind.at("fallback"), 1);

  AlarmRates total;
  Accumulate(total, r);
  Accumulate(total, r);
  EXPECT_DOUBLE_EQ(total.days, 2.0);
  EXPECT_DOUBLE_EQ(total.per_day, 13.0);
  EXPECT_EQ(total.floods, 2);
}

TEST(Campaign, ScriptsAreDeterministicAndMixEveryFaultFamily) {
  CampaignOptions o;
  o.scripts = 60;
  o.script_s = 1800.0;
  const std::vector<std::string> pol{"fixed:pi", "simplex:pinn"};
  std::map<std::string, int> families;
  for (long i = 0; i < o.scripts; ++i) {
    const CampaignScript a = MakeCampaignScript(o, i, pol);
    const CampaignScript b = MakeCampaignScript(o, i, pol);
    ASSERT_EQ(a.labels, b.labels);
    EXPECT_EQ(a.policy, pol[static_cast<size_t>(i) % 2]);
    EXPECT_GE(a.labels.size(), 1u);
    EXPECT_LE(a.labels.size(), 3u);
    for (const auto& l : a.labels) ++families[l.substr(0, l.find('_'))];
    for (const auto& f : a.tuner_faults) EXPECT_TRUE(f.Validate().empty()) << f.Validate();
  }
  EXPECT_GT(families["leak"], 0);
  EXPECT_GT(families["sensor"], 0);
  EXPECT_GT(families["tuner"], 0);
}

TEST(Campaign, EveryStepKeepsTheInvariantsUnderInjectedFaults) {
  CampaignOptions o;
  o.scripts = 8;
  o.script_s = 1200.0;
  o.seed = 7;
  o.plant = "reduced";
  o.stall_ms = 1.0;
  o.policies = {"fixed:pinn", "simplex:pinn", "predicted-cost", "fault:pinn"};
  o.threads = 2;
  const CampaignReport a = RunCampaign(o);
  EXPECT_EQ(a.failed_runs, 0);
  EXPECT_EQ(a.invariants.steps, 8 * 1200);
  EXPECT_EQ(a.invariants.violations(), 0);
  long faults = 0;
  for (const auto& [k, n] : a.faults_by_kind) faults += n;
  EXPECT_GE(faults, 8);
  // Same seed, one thread: the same per-script results.
  o.threads = 1;
  const CampaignReport b = RunCampaign(o);
  ASSERT_EQ(a.scripts.size(), b.scripts.size());
  for (size_t i = 0; i < a.scripts.size(); ++i) {
    EXPECT_EQ(a.scripts[i].iae_c_s, b.scripts[i].iae_c_s) << i;
    EXPECT_EQ(a.scripts[i].alarms.annunciated, b.scripts[i].alarms.annunciated) << i;
  }
}

TEST(Soak, ADaysFiguresAreThoseOfItsOwnRunAndTheReportIsWritten) {
  // One short day (0.05 d = 4320 s): the soak keeps only each day's summary,
  // which must equal the figures of the same day run on its own.
  const auto out = std::filesystem::temp_directory_path() / ("hrsg_soak_test_" + std::to_string(::getpid()));
  std::filesystem::remove_all(out);
  SoakOptions o;
  o.days = 0.05;
  o.seed = 11;  // a day with disturbances in its first 4320 s (4 switches)
  o.policy = "transient:pinn";
  o.threads = 1;
  o.out_dir = out.string();
  const SoakReport rep = RunSoak(o);
  RunOptions ro;
  ro.policy = o.policy;
  const RunResult alone = RunScenario(FdiFaultFreeScenario(11, 4320.0, 0.05), ro);
  const AlarmRates want = ComputeAlarmRates(alone.events, 4320.0);
  EXPECT_GT(want.switches, 0) << "a day without switches would make this comparison empty";
  EXPECT_EQ(rep.alarms.switches, want.switches);
  EXPECT_EQ(rep.alarms.annunciated, want.annunciated);
  EXPECT_EQ(rep.alarms.by_kind, want.by_kind);
  EXPECT_DOUBLE_EQ(rep.alarms.switches_per_hour, want.switches_per_hour);
  EXPECT_EQ(rep.leak_alarms, alone.fault.false_alarms);
  EXPECT_EQ(rep.invariants.violations(), 0);
  EXPECT_EQ(rep.rss_mib.size(), 1u);
  EXPECT_TRUE(std::filesystem::exists(out / "soak.json"));
  EXPECT_TRUE(std::filesystem::exists(out / "soak.md"));
  std::filesystem::remove_all(out);
}

}  // namespace
}  // namespace hrsg::studies
