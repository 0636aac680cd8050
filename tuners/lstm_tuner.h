#pragma once
/// @file The LSTM gain scheduler as a tuner (paper Section 3.1, Fig. 4):
///
///   s_k = (e_k, y_k, T_gt,k, u_{k-1}[, m_s,k])   from each Observation (u applied over
///         the last step; the measured steam flow m_s when the model has 5 inputs),
///   K_k = clamp_envelope( model([s_{k-N+1}, ..., s_k]) )   once N samples are held,
///
/// and the fallback gains before that (kWarmingUp). A non-finite network
/// output proposes the fallback and reports kDegraded until the next finite
/// one. Invalid observations (Observation::valid false or a non-finite
/// feature) are not entered into the window; the last proposal is repeated.
/// Propose is allocation-free and never throws once constructed.

#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "tuners/gains.h"
#include "tuners/lstm_model.h"
#include "tuners/tuner.h"

namespace hrsg::tuners {

struct LstmTunerConfig {
  std::string name{"lstm"};  ///< tuner id in logs
  /// Gains proposed while the window fills and when the network fails (e.g. BaselinePiGains()).
  Gains fallback{};
  /// Box the network's gains are clamped into (also where the fallback must lie).
  GainEnvelope envelope{};
  std::string Validate() const;  ///< empty if the envelope is valid and contains the fallback
};

class LstmTuner final : public GainTuner {
 public:
  /// @throws std::invalid_argument if the config is invalid.
  LstmTuner(LstmModel model, LstmTunerConfig config);
  /// Loads `model_path` (see tuners/lstm_model.h).
  /// @throws std::runtime_error naming the file and tensor if the model is refused,
  /// std::invalid_argument if the config is invalid.
  static std::unique_ptr<LstmTuner> FromFile(const std::filesystem::path& model_path, LstmTunerConfig config);

  std::string_view name() const override { return config_.name; }
  TunerHealth health() const override;
  std::string health_detail() const override;

  /// Empties the window (back to kWarmingUp).
  void Reset();
  const LstmModel& model() const { return model_; }
  int window() const { return model_.window(); }
  long clamped_steps() const { return clamped_steps_; }  ///< proposals moved onto the envelope

 protected:
  Gains DoPropose(const Observation& obs) override;

 private:
  LstmModel model_;
  LstmTunerConfig config_;
  TunerHealth health_{TunerHealth::kWarmingUp};
  const char* detail_{"window filling"};
  Gains last_{};
  long clamped_steps_{0};
};

}  // namespace hrsg::tuners
