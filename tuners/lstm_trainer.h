#pragma once
/// @file Offline training of the LSTM gain scheduler (paper Section 3.1).
///
///   L = 1/(3 M) sum_i || net(x_n^(i)) - K_n^(i) ||^2          (MSE on normalised targets)
///
/// minimised with Adam (PyTorch's update, lr 1e-3, betas 0.9/0.999, eps 1e-8)
/// over shuffled mini-batches; after every epoch the validation loss (dropout
/// off) decides early stopping, and the weights of the best epoch are restored.
/// Everything random (initialisation, shuffling, dropout) comes from one seed
/// through std::mt19937_64 and portable mappings, and the arithmetic runs in a
/// fixed order on one thread, so one seed gives bit-identical weights on one build.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tuners/lstm_model.h"
#include "tuners/lstm_network.h"

namespace hrsg::tuners {

/// Windows over one feature series with a target per window. Window k is
/// features.middleCols(ends[k] - window + 1, window) (oldest first).
struct LstmWindowSet {
  Eigen::MatrixXd features;        ///< [4, L] one column per control step (e, y, T_gt, u)
  std::vector<Eigen::Index> ends;  ///< column of each window's newest step, >= window - 1, < L
  Eigen::MatrixXd targets;         ///< [3, ends.size()] gains (Kp, Ki, Kff) of each window
  int window{30};                  ///< steps per window, >= 1
  Eigen::Index size() const { return static_cast<Eigen::Index>(ends.size()); }
  std::string Validate() const;    ///< empty if sizes and indices are consistent
};

struct LstmTrainerConfig {
  int batch_size{64};           ///< windows per Adam step, >= 1
  int max_epochs{30};           ///< passes over the training windows, >= 1
  int patience{5};              ///< epochs without a validation improvement before stopping, >= 1
  /// An epoch improves if val < best (1 - min_relative_improvement); in [0, 1).
  double min_relative_improvement{0.0};
  double learning_rate{1e-3};   ///< Adam step size, > 0
  double beta1{0.9};            ///< Adam first-moment decay, in [0, 1)
  double beta2{0.999};          ///< Adam second-moment decay, in [0, 1)
  double epsilon{1e-8};         ///< Adam denominator guard, > 0
  std::uint64_t seed{20250101}; ///< initialisation, shuffling and dropout
  int eval_batch_size{256};     ///< windows per forward pass when evaluating, >= 1
  std::string Validate() const; ///< empty if valid, else "field: value (expected ...)"
};

/// What one epoch did (the progress callback receives one per epoch).
struct LstmEpochReport {
  int epoch{0};              ///< 1-based
  double train_loss{0.0};    ///< mean mini-batch loss over the epoch (dropout on)
  double val_loss{0.0};      ///< validation MSE (dropout off)
  double samples_per_s{0.0}; ///< training windows per second of training time
  double elapsed_s{0.0};     ///< wall time since training started
  bool improved{false};      ///< new best validation loss
};

struct LstmTrainingResult {
  std::vector<LstmEpochReport> history;
  int best_epoch{0};                ///< 1-based epoch whose weights were restored
  double best_val_loss{0.0};
  bool stopped_early{false};        ///< patience ran out before max_epochs
  double wall_s{0.0};
};

using LstmProgress = std::function<void(const LstmEpochReport&)>;

/// Adam as torch.optim.Adam (no weight decay, no amsgrad):
///   m = b1 m + (1-b1) g,  v = b2 v + (1-b2) g^2,
///   theta -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps).
class AdamOptimizer {
 public:
  AdamOptimizer(Eigen::Index size, double learning_rate, double beta1, double beta2, double epsilon);
  void Step(Eigen::VectorXd& params, const Eigen::VectorXd& grad);
  long steps() const { return t_; }

 private:
  double lr_, b1_, b2_, eps_;
  long t_{0};
  Eigen::VectorXd m_, v_, denom_;
};

/// Feature mean/std over every column of train.features that some window
/// uses, target mean/std over its targets (population std; a constant column
/// gets std 1).
/// @throws std::invalid_argument if train is empty or invalid.
LstmNormalization FitNormalization(const LstmWindowSet& train);

/// The set with features and targets scaled by `norm` (x_n = (x - mean) / std).
LstmWindowSet NormalizeWindows(const LstmWindowSet& set, const LstmNormalization& norm);

/// Gathers windows ends[first .. first+count) in `order` (or in order if
/// empty) into time-major x [4, window * count] and targets y [3, count].
void GatherBatch(const LstmWindowSet& set, const std::vector<Eigen::Index>& order, Eigen::Index first,
                 Eigen::Index count, Eigen::MatrixXd* x, Eigen::MatrixXd* y);

/// MSE of the network on a (normalised) set, dropout off.
/// @throws std::invalid_argument if the set is empty or does not fit the network.
double EvaluateLstm(LstmNetwork& net, const LstmWindowSet& set, int batch_size = 256);

/// Trains `net` in place on normalised sets (its current weights are the
/// start; the best epoch's weights are restored at the end).
/// @throws std::invalid_argument if a config or set is invalid or empty.
LstmTrainingResult TrainLstmNetwork(LstmNetwork& net, const LstmWindowSet& train, const LstmWindowSet& val,
                                    const LstmTrainerConfig& config, const LstmProgress& progress = {});

/// R^2 of the model's gains on a raw set against the train-mean predictor,
/// over the three gains normalised by the training split's statistics
/// (model.normalization(): the train mean maps to 0):
///   R^2 = 1 - sum_i ||K_n^(i) - net_n^(i)||^2 / sum_i ||K_n^(i)||^2.
/// 0: no better than predicting the training mean gains; 1: exact. Per gain
/// in `per_gain` (may be null). @throws std::invalid_argument if the set is
/// empty or does not fit the model.
double LstmR2(LstmModel& model, const LstmWindowSet& raw_set, Eigen::Vector3d* per_gain = nullptr);

/// Why a trained model must not be shipped (empty if it may): the restored
/// weights are the initial ones (best_epoch 0), or the model does not beat
/// the train-mean predictor (R^2 <= 0) on the validation or the test split.
std::string LstmRefusal(const LstmTrainingResult& result, double val_r2, double test_r2);

/// The whole recipe on raw sets: normalisation fitted on `train`, network
/// initialised as PyTorch does from config.seed, trained, wrapped as a model.
/// @throws std::invalid_argument if a config or set is invalid or empty.
LstmModel TrainLstmModel(const LstmNetworkConfig& net_config, const LstmWindowSet& train,
                         const LstmWindowSet& val, const LstmTrainerConfig& config,
                         LstmTrainingResult* result = nullptr, const LstmProgress& progress = {});

}  // namespace hrsg::tuners
