#pragma once
/// @file The statistics of a false-alarm study (issue 24 item 7): the
/// empirical mean time between false alarms (MTBFA) of the leak detector
/// from a fault-free soak, its exact 95 % interval, the verdict against the
/// design target, and how long a soak must be to tell a rate off by a factor
/// from the target (docs/studies.md, "False-alarm study").
///
/// What is counted. A false alarm is one *alarm episode*: one `alarm_raise`
/// event of the leak detector while no leak is present (FaultKpis::
/// false_alarms, supervisor/loop.cc). It is not a sample above threshold and
/// not a CUSUM crossing: after a raise the alarm is held at least
/// min_alarm_duration_s (300 s) and clears only when the sizer's f_hat + 2 sd
/// stays below clear_level_kg_s for clear_delay_s (300 s); the CUSUM restarts
/// at 0 after every crossing (the ARL convention) and after the clear, and a
/// crossing while the alarm stands raises nothing. So episodes <= crossings,
/// and an episode lasts at least 300 s.
///
/// Exposure T: the fault-free simulated time during which the detector was
/// fed, that is each day's length less the estimator's warm-up at its start
/// (DetectorWarmupS): the soak's days are independent restarts (each its own
/// seed, the estimator in its zero state, as the design's zero-state ARL0
/// assumes). Time spent inside an alarm episode is not subtracted (with the
/// few alarms there are it is below 1e-3 of T; it makes the MTBFA longer by
/// that fraction at most).
///
/// The model: false alarms a Poisson process of rate lambda per second of
/// exposure, k ~ Poisson(lambda T). Sign convention: a verdict "shorter than
/// designed" means the detector alarms more often than its design.

#include <string>

#include <nlohmann/json.hpp>

#include "estimators/leak_estimator.h"

namespace hrsg::studies {

/// A two-sided interval [lo, hi] of a Poisson mean (expected count).
struct PoissonMeanInterval {
  double lo{0.0};
  double hi{0.0};
};

/// Garwood's exact (central) interval of a Poisson mean for an observed
/// count k at confidence c (0 < c < 1), alpha = 1 - c:
///   lo = chi2_{alpha/2}(2k) / 2   (0 for k = 0),
///   hi = chi2_{1-alpha/2}(2k + 2) / 2,
/// chi2_p(nu) the p-quantile of the chi-square distribution with nu degrees
/// of freedom (Boost.Math). For k = 0 and c = 0.95, hi = -ln(0.025) = 3.689.
/// Coverage is at least c for every mean (the interval is conservative).
/// @throws std::invalid_argument for k < 0 or c outside (0, 1).
PoissonMeanInterval GarwoodInterval(long k, double confidence = 0.95);

/// Where the MTBFA interval lies against the design target.
enum class MtbfaVerdict {
  kConsistent,          ///< the interval holds the target
  kShorterThanDesigned, ///< the whole interval is below it: more false alarms than designed
  kLongerThanDesigned,  ///< the whole interval is above it: fewer false alarms than designed
};
/// "consistent", "shorter_than_designed", "longer_than_designed".
const char* ToString(MtbfaVerdict v);

/// The exposure a soak needs to tell a false-alarm rate off by `factor` (> 1)
/// in either direction from the design's, with a two-sided test at level
/// alpha and the given power, from the square-root normal approximation of
/// the Poisson count (sqrt(k) ~ N(sqrt(lambda T), 1/4)):
///   T = (z_{1-alpha/2} + z_{power})^2 / (4 (sqrt(lambda0) - sqrt(lambda1))^2),
/// lambda0 = 1 / target, at the harder of lambda1 = lambda0 / factor and
/// lambda0 * factor (the former, since sqrt is concave):
///   T = target (z_{1-alpha/2} + z_{power})^2 / (4 (1 - 1/sqrt(factor))^2).
/// For factor 2, alpha 0.05, power 0.8 and a 30-day target: 686 days.
/// Same unit as `target`. @throws std::invalid_argument for bad arguments.
double ExposureToResolveFactor(double target, double factor, double alpha = 0.05, double power = 0.8);

/// Exact power of the Garwood test at exposure T: the probability, with
/// k ~ Poisson(T / true_mtbfa), that the c-interval of the MTBFA computed
/// from k excludes `target` (T, true_mtbfa and target in one unit).
double GarwoodPower(double exposure, double true_mtbfa, double target, double confidence = 0.95);

/// The exposure the exact (Garwood) test needs for the same question: the
/// smallest whole multiple of `step` from `step` up at which GarwoodPower
/// reaches `power` against both true MTBFAs target * factor and target /
/// factor (the power of a discrete test is a sawtooth in T, so a slightly
/// longer T can fall below `power` again by a few 0.01). Same unit as
/// `target`; +Infinity if not reached by 10x ExposureToResolveFactor.
double ExactExposureToResolveFactor(double target, double factor, double step, double alpha = 0.05,
                                    double power = 0.8);

/// The estimator's warm-up at a start [s]: the samples during which nothing
/// feeds the CUSUM, ceil(warmup_filter_taus * filter_tau_s / dt_s) samples
/// of the residual's filters (the first sample, which initialises them,
/// among them), then ar_order samples of the whitening filter's history:
/// 80 + 24 = 104 s for the shipped 1 s configuration.
double DetectorWarmupS(const estimators::LeakEstimatorConfig& config);

/// The result of a false-alarm study.
struct FalseAlarmStudy {
  double simulated_s{0.0};        ///< fault-free simulated time [s]
  double exposure_s{0.0};         ///< T: simulated_s less the warm-ups [s]
  long alarms{0};                 ///< k: false alarm episodes
  double confidence{0.95};
  double design_target_s{0.0};    ///< the design's mean time between false alarms [s]
  /// T / k [s]; +Infinity for k = 0, when only the interval's lower end says anything.
  double mtbfa_s{0.0};
  double mtbfa_lo_s{0.0};         ///< T / Garwood hi [s]
  double mtbfa_hi_s{0.0};         ///< T / Garwood lo [s] (+Infinity for k = 0)
  MtbfaVerdict verdict{MtbfaVerdict::kConsistent};
  /// ExposureToResolveFactor(design_target_s, 2) [s]: a soak this long tells a
  /// rate off by 2x from the design with 80 % power at the 5 % level.
  double exposure_for_factor2_s{0.0};
  double power_for_factor2{0.0};  ///< GarwoodPower at that exposure, true MTBFA = 2 x target (the harder side)
  /// ExactExposureToResolveFactor(design_target_s, 2, one day) [s]: the same
  /// for the exact test this study reports (longer: Garwood is conservative).
  double exact_exposure_for_factor2_s{0.0};
};

/// The study from its counts. @throws std::invalid_argument if exposure_s
/// <= 0, simulated_s < exposure_s, alarms < 0, or design_target_s <= 0.
FalseAlarmStudy AnalyseFalseAlarms(double simulated_s, double exposure_s, long alarms, double design_target_s,
                                   double confidence = 0.95);

/// soak.json's `false_alarm` object (docs/studies.md): simulated_days,
/// exposure_days, alarms, mtbfa_days (null for k = 0), interval_95_days
/// [lo, hi] (hi +Infinity for k = 0, written "Infinity" by formats::DumpJson),
/// design_target_days, verdict, days_for_factor_2, power_for_factor_2,
/// days_for_factor_2_exact.
nlohmann::ordered_json FalseAlarmJson(const FalseAlarmStudy& s);

/// soak.md's line: "False-alarm study: k alarms in T days ...".
std::string FalseAlarmLine(const FalseAlarmStudy& s);

}  // namespace hrsg::studies
