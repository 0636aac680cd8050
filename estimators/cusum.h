#pragma once
/// @file Page's one-sided CUSUM on a whitened, normalised residual, and the
/// design of its threshold from a target mean time between false alarms
/// (docs/estimator.md#cusum-threshold).
///
///   S_0 = 0,  S_k = max(0, S_{k-1} + z_k - kappa),  alarm at the first k with S_k > h,
///
/// z_k ~ N(0, 1) i.i.d. with no fault, N(delta, 1) after a change of delta
/// sigma; kappa = delta / 2 is the reference value. ARL0 = E_inf[T] is the
/// mean number of samples between false alarms (the detector restarts after
/// each alarm), ARL1 = E_delta[T] the mean delay for a change at the start
/// (CUSUM's worst case).

#include <string>

namespace hrsg::estimators {

/// How the threshold h is computed from the target ARL0.
enum class ThresholdMethod {
  /// Siegmund's approximation inverted by a fixed point (within ~0.03 of the
  /// exact h for ARL0 >= 1e3); closed form, no numerics.
  kSiegmund,
  /// Siegmund's h refined so that the exact zero-state ARL0 from Page's
  /// integral equation equals the target (default: the design is exact).
  kExact,
  /// Lorden's distribution-free bound: the LLR threshold lambda = ln ARL0, so
  /// h = ln(ARL0) / delta guarantees ARL0 >= target whatever the noise shape
  /// (longer delay: ~4 s more at delta = 1, ARL0 30 days).
  kLorden,
};

/// Siegmund's approximation of the zero-state ARL for z ~ N(mu, 1):
///   ARL(mu) = [exp(-2 D b) + 2 D b - 1] / (2 D^2),  D = mu - kappa,  b = h + 1.166
///   (b^2 for D = 0). Returns samples.
double SiegmundArl(double mu, double kappa, double h);

/// Inverse of SiegmundArl at mu = 0: the h with ARL0 = arl0_samples, from the
/// fixed point b <- ln(2 kappa^2 N0 + 1 + 2 kappa b) / (2 kappa), h = b - 1.166.
/// Requires kappa > 0, arl0_samples > 1; returns NaN otherwise. Floored at
/// 1e-3 (a shift so large that any positive h meets the target).
double SiegmundThreshold(double arl0_samples, double kappa);

/// Exact zero-state ARL by Page's integral equation
///   L(u) = 1 + L(0) Phi(-u - D) + int_0^h L(y) phi(y - u - D) dy,   D = mu - kappa,
/// solved by Nystrom on composite 8-point Gauss-Legendre panels (at least
/// `min_panels`, each no wider than 0.5 sigma); returns L(0) [samples], or
/// NaN for h <= 0 or a non-finite argument.
double ExactArl(double mu, double kappa, double h, int min_panels = 20);

/// The h with ExactArl(0, kappa, h) = arl0_samples (secant on ln ARL from
/// Siegmund's h, |relative ARL error| < 1e-9). 1e-3 if even that small an h
/// meets the target (kappa of several sigma); NaN for invalid arguments.
double ExactThreshold(double arl0_samples, double kappa);

/// Lorden's threshold for delta = 2 kappa: h = ln(arl0_samples) / delta.
double LordenThreshold(double arl0_samples, double kappa);

/// Threshold h for `method`.
double DesignThreshold(ThresholdMethod method, double arl0_samples, double kappa);

/// Design of a one-sided CUSUM: reference value and threshold.
struct CusumDesign {
  double kappa{0.5};  ///< reference value [sigma], = delta / 2
  double h{12.916};   ///< threshold [sigma]
  /// Design from the target ARL0 [samples] and the design shift delta
  /// [sigma] (> 0). NaN fields if the arguments are invalid.
  static CusumDesign FromTarget(double arl0_samples, double delta_sigma, ThresholdMethod method);
  std::string Validate() const;  ///< empty if kappa > 0, h > 0, both finite
};

/// Page's one-sided CUSUM. Never throws; a non-finite sample is ignored (the
/// statistic is left unchanged) and reported by the return value of Update.
class Cusum {
 public:
  /// @throws std::invalid_argument if design.Validate() fails.
  explicit Cusum(CusumDesign design);

  /// Outcome of one sample.
  struct Step {
    bool fed{false};       ///< false if z was not finite (statistic frozen)
    bool crossed{false};   ///< S exceeded h on this sample
    double statistic{0.0}; ///< S_k before any restart
  };
  /// S <- max(0, S + z - kappa); if S > h, reports a crossing and restarts at
  /// 0 when `restart_on_crossing` (the ARL convention).
  Step Update(double z, bool restart_on_crossing = true);
  void Reset() { s_ = 0.0; since_zero_ = 0; }

  double statistic() const { return s_; }
  /// Samples since S was last 0: the CUSUM's estimate of the change time is
  /// now - samples_since_zero().
  long samples_since_zero() const { return since_zero_; }
  const CusumDesign& design() const { return design_; }

 private:
  CusumDesign design_;
  double s_{0.0};
  long since_zero_{0};
};

}  // namespace hrsg::estimators
