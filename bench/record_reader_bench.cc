// Cost of a recording's header by width (supervisor/record_reader): open a
// CSV whose header has N columns (the 7 roles replay reads and N - 7 other
// tags), check it and read its 3 rows, as `hrsg replay` does before its
// first step. Linear in N: the names are checked by hash (the pairwise check
// for duplicates it replaced was quadratic: 2.2 s at 50,000 columns, over
// 20 s at 200,000). docs/cli.md "Replay: input" quotes the figures of
//   build/bench/record_reader_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "supervisor/record_reader.h"

namespace {
using namespace hrsg;
namespace fs = std::filesystem;

/// A recording of `columns` columns and 3 rows in the temporary directory.
fs::path WideRecording(long columns) {
  const fs::path p = fs::temp_directory_path() /
                     ("hrsg_record_reader_bench_" + std::to_string(::getpid()) + "_" + std::to_string(columns) + ".csv");
  std::ofstream out(p);
  out << "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s";
  for (long i = 8; i < columns; ++i) out << ",tag_" << i;
  out << '\n';
  for (int k = 0; k < 3; ++k) {
    out << k << ",515,515.5,420,560,530,65,0.5";
    for (long i = 8; i < columns; ++i) out << ",0";
    out << '\n';
  }
  return p;
}

void BM_WideHeader(benchmark::State& state) {
  const long columns = state.range(0);
  const fs::path p = WideRecording(columns);
  const auto cols = supervisor::DefaultReplayColumns();
  long rows = 0;
  for (auto _ : state) {
    supervisor::RecordReader reader(p.string(), cols, supervisor::TimeFormat::kAuto);
    benchmark::DoNotOptimize(reader.NominalStep(0.0));
    supervisor::RecordedRow row;
    while (reader.Next(row)) ++rows;
  }
  benchmark::DoNotOptimize(rows);
  state.SetComplexityN(columns);
  // Nanoseconds per column: the inverse of columns per second, scaled.
  state.counters["ns_per_column"] = benchmark::Counter(static_cast<double>(columns) * 1e-9,
                                                       benchmark::Counter::kIsIterationInvariantRate |
                                                           benchmark::Counter::kInvert);
  fs::remove(p);
}
BENCHMARK(BM_WideHeader)
    ->Arg(12500)
    ->Arg(25000)
    ->Arg(50000)
    ->Arg(100000)
    ->Arg(200000)
    ->Unit(benchmark::kMillisecond)
    ->Complexity(benchmark::oN);

}  // namespace

BENCHMARK_MAIN();
