// hrsg tune-pi: tune the fixed PI+feedforward on the closed loop over
// training scenarios (studies/pi_tuning.h) and write DIR/pi_tuned.toml and
// DIR/evaluations.csv.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "apps/model_options.h"
#include "scenarios/scenario.h"
#include "studies/pi_tuning.h"
#include "studies/progress.h"
#include "supervisor/runner.h"

namespace hrsg::apps {

namespace {

/// "KP,KI,KFF" read as gains: "" and the gains, or why they are refused (not
/// three numbers, or outside the search bounds PiTuningConfig::Validate
/// checks every start against: the default envelope, which tune-pi does not
/// change).
std::string ParseStart(const std::string& text, tuners::Gains& g) {
  std::vector<double> v;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    const auto b = item.find_first_not_of(" \t");
    const auto e = item.find_last_not_of(" \t");
    item = b == std::string::npos ? std::string() : item.substr(b, e - b + 1);
    size_t used = 0;
    double d = 0.0;
    try {
      d = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(d)) return "'" + text + "': not a number: '" + item + "'";
    v.push_back(d);
  }
  if (v.size() != 3) return "'" + text + "': expected KP,KI,KFF";
  g = {v[0], v[1], v[2]};
  if (const std::string why = tuners::GainEnvelope{}.Violation(g); !why.empty())
    return "'" + text + "': outside the search bounds: " + why;
  return {};
}

}  // namespace

void RegisterTunePi(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "tune-pi",
      "Tune the fixed PI+feedforward gains (Kp, Ki, Kff) on the closed loop over training scenarios (NLopt "
      "LN_BOBYQA, multi-start); write DIR/pi_tuned.toml and DIR/evaluations.csv");
  struct Opts {
    std::vector<std::string> files;
    std::string out;
    std::vector<std::string> starts;
    studies::PiTuningConfig config;
    bool quiet{false};
    bool force{false};
  };
  SetExample(cmd, "hrsg tune-pi scenarios/training/*.toml --out out/tune-pi");
  auto o = std::make_shared<Opts>();
  auto& c = o->config;
  cmd->add_option("scenarios", o->files, "Training scenario files (TOML)")->required();
  cmd->add_option("--out", o->out, "Output folder for pi_tuned.toml and evaluations.csv")->required();
  cmd->add_option("--plant", c.plant, "Plant: truth or reduced")->transform(Trimmed())->capture_default_str();
  // PiObjective::Validate takes any finite weight >= 0; the CLI's: up to
  // 1e9, far past where a term acts as a hard constraint (the shipped
  // margin weight, 1e4, already does), and an overshoot allowance up to
  // 100 degC, past which the overshoot term never counts.
  cmd->add_option("--effort-weight", c.objective.effort_weight,
                  "w_u: weight of sum_s T_s CEV_s [degC per (kg/s)^2]")
      ->check(Number(0.0, 1e9, "degC/(kg/s)^2"))
      ->capture_default_str();
  cmd->add_option("--overshoot-weight", c.objective.overshoot_weight,
                  "w_mo: weight of sum_s max(0, MO_s - free)^2 [degC s per degC^2]")
      ->check(Number(0.0, 1e9, "degC s/degC^2"))
      ->capture_default_str();
  cmd->add_option("--overshoot-free", c.objective.overshoot_free_c, "Overshoot that costs nothing [degC]")
      ->check(Number(0.0, 100.0, "degC"))
      ->capture_default_str();
  cmd->add_option("--margin-weight", c.objective.margin_weight,
                  "w_gm: weight of sum_p max(0, GM_req - GM_p)^2 [degC s]")
      ->check(Number(0.0, 1e9, "degC s"))
      ->capture_default_str();
  cmd->add_option("--margin-required", c.objective.margin_required, "GM_req: the gain margin that costs nothing")
      ->check(Number(1.0, 100.0, "-"))
      ->capture_default_str();
  cmd->add_option("--start", o->starts,
                  "A start KP,KI,KFF (repeatable; default: the SIMC gains and the centre of the bounds)")
      ->transform(Trimmed())
      ->check(
          [](const std::string& text) {
            tuners::Gains g;
            return ParseStart(text, g);
          },
          "KP,KI,KFF inside the search bounds");
  // The scaled coordinates span [0, 1]: PiTuningConfig::Validate takes any
  // xtol_rel > 0 and xtol_abs >= 0; a tolerance above 1 stops BOBYQA at its
  // first step. The evaluation cap is >= 5 there; the CLI's is 1e5 (the
  // shipped starts converge in 70-100, each evaluation is a closed-loop run
  // of every training scenario).
  cmd->add_option("--xtol-rel", c.xtol_rel, "BOBYQA stops at a trust radius of xtol-rel x initial-step (scaled coordinates)")
      ->check(Number(0.0, 1.0, "-", Ends::kAboveLo))
      ->capture_default_str();
  cmd->add_option("--xtol-abs", c.xtol_abs, "Lower bound of that final trust radius (scaled coordinates)")
      ->check(Number(0.0, 1.0, "-"))
      ->capture_default_str();
  cmd->add_option("--initial-step", c.initial_step, "Initial trust-region radius in scaled coordinates")
      ->check(Number(0.0, 0.5, "-", Ends::kAboveLo))
      ->capture_default_str();
  cmd->add_option("--max-evaluations", c.max_evaluations, "Evaluation cap per start")
      ->check(WholeNumber(5, 100000))
      ->capture_default_str();
  // PiTuningConfig needs at least one thread (no "0: every core" here).
  cmd->add_option("--threads", c.threads, "Threads over the scenarios of one evaluation (same result for any)")
      ->check(WholeNumber(1, 1024))
      ->capture_default_str();
  cmd->add_flag("--quiet", o->quiet, "No progress lines on stderr");
  cmd->add_flag("--force", o->force, ForceHelp("tune-pi"));
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  cmd->callback([o, models] {
    auto& cfg = o->config;
    cfg.models = models->Spec();
    for (const auto& s : o->starts) {
      tuners::Gains g;
      if (const std::string why = ParseStart(s, g); !why.empty()) throw CLI::ValidationError("--start", why);
      cfg.starts.push_back(g);
    }
    // Bad input is refused before anything is created: every scenario file
    // (TunePi loads them again), the settings; then the output folder must
    // be usable before minutes of runs.
    for (const auto& f : o->files) scenarios::LoadScenario(f);
    if (cfg.starts.empty()) cfg.starts = studies::DefaultPiTuningStarts(cfg.bounds);
    if (auto e = cfg.Validate(); !e.empty()) throw std::invalid_argument("tune-pi: " + e);
    supervisor::MakePlant(cfg.plant, {});  // an unknown plant name throws
    supervisor::CheckModelFiles(cfg.plant, cfg.source_dir, cfg.models);  // before minutes of runs
    PrepareOutFolder(o->out, studies::PiTuningOutputs(), o->force);
    std::error_code ec;
    std::filesystem::create_directories(o->out, ec);
    if (ec || !std::filesystem::is_directory(o->out))
      throw std::runtime_error(o->out + ": cannot create the output folder");
    // The command line, canonical: every setting explicit.
    std::ostringstream cl;
    cl << "hrsg tune-pi";
    for (const auto& f : o->files) cl << " " << f;
    cl << " --out " << o->out << " --plant " << cfg.plant << " --effort-weight " << cfg.objective.effort_weight
       << " --overshoot-weight " << cfg.objective.overshoot_weight << " --overshoot-free "
       << cfg.objective.overshoot_free_c << " --margin-weight " << cfg.objective.margin_weight
       << " --margin-required " << cfg.objective.margin_required;
    for (const auto& s : o->starts) cl << " --start " << s;
    cl << " --xtol-rel " << cfg.xtol_rel << " --xtol-abs " << cfg.xtol_abs << " --initial-step " << cfg.initial_step
       << " --max-evaluations " << cfg.max_evaluations;
    if (!models->reduced_model.empty()) cl << " --reduced-model " << models->reduced_model;
    if (!models->lstm_model.empty()) cl << " --lstm-model " << models->lstm_model;
    // Done/total, rate and time left, beside the per-evaluation lines: the
    // total is the cap (starts x --max-evaluations; the shipped starts stop
    // after 70-100 of 200), so the time left is an upper bound.
    const auto progress = studies::StderrProgress("tune-pi", "evaluations", o->quiet);
    studies::ProgressStart(progress.get(), static_cast<long>(cfg.starts.size()) * cfg.max_evaluations);
    if (!o->quiet)
      cfg.on_evaluation = [p = progress.get()](const studies::PiEvaluation& e) {
        std::fprintf(stderr, "tune-pi: eval %3d start %d: kp %.6g ki %.6g kff %.6g  J %.4f (IAE %.4f + effort %.4f",
                     e.number, e.start, e.gains.kp, e.gains.ki, e.gains.kff, e.objective, e.iae_sum_c_s,
                     e.effort_sum_c_s);
        if (e.overshoot_sum_c_s > 0.0) std::fprintf(stderr, " + overshoot %.4f", e.overshoot_sum_c_s);
        std::fprintf(stderr, " + margin %.4f)", e.margin_sum_c_s);
        double gm = 0.0;
        for (size_t i = 0; i < e.margins.size(); ++i) gm = i ? std::min(gm, e.margins[i].gain_margin) : e.margins[i].gain_margin;
        if (!e.margins.empty()) std::fprintf(stderr, " min GM %.3f", gm);
        std::fprintf(stderr, "\n");
        studies::ProgressAdvance(p);
      };
    const studies::PiTuningResult r = studies::TunePi(o->files, cfg);
    studies::ProgressFinish(progress.get());
    studies::WritePiTuning(o->out, r, cfg, cl.str());
    std::printf("tune-pi: %zu scenarios, %zu evaluations, %.1f s\n", r.scenario_files.size(), r.evaluations.size(),
                r.wall_time_s);
    for (size_t s = 0; s < r.starts.size(); ++s) {
      const auto& st = r.starts[s];
      std::printf("  start %zu (kp %.6g ki %.6g kff %.6g): %s after %d evaluations: kp %.6g ki %.6g kff %.6g J %.4f\n",
                  s, st.start.kp, st.start.ki, st.start.kff, st.result.c_str(), st.evaluations, st.optimum.kp,
                  st.optimum.ki, st.optimum.kff, st.objective);
    }
    std::printf("  best: start %d, kp %.6g ki %.6g kff %.6g, J %.4f; restarts %s (spread %.3g of the range, "
                "tolerance %.3g)\n",
                r.best_start, r.best.kp, r.best.ki, r.best.kff, r.best_objective,
                r.restarts_agree() ? "agree" : "DISAGREE", r.restart_spread, r.restart_tolerance);
    std::printf("  wrote %s/pi_tuned.toml and %s/evaluations.csv\n", o->out.c_str(), o->out.c_str());
  });
}

}  // namespace hrsg::apps
