#include "tests/support/closed_loop.h"

#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "plant/reduced_plant.h"
#include "tuners/baseline_pi.h"

namespace hrsg::test_support {

namespace {

plant::ExogenousInputs InputsAt(const scenarios::Scenario& sc, double t_s) {
  return {sc.exhaust_temp_c.At(t_s), sc.steam_flow_kg_s.At(t_s), sc.LeakAt(t_s)};
}

plant::SensorParams ScenarioSensors(const scenarios::Scenario& sc) {
  plant::SensorParams sp;
  sp.temperature_noise_sd_c = sc.sensors.temperature_noise_sd_c;
  sp.thermocouple_tau_s = sc.sensors.thermocouple_tau_s;
  sp.exhaust_noise_sd_c = sc.sensors.exhaust_noise_sd_c;
  sp.flow_noise_sd_kg_s = sc.sensors.flow_noise_sd_kg_s;
  return sp;
}

std::string PlantFailure(const plant::Plant& p, double t, const std::string& message) {
  std::ostringstream os;
  os << "plant '" << p.name() << "' failed at t = " << t << " s: " << message;
  return os.str();
}

}  // namespace

std::vector<LoopRecord> RunClosedLoop(const scenarios::Scenario& sc, const LoopOptions& opt) {
  std::unique_ptr<plant::Plant> own;
  if (!opt.plant) own = std::make_unique<plant::ReducedPlant>();
  plant::Plant& plant = opt.plant ? *opt.plant : *own;

  plant::SensorSuite sensors(opt.sensors ? *opt.sensors : ScenarioSensors(sc), sc.seed);
  tuners::ControlLawParams lp;
  if (opt.law) {
    lp = *opt.law;
  } else {
    lp.u_min_kg_s = plant.valve().u_min_kg_s;
    lp.u_max_kg_s = plant.valve().u_max_kg_s;
  }
  tuners::ControlLaw law(lp);
  std::optional<estimators::LeakEstimator> est;
  if (opt.estimator) est.emplace(*opt.estimator);
  const tuners::Gains fixed = opt.fixed ? *opt.fixed : tuners::BaselinePiGains();

  double u_applied = plant.InitializeSteady(0.0, InputsAt(sc, 0.0), sc.setpoint_c.At(0.0));
  sensors.Initialize(plant.Outputs());

  const long n = sc.steps();
  const double dt = sc.dt_s;
  std::vector<LoopRecord> out;
  if (opt.keep_records) out.reserve(static_cast<size_t>(n));
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * dt;
    LoopRecord rec;
    rec.k = k;
    rec.t_s = t;
    rec.truth = plant.Outputs();
    rec.leak_true_kg_s = rec.truth.leak_kg_s;
    rec.y_c = rec.truth.y_c;
    rec.m = sensors.Sample(rec.truth, dt);
    rec.r_c = sc.setpoint_c.At(t);

    // The observation as supervisor::ControlLoop builds it when every channel is usable.
    tuners::Observation& o = rec.obs;
    o.t_s = t;
    o.dt_s = dt;
    o.r_c = rec.r_c;
    o.y_c = rec.m.y_c;
    o.e_c = rec.r_c - rec.m.y_c;
    o.x2_c = rec.m.x2_c;
    o.t_in_c = rec.m.t_in_c;
    o.t_gt_c = rec.m.t_gt_c;
    o.steam_flow_kg_s = rec.m.steam_flow_kg_s;
    o.u_applied_kg_s = u_applied;
    o.valid = std::isfinite(o.r_c) && std::isfinite(o.y_c) && std::isfinite(o.x2_c) && std::isfinite(o.t_in_c) &&
              std::isfinite(o.t_gt_c) && std::isfinite(o.steam_flow_kg_s) && std::isfinite(u_applied);

    if (est) {
      estimators::LeakEstimatorInput in{t, dt, rec.m.x2_c, rec.m.t_in_c, rec.m.steam_flow_kg_s, u_applied, true};
      if (opt.estimator_hook) opt.estimator_hook(in);
      rec.est = est->Update(in);
      o.leak_estimate_kg_s = rec.est.leak.f_kg_s;
      o.leak_sigma_kg_s = rec.est.leak.sigma_kg_s;
    }
    if (opt.observe) opt.observe(o);

    if (opt.tuner) rec.gains = opt.tuner->Propose(o);
    else if (opt.schedule) rec.gains = opt.schedule(k);
    else rec.gains = fixed;
    if (k == 0) law.Track(u_applied, o.e_c, o.t_gt_c, rec.gains);
    rec.law = law.Step(o.e_c, o.t_gt_c, rec.gains, dt);
    u_applied = rec.law.u_kg_s;
    rec.u_cmd_kg_s = u_applied;

    const plant::IntegratorStatus st = plant.Advance(u_applied, InputsAt(sc, t), dt);
    if (!st.ok()) throw std::runtime_error(PlantFailure(plant, t, st.message));
    rec.y_next_c = plant.Outputs().y_c;
    const bool go_on = !opt.on_step || opt.on_step(rec);
    if (opt.keep_records) out.push_back(std::move(rec));
    if (!go_on) break;
  }
  return out;
}

supervisor::RunResult RunSupervisedLoop(const scenarios::Scenario& sc, supervisor::Supervisor& sup,
                                        const SupervisedLoopOptions& opt) {
  std::unique_ptr<plant::Plant> own;
  if (!opt.plant) own = std::make_unique<plant::ReducedPlant>();
  plant::Plant& plant = opt.plant ? *opt.plant : *own;

  const plant::SensorParams sp = ScenarioSensors(sc);
  plant::SensorSuite sensors(sp, sc.seed);
  estimators::FallbackConfig fallback;
  estimators::OutletSubstituteConfig substitute;
  supervisor::ApplyFallbackSpec(sc.fallback, fallback, substitute);
  supervisor::ControlLoop loop(sup, opt.out_dir, opt.estimator,
                               estimators::DefaultInputQualityConfig(sp.temperature_noise_sd_c,
                                                                     sp.exhaust_noise_sd_c, sp.flow_noise_sd_kg_s),
                               fallback, substitute);
  loop.set_kpi_window(sc.kpi, sc.dt_s);
  loop.set_initial_command(plant.InitializeSteady(0.0, InputsAt(sc, 0.0), sc.setpoint_c.At(0.0)));
  sensors.Initialize(plant.Outputs());
  plant::SensorFaultInjector faults(sc.faults);

  const long n = sc.steps();
  const double dt = sc.dt_s;
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * dt;
    const plant::PlantOutputs truth = plant.Outputs();
    const plant::FaultedMeasurements fm = faults.Apply(t, dt, sensors.Sample(truth, dt));
    supervisor::InputPresence present = supervisor::AllPresent();
    for (int c = 0; c < plant::kSensorChannels; ++c) present[static_cast<size_t>(c)] = fm.present[static_cast<size_t>(c)];
    const double r = sc.setpoint_c.At(t);
    const supervisor::StepOutput so = loop.Step(t, dt, r, fm.m, truth, std::nullopt, present);
    const bool go_on = !opt.on_step || opt.on_step({k, t, r, &truth, &fm, &so, &loop});
    if (!go_on) break;
    const plant::IntegratorStatus st = plant.Advance(so.u_kg_s, InputsAt(sc, t), dt);
    if (!st.ok()) throw std::runtime_error(PlantFailure(plant, t, st.message));
  }
  supervisor::RunResult res;
  loop.Finish(res);
  return res;
}

}  // namespace hrsg::test_support
