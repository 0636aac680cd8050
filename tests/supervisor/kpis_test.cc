// Tests of supervisor/kpis: the paper's KPIs on signals whose values are
// worked out by hand (samples held over [t_k, t_k + dt)).
#include "supervisor/kpis.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <stdexcept>
#include <vector>

namespace hrsg::supervisor {
namespace {

struct Signals {
  std::vector<double> t, r, y, u;
};

/// n samples at t_k = k dt with r = 515, y = 515 + dev(k), u = u(k).
Signals Make(int n, double dt, const std::function<double(int)>& dev,
             const std::function<double(int)>& u = [](int) { return 1.0; }) {
  Signals s;
  for (int k = 0; k < n; ++k) {
    s.t.push_back(k * dt);
    s.r.push_back(515.0);
    s.y.push_back(515.0 + dev(k));
    s.u.push_back(u(k));
  }
  return s;
}

ControlKpis Kpis(const Signals& s, double from_s, double band_c, double dt) {
  return ComputeControlKpis(s.t, s.r, s.y, s.u, from_s, band_c, dt);
}

TEST(ComputeControlKpis, ConstantPositiveOffsetInsideTheBand) {
  const Signals s = Make(100, 1.0, [](int) { return 0.5; }, [](int) { return 0.3; });
  const ControlKpis k = Kpis(s, 0.0, 1.0, 1.0);
  EXPECT_DOUBLE_EQ(k.iae_c_s, 50.0);  // 100 s x 0.5 C
  EXPECT_DOUBLE_EQ(k.max_overshoot_c, 0.5);
  EXPECT_EQ(k.max_undershoot_c, 0.0);
  ASSERT_TRUE(k.settling_time_s.has_value());
  EXPECT_EQ(*k.settling_time_s, 0.0);  // never left the band
  EXPECT_NEAR(k.control_effort_variance, 0.0, 1e-15);
  EXPECT_EQ(k.time_outside_5c_s, 0.0);
  EXPECT_EQ(k.samples, 100);
}

TEST(ComputeControlKpis, ConstantNegativeOffsetOutsideTheBandNeverSettles) {
  const Signals s = Make(100, 0.5, [](int) { return -7.0; });
  const ControlKpis k = Kpis(s, 0.0, 1.0, 0.5);
  EXPECT_DOUBLE_EQ(k.iae_c_s, 350.0);  // 50 s x 7 C
  EXPECT_EQ(k.max_overshoot_c, 0.0);   // MO = max(0, max(y - r))
  EXPECT_DOUBLE_EQ(k.max_undershoot_c, 7.0);
  EXPECT_DOUBLE_EQ(k.time_outside_5c_s, 50.0);
  EXPECT_FALSE(k.settling_time_s.has_value());
}

TEST(ComputeControlKpis, Triangle) {
  // dev = 0 1 2 3 4 3 2 1 0 at t = 0..8 s.
  const Signals s = Make(9, 1.0, [](int k) { return 4.0 - std::abs(k - 4); });
  const ControlKpis k = Kpis(s, 0.0, 1.5, 1.0);
  EXPECT_DOUBLE_EQ(k.iae_c_s, 16.0);
  EXPECT_DOUBLE_EQ(k.max_overshoot_c, 4.0);
  EXPECT_EQ(k.max_undershoot_c, 0.0);
  // Outside +-1.5 at t = 2..6 s; the sample at 6 s holds until 7 s.
  ASSERT_TRUE(k.settling_time_s.has_value());
  EXPECT_DOUBLE_EQ(*k.settling_time_s, 7.0);
  EXPECT_EQ(k.time_outside_5c_s, 0.0);
}

TEST(ComputeControlKpis, LeavesTheBandAndComesBack) {
  // 3 C too cold for 10 <= t < 20 s, on setpoint otherwise, 50 samples.
  const Signals s = Make(50, 1.0, [](int k) { return k >= 10 && k < 20 ? -3.0 : 0.0; });
  const ControlKpis k = Kpis(s, 0.0, 1.0, 1.0);
  EXPECT_DOUBLE_EQ(k.iae_c_s, 30.0);
  EXPECT_EQ(k.max_overshoot_c, 0.0);
  EXPECT_DOUBLE_EQ(k.max_undershoot_c, 3.0);
  ASSERT_TRUE(k.settling_time_s.has_value());
  EXPECT_DOUBLE_EQ(*k.settling_time_s, 20.0);
  // Measured from from_s.
  const ControlKpis k5 = Kpis(s, 5.0, 1.0, 1.0);
  ASSERT_TRUE(k5.settling_time_s.has_value());
  EXPECT_DOUBLE_EQ(*k5.settling_time_s, 15.0);
  // A wider band never sees it leave.
  EXPECT_EQ(*Kpis(s, 0.0, 3.5, 1.0).settling_time_s, 0.0);
}

// The accumulator keeps no series: read part-way, it gives the KPIs of the
// samples so far (a settled Ts while inside the band, none while outside),
// and it goes on from there.
TEST(KpiAccumulator, ReadPartWayGivesTheKpisOfThePrefixAndGoesOn) {
  const Signals s = Make(50, 1.0, [](int k) { return k >= 10 && k < 20 ? -3.0 : 0.0; });
  KpiAccumulator acc(0.0, 1.0, 1.0);
  for (int k = 0; k < 15; ++k) acc.Add(s.t[k], s.r[k], s.y[k], s.u[k]);
  const ControlKpis mid = acc.Result();
  EXPECT_DOUBLE_EQ(mid.iae_c_s, 15.0);
  EXPECT_EQ(mid.samples, 15);
  EXPECT_FALSE(mid.settling_time_s.has_value()) << "outside the band at its last sample";
  for (size_t k = 15; k < s.t.size(); ++k) acc.Add(s.t[k], s.r[k], s.y[k], s.u[k]);
  const ControlKpis end = acc.Result(), whole = Kpis(s, 0.0, 1.0, 1.0);
  EXPECT_DOUBLE_EQ(end.iae_c_s, 30.0);
  ASSERT_TRUE(end.settling_time_s.has_value());
  EXPECT_DOUBLE_EQ(*end.settling_time_s, 20.0);
  EXPECT_EQ(end.iae_c_s, whole.iae_c_s);
  EXPECT_EQ(end.control_effort_variance, whole.control_effort_variance);
  EXPECT_EQ(end.samples, whole.samples);
}

TEST(ComputeControlKpis, NeverSettlesIfOutsideAtTheLastSample) {
  const Signals s = Make(30, 1.0, [](int k) { return k < 29 ? 0.0 : 2.0; });
  EXPECT_FALSE(Kpis(s, 0.0, 1.0, 1.0).settling_time_s.has_value());
}

TEST(ComputeControlKpis, SamplesBeforeFromAreIgnored) {
  // A huge excursion and wild valve moves before from_s = 10 s.
  const Signals s = Make(
      20, 1.0, [](int k) { return k < 10 ? 40.0 * (k % 2 ? 1 : -1) : 0.25; },
      [](int k) { return k < 10 ? 2.0 * (k % 2) : 0.5; });
  const ControlKpis k = Kpis(s, 10.0, 1.0, 1.0);
  EXPECT_EQ(k.samples, 10);
  EXPECT_DOUBLE_EQ(k.iae_c_s, 2.5);
  EXPECT_DOUBLE_EQ(k.max_overshoot_c, 0.25);
  EXPECT_EQ(k.max_undershoot_c, 0.0);
  EXPECT_EQ(*k.settling_time_s, 0.0);
  EXPECT_NEAR(k.control_effort_variance, 0.0, 1e-15);
  EXPECT_EQ(k.time_outside_5c_s, 0.0);
}

// A replay's held gap steps have no outlet value: skipped and counted, so
// IAE stays the sum over the scored samples instead of turning NaN.
TEST(ComputeControlKpis, SamplesWithoutAnOutletValueAreSkippedAndCounted) {
  const double nan = std::nan("");
  const Signals s = Make(10, 1.0, [&](int k) { return k == 3 || k == 4 ? nan : 0.5; });
  const ControlKpis k = Kpis(s, 0.0, 1.0, 1.0);
  EXPECT_EQ(k.samples, 8);
  EXPECT_EQ(k.unscored_samples, 2);
  EXPECT_DOUBLE_EQ(k.iae_c_s, 4.0);
  EXPECT_DOUBLE_EQ(k.max_overshoot_c, 0.5);
  EXPECT_EQ(*k.settling_time_s, 0.0);
}

TEST(ComputeControlKpis, ControlEffortVarianceIsThePopulationVariance) {
  // u = 1 2 3 4: mean 2.5, population variance (2.25 + 0.25 + 0.25 + 2.25) / 4 = 1.25
  // (the sample variance would be 5/3).
  const Signals s = Make(4, 1.0, [](int) { return 0.0; }, [](int k) { return k + 1.0; });
  EXPECT_NEAR(Kpis(s, 0.0, 1.0, 1.0).control_effort_variance, 1.25, 1e-15);
  // Offset-invariant and exact for a large mean (Welford, not sum of squares).
  const Signals big = Make(4, 1.0, [](int) { return 0.0; }, [](int k) { return 1e8 + k + 1.0; });
  EXPECT_NEAR(Kpis(big, 0.0, 1.0, 1.0).control_effort_variance, 1.25, 1e-6);
}

TEST(ComputeControlKpis, TimeOutsideFiveDegrees) {
  const Signals s = Make(10, 0.5, [](int k) { return k < 3 ? 6.0 : (k < 5 ? -5.5 : 5.0); });
  // |dev| > 5 for 5 samples of 0.5 s; exactly 5 C does not count.
  EXPECT_DOUBLE_EQ(Kpis(s, 0.0, 1.0, 0.5).time_outside_5c_s, 2.5);
}

TEST(ComputeControlKpis, SizeMismatchAndBadDtThrow) {
  Signals s = Make(10, 1.0, [](int) { return 0.0; });
  s.u.pop_back();
  EXPECT_THROW(Kpis(s, 0.0, 1.0, 1.0), std::invalid_argument);
  Signals s2 = Make(10, 1.0, [](int) { return 0.0; });
  s2.r.push_back(515.0);
  EXPECT_THROW(Kpis(s2, 0.0, 1.0, 1.0), std::invalid_argument);
  Signals s3 = Make(10, 1.0, [](int) { return 0.0; });
  s3.y.pop_back();
  EXPECT_THROW(Kpis(s3, 0.0, 1.0, 1.0), std::invalid_argument);
  const Signals ok = Make(10, 1.0, [](int) { return 0.0; });
  EXPECT_THROW(Kpis(ok, 0.0, 1.0, 0.0), std::invalid_argument);
  EXPECT_THROW(Kpis(ok, 0.0, 1.0, -1.0), std::invalid_argument);
  EXPECT_THROW(Kpis(ok, 0.0, 1.0, std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace hrsg::supervisor
