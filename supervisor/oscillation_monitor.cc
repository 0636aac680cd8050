#include "supervisor/oscillation_monitor.h"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace hrsg::supervisor {

std::string OscillationMonitorParams::Validate() const {
  std::ostringstream os;
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!(std::isfinite(filter_s) && filter_s >= 0.0)) os << "filter_s: " << filter_s << " (expected >= 0 s)";
  else if (!positive(amplitude_c)) os << "amplitude_c: " << amplitude_c << " (expected > 0 degC)";
  else if (!positive(period_s)) os << "period_s: " << period_s << " (expected > 0 s)";
  else if (count < 2 || count > 1000) os << "count: " << count << " (expected 2..1000)";
  else if (!std::isfinite(amplitude_c * period_s) || !std::isfinite(count * period_s))
    os << "amplitude_c x period_s and count x period_s must be finite";
  return os.str();
}

namespace {
OscillationMonitorParams Checked(const OscillationMonitorParams& p) {
  if (auto e = p.Validate(); !e.empty()) throw std::invalid_argument("OscillationMonitorParams: " + e);
  return p;
}
}  // namespace

OscillationMonitor::OscillationMonitor(OscillationMonitorParams params)
    : params_(Checked(params)),
      iae_limit_c_s_(params_.amplitude_c * params_.period_s / std::numbers::pi),
      period_s_(params_.period_s) {}

void OscillationMonitor::SetPeriodScale(double scale) {
  const double k = std::isfinite(scale) && scale > 1.0 ? scale : 1.0;
  period_s_ = params_.period_s * k;
  iae_limit_c_s_ = params_.amplitude_c * period_s_ / std::numbers::pi;
}

void OscillationMonitor::Reset() {
  primed_ = false;
  filtered_c_ = 0.0;
  sign_ = 0;
  iae_c_s_ = 0.0;
  since_crossing_s_ = 0.0;
  waves_.clear();
}

bool OscillationMonitor::Update(double t_s, double e_c, double dt_s) {
  if (!std::isfinite(t_s) || !std::isfinite(e_c) || !std::isfinite(dt_s) || dt_s <= 0.0)
    return static_cast<int>(waves_.size()) >= params_.count;
  if (!primed_) {
    filtered_c_ = e_c;
    primed_ = true;
  } else {
    const double a = params_.filter_s > 0.0 ? 1.0 - std::exp(-dt_s / params_.filter_s) : 1.0;
    filtered_c_ += a * (e_c - filtered_c_);
  }
  const int s = filtered_c_ > 0.0 ? 1 : (filtered_c_ < 0.0 ? -1 : sign_);
  if (sign_ != 0 && s != 0 && s != sign_) {
    // A zero crossing ends the half-wave (the first one, begun before the
    // monitor started, is as long as it was seen).
    if (iae_c_s_ > iae_limit_c_s_) waves_.push_back({t_s, since_crossing_s_, iae_c_s_});
    iae_c_s_ = 0.0;
    since_crossing_s_ = 0.0;
  }
  if (s != 0) sign_ = s;
  iae_c_s_ += std::abs(filtered_c_) * dt_s;
  since_crossing_s_ += dt_s;
  while (!waves_.empty() && !(t_s - waves_.front().t_end_s < window_s())) waves_.pop_front();
  return static_cast<int>(waves_.size()) >= params_.count;
}

}  // namespace hrsg::supervisor
