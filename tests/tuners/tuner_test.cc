// GainTuner's exception guard (tuners/tuner.h): a DoPropose exception gives
// NaN gains and threw(); the next normal return clears threw(), so a tuner
// that threw once reports kOk again (it is not failed for the rest of the
// run), and the exception's message stays available.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "tuners/tuner.h"

namespace hrsg::tuners {
namespace {

/// FixedGainTuner whose DoPropose throws on the calls listed in `throw_on`
/// (0-based call numbers); health() is the shipped rule (kFailed while threw_).
class FlakyFixedTuner final : public GainTuner {
 public:
  FlakyFixedTuner(Gains gains, std::vector<int> throw_on, bool non_standard = false)
      : gains_(gains), throw_on_(std::move(throw_on)), non_standard_(non_standard) {}
  std::string_view name() const override { return "flaky"; }
  TunerHealth health() const override { return threw_ ? TunerHealth::kFailed : TunerHealth::kOk; }

 protected:
  Gains DoPropose(const Observation&) override {
    const int call = calls_++;
    for (int k : throw_on_)
      if (k == call) {
        if (non_standard_) throw 42;  // not a std::exception
        throw std::runtime_error("network diverged at call " + std::to_string(call));
      }
    return gains_;
  }

 private:
  Gains gains_;
  std::vector<int> throw_on_;
  bool non_standard_;
  int calls_{0};
};

TEST(GainTuner, ThrowingOnceThenRecoveringReportsOkAgainAndKeepsTheMessage) {
  const Gains g{0.05, 0.002, 0.01};
  FlakyFixedTuner t(g, {3});
  Observation obs;
  for (int k = 0; k < 3; ++k) {
    const Gains p = t.Propose(obs);
    EXPECT_EQ(p.kp, g.kp);
    EXPECT_FALSE(t.threw());
    EXPECT_EQ(t.health(), TunerHealth::kOk);
  }
  EXPECT_TRUE(t.last_exception().empty()) << "no exception yet";
  // Call 3 throws: NaN gains, threw(), kFailed, the message available.
  const Gains bad = t.Propose(obs);
  EXPECT_TRUE(std::isnan(bad.kp) && std::isnan(bad.ki) && std::isnan(bad.kff));
  EXPECT_TRUE(t.threw());
  EXPECT_EQ(t.health(), TunerHealth::kFailed);
  EXPECT_EQ(t.last_exception(), "network diverged at call 3");
  EXPECT_EQ(t.exception_count(), 1u);
  // Call 4 returns normally: recovered, kOk again; the message is kept.
  const Gains ok = t.Propose(obs);
  EXPECT_EQ(ok.kp, g.kp);
  EXPECT_EQ(ok.ki, g.ki);
  EXPECT_EQ(ok.kff, g.kff);
  EXPECT_FALSE(t.threw());
  EXPECT_EQ(t.health(), TunerHealth::kOk);
  EXPECT_EQ(t.last_exception(), "network diverged at call 3");
  EXPECT_EQ(t.exception_count(), 1u);
}

TEST(GainTuner, EveryThrowIsCountedAndTheLatestMessageWins) {
  FlakyFixedTuner t({0.05, 0.002, 0.01}, {1, 2, 5});
  Observation obs;
  std::vector<bool> threw;
  for (int k = 0; k < 7; ++k) {
    t.Propose(obs);
    threw.push_back(t.threw());
  }
  EXPECT_EQ(threw, (std::vector<bool>{false, true, true, false, false, true, false}));
  EXPECT_EQ(t.exception_count(), 3u);
  EXPECT_EQ(t.last_exception(), "network diverged at call 5");
  EXPECT_EQ(t.health(), TunerHealth::kOk);
}

TEST(GainTuner, NonStandardExceptionIsContainedAndNamed) {
  FlakyFixedTuner t({0.05, 0.002, 0.01}, {0}, /*non_standard=*/true);
  Observation obs;
  EXPECT_NO_THROW(t.Propose(obs));
  EXPECT_TRUE(t.threw());
  EXPECT_EQ(t.last_exception(), "non-standard exception");
  t.Propose(obs);
  EXPECT_FALSE(t.threw());
  EXPECT_EQ(t.health(), TunerHealth::kOk);
}

TEST(GainTuner, ShippedFixedGainTunerNeverThrowsAndIsOk) {
  FixedGainTuner pi("pi", {0.05, 0.002, 0.01});
  Observation obs;
  obs.y_c = std::nan("");
  pi.Propose(obs);
  EXPECT_FALSE(pi.threw());
  EXPECT_EQ(pi.health(), TunerHealth::kOk);
  EXPECT_EQ(pi.exception_count(), 0u);
}

}  // namespace
}  // namespace hrsg::tuners
