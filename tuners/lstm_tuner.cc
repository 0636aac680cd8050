#include "tuners/lstm_tuner.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hrsg::tuners {

std::string LstmTunerConfig::Validate() const {
  if (const std::string e = envelope.Validate(); !e.empty()) return "envelope: " + e;
  if (!envelope.Contains(fallback)) return "fallback: outside the envelope (" + envelope.Violation(fallback) + ")";
  if (name.empty()) return "name: empty";
  return {};
}

LstmTuner::LstmTuner(LstmModel model, LstmTunerConfig config) : model_(std::move(model)), config_(std::move(config)) {
  if (const std::string e = config_.Validate(); !e.empty()) throw std::invalid_argument("LstmTunerConfig: " + e);
  model_.StreamReset();
  last_ = config_.fallback;
}

std::unique_ptr<LstmTuner> LstmTuner::FromFile(const std::filesystem::path& model_path, LstmTunerConfig config) {
  return std::make_unique<LstmTuner>(LoadLstmModel(model_path), std::move(config));
}

TunerHealth LstmTuner::health() const { return threw_ ? TunerHealth::kFailed : health_; }

std::string LstmTuner::health_detail() const { return threw_ ? exception_what_ : std::string(detail_); }

void LstmTuner::Reset() {
  model_.StreamReset();
  health_ = TunerHealth::kWarmingUp;
  detail_ = "window filling";
  last_ = config_.fallback;
}

Gains LstmTuner::DoPropose(const Observation& obs) {
  const double s[LstmModel::kMaxFeatures] = {obs.e_c, obs.y_c, obs.t_gt_c, obs.u_applied_kg_s, obs.steam_flow_kg_s};
  const int inputs = model_.inputs();
  if (!obs.valid || !std::all_of(s, s + inputs, [](double v) { return std::isfinite(v); })) {
    detail_ = "invalid observation skipped (window unchanged)";
    return last_;
  }
  // The gains of the window of the last window() valid samples, oldest
  // first (model_.Predict of that window, bit for bit, computed
  // incrementally: LstmModel::StreamPush).
  const std::optional<Gains> predicted = model_.StreamPush(s);
  if (!predicted) {
    health_ = TunerHealth::kWarmingUp;
    detail_ = "window filling";
    last_ = config_.fallback;
    return last_;
  }
  const Gains raw = *predicted;
  if (!raw.finite()) {
    health_ = TunerHealth::kDegraded;
    detail_ = "network output not finite: fallback gains";
    last_ = config_.fallback;
    return last_;
  }
  const GainEnvelope& e = config_.envelope;
  const Gains g{std::clamp(raw.kp, e.kp_min, e.kp_max), std::clamp(raw.ki, e.ki_min, e.ki_max),
                std::clamp(raw.kff, e.kff_min, e.kff_max)};
  if (!(g == raw)) ++clamped_steps_;
  health_ = TunerHealth::kOk;
  detail_ = g == raw ? "ok" : "ok (clamped into the envelope)";
  last_ = g;
  return g;
}

}  // namespace hrsg::tuners
