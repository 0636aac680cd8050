#include "supervisor/kpis.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hrsg::supervisor {

KpiAccumulator::KpiAccumulator(double from_s, double band_c, double dt_s)
    : from_s_(from_s), band_c_(band_c), dt_s_(dt_s) {
  if (!(dt_s > 0.0)) throw std::invalid_argument("ComputeControlKpis: dt_s must be positive");
}

void KpiAccumulator::Add(double t_s, double r_c, double y_c, double u_kg_s) {
  if (t_s < from_s_) return;
  const double dev = y_c - r_c;
  // No outlet value (a replay's held gap step, a lost sample with no
  // recorded truth): nothing to score. Counted, never a NaN IAE.
  if (!std::isfinite(dev)) {
    ++k_.unscored_samples;
    return;
  }
  k_.iae_c_s += std::abs(dev) * dt_s_;
  k_.max_overshoot_c = std::max(k_.max_overshoot_c, dev);
  k_.max_undershoot_c = std::max(k_.max_undershoot_c, -dev);
  if (std::abs(dev) > 5.0) k_.time_outside_5c_s += dt_s_;
  const bool outside = std::abs(dev) > band_c_;
  if (outside) {
    any_outside_ = true;
    last_outside_t_ = t_s;
  }
  last_sample_outside_ = outside;
  ++k_.samples;
  const double d = u_kg_s - u_mean_;
  u_mean_ += d / static_cast<double>(k_.samples);
  u_m2_ += d * (u_kg_s - u_mean_);
}

ControlKpis KpiAccumulator::Result() const {
  ControlKpis k = k_;
  if (k.samples > 0) k.control_effort_variance = u_m2_ / static_cast<double>(k.samples);
  if (!any_outside_) k.settling_time_s = 0.0;
  else if (!last_sample_outside_) k.settling_time_s = last_outside_t_ + dt_s_ - from_s_;
  return k;
}

ControlKpis ComputeControlKpis(std::span<const double> t_s, std::span<const double> r_c, std::span<const double> y_c,
                               std::span<const double> u_kg_s, double from_s, double band_c, double dt_s) {
  if (t_s.size() != r_c.size() || t_s.size() != y_c.size() || t_s.size() != u_kg_s.size())
    throw std::invalid_argument("ComputeControlKpis: series of different lengths");
  KpiAccumulator acc(from_s, band_c, dt_s);
  for (size_t i = 0; i < t_s.size(); ++i) acc.Add(t_s[i], r_c[i], y_c[i], u_kg_s[i]);
  return acc.Result();
}

}  // namespace hrsg::supervisor
