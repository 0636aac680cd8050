#pragma once
/// @file Online monitor of the whitened residual's noise level
/// (docs/reliability.md#t29: an online variance monitor alarms if sigma grows
/// by more than 10 %).
///
/// Why. The CUSUM's threshold is designed for z = eps / sigma_eps with the
/// derived sigma_dc of eps's white part. If the real noise is larger (a
/// thermocouple degrading, a noisier flow transmitter), the false-alarm rate
/// climbs fast: sigma 10 % low cuts the mean time between false alarms from
/// 30 days to about 3.5 days (docs/estimator.md#cusum-sensitivities). The
/// monitor estimates that sigma from the data and raises when it exceeds the
/// design's by a margin.
///
/// How. A leak or the model's slow mismatch shifts eps's mean, not its
/// sample-to-sample spread, so the monitor works on the first difference
/// d_k = eps_k - eps_{k-1} of consecutive accepted samples. For white eps of
/// sd sigma, d has sd sqrt(2) sigma and E|d| = 2 sigma / sqrt(pi), so
///
///   m_k = m_{k-1} + (min(|d_k|, L) - m_{k-1}) / N,   sigma_hat = m sqrt(pi) / 2,
///   ratio = sigma_hat / sigma_dc,
///
/// an exponentially weighted mean absolute difference over N = window_s / dt
/// samples. The clip L = clip_sd * sqrt(2) sigma_dc (4 sd of d: it changes
/// E|d| by less than 1e-4 relative) keeps one spike from moving m by more
/// than L / N. Mean absolute rather than squared differences: a heavy tail
/// (a transient the storage budget covers) weighs less.
///
/// Decision. After N updates (warm-up), raise when ratio > raise_ratio
/// (1.10), clear when ratio < clear_ratio (1.05). At rest the estimate's
/// relative sd is about 0.755 / sqrt(2N) (|d|'s coefficient of variation over
/// the EWMA's effective 2N - 1 samples), 0.9 % for N = 3600: a correct sigma
/// stays 10 sd below the raise level, and sigma 20 % high is raised within
/// about one window.
///
/// Scope. The caller feeds only samples where eps is expected to be white at
/// sigma_dc: at rest, where the storage-term budget is negligible
/// (LeakEstimator: sigma_eps,k within 5 % of its rest value). A gap or a
/// rejected sample only restarts the difference (the next accepted sample
/// has no predecessor); it does not reset the estimate.

#include <string>

namespace hrsg::estimators {

struct VarianceMonitorConfig {
  double window_s{3600.0};   ///< EWMA window N dt [s], 60..1e6: an hour, far beyond the loop's time constants
  double raise_ratio{1.10};  ///< raise when sigma_hat / sigma_dc exceeds this [-], > 1 (T29: 10 %)
  double clear_ratio{1.05};  ///< clear when below this [-], 1 < clear < raise (hysteresis)
  double clip_sd{4.0};       ///< clip of |d| in sd of d [-], 2..20

  std::string Validate() const;  ///< empty if valid, else "field: value (expected ...)"
};

enum class VarianceEvent { kNone, kRaised, kCleared };

struct VarianceStatus {
  bool ready{false};      ///< warmed up: at least N differences seen
  double sigma_hat{0.0};  ///< estimated sd of eps's white part [kg/s]
  double ratio{0.0};      ///< sigma_hat / sigma_dc [-] (0 until the first difference)
  bool high{false};       ///< raised and not yet cleared
  VarianceEvent event{VarianceEvent::kNone};
  long updates{0};        ///< differences fed so far
};

class VarianceMonitor {
 public:
  /// @param sigma_dc_kg_s the design sd of eps's white part (> 0);
  /// @param dt_s the sampling period (> 0). @throws std::invalid_argument for
  /// an invalid config or argument.
  VarianceMonitor(VarianceMonitorConfig config, double sigma_dc_kg_s, double dt_s);

  /// Feeds one accepted sample of eps [kg/s]. A non-finite value is treated
  /// as a break (Break()).
  VarianceStatus Update(double eps_kg_s);
  /// The next sample has no predecessor (gap, rejected input, a sample the
  /// caller does not feed).
  void Break() { has_prev_ = false; }
  void Reset();

  const VarianceStatus& status() const { return status_; }
  const VarianceMonitorConfig& config() const { return config_; }

 private:
  VarianceMonitorConfig config_;
  double sigma_dc_{1.0};
  double n_{1.0};     ///< window in samples
  double clip_{1.0};  ///< L [kg/s]
  double mean_abs_{0.0};
  double prev_{0.0};
  bool has_prev_{false};
  VarianceStatus status_;
};

const char* ToString(VarianceEvent e);

}  // namespace hrsg::estimators
