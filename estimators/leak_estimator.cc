#include "estimators/leak_estimator.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::estimators {
namespace {

bool Bad(double v, double lo, double hi) { return !std::isfinite(v) || v < lo || v > hi; }

const LeakEstimatorConfig& Checked(const LeakEstimatorConfig& c) {
  if (auto err = c.Validate(); !err.empty()) throw std::invalid_argument("LeakEstimatorConfig: " + err);
  return c;
}

double DeltaSigma(const LeakEstimatorConfig& c) {
  return c.design_shift_kg_s / DeriveNoiseModel(c.residual).whitened_sd_kg_s;
}

}  // namespace

std::string LeakEstimatorConfig::Validate() const {
  std::ostringstream os;
  if (auto e = residual.Validate(); !e.empty()) os << "residual." << e;
  else if (auto s = sizer.Validate(); !s.empty()) os << "sizer." << s;
  else if (std::abs(sizer.dt_s - residual.dt_s) > 1e-9 * residual.dt_s)
    os << "sizer.dt_s: " << sizer.dt_s << " (expected residual.dt_s = " << residual.dt_s << ")";
  else if (Bad(target_arl0_samples, 10.0, 1e12)) os << "target_arl0_samples: " << target_arl0_samples << " (expected 10..1e12)";
  else if (Bad(design_shift_kg_s, 1e-4, 2.0)) os << "design_shift_kg_s: " << design_shift_kg_s << " (expected 1e-4..2 kg/s)";
  else if (Bad(clip_fraction_of_h, 1e-3, 1.0)) os << "clip_fraction_of_h: " << clip_fraction_of_h << " (expected 0.001..1)";
  else if (Bad(min_alarm_duration_s, 0.0, 1e6)) os << "min_alarm_duration_s: " << min_alarm_duration_s << " (expected 0..1e6 s)";
  else if (Bad(clear_level_kg_s, 1e-4, 2.0)) os << "clear_level_kg_s: " << clear_level_kg_s << " (expected 1e-4..2 kg/s)";
  else if (Bad(clear_delay_s, 0.0, 1e6)) os << "clear_delay_s: " << clear_delay_s << " (expected 0..1e6 s)";
  else if (auto v = variance.Validate(); !v.empty()) os << "variance." << v;
  else if (Bad(variance_rest_gate, 1.0, 2.0))
    os << "variance_rest_gate: " << variance_rest_gate << " (expected 1..2)";
  return os.str();
}

LeakEstimator::LeakEstimator(LeakEstimatorConfig config)
    : config_(Checked(config)),
      residual_(config_.residual),
      delta_(DeltaSigma(config_)),
      cusum_(CusumDesign::FromTarget(config_.target_arl0_samples, delta_, config_.threshold_method)),
      sizer_(config_.sizer),
      variance_(config_.variance, residual_.noise_model().dc_sd_kg_s, config_.residual.dt_s) {
  clip_ = cusum_.design().kappa + config_.clip_fraction_of_h * cusum_.design().h;
  Reset();
}

void LeakEstimator::Reset() {
  residual_.Reset();
  cusum_.Reset();
  sizer_.Reset();
  variance_.Reset();
  alarm_ = false;
  acknowledged_ = false;
  alarm_on_s_ = 0.0;
  clear_ok_s_ = 0.0;
  last_ = {};
  last_.detector.threshold = cusum_.design().h;
  last_.leak = sizer_.estimate();
}

LeakEstimatorOutput LeakEstimator::Update(const LeakEstimatorInput& in) noexcept {
  try {
    LeakEstimatorOutput out = last_;
    out.t_s = in.t_s;
    out.event = AlarmEvent::kNone;
    out.change_time_s = std::nan("");

    const ResidualSample rs = residual_.Update(
        {in.dt_s, in.x2_c, in.t_in_c, in.steam_flow_kg_s, in.u_applied_kg_s, in.valid});
    out.residual = rs.raw;
    out.whitened = rs.whitened;
    if (!rs.accepted || !rs.whitened.valid) {
      variance_.Break();
      out.variance = variance_.status();
      out.variance.event = VarianceEvent::kNone;
      out.status = rs.accepted ? EstimatorStatus::kWarmingUp : EstimatorStatus::kInputInvalid;
      last_ = out;
      return out;
    }
    out.status = EstimatorStatus::kOk;
    // The noise monitor, at rest only (where eps is white at sigma_dc).
    if (rs.whitened.sigma <= config_.variance_rest_gate * residual_.noise_model().whitened_sd_kg_s) {
      out.variance = variance_.Update(rs.whitened.value);
    } else {
      variance_.Break();
      out.variance = variance_.status();
      out.variance.event = VarianceEvent::kNone;
    }
    const double dt = in.dt_s;

    out.z = std::clamp(rs.whitened.normalized(), -clip_, clip_);
    const Cusum::Step cs = cusum_.Update(out.z, /*restart_on_crossing=*/false);
    out.detector.statistic = cs.statistic;
    out.detector.threshold = cusum_.design().h;
    out.detector.test_ratio = cs.statistic / cusum_.design().h;

    if (cs.crossed && !alarm_) {
      alarm_ = true;
      acknowledged_ = false;
      alarm_on_s_ = 0.0;
      clear_ok_s_ = 0.0;
      out.event = AlarmEvent::kRaised;
      out.change_time_s = in.t_s - static_cast<double>(cusum_.samples_since_zero()) * dt;
      sizer_.Inflate(config_.design_shift_kg_s * 2.0);
    }
    if (cs.crossed) {
      ++out.crossings;
      cusum_.Reset();
    }  // ARL convention: restart after every crossing

    out.leak = sizer_.Update(rs.whitened.value, rs.whitened.sigma);

    if (alarm_ && out.event != AlarmEvent::kRaised) {
      alarm_on_s_ += dt;
      const bool low = out.leak.f_kg_s + 2.0 * out.leak.sigma_kg_s < config_.clear_level_kg_s;
      clear_ok_s_ = low ? clear_ok_s_ + dt : 0.0;
      if (alarm_on_s_ >= config_.min_alarm_duration_s && clear_ok_s_ >= config_.clear_delay_s &&
          (!config_.require_acknowledge || acknowledged_)) {
        alarm_ = false;
        out.event = AlarmEvent::kCleared;
        cusum_.Reset();
      }
    }
    out.detector.alarm = alarm_;
    out.leak.alarm = alarm_;
    last_ = out;
    return out;
  } catch (...) {
    // Nothing above is expected to throw (allocation only); keep the last state.
    LeakEstimatorOutput out = last_;
    out.t_s = in.t_s;
    out.status = EstimatorStatus::kInputInvalid;
    out.event = AlarmEvent::kNone;
    out.variance.event = VarianceEvent::kNone;
    return out;
  }
}

plant::ReducedModelParams TruthPlantBalanceParams() {
  plant::ReducedModelParams p;
  p.theta_evap_c = 726.741381;
  p.k3_per_kg = 0.000828957591;  // M2 = 1,206.3 kg
  p.inlet_rate_mass_kg = 11.075470;
  return p;
}

LeakEstimatorConfig LeakEstimatorConfigFor(std::string_view plant_name) {
  LeakEstimatorConfig c;
  if (plant_name == "truth") c.residual.model = TruthPlantBalanceParams();
  return c;
}

std::optional<LeakEstimatorConfig> ConfigForPeriod(const LeakEstimatorConfig& config, double dt_s) {
  if (!std::isfinite(dt_s) || dt_s < kMinAdaptedPeriodS || dt_s > kMaxAdaptedPeriodS) return std::nullopt;
  LeakEstimatorConfig c = config;
  // The same ARL0 in seconds: ARL0 is counted in samples of the design period.
  c.target_arl0_samples = config.target_arl0_samples * config.residual.dt_s / dt_s;
  c.residual.dt_s = dt_s;
  c.sizer.dt_s = dt_s;
  if (!c.Validate().empty()) return std::nullopt;
  return c;
}

const char* ToString(EstimatorStatus s) {
  switch (s) {
    case EstimatorStatus::kWarmingUp: return "warming_up";
    case EstimatorStatus::kOk: return "ok";
    case EstimatorStatus::kInputInvalid: return "input_invalid";
  }
  return "unknown";
}

const char* ToString(AlarmEvent e) {
  switch (e) {
    case AlarmEvent::kNone: return "none";
    case AlarmEvent::kRaised: return "raised";
    case AlarmEvent::kCleared: return "cleared";
  }
  return "unknown";
}

}  // namespace hrsg::estimators
