// Cost of the stability check (tuners/loop_stability.h, docs/supervisor.md
// "Stability check"): linearising and sampling the loop at an operating
// point (one 4x4 matrix exponential), the margin test of one proposal (two
// 7x7 eigenvalue problems), the margin itself (bisection, evidence only),
// and one supervisor step with every shipped tuner under an arbitrating
// policy, with the check on and off (Arg 1 / 0).
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "plant/model_file.h"
#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "supervisor/runner.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/loop_stability.h"

namespace {
using namespace hrsg;

plant::ReducedModelParams Calibrated() {
  return plant::LoadReducedModelParams(std::string(HRSG_SOURCE_DIR) + "/data/reduced_model_calibrated.toml");
}

// The truth plant's steady point at 30 kg/s, 545 degC exhaust (measured).
const tuners::LoopOperatingPoint kPartLoad{515.0, 510.0, 567.9, 545.0, 30.0, 1.583};

void BM_SetOperatingPoint(benchmark::State& state) {
  tuners::LoopAnalyzer a(Calibrated(), supervisor::SupervisorConfig{}.stability_lags);
  tuners::LoopOperatingPoint op = kPartLoad;
  long k = 0;
  for (auto _ : state) {
    op.steam_flow_kg_s = 30.0 + 0.01 * static_cast<double>(k++ % 100);
    benchmark::DoNotOptimize(a.SetOperatingPoint(op, 1.0));
  }
}
BENCHMARK(BM_SetOperatingPoint);

void BM_MeetsMargin(benchmark::State& state) {
  tuners::LoopAnalyzer a(Calibrated(), supervisor::SupervisorConfig{}.stability_lags);
  a.SetOperatingPoint(kPartLoad, 1.0);
  const tuners::Gains g = tuners::BaselinePiGains();
  for (auto _ : state) benchmark::DoNotOptimize(a.MeetsMargin(g, 1.3));
}
BENCHMARK(BM_MeetsMargin);

void BM_GainMargin(benchmark::State& state) {
  tuners::LoopAnalyzer a(Calibrated(), supervisor::SupervisorConfig{}.stability_lags);
  a.SetOperatingPoint(kPartLoad, 1.0);
  const tuners::Gains g = tuners::BaselinePiGains();
  for (auto _ : state) benchmark::DoNotOptimize(a.GainMargin(g, 1e-3));
}
BENCHMARK(BM_GainMargin);

// One supervisor step (4 tuners in shadow, transient:pinn) on a reduced plant
// at 45 kg/s, exhaust 520 degC, a 0.1 kg/s leak; the plant's own integration is outside the timed region.
void BM_SupervisorStep(benchmark::State& state) {
  plant::ReducedPlant p;
  plant::SensorSuite sensors({}, 1);
  const plant::ExogenousInputs in{520.0, 45.0, 0.1};
  double u = p.InitializeSteady(0.0, in, 515.0);
  sensors.Initialize(p.Outputs());
  supervisor::TunerContext ctx{HRSG_SOURCE_DIR, 1, Calibrated()};
  auto tuners_set = supervisor::MakeTuners(ctx);
  std::vector<std::string> ids;
  for (auto& t : tuners_set) ids.emplace_back(t.tuner->name());
  supervisor::SupervisorConfig cfg;
  cfg.model = Calibrated();
  cfg.stability_check = state.range(0) != 0;
  supervisor::Supervisor sup(std::move(tuners_set), supervisor::MakePolicy("transient:pinn", ids), {}, cfg);
  std::vector<supervisor::Event> events;
  double t = 0.0;
  bool first = true;
  for (auto _ : state) {
    state.PauseTiming();
    const auto m = sensors.Sample(p.Outputs(), 1.0);
    tuners::Observation obs;
    obs.t_s = t;
    obs.r_c = 515.0 + ((static_cast<long>(t) / 300) % 2 ? 1.0 : 0.0);
    obs.y_c = m.y_c;
    obs.e_c = obs.r_c - m.y_c;
    obs.x2_c = m.x2_c;
    obs.t_in_c = m.t_in_c;
    obs.t_gt_c = m.t_gt_c;
    obs.steam_flow_kg_s = m.steam_flow_kg_s;
    obs.u_applied_kg_s = u;
    if (first) sup.Initialize(obs, u), first = false;
    state.ResumeTiming();
    const auto so = sup.Step(obs, {}, events);
    state.PauseTiming();
    u = so.u_kg_s;
    benchmark::DoNotOptimize(p.Advance(u, in, 1.0).flag);
    t += 1.0;
    events.clear();
    state.ResumeTiming();
  }
}
BENCHMARK(BM_SupervisorStep)->Arg(0)->Arg(1);

}  // namespace

BENCHMARK_MAIN();
