#pragma once
/// @file The tuner interface: a tuner observes the loop and proposes gains; it
/// never touches the valve. Every tuner sees the same Observation every step,
/// including the command actually applied, so one not in control stays ready.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "tuners/gains.h"

namespace hrsg::tuners {

/// What every tuner sees at control step k (time t_s). Measurements are the
/// sensor values at t_s; u_applied_kg_s is the command held over the previous
/// step [t_s - dt_s, t_s]. A field a source cannot provide is NaN, and
/// `valid` is false when any measurement the loop needs is bad: learning
/// tuners must not learn from an invalid observation.
struct Observation {
  double t_s{0.0};
  double dt_s{1.0};
  double r_c{515.0};              ///< setpoint [degC]
  double y_c{515.0};              ///< measured final outlet temperature [degC]
  double e_c{0.0};                ///< r - y [degC] (paper sign)
  double x2_c{0.0};               ///< measured desuperheater outlet [degC]
  double t_in_c{0.0};             ///< measured desuperheater inlet [degC]
  double t_gt_c{530.0};           ///< measured exhaust temperature [degC]
  double steam_flow_kg_s{65.0};   ///< measured steam flow [kg/s]
  double u_applied_kg_s{0.0};     ///< command applied over the previous step [kg/s]
  double leak_estimate_kg_s{0.0}; ///< estimator's f_hat [kg/s] (0 when none)
  double leak_sigma_kg_s{0.0};    ///< its standard deviation [kg/s]
  bool valid{true};
};

enum class TunerHealth {
  kOk,         ///< proposals are the tuner's own and trusted by itself
  kWarmingUp,  ///< not enough history yet (e.g. the LSTM's window); proposes its fallback
  kDegraded,   ///< recovered from a numerical fault (update skipped, parameters restored)
  kFailed,     ///< cannot propose; the supervisor must not use it
};
std::string_view ToString(TunerHealth h);

/// Non-virtual interface (Drake style): Propose() guards, DoPropose() works.
class GainTuner {
 public:
  virtual ~GainTuner() = default;
  /// Observes step k and proposes gains for it. Never throws: an exception
  /// from DoPropose sets threw() and returns NaN gains, which the supervisor
  /// rejects; the next call whose DoPropose returns normally clears threw()
  /// again, so a tuner that threw once is not failed for the rest of the run
  /// (its health() may report kFailed only while threw() holds).
  Gains Propose(const Observation& obs);
  virtual std::string_view name() const = 0;
  virtual TunerHealth health() const = 0;
  /// Free-form detail of the last health change (logged by the supervisor).
  virtual std::string health_detail() const { return {}; }

  /// True if the last Propose() call ended in an exception from DoPropose.
  bool threw() const { return threw_; }
  /// what() of the most recent exception from DoPropose ("non-standard
  /// exception" for one not derived from std::exception); kept after the
  /// tuner recovers, empty if it never threw.
  const std::string& last_exception() const { return exception_what_; }
  /// Number of Propose() calls that ended in an exception, over the run.
  std::uint64_t exception_count() const { return exception_count_; }

 protected:
  virtual Gains DoPropose(const Observation& obs) = 0;
  bool threw_{false};            ///< the last Propose() threw (cleared by the next normal return)
  std::string exception_what_;   ///< last_exception()
  std::uint64_t exception_count_{0};
};

/// A tuner that always proposes the same gains (the PI baseline).
class FixedGainTuner final : public GainTuner {
 public:
  FixedGainTuner(std::string name, Gains gains) : name_(std::move(name)), gains_(gains) {}
  std::string_view name() const override { return name_; }
  TunerHealth health() const override { return threw_ ? TunerHealth::kFailed : TunerHealth::kOk; }

 protected:
  Gains DoPropose(const Observation&) override { return gains_; }

 private:
  std::string name_;
  Gains gains_;
};

}  // namespace hrsg::tuners
