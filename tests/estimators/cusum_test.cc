// Tests of estimators/cusum.h: the check values of docs/estimator.md#cusum-design
// and a Monte Carlo calibration ladder of the threshold formula (T24).
#include "estimators/cusum.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace hrsg::estimators {
namespace {

TEST(CusumArl, ExactMatchesPublishedCheckValues) {
  // Page's integral equation, kappa = 0.5 (docs/estimator.md#cusum-checks).
  EXPECT_NEAR(ExactArl(0.0, 0.5, 4.0), 335.4, 0.05);
  EXPECT_NEAR(ExactArl(1.0, 0.5, 4.0), 8.38, 0.005);
  EXPECT_NEAR(ExactArl(0.0, 0.5, 5.0), 930.9, 0.05);
  EXPECT_NEAR(ExactArl(1.0, 0.5, 5.0), 10.38, 0.005);
}

TEST(CusumArl, ExactIsConvergedInTheQuadrature) {
  for (double h : {4.0, 12.916}) {
    const double coarse = ExactArl(0.0, 0.5, h, 20), fine = ExactArl(0.0, 0.5, h, 80);
    EXPECT_NEAR(coarse / fine, 1.0, 1e-6) << h;
  }
}

TEST(CusumThreshold, SiegmundInversionReproducesWorkedExample) {
  // 30 days at 1 s, delta = 1 sigma (kappa 0.5): h = 12.91, ARL1 = 26.1 s (Siegmund).
  const double n0 = 2.592e6;
  const double h = SiegmundThreshold(n0, 0.5);
  EXPECT_NEAR(h, 12.91, 0.005);
  EXPECT_NEAR(SiegmundArl(0.0, 0.5, h), n0, 1e-6 * n0);  // the fixed point inverts exactly
  EXPECT_NEAR(SiegmundArl(1.0, 0.5, h), 26.1, 0.05);
}

TEST(CusumThreshold, ExactRefinementReproducesWorkedExample) {
  const double n0 = 2.592e6;
  const double h = ExactThreshold(n0, 0.5);
  EXPECT_NEAR(h, 12.916, 0.0015);
  EXPECT_NEAR(ExactArl(0.0, 0.5, h) / n0, 1.0, 1e-6);
  EXPECT_NEAR(ExactArl(1.0, 0.5, h), 26.2, 0.05);  // detection delay at the design shift
}

TEST(CusumThreshold, TableRowsOfSection53) {
  // (kappa, N0) -> h Siegmund, h exact, delay at delta = 2 kappa.
  struct Row { double kappa, n0, h_s, h_e, delay; };
  for (const Row& r : {Row{0.25, 2.592e6, 24.21, 24.21, 93.5}, Row{0.5, 5.184e6, 13.60, 13.61, 27.6},
                       Row{1.0, 2.592e6, 6.57, 6.59, 7.3}}) {
    EXPECT_NEAR(SiegmundThreshold(r.n0, r.kappa), r.h_s, 0.006) << r.kappa;
    const double he = ExactThreshold(r.n0, r.kappa);
    EXPECT_NEAR(he, r.h_e, 0.006) << r.kappa;
    EXPECT_NEAR(ExactArl(2.0 * r.kappa, r.kappa, he), r.delay, 0.06) << r.kappa;
  }
}

TEST(CusumThreshold, LordenBoundHoldsAndCostsDelay) {
  const double n0 = 2.592e6;
  const double h = LordenThreshold(n0, 0.5);
  EXPECT_NEAR(h, 14.77, 0.005);
  const double arl0 = ExactArl(0.0, 0.5, h);
  EXPECT_GT(arl0, n0);                      // the guarantee
  EXPECT_NEAR(arl0 / 1.65e7, 1.0, 0.02);    // ~190 days (docs/estimator.md#cusum-worked-example, step 5)
  EXPECT_NEAR(ExactArl(1.0, 0.5, h), 29.9, 0.1);
}

TEST(CusumThreshold, InvalidArgumentsGiveNaN) {
  EXPECT_TRUE(std::isnan(SiegmundThreshold(1e4, 0.0)));
  EXPECT_TRUE(std::isnan(SiegmundThreshold(0.5, 0.5)));
  EXPECT_TRUE(std::isnan(ExactThreshold(std::nan(""), 0.5)));
  EXPECT_TRUE(std::isnan(ExactArl(0.0, 0.5, -1.0)));
  EXPECT_FALSE(CusumDesign::FromTarget(1e4, -1.0, ThresholdMethod::kExact).Validate().empty());
  EXPECT_THROW(Cusum(CusumDesign{0.5, std::nan("")}), std::invalid_argument);
}

TEST(Cusum, RecursionAndChangeTime) {
  Cusum c(CusumDesign{0.5, 2.0});
  EXPECT_FALSE(c.Update(0.2).crossed);  // max(0, 0.2 - 0.5) = 0
  EXPECT_EQ(c.statistic(), 0.0);
  EXPECT_DOUBLE_EQ(c.Update(1.5).statistic, 1.0);
  EXPECT_EQ(c.samples_since_zero(), 1);
  EXPECT_DOUBLE_EQ(c.Update(1.0).statistic, 1.5);
  const auto s = c.Update(1.5);  // 2.5 > 2: alarm, restart
  EXPECT_TRUE(s.crossed);
  EXPECT_DOUBLE_EQ(s.statistic, 2.5);
  EXPECT_EQ(c.statistic(), 0.0);
  // A non-finite sample is not fed and leaves the statistic alone.
  c.Update(2.0);
  const auto n = c.Update(std::nan(""));
  EXPECT_FALSE(n.fed);
  EXPECT_DOUBLE_EQ(c.statistic(), 1.5);
}

/// Mean run length of the CUSUM (restarting at each alarm) on i.i.d. N(0, 1).
double MonteCarloArl0(double kappa, double h, int alarms, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Cusum c(CusumDesign{kappa, h});
  long samples = 0;
  for (int a = 0; a < alarms;) {
    ++samples;
    if (c.Update(normal(rng)).crossed) ++a;
  }
  return static_cast<double>(samples) / alarms;
}

// T24 ladder: thresholds from the formula (Siegmund, the cheapest one) give the
// design ARL0 within +-15 % over >= 1000 runs (fixed seeds).
TEST(CusumMonteCarlo, SiegmundThresholdMeetsDesignArl0) {
  struct Case { double n0; int runs; std::uint64_t seed; };
  for (const Case& k : {Case{1e3, 4000, 20240601}, Case{1e4, 1000, 20240602}}) {
    const double h = SiegmundThreshold(k.n0, 0.5);
    const double arl = MonteCarloArl0(0.5, h, k.runs, k.seed);
    // Standard error of the mean of a near-geometric run length: ARL / sqrt(runs).
    EXPECT_NEAR(arl / k.n0, 1.0, 0.15) << "design " << k.n0 << " h " << h << " MC " << arl;
    RecordProperty("arl0_design_" + std::to_string(static_cast<int>(k.n0)), std::to_string(arl));
  }
}

TEST(CusumMonteCarlo, ExactThresholdMeetsDesignArl0AtOtherKappa) {
  const double n0 = 1e4, kappa = 1.0;
  const double h = ExactThreshold(n0, kappa);
  EXPECT_NEAR(MonteCarloArl0(kappa, h, 1000, 7) / n0, 1.0, 0.15);
}

// The ARL1 at the design shift from the integral equation agrees with simulation.
TEST(CusumMonteCarlo, DelayAtDesignShiftMatchesIntegralEquation) {
  const double h = ExactThreshold(2.592e6, 0.5);
  std::mt19937_64 rng(42);
  std::normal_distribution<double> normal(1.0, 1.0);
  double total = 0.0;
  const int runs = 4000;
  for (int r = 0; r < runs; ++r) {
    Cusum c(CusumDesign{0.5, h});
    long k = 0;
    while (!c.Update(normal(rng)).crossed) ++k;
    total += static_cast<double>(k + 1);
  }
  EXPECT_NEAR(total / runs, ExactArl(1.0, 0.5, h), 0.5);  // sd of delay ~6 s: se ~0.1 s
}

}  // namespace
}  // namespace hrsg::estimators
