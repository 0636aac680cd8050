#include "supervisor/kpis.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hrsg::supervisor {

ControlKpis ComputeControlKpis(std::span<const double> t_s, std::span<const double> r_c, std::span<const double> y_c,
                               std::span<const double> u_kg_s, double from_s, double band_c, double dt_s) {
  if (t_s.size() != r_c.size() || t_s.size() != y_c.size() || t_s.size() != u_kg_s.size())
    throw std::invalid_argument("ComputeControlKpis: series of different lengths");
  if (!(dt_s > 0.0)) throw std::invalid_argument("ComputeControlKpis: dt_s must be positive");
  ControlKpis k;
  double u_mean = 0.0, u_m2 = 0.0;  // Welford
  double last_outside_t = -1.0;
  bool any_outside = false, last_sample_outside = false;
  for (size_t i = 0; i < t_s.size(); ++i) {
    if (t_s[i] < from_s) continue;
    const double dev = y_c[i] - r_c[i];
    // No outlet value (a replay's held gap step, a lost sample with no
    // recorded truth): nothing to score. Counted, never a NaN IAE.
    if (!std::isfinite(dev)) {
      ++k.unscored_samples;
      continue;
    }
    k.iae_c_s += std::abs(dev) * dt_s;
    k.max_overshoot_c = std::max(k.max_overshoot_c, dev);
    k.max_undershoot_c = std::max(k.max_undershoot_c, -dev);
    if (std::abs(dev) > 5.0) k.time_outside_5c_s += dt_s;
    const bool outside = std::abs(dev) > band_c;
    if (outside) {
      any_outside = true;
      last_outside_t = t_s[i];
    }
    last_sample_outside = outside;
    ++k.samples;
    const double d = u_kg_s[i] - u_mean;
    u_mean += d / static_cast<double>(k.samples);
    u_m2 += d * (u_kg_s[i] - u_mean);
  }
  if (k.samples > 0) k.control_effort_variance = u_m2 / static_cast<double>(k.samples);
  if (!any_outside) k.settling_time_s = 0.0;
  else if (!last_sample_outside) k.settling_time_s = last_outside_t + dt_s - from_s;
  return k;
}

}  // namespace hrsg::supervisor
