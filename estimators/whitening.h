#pragma once
/// @file Whitening of a coloured residual by an autoregressive model.
///
///   r_k = sum_{i=1..p} a_i r_{k-i} + e_k,   e_k white, Var(e_k) = sigma_e^2
///   whitening filter  A(q) = 1 - sum a_i q^-i,   e_k = A(q) r_k,
///   DC gain           G_w(0) = A(1) = 1 - sum a_i.
///
/// A constant shift f of r appears in e as G_w(0) f, so e_k / G_w(0) is the
/// whitened residual in the units of r, with long-run ("DC-equivalent")
/// standard deviation sigma_dc = sigma_e / |G_w(0)| per sample: the noise
/// level a mean-shift detector actually sees (docs/estimator.md#cusum-shift).

#include <deque>
#include <span>
#include <string>
#include <vector>

namespace hrsg::estimators {

struct ArModel {
  std::vector<double> a;             ///< a_1..a_p (empty: white, A(q) = 1)
  double innovation_variance{1.0};   ///< sigma_e^2 [units of r squared]
  double dc_gain() const;            ///< A(1) = 1 - sum a_i
  /// sigma_e / |A(1)|: long-run standard deviation of r's mean per sample.
  double dc_equivalent_sd() const;
  std::string Validate() const;      ///< empty if finite, variance > 0, A(1) > 0
};

/// Levinson-Durbin on an autocovariance sequence acov[0..p] (acov[0] > 0):
/// the order-p best linear predictor. Returns an empty model with variance
/// acov[0] if the sequence is too short; stops early (lower order) if the
/// prediction-error variance stops being positive.
ArModel ArFromAutocovariance(std::span<const double> acov, int order);

/// Yule-Walker fit of an AR(order) model to fault-free data (mean removed,
/// biased autocovariance estimator, which keeps the model stable).
ArModel FitAr(std::span<const double> data, int order);

/// Biased sample autocovariance of `data` at lags 0..max_lag, mean removed.
std::vector<double> SampleAutocovariance(std::span<const double> data, int max_lag);

/// Applies A(q) to a stream. The first p samples after a Reset only fill the
/// history (no output): no whitened value is ever made from missing data.
class ArWhitener {
 public:
  explicit ArWhitener(ArModel model = {});
  /// Pushes r_k; returns true and sets *e when the history is full.
  bool Push(double r, double* e);
  void Reset() { history_.clear(); }
  bool ready() const { return history_.size() >= model_.a.size(); }
  const ArModel& model() const { return model_; }

 private:
  ArModel model_;
  std::deque<double> history_;  ///< newest first, at most p values
};

}  // namespace hrsg::estimators
