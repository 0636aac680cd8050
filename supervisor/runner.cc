#include "supervisor/runner.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "estimators/fallback_parameters.h"
#include "plant/model_file.h"
#include "plant/reduced_plant.h"
#include "plant/truth_plant.h"
#include "plant/sensor_faults.h"
#include "plant/sensors.h"
#include "supervisor/data_dir.h"
#include "supervisor/loop.h"
#include "formats/json_rule.h"
#include "supervisor/manifest.h"
#include "supervisor/parameters.h"
#include "supervisor/run_log.h"
#include "supervisor/tuner_registry.h"


namespace hrsg::supervisor {

std::unique_ptr<plant::Plant> MakePlant(const std::string& name, const scenarios::Scenario&) {
  if (name == "truth") return std::make_unique<plant::TruthPlant>();
  if (name == "reduced") return std::make_unique<plant::ReducedPlant>();
  throw std::invalid_argument("unknown plant '" + name + "' (known: truth, reduced)");
}

namespace {

plant::ExogenousInputs InputsAt(const scenarios::Scenario& sc, double t_s) {
  return {sc.exhaust_temp_c.At(t_s), sc.steam_flow_kg_s.At(t_s), sc.LeakAt(t_s)};
}

}  // namespace

plant::ReducedModelParams ModelFor(const std::string& plant, const std::string& source_dir,
                                   const scenarios::ModelsSpec& models) {
  const ModelFile file = ResolveModelFiles(plant, source_dir, models).reduced_model;
  if (!file.path.empty()) return plant::LoadReducedModelParams(file.path);
  return {};
}

void CheckModelFiles(const std::string& plant, const std::string& source_dir, const scenarios::ModelsSpec& models) {
  TunerContext ctx{DataRoot(source_dir), 0, ModelFor(plant, source_dir, models)};
  ctx.lstm_model = ResolveModelFiles(plant, source_dir, models).lstm_model.path;
  MakeTuners(ctx);  // the LSTM tuner reads and checks its file
}

std::string RunRowName(const std::string& policy, const std::string& label) {
  return label.empty() ? policy : policy + "@" + label;
}

std::string ResolvePolicyName(const std::string& explicit_name, const scenarios::SupervisorSpec& spec) {
  if (!explicit_name.empty()) return explicit_name;
  return spec.policy ? *spec.policy : std::string("fixed:pi");
}

void ApplySupervisorSpec(const scenarios::SupervisorSpec& spec, SupervisorConfig& c, PolicyParams& p,
                         tuners::PinnConfig* pinn) {
  tuners::PinnConfig pinn_scratch;  // the pinn_* keys are checked even when nobody takes them
  tuners::PinnConfig& pc = pinn ? *pinn : pinn_scratch;
  const std::string at = spec.where.empty() ? std::string() : spec.where + ": ";
  SetSupervisorParameters(spec.values, c, p, pc, at);  // each key against its entry (supervisor/parameters.h)
  // The rules between fields, named at the table.
  if (auto err = c.Validate(); !err.empty()) throw std::invalid_argument(at + "table 'supervisor': " + err);
  if (auto err = pc.Validate(); !err.empty()) throw std::invalid_argument(at + "table 'supervisor': pinn_" + err);
  if (auto err = p.Validate(); !err.empty()) throw std::invalid_argument(at + "table 'supervisor': " + err);
}

scenarios::SupervisorSpec EffectiveSupervisorSpec(const scenarios::SupervisorSpec& scenario,
                                                  const scenarios::SupervisorSpec& file) {
  auto check = [](const scenarios::SupervisorSpec& spec) {
    SupervisorConfig c;
    PolicyParams p;
    ApplySupervisorSpec(spec, c, p);
    if (spec.policy) {
      try {
        MakePolicy(*spec.policy, TunerIds());
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument((spec.policy_where.empty() ? std::string() : spec.policy_where + ": ") +
                                    "key 'supervisor.policy': " + e.what());
      }
    }
  };
  check(scenario);
  check(file);
  scenarios::SupervisorSpec eff = scenario.Overlay(file);
  if (!scenario.where.empty() && !file.where.empty()) eff.where = file.where + " over " + scenario.where;
  check(eff);
  return eff;
}

Supervisor MakeSupervisor(const RunOptions& opt, std::uint64_t seed, const plant::ValveParams& valve,
                          const plant::ReducedModelParams& model, double sensor_tau_s) {
  SupervisorConfig config;
  PolicyParams params;
  TunerContext ctx{DataRoot(opt.source_dir), seed, model};
  ctx.lstm_model = ResolveModelFiles(opt.plant, opt.source_dir, opt.supervisor.models).lstm_model.path;
  ApplySupervisorSpec(opt.supervisor, config, params, &ctx.pinn);
  config.model = model;
  config.stability_lags.valve_tau_s = valve.tau_s;
  // A thermocouple modelled without lag (tau 0) still reads through its
  // sheath: the check keeps a 0.1 s floor (its LoopLags must be positive).
  config.stability_lags.sensor_tau_s = std::max(sensor_tau_s, 0.1);
  // The PINN knows the loop the supervisor checks: the same lags, and the
  // same required margin to project onto, unless a pinn_ key set its own.
  auto set = [&](const char* key) { return opt.supervisor.values.count(key) > 0; };
  ctx.pinn.stability_lags = config.stability_lags;
  if (!set("pinn_stability_margin")) ctx.pinn.stability_margin = config.stability_gain_margin;
  if (!set("pinn_rollout_valve_tau_s")) ctx.pinn.rollout_valve_tau_s = valve.tau_s;
  if (!set("pinn_rollout_sensor_tau_s")) ctx.pinn.rollout_sensor_tau_s = sensor_tau_s;
  std::vector<TunerEntry> tuner_set = MakeTuners(ctx);
  if (opt.wrap_tuners) opt.wrap_tuners(tuner_set);
  std::vector<std::string> ids;
  for (const auto& t : tuner_set) ids.emplace_back(t.tuner->name());
  std::unique_ptr<ArbitrationPolicy> policy;
  try {
    policy = MakePolicy(opt.policy, ids, params);
  } catch (const std::invalid_argument& e) {
    // Name the file and line when the name came from a [supervisor] table.
    if (opt.supervisor.policy && *opt.supervisor.policy == opt.policy && !opt.supervisor.policy_where.empty())
      throw std::invalid_argument(opt.supervisor.policy_where + ": key 'supervisor.policy': " + e.what());
    throw;
  }
  tuners::ControlLawParams law = opt.law;
  law.u_min_kg_s = valve.u_min_kg_s;
  law.u_max_kg_s = valve.u_max_kg_s;
  config.accommodate = opt.accommodate;
  return Supervisor(std::move(tuner_set), std::move(policy), law, config);
}

void ApplyFallbackSpec(const scenarios::FallbackSpec& spec, estimators::FallbackConfig& fallback,
                       estimators::OutletSubstituteConfig& substitute) {
  // Each key against its entry, then the rules between keys (estimators/fallback_parameters.h).
  estimators::SetFallbackParameters(spec.values, fallback, substitute, spec.where.empty() ? "" : spec.where + ": ");
}

RunResult RunScenario(const scenarios::Scenario& sc, const RunOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  // An older run's completion marker goes first, so that a refused run does
  // not leave a result that looks like its own; so do its logs (timeseries*,
  // events*, their .partial/.failed/replacement files, log_issues.jsonl), so
  // that log-check and the reader never chain them with this run's.
  if (!opt.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::remove(std::filesystem::path(opt.out_dir) / "kpis.json", ec);
    RemoveOldRunLogs(opt.out_dir);
  }
  // ---- Everything that can be refused is refused before the first step.
  std::unique_ptr<plant::Plant> plant = MakePlant(opt.plant, sc);
  RunOptions effective = opt;  // the scenario's [supervisor] under the policy file's
  effective.supervisor = EffectiveSupervisorSpec(sc.supervisor, opt.supervisor);
  // The model files (the user's, else the shipped ones) are checked here,
  // each error naming the file and where it was named.
  Supervisor sup = MakeSupervisor(effective, sc.seed, plant->valve(),
                                  ModelFor(opt.plant, opt.source_dir, effective.supervisor.models),
                                  sc.sensors.thermocouple_tau_s);
  plant::SensorParams sp;
  sp.temperature_noise_sd_c = sc.sensors.temperature_noise_sd_c;
  sp.thermocouple_tau_s = sc.sensors.thermocouple_tau_s;
  sp.exhaust_noise_sd_c = sc.sensors.exhaust_noise_sd_c;
  sp.flow_noise_sd_kg_s = sc.sensors.flow_noise_sd_kg_s;
  plant::SensorSuite sensors(sp, sc.seed);
  estimators::FallbackConfig fallback;
  estimators::OutletSubstituteConfig substitute;
  ApplyFallbackSpec(sc.fallback, fallback, substitute);
  ControlLoop loop(sup, opt.out_dir, estimators::LeakEstimatorConfigFor(opt.plant),
                   estimators::DefaultInputQualityConfig(sp.temperature_noise_sd_c, sp.exhaust_noise_sd_c,
                                                         sp.flow_noise_sd_kg_s),
                   fallback, substitute);
  loop.set_kpi_window(sc.kpi, sc.dt_s);
  WriteRunManifest(sc, opt);  // DIR/manifest.json: seed, config SHA-256, build (supervisor/manifest.h)

  RunResult res;
  res.scenario = sc.name;
  res.policy = RunRowName(opt.policy, opt.label);
  res.plant = opt.plant;
  res.accommodate = opt.accommodate;
  res.anti_windup = opt.law.anti_windup;
  res.seed = sc.seed;
  const long n = sc.steps();
  const double dt = sc.dt_s;
  res.steps = n;

  // ---- Start at the steady state of the initial inputs, on setpoint.
  loop.set_initial_command(plant->InitializeSteady(0.0, InputsAt(sc, 0.0), sc.setpoint_c.At(0.0)));
  sensors.Initialize(plant->Outputs());

  // Sensor faults of the scenario act on the sampled measurements
  // (plant/sensor_faults.h); a dropout reaches the loop as a missing sample.
  plant::SensorFaultInjector sensor_faults(sc.faults);
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * dt;
    const plant::PlantOutputs truth = plant->Outputs();
    const plant::FaultedMeasurements fm = sensor_faults.Apply(t, dt, sensors.Sample(truth, dt));
    InputPresence present = AllPresent();
    for (int c = 0; c < plant::kSensorChannels; ++c) present[static_cast<size_t>(c)] = fm.present[static_cast<size_t>(c)];
    const StepOutput so = loop.Step(t, dt, sc.setpoint_c.At(t), fm.m, truth, std::nullopt, present);
    if (opt.on_step)
      opt.on_step({t, &so, plant->valve().u_min_kg_s, plant->valve().u_max_kg_s, sup.tuner_ids().size(),
                   loop.estimator_output().detector.statistic, &fm.m, &present, sc.setpoint_c.At(t)});
    const plant::IntegratorStatus st = plant->Advance(so.u_kg_s, InputsAt(sc, t), dt);
    if (!st.ok()) {
      std::ostringstream os;
      os << "plant '" << opt.plant << "' failed at t = " << t << " s: " << st.message;
      throw std::runtime_error(os.str());  // the loop's streams delete their partial files
    }
    if (opt.progress && ((k + 1) % kProgressSteps == 0 || k + 1 == n)) opt.progress(k + 1, n);
    if (opt.stop && k + 1 < n && opt.stop()) {
      res.steps = k + 1;  // ended early: the KPIs and logs are of the steps done
      break;
    }
  }
  loop.Finish(res);
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

std::string KpisJson(const RunResult& r) {
  nlohmann::ordered_json j;
  j["scenario"] = r.scenario;
  j["policy"] = r.policy;
  j["plant"] = r.plant;
  if (r.accommodate) j["accommodate"] = true;
  if (!r.anti_windup) j["anti_windup"] = false;  // the T20/T21 baseline only
  j["seed"] = r.seed;
  j["steps"] = r.steps;
  j["iae_c_s"] = r.kpis.iae_c_s;
  j["max_overshoot_c"] = r.kpis.max_overshoot_c;
  j["settling_time_s"] = r.kpis.settling_time_s ? nlohmann::ordered_json(*r.kpis.settling_time_s) : nullptr;
  j["control_effort_variance"] = r.kpis.control_effort_variance;
  j["max_undershoot_c"] = r.kpis.max_undershoot_c;
  j["time_outside_5c_s"] = r.kpis.time_outside_5c_s;
  j["switch_count"] = r.switch_count;
  j["time_active_s"] = r.time_active_s;
  // T37: a non-finite KPI is "NaN"/"Infinity"/"-Infinity" (json_rule.h);
  // null only for a value that does not exist (an empty optional).
  auto opt = [](const std::optional<double>& v) { return v ? formats::NumberJson(*v) : nlohmann::ordered_json(nullptr); };
  auto num = [](double v) { return formats::NumberJson(v); };
  nlohmann::ordered_json f;
  f["detected"] = r.fault.detected;
  f["onset_s"] = opt(r.fault.onset_s);
  f["alarm_time_s"] = opt(r.fault.alarm_time_s);
  f["detection_delay_s"] = opt(r.fault.detection_delay_s);
  f["false_alarms"] = r.fault.false_alarms;
  f["alarms"] = r.fault.alarms;
  f["f_hat_final_kg_s"] = num(r.fault.f_hat_final_kg_s);
  f["f_hat_sd_final_kg_s"] = num(r.fault.f_hat_sd_final_kg_s);
  f["f_true_kg_s"] = num(r.fault.f_true_kg_s);
  f["sizing_time_s"] = opt(r.fault.sizing_time_s);
  f["f_hat_sizing_kg_s"] = opt(r.fault.f_hat_sizing_kg_s);
  f["f_true_sizing_kg_s"] = opt(r.fault.f_true_sizing_kg_s);
  f["ground_truth"] = r.fault.ground_truth;
  f["first_alarm_s"] = opt(r.fault.first_alarm_s);
  f["verdict"] = FaultVerdict(r.fault);
  j["fault"] = f;
  if (r.replay) {
    const ReplayStats& s = *r.replay;
    nlohmann::ordered_json q;
    q["gap_policy"] = s.gap_policy;
    q["rows"] = s.rows;
    q["steps"] = s.steps;
    q["rejected_rows"] = s.rejected_rows;
    q["gaps"] = s.gaps;
    q["gap_steps"] = s.gap_steps;
    q["invalid_cells"] = s.invalid_cells;
    q["invalid_steps"] = s.invalid_steps;
    q["kpi_window"] = s.kpi_window;
    q["kpi_unscored_samples"] = r.kpis.unscored_samples;
    q["estimator_period_s"] = s.estimator_period_s;
    q["estimator_offered_steps"] = s.estimator_offered_steps;
    q["estimator_rejected_steps"] = s.estimator_rejected_steps;
    j["replay"] = q;
  }
  // Log health (T32): issues raised by the run's log files (write errors,
  // dropouts; each also a log_error event) and the records they lost.
  j["log_issues"] = r.log_issues;
  j["log_records_lost"] = r.log_records_lost;
  return formats::DumpJson(j, 2);  // every double above under the same rule
}

std::string FaultVerdict(const FaultKpis& f) {
  std::ostringstream os;
  if (!f.ground_truth) {
    if (f.first_alarm_s) os << "alarm at " << *f.first_alarm_s << " s, no ground truth";
    else os << "no alarm, no ground truth";
  } else if (f.detected && f.alarm_time_s) {
    os << "detected at " << *f.alarm_time_s << " s";
    if (f.detection_delay_s) os << ", delay " << *f.detection_delay_s << " s";
  } else if (f.onset_s) {
    os << "missed (leak from " << *f.onset_s << " s)";
  } else if (f.false_alarms > 0) {
    os << "no leak, " << f.false_alarms << " false alarm" << (f.false_alarms == 1 ? "" : "s");
  } else {
    os << "no leak, no alarm";
  }
  return os.str();
}

std::string KpiTable(const std::vector<RunResult>& results) {
  std::ostringstream os;
  os << "| scenario | policy | IAE [C s] | MO [C] | Ts [s] | CEV [(kg/s)^2] | max undershoot [C] | switches | leak "
        "detected | delay [s] | false alarms | f_hat [kg/s] | f true [kg/s] |\n";
  os << "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|\n";
  for (const auto& r : results) {
    os << "| " << r.scenario << " | " << r.policy << (r.accommodate ? " +acc" : "") << (r.anti_windup ? "" : " noAW") << " | " << std::fixed << std::setprecision(1) << r.kpis.iae_c_s
       << " | " << std::setprecision(2) << r.kpis.max_overshoot_c << " | ";
    // Ts = 0: the outlet never left the band from the KPI start on, which
    // reads as a duration unless it is said.
    if (!r.kpis.settling_time_s) os << "never";
    else if (*r.kpis.settling_time_s == 0.0) os << "0 (in band)";
    else os << std::setprecision(0) << *r.kpis.settling_time_s;
    os << " | " << std::setprecision(4) << r.kpis.control_effort_variance << " | " << std::setprecision(2)
       << r.kpis.max_undershoot_c << " | " << r.switch_count << " | ";
    // Without ground truth "no" would claim a leak was missed that nobody
    // knows of: the verdict says what happened (an alarm, or none) instead.
    if (!r.fault.ground_truth) {
      os << FaultVerdict(r.fault) << " | - | - | " << std::setprecision(3) << r.fault.f_hat_final_kg_s
         << " | unknown |\n";
      continue;
    }
    os << (r.fault.detected ? "yes" : "no") << " | ";
    if (r.fault.detection_delay_s) os << std::setprecision(0) << *r.fault.detection_delay_s;
    else os << "-";
    os << " | " << r.fault.false_alarms << " | " << std::setprecision(3) << r.fault.f_hat_final_kg_s << " | "
       << r.fault.f_true_kg_s << " |\n";
  }
  return os.str();
}

const formats::OutputSpec& RunFolderOutputs() {
  static const formats::OutputSpec spec{
      .command = "run", .names = {"kpis.json", "manifest.json"}, .owns_name = IsRunLogFileName};
  return spec;
}

}  // namespace hrsg::supervisor
