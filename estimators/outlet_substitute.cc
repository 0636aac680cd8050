#include "estimators/outlet_substitute.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::estimators {

std::string OutletSubstituteConfig::Validate() const {
  std::ostringstream os;
  auto range = [&](const char* lo_name, double lo, const char* hi_name, double hi, const char* unit) {
    if (!os.str().empty()) return;
    if (!std::isfinite(lo)) os << lo_name << ": " << lo << " (expected a finite number of " << unit << ")";
    else if (!std::isfinite(hi)) os << hi_name << ": " << hi << " (expected a finite number of " << unit << ")";
    else if (!(lo < hi)) os << lo_name << ": " << lo << " (expected below " << hi_name << " " << hi << ")";
  };
  if (!std::isfinite(bias_filter_s) || bias_filter_s <= 0.0 || bias_filter_s > 1e7)
    os << "bias_filter_s: " << bias_filter_s << " (expected (0, 1e7] s)";
  else if (!(min_steam_flow_kg_s > 0.0))
    os << "min_steam_flow_kg_s: " << min_steam_flow_kg_s << " (expected > 0 kg/s: the model divides by the flow)";
  range("min_steam_flow_kg_s", min_steam_flow_kg_s, "max_steam_flow_kg_s", max_steam_flow_kg_s, "kg/s");
  range("min_exhaust_c", min_exhaust_c, "max_exhaust_c", max_exhaust_c, "degC");
  range("min_value_c", min_value_c, "max_value_c", max_value_c, "degC");
  if (os.str().empty() && !(max_coast_s >= 0.0 && max_coast_s <= 60.0))
    os << "max_coast_s: " << max_coast_s << " (expected 0..60 s)";
  return os.str();
}

OutletSubstitute::OutletSubstitute(plant::ReducedModelParams model, OutletSubstituteConfig config)
    : model_(model), config_(config) {
  if (auto e = model_.Validate(); !e.empty()) throw std::invalid_argument("ReducedModelParams: " + e);
  if (auto e = config_.Validate(); !e.empty()) throw std::invalid_argument("OutletSubstituteConfig: " + e);
}

void OutletSubstitute::Update(const OutletSubstituteInputs& in) {
  const bool dt_ok = std::isfinite(in.dt_s) && in.dt_s > 0.0;
  const double s = std::isfinite(in.spray_kg_s) && in.spray_kg_s > 0.0 ? in.spray_kg_s : 0.0;
  const double w = in.steam_flow_kg_s + s;
  // The inputs: usable, and inside the envelope the model is trusted in (the
  // reason is only formatted when one fails).
  enum class Gate { kOk, kDt, kX2, kTgt, kFlow, kFlowRange, kTgtRange };
  Gate gate = Gate::kOk;
  if (!dt_ok) gate = Gate::kDt;
  else if (!std::isfinite(in.x2_c)) gate = Gate::kX2;
  else if (!std::isfinite(in.t_gt_c)) gate = Gate::kTgt;
  else if (!std::isfinite(in.steam_flow_kg_s)) gate = Gate::kFlow;
  else if (in.steam_flow_kg_s < config_.min_steam_flow_kg_s || in.steam_flow_kg_s > config_.max_steam_flow_kg_s)
    gate = Gate::kFlowRange;
  else if (in.t_gt_c < config_.min_exhaust_c || in.t_gt_c > config_.max_exhaust_c)
    gate = Gate::kTgtRange;
  const bool inputs_ok = gate == Gate::kOk;
  const bool y_ok = dt_ok && std::isfinite(in.y_meas_c);
  // A missing input (not an out-of-envelope one) is coasted over on the held
  // ones while the state is known, for at most max_coast_s in a row.
  const bool missing = gate == Gate::kX2 || gate == Gate::kTgt || gate == Gate::kFlow;
  const bool coast = missing && started_ && held_ok_ && coast_s_ + in.dt_s <= config_.max_coast_s + 1e-9;

  // 1. The previous step's inputs, held over dt, move x1 exactly; without
  //    them the state is lost until y can restart it.
  if (started_) {
    if (held_ok_ && dt_ok) x1_c_ = held_x1_ss_c_ + (x1_c_ - held_x1_ss_c_) * std::exp(-held_rate_per_s_ * in.dt_s);
    else started_ = false;
  }
  // Defensive: a state or bias that is not finite is dropped (finite inputs
  // inside the envelope cannot make one), and the bias relearnt from y.
  if (started_ && !std::isfinite(x1_c_)) started_ = false;
  if (!std::isfinite(bias_c_)) {
    bias_c_ = 0.0;
    bias_known_ = false;
    started_ = false;
  }
  const double x1_ss = inputs_ok ? in.x2_c + model_.k1_kg_s * (in.t_gt_c - model_.t_ref_c) / w : 0.0;
  // 2. (Re)start on a step with y and the inputs: the first time at the
  //    model's steady state, the bias taking the difference; afterwards on y
  //    less the bias already learnt.
  if (!started_ && inputs_ok && y_ok) {
    if (!bias_known_) {
      x1_c_ = x1_ss;
      bias_c_ = in.y_meas_c - x1_ss;
      bias_known_ = true;
    } else {
      x1_c_ = in.y_meas_c - bias_c_;
    }
    started_ = true;
  }
  // 3. The bias follows y - x1 while y is usable, and is frozen otherwise.
  if (started_ && y_ok)
    bias_c_ += (1.0 - std::exp(-in.dt_s / config_.bias_filter_s)) * ((in.y_meas_c - x1_c_) - bias_c_);
  // 4. This step's inputs are held over the next (when coasting, the last
  //    usable ones stay held).
  if (coast) {
    coast_s_ += in.dt_s;
  } else {
    coast_s_ = 0.0;
    held_ok_ = inputs_ok;
    held_x1_ss_c_ = x1_ss;
    held_rate_per_s_ = inputs_ok ? model_.k2_per_kg * w : 0.0;
  }
  const double value = x1_c_ + bias_c_;
  if (!inputs_ok && !coast) {
    std::ostringstream why;
    why.precision(6);
    switch (gate) {
      case Gate::kDt: why << "time step " << in.dt_s << " s not positive"; break;
      case Gate::kX2: why << "x2 not usable"; break;
      case Gate::kTgt: why << "t_gt not usable"; break;
      case Gate::kFlow: why << "steam_flow not usable"; break;
      case Gate::kFlowRange:
        why << "steam flow " << in.steam_flow_kg_s << " kg/s outside [" << config_.min_steam_flow_kg_s << ", "
            << config_.max_steam_flow_kg_s << "]";
        break;
      case Gate::kTgtRange:
        why << "exhaust " << in.t_gt_c << " degC outside [" << config_.min_exhaust_c << ", " << config_.max_exhaust_c
            << "]";
        break;
      case Gate::kOk: break;
    }
    why_ = why.str();
  } else if (!started_) {
    why_ = "not started (no usable y since the inputs were last lost)";
  } else if (!(value >= config_.min_value_c && value <= config_.max_value_c)) {
    std::ostringstream v;
    v.precision(6);
    v << "value " << value << " degC outside [" << config_.min_value_c << ", " << config_.max_value_c << "]";
    why_ = v.str();
  } else {
    why_.clear();
  }
  available_ = why_.empty();
}

double OutletSubstitute::value_c() const {
  return available_ ? x1_c_ + bias_c_ : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace hrsg::estimators
