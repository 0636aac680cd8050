#define EIGEN_DONT_PARALLELIZE
#include "tuners/lstm_trainer.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

namespace hrsg::tuners {
namespace {

using Eigen::Index;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// Uniform integer in [0, n) by rejection (portable, unbiased).
Index UniformIndex(std::mt19937_64& rng, Index n) {
  const std::uint64_t range = static_cast<std::uint64_t>(n);
  const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % range;
  std::uint64_t draw = rng();
  while (draw >= limit) draw = rng();
  return static_cast<Index>(draw % range);
}

// Fisher-Yates with the portable draw above (std::shuffle is not specified
// bit for bit across standard libraries).
void Shuffle(std::vector<Index>& v, std::mt19937_64& rng) {
  for (Index k = static_cast<Index>(v.size()) - 1; k > 0; --k) {
    std::swap(v[static_cast<std::size_t>(k)], v[static_cast<std::size_t>(UniformIndex(rng, k + 1))]);
  }
}

void RequireValid(const LstmWindowSet& set, const char* what, const LstmNetwork* net) {
  if (const std::string err = set.Validate(); !err.empty()) {
    throw std::invalid_argument(std::string(what) + ": " + err);
  }
  if (set.size() == 0) throw std::invalid_argument(std::string(what) + ": no windows");
  if (net != nullptr && (set.features.rows() != net->config().inputs || set.targets.rows() != net->config().outputs)) {
    throw std::invalid_argument(std::string(what) + ": features/targets rows do not match the network");
  }
}

}  // namespace

std::string LstmWindowSet::Validate() const {
  std::ostringstream err;
  if (window < 1) err << "window: " << window << " (expected >= 1); ";
  if (targets.cols() != size()) err << "targets: " << targets.cols() << " columns (expected " << size() << "); ";
  for (std::size_t k = 0; k < ends.size(); ++k) {
    if (ends[k] < window - 1 || ends[k] >= features.cols()) {
      err << "ends[" << k << "]: " << ends[k] << " (expected in [" << window - 1 << ", " << features.cols()
          << ")); ";
      break;
    }
  }
  if (!features.allFinite()) err << "features: not all finite; ";
  if (!targets.allFinite()) err << "targets: not all finite; ";
  std::string s = err.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

std::string LstmTrainerConfig::Validate() const {
  std::ostringstream err;
  if (batch_size < 1) err << "batch_size: " << batch_size << " (expected >= 1); ";
  if (max_epochs < 1) err << "max_epochs: " << max_epochs << " (expected >= 1); ";
  if (patience < 1) err << "patience: " << patience << " (expected >= 1); ";
  if (!(min_relative_improvement >= 0.0 && min_relative_improvement < 1.0)) {
    err << "min_relative_improvement: " << min_relative_improvement << " (expected in [0, 1)); ";
  }
  if (!(learning_rate > 0.0 && std::isfinite(learning_rate))) err << "learning_rate: " << learning_rate << " (expected > 0); ";
  if (!(beta1 >= 0.0 && beta1 < 1.0)) err << "beta1: " << beta1 << " (expected in [0, 1)); ";
  if (!(beta2 >= 0.0 && beta2 < 1.0)) err << "beta2: " << beta2 << " (expected in [0, 1)); ";
  if (!(epsilon > 0.0 && std::isfinite(epsilon))) err << "epsilon: " << epsilon << " (expected > 0); ";
  if (eval_batch_size < 1) err << "eval_batch_size: " << eval_batch_size << " (expected >= 1); ";
  std::string s = err.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

AdamOptimizer::AdamOptimizer(Eigen::Index size, double learning_rate, double beta1, double beta2, double epsilon)
    : lr_(learning_rate),
      b1_(beta1),
      b2_(beta2),
      eps_(epsilon),
      m_(Eigen::VectorXd::Zero(size)),
      v_(Eigen::VectorXd::Zero(size)),
      denom_(size) {}

void AdamOptimizer::Step(Eigen::VectorXd& params, const Eigen::VectorXd& grad) {
  ++t_;
  m_ = b1_ * m_ + (1.0 - b1_) * grad;
  v_.array() = b2_ * v_.array() + (1.0 - b2_) * grad.array().square();
  const double bc1 = 1.0 - std::pow(b1_, static_cast<double>(t_));
  const double bc2_sqrt = std::sqrt(1.0 - std::pow(b2_, static_cast<double>(t_)));
  const double step = lr_ / bc1;
  denom_.array() = v_.array().sqrt() / bc2_sqrt + eps_;
  params.array() -= step * (m_.array() / denom_.array());
}

LstmNormalization FitNormalization(const LstmWindowSet& train) {
  RequireValid(train, "FitNormalization: train", nullptr);
  // Columns used by at least one window (sets are typically dense in time).
  std::vector<char> used(static_cast<std::size_t>(train.features.cols()), 0);
  for (Index e : train.ends) {
    for (Index c = e - train.window + 1; c <= e; ++c) used[static_cast<std::size_t>(c)] = 1;
  }
  const Index rows = train.features.rows();
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(rows);
  Index count = 0;
  for (Index c = 0; c < train.features.cols(); ++c) {
    if (used[static_cast<std::size_t>(c)]) {
      sum += train.features.col(c);
      ++count;
    }
  }
  LstmNormalization n;
  n.input_mean = sum / static_cast<double>(count);
  Eigen::VectorXd sq = Eigen::VectorXd::Zero(rows);
  for (Index c = 0; c < train.features.cols(); ++c) {
    if (used[static_cast<std::size_t>(c)]) sq += (train.features.col(c) - n.input_mean).cwiseAbs2();
  }
  n.input_std = (sq / static_cast<double>(count)).cwiseSqrt();
  n.target_mean = train.targets.rowwise().mean();
  n.target_std =
      ((train.targets.colwise() - n.target_mean).cwiseAbs2().rowwise().sum() / static_cast<double>(train.size()))
          .cwiseSqrt();
  auto floor_std = [](Eigen::VectorXd& s, const Eigen::VectorXd& mean) {
    for (Index k = 0; k < s.size(); ++k) {
      // Constant (or numerically constant) column: no scaling.
      if (!(s[k] > 1e-12 * std::max(1.0, std::abs(mean[k])))) s[k] = 1.0;
    }
  };
  floor_std(n.input_std, n.input_mean);
  floor_std(n.target_std, n.target_mean);
  return n;
}

LstmWindowSet NormalizeWindows(const LstmWindowSet& set, const LstmNormalization& norm) {
  LstmWindowSet out = set;
  out.features = ((set.features.colwise() - norm.input_mean).array().colwise() / norm.input_std.array()).matrix();
  out.targets = ((set.targets.colwise() - norm.target_mean).array().colwise() / norm.target_std.array()).matrix();
  return out;
}

void GatherBatch(const LstmWindowSet& set, const std::vector<Eigen::Index>& order, Eigen::Index first,
                 Eigen::Index count, Eigen::MatrixXd* x, Eigen::MatrixXd* y) {
  const Index n = set.window;
  x->resize(set.features.rows(), n * count);
  y->resize(set.targets.rows(), count);
  for (Index b = 0; b < count; ++b) {
    const Index k = order.empty() ? first + b : order[static_cast<std::size_t>(first + b)];
    const Index start = set.ends[static_cast<std::size_t>(k)] - n + 1;
    for (Index t = 0; t < n; ++t) x->col(t * count + b) = set.features.col(start + t);
    y->col(b) = set.targets.col(k);
  }
}

double EvaluateLstm(LstmNetwork& net, const LstmWindowSet& set, int batch_size) {
  RequireValid(set, "EvaluateLstm", &net);
  if (batch_size < 1) throw std::invalid_argument("EvaluateLstm: batch_size < 1");
  Eigen::MatrixXd x, y;
  double sum = 0.0;
  const std::vector<Index> in_order;
  for (Index first = 0; first < set.size(); first += batch_size) {
    const Index count = std::min<Index>(batch_size, set.size() - first);
    GatherBatch(set, in_order, first, count, &x, &y);
    const Eigen::MatrixXd& out = net.Forward(x, static_cast<int>(count), LstmMode::kInference);
    sum += (out - y).squaredNorm();
  }
  return sum / static_cast<double>(set.size() * set.targets.rows());
}

LstmTrainingResult TrainLstmNetwork(LstmNetwork& net, const LstmWindowSet& train, const LstmWindowSet& val,
                                    const LstmTrainerConfig& config, const LstmProgress& progress) {
  if (const std::string err = config.Validate(); !err.empty()) {
    throw std::invalid_argument("LstmTrainerConfig: " + err);
  }
  RequireValid(train, "TrainLstmNetwork: train", &net);
  RequireValid(val, "TrainLstmNetwork: val", &net);

  const Clock::time_point start = Clock::now();
  // A stream of its own, so that the initialisation drawn from config.seed
  // elsewhere does not overlap with shuffling and dropout.
  std::mt19937_64 rng(config.seed ^ 0x9E3779B97F4A7C15ULL);
  AdamOptimizer adam(net.num_params(), config.learning_rate, config.beta1, config.beta2, config.epsilon);
  Eigen::VectorXd grad(net.num_params());
  Eigen::VectorXd best = net.params();
  Eigen::MatrixXd x, y, d_out;
  std::vector<Index> order(static_cast<std::size_t>(train.size()));
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<Index>(k);

  LstmTrainingResult result;
  result.best_val_loss = EvaluateLstm(net, val, config.eval_batch_size);
  int since_best = 0;
  for (int epoch = 1; epoch <= config.max_epochs; ++epoch) {
    const Clock::time_point epoch_start = Clock::now();
    Shuffle(order, rng);
    double loss_sum = 0.0;
    long batches = 0;
    for (Index first = 0; first < train.size(); first += config.batch_size) {
      const Index count = std::min<Index>(config.batch_size, train.size() - first);
      GatherBatch(train, order, first, count, &x, &y);
      const Eigen::MatrixXd& out = net.Forward(x, static_cast<int>(count), LstmMode::kTraining, &rng);
      const double scale = 1.0 / static_cast<double>(count * y.rows());
      d_out = out - y;
      loss_sum += d_out.squaredNorm() * scale;
      d_out *= 2.0 * scale;
      grad.setZero();
      net.Backward(d_out, &grad);
      adam.Step(net.params(), grad);
      ++batches;
    }
    const double train_s = Seconds(epoch_start, Clock::now());
    LstmEpochReport report;
    report.epoch = epoch;
    report.train_loss = loss_sum / static_cast<double>(batches);
    report.val_loss = EvaluateLstm(net, val, config.eval_batch_size);
    report.samples_per_s = static_cast<double>(train.size()) / std::max(train_s, 1e-9);
    report.elapsed_s = Seconds(start, Clock::now());
    report.improved = std::isfinite(report.val_loss) &&
                      report.val_loss < result.best_val_loss * (1.0 - config.min_relative_improvement);
    // The initial weights count as epoch 0: a first epoch that diverges is not kept.
    if (report.improved || (epoch == 1 && !std::isfinite(result.best_val_loss))) {
      result.best_val_loss = report.val_loss;
      result.best_epoch = epoch;
      best = net.params();
      since_best = 0;
    } else {
      ++since_best;
    }
    result.history.push_back(report);
    if (progress) progress(report);
    if (since_best >= config.patience) {
      result.stopped_early = epoch < config.max_epochs;
      break;
    }
  }
  net.params() = best;
  result.wall_s = Seconds(start, Clock::now());
  return result;
}

LstmModel TrainLstmModel(const LstmNetworkConfig& net_config, const LstmWindowSet& train, const LstmWindowSet& val,
                         const LstmTrainerConfig& config, LstmTrainingResult* result, const LstmProgress& progress) {
  if (train.window != val.window) throw std::invalid_argument("TrainLstmModel: train and val windows differ");
  const LstmNormalization norm = FitNormalization(train);
  LstmNetworkConfig config_in = net_config;
  config_in.inputs = static_cast<int>(train.features.rows());  // 4 (the paper's) or 5 (with the steam flow)
  LstmNetwork net(config_in);
  net.InitializePyTorch(config.seed);
  LstmTrainingResult r =
      TrainLstmNetwork(net, NormalizeWindows(train, norm), NormalizeWindows(val, norm), config, progress);
  if (result != nullptr) *result = r;
  return LstmModel(std::move(net), norm, train.window);
}

double LstmR2(LstmModel& model, const LstmWindowSet& raw_set, Eigen::Vector3d* per_gain) {
  RequireValid(raw_set, "LstmR2", &model.network());
  if (raw_set.size() == 0) throw std::invalid_argument("LstmR2: empty set");
  const LstmWindowSet set = NormalizeWindows(raw_set, model.normalization());
  Eigen::MatrixXd x, y;
  Eigen::Vector3d sse = Eigen::Vector3d::Zero(), sst = Eigen::Vector3d::Zero();
  const std::vector<Index> in_order;
  constexpr Index kBatch = 256;
  for (Index first = 0; first < set.size(); first += kBatch) {
    const Index count = std::min<Index>(kBatch, set.size() - first);
    GatherBatch(set, in_order, first, count, &x, &y);
    const Eigen::MatrixXd& out = model.network().Forward(x, static_cast<int>(count), LstmMode::kInference);
    sse += (out - y).cwiseAbs2().rowwise().sum();
    sst += y.cwiseAbs2().rowwise().sum();
  }
  if (per_gain != nullptr) {
    for (int j = 0; j < 3; ++j) (*per_gain)[j] = sst[j] > 0.0 ? 1.0 - sse[j] / sst[j] : 0.0;
  }
  return sst.sum() > 0.0 ? 1.0 - sse.sum() / sst.sum() : 0.0;
}

std::string LstmRefusal(const LstmTrainingResult& result, double val_r2, double test_r2) {
  std::ostringstream why;
  if (result.best_epoch < 1) {
    why << "no epoch improved the validation loss of the initial weights (best_epoch 0)";
  } else if (!(val_r2 > 0.0)) {
    why << "validation R^2 " << val_r2 << " <= 0: no better than the train-mean predictor";
  } else if (!(test_r2 > 0.0)) {
    why << "test R^2 " << test_r2 << " <= 0: no better than the train-mean predictor";
  }
  return why.str();
}

}  // namespace hrsg::tuners
