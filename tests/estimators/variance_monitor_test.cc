// The residual-noise monitor (docs/reliability.md T29) on synthetic residuals
// whose sd is known: unbiased and quiet at the design sd (its spread as the
// header predicts), raised within about a window when sd grows 20 %, silent
// at +5 % (between clear and raise), cleared when it comes back; blind to a
// mean shift (a leak, a slow mismatch) and nearly so to one spike; a break
// starts a new difference; bad configurations refused by name. Also T29's
// "predicted ARL0 if sigma were 10 % low" for this design, where the
// mismatch budget dominates sigma_eps.
#include "estimators/variance_monitor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <vector>

#include "estimators/cusum.h"
#include "estimators/leak_estimator.h"

namespace hrsg::estimators {
namespace {

constexpr double kSigma = 0.005;  // kg/s, about the truth plant's sigma_dc
constexpr double kDt = 1.0;

struct Trace {
  std::vector<double> ratio;  ///< once ready
  int raised{0}, cleared{0};
  long first_raise{-1};
};

/// Feeds `n` samples of N(mean(k), (sd_of(k))^2) from `seed`.
template <class Mean, class Sd>
Trace Feed(VarianceMonitor& m, long n, unsigned seed, Mean mean, Sd sd_of) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Trace t;
  for (long k = 0; k < n; ++k) {
    const VarianceStatus s = m.Update(mean(k) + sd_of(k) * g(rng));
    if (s.ready) t.ratio.push_back(s.ratio);
    if (s.event == VarianceEvent::kRaised) {
      ++t.raised;
      if (t.first_raise < 0) t.first_raise = k;
    }
    if (s.event == VarianceEvent::kCleared) ++t.cleared;
  }
  return t;
}

auto Const(double v) {
  return [v](long) { return v; };
}

TEST(VarianceMonitor, UnbiasedAndQuietAtTheDesignSigmaWithThePredictedSpread) {
  VarianceMonitor m({}, kSigma, kDt);
  const Trace t = Feed(m, 400000, 29, Const(0.0), Const(kSigma));
  EXPECT_EQ(t.raised, 0);
  // Mean over the run within 0.5 % of 1; every sample within 5 %.
  double sum = 0.0, lo = 1e9, hi = 0.0;
  for (double r : t.ratio) sum += r, lo = std::min(lo, r), hi = std::max(hi, r);
  EXPECT_NEAR(sum / static_cast<double>(t.ratio.size()), 1.0, 0.005);
  EXPECT_GT(lo, 0.95);
  EXPECT_LT(hi, 1.05);
  // Spread of the estimate, sampled once per window (nearly independent):
  // about 0.755 / sqrt(2 N) = 0.89 %, |d|'s lag-1 correlation adds a little.
  std::vector<double> every;
  for (size_t i = 0; i < t.ratio.size(); i += 3600) every.push_back(t.ratio[i]);
  double mean = 0.0, ss = 0.0;
  for (double r : every) mean += r;
  mean /= static_cast<double>(every.size());
  for (double r : every) ss += (r - mean) * (r - mean);
  const double sd = std::sqrt(ss / static_cast<double>(every.size() - 1));
  std::printf("ratio at the design sigma: mean %.4f, sd %.4f over %zu windows (predicted ~0.0089)\n", mean, sd,
              every.size());
  EXPECT_GT(sd, 0.005);
  EXPECT_LT(sd, 0.015);
}

TEST(VarianceMonitor, RaisedWithinAboutAWindowAt20PercentSilentAt5PercentClearedOnReturn) {
  VarianceMonitor m({}, kSigma, kDt);
  Feed(m, 10000, 1, Const(0.0), Const(kSigma));
  const Trace up = Feed(m, 20000, 2, Const(0.0), Const(1.2 * kSigma));
  EXPECT_EQ(up.raised, 1);
  // The EWMA needs ln((1.2 - 1) / (1.2 - 1.1)) N = 0.69 N to cross 1.10.
  EXPECT_GT(up.first_raise, 1800);
  EXPECT_LT(up.first_raise, 4000) << up.first_raise;
  EXPECT_NEAR(up.ratio.back(), 1.2, 0.03);
  const Trace down = Feed(m, 20000, 3, Const(0.0), Const(kSigma));
  EXPECT_EQ(down.cleared, 1);
  EXPECT_FALSE(m.status().high);

  VarianceMonitor n({}, kSigma, kDt);
  const Trace five = Feed(n, 100000, 4, Const(0.0), Const(1.05 * kSigma));
  EXPECT_EQ(five.raised, 0);
  EXPECT_NEAR(five.ratio.back(), 1.05, 0.03);
}

TEST(VarianceMonitor, BlindToAMeanShiftAndNearlyToASpike) {
  VarianceMonitor plain({}, kSigma, kDt), leak({}, kSigma, kDt), spike({}, kSigma, kDt);
  const Trace a = Feed(plain, 20000, 7, Const(0.0), Const(kSigma));
  // A 0.05 kg/s step (10 sigma) at 10000 s plus a slow drift: one clipped difference.
  const Trace b = Feed(leak, 20000, 7, [](long k) { return (k >= 10000 ? 0.05 : 0.0) + 1e-6 * static_cast<double>(k); },
                       Const(kSigma));
  // One sample 1000 sigma off.
  const Trace c = Feed(spike, 20000, 7, [](long k) { return k == 10000 ? 1000.0 * kSigma : 0.0; }, Const(kSigma));
  ASSERT_EQ(a.ratio.size(), b.ratio.size());
  double worst_b = 0.0, worst_c = 0.0;
  for (size_t i = 0; i < a.ratio.size(); ++i) {
    worst_b = std::max(worst_b, std::abs(b.ratio[i] - a.ratio[i]));
    worst_c = std::max(worst_c, std::abs(c.ratio[i] - a.ratio[i]));
  }
  // A clipped difference moves m by at most L / N: 4 sqrt(2) sigma / 3600 on
  // m, times sqrt(pi) / 2 on the ratio (0.28 %); a spike makes two.
  const double one = 4.0 * std::sqrt(2.0) / 3600.0 * std::sqrt(M_PI) / 2.0;
  EXPECT_LE(worst_b, 1.01 * one + 1e-4) << worst_b;
  EXPECT_LE(worst_c, 2.01 * one) << worst_c;
  EXPECT_EQ(b.raised + c.raised, 0);
}

TEST(VarianceMonitor, ABreakStartsANewDifference) {
  VarianceMonitor m({}, kSigma, kDt);
  m.Update(0.0);
  EXPECT_EQ(m.Update(0.001).updates, 1);
  m.Break();
  EXPECT_EQ(m.Update(5.0).updates, 1);  // no difference across the break
  EXPECT_EQ(m.Update(std::nan("")).updates, 1);
  EXPECT_EQ(m.Update(5.0).updates, 1);  // a non-finite sample is a break too
  EXPECT_EQ(m.Update(5.001).updates, 2);
  EXPECT_NEAR(m.status().sigma_hat, 0.001 * std::sqrt(M_PI) / 2.0, 1e-15);
  EXPECT_FALSE(m.status().ready);
}

TEST(VarianceMonitor, RefusesBadConfigurationsByName) {
  auto error = [](VarianceMonitorConfig c) { return c.Validate(); };
  VarianceMonitorConfig c;
  EXPECT_EQ(error(c), "");
  c.window_s = 10.0;
  EXPECT_NE(error(c).find("window_s: 10"), std::string::npos);
  c = {};
  c.raise_ratio = 1.0;
  EXPECT_NE(error(c).find("raise_ratio: 1"), std::string::npos);
  c = {};
  c.clear_ratio = 1.2;
  EXPECT_NE(error(c).find("clear_ratio: 1.2"), std::string::npos);
  c = {};
  c.clip_sd = 1.0;
  EXPECT_NE(error(c).find("clip_sd: 1"), std::string::npos);
  EXPECT_THROW(VarianceMonitor({}, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(VarianceMonitor({}, kSigma, 0.0), std::invalid_argument);
  LeakEstimatorConfig lc = LeakEstimatorConfigFor("truth");
  lc.variance_rest_gate = 0.9;
  EXPECT_NE(lc.Validate().find("variance_rest_gate: 0.9"), std::string::npos) << lc.Validate();
}

// T29's "predicted ARL0 if sigma were 10 % low", for this design. z =
// eps / sigma_eps with sigma_eps = sqrt(sigma_dc^2 + sigma_mm^2 + ...): the
// white part has sd s = sigma_dc / sigma_eps < 1 in z. If it is 10 % larger
// than derived, z's noise has sd 1.1 s, and Page's ARL0 is ExactArl(0, kappa /
// (1.1 s), h / (1.1 s)) in units of that sd. The noise monitor matters here
// for the sensors' health more than for the false-alarm rate.
TEST(VarianceMonitor, PredictedArl0IfSigmaWere10PercentLow) {
  const LeakEstimator est(LeakEstimatorConfigFor("truth"));
  const double s = est.noise_model().dc_sd_kg_s / est.noise_model().whitened_sd_kg_s;
  const CusumDesign& d = est.design();
  const double design = ExactArl(0.0, d.kappa, d.h);
  // Beyond ~1e12 samples the integral equation's solve loses its digits;
  // Siegmund's closed form is enough to say "never" there.
  const double as_derived = SiegmundArl(0.0, d.kappa / s, d.h / s);
  const double low10 = SiegmundArl(0.0, d.kappa / (1.1 * s), d.h / (1.1 * s));
  const double all_noise_low10 = ExactArl(0.0, d.kappa / 1.1, d.h / 1.1);
  std::printf("sigma_dc %.5f, sigma_eps %.5f kg/s (s = %.3f); ARL0: design %.3g, noise as derived %.3g, "
              "noise 10 %% above derived %.3g; had sigma_eps been all noise, 10 %% low: %.3g samples\n",
              est.noise_model().dc_sd_kg_s, est.noise_model().whitened_sd_kg_s, s, design, as_derived, low10,
              all_noise_low10);
  EXPECT_NEAR(design, LeakEstimatorConfigFor("truth").target_arl0_samples, 1e-6 * design);
  // The mismatch budget makes the design conservative, and a 10 % rise of the
  // noise keeps it above the 30-day target; without the budget it would not.
  EXPECT_GT(as_derived, 1e6 * design);
  EXPECT_GT(low10, 1e6 * design);
  EXPECT_LT(all_noise_low10, 0.5 * design);
  EXPECT_GT(all_noise_low10, 0.05 * design);  // about 3 days, as docs/estimator.md#cusum-sensitivities has for its design
}

}  // namespace
}  // namespace hrsg::estimators
