#include "supervisor/policy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "supervisor/parameters.h"

namespace hrsg::supervisor {

namespace {
/// Tuners that arbitrating policies may hand the valve to: every tuner but the
/// paper's reference gains in either reading of their units (kept only to
/// show what they do).
bool Arbitrable(const std::string& id) { return id != "pi_paper" && id != "pi_paper_pct"; }
}  // namespace

std::string PolicyParams::Validate() const {
  if (std::string e = CheckParameterFields(*this); !e.empty()) return e;
  if (cover.exit > cover.enter) return "cover_exit must not exceed cover_enter";
  return {};
}

std::vector<std::string> PolicyNames(const std::vector<std::string>& tuner_ids) {
  std::vector<std::string> names;
  for (const auto& id : tuner_ids) names.push_back("fixed:" + id);
  for (const auto& id : tuner_ids)
    if (id != "pi" && Arbitrable(id)) names.push_back("fault:" + id);
  names.push_back("predicted-cost");
  for (const auto& id : tuner_ids)
    if (id != "pi" && Arbitrable(id)) names.push_back("simplex:" + id);
  for (const auto& id : tuner_ids)
    if (id != "pi" && Arbitrable(id)) names.push_back("transient:" + id);
  for (const auto& id : tuner_ids)
    for (const auto& cover : tuner_ids)
      if (id != "pi" && Arbitrable(id) && cover != "pi" && Arbitrable(cover) && cover != id)
        names.push_back("transient:" + id + "+" + cover);
  return names;
}

Decision FaultTriggeredPolicy::Decide(const Scoreboard&, const estimators::LeakEstimate& leak,
                                      const SupervisorState& state) const {
  if (leak.alarm) return {index_, "leak_alarm", "alarm raised: f_hat " + std::to_string(leak.f_kg_s) + " kg/s"};
  if (state.active == index_ && state.t_now_s - state.last_alarm_s < hold_s_)
    return {index_, "alarm_hold", "alarm clear, holding " + std::to_string(hold_s_) + " s"};
  return {0, state.active == index_ ? "alarm_cleared" : "nominal", "PI baseline"};
}

Decision PredictedCostPolicy::Decide(const Scoreboard& board, const estimators::LeakEstimate&,
                                     const SupervisorState& state) const {
  if (servo_hold_s_ > 0.0 && state.t_now_s - state.last_setpoint_move_s < servo_hold_s_)
    return {0, "setpoint_move", "PI for the servo response"};
  const int active = state.active;
  int best = -1;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int c : candidates_) {
    if (c < 0 || c >= static_cast<int>(board.proposals.size())) continue;
    const Proposal& p = board.proposals[c];
    if (!p.valid || !p.has_prediction) continue;
    if (p.predicted_cost < best_cost) best = c, best_cost = p.predicted_cost;
  }
  if (best < 0) return {0, "no_candidate", "no valid prediction"};
  const Proposal& cur = board.proposals[std::clamp(active, 0, static_cast<int>(board.proposals.size()) - 1)];
  const bool active_ok = cur.valid && cur.has_prediction;
  std::ostringstream why;
  why << "J[" << board.proposals[best].tuner << "]=" << best_cost;
  if (active_ok) why << " vs J[" << cur.tuner << "]=" << cur.predicted_cost;
  if (!active_ok) return {best, "active_invalid", why.str()};
  if (best == active) return {active, "predicted_cost", why.str()};
  if (state.t_now_s - state.active_since_s < min_dwell_s_) return {active, "dwell", why.str()};
  // Written so that an infinite active cost still loses to a finite one.
  if (best_cost < (1.0 - hysteresis_) * cur.predicted_cost && cur.predicted_cost - best_cost > cost_floor_)
    return {best, "predicted_cost", why.str()};
  return {active, "hysteresis", why.str()};
}

Decision TransientPolicy::Decide(const Scoreboard& board, const estimators::LeakEstimate&,
                                 const SupervisorState& state) const {
  const double t = state.t_now_s;
  if (servo_hold_s_ > 0.0 && t - state.last_setpoint_move_s < servo_hold_s_)
    return {0, "setpoint_move", "PI for the servo response"};
  // An error excursion counts only after the servo hold of the last move.
  const bool error_recent = state.last_error_excursion_s >= state.last_setpoint_move_s + servo_hold_s_ &&
                            t - state.last_error_excursion_s < rest_s_;
  const bool load_recent = t - state.last_load_disturbance_s < rest_s_;
  if (!error_recent && !load_recent) {
    // Rest began rest_s after the last sign that counted; the wait for a
    // quiet step is bounded by handback_max_wait_s (a command still trending).
    const double last_error = state.last_error_excursion_s >= state.last_setpoint_move_s + servo_hold_s_
                                  ? state.last_error_excursion_s
                                  : -1e300;
    const double rest_since_s = std::max(last_error, state.last_load_disturbance_s) + rest_s_;
    const bool driving = state.active == index_ || (cover_index_ >= 0 && state.active == cover_index_);
    if (driving && std::abs(state.command_deviation_kg_s) > handback_tolerance_kg_s_ &&
        t - rest_since_s < handback_max_wait_s_)
      return {state.active, "handback_wait", "command off its filtered value by " + std::to_string(state.command_deviation_kg_s) + " kg/s"};
    return {0, "at_rest", "no disturbance for " + std::to_string(rest_s_) + " s"};
  }
  std::string why = std::string(state.disturbance) + " " + std::to_string(state.disturbance_value) + " at t=" +
                    std::to_string(std::max(error_recent ? state.last_error_excursion_s : -1e300,
                                            load_recent ? state.last_load_disturbance_s : -1e300)) + " s";
  return DecideTransient(board, state, std::move(why));
}

Decision TransientPolicy::DecideTransient(const Scoreboard& board, const SupervisorState& state,
                                          std::string why) const {
  const int n = static_cast<int>(board.proposals.size());
  // No cover, or an empty board (Initialize's call).
  if (cover_index_ < 0 || cover_index_ >= n || index_ < 0 || index_ >= n)
    return {index_, "disturbance", std::move(why)};
  const Proposal& cover = board.proposals[cover_index_];
  if (!cover.valid) return {index_, "disturbance", why + "; cover " + cover_ + " unusable: " + cover.rejection};
  const Proposal& learner = board.proposals[index_];
  const double motion = learner.gain_motion;
  std::ostringstream os;
  os.precision(3);
  os << why << "; " << tuner_ << " gain motion " << motion << " over " << cover_params_.window_s << " s";
  // An unusable learner (invalid, or latched out) is covered too: picking it
  // would only hand PI the valve through the fallback, and the next step
  // would start the cover's dwell again.
  if (!learner.valid) {
    os << "; " << tuner_ << " unusable: " << learner.rejection;
    return {cover_index_, "learner_unusable", os.str()};
  }
  // NaN motion (window not yet full, or a rejected proposal in it) is not
  // settled: neither comparison below holds for it.
  if (state.active == index_) {
    if (motion <= cover_params_.enter) return {index_, "disturbance", os.str()};
    os << " > " << cover_params_.enter;
    return {cover_index_, "learner_adapting", os.str()};
  }
  if (state.active == cover_index_) {
    const double covered_s = state.t_now_s - state.active_since_s;
    if (motion < cover_params_.exit && covered_s >= cover_params_.window_s) {
      os << " < " << cover_params_.exit << " after " << covered_s << " s of " << cover_;
      return {index_, "learner_settled", os.str()};
    }
    return {cover_index_, "learner_adapting", os.str()};
  }
  // From rest (or a fallback): the learner has not answered the disturbance yet.
  return {cover_index_, "transient_onset", os.str()};
}

std::unique_ptr<ArbitrationPolicy> MakePolicy(const std::string& name, const std::vector<std::string>& tuner_ids,
                                              const PolicyParams& pp) {
  auto index_of = [&](const std::string& id) {
    for (size_t i = 0; i < tuner_ids.size(); ++i)
      if (tuner_ids[i] == id) return static_cast<int>(i);
    return -1;
  };
  const auto known_names = PolicyNames(tuner_ids);
  const bool is_known = std::find(known_names.begin(), known_names.end(), name) != known_names.end();
  if (is_known && name.rfind("fixed:", 0) == 0) return std::make_unique<FixedPolicy>(name.substr(6), index_of(name.substr(6)));
  if (is_known && name.rfind("fault:", 0) == 0)
    return std::make_unique<FaultTriggeredPolicy>(name.substr(6), index_of(name.substr(6)), pp.fault_hold_s);
  if (is_known && name.rfind("simplex:", 0) == 0)
    return std::make_unique<SimplexPolicy>(name.substr(8), index_of(name.substr(8)), pp.servo_hold_s);
  if (is_known && name.rfind("transient:", 0) == 0) {
    const std::string rest = name.substr(10);
    const size_t plus = rest.find('+');
    if (plus == std::string::npos)
      return std::make_unique<TransientPolicy>(rest, index_of(rest), pp.rest_s, pp.servo_hold_s,
                                               pp.handback_tolerance_kg_s, pp.handback_max_wait_s);
    const std::string tuner = rest.substr(0, plus), cover = rest.substr(plus + 1);
    return std::make_unique<TransientPolicy>(tuner, index_of(tuner), pp.rest_s, pp.servo_hold_s,
                                             pp.handback_tolerance_kg_s, pp.handback_max_wait_s, cover,
                                             index_of(cover), pp.cover);
  }
  if (is_known && name == "predicted-cost") {
    std::vector<int> candidates;
    for (size_t i = 0; i < tuner_ids.size(); ++i)
      if (Arbitrable(tuner_ids[i])) candidates.push_back(static_cast<int>(i));
    return std::make_unique<PredictedCostPolicy>(candidates, pp.hysteresis, pp.min_dwell_s, pp.servo_hold_s,
                                                 pp.cost_floor);
  }
  std::string known;
  for (const auto& n : PolicyNames(tuner_ids)) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown policy '" + name + "' (known: " + known + ")");
}

}  // namespace hrsg::supervisor
