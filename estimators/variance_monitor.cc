#include "estimators/variance_monitor.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace hrsg::estimators {
namespace {

bool Bad(double v, double lo, double hi) { return !std::isfinite(v) || v < lo || v > hi; }

}  // namespace

std::string VarianceMonitorConfig::Validate() const {
  std::ostringstream os;
  if (Bad(window_s, 60.0, 1e6)) os << "window_s: " << window_s << " (expected 60..1e6 s)";
  else if (Bad(raise_ratio, 1.0 + 1e-6, 10.0)) os << "raise_ratio: " << raise_ratio << " (expected > 1, <= 10)";
  else if (Bad(clear_ratio, 1.0, raise_ratio) || clear_ratio >= raise_ratio)
    os << "clear_ratio: " << clear_ratio << " (expected 1 <= clear_ratio < raise_ratio = " << raise_ratio << ")";
  else if (Bad(clip_sd, 2.0, 20.0)) os << "clip_sd: " << clip_sd << " (expected 2..20)";
  return os.str();
}

VarianceMonitor::VarianceMonitor(VarianceMonitorConfig config, double sigma_dc_kg_s, double dt_s)
    : config_(config), sigma_dc_(sigma_dc_kg_s) {
  if (auto e = config_.Validate(); !e.empty()) throw std::invalid_argument("VarianceMonitorConfig: " + e);
  if (!(sigma_dc_kg_s > 0.0) || !std::isfinite(sigma_dc_kg_s))
    throw std::invalid_argument("VarianceMonitor: sigma_dc_kg_s must be positive and finite");
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) throw std::invalid_argument("VarianceMonitor: dt_s must be positive");
  n_ = std::max(1.0, config_.window_s / dt_s);
  clip_ = config_.clip_sd * std::numbers::sqrt2 * sigma_dc_;
  Reset();
}

void VarianceMonitor::Reset() {
  mean_abs_ = 0.0;
  prev_ = 0.0;
  has_prev_ = false;
  status_ = {};
}

VarianceStatus VarianceMonitor::Update(double eps) {
  status_.event = VarianceEvent::kNone;
  if (!std::isfinite(eps)) {
    Break();
    return status_;
  }
  if (!has_prev_) {
    prev_ = eps;
    has_prev_ = true;
    return status_;
  }
  const double a = std::min(std::abs(eps - prev_), clip_);
  prev_ = eps;
  ++status_.updates;
  // Until N differences are in, the plain mean (the EWMA started from it).
  const double weight = std::max(1.0 / n_, 1.0 / static_cast<double>(status_.updates));
  mean_abs_ += weight * (a - mean_abs_);
  status_.sigma_hat = mean_abs_ * std::sqrt(std::numbers::pi) / 2.0;
  status_.ratio = status_.sigma_hat / sigma_dc_;
  status_.ready = static_cast<double>(status_.updates) >= n_;
  if (!status_.ready) return status_;
  if (!status_.high && status_.ratio > config_.raise_ratio) {
    status_.high = true;
    status_.event = VarianceEvent::kRaised;
  } else if (status_.high && status_.ratio < config_.clear_ratio) {
    status_.high = false;
    status_.event = VarianceEvent::kCleared;
  }
  return status_;
}

const char* ToString(VarianceEvent e) {
  switch (e) {
    case VarianceEvent::kNone: return "none";
    case VarianceEvent::kRaised: return "raised";
    case VarianceEvent::kCleared: return "cleared";
  }
  return "unknown";
}

}  // namespace hrsg::estimators
