// The false-alarm study's statistics (studies/false_alarm.h): Garwood's
// interval against closed forms, table values and the Poisson CDF it
// inverts, its coverage by simulation, the exposure a factor-2 test needs,
// the detector's warm-up against a real estimator, and the soak's
// `false_alarm` object.
#include "studies/false_alarm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <nlohmann/json.hpp>

#include "plant/reduced_model.h"
#include "studies/campaign.h"
#include "tests/support/files.h"

namespace hrsg::studies {
namespace {

constexpr double kDayS = 86400.0;

// P(X <= k) for X ~ Poisson(mu), summed term by term (no Boost): the
// function Garwood's limits invert.
double PoissonCdf(long k, double mu) {
  double term = std::exp(-mu), sum = term;
  for (long i = 1; i <= k; ++i) {
    term *= mu / static_cast<double>(i);
    sum += term;
  }
  return sum;
}

double PoissonPmf(long k, double mu) {
  return std::exp(static_cast<double>(k) * std::log(mu) - mu - std::lgamma(static_cast<double>(k) + 1.0));
}

bool Covers(long k, double mu) {
  const PoissonMeanInterval iv = GarwoodInterval(k, 0.95);
  return iv.lo <= mu && mu <= iv.hi;
}

TEST(Garwood, NoEventGivesTheClosedFormUpperLimit) {
  // k = 0: P(X = 0 | hi) = e^-hi = alpha / 2, so hi = -ln(alpha / 2).
  const PoissonMeanInterval iv = GarwoodInterval(0, 0.95);
  EXPECT_EQ(iv.lo, 0.0);
  EXPECT_NEAR(iv.hi, -std::log(0.025), 1e-12);
  EXPECT_NEAR(GarwoodInterval(0, 0.90).hi, -std::log(0.05), 1e-12);
  // The rate's upper limit over T is -ln(0.025) / T: 3.689 alarms in 30 days
  // of exposure without one.
  const FalseAlarmStudy s = AnalyseFalseAlarms(30.0 * kDayS, 30.0 * kDayS, 0, 30.0 * kDayS);
  EXPECT_NEAR(1.0 / s.mtbfa_lo_s, -std::log(0.025) / (30.0 * kDayS), 1e-18);
  EXPECT_TRUE(std::isinf(s.mtbfa_s));
  EXPECT_TRUE(std::isinf(s.mtbfa_hi_s));
}

TEST(Garwood, OneEventLowerLimitIsTheClosedForm) {
  // chi2 with 2 degrees of freedom is exponential: chi2_p(2) = -2 ln(1 - p).
  EXPECT_NEAR(GarwoodInterval(1, 0.95).lo, -std::log(0.975), 1e-12);
}

TEST(Garwood, MatchesIndependentlyComputedLimits) {
  // Exact 95 % limits of a Poisson mean to 4 decimals, as tables of them
  // give (computed for this test apart from Boost, by bisection on the
  // Poisson CDF in Python).
  struct Row {
    long k;
    double lo, hi;
  };
  for (const Row& r : {Row{1, 0.0253, 5.5716}, Row{2, 0.2422, 7.2247}, Row{5, 1.6235, 11.6683},
                       Row{10, 4.7954, 18.3904}, Row{20, 12.2165, 30.8884}}) {
    const PoissonMeanInterval iv = GarwoodInterval(r.k, 0.95);
    EXPECT_NEAR(iv.lo, r.lo, 1e-4) << r.k;
    EXPECT_NEAR(iv.hi, r.hi, 1e-4) << r.k;
  }
}

TEST(Garwood, LimitsInvertThePoissonCdf) {
  // The chi-square quantiles are the Poisson tail limits:
  // P(X <= k | hi) = alpha / 2 and P(X >= k | lo) = alpha / 2.
  for (long k = 0; k <= 60; ++k) {
    const PoissonMeanInterval iv = GarwoodInterval(k, 0.95);
    EXPECT_NEAR(PoissonCdf(k, iv.hi), 0.025, 1e-10) << k;
    if (k > 0) {
      EXPECT_NEAR(1.0 - PoissonCdf(k - 1, iv.lo), 0.025, 1e-10) << k;
    }
    EXPECT_LT(iv.lo, static_cast<double>(k) + 1e-12);
    EXPECT_GT(iv.hi, static_cast<double>(k));
  }
}

TEST(Garwood, RejectsBadArguments) {
  EXPECT_THROW(GarwoodInterval(-1), std::invalid_argument);
  EXPECT_THROW(GarwoodInterval(3, 1.0), std::invalid_argument);
  EXPECT_THROW(GarwoodInterval(3, 0.0), std::invalid_argument);
  EXPECT_THROW(GarwoodInterval(3, std::nan("")), std::invalid_argument);
}

TEST(Garwood, CoverageBySimulationIsAtLeast95PercentWithinMonteCarloError) {
  // Poisson counts at several means, seeded; the simulated coverage must
  // equal the exact coverage (the pmf summed over the counts whose interval
  // holds the mean) within 4 binomial standard errors, and the exact
  // coverage is at least 0.95 (Garwood is conservative).
  std::mt19937_64 rng(20261221);
  constexpr int kDraws = 20000;
  for (const double mu : {0.3, 2.0, 7.5, 25.0, 80.0}) {
    std::poisson_distribution<long> draw(mu);
    int covered = 0;
    for (int i = 0; i < kDraws; ++i) covered += Covers(draw(rng), mu);
    double exact = 0.0;
    for (long k = 0; k <= static_cast<long>(mu + 15.0 * std::sqrt(mu) + 30.0); ++k)
      if (Covers(k, mu)) exact += PoissonPmf(k, mu);
    const double simulated = static_cast<double>(covered) / kDraws;
    const double se = std::sqrt(exact * (1.0 - exact) / kDraws);
    EXPECT_GE(exact, 0.95) << mu;
    EXPECT_NEAR(simulated, exact, 4.0 * se) << mu;
    EXPECT_GE(simulated, 0.95 - 4.0 * std::sqrt(0.95 * 0.05 / kDraws)) << mu;
  }
}

TEST(FactorTwo, NormalApproximationIsItsClosedForm) {
  // z_0.975 = 1.959963985, z_0.8 = 0.841621234 (normal quantiles);
  // T = 30 d (z + z)^2 / (4 (1 - 1/sqrt 2)^2) = 686.2 days.
  const double zsum = 1.959963985 + 0.841621234;
  const double gap = 1.0 - 1.0 / std::sqrt(2.0);
  const double want = 30.0 * zsum * zsum / (4.0 * gap * gap);
  EXPECT_NEAR(ExposureToResolveFactor(30.0, 2.0), want, 1e-6);
  EXPECT_NEAR(want, 686.2, 0.05);
  // Linear in the target; a larger factor takes less.
  EXPECT_NEAR(ExposureToResolveFactor(60.0, 2.0), 2.0 * want, 1e-6);
  EXPECT_LT(ExposureToResolveFactor(30.0, 4.0), want);
  EXPECT_THROW(ExposureToResolveFactor(30.0, 1.0), std::invalid_argument);
  EXPECT_THROW(ExposureToResolveFactor(0.0, 2.0), std::invalid_argument);
}

TEST(FactorTwo, GarwoodPowerEqualsTheSimulatedRejectionRate) {
  // At the approximation's 686 days and a true MTBFA of 60 days: draw the
  // count, build the interval, count how often it excludes 30 days.
  const double t_days = ExposureToResolveFactor(30.0, 2.0);
  for (const double true_days : {60.0, 15.0, 30.0}) {
    const double power = GarwoodPower(t_days, true_days, 30.0);
    std::mt19937_64 rng(7);
    std::poisson_distribution<long> draw(t_days / true_days);
    constexpr int kDraws = 20000;
    int rejected = 0;
    for (int i = 0; i < kDraws; ++i) {
      // The MTBFA interval [T / hi, T / lo] (AnalyseFalseAlarms's) against 30 days.
      const PoissonMeanInterval iv = GarwoodInterval(draw(rng), 0.95);
      rejected += t_days / iv.hi > 30.0 || (iv.lo > 0.0 && t_days / iv.lo < 30.0);
    }
    const double se = std::sqrt(power * (1.0 - power) / kDraws);
    EXPECT_NEAR(static_cast<double>(rejected) / kDraws, power, 4.0 * se) << true_days;
    // Under the design itself the "power" is the test's size: at most 5 %.
    if (true_days == 30.0) {
      EXPECT_LE(power, 0.05);
    }
  }
}

TEST(FactorTwo, ExactExposureIsTheFirstWholeDayWithEnoughPowerOnBothSides) {
  const double t = ExactExposureToResolveFactor(30.0, 2.0, 1.0);
  ASSERT_TRUE(std::isfinite(t));
  EXPECT_EQ(t, std::round(t));
  EXPECT_GE(GarwoodPower(t, 60.0, 30.0), 0.8);
  EXPECT_GE(GarwoodPower(t, 15.0, 30.0), 0.8);
  const double before = t - 1.0;
  EXPECT_TRUE(GarwoodPower(before, 60.0, 30.0) < 0.8 || GarwoodPower(before, 15.0, 30.0) < 0.8);
  // The exact test is conservative: it needs more than the approximation.
  EXPECT_GT(t, ExposureToResolveFactor(30.0, 2.0));
}

TEST(FalseAlarmStudy, EstimateIntervalAndVerdict) {
  const double target = 30.0 * kDayS;
  // 4 alarms in 120 days: 30 days, [120 / 8.767, 120 / 1.090] days.
  const FalseAlarmStudy s = AnalyseFalseAlarms(120.0 * kDayS, 120.0 * kDayS, 4, target);
  EXPECT_DOUBLE_EQ(s.mtbfa_s, 30.0 * kDayS);
  EXPECT_DOUBLE_EQ(s.mtbfa_lo_s, 120.0 * kDayS / GarwoodInterval(4).hi);
  EXPECT_DOUBLE_EQ(s.mtbfa_hi_s, 120.0 * kDayS / GarwoodInterval(4).lo);
  EXPECT_EQ(s.verdict, MtbfaVerdict::kConsistent);
  // No alarm: consistent until T / 3.689 passes 30 days (110.7 days).
  EXPECT_EQ(AnalyseFalseAlarms(110.0 * kDayS, 110.0 * kDayS, 0, target).verdict, MtbfaVerdict::kConsistent);
  EXPECT_EQ(AnalyseFalseAlarms(111.0 * kDayS, 111.0 * kDayS, 0, target).verdict, MtbfaVerdict::kLongerThanDesigned);
  // 20 alarms in 100 days: [3.24, 8.19] days, all below the target.
  const FalseAlarmStudy many = AnalyseFalseAlarms(100.0 * kDayS, 100.0 * kDayS, 20, target);
  EXPECT_EQ(many.verdict, MtbfaVerdict::kShorterThanDesigned);
  EXPECT_NEAR(many.mtbfa_hi_s / kDayS, 100.0 / 12.2165, 1e-3);
  EXPECT_STREQ(ToString(many.verdict), "shorter_than_designed");
  EXPECT_THROW(AnalyseFalseAlarms(1.0, 2.0, 0, target), std::invalid_argument);
  EXPECT_THROW(AnalyseFalseAlarms(1.0, 0.0, 0, target), std::invalid_argument);
  EXPECT_THROW(AnalyseFalseAlarms(1.0, 1.0, -1, target), std::invalid_argument);
}

TEST(DetectorWarmup, EqualsTheSamplesARealEstimatorTakesBeforeItFeedsTheCusum) {
  // A steady, valid input at the nominal point: count the samples before the
  // estimator's first kOk (the first fed to the CUSUM).
  const estimators::LeakEstimatorConfig cfg = estimators::LeakEstimatorConfigFor("truth");
  estimators::LeakEstimator est(cfg);
  const plant::ReducedModel model(cfg.residual.model);
  const double x2 = model.SteadyState({0.85, 65.0, 530.0, 495.0, 0.0}).x2_c;
  int warming = 0;
  for (int k = 0; k < 1000; ++k) {
    const auto o = est.Update({static_cast<double>(k), 1.0, x2, 495.0, 65.0, 0.85, true});
    if (o.status == estimators::EstimatorStatus::kOk) break;
    ASSERT_EQ(o.status, estimators::EstimatorStatus::kWarmingUp) << k;
    ++warming;
  }
  EXPECT_EQ(DetectorWarmupS(cfg), warming * cfg.residual.dt_s);
  EXPECT_EQ(DetectorWarmupS(cfg), 104.0);
}

TEST(SoakFalseAlarm, TheSoakReportsItsOwnCountsAndKeepsItsOtherKeys) {
  // One short day (0.02 d = 1728 s): the study is the statistics of the
  // soak's own count over the day less the warm-up, and soak.json keeps its
  // keys in their order, `false_alarm` appended.
  test_support::ScratchDir scratch("hrsg_false_alarm_test");
  SoakOptions o;
  o.days = 0.02;
  o.seed = 5;
  o.threads = 1;
  o.out_dir = (scratch.path() / "soak").string();
  const SoakReport rep = RunSoak(o);
  const estimators::LeakEstimatorConfig cfg = estimators::LeakEstimatorConfigFor(o.plant);
  const FalseAlarmStudy want =
      AnalyseFalseAlarms(1728.0, 1728.0 - DetectorWarmupS(cfg), rep.leak_alarms, 30.0 * kDayS);
  EXPECT_EQ(rep.false_alarm.alarms, rep.leak_alarms);
  EXPECT_DOUBLE_EQ(rep.false_alarm.exposure_s, want.exposure_s);
  EXPECT_DOUBLE_EQ(rep.false_alarm.mtbfa_lo_s, want.mtbfa_lo_s);
  const auto j = nlohmann::ordered_json::parse(test_support::Slurp(scratch.path() / "soak" / "soak.json"));
  std::vector<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  const std::vector<std::string> old_keys{"days", "seed", "policy", "plant", "annunciated_alarms", "alarms_per_day",
                                          "max_alarms_per_10min", "floods", "chattering_episodes", "alarms_by_kind",
                                          "false_leak_alarms", "design_leak_alarms_per_day", "switches",
                                          "switches_per_hour", "switch_chattering_episodes", "invalid_u_steps",
                                          "invariant_violations", "steps", "rss_mib", "false_alarm"};
  EXPECT_EQ(keys, old_keys);
  const auto& f = j.at("false_alarm");
  EXPECT_EQ(f.at("alarms"), rep.leak_alarms);
  EXPECT_DOUBLE_EQ(f.at("exposure_days").get<double>(), want.exposure_s / kDayS);
  EXPECT_DOUBLE_EQ(f.at("interval_95_days")[0].get<double>(), want.mtbfa_lo_s / kDayS);
  EXPECT_EQ(f.at("design_target_days"), 30.0);
  if (rep.leak_alarms == 0) {
    EXPECT_TRUE(f.at("mtbfa_days").is_null());
    EXPECT_EQ(f.at("interval_95_days")[1], "Infinity");
  }
  EXPECT_EQ(f.at("verdict"), ToString(want.verdict));
  EXPECT_NE(test_support::Slurp(scratch.path() / "soak" / "soak.md").find("False-alarm study: "), std::string::npos);
}

}  // namespace
}  // namespace hrsg::studies
