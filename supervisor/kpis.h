#pragma once
/// @file The paper's KPIs (Section 4.3), computed on samples t_k >= from_s:
///   IAE  = sum |r - y| dt                           [degC s]
///   MO   = max(0, max(y - r))                       [degC]
///   Ts   = time from from_s until y enters and stays within +-band of r [s]
///          (0 if never outside; empty if still outside at the last sample)
///   CEV  = Var(u), population variance of the command [(kg/s)^2]
/// plus max undershoot max(0, max(r - y)) and the time outside +-5 degC.
/// A sample with a non-finite y or r is skipped (ControlKpis::unscored_samples).

#include <optional>
#include <span>

namespace hrsg::supervisor {

struct ControlKpis {
  double iae_c_s{0.0};
  double max_overshoot_c{0.0};
  std::optional<double> settling_time_s;
  double control_effort_variance{0.0};
  double max_undershoot_c{0.0};
  double time_outside_5c_s{0.0};
  long samples{0};
  /// Samples in the window without a finite y - r (a replay's held gap
  /// steps): skipped by every KPI above, so one lost sample cannot make IAE NaN.
  long unscored_samples{0};
};

/// All spans have one entry per control step at t_s[k] = k dt_s (held over
/// [t_k, t_k + dt)). @throws std::invalid_argument on size mismatch or dt <= 0.
ControlKpis ComputeControlKpis(std::span<const double> t_s, std::span<const double> r_c, std::span<const double> y_c,
                               std::span<const double> u_kg_s, double from_s, double band_c, double dt_s);

}  // namespace hrsg::supervisor
