// Tests of studies/pi_tuning (hrsg tune-pi, issue 19) and of the registry's
// "pi_tuned" entry: the objective is the sum of the KPIs RunScenario reports
// and the candidate-only loop is the loop fixed:pi_tuned makes; two starts
// converge to one optimum that beats SIMC; the tuning is deterministic; bad
// input is refused by name and leaves no output; pi_tuned.toml round-trips
// and a malformed one is refused naming the file and the key.
#include "studies/pi_tuning.h"
#include "tuners/gains_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "supervisor/manifest.h"
#include "supervisor/policy.h"
#include "studies/report_common.h"
#include "supervisor/runner.h"
#include "supervisor/tuner_registry.h"
#include "tests/support/files.h"
#include "tuners/baseline_pi.h"
#include "tuners/tuner.h"

namespace hrsg::studies {
namespace {

using namespace hrsg::supervisor;  // the runs a study is made of

namespace fs = std::filesystem;
using ::hrsg::test_support::FreshTestDir;
using ::hrsg::test_support::Slurp;

void WriteFile(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

// 900 s at full load: an exhaust ramp, then a leak; the KPI window from 100 s.
const char* const kFullLoad = R"(name = "t-full"
duration_s = 900.0
dt_s = 1.0
seed = 7
[signals]
setpoint_c      = [[0, 515.0]]
exhaust_temp_c  = [[0, 530.0], [150, 530.0], [350, 545.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 500.0
size_kg_s = 0.2
[sensors]
temperature_noise_sd_c = 0.05
[kpi]
from_s = 100.0
)";

// 900 s at low load: a set-point step up and an exhaust ramp.
const char* const kLowLoad = R"(name = "t-low"
duration_s = 900.0
dt_s = 1.0
seed = 8
[signals]
setpoint_c      = [[0, 515.0], [100, 515.0], [101, 518.0]]
exhaust_temp_c  = [[0, 525.0], [450, 525.0], [650, 535.0]]
steam_flow_kg_s = [[0, 30.0]]
[sensors]
temperature_noise_sd_c = 0.05
[kpi]
from_s = 50.0
)";

struct Files {
  fs::path dir;
  std::vector<std::string> paths;
};

Files TrainingFiles(const std::string& leaf) {
  Files f;
  f.dir = FreshTestDir("pi_tuning_test", leaf);
  WriteFile(f.dir / "full.toml", kFullLoad);
  WriteFile(f.dir / "low.toml", kLowLoad);
  f.paths = {(f.dir / "full.toml").string(), (f.dir / "low.toml").string()};
  return f;
}

std::vector<scenarios::Scenario> Load(const std::vector<std::string>& paths) {
  std::vector<scenarios::Scenario> out;
  for (const auto& p : paths) out.push_back(scenarios::LoadScenario(p));
  return out;
}

PiTuningConfig Config() {
  PiTuningConfig c;
  c.source_dir = HRSG_SOURCE_DIR;
  return c;
}

// ---------------------------------------------------------------- objective

TEST(PiTuningObjective, IsTheSumOfTheKpisThatRunScenarioReportsForFixedPiTuned) {
  const Files f = TrainingFiles("objective");
  const auto training = Load(f.paths);
  PiTuningConfig c = Config();
  c.objective.effort_weight = 2.0;  // every penalty term in play
  c.objective.overshoot_weight = 50.0;
  c.objective.overshoot_free_c = 0.05;
  const tuners::Gains g{0.2, 2.0e-3, 0.03};  // GM < 1.5 at 30 kg/s: the margin term counts too
  const PiEvaluation ev = EvaluatePiGains(training, g, c);
  ASSERT_EQ(ev.scenarios.size(), 2u);
  double j = 0.0, overshoot = 0.0;
  for (size_t i = 0; i < training.size(); ++i) {
    // The same gains as the pi_tuned entry of the full registry, every other
    // tuner in shadow, under fixed:pi_tuned: the loop the tuning scores.
    RunOptions o;
    o.policy = "fixed:pi_tuned";
    o.source_dir = HRSG_SOURCE_DIR;
    o.wrap_tuners = [&](std::vector<TunerEntry>& set) {
      ASSERT_EQ(set.size(), TunerIds().size());
      for (auto& e : set)
        if (e.tuner->name() == "pi_tuned") e.tuner = std::make_unique<tuners::FixedGainTuner>("pi_tuned", g);
    };
    const RunResult r = RunScenario(training[i], o);
    const PiScenarioTerms& t = ev.scenarios[i];
    EXPECT_EQ(t.iae_c_s, r.kpis.iae_c_s) << training[i].name;
    EXPECT_EQ(t.cev_kg2_s2, r.kpis.control_effort_variance) << training[i].name;
    EXPECT_EQ(t.max_overshoot_c, r.kpis.max_overshoot_c) << training[i].name;
    const double window_s = training[i].duration_s - training[i].kpi.from_s;
    EXPECT_EQ(t.window_s, window_s);
    const double excess = std::max(0.0, r.kpis.max_overshoot_c - 0.05);
    overshoot += 50.0 * excess * excess;
    j += r.kpis.iae_c_s + c.objective.effort_weight * window_s * r.kpis.control_effort_variance +
         50.0 * excess * excess;
  }
  EXPECT_GT(overshoot, 0.0) << "the test wants the overshoot term to count";
  // The margin term: the stability check's gain margin at the six points.
  ASSERT_EQ(ev.margins.size(), 6u);
  const std::vector<PiMarginPoint> again = PiMargins(g, c);
  double margin = 0.0;
  for (size_t k = 0; k < ev.margins.size(); ++k) {
    EXPECT_EQ(ev.margins[k].gain_margin, again[k].gain_margin);
    const double short_by = std::max(0.0, 1.5 - ev.margins[k].gain_margin);
    EXPECT_DOUBLE_EQ(ev.margins[k].penalty_c_s, 1.0e4 * short_by * short_by);
    margin += ev.margins[k].penalty_c_s;
  }
  EXPECT_EQ(ev.margins.front().steam_flow_kg_s, 30.0);
  EXPECT_EQ(ev.margins.front().exhaust_c, 525.0);
  EXPECT_LT(ev.margins.front().gain_margin, 1.5);
  EXPECT_GT(ev.margins.back().gain_margin, ev.margins.front().gain_margin) << "more margin at full load";
  EXPECT_GT(margin, 0.0);
  j += margin;
  EXPECT_NEAR(ev.objective, j, 1e-12 * j);
  EXPECT_NEAR(ev.overshoot_sum_c_s, overshoot, 1e-12 * std::max(1.0, overshoot));
  EXPECT_EQ(ev.objective, ev.iae_sum_c_s + ev.effort_sum_c_s + ev.overshoot_sum_c_s + ev.margin_sum_c_s);
}

TEST(PiTuningObjective, ScenarioThreadsDoNotChangeABit) {
  const Files f = TrainingFiles("threads");
  const auto training = Load(f.paths);
  PiTuningConfig c = Config();
  const tuners::Gains g{0.15, 1.5e-3, 0.025};
  const PiEvaluation one = EvaluatePiGains(training, g, c);
  c.threads = 2;
  const PiEvaluation two = EvaluatePiGains(training, g, c);
  EXPECT_EQ(one.objective, two.objective);
  for (size_t i = 0; i < one.scenarios.size(); ++i) EXPECT_EQ(one.scenarios[i].iae_c_s, two.scenarios[i].iae_c_s);
}

TEST(PiTuningObjective, ScaledCoordinatesMapTheBoundsOntoTheUnitCube) {
  const tuners::GainEnvelope b{};
  EXPECT_EQ(GainsFromScaled({0.0, 0.0, 0.0}, b), (tuners::Gains{b.kp_min, b.ki_min, b.kff_min}));
  EXPECT_EQ(GainsFromScaled({1.0, 1.0, 1.0}, b), (tuners::Gains{b.kp_max, b.ki_max, b.kff_max}));
  const tuners::Gains simc = tuners::BaselinePiGains();
  const tuners::Gains back = GainsFromScaled(ScaledFromGains(simc, b), b);
  EXPECT_NEAR(back.kp, simc.kp, 1e-15);
  EXPECT_NEAR(back.ki, simc.ki, 1e-18);
  EXPECT_NEAR(back.kff, simc.kff, 1e-16);
  for (const auto& s : DefaultPiTuningStarts()) EXPECT_TRUE(b.Contains(s));
  EXPECT_EQ(DefaultPiTuningStarts().front(), simc);
}

// ---------------------------------------------------------------- tuning

// Two starts, the SIMC gains and the centre of the bounds, on the two short
// scenarios on the reduced plant (the optimiser's behaviour, at a tenth of
// the truth plant's cost): both converge (SUCCESS: BOBYQA's trust region
// reached its final radius, 1e-5 of every range; or XTOL_REACHED: a step
// below xtol_rel, which is where a 1e-7 degC change of the plant's
// integrator moved one start; never MAXEVAL_REACHED) to one optimum, within
// 1 % of every gain's range and 0.1 % of J, and it beats SIMC.
TEST(PiTuning, TwoStartsReachOneOptimumThatBeatsSimc) {
  const Files f = TrainingFiles("converge");
  PiTuningConfig c = Config();
  c.plant = "reduced";
  c.max_evaluations = 300;
  // The paper's uncalibrated model cannot hold 515 C at 30 kg/s and 540 C
  // (the valve saturates): the margin term at mid and full load only.
  c.objective.margin_steam_flows_kg_s = {45.0, 65.0};
  c.objective.margin_exhaust_temps_c = {530.0};
  const PiTuningResult r = TunePi(f.paths, c);
  ASSERT_EQ(r.starts.size(), 2u);
  for (const auto& s : r.starts) {
    EXPECT_TRUE(s.result == "SUCCESS" || s.result == "XTOL_REACHED")
        << s.result << " after " << s.evaluations << " evaluations";
    EXPECT_LT(s.evaluations, c.max_evaluations);
  }
  EXPECT_TRUE(r.restarts_agree()) << "spread " << r.restart_spread;
  EXPECT_LT(r.restart_spread, 0.01);
  const double j0 = r.starts[0].objective, j1 = r.starts[1].objective;
  EXPECT_NEAR(j0, j1, 1e-3 * std::min(j0, j1));
  // The first evaluation of start 0 is the SIMC gains.
  ASSERT_EQ(r.evaluations.front().gains, tuners::BaselinePiGains());
  const double j_simc = r.evaluations.front().objective;
  EXPECT_LT(r.best_objective, 0.95 * j_simc) << "SIMC J " << j_simc;
  EXPECT_EQ(static_cast<int>(r.evaluations.size()), r.starts[0].evaluations + r.starts[1].evaluations);
  for (const auto& e : r.evaluations) EXPECT_TRUE(c.bounds.Contains(e.gains));
  std::printf("[ pi_tuning ] starts: %d and %d evaluations, J %.6f and %.6f, spread %.3g; SIMC J %.3f\n",
              r.starts[0].evaluations, r.starts[1].evaluations, j0, j1, r.restart_spread, j_simc);
}

TEST(PiTuning, IsDeterministicBitForBit) {
  const Files f = TrainingFiles("determinism");
  PiTuningConfig c = Config();
  c.starts = {tuners::BaselinePiGains()};
  c.max_evaluations = 12;
  const PiTuningResult a = TunePi(f.paths, c);
  c.threads = 2;
  const PiTuningResult b = TunePi(f.paths, c);
  EXPECT_EQ(a.best, b.best);
  EXPECT_EQ(a.best_objective, b.best_objective);
  ASSERT_EQ(a.evaluations.size(), b.evaluations.size());
  for (size_t i = 0; i < a.evaluations.size(); ++i) {
    EXPECT_EQ(a.evaluations[i].gains, b.evaluations[i].gains) << i;
    EXPECT_EQ(a.evaluations[i].objective, b.evaluations[i].objective) << i;
  }
  EXPECT_EQ(PiEvaluationsCsv(a), PiEvaluationsCsv(b));
  EXPECT_EQ(a.starts[0].result, "MAXEVAL_REACHED");
}

// ---------------------------------------------------------------- output

TEST(PiTuning, WritesBothFilesAndTheGainsReadBackBitForBit) {
  const Files f = TrainingFiles("write");
  PiTuningConfig c = Config();
  c.starts = {tuners::BaselinePiGains()};
  c.max_evaluations = 8;
  const PiTuningResult r = TunePi(f.paths, c);
  const fs::path out = f.dir / "out";
  WritePiTuning(out.string(), r, c, "hrsg tune-pi full.toml low.toml --out out");
  EXPECT_EQ(tuners::LoadPiTunedGains((out / "pi_tuned.toml").string()), r.best);
  const std::string toml = Slurp(out / "pi_tuned.toml");
  for (const char* key : {"[objective]", "definition = ", "effort_weight = ", "[optimizer]", "LN_BOBYQA",
                          "[[training]]", "sha256 = ", "[[starts]]", "result = \"MAXEVAL_REACHED\"",
                          "command_line = \"hrsg tune-pi full.toml low.toml --out out\""})
    EXPECT_NE(toml.find(key), std::string::npos) << key;
  EXPECT_NE(toml.find(FileSha256Hex(f.paths[0])), std::string::npos);
  const std::string csv = Slurp(out / "evaluations.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), static_cast<long>(r.evaluations.size()) + 1);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "evaluation,start,kp,ki,kff,objective_c_s,iae_sum_c_s,effort_sum_c_s,overshoot_sum_c_s,margin_sum_c_s,"
            "iae_c_s:t-full,iae_c_s:t-low,cev_kg2_s2:t-full,cev_kg2_s2:t-low,max_overshoot_c:t-full,"
            "max_overshoot_c:t-low,gm:30kg_s_525c,gm:30kg_s_540c,gm:45kg_s_525c,gm:45kg_s_540c,gm:65kg_s_525c,"
            "gm:65kg_s_540c");
  for (const auto& e : fs::directory_iterator(out)) EXPECT_NE(e.path().extension(), ".tmp") << e.path();
}

// ---------------------------------------------------------------- bad input

TEST(PiTuningBadInput, IsRefusedNamingTheFileAndWritesNothing) {
  const Files f = TrainingFiles("bad");
  PiTuningConfig c = Config();
  c.max_evaluations = 8;
  auto refused = [&](const std::vector<std::string>& files, const std::string& needle) {
    try {
      TunePi(files, c);
      ADD_FAILURE() << "not refused: " << needle;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  refused({}, "no training scenario");
  const std::string missing = (f.dir / "missing.toml").string();
  refused({f.paths[0], missing}, missing);
  const fs::path broken = f.dir / "broken.toml";
  WriteFile(broken, std::string(kFullLoad) + "bogus_key = 1\n");
  refused({f.paths[0], broken.string()}, broken.string());
  c.starts = {{5.0, 1e-3, 0.02}};
  refused(f.paths, "start outside the bounds");
  c.starts = {};
  c.plant = "nonsense";
  refused(f.paths, "unknown plant 'nonsense'");
  c.plant = "truth";
  c.objective.effort_weight = -1.0;
  refused(f.paths, "effort_weight");
  // An output folder that cannot be made: a file is in its place.
  c = Config();
  c.starts = {tuners::BaselinePiGains()};
  c.max_evaluations = 6;
  const PiTuningResult r = TunePi(f.paths, c);
  const fs::path blocked = f.dir / "blocked";
  WriteFile(blocked, "a file\n");
  EXPECT_THROW(WritePiTuning((blocked / "sub").string(), r, c, "x"), std::runtime_error);
  EXPECT_FALSE(fs::exists(blocked / "sub"));
}

// ---------------------------------------------------------------- training set

std::vector<fs::path> TomlFiles(const fs::path& dir) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".toml") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

bool SameSchedule(const scenarios::Schedule& a, const scenarios::Schedule& b) {
  if (a.points().size() != b.points().size()) return false;
  for (size_t i = 0; i < a.points().size(); ++i)
    if (a.points()[i].t_s != b.points()[i].t_s || a.points()[i].value != b.points()[i].value) return false;
  return true;
}

TEST(PiTuningTrainingSet, IsLabelledSpansTheEnvelopeAndSharesNoSignalWithAnEvaluationScenario) {
  const fs::path root = fs::path(HRSG_SOURCE_DIR) / "scenarios";
  const auto training = TomlFiles(root / "training");
  ASSERT_GE(training.size(), 3u);
  ASSERT_LE(training.size(), 4u);
  std::vector<scenarios::Scenario> evaluation;
  for (const char* sub : {"", "envelope", "out_of_sample"})
    for (const auto& p : TomlFiles(root / sub)) evaluation.push_back(scenarios::LoadScenario(p.string()));
  ASSERT_GE(evaluation.size(), 10u);
  double duration_s = 0.0, min_flow = 1e9, max_flow = 0.0;
  bool leak = false, setpoint_step = false, exhaust_ramp = false, load_move = false;
  for (const auto& p : training) {
    SCOPED_TRACE(p.string());
    EXPECT_EQ(Slurp(p).rfind("# Training set of fixed:pi_tuned (issue 19); never evaluated in comparisons.\n", 0), 0u);
    const scenarios::Scenario sc = scenarios::LoadScenario(p.string());
    EXPECT_GE(sc.seed, 81u);
    duration_s += sc.duration_s;
    for (const auto& b : sc.steam_flow_kg_s.points()) min_flow = std::min(min_flow, b.value), max_flow = std::max(max_flow, b.value);
    leak = leak || std::isfinite(sc.FirstLeakOnset());
    setpoint_step = setpoint_step || sc.setpoint_c.points().size() > 1;
    exhaust_ramp = exhaust_ramp || sc.exhaust_temp_c.points().size() > 1;
    load_move = load_move || sc.steam_flow_kg_s.points().size() > 1;
    for (const auto& ev : evaluation) {
      EXPECT_NE(sc.seed, ev.seed) << ev.source;
      EXPECT_NE(sc.name, ev.name) << ev.source;
      // No exogenous signal that moves is an evaluation scenario's.
      if (sc.setpoint_c.points().size() > 1) {
        EXPECT_FALSE(SameSchedule(sc.setpoint_c, ev.setpoint_c)) << ev.source;
      }
      if (sc.exhaust_temp_c.points().size() > 1) {
        EXPECT_FALSE(SameSchedule(sc.exhaust_temp_c, ev.exhaust_temp_c)) << ev.source;
      }
      if (sc.steam_flow_kg_s.points().size() > 1) {
        EXPECT_FALSE(SameSchedule(sc.steam_flow_kg_s, ev.steam_flow_kg_s)) << ev.source;
      }
    }
  }
  EXPECT_TRUE(leak && setpoint_step && exhaust_ramp && load_move);
  EXPECT_LE(min_flow, 30.0);
  EXPECT_GE(max_flow, 65.0);
  EXPECT_LE(duration_s, 6.0 * 3600.0) << "a few hours in all";
}

// ---------------------------------------------------------------- pi_tuned.toml

TEST(PiTunedFile, AMalformedFileIsRefusedNamingTheFileAndTheKey) {
  const fs::path dir = FreshTestDir("pi_tuning_test", "malformed");
  struct Case {
    const char* text;
    const char* needle;
  };
  const Case cases[] = {
      {"[gains]\nkp = 0.2\nki = 0.001\n", "missing key 'gains.kff'"},
      {"[gains]\nkp = \"0.2\"\nki = 0.001\nkff = 0.02\n", "key 'gains.kp' must be a number"},
      {"[gains]\nkp = 0.2\nki = nan\nkff = 0.02\n", "key 'gains.ki' must be finite"},
      {"[gains]\nkp = 0.9\nki = 0.001\nkff = 0.02\n", "key 'gains.kp' outside the default gain envelope"},
      {"[gains]\nkp = 0.2\nki = 0.001\nkff = -0.01\n", "key 'gains.kff' outside the default gain envelope"},
      {"[gains]\nkp = 0.2\nki = 0.001\nkff = 0.02\nkd = 1.0\n", "unknown key 'gains.kd'"},
      {"kp = 0.2\n", "missing table [gains]"},
      {"[gains\nkp = 0.2\n", ":1:"},
  };
  for (const Case& k : cases) {
    const fs::path p = dir / "pi_tuned.toml";
    WriteFile(p, k.text);
    try {
      tuners::LoadPiTunedGains(p.string());
      ADD_FAILURE() << "accepted: " << k.text;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(p.string()), std::string::npos) << what;
      EXPECT_NE(what.find(k.needle), std::string::npos) << what;
    }
  }
  EXPECT_THROW(tuners::LoadPiTunedGains((dir / "none.toml").string()), std::runtime_error);
}

TEST(PiTunedRegistry, LoadsTheShippedGainsAndRefusesAMalformedFile) {
  const auto ids = TunerIds();
  ASSERT_EQ(ids.size(), 6u);
  EXPECT_EQ(ids.front(), "pi") << "SIMC stays index 0, the safety fallback";
  TunerContext ctx;
  ctx.source_dir = HRSG_SOURCE_DIR;
  auto set = MakeTuners(ctx);
  ASSERT_EQ(set.size(), ids.size());
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(set[i].tuner->name(), ids[i]);
  const tuners::Gains shipped = tuners::LoadPiTunedGains(PiTunedPath(HRSG_SOURCE_DIR));
  const tuners::Observation obs{};
  const auto at = [&](const std::string& id) -> TunerEntry& {
    return set[static_cast<size_t>(std::find(ids.begin(), ids.end(), id) - ids.begin())];
  };
  EXPECT_EQ(at("pi_tuned").tuner->Propose(obs), shipped);
  EXPECT_TRUE(at("pi_tuned").envelope.Contains(shipped));
  EXPECT_EQ(at("pi_paper_pct").tuner->Propose(obs), tuners::PaperPiPercentGains(2.0));
  EXPECT_EQ(at("pi").tuner->Propose(obs), tuners::BaselinePiGains());

  // A source tree whose pi_tuned.toml is malformed: the registry refuses it,
  // naming the file and the key.
  const fs::path root = FreshTestDir("pi_tuning_test", "registry");
  fs::create_directories(root / "data" / "models");
  fs::copy_file(fs::path(HRSG_SOURCE_DIR) / "data" / "models" / "lstm_default.json",
                root / "data" / "models" / "lstm_default.json");
  WriteFile(root / "data" / "models" / "pi_tuned.toml", "[gains]\nkp = 0.2\nki = 0.001\n");
  ctx.source_dir = root.string();
  try {
    MakeTuners(ctx);
    ADD_FAILURE() << "a malformed pi_tuned.toml was accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find((root / "data" / "models" / "pi_tuned.toml").string()), std::string::npos) << what;
    EXPECT_NE(what.find("gains.kff"), std::string::npos) << what;
  }
  fs::remove(root / "data" / "models" / "pi_tuned.toml");
  EXPECT_THROW(MakeTuners(ctx), std::runtime_error);
}

TEST(PiTunedRegistry, TwoNewTunersMakeTwentyTwoPoliciesEachWithItsOwnReportColour) {
  const auto names = PolicyNames(TunerIds());
  EXPECT_EQ(names.size(), 22u);
  for (const char* p : {"fixed:pi_tuned", "fixed:pi_paper_pct", "fault:pi_tuned", "simplex:pi_tuned",
                        "transient:pi_tuned", "transient:pinn+pi_tuned", "transient:pi_tuned+lstm"})
    EXPECT_NE(std::find(names.begin(), names.end(), p), names.end()) << p;
  for (const auto& n : names)
    if (n.rfind("fixed:", 0) != 0) {
      EXPECT_EQ(n.find("pi_paper"), std::string::npos) << n << ": not arbitrable";
    }
  std::set<std::string> colours;
  for (size_t i = 0; i < names.size(); ++i) colours.insert(report_detail::PolicyColor(i));
  EXPECT_EQ(colours.size(), names.size());
}

TEST(PiTunedRegistry, TheShippedFileRecordsItsTrainingSetAndConvergence) {
  const std::string text = Slurp(PiTunedPath(HRSG_SOURCE_DIR));
  EXPECT_NE(text.find("restarts_agree = true"), std::string::npos);
  EXPECT_EQ(text.find("MAXEVAL_REACHED"), std::string::npos) << "every start converged";
  for (const auto& e : fs::directory_iterator(fs::path(HRSG_SOURCE_DIR) / "scenarios" / "training")) {
    if (e.path().extension() != ".toml") continue;
    // Every training file, with the SHA-256 of its current bytes.
    EXPECT_NE(text.find("scenarios/training/" + e.path().filename().string()), std::string::npos) << e.path();
    EXPECT_NE(text.find(FileSha256Hex(e.path())), std::string::npos) << e.path() << " changed since the tuning";
  }
}

}  // namespace
}  // namespace hrsg::studies
