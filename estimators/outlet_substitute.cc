#include "estimators/outlet_substitute.h"

#include "estimators/fallback_parameters.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::estimators {

std::string OutletSubstituteConfig::Validate() const {
  // Every field a [fallback] key sets, against its entry
  // (estimators/fallback_parameters.h).
  if (auto e = CheckParameterFields(*this); !e.empty()) return e;
  // The rules the table cannot express: each envelope's minimum below its
  // maximum (named by their keys), and the substitute's own range (no key).
  std::ostringstream os;
  auto below = [&](const char* lo_key, double lo, const char* hi_key, double hi) {
    if (os.str().empty() && !(lo < hi)) os << lo_key << " (" << lo << ") must be below " << hi_key << " (" << hi << ")";
  };
  below("substitute_min_flow_kg_s", min_steam_flow_kg_s, "substitute_max_flow_kg_s", max_steam_flow_kg_s);
  below("substitute_min_exhaust_c", min_exhaust_c, "substitute_max_exhaust_c", max_exhaust_c);
  if (!os.str().empty()) return os.str();
  if (!std::isfinite(min_value_c)) os << "min_value_c: " << min_value_c << " (expected a finite number of degC)";
  else if (!std::isfinite(max_value_c)) os << "max_value_c: " << max_value_c << " (expected a finite number of degC)";
  else if (!(min_value_c < max_value_c))
    os << "min_value_c: " << min_value_c << " (expected below max_value_c " << max_value_c << ")";
  return os.str();
}

OutletSubstitute::OutletSubstitute(plant::ReducedModelParams model, OutletSubstituteConfig config)
    : model_(model), config_(config) {
  if (auto e = model_.Validate(); !e.empty()) throw std::invalid_argument("ReducedModelParams: " + e);
  if (auto e = config_.Validate(); !e.empty()) throw std::invalid_argument("OutletSubstituteConfig: " + e);
}

namespace {

// Why the inputs of a step cannot drive the model (kOk: they can).
enum class Gate { kOk, kDt, kX2, kTgt, kFlow, kFlowRange, kTgtRange };

// The inputs: usable, and inside the envelope the model is trusted in.
Gate CheckInputs(const OutletSubstituteInputs& in, bool dt_ok, const OutletSubstituteConfig& config) {
  if (!dt_ok) return Gate::kDt;
  if (!std::isfinite(in.x2_c)) return Gate::kX2;
  if (!std::isfinite(in.t_gt_c)) return Gate::kTgt;
  if (!std::isfinite(in.steam_flow_kg_s)) return Gate::kFlow;
  if (in.steam_flow_kg_s < config.min_steam_flow_kg_s || in.steam_flow_kg_s > config.max_steam_flow_kg_s)
    return Gate::kFlowRange;
  if (in.t_gt_c < config.min_exhaust_c || in.t_gt_c > config.max_exhaust_c) return Gate::kTgtRange;
  return Gate::kOk;
}

// The unavailable_reason() of a failed gate.
std::string GateReason(Gate gate, const OutletSubstituteInputs& in, const OutletSubstituteConfig& config) {
  std::ostringstream why;
  why.precision(6);
  switch (gate) {
    case Gate::kDt: why << "time step " << in.dt_s << " s not positive"; break;
    case Gate::kX2: why << "x2 not usable"; break;
    case Gate::kTgt: why << "t_gt not usable"; break;
    case Gate::kFlow: why << "steam_flow not usable"; break;
    case Gate::kFlowRange:
      why << "steam flow " << in.steam_flow_kg_s << " kg/s outside [" << config.min_steam_flow_kg_s << ", "
          << config.max_steam_flow_kg_s << "]";
      break;
    case Gate::kTgtRange:
      why << "exhaust " << in.t_gt_c << " degC outside [" << config.min_exhaust_c << ", " << config.max_exhaust_c
          << "]";
      break;
    case Gate::kOk: break;
  }
  return why.str();
}

}  // namespace

void OutletSubstitute::Update(const OutletSubstituteInputs& in) {
  const bool dt_ok = std::isfinite(in.dt_s) && in.dt_s > 0.0;
  const double s = std::isfinite(in.spray_kg_s) && in.spray_kg_s > 0.0 ? in.spray_kg_s : 0.0;
  const double w = in.steam_flow_kg_s + s;
  // The inputs: usable, and inside the envelope the model is trusted in (the
  // reason is only formatted when one fails).
  const Gate gate = CheckInputs(in, dt_ok, config_);
  const bool inputs_ok = gate == Gate::kOk;
  const bool y_ok = dt_ok && std::isfinite(in.y_meas_c);
  // A missing input (not an out-of-envelope one) is coasted over on the held
  // ones while the state is known, for at most max_coast_s in a row.
  const bool missing = gate == Gate::kX2 || gate == Gate::kTgt || gate == Gate::kFlow;
  const bool coast = missing && started_ && held_ok_ && coast_s_ + in.dt_s <= config_.max_coast_s + 1e-9;

  // 1. The previous step's inputs, held over dt, move x1 exactly; without
  //    them the state is lost until y can restart it.
  Advance(in.dt_s, dt_ok);
  DropNonFinite();
  const double x1_ss = inputs_ok ? in.x2_c + model_.k1_kg_s * (in.t_gt_c - model_.t_ref_c) / w : 0.0;
  // 2. (Re)start on a step with y and the inputs.
  if (!started_ && inputs_ok && y_ok) Start(x1_ss, in.y_meas_c);
  // 3. The bias follows y - x1 while y is usable, and is frozen otherwise.
  if (started_ && y_ok)
    bias_c_ += (1.0 - std::exp(-in.dt_s / config_.bias_filter_s)) * ((in.y_meas_c - x1_c_) - bias_c_);
  // 4. This step's inputs are held over the next (when coasting, the last
  //    usable ones stay held).
  HoldInputs(coast, in.dt_s, inputs_ok, x1_ss, w);
  const double value = x1_c_ + bias_c_;
  why_ = !inputs_ok && !coast ? GateReason(gate, in, config_) : StateReason(value);
  available_ = why_.empty();
}

void OutletSubstitute::Advance(double dt_s, bool dt_ok) {
  if (started_) {
    if (held_ok_ && dt_ok) x1_c_ = held_x1_ss_c_ + (x1_c_ - held_x1_ss_c_) * std::exp(-held_rate_per_s_ * dt_s);
    else started_ = false;
  }
}

void OutletSubstitute::DropNonFinite() {
  // Defensive: a state or bias that is not finite is dropped (finite inputs
  // inside the envelope cannot make one), and the bias relearnt from y.
  if (started_ && !std::isfinite(x1_c_)) started_ = false;
  if (!std::isfinite(bias_c_)) {
    bias_c_ = 0.0;
    bias_known_ = false;
    started_ = false;
  }
}

void OutletSubstitute::Start(double x1_ss_c, double y_meas_c) {
  // The first time at the model's steady state, the bias taking the
  // difference; afterwards on y less the bias already learnt.
  if (!bias_known_) {
    x1_c_ = x1_ss_c;
    bias_c_ = y_meas_c - x1_ss_c;
    bias_known_ = true;
  } else {
    x1_c_ = y_meas_c - bias_c_;
  }
  started_ = true;
}

void OutletSubstitute::HoldInputs(bool coast, double dt_s, bool inputs_ok, double x1_ss_c, double w_kg_s) {
  if (coast) {
    coast_s_ += dt_s;
  } else {
    coast_s_ = 0.0;
    held_ok_ = inputs_ok;
    held_x1_ss_c_ = x1_ss_c;
    held_rate_per_s_ = inputs_ok ? model_.k2_per_kg * w_kg_s : 0.0;
  }
}

std::string OutletSubstitute::StateReason(double value_c) const {
  if (!started_) return "not started (no usable y since the inputs were last lost)";
  if (!(value_c >= config_.min_value_c && value_c <= config_.max_value_c)) {
    std::ostringstream v;
    v.precision(6);
    v << "value " << value_c << " degC outside [" << config_.min_value_c << ", " << config_.max_value_c << "]";
    return v.str();
  }
  return "";
}

double OutletSubstitute::value_c() const {
  return available_ ? x1_c_ + bias_c_ : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace hrsg::estimators
