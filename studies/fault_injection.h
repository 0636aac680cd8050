#pragma once
/// @file Tuner fault injection for the fault campaign and tests: a decorator
/// around any tuner that, inside a time window, corrupts what it proposes the
/// way a broken learning tuner would (docs/reliability.md T13-T15):
///   nan     every gain NaN (a diverged network);
///   absurd  finite but absurd gains: Kp = 1e6, Ki = -1, Kff sign-flipped;
///   throw   DoPropose throws std::runtime_error (the GainTuner guard turns
///           it into NaN gains and kFailed health);
///   stall   the call blocks for `stall_ms` of wall time, then proposes the
///           inner tuner's gains (a tuner over its time budget).
/// Outside its window the decorator is transparent: the inner tuner sees every
/// observation and its proposal passes through unchanged.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "supervisor/tuner_registry.h"
#include "tuners/tuner.h"

namespace hrsg::studies {

enum class TunerFaultKind { kNaN, kAbsurd, kThrow, kStall };
std::string_view ToString(TunerFaultKind k);
/// @throws std::invalid_argument for an unknown name.
TunerFaultKind TunerFaultKindFromString(std::string_view name);

struct TunerFaultSpec {
  std::string tuner;             ///< tuner id ("lstm", "pinn", ...); "pi" is refused
  TunerFaultKind kind{TunerFaultKind::kNaN};
  double start_s{0.0};           ///< first faulty step [s]
  double end_s{0.0};             ///< faulty while start_s <= t < end_s [s]
  double stall_ms{0.0};          ///< kStall: wall time each faulty call blocks [ms], >= 0
  std::string Validate() const;  ///< empty if valid
};

class FaultyTuner final : public tuners::GainTuner {
 public:
  FaultyTuner(std::unique_ptr<tuners::GainTuner> inner, std::vector<TunerFaultSpec> faults);
  std::string_view name() const override { return inner_->name(); }
  tuners::TunerHealth health() const override;
  std::string health_detail() const override;
  long faulty_calls() const { return faulty_calls_; }

 protected:
  tuners::Gains DoPropose(const tuners::Observation& obs) override;

 private:
  std::unique_ptr<tuners::GainTuner> inner_;
  std::vector<TunerFaultSpec> faults_;
  long faulty_calls_{0};
};

/// Wraps every tuner named in `faults` in a FaultyTuner carrying its specs.
/// @throws std::invalid_argument for an invalid spec, an unknown tuner id, or
/// the PI baseline (index 0: the safety fallback is trusted by design).
void InjectTunerFaults(std::vector<supervisor::TunerEntry>& tuners, const std::vector<TunerFaultSpec>& faults);

}  // namespace hrsg::studies
