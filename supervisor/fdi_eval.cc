#include "supervisor/fdi_eval.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

#include "estimators/leak_estimator.h"
#include "supervisor/policy.h"
#include "supervisor/json_rule.h"
#include "supervisor/run_log.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::supervisor {
namespace {

constexpr double kOnsetS = 1000.0;

bool Bad(double v, double lo, double hi) { return !std::isfinite(v) || v < lo || v > hi; }

scenarios::Schedule Sched(std::vector<scenarios::Breakpoint> p) { return scenarios::Schedule(std::move(p)); }

std::string CellName(double size, FdiOnset onset, double ramp) {
  std::ostringstream os;
  os << "fdi-" << ToString(onset) << "-" << (ramp > 0.0 ? "incipient" : "step") << "-" << std::setprecision(3) << size;
  return os.str();
}

nlohmann::ordered_json Opt(const std::optional<double>& v) {
  return v ? NumberJson(*v) : nlohmann::ordered_json(nullptr);
}

std::string Fixed(const std::optional<double>& v, int digits) {
  if (!v) return "-";
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << *v;
  return os.str();
}

}  // namespace

const char* ToString(FdiOnset o) {
  switch (o) {
    case FdiOnset::kSteady: return "steady";
    case FdiOnset::kLoadRamp: return "load_ramp";
    case FdiOnset::kFlowChange: return "flow_change";
  }
  return "unknown";
}

std::string FdiEvalOptions::Validate() const {
  std::ostringstream os;
  for (double s : sizes_kg_s)
    if (Bad(s, 1e-4, 2.0)) {
      os << "sizes_kg_s: " << s << " (expected 1e-4..2 kg/s)";
      return os.str();
    }
  for (double r : ramps_s)
    if (Bad(r, 0.0, 1e5)) {
      os << "ramps_s: " << r << " (expected 0..1e5 s)";
      return os.str();
    }
  if (Bad(fault_free_days, 0.0, 3650.0)) os << "fault_free_days: " << fault_free_days << " (expected 0..3650)";
  else if (Bad(missed_window_s, 1.0, 1e5)) os << "missed_window_s: " << missed_window_s << " (expected 1..1e5 s)";
  else if (Bad(temperature_noise_sd_c, 0.0, 5.0))
    os << "temperature_noise_sd_c: " << temperature_noise_sd_c << " (expected 0..5 degC)";
  else if (threads < 0) os << "threads: " << threads << " (expected >= 0)";
  return os.str();
}

scenarios::Scenario FdiCellScenario(double size, FdiOnset onset, double ramp, std::uint64_t seed, double noise_sd) {
  scenarios::Scenario sc;
  sc.name = CellName(size, onset, ramp);
  sc.description = "fdi-eval grid cell";
  sc.duration_s = kOnsetS + ramp + FaultKpis::kSizingDelayS + 600.0;
  sc.dt_s = 1.0;
  sc.seed = seed;
  sc.setpoint_c = Sched({{0.0, 515.0}});
  switch (onset) {
    case FdiOnset::kSteady:
      sc.exhaust_temp_c = Sched({{0.0, 530.0}});
      sc.steam_flow_kg_s = Sched({{0.0, 65.0}});
      break;
    case FdiOnset::kLoadRamp:
      sc.exhaust_temp_c = Sched({{0.0, 530.0}, {kOnsetS - 100.0, 530.0}, {kOnsetS + 200.0, 560.0}});
      sc.steam_flow_kg_s = Sched({{0.0, 65.0}});
      break;
    case FdiOnset::kFlowChange:
      sc.exhaust_temp_c = Sched({{0.0, 545.0}});
      sc.steam_flow_kg_s = Sched({{0.0, 65.0}, {kOnsetS - 60.0, 65.0}, {kOnsetS + 60.0, 58.0}});
      break;
  }
  scenarios::FaultSpec f;
  f.kind = scenarios::FaultKind::kValveLeak;
  f.start_s = kOnsetS;
  f.size = size;
  f.ramp_s = ramp;
  sc.faults.push_back(f);
  sc.sensors.temperature_noise_sd_c = noise_sd;
  sc.kpi.from_s = kOnsetS;
  return sc;
}

scenarios::Scenario FdiFaultFreeScenario(std::uint64_t seed, double duration_s, double noise_sd) {
  std::mt19937_64 rng(seed);
  auto uni = [&](double lo, double hi) { return lo + (hi - lo) * std::generate_canonical<double, 53>(rng); };
  std::vector<scenarios::Breakpoint> tgt{{0.0, 530.0}}, flow{{0.0, 65.0}}, sp{{0.0, 515.0}};
  double t = uni(600.0, 3000.0), tg = 530.0, fl = 65.0, r = 515.0;
  while (t < duration_s) {
    const double kind = uni(0.0, 1.0);
    if (kind < 0.6) {  // load move: T_gt and the steam flow together, at <= 0.1 degC/s
      const double tg_new = uni(530.0, 575.0);
      const double fl_new = std::clamp(65.0 + 0.2 * (tg_new - 550.0) + uni(-3.0, 3.0), 56.0, 72.0);
      const double len = std::max(120.0, std::abs(tg_new - tg) / uni(0.05, 0.1));
      tgt.push_back({t, tg});
      tgt.push_back({t + len, tg_new});
      flow.push_back({t, fl});
      flow.push_back({t + len, fl_new});
      tg = tg_new;
      fl = fl_new;
      t += len;
    } else if (kind < 0.85) {  // steam-flow change alone, over 60..300 s
      const double fl_new = std::clamp(fl + uni(-7.0, 7.0), 56.0, 72.0);
      const double len = uni(60.0, 300.0);
      flow.push_back({t, fl});
      flow.push_back({t + len, fl_new});
      fl = fl_new;
      t += len;
    } else {  // setpoint step of up to +-5 degC around 515
      const double r_new = std::clamp(r + uni(-5.0, 5.0), 510.0, 520.0);
      sp.push_back({t, r});
      sp.push_back({t + 1.0, r_new});
      r = r_new;
      t += 1.0;
    }
    t += uni(1500.0, 6000.0);
  }
  scenarios::Scenario sc;
  std::ostringstream name;
  name << "fdi-fault-free-" << seed;
  sc.name = name.str();
  sc.description = "fdi-eval fault-free day: random load ramps, steam-flow changes, setpoint steps";
  sc.duration_s = duration_s;
  sc.dt_s = 1.0;
  sc.seed = seed;
  sc.setpoint_c = Sched(std::move(sp));
  sc.exhaust_temp_c = Sched(std::move(tgt));
  sc.steam_flow_kg_s = Sched(std::move(flow));
  sc.sensors.temperature_noise_sd_c = noise_sd;
  return sc;
}

FdiReport RunFdiEval(const FdiEvalOptions& opt) {
  if (auto err = opt.Validate(); !err.empty()) throw std::invalid_argument("fdi-eval: " + err);
  MakePolicy(opt.policy, TunerIds());  // refuse an unknown policy before any run
  {
    scenarios::Scenario probe;
    MakePlant(opt.plant, probe);  // and an unknown plant
  }
  const auto wall0 = std::chrono::steady_clock::now();

  // Work items: grid cells, then fault-free days (the last one possibly partial).
  std::vector<scenarios::Scenario> work;
  FdiReport rep;
  rep.policy = opt.policy;
  rep.plant = opt.plant;
  for (double size : opt.sizes_kg_s)
    for (FdiOnset onset : opt.onsets)
      for (double ramp : opt.ramps_s) {
        FdiCell c;
        c.size_kg_s = size;
        c.onset = onset;
        c.ramp_s = ramp;
        c.onset_s = kOnsetS;
        const std::uint64_t seed = opt.seed + rep.cells.size();
        work.push_back(FdiCellScenario(size, onset, ramp, seed, opt.temperature_noise_sd_c));
        c.scenario = work.back().name;
        rep.cells.push_back(c);
      }
  const size_t n_cells = work.size();
  for (long d = 0; static_cast<double>(d) < opt.fault_free_days; ++d) {
    const double len = std::min(1.0, opt.fault_free_days - static_cast<double>(d)) * 86400.0;
    if (len < 1.0) break;
    work.push_back(FdiFaultFreeScenario(opt.seed + 1000 + static_cast<std::uint64_t>(d), len, opt.temperature_noise_sd_c));
  }

  const std::filesystem::path out(opt.out_dir);
  if (!opt.out_dir.empty()) {
    std::filesystem::create_directories(out);
    for (const char* f : {"fdi.csv", "fdi.json", "fdi.md"}) std::filesystem::remove(out / f);
  }
  const int n = static_cast<int>(work.size());
  std::vector<RunResult> results(n);
  std::vector<std::string> errors(n);
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    RunOptions ro;
    ro.policy = opt.policy;
    ro.plant = opt.plant;
    if (opt.keep_runs && !opt.out_dir.empty()) ro.out_dir = (out / "runs" / work[i].name).string();
    try {
      results[i] = RunScenario(work[i], ro);
    } catch (const std::exception& ex) {
      errors[i] = work[i].name + ": " + ex.what();
    }
  }
  std::string all_errors;
  for (const auto& e : errors)
    if (!e.empty()) {
      if (!all_errors.empty()) all_errors += "; ";
      all_errors += e;
    }
  if (!all_errors.empty()) throw std::runtime_error("fdi-eval: " + all_errors);

  for (size_t i = 0; i < n_cells; ++i) {
    FdiCell& c = rep.cells[i];
    const FaultKpis& f = results[i].fault;
    c.detected = f.detected;
    c.delay_s = f.detection_delay_s;
    c.missed = !(c.delay_s && *c.delay_s <= c.ramp_s + opt.missed_window_s);
    c.false_alarms = f.false_alarms;
    c.f_hat_sizing_kg_s = f.f_hat_sizing_kg_s;
    if (f.f_hat_sizing_kg_s && f.f_true_sizing_kg_s) {
      c.sizing_error_kg_s = *f.f_hat_sizing_kg_s - *f.f_true_sizing_kg_s;
      c.sizing_ok = std::abs(*c.sizing_error_kg_s) <= std::max(0.1 * *f.f_true_sizing_kg_s, 0.02);
    }
  }
  FdiFaultFree& ff = rep.fault_free;
  for (size_t i = n_cells; i < work.size(); ++i) {
    ff.days += work[i].duration_s / 86400.0;
    ++ff.runs;
    ff.false_alarms += results[i].fault.false_alarms;
  }
  ff.alarms_per_day = ff.days > 0.0 ? ff.false_alarms / ff.days : 0.0;
  ff.design_alarms_per_day = 86400.0 / estimators::LeakEstimatorConfigFor(opt.plant).target_arl0_samples;
  rep.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  if (!opt.out_dir.empty()) {
    std::ostringstream csv;
    csv << "kind,size_kg_s,onset,profile,ramp_s,detected,missed,delay_s,f_hat_sizing_kg_s,sizing_error_kg_s,sizing_ok,"
           "false_alarms,days,alarms_per_day\n";
    for (const auto& c : rep.cells) {
      csv << "cell," << c.size_kg_s << "," << ToString(c.onset) << "," << (c.ramp_s > 0.0 ? "incipient" : "step") << ","
          << c.ramp_s << "," << c.detected << "," << c.missed << "," << (c.delay_s ? std::to_string(*c.delay_s) : "")
          << "," << (c.f_hat_sizing_kg_s ? std::to_string(*c.f_hat_sizing_kg_s) : "") << ","
          << (c.sizing_error_kg_s ? std::to_string(*c.sizing_error_kg_s) : "") << "," << c.sizing_ok << ","
          << c.false_alarms << ",,\n";
    }
    csv << "fault_free,,,,,,,,,,," << ff.false_alarms << "," << ff.days << "," << ff.alarms_per_day << "\n";
    WriteFileAtomically(out / "fdi.csv", csv.str());

    nlohmann::ordered_json j;
    j["policy"] = rep.policy;
    j["plant"] = rep.plant;
    nlohmann::ordered_json cells = nlohmann::ordered_json::array();
    for (const auto& c : rep.cells) {
      nlohmann::ordered_json o;
      o["scenario"] = c.scenario;
      o["size_kg_s"] = c.size_kg_s;
      o["onset"] = ToString(c.onset);
      o["ramp_s"] = c.ramp_s;
      o["onset_s"] = c.onset_s;
      o["detected"] = c.detected;
      o["missed"] = c.missed;
      o["delay_s"] = Opt(c.delay_s);
      o["f_hat_sizing_kg_s"] = Opt(c.f_hat_sizing_kg_s);
      o["sizing_error_kg_s"] = Opt(c.sizing_error_kg_s);
      o["sizing_ok"] = c.sizing_ok;
      o["false_alarms"] = c.false_alarms;
      cells.push_back(o);
    }
    j["cells"] = cells;
    nlohmann::ordered_json f;
    f["days"] = ff.days;
    f["runs"] = ff.runs;
    f["false_alarms"] = ff.false_alarms;
    f["alarms_per_day"] = ff.alarms_per_day;
    f["design_alarms_per_day"] = ff.design_alarms_per_day;
    j["fault_free"] = f;
    StringifyNonFinite(j);  // T37 (json_rule.h)
    WriteFileAtomically(out / "fdi.json", j.dump(2) + "\n");
    WriteFileAtomically(out / "fdi.md", FdiMarkdown(rep));
  }
  return rep;
}

std::string FdiMarkdown(const FdiReport& rep) {
  std::ostringstream os;
  os << "Policy " << rep.policy << ", plant " << rep.plant << ". Delay: first alarm after onset [s]; sizing: f_hat - f "
     << "300 s after the leak reached its size [kg/s]; missed: no alarm within the growth time + 600 s.\n\n";
  os << "| size [kg/s] | onset | profile | delay [s] | missed | f_hat [kg/s] | sizing error [kg/s] | within tol. | "
        "false alarms |\n";
  os << "|---:|---|---|---:|---|---:|---:|---|---:|\n";
  for (const auto& c : rep.cells) {
    os << "| " << c.size_kg_s << " | " << ToString(c.onset) << " | " << (c.ramp_s > 0.0 ? "incipient" : "step") << " | "
       << Fixed(c.delay_s, 0) << " | " << (c.missed ? "yes" : "no") << " | " << Fixed(c.f_hat_sizing_kg_s, 4) << " | "
       << Fixed(c.sizing_error_kg_s, 4) << " | " << (c.sizing_ok ? "yes" : "no") << " | " << c.false_alarms << " |\n";
  }
  const auto& ff = rep.fault_free;
  os << "\nFault-free: " << ff.false_alarms << " false alarms in " << std::setprecision(4) << ff.days << " days ("
     << ff.runs << " runs): " << ff.alarms_per_day << " per day (design " << ff.design_alarms_per_day << " per day).\n";
  return os.str();
}

}  // namespace hrsg::supervisor
