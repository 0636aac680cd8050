#include "studies/false_alarm.h"

#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/poisson.hpp>

namespace hrsg::studies {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDayS = 86400.0;
// The factor-2 question of the design review: a rate twice or half the
// design's must be told apart from it ...
constexpr double kResolveFactor = 2.0;
// ... by a two-sided test at the conventional 5 % level with 80 % power
// (Cohen's convention for the power of a planned study).
constexpr double kResolveAlpha = 0.05;
constexpr double kResolvePower = 0.8;

bool ValidConfidence(double c) { return std::isfinite(c) && c > 0.0 && c < 1.0; }

double ChiSquaredQuantile(double nu, double p) {
  return boost::math::quantile(boost::math::chi_squared_distribution<double>(nu), p);
}

}  // namespace

PoissonMeanInterval GarwoodInterval(long k, double confidence) {
  if (k < 0) throw std::invalid_argument("GarwoodInterval: count " + std::to_string(k) + " (expected >= 0)");
  if (!ValidConfidence(confidence))
    throw std::invalid_argument("GarwoodInterval: confidence " + std::to_string(confidence) + " (expected in (0, 1))");
  const double alpha = 1.0 - confidence;
  const double nu = 2.0 * static_cast<double>(k);
  PoissonMeanInterval iv;
  iv.lo = k == 0 ? 0.0 : ChiSquaredQuantile(nu, alpha / 2.0) / 2.0;
  iv.hi = ChiSquaredQuantile(nu + 2.0, 1.0 - alpha / 2.0) / 2.0;
  return iv;
}

const char* ToString(MtbfaVerdict v) {
  switch (v) {
    case MtbfaVerdict::kConsistent: return "consistent";
    case MtbfaVerdict::kShorterThanDesigned: return "shorter_than_designed";
    case MtbfaVerdict::kLongerThanDesigned: return "longer_than_designed";
  }
  return "consistent";
}

double ExposureToResolveFactor(double target, double factor, double alpha, double power) {
  if (!(std::isfinite(target) && target > 0.0) || !(std::isfinite(factor) && factor > 1.0) ||
      !ValidConfidence(alpha) || !ValidConfidence(power))
    throw std::invalid_argument("ExposureToResolveFactor: expected target > 0, factor > 1, alpha and power in (0, 1)");
  const boost::math::normal_distribution<double> z;
  const double zsum = boost::math::quantile(z, 1.0 - alpha / 2.0) + boost::math::quantile(z, power);
  const double gap = 1.0 - 1.0 / std::sqrt(factor);
  return target * zsum * zsum / (4.0 * gap * gap);
}

double GarwoodPower(double exposure, double true_mtbfa, double target, double confidence) {
  if (!(exposure > 0.0) || !(true_mtbfa > 0.0) || !(target > 0.0) || !ValidConfidence(confidence))
    throw std::invalid_argument("GarwoodPower: expected positive exposure, MTBFA and target, confidence in (0, 1)");
  const double half_alpha = (1.0 - confidence) / 2.0;
  const double mean = exposure / true_mtbfa;
  const double m0 = exposure / target;  // the count the design expects
  // The MTBFA interval [T / hi(k), T / lo(k)] excludes the target exactly
  // when the mean's interval excludes m0. Garwood's limits invert the Poisson
  // tails (P(X <= k | hi) = P(X >= k | lo) = alpha / 2, both monotone in the
  // mean), so hi(k) < m0 <=> P(X <= k | m0) < alpha / 2 and lo(k) > m0 <=>
  // P(X >= k | m0) < alpha / 2: the test rejects for k <= a and for k >= b,
  // found from the tails at m0 without a quantile per count.
  const boost::math::poisson_distribution<double> at_target(m0), counts(mean);
  long a = -1;  // largest k with P(X <= k | m0) < alpha / 2 (-1: none)
  while (boost::math::cdf(at_target, static_cast<double>(a + 1)) < half_alpha) ++a;
  long b = 1;   // smallest k >= 1 with P(X >= k | m0) < alpha / 2
  while (boost::math::cdf(boost::math::complement(at_target, static_cast<double>(b - 1))) >= half_alpha) ++b;
  double power = 0.0;
  if (a >= 0) power += boost::math::cdf(counts, static_cast<double>(a));
  power += boost::math::cdf(boost::math::complement(counts, static_cast<double>(b - 1)));
  return power;
}

double ExactExposureToResolveFactor(double target, double factor, double step, double alpha, double power) {
  const double approx = ExposureToResolveFactor(target, factor, alpha, power);
  if (!(std::isfinite(step) && step > 0.0)) throw std::invalid_argument("ExactExposureToResolveFactor: step must be > 0");
  const double confidence = 1.0 - alpha;
  for (double t = step; t <= 10.0 * approx; t += step)
    if (GarwoodPower(t, target * factor, target, confidence) >= power &&
        GarwoodPower(t, target / factor, target, confidence) >= power)
      return t;
  return kInf;
}

double DetectorWarmupS(const estimators::LeakEstimatorConfig& config) {
  const estimators::ResidualConfig& r = config.residual;
  const double filter_samples = std::ceil(r.warmup_filter_taus * r.filter_tau_s / r.dt_s);
  return (filter_samples + static_cast<double>(r.ar_order)) * r.dt_s;
}

FalseAlarmStudy AnalyseFalseAlarms(double simulated_s, double exposure_s, long alarms, double design_target_s,
                                   double confidence) {
  if (!(std::isfinite(exposure_s) && exposure_s > 0.0) || !(simulated_s >= exposure_s) || alarms < 0 ||
      !(std::isfinite(design_target_s) && design_target_s > 0.0))
    throw std::invalid_argument("AnalyseFalseAlarms: expected 0 < exposure <= simulated time, alarms >= 0, target > 0");
  FalseAlarmStudy s;
  s.simulated_s = simulated_s;
  s.exposure_s = exposure_s;
  s.alarms = alarms;
  s.confidence = confidence;
  s.design_target_s = design_target_s;
  const PoissonMeanInterval iv = GarwoodInterval(alarms, confidence);
  s.mtbfa_s = alarms == 0 ? kInf : exposure_s / static_cast<double>(alarms);
  s.mtbfa_lo_s = exposure_s / iv.hi;
  s.mtbfa_hi_s = iv.lo > 0.0 ? exposure_s / iv.lo : kInf;
  if (s.mtbfa_hi_s < design_target_s) s.verdict = MtbfaVerdict::kShorterThanDesigned;
  else if (s.mtbfa_lo_s > design_target_s) s.verdict = MtbfaVerdict::kLongerThanDesigned;
  else s.verdict = MtbfaVerdict::kConsistent;
  s.exposure_for_factor2_s = ExposureToResolveFactor(design_target_s, kResolveFactor, kResolveAlpha, kResolvePower);
  s.power_for_factor2 = GarwoodPower(s.exposure_for_factor2_s, kResolveFactor * design_target_s, design_target_s,
                                     1.0 - kResolveAlpha);
  s.exact_exposure_for_factor2_s =
      ExactExposureToResolveFactor(design_target_s, kResolveFactor, kDayS, kResolveAlpha, kResolvePower);
  return s;
}

nlohmann::ordered_json FalseAlarmJson(const FalseAlarmStudy& s) {
  nlohmann::ordered_json j;
  j["simulated_days"] = s.simulated_s / kDayS;
  j["exposure_days"] = s.exposure_s / kDayS;
  j["alarms"] = s.alarms;
  j["mtbfa_days"] = s.alarms == 0 ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(s.mtbfa_s / kDayS);
  j["interval_95_days"] = {s.mtbfa_lo_s / kDayS, s.mtbfa_hi_s / kDayS};
  j["design_target_days"] = s.design_target_s / kDayS;
  j["verdict"] = ToString(s.verdict);
  j["days_for_factor_2"] = s.exposure_for_factor2_s / kDayS;
  j["power_for_factor_2"] = s.power_for_factor2;
  j["days_for_factor_2_exact"] = s.exact_exposure_for_factor2_s / kDayS;
  return j;
}

std::string FalseAlarmLine(const FalseAlarmStudy& s) {
  std::ostringstream os;
  os << std::setprecision(4);
  os << "False-alarm study: " << s.alarms << " false leak alarm" << (s.alarms == 1 ? "" : "s") << " in "
     << s.exposure_s / kDayS << " days of exposure (" << s.simulated_s / kDayS
     << " simulated, less the detector's warm-up each day); MTBFA ";
  if (s.alarms == 0) os << "> " << s.mtbfa_lo_s / kDayS << " days (no alarm: a lower bound only)";
  else
    os << s.mtbfa_s / kDayS << " days, 95 % interval [" << s.mtbfa_lo_s / kDayS << ", " << s.mtbfa_hi_s / kDayS
       << "] days";
  os << " (Garwood), design " << s.design_target_s / kDayS << " days: " << ToString(s.verdict)
     << ". Telling a rate off by 2x from the design (80 % power at the 5 % level) takes "
     << std::llround(s.exposure_for_factor2_s / kDayS) << " days by the normal approximation, "
     << std::llround(s.exact_exposure_for_factor2_s / kDayS) << " by the exact test.\n";
  return os.str();
}

}  // namespace hrsg::studies
