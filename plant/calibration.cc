#include "plant/calibration.h"

#include "formats/json_rule.h"

#include <nlopt.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

#include "plant/model_file.h"
#include "plant/sensors.h"
#include "plant/truth_plant.h"

namespace hrsg::plant {
namespace {

constexpr int kParams = 6;
constexpr double kMaxSubstepS = 0.5;

std::string At(const CsvTable& t, std::size_t row, const std::string& column) {
  return t.path() + ":" + std::to_string(t.FileLine(row)) + ": column '" + column + "'";
}

void RequireVaries(const CsvTable& t, const std::vector<double>& v, const std::string& column, const char* why) {
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  if (*hi - *lo <= 1e-9 * std::max(1.0, std::abs(*hi)))
    throw std::runtime_error(t.path() + ": column '" + column + "' is constant (" + std::to_string(*lo) + ", lines " +
                             std::to_string(t.FileLine(0)) + ".." + std::to_string(t.FileLine(v.size() - 1)) +
                             "): " + why);
}

// Parameter vector <-> ReducedModelParams, scaled by the starting point.
struct Scaling {
  std::array<double, kParams> scale;
  explicit Scaling(const ReducedModelParams& p)
      : scale{p.k1_kg_s, 100.0, p.k2_per_kg, p.k3_per_kg, std::max(1.0, p.theta_evap_c),
              std::max(1.0, p.inlet_rate_mass_kg)} {}
  std::vector<double> ToX(const ReducedModelParams& p) const {
    const std::array<double, kParams> v{p.k1_kg_s, p.t_ref_c, p.k2_per_kg, p.k3_per_kg, p.theta_evap_c,
                                        p.inlet_rate_mass_kg};
    std::vector<double> x(kParams);
    for (int i = 0; i < kParams; ++i) x[i] = v[i] / scale[i];
    return x;
  }
  ReducedModelParams FromX(const std::vector<double>& x, ReducedModelParams base) const {
    base.k1_kg_s = x[0] * scale[0];
    base.t_ref_c = x[1] * scale[1];
    base.k2_per_kg = x[2] * scale[2];
    base.k3_per_kg = x[3] * scale[3];
    base.theta_evap_c = x[4] * scale[4];
    base.inlet_rate_mass_kg = x[5] * scale[5];
    return base;
  }
};

struct FitContext {
  const CalibrationRecord* rec;
  const CalibrationOptions* opt;
  const Scaling* sc;
  std::size_t n_fit;
  int evals;
  double best;
  std::vector<double> best_x;
};

// J / n_fit for the scaled parameter vector x (1e30 outside the valid range).
double FitCost(const std::vector<double>& x, const FitContext& c) {
  const ReducedModelParams p = c.sc->FromX(x, c.opt->initial);
  if (!p.Validate().empty()) return 1e30;
  const ReducedSimulation sim = SimulateReducedModel(p, *c.rec, c.opt->valve);
  double j = 0.0;
  for (std::size_t k = 0; k < c.n_fit; ++k) {
    const double ey = sim.x1_c[k] - c.rec->y_c[k];
    const double e2 = sim.x2_c[k] - c.rec->x2_c[k];
    j += ey * ey + c.opt->x2_weight * e2 * e2;
  }
  return std::isfinite(j) ? j / static_cast<double>(c.n_fit) : 1e30;
}

double FitObjective(const std::vector<double>& x, std::vector<double>& /*grad: derivative-free*/, void* data) {
  auto& c = *static_cast<FitContext*>(data);
  const double j = FitCost(x, c);
  ++c.evals;
  if (j < c.best) {
    c.best = j;
    c.best_x = x;
  }
  return j;
}

FitStats Stats(const ReducedSimulation& sim, const CalibrationRecord& r, std::size_t begin, std::size_t end) {
  FitStats s;
  s.rows = end - begin;
  if (end <= begin) return s;
  auto one = [&](const std::vector<double>& sim_v, const std::vector<double>& meas, double* r2, double* rmse) {
    double mean = 0.0;
    for (std::size_t k = begin; k < end; ++k) mean += meas[k];
    mean /= static_cast<double>(end - begin);
    double sse = 0.0, sst = 0.0;
    for (std::size_t k = begin; k < end; ++k) {
      sse += (sim_v[k] - meas[k]) * (sim_v[k] - meas[k]);
      sst += (meas[k] - mean) * (meas[k] - mean);
    }
    *r2 = sst > 0.0 ? 1.0 - sse / sst : 0.0;
    *rmse = std::sqrt(sse / static_cast<double>(end - begin));
  };
  one(sim.x1_c, r.y_c, &s.r2_y, &s.rmse_y_c);
  one(sim.x2_c, r.x2_c, &s.r2_x2, &s.rmse_x2_c);
  return s;
}

std::string ResultName(nlopt::result r) {
  const char* name = nlopt_result_to_string(static_cast<nlopt_result>(r));
  return std::string("NLOPT_") + (name ? name : "UNKNOWN");
}

nlohmann::json ParamsJson(const ReducedModelParams& p) {
  return {{"k1_kg_s", p.k1_kg_s},           {"t_ref_c", p.t_ref_c},
          {"k2_per_kg", p.k2_per_kg},       {"k3_per_kg", p.k3_per_kg},
          {"theta_evap_c", p.theta_evap_c}, {"inlet_rate_mass_kg", p.inlet_rate_mass_kg},
          {"t_spray_c", p.t_spray_c},       {"m1_kg", 1.0 / p.k2_per_kg},
          {"m2_kg", 1.0 / p.k3_per_kg}};
}

}  // namespace

CalibrationRecord ExtractCalibrationRecord(const CsvTable& table, const CalibrationColumns& c) {
  CalibrationRecord r;
  r.source = table.path();
  r.u_is_spray = !c.spray_kg_s.empty();
  const std::string& u_col = r.u_is_spray ? c.spray_kg_s : c.valve_cmd_kg_s;
  // Every role's column first, named with its role as replay and lstm predict name it.
  for (const auto& [role, name] : {std::pair{"t", &c.time_s}, std::pair{r.u_is_spray ? "spray" : "u", &u_col},
                                   std::pair{"tgt", &c.t_gt_c}, std::pair{"steam_flow", &c.steam_flow_kg_s},
                                   std::pair{"t_in", &c.t_in_c}, std::pair{"x2", &c.x2_c}, std::pair{"y", &c.y_c}})
    if (!table.Has(*name)) throw std::runtime_error(MissingColumnMessage(table.path(), role, *name));
  r.t_s = table.Numeric(c.time_s);
  r.u_kg_s = table.Numeric(u_col);
  r.t_gt_c = table.Numeric(c.t_gt_c);
  r.steam_kg_s = table.Numeric(c.steam_flow_kg_s);
  r.t_in_c = table.Numeric(c.t_in_c);
  r.x2_c = table.Numeric(c.x2_c);
  r.y_c = table.Numeric(c.y_c);
  const std::size_t n = r.t_s.size();
  if (n < kMinCalibrationRows)
    throw std::runtime_error(table.path() + ": too few rows (" + std::to_string(n) + ", need at least " +
                             std::to_string(kMinCalibrationRows) + ")");
  for (std::size_t k = 1; k < n; ++k)
    if (!(r.t_s[k] > r.t_s[k - 1]))
      throw std::runtime_error(At(table, k, c.time_s) + ": time " + std::to_string(r.t_s[k]) +
                               " is not after the previous row's " + std::to_string(r.t_s[k - 1]) +
                               " (time must increase strictly)");
  for (std::size_t k = 0; k < n; ++k) {
    if (!(r.steam_kg_s[k] > 0.0))
      throw std::runtime_error(At(table, k, c.steam_flow_kg_s) + ": steam flow " + std::to_string(r.steam_kg_s[k]) +
                               " (expected > 0 kg/s)");
    if (r.u_kg_s[k] < 0.0)
      throw std::runtime_error(At(table, k, u_col) + ": negative spray/valve flow " + std::to_string(r.u_kg_s[k]));
  }
  RequireVaries(table, r.u_kg_s, u_col, "the spray gain (theta_evap_c, k3_per_kg) cannot be identified");
  RequireVaries(table, r.t_gt_c, c.t_gt_c, "k1_kg_s and t_ref_c cannot be identified separately");
  return r;
}

std::string CalibrationOptions::Validate() const {
  std::ostringstream os;
  if (!std::isfinite(holdout_fraction) || holdout_fraction <= 0.0 || holdout_fraction >= 0.9)
    os << "holdout_fraction: " << holdout_fraction << " (expected 0 < f < 0.9)";
  else if (!std::isfinite(x2_weight) || x2_weight < 0.0 || x2_weight > 100.0)
    os << "x2_weight: " << x2_weight << " (expected 0..100)";
  else if (!(xtol_rel > 0.0) || !(ftol_rel >= 0.0))
    os << "xtol_rel: " << xtol_rel << ", ftol_rel: " << ftol_rel << " (expected > 0 and >= 0)";
  else if (max_evaluations < 10)
    os << "max_evaluations: " << max_evaluations << " (expected >= 10)";
  else if (auto e = initial.Validate(); !e.empty())
    os << "initial." << e;
  else if (auto v = valve.Validate(); !v.empty())
    os << "valve." << v;
  return os.str();
}

ReducedSimulation SimulateReducedModel(const ReducedModelParams& p, const CalibrationRecord& r,
                                       const ValveParams& valve) {
  const std::size_t n = r.t_s.size();
  ReducedSimulation sim;
  sim.x1_c.assign(n, std::numeric_limits<double>::quiet_NaN());
  sim.x2_c.assign(n, std::numeric_limits<double>::quiet_NaN());
  if (n == 0) return sim;
  const double w_a = p.k2_per_kg, w_b = p.k3_per_kg;
  double x1 = r.y_c[0], x2 = r.x2_c[0];
  double uv = r.u_is_spray ? 0.0 : ClampValveCommand(valve, r.u_kg_s[0], 0.0);
  sim.x1_c[0] = x1;
  sim.x2_c[0] = x2;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double dt = r.t_s[k + 1] - r.t_s[k];
    const int nsub = std::max(1, static_cast<int>(std::ceil(dt / kMaxSubstepS - 1e-9)));
    const double h = dt / nsub;
    const double u_cmd = r.u_is_spray ? 0.0 : ClampValveCommand(valve, r.u_kg_s[k], uv);
    const double d_tin = (r.t_in_c[k + 1] - r.t_in_c[k]) / dt;
    auto rhs = [&](double tau, double a1, double a2, double av, double* d1, double* d2, double* dv) {
      const double f = tau / dt;
      const double t_gt = r.t_gt_c[k] + f * (r.t_gt_c[k + 1] - r.t_gt_c[k]);
      const double m_s = r.steam_kg_s[k] + f * (r.steam_kg_s[k + 1] - r.steam_kg_s[k]);
      const double t_in = r.t_in_c[k] + f * d_tin * dt;
      const double s = r.u_is_spray ? r.u_kg_s[k] + f * (r.u_kg_s[k + 1] - r.u_kg_s[k]) : av;
      const double w = m_s + s;
      *d1 = w_a * (p.k1_kg_s * (t_gt - p.t_ref_c) + w * (a2 - a1));
      *d2 = w_b * (w * (t_in - a2) - s * (t_in - p.t_spray_c + p.theta_evap_c) + p.inlet_rate_mass_kg * d_tin);
      *dv = r.u_is_spray ? 0.0 : ValveRate(valve, av, u_cmd);
    };
    for (int j = 0; j < nsub; ++j) {
      const double tau = j * h;
      double k1a, k1b, k1v, k2a, k2b, k2v, k3a, k3b, k3v, k4a, k4b, k4v;
      rhs(tau, x1, x2, uv, &k1a, &k1b, &k1v);
      rhs(tau + 0.5 * h, x1 + 0.5 * h * k1a, x2 + 0.5 * h * k1b, uv + 0.5 * h * k1v, &k2a, &k2b, &k2v);
      rhs(tau + 0.5 * h, x1 + 0.5 * h * k2a, x2 + 0.5 * h * k2b, uv + 0.5 * h * k2v, &k3a, &k3b, &k3v);
      rhs(tau + h, x1 + h * k3a, x2 + h * k3b, uv + h * k3v, &k4a, &k4b, &k4v);
      x1 += h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a);
      x2 += h / 6.0 * (k1b + 2 * k2b + 2 * k3b + k4b);
      uv += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    sim.x1_c[k + 1] = x1;
    sim.x2_c[k + 1] = x2;
  }
  return sim;
}

CalibrationReport Calibrate(const CalibrationRecord& record, const CalibrationOptions& options) {
  if (auto e = options.Validate(); !e.empty()) throw std::invalid_argument("CalibrationOptions: " + e);
  const std::size_t n = record.t_s.size();
  if (n < kMinCalibrationRows) throw std::invalid_argument("Calibrate: record has too few rows");
  const std::size_t n_fit =
      std::clamp<std::size_t>(static_cast<std::size_t>(std::floor(n * (1.0 - options.holdout_fraction))), 2, n - 1);

  const Scaling scaling(options.initial);
  FitContext ctx{&record, &options, &scaling, n_fit, 0, std::numeric_limits<double>::infinity(), {}};

  std::vector<double> x = scaling.ToX(options.initial);
  const std::vector<double> lower{0.2, 0.0, 0.2, 0.2, 0.0, 0.0};
  const std::vector<double> upper{5.0, 7.0, 5.0, 5.0, 3.0, 20.0};
  for (int i = 0; i < kParams; ++i) x[i] = std::clamp(x[i], lower[i], upper[i]);

  CalibrationReport rep;
  rep.source = record.source;
  rep.initial = options.initial;
  rep.cost_initial = FitCost(x, ctx);

  nlopt::opt opt(nlopt::LN_BOBYQA, kParams);
  opt.set_lower_bounds(lower);
  opt.set_upper_bounds(upper);
  opt.set_min_objective(FitObjective, &ctx);
  opt.set_xtol_rel(options.xtol_rel);
  opt.set_ftol_rel(options.ftol_rel);
  opt.set_maxeval(options.max_evaluations);
  opt.set_initial_step(std::vector<double>{0.05, 0.05, 0.05, 0.05, 0.05, 0.05});
  double minf = 0.0;
  try {
    rep.termination = ResultName(opt.optimize(x, minf));
  } catch (const nlopt::roundoff_limited&) {
    rep.termination = "NLOPT_ROUNDOFF_LIMITED";
  } catch (const nlopt::forced_stop&) {
    rep.termination = "NLOPT_FORCED_STOP";
  } catch (const std::exception& e) {
    rep.termination = std::string("NLOPT_FAILURE: ") + e.what();
  }
  if (!ctx.best_x.empty()) x = ctx.best_x;
  rep.fitted = scaling.FromX(x, options.initial);
  rep.cost_final = ctx.best;
  rep.evaluations = ctx.evals;
  const ReducedSimulation sim = SimulateReducedModel(rep.fitted, record, options.valve);
  rep.fit = Stats(sim, record, 0, n_fit);
  rep.holdout = Stats(sim, record, n_fit, n);
  rep.holdout_start_s = record.t_s[n_fit];
  return rep;
}


std::string CalibrationReportJson(const CalibrationReport& r) {
  nlohmann::json j;
  j["source"] = r.source;
  j["algorithm"] = r.algorithm;
  j["termination"] = r.termination;
  j["evaluations"] = r.evaluations;
  j["objective"] = "mean over fit rows of (y_sim - y)^2 + x2_weight (x2_sim - x2)^2, free-running simulation";
  j["cost_initial"] = r.cost_initial;
  j["cost_final"] = r.cost_final;
  j["holdout_start_s"] = r.holdout_start_s;
  j["holdout_rows"] = r.holdout.rows;
  j["fit_rows"] = r.fit.rows;
  j["holdout_r2_y"] = r.holdout.r2_y;
  j["holdout_rmse_y_c"] = r.holdout.rmse_y_c;
  j["holdout_r2_x2"] = r.holdout.r2_x2;
  j["holdout_rmse_x2_c"] = r.holdout.rmse_x2_c;
  j["fit_r2_y"] = r.fit.r2_y;
  j["fit_rmse_y_c"] = r.fit.rmse_y_c;
  j["fit_r2_x2"] = r.fit.r2_x2;
  j["fit_rmse_x2_c"] = r.fit.rmse_x2_c;
  j["fitted_parameters"] = ParamsJson(r.fitted);
  j["initial_parameters"] = ParamsJson(r.initial);
  return formats::DumpJson(j, 2) + "\n";
}

CalibrationReport RunCalibration(const CalibrationRequest& req) {
  const CsvTable table = CsvTable::Read(req.data_csv);
  const CalibrationRecord record = ExtractCalibrationRecord(table, req.columns);
  const CalibrationReport rep = Calibrate(record, req.options);
  std::error_code ec;
  std::filesystem::create_directories(req.out_dir, ec);
  if (ec) throw std::runtime_error(req.out_dir + ": cannot create directory: " + ec.message());
  const std::string json_path = req.out_dir + "/calibration.json";
  std::ofstream js(json_path);
  if (!js) throw std::runtime_error(json_path + ": cannot write file");
  js << CalibrationReportJson(rep);
  if (!js) throw std::runtime_error(json_path + ": write failed");
  std::ostringstream comment;
  comment << "Reduced-model parameters fitted by `hrsg calibrate` (NLopt " << rep.algorithm << ", " << rep.termination
          << ")\nto " << rep.source << "; held-out R^2 y " << rep.holdout.r2_y << ", RMSE y " << rep.holdout.rmse_y_c
          << " degC, R^2 x2 " << rep.holdout.r2_x2 << ", RMSE x2 " << rep.holdout.rmse_x2_c << " degC.";
  WriteReducedModelParams(req.out_dir + "/model.toml", rep.fitted, comment.str());
  return rep;
}

std::vector<std::string> CalibrationFitWarnings(const CalibrationReport& r) {
  std::vector<std::string> out;
  auto check = [&](const char* what, double r2) {
    if (r2 >= kMinHoldoutR2) return;
    std::ostringstream m;
    m << "poor fit: held-out R^2 of " << what << " is " << r2 << ", below " << kMinHoldoutR2
      << " (the shipped fit reaches 0.98): the record may hold a leak, a sensor fault or too little excitation; "
         "do not use this model.toml without checking the record";
    out.push_back(m.str());
  };
  check("y", r.holdout.r2_y);
  check("x2", r.holdout.r2_x2);
  return out;
}

void WriteTruthExperimentCsv(const std::string& path, const TruthExperimentOptions& o) {
  // Piecewise-linear signals [time_s, value], held after the last breakpoint.
  using Pwl = std::vector<std::array<double, 2>>;
  auto eval = [](const Pwl& s, double t) {
    if (t <= s.front()[0]) return s.front()[1];
    for (std::size_t i = 1; i < s.size(); ++i)
      if (t <= s[i][0]) return s[i - 1][1] + (t - s[i - 1][0]) / (s[i][0] - s[i - 1][0]) * (s[i][1] - s[i - 1][1]);
    return s.back()[1];
  };
  const double d = o.duration_s;
  const Pwl setpoint{{0, 515}, {0.12 * d, 515}, {0.12 * d + 1, 508}, {0.3 * d, 508}, {0.3 * d + 1, 520},
                     {0.5 * d, 520}, {0.5 * d + 1, 512}, {0.76 * d, 512}, {0.76 * d + 1, 522}, {0.9 * d, 522},
                     {0.9 * d + 1, 515}};
  const Pwl exhaust{{0, 530}, {0.06 * d, 530}, {0.08 * d, 560}, {0.35 * d, 560}, {0.38 * d, 545},
                    {0.6 * d, 545}, {0.63 * d, 575}, {0.8 * d, 575}, {0.84 * d, 535}};
  const Pwl steam{{0, 65}, {0.2 * d, 65}, {0.22 * d, 58}, {0.45 * d, 58}, {0.47 * d, 72},
                  {0.68 * d, 72}, {0.7 * d, 65}, {0.86 * d, 65}, {0.88 * d, 60}};

  TruthPlant plant;
  ExogenousInputs in;
  in.t_gt_c = eval(exhaust, 0.0);
  in.steam_flow_kg_s = eval(steam, 0.0);
  const double u_ss = plant.InitializeSteady(0.0, in, eval(setpoint, 0.0));
  SensorParams sp;
  sp.temperature_noise_sd_c = o.temperature_noise_sd_c;
  SensorSuite sensors(sp, o.seed);
  sensors.Initialize(plant.Outputs());
  std::mt19937_64 rng(o.seed ^ 0x9e3779b97f4a7c15ULL);
  std::uniform_real_distribution<double> level(-1.0, 1.0), hold(60.0, 240.0);

  // PI on the measured outlet, reverse-acting (spray up when y is above r);
  // SIMC-like tuning for K = -13 K/(kg/s), tau = 90 s, delay = 25 s.
  const double kp = 0.12, ki = 0.12 / 90.0;
  double integral = u_ss / ki, dither = 0.0, next_dither_s = 0.0;
  const auto n = static_cast<std::size_t>(d) + 1;
  std::vector<std::vector<double>> cols(10, std::vector<double>(n));
  const ValveParams& vp = plant.valve();
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k);
    const PlantOutputs truth = plant.Outputs();
    const Measurements m = k == 0 ? sensors.Sample(truth, 1e-9) : sensors.Sample(truth, 1.0);
    const double r = eval(setpoint, t);
    const double e = m.y_c - r;
    if (t >= next_dither_s) {
      dither = o.dither_kg_s * level(rng);
      next_dither_s = t + hold(rng);
    }
    const double u_unclamped = kp * e + ki * integral + dither;
    const double u = std::clamp(u_unclamped, vp.u_min_kg_s, vp.u_max_kg_s);
    if (u == u_unclamped || (u_unclamped > vp.u_max_kg_s && e < 0) || (u_unclamped < vp.u_min_kg_s && e > 0))
      integral += e;  // conditional integration (anti-windup), dt = 1 s
    const std::array<double, 10> row{t,   u,          m.y_c,          m.x2_c,     m.t_in_c, m.t_gt_c, m.steam_flow_kg_s,
                                     truth.y_c, truth.x2_c, truth.spray_kg_s};
    for (std::size_t c = 0; c < row.size(); ++c) cols[c][k] = row[c];
    in.t_gt_c = eval(exhaust, t);
    in.steam_flow_kg_s = eval(steam, t);
    const IntegratorStatus s = plant.Advance(u, in, 1.0);
    if (!s.ok()) throw std::runtime_error("WriteTruthExperimentCsv: truth plant failed at t = " + std::to_string(t) +
                                          " s: " + s.message);
  }
  CsvTable::WriteNumeric(path,
                         {"t_s", "u_cmd_kg_s", "y_meas_c", "x2_meas_c", "t_in_meas_c", "tgt_meas_c",
                          "steam_flow_meas_kg_s", "y_c", "x2_c", "spray_kg_s"},
                         cols);
}

const formats::OutputSpec& CalibrationOutputs() {
  static const formats::OutputSpec spec{.command = "calibrate", .names = {"calibration.json", "model.toml"}};
  return spec;
}

}  // namespace hrsg::plant
