#include "studies/pi_tuning.h"

#include <nlopt.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "formats/text.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"
#include "supervisor/supervisor.h"
#include "tuners/baseline_pi.h"
#include "tuners/loop_stability.h"
#include "tuners/tuner.h"

namespace hrsg::studies {
namespace {

/// Shortest text that reads back to the same double (fixed or scientific,
/// whichever is shorter).
std::string Num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, res.ptr);
  // TOML floats need a dot or an exponent ("1" would be an integer).
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string ResultName(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "SUCCESS";
    case nlopt::STOPVAL_REACHED: return "STOPVAL_REACHED";
    case nlopt::FTOL_REACHED: return "FTOL_REACHED";
    case nlopt::XTOL_REACHED: return "XTOL_REACHED";
    case nlopt::MAXEVAL_REACHED: return "MAXEVAL_REACHED";
    case nlopt::MAXTIME_REACHED: return "MAXTIME_REACHED";
    case nlopt::FAILURE: return "FAILURE";
    case nlopt::INVALID_ARGS: return "INVALID_ARGS";
    case nlopt::OUT_OF_MEMORY: return "OUT_OF_MEMORY";
    case nlopt::ROUNDOFF_LIMITED: return "ROUNDOFF_LIMITED";
    case nlopt::FORCED_STOP: return "FORCED_STOP";
    default: return "RESULT_" + std::to_string(static_cast<int>(r));
  }
}


double Distance(const tuners::Gains& a, const tuners::Gains& b, const tuners::GainEnvelope& env) {
  const std::vector<double> xa = ScaledFromGains(a, env), xb = ScaledFromGains(b, env);
  double d = 0.0;
  for (size_t i = 0; i < xa.size(); ++i) d = std::max(d, std::abs(xa[i] - xb[i]));
  return d;
}

}  // namespace

std::string PiObjective::Definition() const {
  std::ostringstream os;
  os << "J = sum_s IAE_s + w_u * sum_s T_s * CEV_s + w_mo * sum_s max(0, MO_s - " << Num(overshoot_free_c)
     << " degC)^2 + w_gm * sum_p max(0, " << Num(margin_required)
     << " - GM_p)^2; IAE_s [degC s], CEV_s [(kg/s)^2] and MO_s [degC] on scenario s's [kpi] window of "
        "T_s = duration_s - from_s [s]; GM_p the gain margin of the supervisor's stability check at the "
        "plant's steady state on 515 degC at steam flow x exhaust temperature p in {";
  for (size_t i = 0; i < margin_steam_flows_kg_s.size(); ++i) os << (i ? ", " : "") << Num(margin_steam_flows_kg_s[i]);
  os << "} kg/s x {";
  for (size_t i = 0; i < margin_exhaust_temps_c.size(); ++i) os << (i ? ", " : "") << Num(margin_exhaust_temps_c[i]);
  os << "} degC; w_u = " << Num(effort_weight) << " degC per (kg/s)^2, w_mo = " << Num(overshoot_weight)
     << " degC s per degC^2, w_gm = " << Num(margin_weight) << " degC s";
  return os.str();
}

std::string PiObjective::Validate() const {
  auto ok = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!ok(effort_weight)) return "effort_weight must be finite and >= 0";
  if (!ok(overshoot_weight)) return "overshoot_weight must be finite and >= 0";
  if (!ok(overshoot_free_c)) return "overshoot_free_c must be finite and >= 0";
  if (!ok(margin_weight)) return "margin_weight must be finite and >= 0";
  if (!(std::isfinite(margin_required) && margin_required >= 1.0 && margin_required <= 100.0))
    return "margin_required must be in [1, 100]";
  if (margin_weight > 0.0 && (margin_steam_flows_kg_s.empty() || margin_exhaust_temps_c.empty()))
    return "the margin term needs at least one steam flow and one exhaust temperature";
  for (double v : margin_steam_flows_kg_s)
    if (!(std::isfinite(v) && v >= 5.0 && v <= 150.0)) return "margin steam flows must be in [5, 150] kg/s";
  for (double v : margin_exhaust_temps_c)
    if (!(std::isfinite(v) && v >= 300.0 && v <= 700.0)) return "margin exhaust temperatures must be in [300, 700] C";
  return {};
}

std::vector<PiMarginPoint> PiMargins(const tuners::Gains& gains, const PiTuningConfig& config) {
  const PiObjective& obj = config.objective;
  const supervisor::SupervisorConfig sup;  // the stability check's lags as shipped (valve 3 s, thermocouple 5 s, transport)
  tuners::LoopAnalyzer analyzer(supervisor::ModelFor(config.plant, config.source_dir), sup.stability_lags);
  std::vector<PiMarginPoint> out;
  for (const double ms : obj.margin_steam_flows_kg_s) {
    for (const double tgt : obj.margin_exhaust_temps_c) {
      const std::unique_ptr<plant::Plant> p = supervisor::MakePlant(config.plant, {});
      plant::ExogenousInputs in;
      in.steam_flow_kg_s = ms;
      in.t_gt_c = tgt;
      const double u = p->InitializeSteady(0.0, in, 515.0);
      const plant::PlantOutputs o = p->Outputs();
      std::ostringstream where;
      where << "tune-pi: margin point " << ms << " kg/s, " << tgt << " C";
      if (!(std::abs(o.y_c - 515.0) < 0.01) || !(u > p->valve().u_min_kg_s && u < p->valve().u_max_kg_s))
        throw std::runtime_error(where.str() + ": the valve cannot hold 515 C there (u = " + Num(u) + " kg/s)");
      if (!analyzer.SetOperatingPoint({o.y_c, o.x2_c, o.t_in_c, o.t_gt_c, o.steam_flow_kg_s, u + o.leak_kg_s}, 1.0))
        throw std::runtime_error(where.str() + ": cannot linearise there");
      PiMarginPoint m;
      m.steam_flow_kg_s = ms;
      m.exhaust_c = tgt;
      // Bisection to 1e-9: the term must not be a staircase for BOBYQA.
      m.gain_margin = analyzer.GainMargin(gains, 1e-9);
      const double short_by = std::max(0.0, obj.margin_required - m.gain_margin);
      m.penalty_c_s = obj.margin_weight * short_by * short_by;
      out.push_back(m);
    }
  }
  return out;
}

std::string PiTuningConfig::Validate() const {
  if (auto e = bounds.Validate(); !e.empty()) return "bounds: " + e;
  if (!(bounds.kp_max > bounds.kp_min && bounds.ki_max > bounds.ki_min && bounds.kff_max > bounds.kff_min))
    return "bounds: every gain's range must have a positive width";
  if (auto e = objective.Validate(); !e.empty()) return "objective: " + e;
  if (!(std::isfinite(xtol_rel) && xtol_rel > 0.0)) return "xtol_rel must be > 0";
  if (!(std::isfinite(xtol_abs) && xtol_abs >= 0.0)) return "xtol_abs must be >= 0";
  if (!(std::isfinite(initial_step) && initial_step > 0.0 && initial_step <= 0.5))
    return "initial_step must be in (0, 0.5]";
  if (max_evaluations < 5) return "max_evaluations must be at least 5 (BOBYQA's 2n+1 interpolation points and one step)";
  if (threads < 1) return "threads must be at least 1";
  for (const auto& s : starts)
    if (!bounds.Contains(s)) return "start outside the bounds: " + bounds.Violation(s);
  return {};
}

std::vector<tuners::Gains> DefaultPiTuningStarts(const tuners::GainEnvelope& bounds) {
  return {tuners::BaselinePiGains(), GainsFromScaled({0.5, 0.5, 0.5}, bounds)};
}

tuners::Gains GainsFromScaled(const std::vector<double>& x, const tuners::GainEnvelope& b) {
  auto map = [](double xi, double lo, double hi) { return std::clamp(lo + xi * (hi - lo), lo, hi); };
  return {map(x.at(0), b.kp_min, b.kp_max), map(x.at(1), b.ki_min, b.ki_max), map(x.at(2), b.kff_min, b.kff_max)};
}

std::vector<double> ScaledFromGains(const tuners::Gains& g, const tuners::GainEnvelope& b) {
  auto map = [](double v, double lo, double hi) { return std::clamp((v - lo) / (hi - lo), 0.0, 1.0); };
  return {map(g.kp, b.kp_min, b.kp_max), map(g.ki, b.ki_min, b.ki_max), map(g.kff, b.kff_min, b.kff_max)};
}

PiEvaluation EvaluatePiGains(const std::vector<scenarios::Scenario>& training, const tuners::Gains& gains,
                             const PiTuningConfig& config) {
  PiEvaluation ev;
  ev.gains = gains;
  const int n = static_cast<int>(training.size());
  ev.scenarios.resize(training.size());
  std::vector<std::exception_ptr> errors(training.size());
  const int threads = std::max(1, std::min(config.threads, n));
#pragma omp parallel for num_threads(threads) schedule(static, 1)
  for (int i = 0; i < n; ++i) {
    try {
      const scenarios::Scenario& sc = training[static_cast<size_t>(i)];
      supervisor::RunOptions o;
      o.policy = "fixed:pi";
      o.plant = config.plant;
      o.source_dir = config.source_dir;
      // The candidate is the only tuner, named "pi" (index 0, the one
      // fixed:pi drives): under a fixed policy the shadow tuners never touch
      // the valve, so dropping them leaves the loop as fixed:pi_tuned makes it.
      o.wrap_tuners = [&](std::vector<supervisor::TunerEntry>& set) {
        set.clear();
        set.push_back({std::make_unique<tuners::FixedGainTuner>("pi", gains), config.bounds});
      };
      const supervisor::RunResult r = supervisor::RunScenario(sc, o);
      PiScenarioTerms& t = ev.scenarios[static_cast<size_t>(i)];
      t.iae_c_s = r.kpis.iae_c_s;
      t.cev_kg2_s2 = r.kpis.control_effort_variance;
      t.max_overshoot_c = r.kpis.max_overshoot_c;
      t.window_s = sc.duration_s - sc.kpi.from_s;
      t.effort_c_s = config.objective.effort_weight * t.window_s * t.cev_kg2_s2;
      const double excess = std::max(0.0, t.max_overshoot_c - config.objective.overshoot_free_c);
      t.overshoot_c_s = config.objective.overshoot_weight * excess * excess;
    } catch (...) {
      errors[static_cast<size_t>(i)] = std::current_exception();
    }
  }
  for (size_t i = 0; i < errors.size(); ++i) {
    if (!errors[i]) continue;
    try {
      std::rethrow_exception(errors[i]);
    } catch (const std::exception& e) {
      throw std::runtime_error(training[i].source + ": run at kp " + Num(gains.kp) + ", ki " + Num(gains.ki) +
                               ", kff " + Num(gains.kff) + " failed: " + e.what());
    }
  }
  // File order, whatever the threads did.
  for (const PiScenarioTerms& t : ev.scenarios) {
    ev.iae_sum_c_s += t.iae_c_s;
    ev.effort_sum_c_s += t.effort_c_s;
    ev.overshoot_sum_c_s += t.overshoot_c_s;
  }
  if (config.objective.margin_weight > 0.0) {
    ev.margins = PiMargins(gains, config);
    for (const PiMarginPoint& m : ev.margins) ev.margin_sum_c_s += m.penalty_c_s;
  }
  ev.objective = ev.iae_sum_c_s + ev.effort_sum_c_s + ev.overshoot_sum_c_s + ev.margin_sum_c_s;
  return ev;
}

PiTuningResult TunePi(const std::vector<std::string>& files, const PiTuningConfig& config_in) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (files.empty()) throw std::invalid_argument("tune-pi: no training scenario given");
  PiTuningConfig config = config_in;
  if (config.starts.empty()) config.starts = DefaultPiTuningStarts(config.bounds);
  if (auto e = config.Validate(); !e.empty()) throw std::invalid_argument("tune-pi: " + e);
  supervisor::MakePlant(config.plant, {});  // an unknown plant is refused before anything runs

  PiTuningResult res;
  std::vector<scenarios::Scenario> training;
  for (const std::string& f : files) {
    training.push_back(scenarios::LoadScenario(f));  // ScenarioError names the file
    res.scenario_files.push_back(f);
    res.scenario_sha256.push_back(supervisor::FileSha256Hex(f));
    res.scenario_names.push_back(training.back().name);
  }

  struct Ctx {
    const std::vector<scenarios::Scenario>* training;
    const PiTuningConfig* config;
    PiTuningResult* res;
    int start;
    std::exception_ptr error;
  };
  for (size_t s = 0; s < config.starts.size(); ++s) {
    Ctx ctx{&training, &config, &res, static_cast<int>(s), nullptr};
    auto f = [](const std::vector<double>& x, std::vector<double>&, void* data) -> double {
      auto* c = static_cast<Ctx*>(data);
      try {
        PiEvaluation ev = EvaluatePiGains(*c->training, GainsFromScaled(x, c->config->bounds), *c->config);
        ev.start = c->start;
        ev.number = static_cast<int>(c->res->evaluations.size()) + 1;
        if (c->config->on_evaluation) c->config->on_evaluation(ev);
        const double j = ev.objective;
        c->res->evaluations.push_back(std::move(ev));
        return j;
      } catch (...) {
        c->error = std::current_exception();
        throw nlopt::forced_stop();
      }
    };
    nlopt::opt opt(nlopt::LN_BOBYQA, 3);
    opt.set_lower_bounds(std::vector<double>(3, 0.0));
    opt.set_upper_bounds(std::vector<double>(3, 1.0));
    opt.set_min_objective(f, &ctx);
    opt.set_xtol_rel(config.xtol_rel);
    opt.set_xtol_abs(std::vector<double>(3, config.xtol_abs));
    opt.set_maxeval(config.max_evaluations);
    opt.set_initial_step(std::vector<double>(3, config.initial_step));
    std::vector<double> x = ScaledFromGains(config.starts[s], config.bounds);
    const size_t first = res.evaluations.size();
    double fmin = 0.0;
    nlopt::result code = nlopt::FAILURE;
    try {
      code = opt.optimize(x, fmin);
    } catch (const nlopt::roundoff_limited&) {
      code = nlopt::ROUNDOFF_LIMITED;
    } catch (const nlopt::forced_stop&) {
      code = nlopt::FORCED_STOP;
    } catch (const std::exception& e) {
      if (ctx.error) std::rethrow_exception(ctx.error);
      throw std::runtime_error(std::string("tune-pi: NLopt failed: ") + e.what());
    }
    if (ctx.error) std::rethrow_exception(ctx.error);
    PiStartResult sr;
    sr.start = config.starts[s];
    sr.result = ResultName(code);
    sr.evaluations = static_cast<int>(res.evaluations.size() - first);
    if (sr.evaluations == 0) throw std::runtime_error("tune-pi: NLopt evaluated nothing (" + sr.result + ")");
    // The start's optimum is its best evaluation (the first of equals), which
    // is what BOBYQA returns, held here whatever the stopping code.
    size_t best = first;
    for (size_t k = first; k < res.evaluations.size(); ++k)
      if (res.evaluations[k].objective < res.evaluations[best].objective) best = k;
    sr.optimum = res.evaluations[best].gains;
    sr.objective = res.evaluations[best].objective;
    res.starts.push_back(sr);
  }
  res.best_start = 0;
  for (size_t s = 1; s < res.starts.size(); ++s)
    if (res.starts[s].objective < res.starts[static_cast<size_t>(res.best_start)].objective)
      res.best_start = static_cast<int>(s);
  res.best = res.starts[static_cast<size_t>(res.best_start)].optimum;
  res.best_objective = res.starts[static_cast<size_t>(res.best_start)].objective;
  for (const auto& s : res.starts) res.restart_spread = std::max(res.restart_spread, Distance(s.optimum, res.best, config.bounds));
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

std::string PiTunedToml(const PiTuningResult& r, const PiTuningConfig& c_in, const std::string& command_line) {
  PiTuningConfig c = c_in;
  if (c.starts.empty()) c.starts = DefaultPiTuningStarts(c.bounds);
  std::ostringstream os;
  os << "# Fixed PI + feedforward gains tuned on the closed loop by `hrsg tune-pi` (issue 19;\n"
        "# docs/control.md, \"The tuned fixed PI\"). Read by the tuner \"pi_tuned\"\n"
        "# (supervisor/tuner_registry.cc), which uses [gains] only; the rest records\n"
        "# how they were found. Positive gains are reverse acting (more spray when\n"
        "# the steam is too hot).\n\n";
  os << "[gains]\n";
  os << "kp = " << Num(r.best.kp) << "    # [kg/s per degC]\n";
  os << "ki = " << Num(r.best.ki) << "    # [kg/s per (degC s)]\n";
  os << "kff = " << Num(r.best.kff) << "    # [kg/s per degC]\n\n";
  os << "[objective]\n";
  os << "definition = " << formats::JsonString(c.objective.Definition()) << "\n";
  os << "effort_weight = " << Num(c.objective.effort_weight) << "    # w_u [degC per (kg/s)^2]\n";
  os << "overshoot_weight = " << Num(c.objective.overshoot_weight) << "    # w_mo [degC s per degC^2]\n";
  os << "overshoot_free_c = " << Num(c.objective.overshoot_free_c) << "    # [degC]\n";
  os << "margin_weight = " << Num(c.objective.margin_weight) << "    # w_gm [degC s]\n";
  os << "margin_required = " << Num(c.objective.margin_required) << "    # GM_req [-]\n";
  os << "margin_steam_flows_kg_s = [";
  for (size_t i = 0; i < c.objective.margin_steam_flows_kg_s.size(); ++i)
    os << (i ? ", " : "") << Num(c.objective.margin_steam_flows_kg_s[i]);
  os << "]\nmargin_exhaust_temps_c = [";
  for (size_t i = 0; i < c.objective.margin_exhaust_temps_c.size(); ++i)
    os << (i ? ", " : "") << Num(c.objective.margin_exhaust_temps_c[i]);
  os << "]\n";
  os << "value = " << Num(r.best_objective) << "    # J at the gains [degC s]\n";
  const PiEvaluation* best = nullptr;
  for (const auto& e : r.evaluations)
    if (e.gains == r.best && (!best || e.objective < best->objective)) best = &e;
  if (best) {
    os << "iae_sum_c_s = " << Num(best->iae_sum_c_s) << "\n";
    os << "effort_sum_c_s = " << Num(best->effort_sum_c_s) << "\n";
    os << "overshoot_sum_c_s = " << Num(best->overshoot_sum_c_s) << "\n";
    os << "margin_sum_c_s = " << Num(best->margin_sum_c_s) << "\n";
  }
  os << "plant = " << formats::JsonString(c.plant) << "\n";
  os << "policy = \"fixed:pi\"    # the candidate as the only tuner, named pi\n\n";
  os << "[optimizer]\n";
  os << "algorithm = \"LN_BOBYQA\"\n";
  os << "coordinates = \"each gain scaled to [0, 1] over its bounds\"\n";
  os << "kp_bounds = [" << Num(c.bounds.kp_min) << ", " << Num(c.bounds.kp_max) << "]\n";
  os << "ki_bounds = [" << Num(c.bounds.ki_min) << ", " << Num(c.bounds.ki_max) << "]\n";
  os << "kff_bounds = [" << Num(c.bounds.kff_min) << ", " << Num(c.bounds.kff_max) << "]\n";
  os << "xtol_rel = " << Num(c.xtol_rel) << "\n";
  os << "xtol_abs = " << Num(c.xtol_abs) << "    # scaled units\n";
  os << "initial_step = " << Num(c.initial_step) << "    # scaled units\n";
  os << "max_evaluations_per_start = " << c.max_evaluations << "\n";
  os << "evaluations = " << r.evaluations.size() << "\n";
  os << "best_start = " << r.best_start << "\n";
  os << "restart_spread = " << Num(r.restart_spread)
     << "    # largest scaled distance of a start's optimum from the best\n";
  os << "restart_tolerance = " << Num(r.restart_tolerance) << "\n";
  os << "restarts_agree = " << (r.restarts_agree() ? "true" : "false") << "\n";
  os << "wall_time_s = " << Num(std::round(r.wall_time_s * 10.0) / 10.0) << "    # not reproducible\n";
  os << "command_line = " << formats::JsonString(command_line) << "\n\n";
  for (size_t i = 0; i < r.scenario_files.size(); ++i) {
    os << "[[training]]\n";
    os << "file = " << formats::JsonString(r.scenario_files[i]) << "\n";
    os << "name = " << formats::JsonString(r.scenario_names[i]) << "\n";
    os << "sha256 = " << formats::JsonString(r.scenario_sha256[i]) << "\n";
    if (best) {
      const PiScenarioTerms& t = best->scenarios[i];
      os << "iae_c_s = " << Num(t.iae_c_s) << "    # at the gains\n";
      os << "cev_kg2_s2 = " << Num(t.cev_kg2_s2) << "\n";
      os << "max_overshoot_c = " << Num(t.max_overshoot_c) << "\n";
    }
    os << "\n";
  }
  if (best) {
    for (const auto& m : best->margins) {
      os << "[[margins]]    # the gain margin at the gains\n";
      os << "steam_flow_kg_s = " << Num(m.steam_flow_kg_s) << "\n";
      os << "exhaust_c = " << Num(m.exhaust_c) << "\n";
      os << "gain_margin = " << Num(m.gain_margin) << "\n\n";
    }
  }
  for (const auto& s : r.starts) {
    os << "[[starts]]\n";
    os << "start = [" << Num(s.start.kp) << ", " << Num(s.start.ki) << ", " << Num(s.start.kff)
       << "]    # kp, ki, kff\n";
    os << "result = " << formats::JsonString(s.result) << "\n";
    os << "evaluations = " << s.evaluations << "\n";
    os << "optimum = [" << Num(s.optimum.kp) << ", " << Num(s.optimum.ki) << ", " << Num(s.optimum.kff) << "]\n";
    os << "objective = " << Num(s.objective) << "\n\n";
  }
  return os.str();
}

std::string PiEvaluationsCsv(const PiTuningResult& r) {
  std::ostringstream os;
  os << "evaluation,start,kp,ki,kff,objective_c_s,iae_sum_c_s,effort_sum_c_s,overshoot_sum_c_s,margin_sum_c_s";
  for (const auto& name : r.scenario_names) os << "," << formats::CsvField("iae_c_s:" + name);
  for (const auto& name : r.scenario_names) os << "," << formats::CsvField("cev_kg2_s2:" + name);
  for (const auto& name : r.scenario_names) os << "," << formats::CsvField("max_overshoot_c:" + name);
  // The margin points (the same in every row).
  if (!r.evaluations.empty())
    for (const auto& m : r.evaluations.front().margins)
      os << ",gm:" << m.steam_flow_kg_s << "kg_s_" << m.exhaust_c << "c";
  os << "\n";
  for (const auto& e : r.evaluations) {
    os << e.number << "," << e.start << "," << Num(e.gains.kp) << "," << Num(e.gains.ki) << "," << Num(e.gains.kff)
       << "," << Num(e.objective) << "," << Num(e.iae_sum_c_s) << "," << Num(e.effort_sum_c_s) << ","
       << Num(e.overshoot_sum_c_s) << "," << Num(e.margin_sum_c_s);
    for (const auto& t : e.scenarios) os << "," << Num(t.iae_c_s);
    for (const auto& t : e.scenarios) os << "," << Num(t.cev_kg2_s2);
    for (const auto& t : e.scenarios) os << "," << Num(t.max_overshoot_c);
    for (const auto& m : e.margins) os << "," << Num(m.gain_margin);
    os << "\n";
  }
  return os.str();
}

void WritePiTuning(const std::string& dir, const PiTuningResult& result, const PiTuningConfig& config,
                   const std::string& command_line) {
  const std::filesystem::path d(dir);
  std::error_code ec;
  std::filesystem::create_directories(d, ec);
  if (ec || !std::filesystem::is_directory(d)) throw std::runtime_error(dir + ": cannot create the output folder");
  // Both texts are complete before either file is touched.
  const std::string toml = PiTunedToml(result, config, command_line);
  const std::string csv = PiEvaluationsCsv(result);
  supervisor::WriteFileAtomically(d / "evaluations.csv", csv);
  supervisor::WriteFileAtomically(d / "pi_tuned.toml", toml);
}

const formats::OutputSpec& PiTuningOutputs() {
  static const formats::OutputSpec spec{.command = "tune-pi", .names = {"pi_tuned.toml", "evaluations.csv"}};
  return spec;
}

}  // namespace hrsg::studies
