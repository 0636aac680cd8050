// hrsg calibrate: fit the reduced model to a recorded CSV (a historian export
// or a run's own timeseries.csv) and write DIR/calibration.json and DIR/model.toml.
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/column_option.h"
#include "apps/commands.h"
#include "apps/out_folder.h"
#include "estimators/leak_estimator.h"
#include "plant/calibration.h"
#include "scenarios/scenario.h"

namespace hrsg::apps {
namespace {

/// The project's leak estimator run over the record as `hrsg replay` would
/// (its shipped truth calibration, estimators::LeakEstimatorConfigFor), and
/// why it would warn: "" if it raises no alarm. Not with the model just
/// fitted: a fit to a leaking record takes part of the leak's spray for
/// the model's, and would hide the leak it should reveal. A record whose u
/// is the measured total spray (--col-spray) already holds any leak in u,
/// so the balance cannot show one: not checked.
std::string LeakAlarmIn(const plant::CalibrationRequest& req) {
  const plant::CalibrationRecord rec =
      plant::ExtractCalibrationRecord(plant::CsvTable::Read(req.data_csv), req.columns);
  if (rec.u_is_spray) return {};
  estimators::LeakEstimatorConfig cfg = estimators::LeakEstimatorConfigFor("truth");
  cfg.residual.dt_s = (rec.t_s.back() - rec.t_s.front()) / static_cast<double>(rec.t_s.size() - 1);
  estimators::LeakEstimator est(cfg);
  long alarms = 0;
  double first_s = 0.0;
  for (size_t i = 0; i < rec.t_s.size(); ++i) {
    estimators::LeakEstimatorInput in;
    in.t_s = rec.t_s[i];
    in.dt_s = i > 0 ? rec.t_s[i] - rec.t_s[i - 1] : cfg.residual.dt_s;
    in.x2_c = rec.x2_c[i];
    in.t_in_c = rec.t_in_c[i];
    in.steam_flow_kg_s = rec.steam_kg_s[i];
    in.u_applied_kg_s = rec.u_kg_s[i > 0 ? i - 1 : 0];  // a row's command acts over the next step
    if (est.Update(in).event == estimators::AlarmEvent::kRaised && alarms++ == 0) first_s = rec.t_s[i];
  }
  if (alarms == 0) return {};
  char m[320];
  std::snprintf(m, sizeof m,
                "leak in the record: the leak estimator (as hrsg replay runs it) raises %ld alarm%s, the first at "
                "t = %.0f s; a fit to a leaking record takes the leak's spray for the model's",
                alarms, alarms == 1 ? "" : "s", first_s);
  return m;
}

}  // namespace

void RegisterCalibrate(CLI::App& app) {
  auto* cmd = app.add_subcommand("calibrate",
                                 "Fit the reduced model's parameters (NLopt LN_BOBYQA, simulation error) to a "
                                 "recorded CSV; report the fit on a held-out tail");
  struct Opts {
    plant::CalibrationRequest req;
    bool write_truth{false};
    bool force{false};
    bool strict{false};
    plant::TruthExperimentOptions truth;
    std::vector<std::string> columns;  // --column ROLE=NAME
  };
  SetExample(cmd, "hrsg calibrate /tmp/truth_experiment.csv --write-truth-experiment --out out/cal");
  auto o = std::make_shared<Opts>();
  auto& c = o->req.columns;
  cmd->add_option("data", o->req.data_csv, "Recorded data (CSV with a header row)")->required();
  cmd->add_option("--out", o->req.out_dir, "Output folder for calibration.json and model.toml")->required();
  cmd->add_option("--holdout-fraction", o->req.options.holdout_fraction, "Fraction of rows held out at the end")
      ->check(Number(0.0, 0.9, "-", Ends::kOpen))
      ->capture_default_str();
  cmd->add_option("--x2-weight", o->req.options.x2_weight, "Weight of the x2 error against the y error")
      ->check(Number(0.0, 100.0, "-"))
      ->capture_default_str();
  // The library takes any cap from 10 on; 1e6 evaluations of a free-running
  // simulation over the record are hours, BOBYQA converges in a few thousand.
  cmd->add_option("--max-evaluations", o->req.options.max_evaluations, "NLopt evaluation cap")
      ->check(WholeNumber(10, 1000000))
      ->capture_default_str();
  // The roles of --column, with their default columns; --col-* are the older
  // per-role spellings, kept as aliases (a --column item wins over them).
  const plant::CalibrationColumns d;
  const std::map<std::string, std::string> roles{{"t", d.time_s},     {"u", d.valve_cmd_kg_s}, {"spray", d.spray_kg_s},
                                                 {"tgt", d.t_gt_c},    {"steam_flow", d.steam_flow_kg_s},
                                                 {"t_in", d.t_in_c},   {"x2", d.x2_c},          {"y", d.y_c}};
  AddColumnOption(cmd, o->columns, roles);
  cmd->add_option("--col-time", c.time_s, "Column: time [s]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--col-valve", c.valve_cmd_kg_s, "Column: valve command [kg/s]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--col-spray", c.spray_kg_s, "Column: measured total spray [kg/s] (replaces the valve command)")
      ->transform(Trimmed());
  cmd->add_option("--col-tgt", c.t_gt_c, "Column: exhaust temperature [C]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--col-steam", c.steam_flow_kg_s, "Column: steam flow [kg/s]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--col-tin", c.t_in_c, "Column: desuperheater inlet temperature [C]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--col-x2", c.x2_c, "Column: desuperheater outlet temperature [C]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--col-y", c.y_c, "Column: final outlet temperature [C]")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_flag("--write-truth-experiment", o->write_truth,
                "First write DATA from the built-in fault-free truth-plant experiment (PI loop with load, setpoint "
                "and steam-flow moves), then calibrate on it");
  cmd->add_option("--seed", o->truth.seed, "Seed of the truth experiment")
      ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
      ->capture_default_str();
  // The library checks no duration: from 10 min (the moves are placed at
  // fractions of it, and the plant settles in minutes) to a week of 1-s rows.
  cmd->add_option("--duration-s", o->truth.duration_s, "Duration of the truth experiment [s]")
      ->check(Number(600.0, 604800.0, "s"))
      ->capture_default_str();
  cmd->add_flag("--force", o->force, ForceHelp("calibrate"));
  cmd->add_flag("--strict", o->strict,
                "Exit with status 1 after a warning (held-out R^2 of y or x2 below 0.9, or a leak alarm in the "
                "record); the outputs are still written, for the diagnosis");
  cmd->callback([o, roles] {
    auto& cols = o->req.columns;
    for (const auto& [role, name] : ParseColumnOption(o->columns, roles, "calibrate")) {
      std::string* field = role == "t"            ? &cols.time_s
                           : role == "u"          ? &cols.valve_cmd_kg_s
                           : role == "spray"      ? &cols.spray_kg_s
                           : role == "tgt"        ? &cols.t_gt_c
                           : role == "steam_flow" ? &cols.steam_flow_kg_s
                           : role == "t_in"       ? &cols.t_in_c
                           : role == "x2"         ? &cols.x2_c
                                                  : &cols.y_c;
      *field = name;
    }
    // The data file is an input (--write-truth-experiment writes it first):
    // never foreign, never removed, even inside --out.
    PrepareOutFolder(o->req.out_dir, plant::CalibrationOutputs(), o->force, {o->req.data_csv});
    if (o->write_truth) plant::WriteTruthExperimentCsv(o->req.data_csv, o->truth);
    const plant::CalibrationReport r = plant::RunCalibration(o->req);
    std::printf("calibrate: %s (%d evaluations, %s)\n", r.algorithm.c_str(), r.evaluations, r.termination.c_str());
    std::printf("  held-out from t = %.0f s: R^2 y %.4f, RMSE y %.3f C; R^2 x2 %.4f, RMSE x2 %.3f C\n",
                r.holdout_start_s, r.holdout.r2_y, r.holdout.rmse_y_c, r.holdout.r2_x2, r.holdout.rmse_x2_c);
    std::printf("  k1 %.6g kg/s, t_ref %.6g C, M1 %.6g kg, M2 %.6g kg, theta_evap %.6g C, M_in %.6g kg\n",
                r.fitted.k1_kg_s, r.fitted.t_ref_c, 1.0 / r.fitted.k2_per_kg, 1.0 / r.fitted.k3_per_kg,
                r.fitted.theta_evap_c, r.fitted.inlet_rate_mass_kg);
    std::printf("  wrote %s/calibration.json and %s/model.toml\n", o->req.out_dir.c_str(), o->req.out_dir.c_str());
    std::fflush(stdout);
    std::vector<std::string> warnings = plant::CalibrationFitWarnings(r);
    if (const std::string leak = LeakAlarmIn(o->req); !leak.empty()) warnings.push_back(leak);
    for (const auto& w : warnings) std::fprintf(stderr, "hrsg: warning: calibrate: %s\n", w.c_str());
    if (o->strict && !warnings.empty())
      throw std::runtime_error("calibrate --strict: " + std::to_string(warnings.size()) + " warning" +
                               (warnings.size() == 1 ? "" : "s") + " (above); the outputs are written");
  });
}

}  // namespace hrsg::apps
