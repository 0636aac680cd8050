// One online step of the PINN tuner (forward, loss, backward, update) and of
// its bare network, in double and single precision.
//
//   build-pinn/bench/pinn_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// Counters: flops = floating-point operations per step of the network's
// matrix work, 6 sum_l in_l out_l (forward W a, backward W^T delta, rank-1
// update), plus 4 per output unit (biases) and ~43 per tanh unit; the PINN
// tuner skips W_1^T delta_1 (dL/dx). FLOP/s = flops / CPU time. docs/pinn.md
// relates FLOP/s to the core's peak. The rank-1 update is applied inside the
// next forward pass (tuners/mlp.h), so each iteration includes the update of
// the previous one.

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "tuners/mlp.h"
#include "tuners/pinn_tuner.h"

namespace {

using hrsg::tuners::MlpT;
using hrsg::tuners::Observation;
using hrsg::tuners::PinnConfig;
using hrsg::tuners::PinnTuner;

// `input_grad`: whether the step computes dL/dx = W_1^T delta_1 (the bare
// network bench does; the PINN tuner skips it).
double StepFlops(const std::vector<int>& sizes, bool input_grad = true) {
  double f = 0.0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    const double in = sizes[l], out = sizes[l + 1];
    f += 6.0 * in * out + 4.0 * out;             // W a, W^T delta, rank-1 update; bias add and update
    if (l + 2 < sizes.size()) f += 43.0 * out;   // tanh kernel and its derivative
  }
  if (!input_grad) f -= 2.0 * sizes[0] * sizes[1];
  return f;
}

// A stream of observations from a loop recovering from a leak: errors of a
// degree, a T_gt ramp, noise, so every step has a non-trivial gradient.
std::vector<Observation> Stream(int n) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<Observation> v;
  for (int k = 0; k < n; ++k) {
    Observation o;
    o.t_s = k;
    o.r_c = 515.0;
    o.y_c = 514.0 + 0.5 * std::sin(0.01 * k) + noise(rng);
    o.e_c = o.r_c - o.y_c;
    o.x2_c = 489.0 + noise(rng);
    o.t_in_c = 496.0 + noise(rng);
    o.t_gt_c = 540.0 + 0.1 * (k % 300) + 4.0 * noise(rng);
    o.steam_flow_kg_s = 65.0 + 2.0 * noise(rng);
    o.u_applied_kg_s = 1.0 + 0.1 * std::sin(0.01 * k);
    v.push_back(o);
  }
  return v;
}

void BM_PinnTunerOnlineStep(benchmark::State& state) {
  PinnConfig c;
  c.optimizer = state.range(0) == 0 ? hrsg::tuners::PinnOptimizer::kSgd : hrsg::tuners::PinnOptimizer::kAdam;
  c.learning_rate = state.range(0) == 0 ? 1e-2 : 1e-4;
  PinnTuner t(c);
  const std::vector<Observation> obs = Stream(4096);
  t.Propose(obs[4095]);  // the first observation only starts the filters
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(t.Propose(obs[k]));
    k = (k + 1) & 4095;
  }
  if (t.stats().updates == 0) state.SkipWithError("no update happened");
  state.counters["flops"] = StepFlops(hrsg::tuners::PinnLayerSizes(), false);
  state.counters["FLOP/s"] = benchmark::Counter(StepFlops(hrsg::tuners::PinnLayerSizes(), false),
                                                benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(state.range(0) == 0 ? "sgd, double" : "adam, double");
}
BENCHMARK(BM_PinnTunerOnlineStep)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The SGD step on each kernel path (1 baseline SSE2, 2 AVX2, 3 AVX-512F; the
// same result bits on all of them). A path the CPU lacks is reported as an error.
void BM_PinnTunerOnlineStepPath(benchmark::State& state) {
  const auto path = static_cast<hrsg::tuners::MlpKernelPath>(state.range(0));
  if (!hrsg::tuners::SetMlpKernelPath(path)) {
    state.SkipWithError("kernel path not supported by this CPU");
    return;
  }
  PinnTuner t{PinnConfig{}};
  const std::vector<Observation> obs = Stream(4096);
  t.Propose(obs[4095]);
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(t.Propose(obs[k]));
    k = (k + 1) & 4095;
  }
  hrsg::tuners::SetMlpKernelPath(hrsg::tuners::MlpKernelPath::kAuto);
  if (t.stats().updates == 0) state.SkipWithError("no update happened");
  state.counters["flops"] = StepFlops(hrsg::tuners::PinnLayerSizes(), false);
  state.counters["FLOP/s"] = benchmark::Counter(StepFlops(hrsg::tuners::PinnLayerSizes(), false),
                                                benchmark::Counter::kIsIterationInvariantRate);
  const char* names[] = {"auto", "baseline sse2", "avx2", "avx512f"};
  state.SetLabel(names[state.range(0)]);
}
BENCHMARK(BM_PinnTunerOnlineStepPath)->DenseRange(1, 3)->Unit(benchmark::kMicrosecond);

template <typename Scalar>
void BM_MlpOnlineStep(benchmark::State& state) {
  using Net = MlpT<Scalar>;
  Net net(hrsg::tuners::PinnLayerSizes());
  net.InitializeUniform(1, Scalar(0.1));
  typename Net::Vector x(3), up(3);
  x << Scalar(0.2), Scalar(-0.1), Scalar(0.4);
  up << Scalar(1.0), Scalar(-0.5), Scalar(0.25);
  for (auto _ : state) {
    const auto& out = net.Forward(x);
    benchmark::DoNotOptimize(out.data());
    net.Backward(up);
    benchmark::DoNotOptimize(net.GradNormSquared());
    net.ApplySgd(Scalar(1e-9));
    benchmark::ClobberMemory();
  }
  state.counters["flops"] = StepFlops(hrsg::tuners::PinnLayerSizes());
  state.counters["FLOP/s"] =
      benchmark::Counter(StepFlops(hrsg::tuners::PinnLayerSizes()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_MlpOnlineStep<double>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MlpOnlineStep<float>)->Unit(benchmark::kMicrosecond);

template <typename Scalar>
void BM_MlpForward(benchmark::State& state) {
  using Net = MlpT<Scalar>;
  Net net(hrsg::tuners::PinnLayerSizes());
  net.InitializeUniform(1, Scalar(0.1));
  typename Net::Vector x(3);
  x << Scalar(0.2), Scalar(-0.1), Scalar(0.4);
  for (auto _ : state) benchmark::DoNotOptimize(net.Forward(x).data());
}
BENCHMARK(BM_MlpForward<double>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MlpForward<float>)->Unit(benchmark::kMicrosecond);

template <typename Scalar>
void BM_MlpBackward(benchmark::State& state) {
  using Net = MlpT<Scalar>;
  Net net(hrsg::tuners::PinnLayerSizes());
  net.InitializeUniform(1, Scalar(0.1));
  typename Net::Vector x(3), up(3);
  x << Scalar(0.2), Scalar(-0.1), Scalar(0.4);
  up << Scalar(1.0), Scalar(-0.5), Scalar(0.25);
  net.Forward(x);
  for (auto _ : state) {
    net.Backward(up);
    benchmark::DoNotOptimize(net.input_grad().data());
  }
}
BENCHMARK(BM_MlpBackward<double>)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
