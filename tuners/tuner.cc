#include "tuners/tuner.h"

#include <exception>
#include <limits>

namespace hrsg::tuners {

std::string_view ToString(TunerHealth h) {
  switch (h) {
    case TunerHealth::kOk: return "ok";
    case TunerHealth::kWarmingUp: return "warming_up";
    case TunerHealth::kDegraded: return "degraded";
    case TunerHealth::kFailed: return "failed";
  }
  return "unknown";
}

Gains GainTuner::Propose(const Observation& obs) {
  try {
    const Gains g = DoPropose(obs);
    threw_ = false;  // recovered: a throw is not a latch (the supervisor latches, with a clear rule)
    return g;
  } catch (const std::exception& ex) {
    threw_ = true;
    exception_what_ = ex.what();
  } catch (...) {
    threw_ = true;
    exception_what_ = "non-standard exception";
  }
  ++exception_count_;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  return {kNaN, kNaN, kNaN};
}

}  // namespace hrsg::tuners
