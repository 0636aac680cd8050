#include "supervisor/loop.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "formats/evidence.h"

namespace hrsg::supervisor {
namespace {

std::vector<std::string> Header(const std::vector<std::string>& ids) {
  std::vector<std::string> h{"t_s",        "r_c",         "y_c",          "y_meas_c",        "x2_c",
                             "x2_meas_c",  "t_in_c",      "t_in_meas_c",  "tgt_c",           "tgt_meas_c",
                             "steam_flow_kg_s", "steam_flow_meas_kg_s", "e_c", "u_cmd_kg_s", "u_prev_kg_s", "valve_flow_kg_s",
                             "leak_true_kg_s", "spray_kg_s", "saturated",  "active",          "kp",
                             "ki",         "kff"};
  for (const auto& id : ids)
    for (const char* suffix : {"_kp", "_ki", "_kff", "_u_kg_s", "_valid"}) h.push_back(id + suffix);
  for (const char* c : {"f_hat_kg_s", "f_hat_sd_kg_s", "residual_kg_s", "residual_sd_kg_s", "statistic", "threshold",
                        "alarm", "estimator_status"})
    h.push_back(c);
  // Input quality (appended: earlier columns keep their places and names).
  for (const char* c : {"quality", "q_y", "q_x2", "q_t_in", "q_tgt", "q_steam_flow", "q_u"}) h.push_back(c);
  return h;
}

}  // namespace

ControlLoop::ControlLoop(Supervisor& supervisor, const std::string& out_dir, estimators::LeakEstimatorConfig estimator,
                         estimators::InputQualityConfig quality, estimators::FallbackConfig fallback,
                         estimators::OutletSubstituteConfig substitute, const LogPolicy& log_policy)
    : sup_(supervisor),
      estimator_(std::move(estimator)),
      monitor_(std::move(quality)),
      fallback_(fallback),
      substitute_(supervisor.config().model, substitute),
      ids_(supervisor.tuner_ids()),
      write_(!out_dir.empty()),
      dir_(out_dir) {
  for (const auto& id : ids_) active_time_[id] = 0.0;
  if (write_) {
    std::filesystem::create_directories(dir_);
    ts_ = std::make_unique<CsvStream>(dir_ / "timeseries.csv", Header(ids_), log_policy);
    ev_ = std::make_unique<CsvStream>(
        dir_ / "events.csv", std::vector<std::string>{"t_s", "kind", "from", "to", "reason", "evidence"}, log_policy);
  }
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- Evidence of the loop's own events: one function per event (kind),
// each returning the JSON object text as logged (formats::Evidence).

/// alarm_raise / alarm_clear: the estimate and the detector at the change.
std::string LeakAlarmEvidence(const estimators::LeakEstimatorOutput& est, bool raise) {
  formats::Evidence ev;
  ev.Num("f_hat_kg_s", est.leak.f_kg_s)
      .Num("f_hat_sd_kg_s", est.leak.sigma_kg_s)
      .Num("statistic", est.detector.statistic)
      .Num("threshold", est.detector.threshold);
  if (raise) ev.Num("change_time_s", est.change_time_s);
  return ev.Text();
}

/// noise_alarm: the residual's noise level against the design's.
std::string NoiseAlarmEvidence(const estimators::LeakEstimatorOutput& est, double sigma_dc_kg_s, double threshold) {
  return formats::Evidence()
      .Num("sigma_hat_kg_s", est.variance.sigma_hat)
      .Num("sigma_dc_kg_s", sigma_dc_kg_s)
      .Num("ratio", est.variance.ratio)
      .Num("threshold", threshold)
      .Text();
}

/// input_quality: a channel's flag change ("y:GOOD" -> "y:SUSPECT"), its cause and evidence.
Event InputQualityEvent(const estimators::QualityEvent& q) {
  std::string from = estimators::ToString(q.channel), to = from;
  from += ":";
  from += estimators::ToString(q.from);
  to += ":";
  to += estimators::ToString(q.to);
  return {q.t_s, "input_quality", from, to, estimators::ToString(q.cause), q.evidence};
}

/// The levels on which the valve command is held (y unusable, and the
/// operator level until it clears).
bool Holds(estimators::FallbackLevel level) {
  return level == estimators::FallbackLevel::kHoldLastGood || level == estimators::FallbackLevel::kOperator;
}

}  // namespace

struct ControlLoop::Usable {
  bool y, x2, tin, tgt, flow, u;  ///< the channel's sample may feed control, the estimator and learning
};

struct ControlLoop::Levels {
  estimators::FallbackLevel before;  ///< the level of the previous step
  estimators::FallbackLevel now;     ///< the level this step runs on
};

/// One control step once the measurements are in (loop.h). Stages, in order:
///  1. CheckInputs         every channel validated (input_quality events): which samples are usable;
///  2. UpdateSubstitute    the model estimate of y follows the usable measurements (when switched on);
///  3. UpdateFallback      the ordered fallback level (input_fallback events); the last usable T_gt;
///                         ReplayTrackCommand: the recorded command the laws track in replay;
///  4. Observe             the tuners' observation: only usable samples (y from the substitute on its level);
///  5. EstimateLeak        the leak estimator on its own usable inputs; RecordFault: alarm and noise
///                         events, the fault KPIs;
///  6. Supervise           Supervisor::Step, with the command held while y is unusable and PI forced on
///                         the substitute;
///  7. Record              log health, the KPI samples, the timeseries row and the events.
StepOutput ControlLoop::Step(double t, double dt, double r, const plant::Measurements& m,
                             const plant::PlantOutputs& truth, std::optional<double> recorded_u,
                             const InputPresence& present) {
  const Usable ok = CheckInputs(t, dt, m, recorded_u, present);
  UpdateSubstitute(dt, m, ok);
  const Levels levels = UpdateFallback(t, dt);
  if (ok.tgt) last_tgt_c_ = m.t_gt_c;
  const std::optional<double> track_u = ReplayTrackCommand(recorded_u, ok.u);
  tuners::Observation obs = Observe(t, dt, r, m, ok, levels.now == estimators::FallbackLevel::kSubstitute);
  EstimateLeak(t, dt, ok, obs);
  RecordFault(t, truth);
  const StepOutput so = Supervise(obs, levels, track_u, recorded_u.has_value(), ok.u, dt);
  Record(t, r, m, truth, obs, so);
  return so;
}

/// Stage 1 (input quality): every channel validated; only usable samples go
/// on. The u channel is the command this step records: the replay's recorded
/// one, or (live) the loop's own previous command.
ControlLoop::Usable ControlLoop::CheckInputs(double t, double dt, const plant::Measurements& m,
                                             std::optional<double> recorded_u, const InputPresence& present) {
  using estimators::Channel;
  const double u_channel = recorded_u ? *recorded_u : u_applied_kg_s_;
  qevents_.clear();
  quality_ = monitor_.Update(t, dt, {m.y_c, m.x2_c, m.t_in_c, m.t_gt_c, m.steam_flow_kg_s, u_channel}, present,
                             qevents_);
  for (const auto& q : qevents_) events_.push_back(InputQualityEvent(q));
  return {quality_.usable(Channel::kY),   quality_.usable(Channel::kX2),        quality_.usable(Channel::kTin),
          quality_.usable(Channel::kTgt), quality_.usable(Channel::kSteamFlow), quality_.usable(Channel::kU)};
}

/// Stage 2: the substitute for y, when switched on, follows the usable
/// measurements every step, so that it is warm (its bias learnt) when y is
/// lost. Spray: the command applied over the step plus the last sized leak.
void ControlLoop::UpdateSubstitute(double dt, const plant::Measurements& m, const Usable& ok) {
  if (!fallback_.config().substitute) return;
  estimators::OutletSubstituteInputs si;
  si.dt_s = dt;
  si.y_meas_c = ok.y ? m.y_c : kNaN;
  si.x2_c = ok.x2 ? m.x2_c : kNaN;
  si.t_gt_c = ok.tgt ? m.t_gt_c : kNaN;
  si.steam_flow_kg_s = ok.flow ? m.steam_flow_kg_s : kNaN;
  const double f_hat = est_.leak.f_kg_s;
  si.spray_kg_s = u_applied_kg_s_ + (std::isfinite(f_hat) && f_hat > 0.0 ? f_hat : 0.0);
  substitute_.Update(si);
}

/// Stage 3: the ordered fallback on this step's input quality (input_fallback events).
ControlLoop::Levels ControlLoop::UpdateFallback(double t, double dt) {
  const estimators::FallbackLevel before = fallback_.level();
  ftrans_.clear();
  const estimators::FallbackLevel now =
      fallback_.Update(t, dt, quality_, ftrans_, substitute_.available(), substitute_.unavailable_reason());
  for (const auto& f : ftrans_)
    events_.push_back({t, "input_fallback", estimators::ToString(f.from), estimators::ToString(f.to), f.cause,
                       f.evidence});
  return {before, now};
}

/// Replay: a recorded command that is not usable is replaced by the last
/// usable one for the laws to track (never a bad value, never NaN). Live: none.
std::optional<double> ControlLoop::ReplayTrackCommand(std::optional<double> recorded_u, bool u_ok) {
  std::optional<double> track_u = recorded_u;
  if (recorded_u) {
    if (u_ok) last_recorded_u_ = *recorded_u;
    else track_u = last_recorded_u_ ? *last_recorded_u_ : u_applied_kg_s_;
  }
  return track_u;
}

/// Stage 4: the tuners' observation. A channel that is not usable is NaN
/// (tuners::Observation's contract): y NaN makes e NaN, on which every law
/// holds its state and its command. On the substitute level the loop closes
/// on the model estimate of y. The leak estimate is filled in by EstimateLeak.
tuners::Observation ControlLoop::Observe(double t, double dt, double r, const plant::Measurements& m,
                                         const Usable& ok, bool on_substitute) const {
  tuners::Observation obs;
  obs.t_s = t;
  obs.dt_s = dt;
  obs.r_c = r;
  obs.y_c = ok.y ? m.y_c : on_substitute ? substitute_.value_c() : kNaN;
  obs.e_c = r - obs.y_c;
  obs.x2_c = ok.x2 ? m.x2_c : kNaN;
  obs.t_in_c = ok.tin ? m.t_in_c : kNaN;
  // T_gt not usable: the feedforward input is frozen at the last usable value.
  obs.t_gt_c = ok.tgt ? m.t_gt_c : last_tgt_c_;
  obs.steam_flow_kg_s = ok.flow ? m.steam_flow_kg_s : kNaN;
  obs.u_applied_kg_s = u_applied_kg_s_;
  obs.valid = quality_.all_usable() && u_applied_ok_ && std::isfinite(r);
  return obs;
}

/// Stage 5: the leak estimator sees the same measurements and the applied
/// command; its estimate feeds the tuners (obs) and the policy. Only its own
/// inputs gate it.
void ControlLoop::EstimateLeak(double t, double dt, const Usable& ok, tuners::Observation& obs) {
  const bool est_valid = ok.x2 && ok.tin && ok.flow && u_applied_ok_ && quality_.timestamp_ok;
  est_ = estimator_.Update({t, dt, obs.x2_c, obs.t_in_c, obs.steam_flow_kg_s, u_applied_kg_s_, est_valid});
  obs.leak_estimate_kg_s = est_.leak.f_kg_s;
  obs.leak_sigma_kg_s = est_.leak.sigma_kg_s;
}

/// The estimator's events (leak alarm, residual noise) and the fault KPIs
/// against the plant's true leak (NaN in replay).
void ControlLoop::RecordFault(double t, const plant::PlantOutputs& truth) {
  const bool leak_present = std::isfinite(truth.leak_kg_s) && truth.leak_kg_s > 0.0;
  if (leak_present && std::isnan(leak_onset_s_)) leak_onset_s_ = t;
  RecordLeakAlarm(t, truth, leak_present);
  RecordNoiseAlarm(t);
  RecordSizing(t, truth, leak_present);
}

/// A raised or cleared leak alarm: its event; a raise counts (false alarm,
/// detection and its delay).
void ControlLoop::RecordLeakAlarm(double t, const plant::PlantOutputs& truth, bool leak_present) {
  const estimators::LeakEstimatorOutput& est = est_;
  if (est.event == estimators::AlarmEvent::kNone) return;
  const bool raise = est.event == estimators::AlarmEvent::kRaised;
  events_.push_back({t, raise ? "alarm_raise" : "alarm_clear", "", "", "leak_detector", LeakAlarmEvidence(est, raise)});
  if (!raise) return;
  ++fault_.alarms;
  if (!fault_.first_alarm_s) fault_.first_alarm_s = t;
  if (!leak_present && std::isfinite(truth.leak_kg_s)) ++fault_.false_alarms;
  if (leak_present && !fault_.alarm_time_s) {
    fault_.detected = true;
    fault_.alarm_time_s = t;
    fault_.detection_delay_s = t - leak_onset_s_;
    if (std::isfinite(truth.leak_kg_s)) fault_.f_true_at_alarm_kg_s = truth.leak_kg_s;
  }
}

/// T29: the residual's noise level against the design's: its event and the
/// KPIs (alarms, the ratio's range).
void ControlLoop::RecordNoiseAlarm(double t) {
  const estimators::LeakEstimatorOutput& est = est_;
  if (est.variance.event != estimators::VarianceEvent::kNone) {
    const bool raise = est.variance.event == estimators::VarianceEvent::kRaised;
    const double threshold = raise ? estimator_.config().variance.raise_ratio : estimator_.config().variance.clear_ratio;
    events_.push_back({t, "noise_alarm", raise ? "normal" : "high", raise ? "high" : "normal", "residual_noise",
                       NoiseAlarmEvidence(est, estimator_.noise_model().dc_sd_kg_s, threshold)});
    if (raise) ++fault_.noise_alarms;
  }
  if (est.variance.ready) {
    fault_.noise_ratio_min = std::min(fault_.noise_ratio_min.value_or(est.variance.ratio), est.variance.ratio);
    fault_.noise_ratio_max = std::max(fault_.noise_ratio_max.value_or(est.variance.ratio), est.variance.ratio);
  }
}

/// The sizing KPIs: the error trace since the alarm, the estimate once the
/// true leak has been steady for kSizingDelayS, the final estimate.
void ControlLoop::RecordSizing(double t, const plant::PlantOutputs& truth, bool leak_present) {
  const estimators::LeakEstimate& leak = est_.leak;
  if (fault_.alarm_time_s && std::isfinite(truth.leak_kg_s)) {
    auto& trace = fault_.sizing_error_since_alarm_kg_s;
    const double next = static_cast<double>(trace.size()) * FaultKpis::kSizingTraceStepS;
    if (next <= FaultKpis::kSizingTraceS && t - *fault_.alarm_time_s >= next - 1e-9)
      trace.push_back(leak.f_kg_s - truth.leak_kg_s);
  }
  if (std::isfinite(truth.leak_kg_s) && !fault_.sizing_time_s) {
    if (truth.leak_kg_s != fault_.f_true_kg_s) fault_.leak_steady_from_s = t;
    if (leak_present && fault_.leak_steady_from_s && t - *fault_.leak_steady_from_s >= FaultKpis::kSizingDelayS) {
      fault_.sizing_time_s = t;
      fault_.f_hat_sizing_kg_s = leak.f_kg_s;
      fault_.f_true_sizing_kg_s = truth.leak_kg_s;
    }
  }
  fault_.f_hat_final_kg_s = leak.f_kg_s;
  fault_.f_hat_sd_final_kg_s = leak.sigma_kg_s;
  fault_.f_true_kg_s = truth.leak_kg_s;
}

/// Stage 6: the supervisor's step. Holds the last command while y is unusable
/// (and on the operator level until it clears): the last one computed on good
/// data, or, when the substitute gives up, the last one computed on the
/// substitute. Then the command applied over the next step.
StepOutput ControlLoop::Supervise(const tuners::Observation& obs, const Levels& levels, std::optional<double> track_u,
                                  bool replaying, bool u_ok, double dt) {
  if (first_) {
    sup_.Initialize(obs, u_applied_kg_s_);
    first_ = false;
  }
  const bool hold = Holds(levels.now);
  if (hold && !Holds(levels.before)) held_u_kg_s_ = u_applied_kg_s_;
  // No tuner drives (or learns: obs.valid is false) on a model value. The
  // loop's own force, apart from any other caller's.
  sup_.ForceBaselineForInputs(levels.now == estimators::FallbackLevel::kSubstitute);
  // While the command is held every law, the active one included, tracks the
  // held command (R4): once y is usable again on the operator level the
  // laws run on a finite error, and without tracking the active law's
  // output would jump when the hold ends (1.28 kg/s in one step on
  // sensor-faults-load-change before this). On a NaN error Track leaves the
  // laws as they are. In replay the laws track the recorded command anyway.
  const std::optional<double> law_track = track_u ? track_u : hold ? std::optional<double>(held_u_kg_s_) : std::nullopt;
  StepOutput so = sup_.Step(obs, est_.leak, events_, law_track);
  if (hold) so.u_kg_s = held_u_kg_s_;
  u_applied_kg_s_ = track_u ? *track_u : so.u_kg_s;
  u_applied_ok_ = replaying ? u_ok : true;
  active_time_[ids_[so.active]] += dt;
  return so;
}

/// Stage 7: log health, the KPI samples, and (if writing) the timeseries row
/// and the step's events.
void ControlLoop::Record(double t, double r, const plant::Measurements& m, const plant::PlantOutputs& truth,
                         const tuners::Observation& obs, const StepOutput& so) {
  if (write_) PollLogIssues(t);
  if (!kpi_) throw std::logic_error("ControlLoop: set_kpi_window before the first step");
  kpi_->Add(t, r, std::isfinite(truth.y_c) ? truth.y_c : m.y_c, u_applied_kg_s_);
  last_t_s_ = t;
  if (write_) Row(t, r, m, truth, obs, so, est_);
}

void ControlLoop::Row(double t, double r, const plant::Measurements& m, const plant::PlantOutputs& truth,
                      const tuners::Observation& obs, const StepOutput& so, const estimators::LeakEstimatorOutput& est) {
  auto& ts = *ts_;
  ts.Num(t).Num(r).Num(truth.y_c).Num(m.y_c).Num(truth.x2_c).Num(m.x2_c).Num(truth.t_in_c).Num(m.t_in_c);
  ts.Num(truth.t_gt_c).Num(m.t_gt_c).Num(truth.steam_flow_kg_s).Num(m.steam_flow_kg_s).Num(obs.e_c);
  ts.Num(u_applied_kg_s_).Num(obs.u_applied_kg_s).Num(truth.valve_flow_kg_s).Num(truth.leak_kg_s).Num(truth.spray_kg_s);
  ts.Num(so.saturated ? 1 : 0).Str(ids_[so.active]);
  ts.Num(so.applied_gains.kp).Num(so.applied_gains.ki).Num(so.applied_gains.kff);
  for (const auto& s : so.slots)
    ts.Num(s.gains.kp).Num(s.gains.ki).Num(s.gains.kff).Num(s.u_would_kg_s).Num(s.valid ? 1 : 0);
  ts.Num(est.leak.f_kg_s).Num(est.leak.sigma_kg_s).Num(est.residual.value).Num(est.residual.sigma);
  ts.Num(est.detector.statistic).Num(est.detector.threshold).Num(est.leak.alarm ? 1 : 0).Str(estimators::ToString(est.status));
  ts.Str(estimators::ToString(fallback_.level()));
  for (const auto& c : quality_.ch) ts.Str(estimators::ToString(c.flag));
  ts.EndRow();
  WriteEvents();
}

void ControlLoop::WriteEvents() {
  for (; events_written_ < events_.size(); ++events_written_) {
    const Event& e = events_[events_written_];
    ev_->Num(e.t_s).Str(e.kind).Str(e.from).Str(e.to).Str(e.reason).Str(e.evidence);
    ev_->EndRow();
  }
}

void ControlLoop::ForgetWrittenEvents() {
  if (!write_ || events_written_ == 0) return;
  const auto written = events_.begin() + static_cast<std::ptrdiff_t>(events_written_);
  forgotten_switches_ +=
      static_cast<int>(std::count_if(events_.begin(), written, [](const Event& e) { return e.kind == "switch"; }));
  events_.erase(events_.begin(), written);
  events_written_ = 0;
}

void ControlLoop::PollLogIssues(double t) {
  // Two atomic loads per step; the issue records are copied only when new.
  for (auto [stream, seen] : {std::pair{ts_.get(), &ts_issues_seen_}, std::pair{ev_.get(), &ev_issues_seen_}}) {
    if (stream->issue_count() == *seen) continue;
    for (const LogIssue& is : stream->issues(*seen)) {
      ++*seen;
      ++log_issues_;
      const std::string to = is.type == "DROPOUT" ? is.file : is.replacement;
      events_.push_back({t, "log_error", is.file, to, is.cause, LogIssueJson(is)});
    }
  }
}

void ControlLoop::RotateLogs() {
  if (!write_) return;
  // Every event so far goes to the file being closed.
  WriteEvents();
  ts_->Rotate();
  ev_->Rotate();
}

void ControlLoop::Finish(RunResult& res) {
  if (!kpi_) throw std::logic_error("ControlLoop::Finish: set_kpi_window was not called");
  res.kpis = kpi_->Result();
  res.events = events_;
  res.switch_count = forgotten_switches_;
  for (const auto& e : res.events)
    if (e.kind == "switch") ++res.switch_count;
  res.time_active_s = active_time_;
  if (!std::isnan(leak_onset_s_)) fault_.onset_s = leak_onset_s_;
  res.fault = fault_;
  if (write_) {
    // Drain and fsync both logs first: an error there is still an event.
    ts_->Sync();
    ev_->Sync();
    PollLogIssues(last_t_s_);
    WriteEvents();
    res.events = events_;
    std::string failed;
    for (CsvStream* s : {ts_.get(), ev_.get()}) {
      try {
        s->Commit();
      } catch (const std::exception& e) {
        failed += (failed.empty() ? "" : "; ") + std::string(e.what());
      }
    }
    // An issue of the final close/rename cannot be an event any more: it is
    // in log_issues.jsonl and counted here.
    res.log_issues = static_cast<int>(ts_->issue_count() + ev_->issue_count());
    res.log_records_lost = ts_->status().Lost() + ev_->status().Lost();
    if (!failed.empty()) throw std::runtime_error("run logs could not be kept: " + failed);
    WriteFileAtomically(dir_ / "kpis.json", KpisJson(res) + "\n");
  }
}

}  // namespace hrsg::supervisor
