// Cost of the closed loop: one control step (sensors, supervisor with every
// tuner in shadow, control law, one ARKODE (DP5) integration of the reduced plant
// over dt = 1 s), and a whole paper-scenario run without file output.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <unistd.h>

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "scenarios/scenario.h"
#include "studies/compare.h"
#include "supervisor/runner.h"
#include "supervisor/supervisor.h"

namespace {
using namespace hrsg;

void BM_ReducedPlantAdvance(benchmark::State& state) {
  plant::ReducedPlant p;
  const plant::ExogenousInputs in{530.0, 65.0, 0.0};
  const double u0 = p.InitializeSteady(0.0, in, 515.0);
  double u = u0;
  long k = 0;
  for (auto _ : state) {
    u = u0 + 0.05 * ((k++ % 20) < 10 ? 1.0 : -1.0);  // a square wave keeps the integrator honest
    auto s = p.Advance(u, in, 1.0);
    benchmark::DoNotOptimize(s.flag);
  }
  state.counters["rhs_per_step"] = benchmark::Counter(static_cast<double>(p.rhs_evaluations()) / static_cast<double>(k));
}
BENCHMARK(BM_ReducedPlantAdvance);

// Arg: the steam flow [kg/s]: 65 (the paper's point) and 30 (part load, the
// envelope's lower end, where the PINN's stability projection works hardest).
void BM_ClosedLoopStep(benchmark::State& state) {
  plant::ReducedPlant p;
  plant::SensorSuite sensors({}, 1);
  const plant::ExogenousInputs in{545.0, static_cast<double>(state.range(0)), 0.1};
  double u = p.InitializeSteady(0.0, in, 515.0);
  sensors.Initialize(p.Outputs());
  auto tuners_set = supervisor::MakeTuners({});
  std::vector<std::string> ids;
  for (auto& t : tuners_set) ids.emplace_back(t.tuner->name());
  supervisor::Supervisor sup(std::move(tuners_set), supervisor::MakePolicy("fixed:pi", ids), {});
  std::vector<supervisor::Event> events;
  double t = 0.0;
  bool first = true;
  for (auto _ : state) {
    const auto m = sensors.Sample(p.Outputs(), 1.0);
    tuners::Observation obs;
    obs.t_s = t;
    obs.r_c = 515.0 + ((static_cast<long>(t) / 300) % 2 ? 1.0 : 0.0);
    obs.y_c = m.y_c;
    obs.e_c = obs.r_c - m.y_c;
    obs.t_gt_c = m.t_gt_c;
    obs.u_applied_kg_s = u;
    if (first) sup.Initialize(obs, u), first = false;
    const auto so = sup.Step(obs, {}, events);
    u = so.u_kg_s;
    auto s = p.Advance(u, in, 1.0);
    benchmark::DoNotOptimize(s.flag);
    t += 1.0;
    events.clear();
  }
}
BENCHMARK(BM_ClosedLoopStep)->Arg(65)->Arg(30)->ArgNames({"flow_kg_s"});

void BM_PaperScenarioRun(benchmark::State& state) {
  const auto sc = scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/paper_load_ramp_leak.toml");
  supervisor::RunOptions opt;  // no out_dir: nothing written
  for (auto _ : state) {
    auto r = supervisor::RunScenario(sc, opt);
    benchmark::DoNotOptimize(r.kpis.iae_c_s);
  }
}
BENCHMARK(BM_PaperScenarioRun)->Unit(benchmark::kMillisecond);

// Issue 7's target: `hrsg compare` of every policy on the paper scenario
// "in a few seconds" on 2 cores. The whole comparison as the CLI runs it
// (without the report): 11 runs over OpenMP threads, every run's files and
// the summaries written to a scratch folder. Wall time is what counts here.
void BM_ComparePaperAllPolicies(benchmark::State& state) {
  const auto sc = scenarios::LoadScenario(std::string(HRSG_SOURCE_DIR) + "/scenarios/paper_load_ramp_leak.toml");
  const std::filesystem::path out =
      std::filesystem::temp_directory_path() / ("hrsg_bench_compare_" + std::to_string(::getpid()));
  studies::CompareOptions opt;
  opt.policies = {"all"};
  opt.out_dir = out.string();
  opt.threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    auto r = studies::ComparePolicies({sc}, opt);
    benchmark::DoNotOptimize(r.size());
  }
  std::filesystem::remove_all(out);
}
BENCHMARK(BM_ComparePaperAllPolicies)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
