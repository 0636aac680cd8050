#include "studies/fault_injection.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace hrsg::studies {

std::string_view ToString(TunerFaultKind k) {
  switch (k) {
    case TunerFaultKind::kNaN: return "nan";
    case TunerFaultKind::kAbsurd: return "absurd";
    case TunerFaultKind::kThrow: return "throw";
    case TunerFaultKind::kStall: return "stall";
  }
  return "unknown";
}

TunerFaultKind TunerFaultKindFromString(std::string_view name) {
  for (TunerFaultKind k : {TunerFaultKind::kNaN, TunerFaultKind::kAbsurd, TunerFaultKind::kThrow, TunerFaultKind::kStall})
    if (ToString(k) == name) return k;
  std::string msg = "unknown tuner fault kind '";
  msg += name;
  msg += "' (expected nan, absurd, throw or stall)";
  throw std::invalid_argument(msg);
}

std::string TunerFaultSpec::Validate() const {
  std::ostringstream os;
  if (tuner.empty()) return "tuner: empty";
  if (!std::isfinite(start_s) || !std::isfinite(end_s) || end_s <= start_s) {
    os << "window [" << start_s << ", " << end_s << ") s (expected finite, end_s > start_s)";
    return os.str();
  }
  if (!std::isfinite(stall_ms) || stall_ms < 0.0) {
    os << "stall_ms: " << stall_ms << " (expected finite, >= 0)";
    return os.str();
  }
  return {};
}

FaultyTuner::FaultyTuner(std::unique_ptr<tuners::GainTuner> inner, std::vector<TunerFaultSpec> faults)
    : inner_(std::move(inner)), faults_(std::move(faults)) {
  if (!inner_) throw std::invalid_argument("FaultyTuner: no inner tuner");
}

tuners::TunerHealth FaultyTuner::health() const {
  // A throw marks this decorator failed (the GainTuner guard), like the real
  // tuner would be; otherwise the inner tuner speaks for itself.
  return threw_ ? tuners::TunerHealth::kFailed : inner_->health();
}

std::string FaultyTuner::health_detail() const {
  return threw_ ? "exception: " + exception_what_ : inner_->health_detail();
}

tuners::Gains FaultyTuner::DoPropose(const tuners::Observation& obs) {
  // The inner tuner always observes, so that it learns and stays warm like a
  // real tuner would (a fault corrupts its output, not its input).
  const tuners::Gains g = inner_->Propose(obs);
  // The inner tuner's own exception (contained by its Propose) is passed on,
  // so that the supervisor sees this tuner throw, as it would see the real one.
  if (inner_->threw()) throw std::runtime_error(inner_->last_exception());
  for (const auto& f : faults_) {
    if (obs.t_s < f.start_s || obs.t_s >= f.end_s) continue;
    ++faulty_calls_;
    switch (f.kind) {
      case TunerFaultKind::kNaN: {
        constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
        return {kNaN, kNaN, kNaN};
      }
      case TunerFaultKind::kAbsurd: return {1e6, -1.0, -g.kff - 1.0};
      case TunerFaultKind::kThrow: {
        std::ostringstream os;
        os << "injected exception at t = " << obs.t_s << " s";
        throw std::runtime_error(os.str());
      }
      case TunerFaultKind::kStall:
        std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(f.stall_ms));
        return g;
    }
  }
  return g;
}

void InjectTunerFaults(std::vector<supervisor::TunerEntry>& tuners, const std::vector<TunerFaultSpec>& faults) {
  for (const auto& f : faults) {
    if (auto e = f.Validate(); !e.empty()) throw std::invalid_argument("tuner fault on '" + f.tuner + "': " + e);
    bool found = false;
    for (size_t i = 0; i < tuners.size(); ++i)
      if (tuners[i].tuner->name() == f.tuner) {
        if (i == 0) throw std::invalid_argument("tuner fault on '" + f.tuner + "': the PI baseline is the fallback");
        found = true;
      }
    if (!found) throw std::invalid_argument("tuner fault: unknown tuner '" + f.tuner + "'");
  }
  for (auto& t : tuners) {
    std::vector<TunerFaultSpec> mine;
    for (const auto& f : faults)
      if (t.tuner->name() == f.tuner) mine.push_back(f);
    if (!mine.empty()) t.tuner = std::make_unique<FaultyTuner>(std::move(t.tuner), std::move(mine));
  }
}

}  // namespace hrsg::studies
