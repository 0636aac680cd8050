#pragma once
/// @file A trained LSTM gain scheduler: the network, the normalisation it was
/// trained with and its window length, and the JSON model file that holds them.
///
///   x_n[j, t] = (x[j, t] - input_mean[j]) / input_std[j]      (features e, y, T_gt, u[, m_s])
///   K         = target_mean + target_std * net(x_n)           (gains Kp, Ki, Kff)
///
/// Model file (JSON, PyTorch-compatible):
///   {
///     "params": { "lstm1.weight_ih_l0": {"shape": [200, 4 or 5], "data": [...]}, ... },
///     "features": ["e_c", "y_c", "tgt_c", "u_kg_s"(, "flow_kg_s")],   // optional: the first four
///     "normalization": { "input_mean": [n], "input_std": [n],
///                        "target_mean": [3], "target_std": [3] },   // optional: identity
///     "window": 30,                                                  // optional: 30
///     "dropout": 0.2,                                                // optional, training only
///     "training": { ... }                                            // optional, free-form report
///   }
/// `params` holds exactly the ten state_dict tensors of LstmNetwork (names,
/// shapes and gate order i, f, g, o of nn.LSTM / nn.Linear), row-major data,
/// so tests/data/fixtures/lstm/reference.json loads as a model as it is.

#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "tuners/gains.h"
#include "tuners/lstm_network.h"

namespace hrsg::tuners {

/// Per-feature input and per-gain target scaling. Every std must be finite and > 0.
struct LstmNormalization {
  Eigen::VectorXd input_mean;   ///< [inputs] feature means (degC, degC, degC, kg/s)
  Eigen::VectorXd input_std;    ///< [inputs] feature standard deviations, > 0
  Eigen::VectorXd target_mean;  ///< [outputs] gain means (Kp, Ki, Kff units)
  Eigen::VectorXd target_std;   ///< [outputs] gain standard deviations, > 0
  static LstmNormalization Identity(int inputs, int outputs);
  /// Empty if sizes match and every value is finite with std > 0.
  std::string Validate(int inputs, int outputs) const;
};

class LstmModel {
 public:
  /// The paper's inputs: e [degC], y [degC], T_gt [degC], u [kg/s].
  static constexpr int kPaperFeatures = 4;
  /// With the scheduling variable: the paper's four and the measured steam flow [kg/s].
  static constexpr int kMaxFeatures = 5;
  static constexpr int kGains = 3;     ///< Kp, Ki, Kff
  /// Names of the features in order (the first inputs() are used).
  static constexpr const char* kFeatureNames[kMaxFeatures] = {"e_c", "y_c", "tgt_c", "u_kg_s", "flow_kg_s"};

  /// @throws std::invalid_argument if the network is not 4 or 5 -> ... -> 3,
  /// the normalisation does not fit it, or window < 1.
  LstmModel(LstmNetwork network, LstmNormalization normalization, int window = 30);

  /// Features per step: 4 (the paper's) or 5 (with the steam flow).
  int inputs() const { return network_.config().inputs; }

  /// Gains for one raw window [inputs(), window] (column t = step t, oldest first),
  /// see the file comment. Allocation-free and non-throwing; NaN inputs or
  /// weights give NaN gains (the caller decides what to do with them).
  Gains Predict(const Eigen::Ref<const Eigen::MatrixXd>& raw_window);

  /// Predict on every new sample, incrementally (LstmNetwork::StreamPush):
  /// StreamReset() forgets the samples pushed; StreamPush(raw) takes one raw
  /// sample [inputs()] and returns the gains of the window of the last
  /// window() samples pushed, bit for bit Predict() of that window, at about
  /// 2/3 of its cost, or nullopt while fewer than window() were pushed.
  void StreamReset() { network_.StreamReset(window_); }
  std::optional<Gains> StreamPush(const double* raw);

  LstmNetwork& network() { return network_; }
  const LstmNetwork& network() const { return network_; }
  const LstmNormalization& normalization() const { return normalization_; }
  int window() const { return window_; }
  /// Free-form JSON object saved under "training" (empty: none).
  const std::string& training_report_json() const { return training_report_json_; }
  void set_training_report_json(std::string json) { training_report_json_ = std::move(json); }

 private:
  LstmNetwork network_;
  LstmNormalization normalization_;
  int window_;
  std::string training_report_json_;
  Eigen::MatrixXd scaled_;  // [inputs, window]
  Eigen::VectorXd scaled_sample_;  // [inputs]
};

/// Parses a model from JSON text; `source` names it in messages.
/// @throws std::runtime_error "lstm model '<source>': tensor '<name>': <what>"
/// for malformed JSON, a missing, unexpected or wrongly shaped tensor,
/// non-finite data, or invalid normalisation or window.
LstmModel ParseLstmModel(const std::string& json_text, const std::string& source);

/// Reads and parses a model file.
/// @throws std::runtime_error naming the file (and the tensor) on any failure.
LstmModel LoadLstmModel(const std::filesystem::path& path);

/// The model as JSON text (doubles printed round-trip exact).
std::string SerializeLstmModel(const LstmModel& model);

/// Writes SerializeLstmModel(model) to path.
/// @throws std::runtime_error if the file cannot be written.
void SaveLstmModel(const LstmModel& model, const std::filesystem::path& path);

}  // namespace hrsg::tuners
