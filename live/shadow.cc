#include "live/shadow.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "estimators/leak_estimator.h"
#include "formats/evidence.h"
#include "formats/json_rule.h"
#include "plant/valve.h"
#include "supervisor/loop.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"
#include "supervisor/version.h"

namespace hrsg::live {
namespace {

using estimators::Channel;
using supervisor::ControlLoop;
using supervisor::InputPresence;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The options' ranges, checked before anything is opened or polled.
constexpr long kMaxWindowSamples = 30L * 86400L;

void CheckOptions(const ShadowOptions& o) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("shadow: " + what); };
  if (o.out_dir.empty()) bad("an output folder is required");
  if (!(o.dt_s > 0.0 && o.dt_s <= 60.0)) bad("dt_s must be in (0, 60] s, got " + std::to_string(o.dt_s));
  if (!(o.speed == 0.0 || (o.speed >= 1.0 && std::isfinite(o.speed))))
    bad("speed must be 0 (unpaced) or >= 1, got " + std::to_string(o.speed));
  if (!(o.unpaced_deadline_s > 0.0)) bad("unpaced_deadline_s must be > 0");
  if (!(o.duration_s >= 0.0)) bad("duration_s must be >= 0");
  if (!(o.status_interval_s >= 0.0)) bad("status_interval_s must be >= 0");
  if (!(o.snapshot_interval_s >= 0.0)) bad("snapshot_interval_s must be >= 0");
  if (o.snapshot_interval_s > 0.0 && !(o.snapshot_window_s >= o.dt_s && o.snapshot_window_s <= 30.0 * 86400.0))
    bad("snapshot_window_s must be in [dt_s, 30 days]");
  // The window is a ring of window/dt samples (40 bytes each) allocated at
  // the start: 30 days at 1 s (about 100 MiB) at the most, whatever --dt.
  if (o.snapshot_interval_s > 0.0 && o.snapshot_window_s / o.dt_s > kMaxWindowSamples)
    bad("the snapshot window holds window/dt samples, at most " + std::to_string(kMaxWindowSamples) +
        " (30 days at 1 s): shorten --snapshot-window-minutes or lengthen --dt");
  if (o.max_hold_steps < 0) bad("max_hold_steps must be >= 0");
  if (!(o.rotate_interval_s >= 0.0)) bad("rotate_interval_s must be >= 0");
  if (o.rotate_interval_s > 0.0 && o.rotate_interval_s < o.dt_s) bad("rotate_interval_s must be 0 or >= dt_s");
}

/// The supervisor of a replay (supervisor/replay.cc): every tuner in shadow,
/// the law bounded by the valve's range.
supervisor::Supervisor MakeShadowSupervisor(const ShadowOptions& o) {
  supervisor::RunOptions ro;
  ro.policy = o.policy;
  ro.source_dir = o.source_dir;
  ro.supervisor = o.supervisor;
  plant::ValveParams valve;
  return supervisor::MakeSupervisor(ro, o.seed, valve,
                                    supervisor::ModelFor(o.estimator_model, o.source_dir, o.supervisor.models));
}

/// The loop of a replay at period dt_s, with the map's input ranges and the
/// size rotation of `o`.
ControlLoop MakeShadowLoop(supervisor::Supervisor& sup, const TagMap& map, const ShadowOptions& o) {
  estimators::FallbackConfig fallback;
  estimators::OutletSubstituteConfig substitute;
  supervisor::ApplyFallbackSpec(o.fallback, fallback, substitute);
  estimators::LeakEstimatorConfig est = estimators::LeakEstimatorConfigFor(o.estimator_model);
  if (auto adapted = estimators::ConfigForPeriod(est, o.dt_s)) est = *adapted;
  supervisor::LogPolicy logs = supervisor::DefaultLogPolicy();
  logs.rotate_bytes = o.rotate_bytes;
  return ControlLoop(sup, o.out_dir, est, ShadowInputQuality(map), fallback, substitute, logs);
}

/// One step's sample in the rolling window.
struct WindowSample {
  double t_s, r_c, y_c, u_kg_s;
  std::uint16_t active;     ///< tuner index
  std::uint8_t not_good;    ///< bit c: channel c's flag was not good
  std::uint8_t switches;    ///< switch events of the step
  std::uint8_t alarms;      ///< alarm_raise events of the step
};

/// Counts over a set of steps (the window, or since the start).
struct Tally {
  long steps{0}, switches{0}, alarms{0}, source_events{0};
  std::array<long, estimators::kChannelCount> not_good{};
  std::vector<double> active_s;  ///< by tuner index
};

void AddTo(Tally& t, const WindowSample& s, double dt) {
  ++t.steps;
  t.switches += s.switches;
  t.alarms += s.alarms;
  for (int c = 0; c < estimators::kChannelCount; ++c)
    if (s.not_good & (1u << c)) ++t.not_good[static_cast<size_t>(c)];
  if (s.active < t.active_s.size()) t.active_s[s.active] += dt;
}

/// A fixed-capacity ring of the last `capacity` steps (the rolling window).
class Window {
 public:
  explicit Window(size_t capacity) : buf_(std::max<size_t>(capacity, 1)) {}
  void Push(const WindowSample& s) {
    buf_[head_] = s;
    head_ = (head_ + 1) % buf_.size();
    size_ = std::min(size_ + 1, buf_.size());
  }
  size_t size() const { return size_; }
  /// i = 0 is the oldest sample kept.
  const WindowSample& at(size_t i) const { return buf_[(head_ + buf_.size() - size_ + i) % buf_.size()]; }

 private:
  std::vector<WindowSample> buf_;
  size_t head_{0}, size_{0};
};

nlohmann::ordered_json KpisObject(const supervisor::ControlKpis& k) {
  nlohmann::ordered_json j;
  j["iae_c_s"] = formats::NumberJson(k.iae_c_s);
  j["max_overshoot_c"] = formats::NumberJson(k.max_overshoot_c);
  j["max_undershoot_c"] = formats::NumberJson(k.max_undershoot_c);
  j["control_effort_variance"] = formats::NumberJson(k.control_effort_variance);
  j["time_outside_5c_s"] = formats::NumberJson(k.time_outside_5c_s);
  j["samples"] = k.samples;
  j["unscored_samples"] = k.unscored_samples;
  return j;
}

nlohmann::ordered_json TallyObject(const Tally& t, const std::vector<std::string>& ids) {
  nlohmann::ordered_json j;
  j["steps"] = t.steps;
  j["switch_count"] = t.switches;
  j["alarms"] = t.alarms;
  nlohmann::ordered_json act = nlohmann::ordered_json::object();
  for (size_t i = 0; i < ids.size(); ++i) act[ids[i]] = formats::NumberJson(t.active_s[i]);
  j["time_active_s"] = act;
  nlohmann::ordered_json q = nlohmann::ordered_json::object();
  for (int c = 0; c < estimators::kChannelCount; ++c)
    q[estimators::ToString(static_cast<Channel>(c))] = t.not_good[static_cast<size_t>(c)];
  j["steps_not_good"] = q;
  return j;
}

nlohmann::ordered_json CountersObject(const SourceCounters& c) {
  nlohmann::ordered_json j;
  j["polls"] = c.polls;
  j["polls_ok"] = c.polls_ok;
  j["requests"] = c.requests;
  j["timeouts"] = c.timeouts;
  j["exceptions"] = c.exceptions;
  j["garbage"] = c.garbage;
  j["connect_attempts"] = c.connect_attempts;
  j["reconnects"] = c.reconnects;
  j["out_of_range"] = c.out_of_range;
  j["stale"] = c.stale;
  j["mode_bad"] = c.mode_bad;
  return j;
}

nlohmann::ordered_json StatsObject(const ShadowStats& s) {
  nlohmann::ordered_json j;
  j["periods"] = s.periods;
  j["waiting_periods"] = s.waiting_periods;
  j["steps"] = s.steps;
  j["late_periods"] = s.late_periods;
  j["missed_periods"] = s.missed_periods;
  j["late_episodes"] = s.late_episodes;
  j["source_events"] = s.source_events;
  j["incomplete_steps"] = s.incomplete_steps;
  j["snapshots"] = s.snapshots;
  j["snapshot_failures"] = s.snapshot_failures;
  j["rotations"] = s.rotations;
  j["unit_time_s"] = formats::NumberJson(s.unit_time_s);
  j["wall_time_s"] = formats::NumberJson(s.wall_time_s);
  j["stopped"] = s.stopped ? "signal" : "duration";
  return j;
}

/// The driver: one object per run, so each stage is a small method.
class ShadowDriver {
 public:
  ShadowDriver(LiveSource& source, const TagMap& map, const ShadowOptions& o)
      : src_(source),
        map_(map),
        o_(o),
        sup_(MakeShadowSupervisor(o)),
        loop_(MakeShadowLoop(sup_, map, o)),
        ids_(sup_.tuner_ids()),
        total_kpi_(o.kpi.from_s, o.kpi.band_c, o.dt_s),
        window_(o.snapshot_interval_s > 0.0 ? static_cast<size_t>(std::ceil(o.snapshot_window_s / o.dt_s - 1e-9)) : 1),
        last_r_(o.setpoint_c) {
    loop_.set_kpi_window(o.kpi, o.dt_s);
    total_.active_s.assign(ids_.size(), 0.0);
    plant::ValveParams valve;
    u_min_ = valve.u_min_kg_s;
    u_max_ = valve.u_max_kg_s;
  }

  ShadowResult Run();

 private:
  using Dur = Clock::duration;
  bool Stopping(long k) const {
    if (o_.stop && o_.stop->load()) return true;
    return o_.duration_s > 0.0 && static_cast<double>(k) * o_.dt_s >= o_.duration_s - 1e-9;
  }
  double T(long k) const { return static_cast<double>(k) * o_.dt_s; }
  Clock::time_point PeriodStart(long k) const { return start_ + period_ * k; }
  void LogSourceEvents();
  void StepSample(long k, const LiveSample& s);
  void StepMissed(long k);
  void AfterStep(double t, const supervisor::StepOutput& so, size_t events_before);
  void Periodic(double t);
  void WriteSnapshot(double t);
  std::string StatusLine(double t) const;
  ShadowResult Finish();

  LiveSource& src_;
  const TagMap& map_;
  const ShadowOptions& o_;
  supervisor::Supervisor sup_;
  ControlLoop loop_;
  std::vector<std::string> ids_;
  supervisor::KpiAccumulator total_kpi_;
  Window window_;
  Tally total_;
  ShadowStats st_;
  Clock::time_point start_;
  Dur period_{};
  double last_r_, last_u_{kNaN};
  bool started_{false};
  size_t last_active_{0};  ///< tuner index of the last step
  double u_min_{0.0}, u_max_{2.0};
  double next_status_s_{0.0}, next_snapshot_s_{0.0}, next_rotation_s_{0.0};
  std::chrono::steady_clock::time_point wall0_;
};

void ShadowDriver::LogSourceEvents() {
  for (SourceEvent& e : src_.TakeEvents()) {
    loop_.AddEvent({e.t_s, "source", e.channel, "", e.reason, std::move(e.evidence)});
    ++st_.source_events;
  }
}

/// A polled period: the replay's row step (supervisor/replay.cc
/// ReplayStepper::Step) on the sample, the DCS's command as the recorded one.
void ShadowDriver::StepSample(long k, const LiveSample& s) {
  const double t = T(k);
  const bool all_present = std::all_of(s.present.begin(), s.present.end(), [](bool b) { return b; });
  const bool complete = all_present && std::isfinite(s.u_kg_s);
  if (!started_) {
    if (!complete) {
      ++st_.waiting_periods;
      return;
    }
    loop_.set_initial_command(s.u_kg_s);  // the command before the first step: the DCS's
    started_ = true;
    next_status_s_ = t + o_.status_interval_s;
    next_snapshot_s_ = t + o_.snapshot_interval_s;
    next_rotation_s_ = t + o_.rotate_interval_s;
  }
  plant::Measurements m = s.m;
  m.t_s = t;
  InputPresence present = s.present;
  // The setpoint: the DCS's when read, else the last one read (or the option).
  if (map_.tags.count("r") > 0) {
    if (s.r_c && std::isfinite(*s.r_c)) last_r_ = *s.r_c;
  } else {
    last_r_ = o_.setpoint_c;
  }
  // Values of channels not present are never used (the loop ignores them); NaN says so in the row.
  double* values[] = {&m.y_c, &m.x2_c, &m.t_in_c, &m.t_gt_c, &m.steam_flow_kg_s};
  for (int c = 0; c < 5; ++c)
    if (!present[static_cast<size_t>(c)]) *values[c] = kNaN;
  const double u = present[static_cast<size_t>(Channel::kU)] ? s.u_kg_s : kNaN;
  if (!all_present) ++st_.incomplete_steps;
  plant::PlantOutputs truth;
  truth.y_c = truth.x2_c = truth.t_in_c = truth.t_gt_c = truth.steam_flow_kg_s = kNaN;
  truth.valve_flow_kg_s = truth.spray_kg_s = truth.leak_kg_s = kNaN;
  const size_t before = loop_.events().size();
  const supervisor::StepOutput so = loop_.Step(t, o_.dt_s, last_r_, m, truth, u, present);
  if (std::isfinite(u)) last_u_ = u;
  AfterStep(t, so, before);
}

/// A missed period: no sample on any channel (a replay's held gap step).
void ShadowDriver::StepMissed(long k) {
  const double t = T(k);
  plant::Measurements m;
  m.t_s = t;
  m.y_c = m.x2_c = m.t_in_c = m.t_gt_c = m.steam_flow_kg_s = kNaN;
  InputPresence none;
  none.fill(false);
  plant::PlantOutputs truth;
  truth.y_c = truth.x2_c = truth.t_in_c = truth.t_gt_c = truth.steam_flow_kg_s = kNaN;
  truth.valve_flow_kg_s = truth.spray_kg_s = truth.leak_kg_s = kNaN;
  ++st_.incomplete_steps;
  const size_t before = loop_.events().size();
  const supervisor::StepOutput so = loop_.Step(t, o_.dt_s, last_r_, m, truth, last_u_, none);
  AfterStep(t, so, before);
}

/// The step's sample in the window and the totals, its events counted (then
/// dropped from memory: they are in events.csv), the periodic outputs.
void ShadowDriver::AfterStep(double t, const supervisor::StepOutput& so, size_t before) {
  ++st_.steps;
  last_active_ = static_cast<size_t>(so.active);
  WindowSample w{.t_s = t,
                 .r_c = last_r_,
                 .y_c = kNaN,
                 .u_kg_s = loop_.u_applied_kg_s(),
                 .active = static_cast<std::uint16_t>(so.active),
                 .not_good = 0,
                 .switches = 0,
                 .alarms = 0};
  // The KPIs' outlet: the loop scores the measured y it was given (no truth live).
  const auto& q = loop_.quality();
  w.y_c = q.ch[static_cast<size_t>(Channel::kY)].value;
  for (int c = 0; c < estimators::kChannelCount; ++c)
    if (q.ch[static_cast<size_t>(c)].flag != estimators::Quality::kGood) w.not_good |= static_cast<std::uint8_t>(1u << c);
  const auto& ev = loop_.events();
  for (size_t i = before; i < ev.size(); ++i) {
    if (ev[i].kind == "switch") ++w.switches;
    if (ev[i].kind == "alarm_raise") ++w.alarms;
  }
  loop_.ForgetWrittenEvents();
  total_kpi_.Add(t, w.r_c, w.y_c, w.u_kg_s);
  AddTo(total_, w, o_.dt_s);
  if (o_.snapshot_interval_s > 0.0) window_.Push(w);
  Periodic(t);
}

void ShadowDriver::Periodic(double t) {
  const double eps = 1e-9 * o_.dt_s;
  if (o_.status_interval_s > 0.0 && t + o_.dt_s >= next_status_s_ - eps) {
    if (o_.status) o_.status(StatusLine(t));
    ++st_.status_lines;
    next_status_s_ += o_.status_interval_s;
  }
  if (o_.snapshot_interval_s > 0.0 && t + o_.dt_s >= next_snapshot_s_ - eps) {
    WriteSnapshot(t);
    next_snapshot_s_ += o_.snapshot_interval_s;
  }
  // Time rotation at this step boundary: the rows up to t stay in the file committed.
  if (o_.rotate_interval_s > 0.0 && t + o_.dt_s >= next_rotation_s_ - eps) {
    loop_.RotateLogs();
    ++st_.rotations;
    next_rotation_s_ += o_.rotate_interval_s;
  }
}

/// kpis.snapshot.json: the rolling window's KPIs and counts, and the totals
/// since the start, written atomically (.partial, fsync, rename).
void ShadowDriver::WriteSnapshot(double t) {
  const size_t n = window_.size();
  std::vector<double> ts(n), rs(n), ys(n), us(n);
  Tally win;
  win.active_s.assign(ids_.size(), 0.0);
  for (size_t i = 0; i < n; ++i) {
    const WindowSample& s = window_.at(i);
    ts[i] = s.t_s;
    rs[i] = s.r_c;
    ys[i] = s.y_c;
    us[i] = s.u_kg_s;
    AddTo(win, s, o_.dt_s);
  }
  const double from = n > 0 ? std::max(ts.front(), o_.kpi.from_s) : t;
  nlohmann::ordered_json j;
  j["format"] = "hrsg-shadow-snapshot/1";
  j["t_s"] = formats::NumberJson(t);
  j["window_s"] = formats::NumberJson(o_.snapshot_window_s);
  nlohmann::ordered_json w;
  w["from_s"] = formats::NumberJson(n > 0 ? ts.front() : t);
  w["to_s"] = formats::NumberJson(t);
  w["kpis"] = n > 0 ? KpisObject(supervisor::ComputeControlKpis(ts, rs, ys, us, from, o_.kpi.band_c, o_.dt_s))
                    : nlohmann::ordered_json(nullptr);
  w["counts"] = TallyObject(win, ids_);
  j["window"] = w;
  nlohmann::ordered_json tot;
  tot["kpis"] = KpisObject(total_kpi_.Result());
  tot["counts"] = TallyObject(total_, ids_);
  tot["live"] = StatsObject(st_);
  tot["source"] = CountersObject(src_.counters());
  j["total"] = tot;
  // The snapshot is a monitoring aid: a failed write (disk full, EIO) is a
  // log_error event and a count, never the end of a run whose logs keep
  // their own write-error rules (docs/logging.md "Write errors").
  try {
    supervisor::WriteFileAtomically(std::filesystem::path(o_.out_dir) / "kpis.snapshot.json",
                                    formats::DumpJson(j, 2) + "\n");
    ++st_.snapshots;
  } catch (const std::exception& ex) {
    ++st_.snapshot_failures;
    nlohmann::ordered_json ev;
    ev["file"] = "kpis.snapshot.json";
    ev["error"] = ex.what();
    loop_.AddEvent({t, "log_error", "kpis.snapshot.json", "", "LOG_SNAPSHOT_ERROR", formats::DumpJson(ev)});
  }
}

/// "hrsg shadow: t=3600 s (1 h): active pi; alarm off, f_hat 0.0012 kg/s;
/// quality good; late 0, missed 0; reconnects 0; polls 3600/3600 ok": one line.
std::string ShadowDriver::StatusLine(double t) const {
  std::ostringstream os;
  const auto& est = loop_.estimator_output();
  os << "hrsg shadow: t=" << t << " s (" << t / 3600.0 << " h): active " << ids_[last_active_] << "; alarm "
     << (est.leak.alarm ? "ON" : "off") << ", f_hat " << est.leak.f_kg_s << " kg/s; quality ";
  std::string bad;
  const auto& q = loop_.quality();
  for (int c = 0; c < estimators::kChannelCount; ++c) {
    const auto flag = q.ch[static_cast<size_t>(c)].flag;
    if (flag == estimators::Quality::kGood) continue;
    if (!bad.empty()) bad += ',';
    bad.append(estimators::ToString(static_cast<Channel>(c))).append(":").append(estimators::ToString(flag));
  }
  const SourceCounters& sc = src_.counters();
  os << (bad.empty() ? "good" : bad) << "; late " << st_.late_periods << ", missed " << st_.missed_periods
     << "; reconnects " << sc.reconnects << "; polls " << sc.polls_ok << "/" << sc.polls << " ok";
  return os.str();
}

ShadowResult ShadowDriver::Run() {
  wall0_ = std::chrono::steady_clock::now();
  const bool paced = o_.speed > 0.0;
  if (paced) period_ = std::chrono::duration_cast<Dur>(std::chrono::duration<double>(o_.dt_s / o_.speed));
  if (paced && period_ <= Dur::zero()) throw std::invalid_argument("shadow: dt_s / speed is below the clock's resolution");
  start_ = Clock::now();
  long k = 0;
  bool late_episode = false;
  while (!Stopping(k)) {
    const Clock::time_point deadline =
        paced ? PeriodStart(k + 1)
              : Clock::now() + std::chrono::duration_cast<Dur>(std::chrono::duration<double>(o_.unpaced_deadline_s));
    const LiveSample s = src_.Poll(T(k), deadline);
    LogSourceEvents();
    StepSample(k, s);
    long next = k + 1;
    if (paced) {
      const Clock::time_point now = Clock::now();
      if (now > deadline) {
        // Late: the period now running is `cur`; the ones in between were missed.
        const long cur = static_cast<long>((now - start_) / period_);
        const long missed = std::max(0L, cur - (k + 1));
        ++st_.late_periods;
        st_.missed_periods += missed;
        if (!late_episode) {
          ++st_.late_episodes;
          loop_.AddEvent({T(k), "source", "clock", "", kShadowLate,
                          formats::Evidence()
                              .Num("period_s", o_.dt_s)
                              .Num("speed", o_.speed)
                              .Num("late_by_wall_s", std::chrono::duration<double>(now - deadline).count())
                              .Int("missed_periods", missed)
                              .Text()});
        }
        late_episode = true;
        for (long j = k + 1; j < k + 1 + std::min(missed, o_.max_hold_steps) && !Stopping(j); ++j) {
          if (started_) StepMissed(j);
          else ++st_.waiting_periods;
        }
        next = std::max(next, cur);
      } else {
        late_episode = false;
      }
    }
    k = next;
    if (paced && !Stopping(k)) std::this_thread::sleep_until(PeriodStart(k));
  }
  st_.periods = k;
  st_.stopped = o_.stop && o_.stop->load();
  return Finish();
}

/// Commits the logs (ControlLoop::Finish) and rewrites kpis.json with the
/// `live` object (atomically: the file is valid JSON at every moment).
ShadowResult ShadowDriver::Finish() {
  st_.unit_time_s = static_cast<double>(st_.steps) * o_.dt_s;
  st_.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0_).count();
  if (o_.snapshot_interval_s > 0.0 && st_.steps > 0) WriteSnapshot(T(st_.periods - 1));
  ShadowResult r;
  r.run.scenario = o_.source_url.empty() ? std::string("live") : o_.source_url;
  r.run.policy = o_.policy;
  r.run.plant = "live";
  r.run.seed = o_.seed;
  r.run.steps = st_.steps;
  loop_.Finish(r.run);
  r.run.fault.ground_truth = false;  // no true leak is known beside a real unit
  r.run.wall_time_s = st_.wall_time_s;
  r.stats = st_;
  r.source = src_.counters();
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(supervisor::KpisJson(r.run));
  nlohmann::ordered_json live = StatsObject(st_);
  live["source"] = CountersObject(r.source);
  j["live"] = live;
  supervisor::WriteFileAtomically(std::filesystem::path(o_.out_dir) / "kpis.json", formats::DumpJson(j, 2));
  return r;
}

/// Which estimators::Channel each measured role feeds.
constexpr std::pair<const char*, Channel> kRoleChannels[] = {
    {"y", Channel::kY},     {"x2", Channel::kX2}, {"t_in", Channel::kTin}, {"tgt", Channel::kTgt},
    {"steam_flow", Channel::kSteamFlow}, {"u", Channel::kU}};

}  // namespace

estimators::InputQualityConfig ShadowInputQuality(const TagMap& map) {
  estimators::InputQualityConfig q = estimators::DefaultInputQualityConfig();
  for (const auto& [role, channel] : kRoleChannels) {
    const auto it = map.tags.find(role);
    if (it == map.tags.end()) continue;
    const Tag* tag = &it->second;
    auto& lim = q.channels[static_cast<size_t>(channel)];
    lim.min = std::max(lim.min, tag->min);
    lim.max = std::min(lim.max, tag->max);
    if (!(lim.min < lim.max)) {
      std::ostringstream os;
      os << map.origin << ":" << tag->line << ": " << role << ": range [" << tag->min << ", " << tag->max
         << "] does not overlap the loop's plausible range of the channel";
      throw std::invalid_argument(os.str());
    }
  }
  if (const std::string why = q.Validate(); !why.empty())
    throw std::invalid_argument(map.origin + ": input-quality ranges from the tag map: " + why);
  return q;
}

std::string ShadowManifestJson(const ShadowOptions& o) {
  nlohmann::ordered_json c;
  c["mode"] = "shadow";
  c["source_url"] = o.source_url;
  c["tags"] = {{"path", o.tags_path},
               {"sha256", o.tags_path.empty() ? std::string() : supervisor::FileSha256Hex(o.tags_path)}};
  c["policy"] = o.policy;
  c["estimator_model"] = o.estimator_model;
  c["seed"] = o.seed;
  nlohmann::ordered_json sup;
  sup["policy"] = o.supervisor.policy ? nlohmann::ordered_json(*o.supervisor.policy) : nlohmann::ordered_json(nullptr);
  sup["values"] = o.supervisor.values;
  c["supervisor"] = sup;
  c["fallback"] = o.fallback.values;
  c["setpoint_c"] = formats::NumberJson(o.setpoint_c);
  c["kpi"] = {{"from_s", formats::NumberJson(o.kpi.from_s)}, {"band_c", formats::NumberJson(o.kpi.band_c)}};
  c["dt_s"] = formats::NumberJson(o.dt_s);
  c["speed"] = formats::NumberJson(o.speed);
  c["duration_s"] = formats::NumberJson(o.duration_s);
  c["status_interval_s"] = formats::NumberJson(o.status_interval_s);
  c["snapshot_interval_s"] = formats::NumberJson(o.snapshot_interval_s);
  c["snapshot_window_s"] = formats::NumberJson(o.snapshot_window_s);
  c["max_hold_steps"] = o.max_hold_steps;
  c["rotate_interval_s"] = formats::NumberJson(o.rotate_interval_s);
  c["rotate_bytes"] = o.rotate_bytes;
  nlohmann::ordered_json m;
  m["format"] = "hrsg-run-manifest/1";
  m["log_format"] = supervisor::kLogFormat;
  m["kind"] = "shadow";
  m["master_seed"] = o.seed;
  m["config_sha256"] = supervisor::Sha256Hex(formats::DumpJson(c));
  m["config"] = c;
  m["build"] = {{"version", supervisor::Version()}, {"commit", supervisor::SourceCommit()}};
  m["source_dir"] = o.source_dir;
  m["rerun"] = "not possible: live data cannot be rerun; hrsg replay DIR/timeseries.csv --out OUT replays its record";
  return formats::DumpJson(m, 2) + "\n";
}

const formats::OutputSpec& ShadowFolderOutputs() {
  static const formats::OutputSpec spec{
      .command = "shadow", .names = {"kpis.snapshot.json"}, .includes = {&supervisor::RunFolderOutputs()}};
  return spec;
}

ShadowResult RunShadow(LiveSource& source, const TagMap& map, const ShadowOptions& options) {
  CheckOptions(options);
  formats::RemoveOwnOutputs(options.out_dir, ShadowFolderOutputs(), {});
  std::filesystem::create_directories(options.out_dir);
  // The supervisor and the loop first (a bad policy, [supervisor] value or
  // model file throws here), then the manifest: a refused shadow leaves no
  // manifest that looks like a run that started. Still before the first poll.
  ShadowDriver driver(source, map, options);
  supervisor::WriteFileAtomically(std::filesystem::path(options.out_dir) / "manifest.json",
                                  ShadowManifestJson(options));
  return driver.Run();
}

}  // namespace hrsg::live
