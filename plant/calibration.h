#pragma once
/// @file Calibration of the reduced model (plant/reduced_model.h) to recorded
/// data by simulation-error minimisation with NLopt.
///
/// The record gives, per sample k: time t_k, valve command u_k, exhaust
/// temperature T_gt, steam flow m_s, desuperheater inlet T_in, outlet x2 and
/// final outlet y. The reduced model's two states are simulated over the whole
/// record from the measured x1(0) = y_0, x2(0) = x2_0, driven by the recorded
/// inputs: the valve command held over each sample interval through the valve
/// actuator (plant/valve.h), T_gt, m_s and T_in linear between samples, and
/// dT_in/dt the slope of that interpolant (so the M_in dT_in/dt term integrates
/// exactly). Integration: classical RK4 with sub-steps of at most 0.5 s.
///
///   J(theta) = sum_{k in fit} (y_sim - y)^2 + x2_weight (x2_sim - x2)^2,
///   theta = (k1, t_ref, k2, k3, theta_evap, inlet_rate_mass)
///
/// minimised with NLopt LN_BOBYQA (derivative-free, bound-constrained) over the
/// first (1 - holdout_fraction) of the record; fit statistics are reported on
/// the fit part and on the held-out tail of the same free-running simulation.
/// The leak is not a parameter: records must be fault-free (a leak would be
/// absorbed into theta_evap and k1).

#include <cstdint>
#include <string>
#include <vector>

#include "formats/output_folder.h"

#include "plant/csv_table.h"
#include "plant/reduced_model.h"
#include "plant/valve.h"

namespace hrsg::plant {

/// Column names of the record; defaults are those of a run's timeseries.csv.
struct CalibrationColumns {
  std::string time_s{"t_s"};
  std::string valve_cmd_kg_s{"u_cmd_kg_s"};
  std::string t_gt_c{"tgt_meas_c"};
  std::string steam_flow_kg_s{"steam_flow_meas_kg_s"};
  std::string t_in_c{"t_in_meas_c"};
  std::string x2_c{"x2_meas_c"};
  std::string y_c{"y_meas_c"};
  /// Optional measured total spray [kg/s]: if set, it drives the model directly
  /// (no valve actuator) instead of the valve command.
  std::string spray_kg_s{};
};

/// A validated record (arrays of equal length, time strictly increasing).
struct CalibrationRecord {
  std::string source;  ///< file name, for messages and reports
  std::vector<double> t_s, u_kg_s, t_gt_c, steam_kg_s, t_in_c, x2_c, y_c;
  bool u_is_spray{false};  ///< true: u is the total spray; false: the valve command
};

/// Minimum number of rows of a record.
inline constexpr std::size_t kMinCalibrationRows = 100;

/// Extracts and checks the record.
/// @throws std::runtime_error naming the file, the column and the line for a
///   missing column, an empty/non-numeric/NaN cell, non-increasing time, fewer
///   than kMinCalibrationRows rows, or a constant valve command or exhaust
///   temperature (neither the spray gain nor k1 and t_ref could be identified).
CalibrationRecord ExtractCalibrationRecord(const CsvTable& table, const CalibrationColumns& columns = {});

struct CalibrationOptions {
  /// Fraction of the record (by rows, at the end) held out for the report, (0, 0.9).
  double holdout_fraction{0.3};
  /// Weight of the x2 error against the y error in J [-]: 0.03. The reduced model
  /// passes x2 to y with unit gain where a real final stage passes (1 - eps);
  /// weighting y lets the fit trade some x2 accuracy for the controlled output.
  double x2_weight{0.03};
  /// Starting point (and scale) of the search; the bounds are [1/5, 5] x the
  /// start for k1, k2, k3, [0, 20] x for inlet_rate_mass, [0, 3] x for theta_evap, and
  /// 0..700 degC for t_ref.
  ReducedModelParams initial{};
  /// Valve actuator used to turn the command into spray (ignored if u_is_spray).
  ValveParams valve{};
  /// Stopping rule: relative tolerance on the (scaled) parameters, on J, and a
  /// cap on evaluations.
  double xtol_rel{1e-8};
  double ftol_rel{1e-11};
  int max_evaluations{6000};
  std::string Validate() const;  ///< empty if valid, else "field: value (expected ...)"
};

/// R^2 and RMSE of a simulated against a measured signal on a row range.
struct FitStats {
  double r2_y{0.0};
  double rmse_y_c{0.0};
  double r2_x2{0.0};
  double rmse_x2_c{0.0};
  std::size_t rows{0};
};

struct CalibrationReport {
  std::string source;
  ReducedModelParams initial;
  ReducedModelParams fitted;
  FitStats fit;      ///< on the fitted part
  FitStats holdout;  ///< on the held-out tail
  double holdout_start_s{0.0};
  double cost_initial{0.0};
  double cost_final{0.0};
  int evaluations{0};
  std::string algorithm{"LN_BOBYQA"};
  std::string termination;  ///< NLopt result name, e.g. "NLOPT_XTOL_REACHED"
};

/// Free-running simulation of the reduced model over the whole record.
struct ReducedSimulation {
  std::vector<double> x1_c, x2_c;
};
ReducedSimulation SimulateReducedModel(const ReducedModelParams& params, const CalibrationRecord& record,
                                       const ValveParams& valve = {});

/// Fits the record. @throws std::invalid_argument if options are invalid.
CalibrationReport Calibrate(const CalibrationRecord& record, const CalibrationOptions& options = {});

/// Everything `hrsg calibrate` does: read DATA.csv, fit, write
/// DIR/calibration.json and DIR/model.toml.
struct CalibrationRequest {
  std::string data_csv;
  std::string out_dir;
  CalibrationColumns columns{};
  CalibrationOptions options{};
};
/// @throws std::runtime_error (bad data, unwritable output) with the file named.
CalibrationReport RunCalibration(const CalibrationRequest& request);

/// Held-out R^2 of y and of x2 below which `hrsg calibrate` warns (and
/// --strict fails): 0.9. The shipped fit of the truth experiment reaches
/// 0.986 (y) and 0.984 (x2) on its held-out tail (docs/truth-plant.md); at
/// 0.9 the model's free-running error already holds a tenth of the signal's
/// variance, about seven times the shipped fit's, a mismatch the leak
/// estimator's residual would carry as a bias. A leak, a sensor fault or a
/// record without excitation gives far less (a record with a leak: -600).
inline constexpr double kMinHoldoutR2 = 0.9;

/// The warnings of a fit (empty: none): a held-out R^2 of y or x2 below
/// kMinHoldoutR2, each naming the value, the threshold and the likely causes.
std::vector<std::string> CalibrationFitWarnings(const CalibrationReport& report);

/// The JSON document of DIR/calibration.json.
std::string CalibrationReportJson(const CalibrationReport& report);

/// A fault-free excitation experiment on the truth plant: a PI loop on the
/// measured outlet (sensors of plant/sensors.h, seeded noise) with exhaust
/// ramps (load), setpoint steps, steam-flow ramps and a small seeded
/// pseudo-random dither on the valve command, written as CSV with the default
/// CalibrationColumns names (plus true values y_c, x2_c, spray_kg_s).
struct TruthExperimentOptions {
  std::uint64_t seed{7};
  double duration_s{14400.0};  ///< 4 h: moves in both the fit part and the held-out tail
  double temperature_noise_sd_c{0.05};
  double dither_kg_s{0.08};  ///< amplitude of the valve dither [kg/s]
};
/// @throws std::runtime_error if the truth plant fails or the file cannot be written.
void WriteTruthExperimentCsv(const std::string& path, const TruthExperimentOptions& options = {});

/// What `hrsg calibrate` writes into --out (RunCalibration): calibration.json
/// and model.toml. The data file --write-truth-experiment writes is the
/// input, named by the user, and never removed.
const formats::OutputSpec& CalibrationOutputs();

}  // namespace hrsg::plant
