#include "studies/campaign.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "estimators/leak_estimator.h"
#include "studies/cells.h"
#include "studies/distributed.h"
#include "studies/fdi_eval.h"
#include "supervisor/policy.h"
#include "formats/json_rule.h"
#include "supervisor/run_log.h"

namespace hrsg::studies {
namespace {

constexpr double kWindowS = 600.0;     // ISA-18.2 flood window: 10 min
constexpr int kFloodCount = 10;        // a flood is more than 10 alarms in 10 min
constexpr double kChatterS = 60.0;     // chattering: 3 or more of one alarm in 60 s
constexpr int kChatterCount = 3;

// Episodes of kChatterCount or more times within kChatterS; an episode ends
// before the next one can start (its alarms are not counted twice).
int ChatterEpisodes(const std::vector<double>& t) {
  int episodes = 0;
  long last_end = -1;
  for (long i = kChatterCount - 1; i < static_cast<long>(t.size()); ++i) {
    const long first = i - (kChatterCount - 1);
    if (first > last_end && t[i] - t[first] <= kChatterS) {
      ++episodes;
      last_end = i;
    }
  }
  return episodes;
}

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * std::generate_canonical<double, 53>(rng);
}

std::vector<std::string> PoliciesOr(const std::vector<std::string>& given) {
  if (!given.empty()) return given;
  return supervisor::PolicyNames(supervisor::TunerIds());
}

std::string Label(std::string_view kind, double start_s) {
  std::ostringstream os;
  os << kind << "@" << std::llround(start_s);
  return os.str();
}

}  // namespace

bool IsAnnunciated(const supervisor::Event& e) {
  // The oscillation and saturation monitor's latch, the stability check's
  // bar and the fallbacks they cause are the supervisor's own remedy (PI
  // already drives); logged, like switches.
  if ((e.kind == "tuner_latch" || e.kind == "fallback") &&
      (e.reason == supervisor::cause::kOscillation || e.reason == supervisor::cause::kSaturation || e.reason == supervisor::cause::kStability))
    return false;
  if (e.kind == "alarm_raise" || e.kind == "fallback" || e.kind == "simplex_reject" || e.kind == "tuner_latch" ||
      e.kind == "log_error")
    return true;
  // The residual's noise above the detector's design (T29): its raise, not its clear.
  if (e.kind == "noise_alarm") return e.to == "high";
  // The operator is alarmed when the command is held too long, and told when
  // the loop closes on the model substitute for y (up to 30 min of it).
  if (e.kind == "input_fallback") return e.to == "operator" || e.to == "substitute";
  // "y:good" -> "y:bad": the start of an input fault; its end is not an alarm.
  if (e.kind == "input_quality") return !e.to.ends_with(":good");
  return false;
}

AlarmRates ComputeAlarmRates(const std::vector<supervisor::Event>& events, double duration_s) {
  AlarmRates r;
  r.days = duration_s / 86400.0;
  std::vector<double> alarm_t, switch_t;
  std::map<std::string, std::vector<double>> per_source;
  for (const auto& e : events) {
    if (e.kind == "switch") {
      switch_t.push_back(e.t_s);
      continue;
    }
    if (!IsAnnunciated(e)) continue;
    alarm_t.push_back(e.t_s);
    ++r.by_kind[e.kind];
    std::string key = e.kind;
    key += '|';
    key += e.from;
    key += '|';
    key += e.reason;
    per_source[key].push_back(e.t_s);
  }
  r.annunciated = static_cast<long>(alarm_t.size());
  // Sliding 10-minute window. A flood starts at the alarm that makes the
  // window hold more than 10; the next flood can start only 10 minutes later,
  // so one burst counts once however long it lasts within that time.
  double flood_until = -std::numeric_limits<double>::infinity();
  for (size_t i = 0, j = 0; i < alarm_t.size(); ++i) {
    while (alarm_t[i] - alarm_t[j] >= kWindowS) ++j;
    const int in_window = static_cast<int>(i - j + 1);
    r.max_per_10min = std::max(r.max_per_10min, in_window);
    if (in_window > kFloodCount && alarm_t[i] >= flood_until) {
      ++r.floods;
      flood_until = alarm_t[i] + kWindowS;
    }
  }
  for (const auto& [key, t] : per_source) r.chattering += ChatterEpisodes(t);
  r.switches = static_cast<long>(switch_t.size());
  r.switch_chattering = ChatterEpisodes(switch_t);
  r.per_day = r.days > 0.0 ? static_cast<double>(r.annunciated) / r.days : 0.0;
  r.switches_per_hour = duration_s > 0.0 ? static_cast<double>(r.switches) / (duration_s / 3600.0) : 0.0;
  return r;
}

void Accumulate(AlarmRates& total, const AlarmRates& part) {
  total.days += part.days;
  total.annunciated += part.annunciated;
  total.max_per_10min = std::max(total.max_per_10min, part.max_per_10min);
  total.floods += part.floods;
  total.chattering += part.chattering;
  total.switches += part.switches;
  total.switch_chattering += part.switch_chattering;
  for (const auto& [k, n] : part.by_kind) total.by_kind[k] += n;
  total.per_day = total.days > 0.0 ? static_cast<double>(total.annunciated) / total.days : 0.0;
  total.switches_per_hour = total.days > 0.0 ? static_cast<double>(total.switches) / (total.days * 24.0) : 0.0;
}

void InvariantCounts::Add(const InvariantCounts& o) {
  steps += o.steps;
  invalid_u += o.invalid_u;
  bad_active += o.bad_active;
  unlogged_switches += o.unlogged_switches;
  nonfinite_statistic += o.nonfinite_statistic;
}

double ResidentMiB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) {
      std::istringstream is(line.substr(6));
      double kib = 0.0;
      if (is >> kib) return kib / 1024.0;
    }
  return std::numeric_limits<double>::quiet_NaN();
}

std::string CampaignOptions::Validate() const {
  std::ostringstream os;
  if (scripts < 1) os << "scripts: " << scripts << " (expected >= 1)";
  else if (!std::isfinite(script_s) || script_s < 600.0) os << "script_s: " << script_s << " (expected >= 600)";
  else if (!std::isfinite(stall_ms) || stall_ms < 0.0) os << "stall_ms: " << stall_ms << " (expected >= 0)";
  else if (threads < 0) os << "threads: " << threads << " (expected >= 0)";
  return os.str();
}

std::string SoakOptions::Validate() const {
  std::ostringstream os;
  if (!std::isfinite(days) || days <= 0.0) os << "days: " << days << " (expected > 0)";
  else if (threads < 0) os << "threads: " << threads << " (expected >= 0)";
  return os.str();
}

namespace {

// Channels a sensor fault can hit, as the scenario format names them.
constexpr const char* kChannels[] = {"y", "x2", "t_in", "t_gt", "steam_flow"};
// A value far outside the physical range of each channel, for out_of_range.
constexpr double kOutOfRange[] = {2000.0, -50.0, 2000.0, -50.0, -10.0};

// One random sensor fault from `start` (docs/reliability.md T01-T06): a 10-60 s
// NaN, Inf or out-of-range episode, a 60-600 s freeze, a one-sample spike of
// +-20..80 (channel units), a drift of up to 0.1 degC/min for 10-60 min, or
// a 1-30 s dropout.
void AddSensorFault(scenarios::Scenario& sc, std::mt19937_64& rng, double start, std::vector<std::string>& labels) {
  using scenarios::FaultKind;
  static constexpr scenarios::SensorChannel kCh[] = {scenarios::SensorChannel::kY, scenarios::SensorChannel::kX2,
                                                     scenarios::SensorChannel::kTin, scenarios::SensorChannel::kTgt,
                                                     scenarios::SensorChannel::kSteamFlow};
  static constexpr FaultKind kKinds[] = {FaultKind::kSensorNaN,    FaultKind::kSensorInf,   FaultKind::kSensorOutOfRange,
                                         FaultKind::kSensorFrozen, FaultKind::kSensorSpike, FaultKind::kSensorDrift,
                                         FaultKind::kSensorDropout};
  const size_t ch = static_cast<size_t>(rng() % 5);
  scenarios::FaultSpec f;
  f.kind = kKinds[rng() % 7];
  f.channel = kCh[ch];
  f.start_s = start;
  switch (f.kind) {
    case FaultKind::kSensorNaN: f.end_s = start + std::floor(Uniform(rng, 10.0, 61.0)); break;
    case FaultKind::kSensorInf:
      f.end_s = start + std::floor(Uniform(rng, 10.0, 61.0));
      f.sign = (rng() % 2) ? 1 : -1;
      break;
    case FaultKind::kSensorOutOfRange:
      f.end_s = start + std::floor(Uniform(rng, 10.0, 61.0));
      f.value = kOutOfRange[ch];
      break;
    case FaultKind::kSensorFrozen: f.end_s = start + std::floor(Uniform(rng, 60.0, 601.0)); break;
    case FaultKind::kSensorSpike: f.size = ((rng() % 2) ? 1.0 : -1.0) * Uniform(rng, 20.0, 80.0); break;
    case FaultKind::kSensorDrift:
      f.rate_per_s = ((rng() % 2) ? 1.0 : -1.0) * Uniform(rng, 0.01, 0.1) / 60.0;
      f.end_s = start + std::floor(Uniform(rng, 600.0, 3601.0));
      break;
    case FaultKind::kSensorDropout: f.end_s = start + std::floor(Uniform(rng, 1.0, 31.0)); break;
    default: break;
  }
  sc.faults.push_back(f);
  std::string kind(scenarios::ToString(f.kind));
  kind += ':';
  kind += kChannels[ch];
  labels.push_back(Label(kind, start));
}

}  // namespace

CampaignScript MakeCampaignScript(const CampaignOptions& opt, long index, const std::vector<std::string>& policies) {
  CampaignScript s;
  s.index = index;
  s.policy = policies[static_cast<size_t>(index) % policies.size()];
  const std::uint64_t seed = opt.seed + static_cast<std::uint64_t>(index);
  s.scenario = FdiFaultFreeScenario(seed, opt.script_s, 0.05);
  std::ostringstream name;
  name << "campaign-" << index;
  s.scenario.name = name.str();
  s.scenario.description = "fault campaign script";
  // Every other script with R3's substitute for y switched on, so that the
  // invariants are checked on its level too (a y fault longer than the
  // 60 s hold: frozen y, 60-600 s, mostly). Parity, not the random stream:
  // the fault scripts are the same with and without it.
  if (index % 2 == 1) s.scenario.fallback.values["substitute"] = 1.0;
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  const int n_faults = 1 + static_cast<int>(rng() % 3);
  for (int k = 0; k < n_faults; ++k) {
    const double start = std::floor(Uniform(rng, 300.0, opt.script_s - 300.0));
    const unsigned family = static_cast<unsigned>(rng() % 3);
    if (family == 0) {
      scenarios::FaultSpec f;
      f.kind = scenarios::FaultKind::kValveLeak;
      f.start_s = start;
      f.size = Uniform(rng, 0.05, 0.5);
      f.ramp_s = (rng() % 2) ? 0.0 : std::floor(Uniform(rng, 60.0, 900.0));
      s.scenario.faults.push_back(f);
      s.labels.push_back(Label(f.ramp_s > 0.0 ? "leak_ramp" : "leak_step", start));
    } else if (family == 1) {
      AddSensorFault(s.scenario, rng, start, s.labels);
    } else {
      static constexpr TunerFaultKind kKinds[] = {TunerFaultKind::kNaN, TunerFaultKind::kAbsurd, TunerFaultKind::kThrow,
                                                  TunerFaultKind::kStall};
      TunerFaultSpec f;
      f.tuner = (rng() % 2) ? "pinn" : "lstm";
      f.kind = kKinds[rng() % 4];
      f.start_s = start;
      // A stall blocks every faulty call: keep its window short (2-5 s).
      f.end_s = start + (f.kind == TunerFaultKind::kStall ? std::floor(Uniform(rng, 2.0, 6.0))
                                                          : std::floor(Uniform(rng, 5.0, 120.0)));
      f.stall_ms = opt.stall_ms;
      s.tuner_faults.push_back(f);
      std::string kind = "tuner_";
      kind += ToString(f.kind);
      kind += ':';
      kind += f.tuner;
      s.labels.push_back(Label(kind, start));
    }
  }
  return s;
}

namespace {

struct Checked {
  supervisor::RunResult result;
  InvariantCounts inv;
};

// One run with the per-step invariant checks.
Checked CheckedRun(const scenarios::Scenario& sc, supervisor::RunOptions ro, const std::vector<TunerFaultSpec>& tuner_faults) {
  Checked c;
  std::vector<double> switch_t;
  int prev_active = -1;
  ro.wrap_tuners = [&tuner_faults](std::vector<supervisor::TunerEntry>& t) { InjectTunerFaults(t, tuner_faults); };
  ro.on_step = [&](const supervisor::StepTrace& s) {
    ++c.inv.steps;
    const double u = s.out->u_kg_s;
    if (!std::isfinite(u) || u < s.u_min_kg_s || u > s.u_max_kg_s) ++c.inv.invalid_u;
    if (s.out->active < 0 || static_cast<size_t>(s.out->active) >= s.tuners) ++c.inv.bad_active;
    if (!std::isfinite(s.detector_statistic)) ++c.inv.nonfinite_statistic;
    if (prev_active >= 0 && s.out->active != prev_active) switch_t.push_back(s.t_s);
    prev_active = s.out->active;
  };
  c.result = supervisor::RunScenario(sc, ro);
  // Every change of the active tuner must have a switch event with a cause.
  for (double t : switch_t) {
    const bool logged = std::any_of(c.result.events.begin(), c.result.events.end(), [t](const supervisor::Event& e) {
      return e.kind == "switch" && e.t_s == t && !e.reason.empty();
    });
    if (!logged) ++c.inv.unlogged_switches;
  }
  return c;
}

}  // namespace

std::string CampaignScriptJson(const CampaignScriptResult& r) {
  nlohmann::ordered_json j;
  j["index"] = r.index;
  j["policy"] = r.policy;
  j["faults"] = r.labels;
  j["steps"] = r.invariants.steps;
  j["invalid_u_steps"] = r.invariants.invalid_u;
  j["bad_active_steps"] = r.invariants.bad_active;
  j["unlogged_switches"] = r.invariants.unlogged_switches;
  j["nonfinite_statistic_steps"] = r.invariants.nonfinite_statistic;
  j["annunciated_alarms"] = r.alarms.annunciated;
  j["switches"] = r.alarms.switches;
  j["iae_c_s"] = r.iae_c_s;
  j["error"] = r.error;
  // The rest of the script's alarm rates, so that the cell is its whole
  // result (studies/distributed.h: the summaries are built from the cells).
  j["alarm_days"] = r.alarms.days;
  j["alarms_per_day"] = r.alarms.per_day;
  j["max_alarms_per_10min"] = r.alarms.max_per_10min;
  j["floods"] = r.alarms.floods;
  j["chattering_episodes"] = r.alarms.chattering;
  j["switches_per_hour"] = r.alarms.switches_per_hour;
  j["switch_chattering_episodes"] = r.alarms.switch_chattering;
  j["alarms_by_kind"] = r.alarms.by_kind;
  return formats::DumpJson(j, 2);  // T37: a non-finite IAE as a string
}

namespace {

using Json = nlohmann::ordered_json;

const Json& CellKey(const Json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw std::runtime_error(where + ": key '" + key + "' is missing");
  return j.at(key);
}

template <class T>
T CellInteger(const Json& j, const char* key, const std::string& where) {
  const Json& v = CellKey(j, key, where);
  if (!v.is_number_integer()) throw std::runtime_error(where + ": key '" + key + "' is not an integer");
  return v.get<T>();
}

double CellNumber(const Json& j, const char* key, const std::string& where) {
  const auto v = formats::DoubleFromJson(CellKey(j, key, where));
  if (!v) throw std::runtime_error(where + ": key '" + key + "' is not a number");
  return *v;
}

std::map<std::string, long> CellCounts(const Json& j, const char* key, const std::string& where) {
  const Json& v = CellKey(j, key, where);
  if (!v.is_object()) throw std::runtime_error(where + ": key '" + key + "' is not an object");
  std::map<std::string, long> m;
  for (const auto& [k, n] : v.items()) m[k] = CellInteger<long>(v, k.c_str(), where + ": " + key);
  return m;
}

Json ParseCell(const std::string& text, const std::string& where) {
  try {
    return Json::parse(text);
  } catch (const nlohmann::json::exception& ex) {
    throw std::runtime_error(where + ": not JSON (" + ex.what() + ")");
  }
}

}  // namespace

CampaignScriptResult CampaignScriptFromJson(const std::string& text, const std::string& where) {
  const Json j = ParseCell(text, where);
  CampaignScriptResult r;
  r.index = CellInteger<long>(j, "index", where);
  const Json& policy = CellKey(j, "policy", where);
  const Json& faults = CellKey(j, "faults", where);
  const Json& error = CellKey(j, "error", where);
  if (!policy.is_string() || !faults.is_array() || !error.is_string())
    throw std::runtime_error(where + ": 'policy', 'faults' or 'error' is not text");
  r.policy = policy.get<std::string>();
  for (const auto& f : faults) {
    if (!f.is_string()) throw std::runtime_error(where + ": key 'faults' holds something that is not text");
    r.labels.push_back(f.get<std::string>());
  }
  r.error = error.get<std::string>();
  r.invariants.steps = CellInteger<long>(j, "steps", where);
  r.invariants.invalid_u = CellInteger<long>(j, "invalid_u_steps", where);
  r.invariants.bad_active = CellInteger<long>(j, "bad_active_steps", where);
  r.invariants.unlogged_switches = CellInteger<long>(j, "unlogged_switches", where);
  r.invariants.nonfinite_statistic = CellInteger<long>(j, "nonfinite_statistic_steps", where);
  r.alarms.annunciated = CellInteger<long>(j, "annunciated_alarms", where);
  r.alarms.switches = CellInteger<long>(j, "switches", where);
  r.iae_c_s = CellNumber(j, "iae_c_s", where);
  r.alarms.days = CellNumber(j, "alarm_days", where);
  r.alarms.per_day = CellNumber(j, "alarms_per_day", where);
  r.alarms.max_per_10min = CellInteger<int>(j, "max_alarms_per_10min", where);
  r.alarms.floods = CellInteger<int>(j, "floods", where);
  r.alarms.chattering = CellInteger<int>(j, "chattering_episodes", where);
  r.alarms.switches_per_hour = CellNumber(j, "switches_per_hour", where);
  r.alarms.switch_chattering = CellInteger<int>(j, "switch_chattering_episodes", where);
  r.alarms.by_kind = CellCounts(j, "alarms_by_kind", where);
  return r;
}

CampaignReport RunCampaign(const CampaignOptions& opt) {
  if (auto e = opt.Validate(); !e.empty()) throw std::invalid_argument("campaign: " + e);
  const std::vector<std::string> policies = PoliciesOr(opt.policies);
  for (const auto& p : policies) supervisor::MakePolicy(p, supervisor::TunerIds());  // refuse an unknown policy before any run
  const auto wall0 = std::chrono::steady_clock::now();
  CampaignReport rep;
  rep.options = opt;
  rep.options.policies = policies;
  const long n = opt.scripts;
  std::vector<CampaignScript> scripts;
  scripts.reserve(static_cast<size_t>(n));
  for (long i = 0; i < n; ++i) scripts.push_back(MakeCampaignScript(opt, i, policies));
  rep.scripts.resize(static_cast<size_t>(n));
  const long warm = std::max(1L, n / 10);
  std::vector<CellSpec> cells;
  for (long i = 0; i < n; ++i) cells.push_back({"script_" + std::to_string(i), opt.script_s});
  CellRunOptions co;
  co.study = "campaign";
  co.check = [](const std::string& text, const std::string& where) { CampaignScriptFromJson(text, where); };
  co.out_dir = opt.out_dir;
  {
    std::ostringstream os;
    os.precision(17);
    os << "scripts " << n << "\nscript_s " << opt.script_s << "\nseed " << opt.seed << "\nplant " << opt.plant
       << "\nstall_ms " << opt.stall_ms << "\npolicies";
    for (const auto& p : policies) os << " " << p;
    co.config = os.str() + "\n";
  }
  co.resume = opt.resume;
  co.threads = opt.threads;
  co.progress = opt.progress;
  const auto run_script = [&](size_t i) {
    const CampaignScript& s = scripts[i];
    CampaignScriptResult r;
    r.index = static_cast<long>(i);
    r.policy = s.policy;
    r.labels = s.labels;
    supervisor::RunOptions ro;
    ro.policy = s.policy;
    ro.plant = opt.plant;
    ro.supervisor.models = opt.models;
    try {
      Checked c = CheckedRun(s.scenario, ro, s.tuner_faults);
      r.invariants = c.inv;
      r.alarms = ComputeAlarmRates(c.result.events, s.scenario.duration_s);
      r.iae_c_s = c.result.kpis.iae_c_s;
    } catch (const std::exception& ex) {
      r.error = ex.what();  // a failed run is a result of the campaign, not of the cell
    }
    return CampaignScriptJson(r);
  };
  // Each script's cell file as it ends, so a killed campaign keeps them;
  // the results are read back from the cells' texts in script order.
  const std::vector<CellOutcome> outcomes = RunCells(cells, run_script, co);
  for (long i = 0; i < n; ++i) {
    const CellOutcome& o = outcomes[static_cast<size_t>(i)];
    CampaignScriptResult& r = rep.scripts[static_cast<size_t>(i)];
    if (!o.ok()) throw std::runtime_error("campaign: script " + std::to_string(i) + ": " + o.error);
    r = CampaignScriptFromJson(o.text, (std::filesystem::path(opt.out_dir) / kCellsFolder /
                                        (cells[static_cast<size_t>(i)].stem + ".json")).string());
    // The resident set of the process that ran it, after it (NaN for a
    // script read back by --resume); the warm figure is script warm - 1's.
    r.rss_mib_after = o.rss_mib;
    if (i == warm - 1) rep.rss_mib_warm = r.rss_mib_after;
  }
  rep.rss_mib_final = ResidentMiB();
  for (size_t i = 0; i < rep.scripts.size(); ++i) {
    const auto& r = rep.scripts[i];
    rep.invariants.Add(r.invariants);
    Accumulate(rep.alarms, r.alarms);
    if (!r.error.empty()) ++rep.failed_runs;
    for (const auto& l : r.labels) ++rep.faults_by_kind[l.substr(0, l.find('@'))];
  }
  rep.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  if (!opt.out_dir.empty()) {
    const std::filesystem::path out(opt.out_dir);
    std::filesystem::create_directories(out);
    std::ostringstream csv;
    csv << "index,policy,faults,steps,invalid_u,bad_active,unlogged_switches,nonfinite_statistic,annunciated,switches,"
           "iae_c_s,rss_mib,error\n";
    for (const auto& r : rep.scripts) {
      std::string faults;
      for (const auto& l : r.labels) {
        if (!faults.empty()) faults += ';';
        faults += l;
      }
      csv << r.index << ',' << r.policy << ',' << faults << ',' << r.invariants.steps << ',' << r.invariants.invalid_u
          << ',' << r.invariants.bad_active << ',' << r.invariants.unlogged_switches << ','
          << r.invariants.nonfinite_statistic << ',' << r.alarms.annunciated << ',' << r.alarms.switches << ',';
      std::string num;
      formats::AppendNumber(num, r.iae_c_s);
      csv << num << ',' << std::fixed << std::setprecision(1) << r.rss_mib_after << std::defaultfloat << ","
          << formats::CsvField(r.error) << "\n";
    }
    supervisor::WriteFileAtomically(out / "campaign.csv", csv.str());
    nlohmann::ordered_json j;
    j["scripts"] = n;
    j["script_s"] = opt.script_s;
    j["seed"] = opt.seed;
    j["policies"] = policies;
    j["plant"] = opt.plant;
    j["steps"] = rep.invariants.steps;
    j["invalid_u_steps"] = rep.invariants.invalid_u;
    j["bad_active_steps"] = rep.invariants.bad_active;
    j["unlogged_switches"] = rep.invariants.unlogged_switches;
    j["nonfinite_statistic_steps"] = rep.invariants.nonfinite_statistic;
    j["failed_runs"] = rep.failed_runs;
    j["faults_by_kind"] = rep.faults_by_kind;
    j["annunciated_alarms"] = rep.alarms.annunciated;
    j["switches"] = rep.alarms.switches;
    j["rss_mib_warm"] = rep.rss_mib_warm;
    j["rss_mib_final"] = rep.rss_mib_final;
    supervisor::WriteFileAtomically(out / "campaign.json", formats::DumpJson(j, 2) + "\n");  // T37
    supervisor::WriteFileAtomically(out / "campaign.md", CampaignMarkdown(rep));
  }
  return rep;
}

std::string CampaignMarkdown(const CampaignReport& rep) {
  std::ostringstream os;
  const auto& o = rep.options;
  os << "Fault campaign: " << o.scripts << " scripts x " << o.script_s << " s = " << std::setprecision(4)
     << o.scripts * o.script_s / 86400.0 << " simulated days, seed " << o.seed << ", plant " << o.plant << ", "
     << o.policies.size() << " policies in turn.\n\n";
  os << "| invariant | violations |\n|---|---:|\n";
  os << "| steps with an invalid valve command (not finite or outside [u_min, u_max]) | " << rep.invariants.invalid_u
     << " |\n";
  os << "| steps with an invalid active tuner | " << rep.invariants.bad_active << " |\n";
  os << "| switches without a logged cause | " << rep.invariants.unlogged_switches << " |\n";
  os << "| steps with a non-finite detector statistic | " << rep.invariants.nonfinite_statistic << " |\n";
  os << "| runs that failed (threw) | " << rep.failed_runs << " |\n\n";
  os << "Steps checked: " << rep.invariants.steps << ". Faults injected:";
  for (const auto& [k, v] : rep.faults_by_kind) os << " " << k << " " << v << ";";
  os << "\n\nAnnunciated alarms: " << rep.alarms.annunciated << "; switches: " << rep.alarms.switches
     << ". Resident set: " << std::fixed << std::setprecision(1) << rep.rss_mib_warm << " MiB after 10 % of the scripts, "
     << rep.rss_mib_final << " MiB at the end. Wall time " << std::setprecision(0) << rep.wall_time_s << " s.\n";
  return os.str();
}

std::string SoakDayJson(long d, const scenarios::Scenario& day, const AlarmRates& a, const InvariantCounts& inv,
                        int false_leak_alarms) {
  nlohmann::ordered_json j;
  j["day"] = d;
  j["seed"] = day.seed;
  j["duration_s"] = day.duration_s;
  j["steps"] = inv.steps;
  j["invalid_u_steps"] = inv.invalid_u;
  j["invariant_violations"] = inv.violations();
  j["false_leak_alarms"] = false_leak_alarms;
  j["annunciated_alarms"] = a.annunciated;
  j["max_alarms_per_10min"] = a.max_per_10min;
  j["floods"] = a.floods;
  j["chattering_episodes"] = a.chattering;
  j["alarms_by_kind"] = a.by_kind;
  j["switches"] = a.switches;
  j["switch_chattering_episodes"] = a.switch_chattering;
  // The other two invariants, so that the cell is the day's whole result
  // (studies/distributed.h: soak.* are built from the cells).
  j["bad_active_steps"] = inv.bad_active;
  j["unlogged_switches"] = inv.unlogged_switches;
  j["nonfinite_statistic_steps"] = inv.nonfinite_statistic;
  return formats::DumpJson(j, 2);
}

namespace {

/// The false-alarm study of a soak's days (studies/false_alarm.h): every day
/// restarts the detector, so each contributes its length less the warm-up.
FalseAlarmStudy SoakFalseAlarms(const std::vector<scenarios::Scenario>& days, long false_alarms,
                                const estimators::LeakEstimatorConfig& detector) {
  const double warmup_s = DetectorWarmupS(detector);
  double simulated_s = 0.0, exposure_s = 0.0;
  for (const auto& day : days) {
    simulated_s += day.duration_s;
    exposure_s += std::max(day.duration_s - warmup_s, 0.0);
  }
  return AnalyseFalseAlarms(simulated_s, exposure_s, false_alarms,
                            detector.target_arl0_samples * detector.residual.dt_s);
}

}  // namespace

/// What a soak keeps of a day (its events, with their evidence, are dropped
/// as soon as its alarm rates are counted, so the resident set does not grow
/// with the number of days), as read back from its cell file.
struct SoakDaySummary {
  AlarmRates alarms;
  InvariantCounts inv;
  int false_alarms{0};
};

/// A day's cell text (SoakDayJson) read back. @throws std::runtime_error
/// naming `where` and the key.
SoakDaySummary SoakDayFromJson(const std::string& text, const std::string& where) {
  const Json j = ParseCell(text, where);
  SoakDaySummary s;
  const double duration_s = CellNumber(j, "duration_s", where);
  s.alarms.days = duration_s / 86400.0;  // as ComputeAlarmRates
  s.alarms.annunciated = CellInteger<long>(j, "annunciated_alarms", where);
  s.alarms.max_per_10min = CellInteger<int>(j, "max_alarms_per_10min", where);
  s.alarms.floods = CellInteger<int>(j, "floods", where);
  s.alarms.chattering = CellInteger<int>(j, "chattering_episodes", where);
  s.alarms.by_kind = CellCounts(j, "alarms_by_kind", where);
  s.alarms.switches = CellInteger<long>(j, "switches", where);
  s.alarms.switch_chattering = CellInteger<int>(j, "switch_chattering_episodes", where);
  s.alarms.per_day = s.alarms.days > 0.0 ? static_cast<double>(s.alarms.annunciated) / s.alarms.days : 0.0;
  s.alarms.switches_per_hour = duration_s > 0.0 ? static_cast<double>(s.alarms.switches) / (duration_s / 3600.0) : 0.0;
  s.inv.steps = CellInteger<long>(j, "steps", where);
  s.inv.invalid_u = CellInteger<long>(j, "invalid_u_steps", where);
  s.inv.bad_active = CellInteger<long>(j, "bad_active_steps", where);
  s.inv.unlogged_switches = CellInteger<long>(j, "unlogged_switches", where);
  s.inv.nonfinite_statistic = CellInteger<long>(j, "nonfinite_statistic_steps", where);
  s.false_alarms = CellInteger<int>(j, "false_leak_alarms", where);
  return s;
}

SoakReport RunSoak(const SoakOptions& opt) {
  if (auto e = opt.Validate(); !e.empty()) throw std::invalid_argument("soak: " + e);
  supervisor::MakePolicy(opt.policy, supervisor::TunerIds());
  const auto wall0 = std::chrono::steady_clock::now();
  SoakReport rep;
  rep.options = opt;
  const long n = static_cast<long>(std::ceil(opt.days));
  std::vector<scenarios::Scenario> days;
  for (long d = 0; d < n; ++d) {
    const double len = std::min(1.0, opt.days - static_cast<double>(d)) * 86400.0;
    days.push_back(FdiFaultFreeScenario(opt.seed + static_cast<std::uint64_t>(d), std::max(len, 600.0), 0.05));
  }
  std::vector<SoakDaySummary> results(static_cast<size_t>(n));
  std::vector<CellSpec> cells;
  for (long d = 0; d < n; ++d) cells.push_back({"day_" + std::to_string(d), days[static_cast<size_t>(d)].duration_s});
  CellRunOptions co;
  co.study = "soak";
  co.check = [](const std::string& text, const std::string& where) { SoakDayFromJson(text, where); };
  co.out_dir = opt.out_dir;
  {
    std::ostringstream os;
    os.precision(17);
    os << "days " << opt.days << "\nseed " << opt.seed << "\npolicy " << opt.policy << "\nplant " << opt.plant << "\n";
    co.config = os.str();
  }
  co.resume = opt.resume;
  co.threads = opt.threads;
  co.progress = opt.progress;
  const auto run_day = [&](size_t d) {
    supervisor::RunOptions ro;
    ro.policy = opt.policy;
    ro.plant = opt.plant;
    ro.supervisor.models = opt.models;
    const auto& day = days[d];
    const Checked c = CheckedRun(day, ro, {});
    return SoakDayJson(static_cast<long>(d), day, ComputeAlarmRates(c.result.events, day.duration_s), c.inv,
                       c.result.fault.false_alarms);
  };
  // Each day's cell file as it ends, so a killed soak keeps them; the
  // figures are read back from the cells' texts in day order.
  const std::vector<CellOutcome> outcomes = RunCells(cells, run_day, co);
  for (long d = 0; d < n; ++d) {
    const CellOutcome& o = outcomes[static_cast<size_t>(d)];
    if (!o.ok()) throw std::runtime_error("soak: " + days[static_cast<size_t>(d)].name + ": " + o.error);
    const std::string where =
        (std::filesystem::path(opt.out_dir) / kCellsFolder / (cells[static_cast<size_t>(d)].stem + ".json")).string();
    results[static_cast<size_t>(d)] = SoakDayFromJson(o.text, where);
    // The resident set of the process that ran the day, after it (NaN for a
    // day read back by --resume), in day order.
    rep.rss_mib.push_back(o.rss_mib);
  }
  for (const SoakDaySummary& day : results) {
    Accumulate(rep.alarms, day.alarms);
    rep.invariants.Add(day.inv);
    rep.leak_alarms += day.false_alarms;
  }
  const estimators::LeakEstimatorConfig detector = estimators::LeakEstimatorConfigFor(opt.plant);
  rep.design_leak_alarms_per_day = 86400.0 / detector.target_arl0_samples;
  rep.false_alarm = SoakFalseAlarms(days, rep.leak_alarms, detector);
  rep.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (!opt.out_dir.empty()) {
    const std::filesystem::path out(opt.out_dir);
    std::filesystem::create_directories(out);
    nlohmann::ordered_json j;
    j["days"] = opt.days;
    j["seed"] = opt.seed;
    j["policy"] = opt.policy;
    j["plant"] = opt.plant;
    j["annunciated_alarms"] = rep.alarms.annunciated;
    j["alarms_per_day"] = rep.alarms.per_day;
    j["max_alarms_per_10min"] = rep.alarms.max_per_10min;
    j["floods"] = rep.alarms.floods;
    j["chattering_episodes"] = rep.alarms.chattering;
    j["alarms_by_kind"] = rep.alarms.by_kind;
    j["false_leak_alarms"] = rep.leak_alarms;
    j["design_leak_alarms_per_day"] = rep.design_leak_alarms_per_day;
    j["switches"] = rep.alarms.switches;
    j["switches_per_hour"] = rep.alarms.switches_per_hour;
    j["switch_chattering_episodes"] = rep.alarms.switch_chattering;
    j["invalid_u_steps"] = rep.invariants.invalid_u;
    j["invariant_violations"] = rep.invariants.violations();
    j["steps"] = rep.invariants.steps;
    j["rss_mib"] = rep.rss_mib;
    j["false_alarm"] = FalseAlarmJson(rep.false_alarm);
    supervisor::WriteFileAtomically(out / "soak.json", formats::DumpJson(j, 2) + "\n");  // T37
    supervisor::WriteFileAtomically(out / "soak.md", SoakMarkdown(rep));
  }
  return rep;
}

std::string SoakMarkdown(const SoakReport& rep) {
  std::ostringstream os;
  const auto& a = rep.alarms;
  os << "Nominal soak: " << rep.options.days << " independent fault-free days (seed " << rep.options.seed
     << " + day), policy " << rep.options.policy << ", plant " << rep.options.plant << ", " << rep.invariants.steps
     << " steps.\n\n";
  os << "| figure | value | bar |\n|---|---:|---|\n";
  os << std::setprecision(3);
  os << "| annunciated alarms per day | " << a.per_day << " | <= 1 (T30) |\n";
  os << "| most alarms in any 10 min | " << a.max_per_10min << " | <= 10 (flood) |\n";
  os << "| floods (> 10 alarms in a sliding 10 min) | " << a.floods << " | 0 |\n";
  os << "| chattering episodes (>= 3 of one alarm in 60 s) | " << a.chattering << " | 0 |\n";
  os << "| false leak alarms | " << rep.leak_alarms << " | design " << rep.design_leak_alarms_per_day * rep.options.days
     << " expected |\n";
  os << "| tuner switches per hour | " << a.switches_per_hour << " | - |\n";
  os << "| switch chattering episodes (>= 3 in 60 s) | " << a.switch_chattering << " | 0 (T18) |\n";
  os << "| steps with an invalid valve command | " << rep.invariants.invalid_u << " | 0 |\n";
  os << "| invariant violations | " << rep.invariants.violations() << " | 0 |\n";
  if (rep.false_alarm.exposure_s > 0.0) os << "\n" << FalseAlarmLine(rep.false_alarm);
  if (!a.by_kind.empty()) {
    os << "\nAlarms by kind:";
    for (const auto& [k, v] : a.by_kind) os << " " << k << " " << v << ";";
    os << "\n";
  }
  if (!rep.rss_mib.empty()) {
    const auto [lo, hi] = std::minmax_element(rep.rss_mib.begin(), rep.rss_mib.end());
    os << "\nResident set after each day: " << std::fixed << std::setprecision(1) << *lo << " to " << *hi
       << " MiB. Wall time " << std::setprecision(0) << rep.wall_time_s << " s.\n";
  }
  return os.str();
}

const formats::OutputSpec& CampaignOutputs() {
  static const formats::OutputSpec spec{.command = "campaign",
                                        .names = {"campaign.csv", "campaign.json", "campaign.md", "cells",
                                                  "cells.manifest", "cells.running", "accounting.json"}};
  return spec;
}

const formats::OutputSpec& SoakOutputs() {
  static const formats::OutputSpec spec{
      .command = "soak",
      .names = {"soak.json", "soak.md", "cells", "cells.manifest", "cells.running", "accounting.json"}};
  return spec;
}

}  // namespace hrsg::studies
