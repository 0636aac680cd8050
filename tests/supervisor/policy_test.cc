// Tests of supervisor/policy: every policy's Decide as a table of
// (scoreboard, leak estimate, supervisor state) -> expected decision, the
// fault-triggered policy's hold as a time sequence, and MakePolicy's names.
#include "supervisor/policy.h"

#include "supervisor/runner.h"
#include "supervisor/supervisor.h"
#include "supervisor/tuner_registry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace hrsg::supervisor {
namespace {

const std::vector<std::string> kIds{"pi", "pi_paper", "pinn"};

/// A scoreboard of valid proposals with these predicted costs (NaN: no prediction).
Scoreboard Board(std::vector<double> costs, double t_s = 0.0) {
  Scoreboard b;
  b.t_s = t_s;
  for (size_t i = 0; i < costs.size(); ++i) {
    Proposal p;
    p.tuner = i < kIds.size() ? kIds[i] : std::to_string(i);
    p.gains = {0.1, 1e-3, 0.02};
    p.valid = true;
    p.has_prediction = costs[i] == costs[i];
    p.predicted_cost = p.has_prediction ? costs[i] : 0.0;
    b.proposals.push_back(p);
  }
  return b;
}

SupervisorState State(int active, double active_since_s, double t_now_s, double last_alarm_s = -1e300) {
  SupervisorState s;
  s.active = active;
  s.active_since_s = active_since_s;
  s.t_now_s = t_now_s;
  s.last_alarm_s = last_alarm_s;
  return s;
}

TEST(FixedPolicy, AlwaysItsTunerAndNeedsNoPrediction) {
  const FixedPolicy p("pinn", 2);
  EXPECT_EQ(p.name(), "fixed:pinn");
  EXPECT_FALSE(p.wants_prediction());
  EXPECT_FALSE(p.safety_lookahead());
  for (int active : {0, 1, 2}) {
    estimators::LeakEstimate leak;
    leak.alarm = active == 1;
    const Decision d = p.Decide(Board({1.0, 2.0, 3.0}), leak, State(active, 0.0, 100.0));
    EXPECT_EQ(d.active, 2);
    EXPECT_EQ(d.reason, "policy");
  }
}

TEST(SimplexPolicy, AlwaysItsTunerWithTheSafetyLookahead) {
  const SimplexPolicy p("pinn", 2);
  EXPECT_EQ(p.name(), "simplex:pinn");
  EXPECT_TRUE(p.safety_lookahead());
  EXPECT_FALSE(p.wants_prediction());
  const Decision d = p.Decide(Board({1.0, 2.0, 3.0}), {}, State(0, 0.0, 10.0));
  EXPECT_EQ(d.active, 2);
  EXPECT_EQ(d.reason, "policy");
}

struct FaultRow {
  const char* what;
  bool alarm;
  int active;
  double t_now_s, last_alarm_s;
  int expected;
  const char* reason;
};

TEST(FaultTriggeredPolicy, DecisionTable) {
  const FaultTriggeredPolicy p("pinn", 2, 600.0);
  EXPECT_EQ(p.name(), "fault:pinn");
  EXPECT_FALSE(p.wants_prediction());
  const std::vector<FaultRow> rows{
      {"nominal, never alarmed", false, 0, 100.0, -1e300, 0, "nominal"},
      {"alarm raised while on PI", true, 0, 100.0, 100.0, 2, "leak_alarm"},
      {"alarm still up", true, 2, 200.0, 200.0, 2, "leak_alarm"},
      {"alarm clear 1 s", false, 2, 201.0, 200.0, 2, "alarm_hold"},
      {"alarm clear 599 s", false, 2, 799.0, 200.0, 2, "alarm_hold"},
      {"alarm clear for the hold time", false, 2, 800.0, 200.0, 0, "alarm_cleared"},
      {"alarm clear long ago", false, 2, 5000.0, 200.0, 0, "alarm_cleared"},
      {"recent alarm but PI active (e.g. after a fallback): no hold", false, 0, 300.0, 200.0, 0, "nominal"},
      {"alarm while another tuner drives", true, 1, 300.0, 300.0, 2, "leak_alarm"},
  };
  for (const auto& r : rows) {
    estimators::LeakEstimate leak;
    leak.alarm = r.alarm;
    leak.f_kg_s = r.alarm ? 0.25 : 0.0;
    const Decision d = p.Decide(Board({1.0, 1.0, 1.0}), leak, State(r.active, 0.0, r.t_now_s, r.last_alarm_s));
    EXPECT_EQ(d.active, r.expected) << r.what;
    EXPECT_EQ(d.reason, r.reason) << r.what;
    EXPECT_FALSE(d.detail.empty()) << r.what;
  }
}

TEST(FaultTriggeredPolicy, SwitchesOnAlarmHoldsAfterTheClearAndReturnsToPi) {
  // The supervisor's bookkeeping, replayed: an alarm from 1000 s to 1400 s.
  const double hold = 300.0;
  const FaultTriggeredPolicy p("pinn", 2, hold);
  SupervisorState s = State(0, 0.0, 0.0);
  std::vector<double> switches;
  for (int k = 0; k < 3000; ++k) {
    const double t = k;
    estimators::LeakEstimate leak;
    leak.alarm = t >= 1000.0 && t <= 1400.0;
    s.t_now_s = t;
    if (leak.alarm) s.last_alarm_s = t;
    const Decision d = p.Decide(Board({1.0, 1.0, 1.0}, t), leak, s);
    if (d.active != s.active) {
      switches.push_back(t);
      s.active = d.active;
      s.active_since_s = t;
    }
    if (t < 1000.0 || t >= 1400.0 + hold) EXPECT_EQ(s.active, 0) << "t " << t;
    else EXPECT_EQ(s.active, 2) << "t " << t;
  }
  ASSERT_EQ(switches.size(), 2u);
  EXPECT_EQ(switches[0], 1000.0);
  EXPECT_EQ(switches[1], 1400.0 + hold);
}

struct CostRow {
  const char* what;
  std::vector<double> costs;  ///< NaN: no prediction
  std::vector<bool> valid;
  int active;
  double active_since_s, t_now_s;
  int expected;
  const char* reason;
};

TEST(PredictedCostPolicy, DecisionTable) {
  constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  // Candidates 0 and 2 (the registry's predicted-cost excludes pi_paper);
  // hysteresis 20 %, dwell 300 s.
  const PredictedCostPolicy p({0, 2}, 0.2, 300.0);
  EXPECT_EQ(p.name(), "predicted-cost");
  EXPECT_TRUE(p.wants_prediction());
  const std::vector<CostRow> rows{
      {"lowest by more than the margin, dwell over", {1.0, 9.0, 0.5}, {true, true, true}, 0, 0.0, 1000.0, 2,
       "predicted_cost"},
      {"lowest but inside the margin", {1.0, 9.0, 0.81}, {true, true, true}, 0, 0.0, 1000.0, 0, "hysteresis"},
      {"just past the margin", {1.0, 9.0, 0.79}, {true, true, true}, 0, 0.0, 1000.0, 2, "predicted_cost"},
      {"lowest by far, dwell not over (299 s)", {1.0, 9.0, 0.1}, {true, true, true}, 0, 701.0, 1000.0, 0, "dwell"},
      {"lowest by far, dwell just over (300 s)", {1.0, 9.0, 0.1}, {true, true, true}, 0, 700.0, 1000.0, 2,
       "predicted_cost"},
      {"active is the lowest", {1.0, 9.0, 0.5}, {true, true, true}, 2, 0.0, 1000.0, 2, "predicted_cost"},
      {"active valid and close: stays", {0.45, 9.0, 0.5}, {true, true, true}, 2, 0.0, 1000.0, 2, "hysteresis"},
      {"active invalid: leaves at once, dwell or not", {1.0, 9.0, 0.5}, {true, true, false}, 2, 999.0, 1000.0, 0,
       "active_invalid"},
      {"active without a prediction: leaves", {1.0, 9.0, kNone}, {true, true, true}, 2, 999.0, 1000.0, 0,
       "active_invalid"},
      {"non-candidate lowest is ignored", {1.0, 0.01, 0.9}, {true, true, true}, 0, 0.0, 1000.0, 0, "hysteresis"},
      {"no valid candidate: PI", {kNone, 0.5, kNone}, {false, true, true}, 2, 0.0, 1000.0, 0, "no_candidate"},
  };
  for (const auto& r : rows) {
    Scoreboard b = Board(r.costs, r.t_now_s);
    for (size_t i = 0; i < r.valid.size(); ++i) {
      b.proposals[i].valid = r.valid[i];
      if (!r.valid[i]) b.proposals[i].has_prediction = false;  // the supervisor predicts valid ones only
    }
    const Decision d = p.Decide(b, {}, State(r.active, r.active_since_s, r.t_now_s));
    EXPECT_EQ(d.active, r.expected) << r.what;
    EXPECT_EQ(d.reason, r.reason) << r.what;
  }
}

TEST(PredictedCostPolicy, AbsoluteFloorKeepsTheActiveTunerWhenEveryCostIsNearZero) {
  // Hysteresis 20 %, no dwell, floor 0.05: a candidate must beat the active
  // tuner by max(0.2 J_active, 0.05).
  const PredictedCostPolicy p({0, 2}, 0.2, 0.0, 0.0, 0.05);
  struct Row {
    const char* what;
    double j_pi, j_pinn;
    int expected;
    const char* reason;
  };
  const std::vector<Row> rows{
      {"at rest: 3x lower but only 0.02 lower", 0.030, 0.010, 0, "hysteresis"},
      {"at rest: 0.049 lower", 0.050, 0.001, 0, "hysteresis"},
      {"just past the floor", 0.0601, 0.010, 2, "predicted_cost"},
      {"large costs: the relative margin binds (0.2 x 1.0 > 0.05)", 1.0, 0.81, 0, "hysteresis"},
      {"large costs: past the relative margin", 1.0, 0.79, 2, "predicted_cost"},
  };
  for (const auto& r : rows) {
    const Decision d = p.Decide(Board({r.j_pi, 9.0, r.j_pinn}, 1000.0), {}, State(0, 0.0, 1000.0));
    EXPECT_EQ(d.active, r.expected) << r.what;
    EXPECT_EQ(d.reason, r.reason) << r.what;
  }
  // Without the floor the first row switches (the behaviour it replaces).
  const PredictedCostPolicy no_floor({0, 2}, 0.2, 0.0);
  EXPECT_EQ(no_floor.Decide(Board({0.030, 9.0, 0.010}, 1000.0), {}, State(0, 0.0, 1000.0)).active, 2);
  // The shipped policy has the floor.
  const auto shipped = MakePolicy("predicted-cost", kIds);
  EXPECT_EQ(shipped->Decide(Board({0.030, 9.0, 0.010}, 1000.0), {}, State(0, 0.0, 1000.0)).active, 0);
  EXPECT_EQ(shipped->Decide(Board({0.30, 9.0, 0.10}, 1000.0), {}, State(0, 0.0, 1000.0)).active, 2);
  EXPECT_DOUBLE_EQ(kCostFloor, 0.05);
}

TEST(PolicyMonitorsOscillation, EveryPolicyButFixed) {
  for (const std::string& name : PolicyNames(kIds)) {
    const auto p = MakePolicy(name, kIds);
    EXPECT_EQ(p->monitors_oscillation(), name.rfind("fixed:", 0) != 0) << name;
  }
}

TEST(PredictedCostPolicy, DetailCarriesTheCostsAsEvidence) {
  const PredictedCostPolicy p({0, 2}, 0.2, 300.0);
  const Decision d = p.Decide(Board({1.5, 9.0, 0.25}), {}, State(0, 0.0, 1000.0));
  EXPECT_NE(d.detail.find("J[pinn]=0.25"), std::string::npos) << d.detail;
  EXPECT_NE(d.detail.find("J[pi]=1.5"), std::string::npos) << d.detail;
}

TEST(MakePolicy, BuildsEveryKnownName) {
  // The paper's reference gains are never arbitrated (only fixed:pi_paper).
  const std::vector<std::string> expected{"fixed:pi",       "fixed:pi_paper", "fixed:pinn",    "fault:pinn",
                                          "predicted-cost", "simplex:pinn",   "transient:pinn"};
  EXPECT_EQ(PolicyNames(kIds), expected);
  for (const auto& name : PolicyNames(kIds)) {
    const auto p = MakePolicy(name, kIds);
    ASSERT_NE(p, nullptr) << name;
    EXPECT_EQ(p->name(), name);
  }
  // Indices follow the tuner order.
  EXPECT_EQ(MakePolicy("fixed:pinn", kIds)->Decide(Board({1, 1, 1}), {}, {}).active, 2);
  EXPECT_EQ(MakePolicy("simplex:pinn", kIds)->Decide(Board({1, 1, 1}), {}, {}).active, 2);
  SupervisorState disturbed = State(0, 0.0, 1e4);
  disturbed.last_load_disturbance_s = 1e4;
  EXPECT_EQ(MakePolicy("transient:pinn", kIds)->Decide(Board({1, 1, 1}), {}, disturbed).active, 2);
  estimators::LeakEstimate alarm;
  alarm.alarm = true;
  EXPECT_EQ(MakePolicy("fault:pinn", kIds)->Decide(Board({1, 1, 1}), alarm, {}).active, 2);
  // predicted-cost never hands the valve to the paper's reference gains.
  EXPECT_EQ(MakePolicy("predicted-cost", kIds)->Decide(Board({1.0, 0.01, 0.9}), {}, State(0, 0.0, 1e4)).active, 0);
}

TEST(MakePolicy, RefusesUnknownNamesNamingTheKnownOnes) {
  for (const std::string bad : {"fixed:lstmx", "fault:pi", "simplex:pi", "simplex:pi_paper", "transient:pi",
                                 "transient:pi_paper", "transient:", "predicted_cost", "", "fixed:", "FIXED:PI"}) {
    try {
      MakePolicy(bad, kIds);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      std::string quoted = "'";
      quoted += bad;
      quoted += '\'';
      EXPECT_NE(what.find(quoted), std::string::npos) << what;
      for (const auto& known : PolicyNames(kIds)) EXPECT_NE(what.find(known), std::string::npos) << what;
    }
  }
}

}  // namespace
}  // namespace hrsg::supervisor

namespace hrsg::supervisor {
namespace {

TEST(SetpointMoveRule, SimplexAndPredictedCostHandPiTheServoResponse) {
  Scoreboard board;
  for (const char* id : {"pi", "nn"}) {
    Proposal p;
    p.tuner = id;
    p.valid = p.has_prediction = true;
    p.predicted_cost = std::string(id) == "nn" ? 0.1 : 1.0;
    board.proposals.push_back(p);
  }
  SupervisorState st;
  st.active = 1;
  st.active_since_s = -1000.0;
  st.last_setpoint_move_s = 100.0;
  const SimplexPolicy simplex("nn", 1, kServoHoldS);
  const PredictedCostPolicy cost({0, 1}, 0.2, 300.0, kServoHoldS);
  for (double t : {100.0, 250.0, 399.0}) {
    st.t_now_s = t;
    EXPECT_EQ(simplex.Decide(board, {}, st).active, 0) << t;
    EXPECT_EQ(simplex.Decide(board, {}, st).reason, "setpoint_move");
    EXPECT_EQ(cost.Decide(board, {}, st).active, 0) << t;
  }
  st.t_now_s = 400.0;  // the hold is over
  EXPECT_EQ(simplex.Decide(board, {}, st).active, 1);
  EXPECT_EQ(cost.Decide(board, {}, st).active, 1);
  // Off (0 s, the constructors' default): no effect.
  st.t_now_s = 150.0;
  EXPECT_EQ(SimplexPolicy("nn", 1).Decide(board, {}, st).active, 1);
  EXPECT_EQ(PredictedCostPolicy({0, 1}).Decide(board, {}, st).active, 1);
}

}  // namespace
}  // namespace hrsg::supervisor

namespace hrsg::supervisor {
namespace {

// transient:<tuner> as a table: (state) -> (tuner, reason).
TEST(TransientPolicy, DecisionTable) {
  const TransientPolicy p("pinn", 2, 300.0, 300.0, 0.005, 60.0);
  EXPECT_EQ(p.name(), "transient:pinn");
  EXPECT_TRUE(p.safety_lookahead());
  EXPECT_FALSE(p.wants_prediction());
  struct Row {
    const char* what;
    int active;
    double t_s, last_move_s, last_error_s, last_load_s, deviation_kg_s;
    int expected;
    const char* reason;
  };
  const Row rows[] = {
      {"nothing ever happened", 0, 5000, -1e300, -1e300, -1e300, 0.0, 0, "at_rest"},
      {"error excursion 10 s ago", 0, 5000, -1e300, 4990, -1e300, 0.0, 2, "disturbance"},
      {"error excursion 299 s ago", 2, 5000, -1e300, 4701, -1e300, 0.0, 2, "disturbance"},
      {"error excursion 300 s ago: rest", 2, 5000, -1e300, 4700, -1e300, 0.0, 0, "at_rest"},
      {"load moved 1 s ago", 0, 5000, -1e300, -1e300, 4999, 0.0, 2, "disturbance"},
      {"load moved 300 s ago", 2, 5000, -1e300, -1e300, 4700, 0.0, 0, "at_rest"},
      {"inside the servo hold, load moving", 2, 5000, 4800, -1e300, 4999, 0.0, 0, "setpoint_move"},
      {"error inside the servo hold is the servo response", 0, 5000, 4600, 4899, -1e300, 0.0, 0, "at_rest"},
      {"error after the servo hold", 0, 5000, 4600, 4901, -1e300, 0.0, 2, "disturbance"},
      {"load move during the hold still counts after it", 0, 5000, 4600, -1e300, 4899, 0.0, 2, "disturbance"},
      {"at rest, command off its mean: wait", 2, 5000, -1e300, -1e300, 4680, 0.0051, 2, "handback_wait"},
      {"at rest, command off its mean (below): wait", 2, 5000, -1e300, -1e300, 4680, -0.02, 2, "handback_wait"},
      {"at rest, command at its mean: hand back", 2, 5000, -1e300, -1e300, 4680, 0.0049, 0, "at_rest"},
      {"PI active, command off its mean: stays PI", 0, 5000, -1e300, -1e300, 4000, 0.05, 0, "at_rest"},
      {"non-finite deviation: hand back (the safe side)", 2, 5000, -1e300, -1e300, 4000,
       std::numeric_limits<double>::quiet_NaN(), 0, "at_rest"},
      {"rest began 59 s ago, command off: wait", 2, 5000, -1e300, -1e300, 4641, 0.02, 2, "handback_wait"},
      {"rest began 60 s ago, command off: hand back anyway", 2, 5000, -1e300, -1e300, 4640, 0.02, 0, "at_rest"},
      {"error excursion exactly at the end of the hold counts", 0, 5000, 4600, 4900, -1e300, 0.0, 2, "disturbance"},
  };
  for (const Row& r : rows) {
    SupervisorState s = State(r.active, 0.0, r.t_s);
    s.last_setpoint_move_s = r.last_move_s;
    s.last_error_excursion_s = r.last_error_s;
    s.last_load_disturbance_s = r.last_load_s;
    s.command_deviation_kg_s = r.deviation_kg_s;
    s.disturbance = "error";
    const Decision d = p.Decide(Board({1, 1, 1}), {}, s);
    EXPECT_EQ(d.active, r.expected) << r.what;
    EXPECT_EQ(d.reason, r.reason) << r.what;
    EXPECT_FALSE(d.detail.empty()) << r.what;
    // The evidence names the sign and its time.
    if (d.reason == "disturbance") {
      EXPECT_NE(d.detail.find("error"), std::string::npos) << r.what << ": " << d.detail;
      EXPECT_NE(d.detail.find(" at t="), std::string::npos) << r.what << ": " << d.detail;
    }
  }
}

// transient:<tuner>+<cover> inside a transient: (active, learner's gain
// motion, time the active tuner has driven, cover valid) -> (tuner, reason).
TEST(TransientPolicy, CoverDrivesWhileTheLearnerAdapts) {
  const std::vector<std::string> ids{"pi", "pi_paper", "pinn", "lstm"};
  const CoverParams cp;  // 30 s, enter 0.10, exit 0.05
  const TransientPolicy p("pinn", 2, 300.0, 300.0, 0.005, 60.0, "lstm", 3, cp);
  EXPECT_EQ(p.name(), "transient:pinn+lstm");
  EXPECT_DOUBLE_EQ(p.gain_motion_window_s(), 30.0);
  EXPECT_DOUBLE_EQ(TransientPolicy("pinn", 2, 300.0, 300.0, 0.005, 60.0).gain_motion_window_s(), 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Row {
    const char* what;
    int active;
    double motion, driven_s;
    bool cover_valid;
    int expected;
    const char* reason;
    bool learner_valid = true;
  };
  const Row rows[] = {
      {"onset from PI, learner still: the cover first", 0, 0.0, 1000, true, 3, "transient_onset"},
      {"onset from PI, learner moving", 0, 0.5, 1000, true, 3, "transient_onset"},
      {"cover 29 s, learner settled: not yet", 3, 0.01, 29, true, 3, "learner_adapting"},
      {"cover 30 s, learner settled: the learner", 3, 0.01, 30, true, 2, "learner_settled"},
      {"cover, motion between exit and enter: cover (hysteresis)", 3, 0.07, 500, true, 3, "learner_adapting"},
      {"cover, motion exactly exit: cover", 3, 0.05, 500, true, 3, "learner_adapting"},
      {"cover, motion unknown: cover", 3, nan, 500, true, 3, "learner_adapting"},
      {"learner, motion between exit and enter: learner (hysteresis)", 2, 0.07, 1, true, 2, "disturbance"},
      {"learner, motion exactly enter: learner", 2, 0.10, 1, true, 2, "disturbance"},
      {"learner, motion above enter: the cover", 2, 0.11, 500, true, 3, "learner_adapting"},
      {"learner, motion unknown: the cover", 2, nan, 500, true, 3, "learner_adapting"},
      {"cover unusable: the learner, adapting or not", 3, 0.5, 500, false, 2, "disturbance"},
      {"cover unusable at the onset", 0, 0.5, 500, false, 2, "disturbance"},
      {"cover 500 s, learner settled but latched: cover", 3, 0.01, 500, true, 3, "learner_unusable", false},
      {"learner driving, then latched: the cover", 2, 0.01, 500, true, 3, "learner_unusable", false},
      {"onset, learner latched: the cover", 0, 0.01, 500, true, 3, "learner_unusable", false},
  };
  for (const Row& r : rows) {
    Scoreboard b = Board({1, 1, 1, 1});
    for (size_t i = 0; i < ids.size(); ++i) b.proposals[i].tuner = ids[i];
    b.proposals[2].gain_motion = r.motion;
    b.proposals[3].valid = r.cover_valid;
    if (!r.cover_valid) b.proposals[3].rejection = "kp=nan is not finite";
    b.proposals[2].valid = r.learner_valid;
    if (!r.learner_valid) b.proposals[2].rejection = "latched (OSCILLATION): 0/1800 clean steps";
    SupervisorState s = State(r.active, 5000.0 - r.driven_s, 5000.0);
    s.last_load_disturbance_s = 4990.0;
    s.disturbance = "leak_alarm";
    const Decision d = p.Decide(b, {}, s);
    EXPECT_EQ(d.active, r.expected) << r.what;
    EXPECT_EQ(d.reason, r.reason) << r.what;
    // The evidence: the disturbance, and the learner's motion or why the cover is out.
    EXPECT_NE(d.detail.find("leak_alarm"), std::string::npos) << r.what << ": " << d.detail;
    EXPECT_NE(d.detail.find(r.cover_valid ? "pinn gain motion" : "cover lstm unusable: kp=nan"), std::string::npos)
        << r.what << ": " << d.detail;
    if (!r.learner_valid) {
      EXPECT_NE(d.detail.find("pinn unusable: latched"), std::string::npos) << d.detail;
    }
  }
  // At rest the cover hands back like the learner: it waits for a quiet step.
  Scoreboard b = Board({1, 1, 1, 1});
  SupervisorState rest = State(3, 4000.0, 5000.0);
  rest.last_load_disturbance_s = 4680.0;
  rest.command_deviation_kg_s = 0.02;
  EXPECT_EQ(p.Decide(b, {}, rest).active, 3);
  EXPECT_EQ(p.Decide(b, {}, rest).reason, "handback_wait");
  rest.command_deviation_kg_s = 0.001;
  EXPECT_EQ(p.Decide(b, {}, rest).active, 0);
  EXPECT_EQ(p.Decide(b, {}, rest).reason, "at_rest");
}

TEST(TransientPolicy, CoverNamesAndTheirParameters) {
  const std::vector<std::string> ids{"pi", "pi_paper", "pinn", "lstm"};
  const auto names = PolicyNames(ids);
  for (const char* n : {"transient:pinn+lstm", "transient:lstm+pinn"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  for (const char* bad : {"transient:pinn+pinn", "transient:pinn+pi", "transient:pi+lstm", "transient:pinn+pi_paper",
                          "transient:pinn+", "transient:+lstm", "transient:pinn+lstm+lstm"})
    EXPECT_THROW(MakePolicy(bad, ids), std::invalid_argument) << bad;
  // The window and thresholds reach the policy.
  PolicyParams pp;
  pp.cover = {60.0, 0.2, 0.1};
  const auto policy = MakePolicy("transient:pinn+lstm", ids, pp);
  EXPECT_DOUBLE_EQ(policy->gain_motion_window_s(), 60.0);
  Scoreboard b = Board({1, 1, 1, 1});
  SupervisorState s = State(2, 4000.0, 5000.0);
  s.last_load_disturbance_s = 4990.0;
  b.proposals[2].gain_motion = 0.15;  // above the shipped 0.10, below 0.2
  EXPECT_EQ(policy->Decide(b, {}, s).active, 2);
  EXPECT_EQ(MakePolicy("transient:pinn+lstm", ids)->Decide(b, {}, s).active, 3);
  // ... and the exit: 0.07 settles the learner under 0.1, not under the shipped 0.05.
  SupervisorState covered = State(3, 4000.0, 5000.0);
  covered.last_load_disturbance_s = 4990.0;
  b.proposals[2].gain_motion = 0.07;
  EXPECT_EQ(policy->Decide(b, {}, covered).active, 2);
  EXPECT_EQ(MakePolicy("transient:pinn+lstm", ids)->Decide(b, {}, covered).active, 3);
  // The rule between the thresholds is checked where a table sets them.
  scenarios::SupervisorSpec spec;
  spec.where = "unit.toml:1:1";
  spec.values["cover_exit"] = 0.2;
  SupervisorConfig c;
  PolicyParams p;
  try {
    ApplySupervisorSpec(spec, c, p);
    ADD_FAILURE() << "accepted cover_exit above cover_enter";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unit.toml:1:1: table 'supervisor': cover_exit must not exceed cover_enter"),
              std::string::npos)
        << e.what();
  }
}

// ---------------------------------------------------------------- [supervisor] parameters

/// Every field a [supervisor] key can reach, flattened.
std::vector<double> Fields(const SupervisorConfig& c, const PolicyParams& p, const tuners::PinnConfig& n) {
  return {p.hysteresis, p.min_dwell_s, p.cost_floor, p.servo_hold_s, p.fault_hold_s, p.rest_s,
          p.handback_tolerance_kg_s, p.handback_max_wait_s, p.cover.window_s, p.cover.enter, p.cover.exit,
          c.simplex_band_c, double(c.simplex_clear_steps),
          c.t_max_c, c.t_sat_c, c.saturation_margin_c, c.setpoint_move_c, c.disturbance_error_c,
          c.disturbance_fast_s, c.disturbance_slow_s, c.disturbance_exhaust_c, c.disturbance_flow_kg_s,
          c.handback_filter_s, c.oscillation.filter_s, c.oscillation.amplitude_c, c.oscillation.period_s,
          double(c.oscillation.count), double(c.oscillation_hold_steps), double(c.oscillation_max_doublings),
          c.oscillation_repeat_window_s, double(c.latch_clear_steps), c.oscillation_ref_flow_kg_s,
          c.oscillation_max_period_scale, c.saturation_window_s, c.saturation_share, double(c.stability_check),
          c.stability_gain_margin, c.stability_dwell_s, double(n.learning_enabled), n.mu, n.leak_prior_weight,
          n.rollout_valve_tau_s, n.rollout_sensor_tau_s, n.stability_margin, double(n.physics_residual)};
}

TEST(ApplySupervisorSpec, EveryKeyReachesExactlyOneFieldWithItsValue) {
  const SupervisorConfig c0;
  const PolicyParams p0;
  const tuners::PinnConfig n0;
  const std::vector<double> f0 = Fields(c0, p0, n0);
  EXPECT_EQ(f0.size(), scenarios::DeclaredParameterKeys(scenarios::ParameterSet::kSupervisor).size());
  std::set<size_t> reached;
  size_t key_index = 0;
  for (const auto& k : scenarios::DeclaredParameterKeys(scenarios::ParameterSet::kSupervisor)) {
    // A value inside the key's range that passes the cross-field rules.
    bool applied = false;
    for (double frac : {0.001, 0.999, 0.5, 0.01, 0.0001}) {  // the last: cover_exit, at most cover_enter
      double v = k.lo + frac * (k.hi - k.lo);
      if (k.integer) v = std::round(v);
      scenarios::SupervisorSpec spec;
      spec.values[k.name] = v;
      SupervisorConfig c;
      PolicyParams p;
      tuners::PinnConfig n;
      try {
        ApplySupervisorSpec(spec, c, p, &n);
      } catch (const std::invalid_argument&) {
        continue;
      }
      const std::vector<double> f = Fields(c, p, n);
      int changed = 0;
      for (size_t i = 0; i < f.size(); ++i)
        if (f[i] != f0[i]) {
          ++changed;
          EXPECT_DOUBLE_EQ(f[i], v) << k.name;
          EXPECT_EQ(i, key_index) << k.name << " reached another key's field";  // Fields() is in key order
          reached.insert(i);
        }
      if (changed == 0) continue;  // the value happened to be the field's default
      EXPECT_EQ(changed, 1) << k.name << " = " << v;
      applied = true;
      break;
    }
    EXPECT_TRUE(applied) << k.name;
    ++key_index;
  }
  EXPECT_EQ(reached.size(), f0.size());  // no two keys share a field
}

TEST(ApplySupervisorSpec, CrossFieldRuleNamesTheTable) {
  scenarios::SupervisorSpec spec;
  spec.where = "unit.toml:7:1";
  spec.values["disturbance_fast_s"] = 500.0;  // above the 120 s slow filter
  SupervisorConfig c;
  PolicyParams p;
  try {
    ApplySupervisorSpec(spec, c, p);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("unit.toml:7:1: table 'supervisor': ", 0), 0u) << what;
    EXPECT_NE(what.find("disturbance_fast_s"), std::string::npos) << what;
  }
}

TEST(ApplySupervisorSpec, ValuesOutsideTheKeyTableAreRefusedEvenWhenBuiltInCode) {
  SupervisorConfig c;
  PolicyParams p;
  scenarios::SupervisorSpec spec;
  spec.values["oscillation_count"] = 6.4;  // not an integer
  EXPECT_THROW(ApplySupervisorSpec(spec, c, p), std::invalid_argument);
  spec.values = {{"hysteresis", 2.0}};
  EXPECT_THROW(ApplySupervisorSpec(spec, c, p), std::invalid_argument);
  spec.values = {{"no_such_key", 1.0}};
  EXPECT_THROW(ApplySupervisorSpec(spec, c, p), std::invalid_argument);
}

TEST(EffectiveSupervisorSpec, ErrorsNameTheTableThatMadeThem) {
  scenarios::SupervisorSpec sc, file;
  sc.where = "scenario.toml:20:1";
  file.where = "policy.toml:1:1";
  file.policy = "fixed:pi";
  file.policy_where = "policy.toml:2:10";
  sc.values["disturbance_fast_s"] = 200.0;  // the scenario alone breaks fast < slow
  try {
    EffectiveSupervisorSpec(sc, file);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("scenario.toml:20:1: ", 0), 0u) << e.what();
  }
  // Each alone is fine, the combination is not: both are named.
  sc.values = {{"disturbance_fast_s", 100.0}};
  file.values = {{"disturbance_slow_s", 50.0}};
  try {
    EffectiveSupervisorSpec(sc, file);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("policy.toml:1:1 over scenario.toml:20:1: ", 0), 0u) << e.what();
  }
  // An unknown policy name is refused naming its key's line.
  file.values.clear();
  file.policy = "simplex:nothing";
  try {
    EffectiveSupervisorSpec({}, file);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("policy.toml:2:10: key 'supervisor.policy': unknown policy", 0), 0u)
        << e.what();
  }
  // The overlay: the file's values over the scenario's.
  sc.values = {{"rest_s", 100.0}, {"hysteresis", 0.1}};
  file.values = {{"rest_s", 200.0}};
  file.policy = "transient:pinn";
  const auto eff = EffectiveSupervisorSpec(sc, file);
  EXPECT_EQ(eff.values.at("rest_s"), 200.0);
  EXPECT_EQ(eff.values.at("hysteresis"), 0.1);
  EXPECT_EQ(*eff.policy, "transient:pinn");
}

TEST(ShippedPolicyFile, NoisyUnitLoadsAndBuilds) {
  const auto spec = scenarios::LoadPolicyFile(std::string(HRSG_SOURCE_DIR) + "/scenarios/policies/noisy_unit.toml");
  ASSERT_TRUE(spec.policy.has_value());
  const auto eff = EffectiveSupervisorSpec({}, spec);
  SupervisorConfig c;
  PolicyParams p;
  ApplySupervisorSpec(eff, c, p);
  EXPECT_DOUBLE_EQ(c.disturbance_error_c, 2.0 * SupervisorConfig{}.disturbance_error_c);
  EXPECT_DOUBLE_EQ(c.oscillation.amplitude_c, 2.0 * SupervisorConfig{}.oscillation.amplitude_c);
  EXPECT_NO_THROW(MakePolicy(*spec.policy, TunerIds(), p));
}

TEST(ResolvePolicyName, ExplicitThenSpecThenFixedPi) {
  scenarios::SupervisorSpec spec;
  EXPECT_EQ(ResolvePolicyName("", spec), "fixed:pi");
  spec.policy = "transient:pinn";
  EXPECT_EQ(ResolvePolicyName("", spec), "transient:pinn");
  EXPECT_EQ(ResolvePolicyName("fixed:lstm", spec), "fixed:lstm");
}

TEST(MakePolicy, ParametersReachThePolicies) {
  const std::vector<std::string> ids{"pi", "pi_paper", "pinn"};
  // predicted-cost without margin or dwell: a 1 % lower cost switches.
  PolicyParams eager;
  eager.hysteresis = 0.0;
  eager.cost_floor = 0.0;
  eager.min_dwell_s = 0.0;
  const Scoreboard b = Board({1.0, 9.0, 0.99}, 10.0);
  EXPECT_EQ(MakePolicy("predicted-cost", ids, eager)->Decide(b, {}, State(0, 5.0, 10.0)).active, 2);
  EXPECT_EQ(MakePolicy("predicted-cost", ids)->Decide(b, {}, State(0, 5.0, 10.0)).active, 0);
  // fault: with a 60 s hold: back to PI 60 s after the alarm instead of 600.
  PolicyParams short_hold;
  short_hold.fault_hold_s = 60.0;
  const SupervisorState after = State(2, 0.0, 1100.0, /*last_alarm_s=*/1000.0);
  EXPECT_EQ(MakePolicy("fault:pinn", ids, short_hold)->Decide(Board({1, 1, 1}), {}, after).active, 0);
  EXPECT_EQ(MakePolicy("fault:pinn", ids)->Decide(Board({1, 1, 1}), {}, after).active, 2);
  // simplex: with no servo hold drives right after a setpoint move.
  PolicyParams no_hold;
  no_hold.servo_hold_s = 0.0;
  SupervisorState moved = State(2, 0.0, 1010.0);
  moved.last_setpoint_move_s = 1000.0;
  EXPECT_EQ(MakePolicy("simplex:pinn", ids, no_hold)->Decide(Board({1, 1, 1}), {}, moved).active, 2);
  EXPECT_EQ(MakePolicy("simplex:pinn", ids)->Decide(Board({1, 1, 1}), {}, moved).active, 0);
  // The defaults are the documented constants.
  EXPECT_DOUBLE_EQ(PolicyParams{}.handback_max_wait_s, kHandbackMaxWaitS);
  EXPECT_DOUBLE_EQ(PolicyParams{}.rest_s, kRestS);
}

}  // namespace
}  // namespace hrsg::supervisor
