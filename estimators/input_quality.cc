#include "estimators/input_quality.h"

#include "estimators/fallback_parameters.h"
#include "formats/evidence.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hrsg::estimators {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool BadNumber(double v, double lo, double hi) { return !std::isfinite(v) || v < lo || v > hi; }

}  // namespace

const char* ToString(Quality q) {
  switch (q) {
    case Quality::kGood: return "good";
    case Quality::kBad: return "bad";
    case Quality::kFrozen: return "frozen";
    case Quality::kGap: return "gap";
  }
  return "unknown";
}

const char* ToString(QualityCause c) {
  switch (c) {
    case QualityCause::kNone: return "";
    case QualityCause::kNonFinite: return "INPUT_NONFINITE";
    case QualityCause::kRange: return "INPUT_RANGE";
    case QualityCause::kRate: return "INPUT_RATE";
    case QualityCause::kFrozen: return "INPUT_FROZEN";
    case QualityCause::kGap: return "INPUT_GAP";
  }
  return "unknown";
}

const char* ToString(Channel c) {
  switch (c) {
    case Channel::kY: return "y";
    case Channel::kX2: return "x2";
    case Channel::kTin: return "t_in";
    case Channel::kTgt: return "t_gt";
    case Channel::kSteamFlow: return "steam_flow";
    case Channel::kU: return "u";
  }
  return "unknown";
}

const char* ToString(FallbackLevel l) {
  switch (l) {
    case FallbackLevel::kNormal: return "normal";
    case FallbackLevel::kWarn: return "warn";
    case FallbackLevel::kNoFeedforward: return "no_feedforward";
    case FallbackLevel::kHoldLastGood: return "hold_last_good";
    case FallbackLevel::kSubstitute: return "substitute";
    case FallbackLevel::kOperator: return "operator";
  }
  return "unknown";
}

std::string ChannelLimits::Validate() const {
  std::ostringstream os;
  if (std::isnan(min) || std::isnan(max) || !(min < max)) os << "range [" << min << ", " << max << "] (expected min < max)";
  else if (!(max_rate_per_s > 0.0)) os << "max_rate_per_s: " << max_rate_per_s << " (expected > 0)";
  else if (BadNumber(rate_allowance, 0.0, 1e9)) os << "rate_allowance: " << rate_allowance << " (expected >= 0)";
  else if (BadNumber(freeze_band, 0.0, 1e9)) os << "freeze_band: " << freeze_band << " (expected >= 0)";
  else if (BadNumber(t_freeze_s, 1e-9, 1e7)) os << "t_freeze_s: " << t_freeze_s << " (expected > 0 s)";
  return os.str();
}

std::string InputQualityConfig::Validate() const {
  std::ostringstream os;
  if (n_bad_range < 1) os << "n_bad_range: " << n_bad_range << " (expected >= 1)";
  else if (n_bad_rate < 1) os << "n_bad_rate: " << n_bad_rate << " (expected >= 1)";
  else if (n_good < 1) os << "n_good: " << n_good << " (expected >= 1)";
  else if (BadNumber(dt_tolerance, 0.0, 1.0)) os << "dt_tolerance: " << dt_tolerance << " (expected 0..1)";
  else
    for (int i = 0; i < kChannelCount; ++i)
      if (auto e = channels[static_cast<size_t>(i)].Validate(); !e.empty()) {
        os << "channels." << ToString(static_cast<Channel>(i)) << "." << e;
        break;
      }
  return os.str();
}

std::string FallbackConfig::Validate() const {
  // Every field is a [fallback] key: each against its entry, and no rule
  // between them (estimators/fallback_parameters.h).
  return CheckParameterFields(*this);
}

InputQualityConfig DefaultInputQualityConfig(double temperature_noise_sd_c, double exhaust_noise_sd_c,
                                             double flow_noise_sd_kg_s) {
  InputQualityConfig c;
  // Rate allowance: 8 sd of the difference of two noisy samples (8 sqrt(2) sd),
  // plus a floor for quantisation, so noise alone never trips the gate.
  auto allowance = [](double sd, double floor) { return floor + 8.0 * std::sqrt(2.0) * std::max(0.0, sd); };
  auto& y = c.channels[static_cast<size_t>(Channel::kY)];
  // Final outlet: superheated steam of this unit is never below 250 degC (the
  // HP saturation temperature is ~310 degC) nor above 650 degC (the exhaust
  // that heats it never exceeds 700 degC; the steam stays ~50 degC below it).
  y.min = 250.0;
  y.max = 650.0;
  // Spike gate: the lagged outlet thermocouple moves slowly on this plant:
  // the largest step-to-step change over the six shipped scenarios under
  // fixed:pi, simplex:pinn, predicted-cost and fixed:lstm is 0.33 degC, noise
  // included; 2 degC/s (+ allowance: 3.1 degC per step) is a 9x margin.
  y.max_rate_per_s = 2.0;
  y.rate_allowance = allowance(temperature_noise_sd_c, 0.5);
  y.frozen_check = temperature_noise_sd_c > 0.0;
  auto& x2 = c.channels[static_cast<size_t>(Channel::kX2)];
  // Desuperheater outlet: at least saturation (~310 degC; 200 with margin for
  // a wet, faulted attemperator), at most the primary superheater outlet (< 650).
  x2.min = 200.0;
  x2.max = 650.0;
  // Directly after the spray, the fastest channel: measured max 0.85 degC per
  // step (setpoint steps); a full valve stroke in 10 s through the 5 s
  // thermocouple lag stays under 10 degC/s.
  x2.max_rate_per_s = 10.0;
  x2.rate_allowance = allowance(temperature_noise_sd_c, 0.5);
  x2.frozen_check = temperature_noise_sd_c > 0.0;
  auto& tin = c.channels[static_cast<size_t>(Channel::kTin)];
  // Desuperheater inlet (primary superheater outlet): 250..700 degC.
  tin.min = 250.0;
  tin.max = 700.0;
  tin.max_rate_per_s = 5.0;  // follows the exhaust through the superheater; measured max 0.32 degC per step
  tin.rate_allowance = allowance(temperature_noise_sd_c, 0.5);
  tin.frozen_check = temperature_noise_sd_c > 0.0;
  auto& tgt = c.channels[static_cast<size_t>(Channel::kTgt)];
  // Gas-turbine exhaust: 250..750 degC (the scenarios' 300..700 with margin).
  tgt.min = 250.0;
  tgt.max = 750.0;
  // A gas turbine's exhaust moves ~0.1 degC/s on a 6 MW/min ramp and ~2 degC/s
  // on a fast load rejection; 5 degC/s (measured max 1.28 degC per step, all
  // of it the 0.2 degC noise).
  tgt.max_rate_per_s = 5.0;
  tgt.rate_allowance = allowance(exhaust_noise_sd_c, 1.0);
  tgt.frozen_check = exhaust_noise_sd_c > 0.0;
  auto& m = c.channels[static_cast<size_t>(Channel::kSteamFlow)];
  // Steam flow: 0..180 kg/s (never negative; 150 kg/s is the scenarios' upper
  // bound, the transmitter span ends at 180).
  m.min = 0.0;
  m.max = 180.0;
  m.max_rate_per_s = 5.0;  // ~8 %/s: faster than any load change of the unit; measured max 0.61 kg/s per step
  m.rate_allowance = allowance(flow_noise_sd_kg_s, 0.5);
  m.frozen_check = flow_noise_sd_kg_s > 0.0;
  auto& u = c.channels[static_cast<size_t>(Channel::kU)];
  // Applied (or recorded) command: the valve range [0, 2] kg/s, with 0.01 kg/s
  // of rounding margin. No rate gate (a recorded command is what the plant got)
  // and no frozen check (a command saturated at a bound is constant).
  u.min = -0.01;
  u.max = 2.01;
  return c;
}

// ---------------------------------------------------------------- ChannelValidator

ChannelValidator::ChannelValidator(Channel channel, ChannelLimits limits, const InputQualityConfig& config)
    : channel_(channel),
      lim_(limits),
      n_bad_range_(config.n_bad_range),
      n_bad_rate_(config.n_bad_rate),
      n_good_(config.n_good) {}

QualityCause ChannelValidator::Check(double t_s, double dt_s, double v, bool present, bool step_gap) {
  if (!present || step_gap) return QualityCause::kGap;
  if (!std::isfinite(v)) return QualityCause::kNonFinite;
  if (v < lim_.min || v > lim_.max) return QualityCause::kRange;
  if (std::isfinite(st_.last_accepted)) {
    const double elapsed = std::max(dt_s, t_s - last_accepted_t_s_);
    if (std::abs(v - st_.last_accepted) > lim_.max_rate_per_s * elapsed + lim_.rate_allowance) return QualityCause::kRate;
  }
  return QualityCause::kNone;
}

const ChannelStatus& ChannelValidator::Update(double t_s, double dt_s, double v, bool present, bool step_gap,
                                              std::vector<QualityEvent>& events) {
  const Quality before = st_.flag;
  const QualityCause cause_before = st_.cause;
  st_.value = present ? v : kNaN;
  QualityCause c = Check(t_s, dt_s, v, present, step_gap);
  c = CheckFrozen(dt_s, v, present, c);
  CountRuns(t_s, v, c);

  const Quality to = NextFlag(c);
  if (to != before) {
    QualityEvent e;
    e.t_s = t_s;
    e.channel = channel_;
    e.from = before;
    e.to = to;
    e.cause = to == Quality::kGood ? cause_before : c;
    formats::Evidence ev;
    ev.Str("channel", ToString(channel_)).Num("value", st_.value).Num("last_accepted", st_.last_accepted);
    if (to == Quality::kGood) {
      ev.Int("accepted_samples", st_.accept_run).Num("duration_s", t_s - bad_since_s_);
    } else {
      const double range[] = {lim_.min, lim_.max};
      ev.Int("rejected_samples", st_.reject_run).Nums("range", range);
      if (c == QualityCause::kFrozen) ev.Num("unchanged_s", st_.unchanged_s);
      if (c == QualityCause::kRate) ev.Num("max_rate_per_s", lim_.max_rate_per_s);
      if (before == Quality::kGood) bad_since_s_ = t_s;
    }
    e.evidence = ev.Text();
    events.push_back(std::move(e));
    st_.flag = to;
  }
  SetCause(c);
  return st_;
}

QualityCause ChannelValidator::CheckFrozen(double dt_s, double v, bool present, QualityCause c) {
  // Frozen: unchanged values on a channel whose noise must dither them.
  if (c == QualityCause::kNone && lim_.frozen_check) {
    if (std::isfinite(prev_value_) && std::abs(v - prev_value_) <= lim_.freeze_band) st_.unchanged_s += dt_s;
    else st_.unchanged_s = 0.0;
    if (st_.unchanged_s >= lim_.t_freeze_s - 1e-9) c = QualityCause::kFrozen;
  } else if (c != QualityCause::kNone) {
    st_.unchanged_s = 0.0;
  }
  prev_value_ = present && std::isfinite(v) ? v : kNaN;
  return c;
}

void ChannelValidator::CountRuns(double t_s, double v, QualityCause c) {
  st_.sample_ok = c == QualityCause::kNone;
  if (st_.sample_ok) {
    ++st_.accept_run;
    st_.reject_run = 0;
    run_cause_ = QualityCause::kNone;
    st_.last_accepted = v;
    last_accepted_t_s_ = t_s;
  } else {
    st_.accept_run = 0;
    st_.reject_run = run_cause_ == c ? st_.reject_run + 1 : 1;
    run_cause_ = c;
  }
}

Quality ChannelValidator::NextFlag(QualityCause c) const {
  // Flag with persistence (to bad) and hysteresis (back to good).
  Quality to = st_.flag;
  if (!st_.sample_ok) {
    const int need = c == QualityCause::kRange ? n_bad_range_ : c == QualityCause::kRate ? n_bad_rate_ : 1;
    if (st_.reject_run >= need) {
      to = c == QualityCause::kGap ? Quality::kGap : c == QualityCause::kFrozen ? Quality::kFrozen : Quality::kBad;
    }
  } else if (st_.flag != Quality::kGood && st_.accept_run >= n_good_) {
    to = Quality::kGood;
  }
  return to;
}

void ChannelValidator::SetCause(QualityCause c) {
  if (st_.flag != Quality::kGood) {
    if (!st_.sample_ok) st_.cause = c;
  } else {
    st_.cause = st_.sample_ok ? QualityCause::kNone : c;
  }
  st_.usable = st_.sample_ok && st_.flag == Quality::kGood;
}

// ---------------------------------------------------------------- Monitor

bool InputQualityStep::all_usable() const {
  return std::all_of(ch.begin(), ch.end(), [](const ChannelStatus& s) { return s.usable; });
}

InputQualityMonitor::InputQualityMonitor(InputQualityConfig config) : config_(std::move(config)) {
  if (auto e = config_.Validate(); !e.empty()) throw std::invalid_argument("InputQualityConfig: " + e);
  for (int i = 0; i < kChannelCount; ++i)
    v_.emplace_back(static_cast<Channel>(i), config_.channels[static_cast<size_t>(i)], config_);
}

InputQualityStep InputQualityMonitor::Update(double t_s, double dt_nominal_s,
                                             const std::array<double, kChannelCount>& values,
                                             const std::array<bool, kChannelCount>& present,
                                             std::vector<QualityEvent>& events) {
  InputQualityStep out;
  // Timestamps strictly increasing, and the step within tolerance of the
  // nominal dt; the first step has nothing to compare with.
  bool gap = !std::isfinite(t_s);
  if (!gap && std::isfinite(t_prev_s_)) {
    const double dt = t_s - t_prev_s_;
    gap = !(dt > 0.0) || std::abs(dt - dt_nominal_s) > config_.dt_tolerance * dt_nominal_s;
  }
  out.timestamp_ok = !gap;
  // A backward or duplicate time does not move the clock on.
  if (std::isfinite(t_s) && (!std::isfinite(t_prev_s_) || t_s > t_prev_s_)) t_prev_s_ = t_s;
  for (int i = 0; i < kChannelCount; ++i)
    out.ch[static_cast<size_t>(i)] = v_[static_cast<size_t>(i)].Update(
        t_s, dt_nominal_s, values[static_cast<size_t>(i)], present[static_cast<size_t>(i)], gap, events);
  return out;
}

// ---------------------------------------------------------------- Fallback

FallbackLogic::FallbackLogic(FallbackConfig config) : config_(config) {
  if (auto e = config_.Validate(); !e.empty()) throw std::invalid_argument("FallbackConfig: " + e);
}

FallbackLevel FallbackLogic::Update(double t_s, double dt_s, const InputQualityStep& q,
                                    std::vector<FallbackTransition>& out, bool substitute_available,
                                    std::string_view substitute_note) {
  (void)t_s;
  const bool y_ok = q.usable(Channel::kY);
  hold_s_ = y_ok ? 0.0 : hold_s_ + dt_s;
  y_good_steps_ = y_ok ? y_good_steps_ + 1 : 0;

  // The level the channels ask for now, and the channel that sets it.
  const bool past_hold = hold_s_ > config_.t_hold_s + 1e-9;
  const bool substitute_timed_out = hold_s_ > config_.t_hold_s + config_.t_substitute_max_s + 1e-9;
  Channel why = Channel::kY;
  const FallbackLevel want = WantedLevel(q, y_ok, past_hold, substitute_timed_out, substitute_available, &why);
  // kOperator is latched until y has been usable operator_clear_steps steps.
  FallbackLevel next = want;
  if (level_ == FallbackLevel::kOperator && y_good_steps_ < config_.operator_clear_steps)
    next = FallbackLevel::kOperator;
  if (next != level_) {
    FallbackTransition tr;
    tr.from = level_;
    tr.to = next;
    const ChannelStatus& s = q.ch[static_cast<size_t>(why)];
    tr.cause = TransitionCause(next, s.cause, substitute_timed_out, substitute_available);
    formats::Evidence ev;
    ev.Str("channel", next == FallbackLevel::kNormal ? "" : ToString(why))
        .Str("flag", ToString(s.flag))
        .Num("hold_s", hold_s_)
        .Int("y_good_steps", y_good_steps_);
    // Why the substitute is not available ("" when it is).
    if (config_.substitute) ev.Str("substitute", substitute_available ? std::string_view{} : substitute_note);
    tr.evidence = ev.Text();
    out.push_back(std::move(tr));
    level_ = next;
  }
  return level_;
}

FallbackLevel FallbackLogic::WantedLevel(const InputQualityStep& q, bool y_ok, bool past_hold,
                                         bool substitute_timed_out, bool substitute_available, Channel* why) const {
  FallbackLevel want = FallbackLevel::kNormal;
  // Past the hold: the substitute while it is switched on, available and
  // within its time (never back to it from the operator level), else the
  // operator.
  if (!y_ok) {
    if (!past_hold) want = FallbackLevel::kHoldLastGood;
    else if (config_.substitute && substitute_available && !substitute_timed_out && level_ != FallbackLevel::kOperator)
      want = FallbackLevel::kSubstitute;
    else want = FallbackLevel::kOperator;
  } else if (!q.usable(Channel::kTgt)) {
    want = FallbackLevel::kNoFeedforward;
    *why = Channel::kTgt;
  } else {
    for (Channel c : {Channel::kX2, Channel::kTin, Channel::kSteamFlow, Channel::kU})
      if (!q.usable(c)) {
        want = FallbackLevel::kWarn;
        *why = c;
        break;
      }
  }
  return want;
}

const char* FallbackLogic::TransitionCause(FallbackLevel next, QualityCause channel_cause, bool substitute_timed_out,
                                           bool substitute_available) const {
  // More severe: the cause of the channel that asks for it; less severe:
  // the clear condition of the level left.
  if (static_cast<int>(next) < static_cast<int>(level_)) return "CLEAR_CONDITION";
  if (next == FallbackLevel::kOperator && level_ == FallbackLevel::kSubstitute)
    return substitute_timed_out ? "SUBSTITUTE_TIMEOUT" : "SUBSTITUTE_UNAVAILABLE";
  if (next == FallbackLevel::kOperator && config_.substitute && !substitute_available)
    return "SUBSTITUTE_UNAVAILABLE";  // at the hold's end: switched on, but not usable
  if (next == FallbackLevel::kOperator || next == FallbackLevel::kSubstitute) return "HOLD_TIMEOUT";
  return ToString(channel_cause);
}

}  // namespace hrsg::estimators
