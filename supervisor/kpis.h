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

/// The KPIs of ControlKpis accumulated one sample at a time, in constant
/// memory (a replay of a month's record keeps no per-step series): the
/// window (from_s, band_c) and the step dt_s are fixed up front. The same
/// arithmetic, in the same order, as ComputeControlKpis over the whole
/// series, which is built on it: the two give the same bits.
class KpiAccumulator {
 public:
  /// @throws std::invalid_argument if dt_s <= 0.
  KpiAccumulator(double from_s, double band_c, double dt_s);
  /// One control step's sample: time, set point, outlet, applied command.
  void Add(double t_s, double r_c, double y_c, double u_kg_s);
  /// The KPIs of the samples added so far.
  ControlKpis Result() const;

 private:
  double from_s_, band_c_, dt_s_;
  ControlKpis k_;
  double u_mean_{0.0}, u_m2_{0.0};  // Welford
  double last_outside_t_{-1.0};
  bool any_outside_{false}, last_sample_outside_{false};
};

/// All spans have one entry per control step at t_s[k] = k dt_s (held over
/// [t_k, t_k + dt)). @throws std::invalid_argument on size mismatch or dt <= 0.
ControlKpis ComputeControlKpis(std::span<const double> t_s, std::span<const double> r_c, std::span<const double> y_c,
                               std::span<const double> u_kg_s, double from_s, double band_c, double dt_s);

}  // namespace hrsg::supervisor
