// Cost of the run logs (docs/logging.md) on the control thread: one
// timeseries-wide row (60 numbers) through CsvStream with the writer thread
// (default) and written in the caller's thread; and a whole closed-loop run of
// a short scenario without files, with async logs, with synchronous logs.
//   build/bench/run_log_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "scenarios/scenario.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"

namespace {
using namespace hrsg;
namespace fs = std::filesystem;

fs::path BenchDir(const std::string& name) {
  std::string leaf = "hrsg_run_log_bench_";
  leaf += std::to_string(::getpid());
  leaf += '_';
  leaf += name;
  const fs::path d = fs::temp_directory_path() / leaf;
  fs::create_directories(d);
  return d;
}

void BM_CsvRow(benchmark::State& state) {
  const bool async = state.range(0) != 0;
  const fs::path dir = BenchDir(async ? "async" : "sync");
  std::vector<std::string> header;
  for (int i = 0; i < 60; ++i) {
    std::string h = "c";
    h += std::to_string(i);
    header.push_back(h);
  }
  supervisor::LogPolicy p;
  p.async = async;
  {
    supervisor::CsvStream csv(dir / "t.csv", header, p);
    double x = 515.123456789;
    for (auto _ : state) {
      for (int i = 0; i < 60; ++i) csv.Num(x + i);
      csv.EndRow();
      x += 1e-3;
    }
    csv.Commit();
    state.counters["dropped"] = static_cast<double>(csv.status().dropped);
  }
  fs::remove_all(dir);
}
BENCHMARK(BM_CsvRow)->Arg(1)->Arg(0)->ArgNames({"async"});

void BM_ClosedLoopRun(benchmark::State& state) {
  // 0: no files; 1: logs with the writer thread; 2: logs written synchronously.
  const int mode = static_cast<int>(state.range(0));
  const scenarios::Scenario sc = scenarios::ParseScenario(R"(
name = "bench"
duration_s = 600.0
dt_s = 1.0
seed = 5
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [300, 545.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 200.0
size_kg_s = 0.25
)",
                                                          "bench.toml");
  std::string leaf = "run";
  leaf += std::to_string(mode);
  const fs::path dir = BenchDir(leaf);
  supervisor::LogPolicy p;
  p.async = mode != 2;
  supervisor::SetDefaultLogPolicy(p);
  supervisor::RunOptions o;
  o.plant = "reduced";
  if (mode != 0) o.out_dir = (dir / "out").string();
  for (auto _ : state) {
    const auto r = supervisor::RunScenario(sc, o);
    benchmark::DoNotOptimize(r.steps);
  }
  state.counters["steps_per_s"] = benchmark::Counter(600.0 * static_cast<double>(state.iterations()),
                                                     benchmark::Counter::kIsRate);
  supervisor::SetDefaultLogPolicy({});
  fs::remove_all(dir);
}
BENCHMARK(BM_ClosedLoopRun)->Arg(0)->Arg(1)->Arg(2)->ArgNames({"logs"})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
