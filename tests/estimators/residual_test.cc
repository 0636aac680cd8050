// Tests of estimators/residual.h and estimators/whitening.h: the residual is
// f in kg/s, its noise model matches simulation, whitening leaves white noise,
// it stays near zero through load, setpoint and steam-flow moves, and bad
// input never reaches the filters.
#include "estimators/residual.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"
#include "estimators/whitening.h"
#include "plant/valve.h"
#include "scenarios/scenario.h"

namespace hrsg::estimators {
namespace {

using test_support::AddLeak;
using test_support::RunClosedLoop;
using test_support::SteadyScenario;


LeakEstimatorConfig NoMismatch() {
  LeakEstimatorConfig c;
  c.residual.model_mismatch_sd_kg_s = 0.0;  // the plant is the reduced model itself
  return c;
}

struct Stats {
  double mean{0.0}, sd{0.0};
  long n{0};
};
template <class Get>
Stats Collect(const std::vector<test_support::LoopRecord>& recs, double from_s, double to_s, Get get) {
  std::vector<double> v;
  for (const auto& r : recs)
    if (r.t_s >= from_s && r.t_s < to_s) {
      double x;
      if (get(r, &x)) v.push_back(x);
    }
  Stats s;
  s.n = static_cast<long>(v.size());
  if (v.empty()) return s;
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  double ss = 0.0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.sd = std::sqrt(ss / v.size());
  return s;
}
bool Raw(const test_support::LoopRecord& r, double* x) {
  *x = r.est.residual.value;
  return r.est.residual.valid;
}
bool Eps(const test_support::LoopRecord& r, double* x) {
  *x = r.est.whitened.value;
  return r.est.whitened.valid;
}

TEST(ValveModel, MatchesTheValveOdeThroughRateLimitAndLag) {
  plant::ValveParams vp;
  for (auto [u0, cmd] : {std::pair{0.0, 2.0}, std::pair{1.0, 1.3}, std::pair{1.9, 0.1}, std::pair{0.5, 5.0}}) {
    // Reference: the plant's ODE right-hand side, RK4 with 1 ms steps.
    double u = u0;
    const double c = plant::ClampValveCommand(vp, cmd, 0.0);
    const double h = 1e-3;
    for (int i = 0; i < 1000; ++i) {
      const double k1 = plant::ValveRate(vp, u, c), k2 = plant::ValveRate(vp, u + 0.5 * h * k1, c);
      const double k3 = plant::ValveRate(vp, u + 0.5 * h * k2, c), k4 = plant::ValveRate(vp, u + h * k3, c);
      u += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    EXPECT_NEAR(AdvanceValveModel(vp, u0, cmd, 1.0), u, 1e-7) << u0 << " -> " << cmd;
  }
}

TEST(ResidualConfig, ValidateNamesTheField) {
  ResidualConfig c;
  EXPECT_EQ(c.Validate(), "");
  c.filter_tau_s = 0.1;
  EXPECT_NE(c.Validate().find("filter_tau_s"), std::string::npos);
  c = {};
  c.temperature_noise_sd_c = std::nan("");
  EXPECT_NE(c.Validate().find("temperature_noise_sd_c"), std::string::npos);
  c = {};
  c.model.k3_per_kg = -1.0;
  EXPECT_NE(c.Validate().find("model.k3_per_kg"), std::string::npos);
  EXPECT_THROW(ResidualGenerator{c}, std::invalid_argument);
}

TEST(Whitening, LevinsonRecoversAnAr2Process) {
  // r_k = 1.2 r_{k-1} - 0.5 r_{k-2} + e_k, sigma_e = 1: fit on simulated data.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<double> x(200000, 0.0);
  for (std::size_t k = 2; k < x.size(); ++k) x[k] = 1.2 * x[k - 1] - 0.5 * x[k - 2] + n01(rng);
  const ArModel m = FitAr(x, 2);
  ASSERT_EQ(m.a.size(), 2u);
  EXPECT_NEAR(m.a[0], 1.2, 0.01);
  EXPECT_NEAR(m.a[1], -0.5, 0.01);
  EXPECT_NEAR(m.innovation_variance, 1.0, 0.01);
  EXPECT_NEAR(m.dc_gain(), 0.3, 0.01);
  ArWhitener w(m);
  double e = 0.0;
  EXPECT_FALSE(w.Push(1.0, &e));  // history not full: no output from missing data
  EXPECT_FALSE(w.Push(2.0, &e));
  EXPECT_TRUE(w.Push(3.0, &e));
  EXPECT_NEAR(e, 3.0 - m.a[0] * 2.0 - m.a[1] * 1.0, 1e-12);
}

// At steady load the only excitation is sensor noise: the derived noise model
// (no data used) must predict the simulated sd of r and of eps, whitening must
// leave eps white (T29: |rho_1| < 0.1), and an AR fit on the fault-free data
// must agree with the derived filter.
TEST(ResidualNoise, DerivedModelMatchesSimulationAndWhitens) {
  const LeakEstimatorConfig cfg = NoMismatch();
  const auto recs = RunClosedLoop(SteadyScenario(20000, 11), {.estimator = cfg});
  const ResidualNoiseModel nm = DeriveNoiseModel(cfg.residual);
  const Stats raw = Collect(recs, 200, 20000, Raw), eps = Collect(recs, 200, 20000, Eps);
  EXPECT_NEAR(raw.sd / nm.sensor_sd_kg_s, 1.0, 0.05);
  EXPECT_NEAR(eps.sd / nm.dc_sd_kg_s, 1.0, 0.05);

  std::vector<double> e, r;
  for (const auto& rec : recs)
    if (rec.t_s >= 200 && rec.est.whitened.valid) {
      e.push_back(rec.est.whitened.value);
      r.push_back(rec.est.residual.value);
    }
  const auto c = SampleAutocovariance(e, 10);
  for (int lag = 1; lag <= 10; ++lag) EXPECT_LT(std::abs(c[lag] / c[0]), 0.05) << "lag " << lag;

  const ArModel fit = FitAr(r, cfg.residual.ar_order);
  EXPECT_NEAR(fit.dc_equivalent_sd() / nm.dc_sd_kg_s, 1.0, 0.10);
  EXPECT_NEAR(std::sqrt(fit.innovation_variance) / std::sqrt(nm.whitening.innovation_variance), 1.0, 0.05);
}

// The residual is the leak in kg/s (G_f(0) = 1), whether or not the valve can
// compensate: 1.2 kg/s exceeds the 0.85 kg/s the valve was passing, so the
// loop saturates shut and the leak alone sprays.
TEST(Residual, EqualsTheLeakAtSteadyState) {
  for (double f : {0.1, 0.3, 1.2}) {
    auto sc = SteadyScenario(3000, 5);
    AddLeak(sc, 1000, f);
    const auto recs = RunClosedLoop(sc, {.estimator = NoMismatch()});
    const Stats s = Collect(recs, 1300, 3000, Raw);
    EXPECT_NEAR(s.mean, f, 0.002) << f;
    if (f > 1.0) {
      EXPECT_EQ(recs.back().u_cmd_kg_s, 0.0);
    }
  }
}

// Fault-free closed loop with sensor noise through every kind of move the
// shipped scenarios make: the mean of r stays within 4 long-run sigma /
// sqrt(n), and r itself within 5 of its sd of zero.
TEST(Residual, NearZeroThroughLoadSetpointAndFlowMoves) {
  const LeakEstimatorConfig cfg = NoMismatch();
  const ResidualNoiseModel nm = DeriveNoiseModel(cfg.residual);
  for (const char* file : {"load_ramp.toml", "setpoint_steps.toml", "steam_flow_change.toml"}) {
    const scenarios::Scenario sc = test_support::LoadShippedScenario(file);
    ASSERT_TRUE(sc.faults.empty()) << file;
    const auto recs = RunClosedLoop(sc, {.estimator = cfg});
    const Stats s = Collect(recs, 0, 1e9, Raw);
    EXPECT_GT(s.n, sc.steps() - 200) << file;
    EXPECT_LT(std::abs(s.mean), 4.0 * nm.dc_sd_kg_s / std::sqrt(static_cast<double>(s.n))) << file;
    double max_abs = 0.0;
    for (const auto& r : recs)
      if (r.est.residual.valid) max_abs = std::max(max_abs, std::abs(r.est.residual.value));
    EXPECT_LT(max_abs, 5.0 * nm.sensor_sd_kg_s) << file;
    RecordProperty(std::string(file) + "_mean_r", std::to_string(s.mean));
  }
}

// Without the thermocouple inversion the lag on x2 and T_in shows up as
// spurious spray whenever the temperatures move (here: setpoint steps).
TEST(Residual, ThermocoupleInversionRemovesTheLagArtefact) {
  const scenarios::Scenario sc = test_support::LoadShippedScenario("setpoint_steps.toml");
  LeakEstimatorConfig with = NoMismatch(), without = NoMismatch();
  without.residual.thermocouple_tau_s = 0.0;
  auto peak = [&](const LeakEstimatorConfig& c) {
    double m = 0.0;
    for (const auto& r : RunClosedLoop(sc, {.estimator = c}))
      if (r.est.residual.valid && r.t_s > 490 && r.t_s < 700) m = std::max(m, std::abs(r.est.residual.value));
    return m;
  };
  const double p_with = peak(with), p_without = peak(without);
  EXPECT_LT(p_with, 0.02);
  EXPECT_GT(p_without, 2.0 * p_with);
}

TEST(ResidualGenerator, InvalidInputNeverFeedsTheFilters) {
  ResidualConfig cfg;
  ResidualGenerator g(cfg);
  ResidualInput in{1.0, 482.0, 495.0, 65.0, 0.85, true};
  for (int k = 0; k < 200; ++k) ASSERT_TRUE(g.Update(in).accepted);
  EXPECT_EQ(g.warmup_remaining(), 0);
  const ResidualSample before = g.Update(in);
  ASSERT_TRUE(before.raw.valid);
  for (auto bad : {ResidualInput{1.0, 482.0, 495.0, 65.0, 0.85, false},
                   ResidualInput{1.0, std::nan(""), 495.0, 65.0, 0.85, true},
                   ResidualInput{1.0, 482.0, INFINITY, 65.0, 0.85, true},
                   ResidualInput{1.0, 482.0, 495.0, -INFINITY, 0.85, true},
                   ResidualInput{1.0, -50.0, 495.0, 65.0, 0.85, true},
                   ResidualInput{2.0, 482.0, 495.0, 65.0, 0.85, true}}) {  // dt off the grid
    const ResidualSample s = g.Update(bad);
    EXPECT_FALSE(s.accepted);
    EXPECT_FALSE(s.raw.valid);
    EXPECT_FALSE(s.whitened.valid);
    EXPECT_TRUE(std::isfinite(s.raw.value));
    // The next valid sample restarts the filters and the warm-up.
    EXPECT_TRUE(g.Update(in).accepted);
    EXPECT_EQ(g.warmup_remaining(), static_cast<int>(std::ceil(cfg.warmup_filter_taus * cfg.filter_tau_s)) - 1);
  }
  // A non-finite command holds the previous one in the valve model (as the plant does).
  const double uv = g.Update(in).valve_flow_kg_s;
  ResidualInput nan_cmd = in;
  nan_cmd.u_applied_kg_s = std::nan("");
  EXPECT_NEAR(g.Update(nan_cmd).valve_flow_kg_s, uv, 1e-12);
}

}  // namespace
}  // namespace hrsg::estimators
