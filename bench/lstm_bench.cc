// LSTM gain scheduler: batch-1 inference of one 30-step window, alone
// (BM_LstmInferBatch1) and as the tuner computes it every control step
// (BM_LstmStreamPush: the same window's output, incrementally) and training throughput at batch 64
// (forward with dropout, BPTT, Adam). PyTorch side by side:
// bench/lstm_torch_reference.py. Figures in docs/lstm.md, measured with
//   build/bench/lstm_bench --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
#include <random>

#include <benchmark/benchmark.h>

#include "tuners/lstm_model.h"
#include "tuners/lstm_network.h"
#include "tuners/lstm_trainer.h"

namespace {

using hrsg::tuners::AdamOptimizer;
using hrsg::tuners::LstmMode;
using hrsg::tuners::LstmModel;
using hrsg::tuners::LstmNetwork;
using hrsg::tuners::LstmNormalization;

Eigen::MatrixXd RandomMatrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = normal(rng);
  return m;
}

void BM_LstmInferBatch1(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  LstmNetwork net;
  net.InitializePyTorch(1);
  const Eigen::MatrixXd window = RandomMatrix(4, steps, 2);
  net.Reserve(steps, 1);
  for (auto _ : state) {
    const Eigen::MatrixXd& y = net.Infer(window);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LstmInferBatch1)->Arg(30)->Unit(benchmark::kMicrosecond);

// The tuner's per-step cost: one sample into the streaming inference, which
// completes that step's window (every open window advanced as one column of
// each layer's product; bit for bit Infer of the window).
void BM_LstmStreamPush(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  LstmNetwork net;
  net.InitializePyTorch(1);
  const Eigen::MatrixXd samples = RandomMatrix(4, 1000, 2);
  net.StreamReset(steps);
  long k = 0;
  for (auto _ : state) {
    const Eigen::MatrixXd* y = net.StreamPush(samples.col(k++ % samples.cols()).data());
    benchmark::DoNotOptimize(y);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LstmStreamPush)->Arg(30)->Unit(benchmark::kMicrosecond);

// The tuner's path: normalisation, network, de-normalisation to gains.
void BM_LstmModelPredict(benchmark::State& state) {
  LstmNetwork net;
  net.InitializePyTorch(1);
  LstmModel model(std::move(net), LstmNormalization::Identity(4, 3), 30);
  const Eigen::MatrixXd window = RandomMatrix(4, 30, 2);
  for (auto _ : state) {
    const hrsg::tuners::Gains g = model.Predict(window);
    benchmark::DoNotOptimize(g);
  }
}
BENCHMARK(BM_LstmModelPredict)->Unit(benchmark::kMicrosecond);

// One Adam step on a mini-batch of `batch` 30-step windows, dropout 0.2.
void BM_LstmTrainStep(benchmark::State& state) {
  const int batch = static_cast<int>(state.range(0));
  const int steps = 30;
  LstmNetwork net;
  net.InitializePyTorch(1);
  const Eigen::MatrixXd x = RandomMatrix(4, static_cast<Eigen::Index>(steps) * batch, 3);
  const Eigen::MatrixXd targets = RandomMatrix(3, batch, 4);
  Eigen::VectorXd grad(net.num_params());
  Eigen::MatrixXd d_out(3, batch);
  AdamOptimizer adam(net.num_params(), 1e-3, 0.9, 0.999, 1e-8);
  std::mt19937_64 rng(5);
  for (auto _ : state) {
    const Eigen::MatrixXd& y = net.Forward(x, batch, LstmMode::kTraining, &rng);
    d_out = (2.0 / static_cast<double>(y.size())) * (y - targets);
    grad.setZero();
    net.Backward(d_out, &grad);
    adam.Step(net.params(), grad);
    benchmark::DoNotOptimize(net.params().data());
  }
  state.counters["samples_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * batch, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LstmTrainStep)->Arg(64)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
