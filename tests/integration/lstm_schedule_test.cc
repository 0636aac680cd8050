// The shipped LSTM gain scheduler (data/models/lstm_default.json, issue 19):
// it has learned (its training report says so, measured against the
// train-mean predictor) and, run as `fixed:lstm` on the truth plant, its
// gains follow the operating point: over the KPI windows of the paper
// scenario (65 kg/s) and the out-of-sample scenarios (30 and 45 kg/s) the
// mean gains differ by more than stated floors (docs/lstm.md).

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "tuners/lstm_model.h"

namespace hrsg {
namespace {

const std::string kRoot = HRSG_SOURCE_DIR;

TEST(ShippedLstm, HasLearnedAgainstTheTrainMeanPredictor) {
  const tuners::LstmModel model = tuners::LoadLstmModel(kRoot + "/data/models/lstm_default.json");
  ASSERT_FALSE(model.training_report_json().empty());
  const nlohmann::json t = nlohmann::json::parse(model.training_report_json());
  EXPECT_GE(t.at("best_epoch").get<int>(), 1) << "the shipped weights are the initial ones";
  EXPECT_GE(t.at("test_r2").get<double>(), 0.5);
  EXPECT_EQ(model.inputs(), 5);  // the paper's four and the steam flow (docs/lstm.md, input ablation)
}

struct MeanGains {
  double kp{0.0}, ki{0.0}, kff{0.0};
  long n{0};
};

MeanGains RunLstm(const std::string& file) {
  const scenarios::Scenario sc = scenarios::LoadScenario(kRoot + "/" + file);
  supervisor::RunOptions opt;
  opt.policy = "fixed:lstm";
  MeanGains m;
  opt.on_step = [&](const supervisor::StepTrace& s) {
    if (s.t_s < sc.kpi.from_s) return;
    m.kp += s.out->applied_gains.kp;
    m.ki += s.out->applied_gains.ki;
    m.kff += s.out->applied_gains.kff;
    ++m.n;
  };
  supervisor::RunScenario(sc, opt);
  m.kp /= static_cast<double>(m.n);
  m.ki /= static_cast<double>(m.n);
  m.kff /= static_cast<double>(m.n);
  return m;
}

TEST(ShippedLstm, GainsFollowTheOperatingPoint) {
  const MeanGains full = RunLstm("scenarios/paper_load_ramp_leak.toml");
  const MeanGains low = RunLstm("scenarios/out_of_sample/low_load_move_leak.toml");
  const MeanGains mid = RunLstm("scenarios/out_of_sample/mid_load_move_leak.toml");
  ASSERT_GT(full.n, 0);
  // Floors (docs/lstm.md, "The shipped model"): the integral gain at 30 kg/s
  // at most 0.75 of that at 65 kg/s, mid load in between; the kp spread over
  // the three at least 0.01 kg/s per degC (8 % of SIMC's 0.124).
  EXPECT_LT(low.ki, 0.75 * full.ki) << low.ki << " vs " << full.ki;
  EXPECT_LT(low.ki, mid.ki);
  EXPECT_LT(mid.ki, full.ki);
  const double kp_max = std::max({full.kp, low.kp, mid.kp}), kp_min = std::min({full.kp, low.kp, mid.kp});
  EXPECT_GE(kp_max - kp_min, 0.01) << full.kp << " " << mid.kp << " " << low.kp;
}

}  // namespace
}  // namespace hrsg
