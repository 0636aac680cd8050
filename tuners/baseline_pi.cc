#include "tuners/baseline_pi.h"

#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace hrsg::tuners {

Gains BaselinePiGains() { return {0.1242, 1.261e-3, 0.02034}; }

Gains PaperPiGains() { return {1.2, 105.0, 0.0}; }

Gains PaperPiPercentGains(double valve_range_kg_s) {
  constexpr double kKpPercentPerC = 1.2;  // the paper's Kp read as % of the valve's range per degC
  constexpr double kTiS = 105.0;          // the paper's Ki read as the integral time [s]
  const double kp = kKpPercentPerC / 100.0 * valve_range_kg_s;
  return {kp, kp / kTiS, 0.0};
}

namespace {

struct StepData {
  std::vector<double> t_s;
  std::vector<double> dy_c;  // deviation of the sensed outlet from its start
};

StepData RunStepTest(const plant::ReducedPlantParams& params, double step_kg_s, double sensor_tau_s) {
  plant::ReducedPlant p(params);
  const plant::ExogenousInputs in{530.0, 65.0, 0.0};
  const double u0 = p.InitializeSteady(0.0, in, 515.0);
  const double y0 = p.Outputs().y_c;
  double sensed = y0;
  const double dt = 1.0;
  const double a = 1.0 - std::exp(-dt / sensor_tau_s);
  StepData d;
  for (int k = 1; k <= 1500; ++k) {
    if (auto s = p.Advance(u0 + step_kg_s, in, dt); !s.ok()) throw std::runtime_error("step test: " + s.message);
    sensed += a * (p.Outputs().y_c - sensed);
    d.t_s.push_back(k * dt);
    d.dy_c.push_back(sensed - y0);
  }
  return d;
}

double FopdtResponse(double k, double tau, double theta, double t, double step) {
  return t <= theta ? 0.0 : k * step * (1.0 - std::exp(-(t - theta) / tau));
}

}  // namespace

SimcResult DeriveSimcBaseline(const plant::ReducedPlantParams& plant_params, double step_kg_s, double sensor_tau_s) {
  const StepData d = RunStepTest(plant_params, step_kg_s, sensor_tau_s);
  struct Ctx {
    const StepData* d;
    double step;
  } ctx{&d, step_kg_s};
  auto sse = [](const std::vector<double>& x, std::vector<double>&, void* data) {
    const auto* c = static_cast<const Ctx*>(data);
    double s = 0.0;
    for (size_t i = 0; i < c->d->t_s.size(); ++i) {
      const double r = c->d->dy_c[i] - FopdtResponse(x[0], x[1], x[2], c->d->t_s[i], c->step);
      s += r * r;
    }
    return s;
  };
  nlopt::opt opt(nlopt::LN_BOBYQA, 3);
  opt.set_lower_bounds({-200.0, 1.0, 0.0});
  opt.set_upper_bounds({0.0, 2000.0, 300.0});
  opt.set_min_objective(sse, &ctx);
  opt.set_xtol_rel(1e-10);
  opt.set_maxeval(20000);
  const double final_dy = d.dy_c.back() / step_kg_s;
  std::vector<double> x{final_dy, 100.0, 20.0};
  double f = 0.0;
  try {
    opt.optimize(x, f);
  } catch (const std::exception& ex) {
    throw std::runtime_error(std::string("SIMC FOPDT fit: NLopt failed: ") + ex.what());
  }
  SimcResult r;
  r.fit = {x[0], x[1], x[2], std::sqrt(f / static_cast<double>(d.t_s.size()))};
  r.tau_c_s = std::max(r.fit.dead_time_s, 1.0);
  const double kp = r.fit.tau_s / (std::abs(r.fit.gain_c_per_kg_s) * (r.tau_c_s + r.fit.dead_time_s));
  const double ti = std::min(r.fit.tau_s, 4.0 * (r.tau_c_s + r.fit.dead_time_s));
  r.gains.kp = kp;
  r.gains.ki = kp / ti;
  // Static feedforward from the plant's steady states.
  plant::ReducedPlant p(plant_params);
  const double s530 = p.InitializeSteady(0.0, {530.0, 65.0, 0.0}, 515.0);
  const double s560 = p.InitializeSteady(0.0, {560.0, 65.0, 0.0}, 515.0);
  r.gains.kff = (s560 - s530) / 30.0;
  return r;
}

}  // namespace hrsg::tuners
