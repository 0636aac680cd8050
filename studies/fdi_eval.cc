#include "studies/fdi_eval.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

#include "estimators/cusum.h"
#include "estimators/leak_estimator.h"
#include "supervisor/policy.h"
#include "studies/cells.h"
#include "studies/distributed.h"
#include "studies/report_common.h"
#include "formats/json_rule.h"
#include "supervisor/run_log.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::studies {
namespace {

bool Bad(double v, double lo, double hi) { return !std::isfinite(v) || v < lo || v > hi; }

scenarios::Schedule Sched(std::vector<scenarios::Breakpoint> p) { return scenarios::Schedule(std::move(p)); }

std::string CellName(double size, FdiOnset onset, double ramp) {
  std::ostringstream os;
  os << "fdi-" << ToString(onset) << "-" << (ramp > 0.0 ? "incipient" : "step") << "-" << std::setprecision(3) << size;
  return os.str();
}

nlohmann::ordered_json Opt(const std::optional<double>& v) {
  return v ? formats::NumberJson(*v) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json SpreadJson(const FdiSpread& d) {
  return {{"n", d.n},     {"mean", d.mean},     {"sd", d.sd},   {"q05", d.q05}, {"q25", d.q25},
          {"median", d.median}, {"q75", d.q75}, {"q95", d.q95}, {"max", d.max}};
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
  else if (seeds_per_cell < 1 || seeds_per_cell > 10000)
    os << "seeds_per_cell: " << seeds_per_cell << " (expected 1..10000)";
  else if (Bad(onset_s, 300.0, 1e5)) os << "onset_s: " << onset_s << " (expected 300..1e5 s)";
  return os.str();
}

scenarios::Scenario FdiCellScenario(double size, FdiOnset onset, double ramp, std::uint64_t seed, double noise_sd,
                                    double onset_s) {
  scenarios::Scenario sc;
  sc.name = CellName(size, onset, ramp);
  sc.description = "fdi-eval grid cell";
  sc.duration_s = onset_s + ramp + supervisor::FaultKpis::kSizingDelayS + 600.0;
  sc.dt_s = 1.0;
  sc.seed = seed;
  sc.setpoint_c = Sched({{0.0, 515.0}});
  switch (onset) {
    case FdiOnset::kSteady:
      sc.exhaust_temp_c = Sched({{0.0, 530.0}});
      sc.steam_flow_kg_s = Sched({{0.0, 65.0}});
      break;
    case FdiOnset::kLoadRamp:
      sc.exhaust_temp_c = Sched({{0.0, 530.0}, {onset_s - 100.0, 530.0}, {onset_s + 200.0, 560.0}});
      sc.steam_flow_kg_s = Sched({{0.0, 65.0}});
      break;
    case FdiOnset::kFlowChange:
      sc.exhaust_temp_c = Sched({{0.0, 545.0}});
      sc.steam_flow_kg_s = Sched({{0.0, 65.0}, {onset_s - 60.0, 65.0}, {onset_s + 60.0, 58.0}});
      break;
  }
  scenarios::FaultSpec f;
  f.kind = scenarios::FaultKind::kValveLeak;
  f.start_s = onset_s;
  f.size = size;
  f.ramp_s = ramp;
  sc.faults.push_back(f);
  sc.sensors.temperature_noise_sd_c = noise_sd;
  sc.kpi.from_s = onset_s;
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

FdiSpread FdiSpreadOf(std::vector<double> v) {
  std::erase_if(v, [](double x) { return !std::isfinite(x); });
  FdiSpread d;
  d.n = static_cast<int>(v.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (v.empty()) {
    d.mean = d.sd = d.q05 = d.q25 = d.median = d.q75 = d.q95 = d.max = nan;
    return d;
  }
  std::sort(v.begin(), v.end());
  auto q = [&](double p) {  // type 7: h = (n - 1) p, between order statistics floor(h) and floor(h) + 1
    const double h = (static_cast<double>(v.size()) - 1.0) * p;
    const size_t lo = static_cast<size_t>(std::floor(h));
    const size_t hi = std::min(lo + 1, v.size() - 1);
    return v[lo] + (h - static_cast<double>(lo)) * (v[hi] - v[lo]);
  };
  double sum = 0.0;
  for (double x : v) sum += x;
  d.mean = sum / static_cast<double>(v.size());
  double ss = 0.0;
  for (double x : v) ss += (x - d.mean) * (x - d.mean);
  d.sd = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : nan;
  d.q05 = q(0.05);
  d.q25 = q(0.25);
  d.median = q(0.5);
  d.q75 = q(0.75);
  d.q95 = q(0.95);
  d.max = v.back();
  return d;
}

namespace {

/// One closed-loop run of the evaluation: a run of a grid cell, a cell's
/// noise-free reference, or a fault-free day.
struct FdiWork {
  scenarios::Scenario scenario;
  size_t cell;  ///< index into FdiReport::cells; kNoCell for a fault-free day
  bool noise_free;
};
constexpr size_t kNoCell = static_cast<size_t>(-1);

/// What the evaluation will do, fixed before any run: the report's cells
/// (their runs' seeds set, their results empty) and every run to do.
struct FdiPlan {
  FdiReport rep;
  std::vector<FdiWork> work;
};

/// Refuses invalid options, an unknown policy and an unknown plant before
/// any run, so that a long evaluation cannot fail at its end on a typo.
void CheckFdiOptions(const FdiEvalOptions& opt) {
  if (auto err = opt.Validate(); !err.empty()) throw std::invalid_argument("fdi-eval: " + err);
  supervisor::MakePolicy(opt.policy, supervisor::TunerIds());  // refuse an unknown policy before any run
  {
    scenarios::Scenario probe;
    supervisor::MakePlant(opt.plant, probe);  // and an unknown plant
  }
}

/// The cells of the grid and the work items: every run of every cell, then
/// each cell's noise-free run if asked, then the fault-free days (the last
/// one possibly partial). The seeds follow FdiEvalOptions::seed. Each cell's
/// i.i.d. ARL1 comes from the estimator's `design`.
FdiPlan PlanFdiRuns(const FdiEvalOptions& opt, const estimators::LeakEstimator& design) {
  const double f_design = design.config().design_shift_kg_s;
  FdiPlan plan;
  FdiReport& rep = plan.rep;
  rep.policy = opt.policy;
  rep.plant = opt.plant;
  const auto per_cell = static_cast<std::uint64_t>(opt.seeds_per_cell);
  for (double size : opt.sizes_kg_s)
    for (FdiOnset onset : opt.onsets)
      for (double ramp : opt.ramps_s) {
        FdiCell c;
        c.size_kg_s = size;
        c.onset = onset;
        c.ramp_s = ramp;
        c.onset_s = opt.onset_s;
        c.iid_arl1_s = estimators::ExactArl(design.design_shift_sigma() * size / f_design, design.design().kappa,
                                            design.design().h);
        const size_t i = rep.cells.size();
        for (std::uint64_t k = 0; k < per_cell; ++k) {
          const std::uint64_t seed = opt.seed + i * per_cell + k;
          scenarios::Scenario sc = FdiCellScenario(size, onset, ramp, seed, opt.temperature_noise_sd_c, opt.onset_s);
          if (k == 0) c.scenario = sc.name;
          if (per_cell > 1) sc.name += "-s" + std::to_string(seed);
          c.runs.push_back({});
          c.runs.back().seed = seed;
          plan.work.push_back({std::move(sc), i, false});
        }
        rep.cells.push_back(c);
      }
  if (opt.noise_free_reference)
    for (size_t i = 0; i < rep.cells.size(); ++i) {
      const FdiCell& c = rep.cells[i];
      scenarios::Scenario sc = FdiCellScenario(c.size_kg_s, c.onset, c.ramp_s, c.runs.front().seed, 0.0, opt.onset_s);
      sc.name += "-noise-free";
      plan.work.push_back({std::move(sc), i, true});
    }
  const std::uint64_t day_base = opt.seed + std::max<std::uint64_t>(1000, rep.cells.size() * per_cell);
  for (long d = 0; static_cast<double>(d) < opt.fault_free_days; ++d) {
    const double len = std::min(1.0, opt.fault_free_days - static_cast<double>(d)) * 86400.0;
    if (len < 1.0) break;
    scenarios::Scenario day =
        FdiFaultFreeScenario(day_base + static_cast<std::uint64_t>(d), len, opt.temperature_noise_sd_c);
    plan.work.push_back({std::move(day), kNoCell, false});
  }
  return plan;
}

/// Creates the output folder and removes an older evaluation's files from
/// it before the runs, so that a failed evaluation leaves none that look
/// like its result.
void ClearFdiOutputs(const FdiEvalOptions& opt) {
  if (opt.out_dir.empty()) return;
  const std::filesystem::path out(opt.out_dir);
  std::filesystem::create_directories(out);
  for (const char* f : {"fdi.csv", "fdi.json", "fdi.md", "delay_vs_size.svg", "sizing_since_alarm.svg"})
    std::filesystem::remove(out / f);
}

/// What the evaluation's results depend on besides the runs' names (the
/// resume manifest, studies/distributed.h): the options that shape the runs.
std::string FdiConfig(const FdiEvalOptions& opt, const std::vector<FdiWork>& work) {
  std::ostringstream os;
  os.precision(17);
  os << "policy " << opt.policy << "\nplant " << opt.plant << "\nseed " << opt.seed << "\nseeds_per_cell "
     << opt.seeds_per_cell << "\nonset_s " << opt.onset_s << "\nnoise_sd_c " << opt.temperature_noise_sd_c
     << "\nfault_free_days " << opt.fault_free_days << "\n";
  for (const FdiWork& w : work) os << w.scenario.name << " seed " << w.scenario.seed << " duration_s " << w.scenario.duration_s << "\n";
  return os.str();
}

/// Runs every work item (studies/distributed.h: in parallel, over MPI
/// ranks when started by mpirun; each a separate RunScenario, kept under
/// out_dir/runs/<name> with keep_runs), its result at its index, read back
/// from its cell record. @throws std::runtime_error naming every run that
/// failed, after all ended.
std::vector<supervisor::RunResult> RunFdiWork(const FdiEvalOptions& opt, const std::vector<FdiWork>& work) {
  const std::filesystem::path out(opt.out_dir);
  std::vector<CellSpec> cells;
  for (const FdiWork& w : work) cells.push_back({w.scenario.name, w.scenario.duration_s});
  CellRunOptions co;
  co.study = "fdi-eval";
  co.check = [](const std::string& text, const std::string& where) { RunResultFromCell(text, where); };
  co.out_dir = opt.out_dir;
  co.config = FdiConfig(opt, work);
  co.resume = opt.resume;
  co.threads = opt.threads;
  co.progress = opt.progress;
  const auto run_cell = [&](size_t i) {
    supervisor::RunOptions ro;
    ro.policy = opt.policy;
    ro.plant = opt.plant;
    ro.supervisor.models = opt.models;
    if (opt.keep_runs && !opt.out_dir.empty()) ro.out_dir = (out / "runs" / work[i].scenario.name).string();
    return RunCellJson(supervisor::RunScenario(work[i].scenario, ro), true);
  };
  // Each run's cell file as it ends, so a killed evaluation keeps them.
  const std::vector<CellOutcome> outcomes = RunCells(cells, run_cell, co);
  std::vector<supervisor::RunResult> results(work.size());
  std::string all_errors;
  for (size_t i = 0; i < work.size(); ++i) {
    if (outcomes[i].ok()) {
      results[i] = RunResultFromCell(outcomes[i].text, (out / kCellsFolder / (cells[i].stem + ".json")).string());
      continue;
    }
    if (!all_errors.empty()) all_errors += "; ";
    all_errors += work[i].scenario.name + ": " + outcomes[i].error;
  }
  if (!all_errors.empty()) throw std::runtime_error("fdi-eval: " + all_errors);
  return results;
}

/// One run of a cell scored from its fault KPIs: detection, delay and
/// missed (no raise within the cell's ramp + missed_window_s), the leak at
/// the alarm, the sizing trace and its T_settle, the sizing error.
void ScoreCellRun(const supervisor::FaultKpis& f, double ramp_s, double missed_window_s, FdiCellRun& r) {
  r.detected = f.detected;
  r.delay_s = f.detection_delay_s;
  r.missed = !(r.delay_s && *r.delay_s <= ramp_s + missed_window_s);
  r.false_alarms = f.false_alarms;
  r.f_at_alarm_kg_s = f.f_true_at_alarm_kg_s;
  r.sizing_error_since_alarm_kg_s = f.sizing_error_since_alarm_kg_s;
  {
    // T_settle: from the end of the trace back, the last sample outside the tolerance.
    const auto& e = r.sizing_error_since_alarm_kg_s;
    const double tol = std::max(0.1 * f.f_true_kg_s, 0.02);
    size_t k = e.size();
    while (k > 0 && std::abs(e[k - 1]) <= tol) --k;
    if (k < e.size()) r.sizing_settle_s = static_cast<double>(k) * supervisor::FaultKpis::kSizingTraceStepS;
  }
  r.f_hat_sizing_kg_s = f.f_hat_sizing_kg_s;
  if (f.f_hat_sizing_kg_s && f.f_true_sizing_kg_s) {
    r.sizing_error_kg_s = *f.f_hat_sizing_kg_s - *f.f_true_sizing_kg_s;
    r.sizing_ok = std::abs(*r.sizing_error_kg_s) <= std::max(0.1 * *f.f_true_sizing_kg_s, 0.02);
  }
}

/// The runs' results into the report: each cell's runs in seed order (the
/// work's order), its noise-free delay, and the fault-free days' totals.
void CollectFdiRuns(const FdiEvalOptions& opt, const std::vector<FdiWork>& work,
                    const std::vector<supervisor::RunResult>& results, FdiReport& rep) {
  std::vector<size_t> next_run(rep.cells.size(), 0);
  FdiFaultFree& ff = rep.fault_free;
  for (size_t i = 0; i < work.size(); ++i) {
    const supervisor::FaultKpis& f = results[i].fault;
    if (work[i].cell == kNoCell) {
      ff.days += work[i].scenario.duration_s / 86400.0;
      ++ff.runs;
      ff.false_alarms += f.false_alarms;
      continue;
    }
    FdiCell& c = rep.cells[work[i].cell];
    if (work[i].noise_free) {
      c.noise_free_delay_s = f.detection_delay_s;
      continue;
    }
    ScoreCellRun(f, c.ramp_s, opt.missed_window_s, c.runs[next_run[work[i].cell]++]);
  }
}

/// What the runs add up to: per cell the counts and spreads over its runs;
/// the fault-free alarm rate beside the rate of the estimator's `design`.
void SummariseFdi(const estimators::LeakEstimator& design, FdiReport& rep) {
  for (FdiCell& c : rep.cells) {
    std::vector<double> delays, f_at_alarm, settle;
    std::vector<std::vector<double>> since_alarm;
    for (const FdiCellRun& r : c.runs) {
      if (r.f_at_alarm_kg_s) f_at_alarm.push_back(*r.f_at_alarm_kg_s);
      if (r.sizing_settle_s) settle.push_back(*r.sizing_settle_s);
      if (since_alarm.size() < r.sizing_error_since_alarm_kg_s.size())
        since_alarm.resize(r.sizing_error_since_alarm_kg_s.size());
      for (size_t k = 0; k < r.sizing_error_since_alarm_kg_s.size(); ++k)
        since_alarm[k].push_back(r.sizing_error_since_alarm_kg_s[k]);
      c.detected_runs += r.detected;
      c.missed_runs += r.missed;
      c.sizing_ok_runs += r.sizing_ok;
      c.false_alarms += r.false_alarms;
      if (r.delay_s) delays.push_back(*r.delay_s);
      if (r.sizing_error_kg_s)
        c.max_abs_sizing_error_kg_s = std::max(c.max_abs_sizing_error_kg_s.value_or(0.0), std::abs(*r.sizing_error_kg_s));
    }
    c.delay = FdiSpreadOf(std::move(delays));
    c.f_at_alarm = FdiSpreadOf(std::move(f_at_alarm));
    c.sizing_settle = FdiSpreadOf(std::move(settle));
    for (auto& v : since_alarm) c.sizing_error_since_alarm.push_back(FdiSpreadOf(std::move(v)));
  }
  FdiFaultFree& ff = rep.fault_free;
  ff.alarms_per_day = ff.days > 0.0 ? ff.false_alarms / ff.days : 0.0;
  ff.design_alarms_per_day = 86400.0 / design.config().target_arl0_samples;
}

/// fdi.csv: one row per run of a cell, then one fault_free row.
std::string FdiCsv(const FdiReport& rep) {
  const FdiFaultFree& ff = rep.fault_free;
  std::ostringstream csv;
  csv << "kind,size_kg_s,onset,profile,ramp_s,detected,missed,delay_s,f_hat_sizing_kg_s,sizing_error_kg_s,sizing_ok,"
         "false_alarms,days,alarms_per_day,seed\n";
  for (const auto& c : rep.cells)
    for (const auto& r : c.runs)
      csv << "cell," << c.size_kg_s << "," << ToString(c.onset) << "," << (c.ramp_s > 0.0 ? "incipient" : "step")
          << "," << c.ramp_s << "," << r.detected << "," << r.missed << ","
          << (r.delay_s ? std::to_string(*r.delay_s) : "") << ","
          << (r.f_hat_sizing_kg_s ? std::to_string(*r.f_hat_sizing_kg_s) : "") << ","
          << (r.sizing_error_kg_s ? std::to_string(*r.sizing_error_kg_s) : "") << "," << r.sizing_ok << ","
          << r.false_alarms << ",,," << r.seed << "\n";
  csv << "fault_free,,,,,,,,,,," << ff.false_alarms << "," << ff.days << "," << ff.alarms_per_day << ",\n";
  return csv.str();
}

/// One cell of fdi.json: its summary, then its runs.
nlohmann::ordered_json FdiCellJson(const FdiCell& c) {
  nlohmann::ordered_json o;
  o["scenario"] = c.scenario;
  o["size_kg_s"] = c.size_kg_s;
  o["onset"] = ToString(c.onset);
  o["ramp_s"] = c.ramp_s;
  o["onset_s"] = c.onset_s;
  o["runs"] = c.runs.size();
  o["detected_runs"] = c.detected_runs;
  o["missed_runs"] = c.missed_runs;
  o["sizing_ok_runs"] = c.sizing_ok_runs;
  o["false_alarms"] = c.false_alarms;
  o["delay_s"] = SpreadJson(c.delay);
  o["f_at_alarm_kg_s"] = SpreadJson(c.f_at_alarm);
  o["sizing_settle_s"] = SpreadJson(c.sizing_settle);
  nlohmann::ordered_json trace = nlohmann::ordered_json::array();
  for (size_t k = 0; k < c.sizing_error_since_alarm.size(); ++k) {
    nlohmann::ordered_json e = SpreadJson(c.sizing_error_since_alarm[k]);
    e["t_since_alarm_s"] = static_cast<double>(k) * supervisor::FaultKpis::kSizingTraceStepS;
    trace.push_back(e);
  }
  o["sizing_error_since_alarm_kg_s"] = trace;
  o["max_abs_sizing_error_kg_s"] = Opt(c.max_abs_sizing_error_kg_s);
  o["noise_free_delay_s"] = Opt(c.noise_free_delay_s);
  o["iid_arl1_s"] = c.iid_arl1_s;
  nlohmann::ordered_json runs = nlohmann::ordered_json::array();
  for (const auto& r : c.runs)
    runs.push_back({{"seed", r.seed},
                    {"detected", r.detected},
                    {"missed", r.missed},
                    {"delay_s", Opt(r.delay_s)},
                    {"f_hat_sizing_kg_s", Opt(r.f_hat_sizing_kg_s)},
                    {"sizing_error_kg_s", Opt(r.sizing_error_kg_s)},
                    {"sizing_ok", r.sizing_ok},
                    {"false_alarms", r.false_alarms},
                    {"f_at_alarm_kg_s", Opt(r.f_at_alarm_kg_s)},
                    {"sizing_settle_s", Opt(r.sizing_settle_s)}});
  o["run_results"] = runs;
  return o;
}

/// fdi.json: the evaluation's settings, every cell, the fault-free days.
nlohmann::ordered_json FdiJson(const FdiReport& rep, int seeds_per_cell) {
  const FdiFaultFree& ff = rep.fault_free;
  nlohmann::ordered_json j;
  j["policy"] = rep.policy;
  j["plant"] = rep.plant;
  j["seeds_per_cell"] = seeds_per_cell;
  nlohmann::ordered_json cells = nlohmann::ordered_json::array();
  for (const auto& c : rep.cells) cells.push_back(FdiCellJson(c));
  j["cells"] = cells;
  nlohmann::ordered_json f;
  f["days"] = ff.days;
  f["runs"] = ff.runs;
  f["false_alarms"] = ff.false_alarms;
  f["alarms_per_day"] = ff.alarms_per_day;
  f["design_alarms_per_day"] = ff.design_alarms_per_day;
  j["fault_free"] = f;
  return j;
}

/// fdi.csv, fdi.json and fdi.md into out_dir (if set), each written atomically.
void WriteFdiFiles(const FdiEvalOptions& opt, const FdiReport& rep) {
  if (opt.out_dir.empty()) return;
  const std::filesystem::path out(opt.out_dir);
  supervisor::WriteFileAtomically(out / "fdi.csv", FdiCsv(rep));
  supervisor::WriteFileAtomically(out / "fdi.json", formats::DumpJson(FdiJson(rep, opt.seeds_per_cell), 2) + "\n");  // T37
  supervisor::WriteFileAtomically(out / "fdi.md", FdiMarkdown(rep));
}

}  // namespace

FdiReport RunFdiEval(const FdiEvalOptions& opt) {
  CheckFdiOptions(opt);
  const auto wall0 = std::chrono::steady_clock::now();
  const estimators::LeakEstimator design(estimators::LeakEstimatorConfigFor(opt.plant));
  FdiPlan plan = PlanFdiRuns(opt, design);
  ClearFdiOutputs(opt);
  const std::vector<supervisor::RunResult> results = RunFdiWork(opt, plan.work);
  CollectFdiRuns(opt, plan.work, results, plan.rep);
  SummariseFdi(design, plan.rep);
  plan.rep.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  WriteFdiFiles(opt, plan.rep);
  return std::move(plan.rep);
}

std::string FdiMarkdown(const FdiReport& rep) {
  std::ostringstream os;
  const bool one = std::all_of(rep.cells.begin(), rep.cells.end(), [](const FdiCell& c) { return c.runs.size() == 1; });
  os << "Policy " << rep.policy << ", plant " << rep.plant << ". Delay: first alarm after onset [s]; sizing: f_hat - f "
     << "300 s after the leak reached its size [kg/s]; missed: no alarm within the growth time + 600 s.\n\n";
  if (one) {
    os << "| size [kg/s] | onset | profile | delay [s] | missed | f_hat [kg/s] | sizing error [kg/s] | within tol. | "
          "false alarms |\n";
    os << "|---:|---|---|---:|---|---:|---:|---|---:|\n";
    for (const auto& c : rep.cells) {
      const FdiCellRun& r = c.runs.front();
      os << "| " << c.size_kg_s << " | " << ToString(c.onset) << " | " << (c.ramp_s > 0.0 ? "incipient" : "step")
         << " | " << Fixed(r.delay_s, 0) << " | " << (r.missed ? "yes" : "no") << " | " << Fixed(r.f_hat_sizing_kg_s, 4)
         << " | " << Fixed(r.sizing_error_kg_s, 4) << " | " << (r.sizing_ok ? "yes" : "no") << " | " << r.false_alarms
         << " |\n";
    }
  } else {
    auto num = [](double v, int digits) { return Fixed(std::isfinite(v) ? std::optional<double>(v) : std::nullopt, digits); };
    os << "Delays over the runs that raised an alarm: mean ± sd and the 5, 25, 50, 75, 95 % quantiles (type 7). "
          "Noise-free: the same cell without sensor noise (if run); i.i.d.: Page's zero-state ARL1 of the design for an "
          "i.i.d. shift of size / sigma_eps.\n\n";
    os << "| size [kg/s] | onset | profile | runs | missed | delay mean ± sd [s] | q05 | q25 | median | q75 | q95 | max "
          "| noise-free [s] | i.i.d. ARL1 [s] | f at alarm, median [kg/s] | sized within tol. "
          "| max abs sizing error [kg/s] | T_settle median / q95 / max [s] | false alarms |\n";
    os << "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& c : rep.cells) {
      const auto& d = c.delay;
      os << "| " << c.size_kg_s << " | " << ToString(c.onset) << " | " << (c.ramp_s > 0.0 ? "incipient" : "step")
         << " | " << c.runs.size() << " | " << c.missed_runs << " | " << num(d.mean, 1) << " ± " << num(d.sd, 1)
         << " | " << num(d.q05, 1) << " | " << num(d.q25, 1) << " | " << num(d.median, 1) << " | " << num(d.q75, 1)
         << " | " << num(d.q95, 1) << " | " << num(d.max, 0) << " | " << Fixed(c.noise_free_delay_s, 0) << " | "
         << num(c.iid_arl1_s, 1) << " | " << num(c.f_at_alarm.median, 4) << " | " << c.sizing_ok_runs << "/"
         << c.runs.size() << " | "
         << Fixed(c.max_abs_sizing_error_kg_s, 4) << " | " << num(c.sizing_settle.median, 0) << " / "
         << num(c.sizing_settle.q95, 0) << " / " << num(c.sizing_settle.max, 0) << " | " << c.false_alarms << " |\n";
    }
  }
  const auto& ff = rep.fault_free;
  os << "\nFault-free: " << ff.false_alarms << " false alarms in " << std::setprecision(4) << ff.days << " days ("
     << ff.runs << " runs): " << ff.alarms_per_day << " per day (design " << ff.design_alarms_per_day << " per day).\n";
  return os.str();
}

namespace {

namespace fs = std::filesystem;
using report_detail::Gp;
using report_detail::Num;
using report_detail::PolicyColor;
using report_detail::Script;

/// T26's figure into `file`: per (onset, profile), the delay against the
/// size. False (nothing added to `s`) if no cell alarmed.
bool DelayFigure(Script& s, const FdiReport& rep, const fs::path& file) {
  const double f_design = estimators::LeakEstimatorConfigFor(rep.plant).design_shift_kg_s;
  std::vector<std::pair<FdiOnset, bool>> series;  // in grid order
  for (const auto& c : rep.cells) {
    const std::pair<FdiOnset, bool> key{c.onset, c.ramp_s > 0.0};
    if (std::find(series.begin(), series.end(), key) == series.end()) series.push_back(key);
  }
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = 0.0, y_lo = x_lo, y_hi = 0.0;
  std::vector<std::string> blocks;
  for (size_t k = 0; k < series.size(); ++k) {
    std::vector<std::vector<std::string>> rows;
    // Series side by side: a small multiplicative offset on the log axis.
    const double shift = std::pow(1.06, static_cast<double>(k) - 0.5 * static_cast<double>(series.size() - 1));
    for (const auto& c : rep.cells) {
      if (c.onset != series[k].first || (c.ramp_s > 0.0) != series[k].second || c.delay.n == 0) continue;
      const auto& d = c.delay;
      const double ref = c.noise_free_delay_s.value_or(std::numeric_limits<double>::quiet_NaN());
      rows.push_back({Num(c.size_kg_s * shift), Num(d.median), Num(d.q25), Num(d.q75), Num(d.q05), Num(d.q95),
                      Num(d.mean), Num(ref)});
      x_lo = std::min(x_lo, c.size_kg_s);
      x_hi = std::max(x_hi, c.size_kg_s);
      for (double v : {d.q05, d.q95, ref})
        if (std::isfinite(v) && v > 0.0) y_lo = std::min(y_lo, v), y_hi = std::max(y_hi, v);
    }
    blocks.push_back(rows.empty() ? "" : s.Rows(rows));
  }
  if (!(x_hi > 0.0)) return false;
  if (!(y_hi > 0.0)) y_lo = 0.5, y_hi = 2.0;
  s.Begin(file, 1000, 560);
  s << "set logscale xy\nset xrange [" << Num(x_lo / 1.35) << ":" << Num(x_hi * 1.35) << "]\nset yrange ["
    << Num(std::max(0.5, y_lo / 1.5)) << ":" << Num(y_hi * 1.5) << "]\n";
  std::vector<double> sizes;
  for (const auto& c : rep.cells)
    if (std::find(sizes.begin(), sizes.end(), c.size_kg_s) == sizes.end()) sizes.push_back(c.size_kg_s);
  std::string xtics = "set xtics (";
  for (size_t i = 0; i < sizes.size(); ++i) xtics += (i ? ", " : "") + Gp(Num(sizes[i], 4)) + " " + Num(sizes[i]);
  s << xtics << ")\nset ytics (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000)\n";
  s << "set arrow 1 from " << Num(f_design) << ", graph 0 to " << Num(f_design)
    << ", graph 1 nohead dt 2 lc rgb '#777777'\nset label 1 " << Gp("f_design") << " at " << Num(f_design * 1.02)
    << ", graph 0.95 left textcolor rgb '#555555'\n";
  s << "set xlabel 'leak size f [kg/s]'\nset ylabel 'detection delay [s]'\nset key outside right top vertical Left "
       "reverse\nset title "
    << Gp("Detection delay against leak size: median (line), 25-75 % (thick), 5-95 % (thin), mean (ring)") << "\n";
  std::string plot = "plot ";
  bool any = false;
  for (size_t k = 0; k < series.size(); ++k) {
    if (blocks[k].empty()) continue;
    const std::string colour = Gp(PolicyColor(k));
    const std::string name = std::string(ToString(series[k].first)) + (series[k].second ? ", incipient" : ", step");
    plot += std::string(any ? ", " : "") + blocks[k] + " using 1:2:5:6 with yerrorbars lw 1 pt 7 ps 0.7 lc rgb " +
            colour + " title " + Gp(name) + ", " + blocks[k] + " using 1:2:3:4 with yerrorbars lw 4 pt 7 ps 0.7 lc rgb " +
            colour + " notitle, " + blocks[k] + " using 1:2 with lines lw 1.5 lc rgb " + colour + " notitle, " +
            blocks[k] + " using 1:7 with points pt 6 ps 1.3 lc rgb " + colour + " notitle, " + blocks[k] +
            " using 1:8 with points pt 2 ps 1.0 lc rgb " + colour + " notitle";
    any = true;
  }
  const bool any_reference =
      std::any_of(rep.cells.begin(), rep.cells.end(), [](const FdiCell& c) { return c.noise_free_delay_s.has_value(); });
  if (any_reference) plot += ", NaN with points pt 2 lc rgb '#444444' title 'noise-free run (x)'";
  s << plot << "\n";
  s.End();
  return true;
}

/// T27's figure into `file`: per cell, the sizing error against the time
/// since the alarm. False (nothing added to `s`) if no run has a trace.
bool SizingFigure(Script& s, const FdiReport& rep, const fs::path& file) {
  double e_lo = -0.02, e_hi = 0.02;
  std::vector<std::pair<std::string, std::string>> traces;  // block, title
  for (const auto& c : rep.cells) {
    std::vector<std::vector<std::string>> rows;
    for (size_t k = 0; k < c.sizing_error_since_alarm.size(); ++k) {
      const FdiSpread& e = c.sizing_error_since_alarm[k];
      if (e.n == 0) continue;
      rows.push_back({Num(static_cast<double>(k) * supervisor::FaultKpis::kSizingTraceStepS), Num(e.median), Num(e.q05),
                      Num(e.q95)});
      for (double v : {e.q05, e.q95})
        if (std::isfinite(v)) e_lo = std::min(e_lo, v), e_hi = std::max(e_hi, v);
    }
    if (rows.empty()) continue;
    std::ostringstream title;
    title << c.size_kg_s << " kg/s, " << ToString(c.onset) << (c.ramp_s > 0.0 ? ", incipient" : ", step");
    traces.push_back({s.Rows(rows), title.str()});
  }
  if (traces.empty()) return false;
  e_lo = std::max(e_lo, -0.3), e_hi = std::min(e_hi, 0.3);  // the first seconds' errors would flatten the rest
  s.Begin(file, 1000, 560);
  s << "set xrange [0:" << Num(supervisor::FaultKpis::kSizingTraceS) << "]\nset yrange [" << Num(e_lo * 1.1) << ":"
    << Num(e_hi * 1.1) << "]\n";
  s << "set xlabel 'time since the alarm [s]'\nset ylabel 'sizing error f_hat - f [kg/s]'\nset key outside right "
       "top vertical Left reverse\nset title "
    << Gp("Sizing error after the alarm: median (line), 5-95 % of the runs (band); dashed: +-0.02 kg/s") << "\n";
  s << "set arrow 1 from graph 0, first 0.02 to graph 1, first 0.02 nohead dt 2 lc rgb '#777777'\n"
       "set arrow 2 from graph 0, first -0.02 to graph 1, first -0.02 nohead dt 2 lc rgb '#777777'\n"
       "set style fill transparent solid 0.18 noborder\n";
  std::string plot = "plot 0 with lines lc rgb '#bbbbbb' notitle";
  for (size_t k = 0; k < traces.size(); ++k) {
    const std::string colour = Gp(PolicyColor(k));
    plot += ", " + traces[k].first + " using 1:3:4 with filledcurves lc rgb " + colour + " notitle, " +
            traces[k].first + " using 1:2 with lines lw 1.8 lc rgb " + colour + " title " + Gp(traces[k].second);
  }
  s << plot << "\n";
  s.End();
  return true;
}

}  // namespace

void RequireFdiFigureTools(const std::string& gnuplot) { report_detail::RequireGnuplot(gnuplot, "--no-figure"); }

std::vector<std::filesystem::path> WriteFdiFigures(const FdiReport& rep, const std::filesystem::path& dir,
                                                   std::vector<std::string>& notes, const std::string& gnuplot) {
  const fs::path program = report_detail::RequireGnuplot(gnuplot, "--no-figure");
  const fs::path partial = dir / "fdi_figure.partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial);
  Script s(2000);
  std::vector<report_detail::Figure> figs;
  if (DelayFigure(s, rep, partial / "delay_vs_size.svg"))
    figs.push_back({"fdi_delay", "delay_vs_size", "Detection delay against leak size", "", "", ""});
  else
    report_detail::AddNote(notes, "delay_vs_size.svg not drawn: no cell raised an alarm");
  if (SizingFigure(s, rep, partial / "sizing_since_alarm.svg"))
    figs.push_back({"fdi_sizing", "sizing_since_alarm", "Sizing error after the alarm", "", "", ""});
  else
    report_detail::AddNote(notes, "sizing_since_alarm.svg not drawn: no run has a sizing trace");
  report_detail::RenderFigures(program, s, partial, figs);
  std::vector<fs::path> written;
  for (const auto& f : figs) {
    written.push_back(dir / (f.id + ".svg"));
    fs::rename(partial / (f.id + ".svg"), written.back());
  }
  fs::remove_all(partial, ec);
  return written;
}

const formats::OutputSpec& FdiEvalOutputs() {
  static const formats::OutputSpec spec{
      .command = "fdi-eval",
      .names = {"fdi.csv", "fdi.json", "fdi.md", "delay_vs_size.svg", "sizing_since_alarm.svg", "fdi_figure", "runs",
                "cells", "cells.manifest", "cells.running", "accounting.json"}};
  return spec;
}

}  // namespace hrsg::studies
