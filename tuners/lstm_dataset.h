#pragma once
/// @file Training data for the LSTM gain scheduler (paper Section 3.1):
/// fault-free closed-loop operation across the operating envelope, and the
/// optimal gains of the operating point every short segment runs at.
///
/// 1. Exogenous signals over `duration_h` from `seed`: every 5-25 min a new
///    operating point is drawn - steam flow U[flow_min, flow_max] kg/s (45 to
///    100 % of the rated 65 kg/s by default), exhaust temperature
///    U[t_gt_min, t_gt_max] degC, redrawn until the model's steady spray at
///    the set-point lies inside [0.15, 1.75] kg/s of the valve's 0-2 kg/s -
///    and both ramp there together (exhaust 0.03-0.15 degC/s, flow
///    0.5-3 kg/s per min, at least 60 s); with probability 0.3 the set-point
///    steps to U[510, 520] degC. No leak, ever.
/// 2. A base run under the SIMC baseline PI (the reduced plant with the
///    calibrated model, the sensor models with seeded noise, the law of
///    tuners/control_law.h) gives the plant state at every segment start and
///    the operating point of every segment (the plant's true outputs at the
///    middle of the segment's window ends).
/// 3. The target of a segment is the optimum of its operating point
///    (LstmTargetConfig): the calibrated model linearised there with the
///    loop's lags (tuners/loop_stability.h), Kp and Ki minimising a stated
///    cost of two probe responses (an unmeasured spray step, a set-point
///    step) subject to a gain margin, found by NLopt LN_BOBYQA from two
///    starts; Kff the static feedforward of the operating point (the model's
///    steady spray per degree of exhaust temperature). Segments are
///    independent: they run in parallel (OpenMP) and depend only on the
///    seed, never on the thread count.
/// 4. Each segment is re-simulated from its base-run state with its target
///    gains (sensor lags restarted at the true values, the law tracked
///    bumplessly onto the gains) and recorded: features per step (e = r -
///    y_meas, y_meas, T_gt,meas, u applied over the previous step, measured
///    steam flow), the target for every window that ends inside it.
/// With segments of 60 s and windows of 30 steps, every window sees the
/// operating point its target was computed at: the map from a window to its
/// gains is a function (docs/lstm.md, "Why these targets").

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/output_folder.h"

#include "plant/reduced_plant.h"
#include "plant/sensors.h"
#include "tuners/control_law.h"
#include "tuners/gains.h"
#include "tuners/loop_stability.h"
#include "tuners/lstm_trainer.h"

namespace hrsg::tuners {

/// How a segment's target is found (step 3 of the file comment). The cost
/// of gains g at an operating point, with g0 the SIMC baseline projected
/// onto the margin there (so J(g0) = 1 + setpoint_weight + travel_weight):
///   J(g) = IAE_d(g) / IAE_d(g0) + setpoint_weight IAE_r(g) / IAE_r(g0)
///        + travel_weight (TV_d(g) / TV_d(g0) + TV_r(g) / TV_r(g0)) / 2,
/// evaluated at P(g) = g min(1, GM(g) / gain_margin): gains beyond the
/// margin are scaled back onto it (exact, GM(c g) = GM(g) / c), so every
/// target keeps the margin and the cost is continuous.
struct LstmTargetConfig {
  double horizon_s{900.0};         ///< probe length [s]: ~5 closed-loop settling times at 30 kg/s
  double disturbance_kg_s{0.1};    ///< spray step [kg/s]: a small leak, the fault the loop must reject
  double setpoint_step_c{1.0};     ///< set-point step [degC]: the servo duty
  double setpoint_weight{0.1};     ///< weight of the servo IAE [-]: disturbance rejection first (chosen on scenarios/training/)
  double travel_weight{0.02};      ///< weight of valve travel [-]: against ringing and wear (chosen on scenarios/training/)
  double gain_margin{1.5};         ///< required model gain margin [-]: the model's error is -15..+12 %
  double xtol_rel{1e-6};           ///< BOBYQA step tolerance in [0, 1]-scaled (kp, ki) [-]
  int max_evaluations{400};        ///< BOBYQA evaluations per start, >= 10
  double ff_half_step_c{2.0};      ///< exhaust half-step of the static feedforward's difference [degC]
  /// The loop's lags: those the supervisor checks with (SupervisorConfig::stability_lags).
  LoopLags lags{3.0, 5.0, 2, 5.6, 65.0};
  std::string Validate() const;    ///< empty if valid, else "field: value (expected ...)"
};

/// The reduced plant the dataset runs on: the paper's model (the CLI puts the
/// calibrated one in) with the primary superheater's steady map fitted to
/// the truth plant's primary outlet (docs/truth-plant.md): 527.6 degC at
/// (T_gt 530 degC, 65 kg/s), +0.21 degC per degC of exhaust (527.6 -> 533.6
/// at 560 degC), -0.97 degC per kg/s of steam (545.3 at 45 kg/s, 562.2 at
/// 30 kg/s and 520 degC, within 3 degC), so that the spray and x2 of an
/// operating point match the plant the scheduler will run on.
plant::ReducedPlantParams LstmDatasetPlantDefaults();

struct LstmDatasetConfig {
  double duration_h{60.0};         ///< simulated operation [h], > 0
  double dt_s{1.0};                ///< control step [s], > 0
  double segment_s{60.0};          ///< segment [s], >= 10 dt: one target per segment
  int window{30};                  ///< window the targets are placed for [steps], 1..segment
  double flow_min_kg_s{29.25};     ///< lowest steam flow [kg/s]: 45 % of the rated 65
  double flow_max_kg_s{65.0};      ///< highest steam flow [kg/s]: rated
  double t_gt_min_c{515.0};        ///< lowest exhaust temperature [degC]
  double t_gt_max_c{580.0};        ///< highest exhaust temperature [degC]
  std::uint64_t seed{20250101};    ///< signals, sensor noise
  int threads{0};                  ///< OpenMP threads (0: the runtime's default)
  GainEnvelope envelope{};         ///< bounds of the optimisation
  LstmTargetConfig target{};
  ControlLawParams law{};
  plant::ReducedPlantParams plant{LstmDatasetPlantDefaults()};  ///< the CLI sets the calibrated model
  plant::SensorParams sensors{};
  std::string Validate() const;    ///< empty if valid, else "field: value (expected ...)"
};

/// Rows of LstmDataset::features: e_c, y_c, tgt_c, u_kg_s, flow_kg_s.
inline constexpr int kLstmDatasetFeatures = 5;

/// One segment and its target.
struct LstmSegment {
  double start_s{0.0};
  Gains gains;                  ///< the target: optimal (kp, ki) and static kff of the operating point
  LoopOperatingPoint op;        ///< where the target was computed (true outputs of the base run)
  double cost{0.0};             ///< J at the target [-]
  double cost_baseline{0.0};    ///< J at the projected SIMC baseline [-] (1 + weights)
  double gain_margin{0.0};      ///< model gain margin of the target [-]
  double restart_spread{0.0};   ///< max |difference| of the two starts' optima, scaled (kp, ki) [-]
  double restart_cost_gap{0.0}; ///< |J_1 - J_2| / min(J_1, J_2) of the two starts' optima [-]
  int evaluations{0};           ///< BOBYQA evaluations, both starts
  int nlopt_result{0};          ///< nlopt::result of the better start (> 0 success)
  /// A tolerance stopped the better start (not the evaluation cap) and the
  /// two starts found the same cost to 1e-5 (the optimum's valley is flat:
  /// the gains themselves agree to restart_spread, docs/lstm.md).
  bool converged() const {
    return nlopt_result > 0 && nlopt_result != 5 && restart_cost_gap < 1e-5;
  }
};

/// Features of every step in time order and the segments; segment s covers
/// columns [s * steps_per_segment, (s + 1) * steps_per_segment).
struct LstmDataset {
  Eigen::MatrixXd features;     ///< [5, L] e_c, y_c, tgt_c, u_kg_s, flow_kg_s
  std::vector<LstmSegment> segments;
  int steps_per_segment{0};
  double dt_s{1.0};
  std::uint64_t seed{0};
  double generation_wall_s{0.0};
};

/// Step 3 of the file comment at one operating point with the set-point
/// `setpoint_c` [degC]: fills gains, op, cost, cost_baseline, gain_margin,
/// restart_spread, evaluations and nlopt_result of the returned segment.
/// @throws std::invalid_argument if the config is invalid,
/// std::runtime_error if the operating point cannot be linearised or the
/// baseline's response is not usable there.
LstmSegment ComputeLstmTarget(const LstmDatasetConfig& config, const LoopOperatingPoint& op, double setpoint_c);

/// The cost J of LstmTargetConfig for `gains` (kp, ki; kff does not enter)
/// at an operating point, including the penalty for gains beyond the margin.
/// @throws as ComputeLstmTarget.
double LstmTargetCost(const LstmDatasetConfig& config, const LoopOperatingPoint& op, const Gains& gains);

/// Called as segments finish: (segments done, segments total).
using LstmDatasetProgress = std::function<void(int, int)>;

/// Runs steps 1-4 of the file comment.
/// @throws std::invalid_argument if the config is invalid,
/// std::runtime_error if the plant fails to integrate.
LstmDataset GenerateLstmDataset(const LstmDatasetConfig& config, const LstmDatasetProgress& progress = {});

/// Writes features.csv (segment,e_c,y_c,tgt_c,u_kg_s,flow_kg_s) and
/// segments.csv (segment,start_s,kp,ki,kff, the operating point, cost,
/// cost_baseline, gain_margin, restart_spread, restart_cost_gap, evaluations, nlopt_result)
/// into `dir` (created). @throws std::runtime_error on I/O failure.
void SaveLstmDataset(const LstmDataset& dataset, const std::filesystem::path& dir);

/// Reads what SaveLstmDataset wrote. @throws std::runtime_error naming the
/// file and line on malformed content.
LstmDataset LoadLstmDataset(const std::filesystem::path& dir);

struct LstmSplits {
  LstmWindowSet train, val, test;
  int train_segments{0}, val_segments{0}, test_segments{0};
};

/// A dataset's shape from its configuration alone, as GenerateLstmDataset
/// makes it: round(segment_s / dt_s) steps per segment, and the whole
/// segments that fit in duration_h.
struct LstmDatasetShape {
  int steps_per_segment{0};  ///< steps of one segment [steps]
  int segments{0};           ///< whole segments in the dataset
};
LstmDatasetShape LstmShapeOf(const LstmDatasetConfig& config);

/// Why MakeLstmSplits would refuse a dataset of `shape` with these windows
/// ("" if it would not): the same rules, so that `hrsg lstm pipeline` can
/// refuse before it spends the dataset's simulation on them.
std::string LstmSplitProblem(const LstmDatasetShape& shape, int window, int stride, double train_fraction = 0.70,
                             double val_fraction = 0.15);

/// Splits by time - the first 70 % of the segments train, the next 15 %
/// validate, the rest test - and cuts windows of `window` steps every
/// `stride` steps inside each segment (no window crosses a segment, hence
/// none crosses a split); each window's target is its segment's gains.
/// @throws std::invalid_argument if a split would be empty or window/stride < 1.
/// `inputs` takes the first rows of the features: 4 are the paper's
/// (e, y, T_gt, u), 5 add the steam flow (the scheduling variable).
LstmSplits MakeLstmSplits(const LstmDataset& dataset, int window, int stride = 1, int inputs = kLstmDatasetFeatures,
                          double train_fraction = 0.70, double val_fraction = 0.15);

/// What SaveLstmDataset writes into its folder (`hrsg lstm dataset --out`,
/// `hrsg lstm pipeline --work`): features.csv and segments.csv.
const formats::OutputSpec& LstmDatasetOutputs();

}  // namespace hrsg::tuners
