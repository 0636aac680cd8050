// Tests of estimators/input_quality: each check and flag of the channel
// validator, persistence and hysteresis counts, the timestamp checks, the
// events with their causes, and the latched ordered fallback.
#include "estimators/input_quality.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace hrsg::estimators {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

ChannelLimits YLimits() { return DefaultInputQualityConfig().channels[static_cast<size_t>(Channel::kY)]; }

/// A noisy, slowly moving y around 515 degC: never flagged.
double NoisyY(int k) { return 515.0 + 0.05 * std::sin(1.3 * k) + 0.03 * std::cos(0.7 * k * k); }

struct Fixture {
  InputQualityConfig cfg = DefaultInputQualityConfig();
  ChannelValidator v{Channel::kY, YLimits(), cfg};
  std::vector<QualityEvent> events;
  double t = 0.0;
  const ChannelStatus& Feed(double value, bool present = true) {
    const ChannelStatus& s = v.Update(t, 1.0, value, present, false, events);
    t += 1.0;
    return s;
  }
  void Warm(int n) {
    for (int k = 0; k < n; ++k) Feed(NoisyY(static_cast<int>(t)));
  }
};

TEST(ChannelValidator, NominalNoisySignalStaysGoodAndUsable) {
  Fixture f;
  for (int k = 0; k < 5000; ++k) {
    const ChannelStatus& s = f.Feed(NoisyY(k));
    ASSERT_EQ(s.flag, Quality::kGood) << k;
    ASSERT_TRUE(s.usable) << k;
  }
  EXPECT_TRUE(f.events.empty());
}

TEST(ChannelValidator, NaNIsBadAtOnceAndRecoversAfterNGoodSamples) {
  Fixture f;
  f.Warm(20);
  const ChannelStatus& s = f.Feed(kNaN);
  EXPECT_EQ(s.flag, Quality::kBad);
  EXPECT_EQ(s.cause, QualityCause::kNonFinite);
  EXPECT_FALSE(s.usable);
  ASSERT_EQ(f.events.size(), 1u);
  EXPECT_EQ(f.events[0].from, Quality::kGood);
  EXPECT_EQ(f.events[0].to, Quality::kBad);
  EXPECT_EQ(f.events[0].cause, QualityCause::kNonFinite);
  EXPECT_EQ(f.events[0].t_s, 20.0);
  for (int k = 0; k < 9; ++k) f.Feed(kNaN);
  EXPECT_EQ(f.events.size(), 1u) << "one event per transition, not per sample";
  // Hysteresis: n_good - 1 accepted samples are not enough.
  for (int k = 0; k < f.cfg.n_good - 1; ++k) {
    const ChannelStatus& r = f.Feed(NoisyY(static_cast<int>(f.t)));
    EXPECT_TRUE(r.sample_ok);
    EXPECT_FALSE(r.usable) << k;
    EXPECT_EQ(r.flag, Quality::kBad);
  }
  const ChannelStatus& back = f.Feed(NoisyY(static_cast<int>(f.t)));
  EXPECT_EQ(back.flag, Quality::kGood);
  EXPECT_TRUE(back.usable);
  ASSERT_EQ(f.events.size(), 2u);
  EXPECT_EQ(f.events[1].to, Quality::kGood);
  EXPECT_EQ(f.events[1].cause, QualityCause::kNonFinite) << "the end event names the cause that ended";
  EXPECT_NE(f.events[1].evidence.find("\"duration_s\":"), std::string::npos) << f.events[1].evidence;
}

TEST(ChannelValidator, InfinityOfEitherSignIsNonFinite) {
  for (double v : {kInf, -kInf}) {
    Fixture f;
    f.Warm(5);
    const ChannelStatus& s = f.Feed(v);
    EXPECT_EQ(s.flag, Quality::kBad);
    EXPECT_EQ(s.cause, QualityCause::kNonFinite);
  }
}

TEST(ChannelValidator, OutOfRangeIsRejectedAtOnceAndBadAfterNBadRange) {
  for (double v : {-50.0, 2000.0}) {
    Fixture f;
    f.Warm(5);
    for (int k = 1; k < f.cfg.n_bad_range; ++k) {
      const ChannelStatus& s = f.Feed(v);
      EXPECT_FALSE(s.usable) << "rejected before the flag changes";
      EXPECT_FALSE(s.sample_ok);
      EXPECT_EQ(s.flag, Quality::kGood) << "persistence: not yet BAD at sample " << k;
      EXPECT_EQ(s.cause, QualityCause::kRange);
    }
    const ChannelStatus& s = f.Feed(v);
    EXPECT_EQ(s.flag, Quality::kBad);
    EXPECT_EQ(s.cause, QualityCause::kRange);
    ASSERT_EQ(f.events.size(), 1u);
    EXPECT_EQ(f.events[0].cause, QualityCause::kRange);
    EXPECT_EQ(f.events[0].t_s, 5.0 + f.cfg.n_bad_range - 1);
  }
}

TEST(ChannelValidator, ShortRangeExcursionIsRejectedWithoutFlagging) {
  Fixture f;
  f.Warm(5);
  for (int k = 1; k < f.cfg.n_bad_range; ++k) EXPECT_FALSE(f.Feed(700.0).usable);
  EXPECT_TRUE(f.Feed(NoisyY(static_cast<int>(f.t))).usable);
  EXPECT_TRUE(f.events.empty());
}

TEST(ChannelValidator, SingleSpikeIsRejectedButAPersistentJumpIsBad) {
  Fixture f;
  f.Warm(30);
  const ChannelStatus& spike = f.Feed(NoisyY(30) + 50.0);
  EXPECT_FALSE(spike.usable);
  EXPECT_EQ(spike.cause, QualityCause::kRate);
  EXPECT_EQ(spike.flag, Quality::kGood);
  EXPECT_TRUE(f.Feed(NoisyY(31)).usable) << "the sample after a single spike is usable";
  EXPECT_TRUE(f.events.empty());
  // A persistent +30 degC jump: BAD at the n_bad_rate-th sample.
  for (int k = 0; k < f.cfg.n_bad_rate; ++k) f.Feed(NoisyY(32 + k) + 30.0);
  EXPECT_EQ(f.v.status().flag, Quality::kBad);
  ASSERT_EQ(f.events.size(), 1u);
  EXPECT_EQ(f.events[0].cause, QualityCause::kRate);
}

TEST(ChannelValidator, RateGateAllowsWhatThePhysicsAllows) {
  // A ramp at 90 % of the rate limit is never rejected.
  Fixture f;
  const double rate = 0.9 * YLimits().max_rate_per_s;
  for (int k = 0; k < 50; ++k) ASSERT_TRUE(f.Feed(400.0 + rate * k).usable) << k;
  // A reading that comes back after a long gap may have moved far: the
  // allowance grows with the time since the last accepted sample.
  for (int k = 0; k < 30; ++k) f.Feed(kNaN, false);
  const ChannelStatus& s = f.Feed(400.0 + rate * 49 + 40.0);
  EXPECT_TRUE(s.sample_ok);
}

TEST(ChannelValidator, FrozenIsFlaggedAfterTFreezeOnlyWhereNoiseMustDither) {
  Fixture f;
  f.Warm(10);
  const double stuck = f.v.status().last_accepted;
  const double t_freeze = YLimits().t_freeze_s;
  int flagged_at = -1;
  for (int k = 1; k <= 100 && flagged_at < 0; ++k)
    if (f.Feed(stuck).flag == Quality::kFrozen) flagged_at = k;
  EXPECT_EQ(flagged_at, static_cast<int>(t_freeze)) << "FROZEN after t_freeze_s of unchanged samples";
  ASSERT_EQ(f.events.size(), 1u);
  EXPECT_EQ(f.events[0].cause, QualityCause::kFrozen);
  EXPECT_FALSE(f.v.status().usable);
  // It moves again: GOOD after n_good samples.
  for (int k = 0; k < f.cfg.n_good; ++k) f.Feed(NoisyY(k + 200));
  EXPECT_EQ(f.v.status().flag, Quality::kGood);

  // A channel without noise (frozen_check off) repeats legitimately.
  InputQualityConfig quiet = DefaultInputQualityConfig(0.0, 0.0, 0.0);
  EXPECT_FALSE(quiet.channels[static_cast<size_t>(Channel::kY)].frozen_check);
  EXPECT_FALSE(quiet.channels[static_cast<size_t>(Channel::kSteamFlow)].frozen_check);
  ChannelValidator flat(Channel::kSteamFlow, quiet.channels[static_cast<size_t>(Channel::kSteamFlow)], quiet);
  std::vector<QualityEvent> ev;
  for (int k = 0; k < 10000; ++k) ASSERT_TRUE(flat.Update(k, 1.0, 65.0, true, false, ev).usable);
  EXPECT_TRUE(ev.empty());
}

TEST(ChannelValidator, MissingSampleIsAGap) {
  Fixture f;
  f.Warm(5);
  const ChannelStatus& s = f.Feed(kNaN, false);
  EXPECT_EQ(s.flag, Quality::kGap);
  EXPECT_EQ(s.cause, QualityCause::kGap);
  ASSERT_EQ(f.events.size(), 1u);
  EXPECT_EQ(f.events[0].cause, QualityCause::kGap);
}

TEST(InputQualityMonitor, TimestampsMustIncreaseByTheNominalStep) {
  InputQualityMonitor mon;
  std::vector<QualityEvent> ev;
  const std::array<double, kChannelCount> v{515.0, 440.0, 480.0, 530.0, 65.0, 0.8};
  const std::array<bool, kChannelCount> all{true, true, true, true, true, true};
  auto values = [&](int k) {
    auto x = v;
    for (int i = 0; i < 5; ++i) x[static_cast<size_t>(i)] += 0.05 * std::sin(1.1 * k + i);
    return x;
  };
  int k = 0;
  for (; k < 5; ++k) EXPECT_TRUE(mon.Update(k, 1.0, values(k), all, ev).all_usable());
  // Duplicate timestamp: GAP on every channel.
  InputQualityStep dup = mon.Update(k - 1, 1.0, values(k), all, ev);
  EXPECT_FALSE(dup.timestamp_ok);
  for (const auto& c : dup.ch) EXPECT_EQ(c.flag, Quality::kGap);
  EXPECT_EQ(ev.size(), static_cast<size_t>(kChannelCount));
  // Back in time by 5 s: still a GAP.
  EXPECT_FALSE(mon.Update(k - 5, 1.0, values(k), all, ev).timestamp_ok);
  // A +3600 s jump: GAP.
  EXPECT_FALSE(mon.Update(k + 3600, 1.0, values(k), all, ev).timestamp_ok);
  // Jitter within tolerance is accepted.
  EXPECT_TRUE(mon.Update(k + 3601.05, 1.0, values(k + 1), all, ev).timestamp_ok);
}

TEST(InputQualityConfig, RejectsInvalidSettings) {
  InputQualityConfig c = DefaultInputQualityConfig();
  EXPECT_TRUE(c.Validate().empty()) << c.Validate();
  c.n_good = 0;
  EXPECT_NE(c.Validate().find("n_good"), std::string::npos);
  c = DefaultInputQualityConfig();
  c.channels[0].min = 700.0;
  EXPECT_NE(c.Validate().find("channels.y.range"), std::string::npos) << c.Validate();
  EXPECT_THROW(InputQualityMonitor{c}, std::invalid_argument);
  FallbackConfig fc;
  fc.t_hold_s = -1.0;
  EXPECT_THROW(FallbackLogic{fc}, std::invalid_argument);
}

// ------------------------------------------------------------ fallback

InputQualityStep AllUsable() { return {}; }
InputQualityStep Without(std::initializer_list<Channel> bad) {
  InputQualityStep q;
  for (Channel c : bad) {
    q.ch[static_cast<size_t>(c)].usable = false;
    q.ch[static_cast<size_t>(c)].sample_ok = false;
    q.ch[static_cast<size_t>(c)].flag = Quality::kBad;
    q.ch[static_cast<size_t>(c)].cause = QualityCause::kNonFinite;
  }
  return q;
}

TEST(FallbackLogic, PrecedenceFollowsWhichChannelIsLost) {
  std::vector<FallbackTransition> tr;
  FallbackLogic f;
  EXPECT_EQ(f.Update(0, 1, AllUsable(), tr), FallbackLevel::kNormal);
  EXPECT_EQ(f.Update(1, 1, Without({Channel::kX2}), tr), FallbackLevel::kWarn);
  EXPECT_EQ(f.Update(2, 1, Without({Channel::kX2, Channel::kTgt}), tr), FallbackLevel::kNoFeedforward);
  EXPECT_EQ(f.Update(3, 1, Without({Channel::kX2, Channel::kTgt, Channel::kY}), tr), FallbackLevel::kHoldLastGood);
  EXPECT_EQ(f.Update(4, 1, Without({Channel::kSteamFlow}), tr), FallbackLevel::kWarn);
  EXPECT_EQ(f.Update(5, 1, AllUsable(), tr), FallbackLevel::kNormal);
  ASSERT_EQ(tr.size(), 5u);
  EXPECT_EQ(tr[0].cause, "INPUT_NONFINITE");
  EXPECT_EQ(tr[2].to, FallbackLevel::kHoldLastGood);
  EXPECT_EQ(tr[3].cause, "CLEAR_CONDITION");
  EXPECT_EQ(tr[4].to, FallbackLevel::kNormal);
}

TEST(FallbackLogic, HoldEscalatesToOperatorAfterTHoldAndIsLatched) {
  FallbackConfig cfg;
  cfg.t_hold_s = 60.0;
  cfg.operator_clear_steps = 60;
  FallbackLogic f(cfg);
  std::vector<FallbackTransition> tr;
  int k = 0;
  for (; k < 60; ++k) ASSERT_EQ(f.Update(k, 1, Without({Channel::kY}), tr), FallbackLevel::kHoldLastGood) << k;
  EXPECT_EQ(f.Update(k++, 1, Without({Channel::kY}), tr), FallbackLevel::kOperator);
  EXPECT_EQ(tr.back().cause, "HOLD_TIMEOUT");
  // y usable again: still latched until operator_clear_steps usable steps.
  for (int j = 1; j < cfg.operator_clear_steps; ++j)
    ASSERT_EQ(f.Update(k++, 1, AllUsable(), tr), FallbackLevel::kOperator) << j;
  // A relapse restarts the clear count.
  EXPECT_EQ(f.Update(k++, 1, Without({Channel::kY}), tr), FallbackLevel::kOperator);
  for (int j = 1; j < cfg.operator_clear_steps; ++j) ASSERT_EQ(f.Update(k++, 1, AllUsable(), tr), FallbackLevel::kOperator);
  EXPECT_EQ(f.Update(k++, 1, AllUsable(), tr), FallbackLevel::kNormal);
  EXPECT_EQ(tr.back().cause, "CLEAR_CONDITION");
  EXPECT_EQ(tr.size(), 3u);
}

TEST(FallbackLogic, SubstituteAfterTheHoldThenOperatorAfterItsTime) {
  FallbackConfig cfg;
  cfg.t_hold_s = 60.0;
  cfg.substitute = true;
  cfg.t_substitute_max_s = 100.0;
  FallbackLogic f(cfg);
  std::vector<FallbackTransition> tr;
  int k = 0;
  const auto no_y = Without({Channel::kY});
  for (; k < 60; ++k) ASSERT_EQ(f.Update(k, 1, no_y, tr, true), FallbackLevel::kHoldLastGood) << k;
  // The first step past the hold: the substitute, entered on the hold's timeout.
  EXPECT_EQ(f.Update(k++, 1, no_y, tr, true), FallbackLevel::kSubstitute);
  EXPECT_EQ(tr.back().cause, "HOLD_TIMEOUT");
  EXPECT_EQ(tr.back().from, FallbackLevel::kHoldLastGood);
  // On it for t_substitute_max_s (hold_s 61 .. 160), then the operator.
  for (; k < 160; ++k) ASSERT_EQ(f.Update(k, 1, no_y, tr, true), FallbackLevel::kSubstitute) << k;
  EXPECT_EQ(f.Update(k++, 1, no_y, tr, true), FallbackLevel::kOperator);
  EXPECT_EQ(tr.back().cause, "SUBSTITUTE_TIMEOUT");
  EXPECT_EQ(tr.back().from, FallbackLevel::kSubstitute);
  EXPECT_EQ(tr.size(), 3u);
}

TEST(FallbackLogic, SubstituteLeavesOnItsInputsOrOnYAndIsNeverReenteredFromOperator) {
  FallbackConfig cfg;
  cfg.t_hold_s = 2.0;
  cfg.substitute = true;
  cfg.operator_clear_steps = 3;
  const auto no_y = Without({Channel::kY});
  {
    // y back: straight to normal on the clear condition, the loop closes on y.
    FallbackLogic f(cfg);
    std::vector<FallbackTransition> tr;
    for (int k = 0; k < 5; ++k) f.Update(k, 1, no_y, tr, true);
    ASSERT_EQ(f.level(), FallbackLevel::kSubstitute);
    EXPECT_EQ(f.Update(5, 1, AllUsable(), tr, true), FallbackLevel::kNormal);
    EXPECT_EQ(tr.back().cause, "CLEAR_CONDITION");
  }
  {
    // The substitute loses its inputs: the operator, and no way back to the
    // substitute when they return, until y clears the operator level.
    FallbackLogic f(cfg);
    std::vector<FallbackTransition> tr;
    for (int k = 0; k < 5; ++k) f.Update(k, 1, no_y, tr, true);
    EXPECT_EQ(f.Update(5, 1, no_y, tr, false), FallbackLevel::kOperator);
    EXPECT_EQ(tr.back().cause, "SUBSTITUTE_UNAVAILABLE");
    EXPECT_EQ(f.Update(6, 1, no_y, tr, true), FallbackLevel::kOperator);
    for (int k = 7; k < 9; ++k) ASSERT_EQ(f.Update(k, 1, AllUsable(), tr, true), FallbackLevel::kOperator);
    EXPECT_EQ(f.Update(9, 1, AllUsable(), tr, true), FallbackLevel::kNormal);
  }
  {
    // Not available when the hold ends: the operator at once, saying why.
    FallbackLogic f(cfg);
    std::vector<FallbackTransition> tr;
    for (int k = 0; k < 2; ++k) f.Update(k, 1, no_y, tr, false, "x2 not usable");
    EXPECT_EQ(f.Update(2, 1, no_y, tr, false, "x2 not usable"), FallbackLevel::kOperator);
    EXPECT_EQ(tr.back().cause, "SUBSTITUTE_UNAVAILABLE");
    EXPECT_NE(tr.back().evidence.find("\"substitute\":\"x2 not usable\""), std::string::npos) << tr.back().evidence;
  }
  {
    // Switched off (the default), an available substitute is not used, and
    // the evidence is what it was before the substitute existed.
    cfg.substitute = false;
    FallbackLogic f(cfg);
    std::vector<FallbackTransition> tr;
    for (int k = 0; k < 2; ++k) f.Update(k, 1, no_y, tr, true);
    EXPECT_EQ(f.Update(2, 1, no_y, tr, true), FallbackLevel::kOperator);
    EXPECT_EQ(tr.back().cause, "HOLD_TIMEOUT");
    EXPECT_EQ(tr.back().evidence.find("substitute"), std::string::npos) << tr.back().evidence;
  }
  FallbackConfig bad;
  bad.t_substitute_max_s = -1.0;
  // Named by its [fallback] key (estimators/fallback_parameters.h).
  EXPECT_EQ(bad.Validate().rfind("substitute_max_s: value -1 outside [0, 86400] s", 0), 0u) << bad.Validate();
  EXPECT_THROW(FallbackLogic{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace hrsg::estimators
