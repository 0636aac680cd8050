#include "estimators/outlet_substitute.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::estimators {

std::string OutletSubstituteConfig::Validate() const {
  std::ostringstream os;
  if (!std::isfinite(bias_filter_s) || bias_filter_s <= 0.0 || bias_filter_s > 1e7)
    os << "bias_filter_s: " << bias_filter_s << " (expected (0, 1e7] s)";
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
  const bool inputs_ok = dt_ok && std::isfinite(in.x2_c) && std::isfinite(in.t_gt_c) && std::isfinite(w) && w > 0.0;
  const bool y_ok = dt_ok && std::isfinite(in.y_meas_c);

  // 1. The previous step's inputs, held over dt, move x1 exactly; without
  //    them the state is lost until y can restart it.
  if (started_) {
    if (held_ok_ && dt_ok) x1_c_ = held_x1_ss_c_ + (x1_c_ - held_x1_ss_c_) * std::exp(-held_rate_per_s_ * in.dt_s);
    else started_ = false;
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
  // 4. This step's inputs are held over the next.
  held_ok_ = inputs_ok;
  held_x1_ss_c_ = x1_ss;
  held_rate_per_s_ = inputs_ok ? model_.k2_per_kg * w : 0.0;
  available_ = started_ && inputs_ok;
}

double OutletSubstitute::value_c() const {
  return available_ ? x1_c_ + bias_c_ : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace hrsg::estimators
