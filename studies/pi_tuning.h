#pragma once
/// @file Closed-loop tuning of the fixed PI-plus-feedforward law
/// (`hrsg tune-pi`, issue 19; docs/control.md, "The tuned fixed PI").
///
/// The three gains (Kp, Ki, Kff) of tuners/control_law.h are chosen by NLopt
/// (LN_BOBYQA, derivative-free, bound-constrained) to minimise an objective
/// measured on the closed loop: every evaluation runs every training scenario
/// with supervisor::RunScenario on the chosen plant (the truth plant by default) under
/// `fixed:pi`, the tuner set replaced (supervisor::RunOptions::wrap_tuners) by one fixed
/// tuner named "pi" that proposes the candidate gains, so the run is exactly
/// the loop `fixed:pi_tuned` makes with those gains and costs no shadow
/// tuner. The objective, per scenario s on its [kpi] window:
///
///   J(g) = sum_s IAE_s(g) + w_u * sum_s T_s * CEV_s(g)
///                          + w_mo * sum_s max(0, MO_s(g) - mo_free_c)^2
///                          + w_gm * sum_p max(0, GM_req - GM_p(g))^2
///
/// with IAE_s [degC s], CEV_s the population variance of the valve command
/// [(kg/s)^2] and T_s = duration_s - kpi.from_s the window [s] (so T_s CEV_s
/// is the integral of the command's squared deviation from its mean, in
/// (kg/s)^2 s), MO_s the maximum overshoot [degC], GM_p the gain margin at
/// operating point p of the supervisor's stability check; the weights are
/// PiObjective's, documented there with their reasons.
///
/// The optimiser works in coordinates scaled to [0, 1] per gain over the
/// bounds (default tuners::GainEnvelope), so that one trust-region radius
/// means the same share of every gain's range; it runs once from each start
/// (multi-start); the best evaluation over every start is the result.
/// Deterministic: BOBYQA draws no random numbers, every run has the
/// scenario's seed, and the per-scenario terms are summed in file order
/// whatever the number of threads, so the same inputs give bit-identical
/// gains.

#include <functional>
#include <string>
#include <vector>

#include "formats/output_folder.h"

#include "scenarios/scenario.h"
#include "tuners/gains.h"

namespace hrsg::studies {

/// Weights of the objective (file comment). docs/control.md ("The tuned
/// fixed PI") gives the measurements behind the defaults: the effort and
/// overshoot KPIs hardly move when the loop loses its margin at low load,
/// so the shipped penalty is the margin term and those two weigh 0.
struct PiObjective {
  /// w_u, the weight of the command's integrated squared deviation,
  /// [degC s per ((kg/s)^2 s)] = [degC per (kg/s)^2]. 0 by default.
  double effort_weight{0.0};
  /// w_mo [degC s per degC^2] and the overshoot that costs nothing,
  /// mo_free_c [degC]. 0 by default.
  double overshoot_weight{0.0};
  double overshoot_free_c{0.3};
  /// The robustness penalty w_gm * sum_p max(0, GM_req - GM_p(g))^2 over the
  /// operating points p below, GM_p the gain margin of the loop the gains
  /// make there as the supervisor's stability check computes it
  /// (tuners/loop_stability.h: the calibrated reduced model linearised at the
  /// plant's steady state on 515 degC, supervisor::SupervisorConfig's default lags).
  /// GM_req = 1.5 [-]: the supervisor bars an arbitrable tuner below 1.3,
  /// and the model's margin is within -15 % of the truth plant's
  /// (docs/supervisor.md), so 1.3 x 1.15 = 1.5 keeps the tuned PI clear of
  /// the check with the model's worst measured error; it is also what SIMC
  /// has at 30 kg/s (1.53), so the tuned PI is no less robust than the
  /// baseline there. w_gm = 1e4 degC s: a shortfall of 0.1 costs 100 degC s,
  /// about 5 % of the training set's IAE at SIMC (2113 degC s), so the term
  /// acts as a stiff soft constraint (the shipped optimum sits at 1.476,
  /// where its slope meets the IAE's).
  double margin_weight{1.0e4};
  double margin_required{1.5};
  /// The operating points: steam flow x exhaust temperature, the training
  /// set's envelope (30-65 kg/s, 525-540 degC) [kg/s], [degC].
  std::vector<double> margin_steam_flows_kg_s{30.0, 45.0, 65.0};
  std::vector<double> margin_exhaust_temps_c{525.0, 540.0};
  /// The formula with the weights, for the output file.
  std::string Definition() const;
  std::string Validate() const;  ///< empty if every weight is finite and >= 0
};

/// One scenario's share of one evaluation.
struct PiScenarioTerms {
  double iae_c_s{0.0};            ///< IAE on the [kpi] window [degC s]
  double cev_kg2_s2{0.0};         ///< control-effort variance [(kg/s)^2]
  double max_overshoot_c{0.0};    ///< MO [degC]
  double window_s{0.0};           ///< T_s = duration_s - kpi.from_s [s]
  double effort_c_s{0.0};         ///< w_u T_s CEV_s [degC s]
  double overshoot_c_s{0.0};      ///< w_mo max(0, MO_s - mo_free)^2 [degC s]
  double objective() const { return iae_c_s + effort_c_s + overshoot_c_s; }
};

/// One operating point of the margin term.
struct PiMarginPoint {
  double steam_flow_kg_s{0.0};
  double exhaust_c{0.0};
  double gain_margin{0.0};        ///< GM_p of the evaluated gains [-]
  double penalty_c_s{0.0};        ///< w_gm max(0, GM_req - GM_p)^2 [degC s]
};

/// One evaluation of the objective.
struct PiEvaluation {
  int start{0};                   ///< which start (0-based)
  int number{0};                  ///< 1-based count over the whole tuning
  tuners::Gains gains;
  double objective{0.0};          ///< J [degC s]
  double iae_sum_c_s{0.0};
  double effort_sum_c_s{0.0};
  double overshoot_sum_c_s{0.0};
  double margin_sum_c_s{0.0};
  std::vector<PiScenarioTerms> scenarios;  ///< in the order of the training files
  std::vector<PiMarginPoint> margins;      ///< flows x exhaust temperatures, flow-major
};

/// What one start gave.
struct PiStartResult {
  tuners::Gains start;
  tuners::Gains optimum;          ///< the start's best evaluation
  double objective{0.0};          ///< J there [degC s]
  int evaluations{0};
  std::string result;             ///< NLopt's result code: "SUCCESS" (BOBYQA converged), "MAXEVAL_REACHED", ...
};

struct PiTuningConfig {
  std::string plant{"truth"};     ///< "truth" or "reduced" (supervisor/runner.h: supervisor::MakePlant)
  std::string source_dir;         ///< repository root for data/ (empty: HRSG_SOURCE_DIR)
  /// Bounds of the search (and the envelope the candidate tuner is validated
  /// against): the default envelope, which the supervisor enforces on every
  /// arbitrable tuner anyway.
  tuners::GainEnvelope bounds{};
  /// Starts; empty: DefaultPiTuningStarts().
  std::vector<tuners::Gains> starts;
  /// Stopping rules, in the scaled coordinates. NLopt's BOBYQA stops when
  /// its trust region has shrunk to rho_end = max(xtol_rel * initial_step,
  /// xtol_abs) and reports SUCCESS; at most max_evaluations per start
  /// (MAXEVAL_REACHED: not converged). 1e-4 x 0.1 = 1e-5 of every gain's
  /// range (kp to 4.5e-6 kg/s per degC, ki to 2.9e-8, kff to 6e-7), far
  /// below what changes the loop's KPIs at their printed precision.
  double xtol_rel{1e-4};
  double xtol_abs{1e-6};
  /// BOBYQA's initial trust-region radius in scaled units: 0.1, a tenth of
  /// every gain's range, a step large enough to see the objective move over
  /// the runs' noise-free numerical roughness and small enough to stay near
  /// the start's basin.
  double initial_step{0.1};
  int max_evaluations{200};       ///< per start: a guard (the shipped starts converge in 70-100)
  PiObjective objective{};
  /// Threads over the scenarios of one evaluation (OpenMP); the terms are
  /// summed in file order, so the result does not depend on it.
  int threads{1};
  /// Called after every evaluation (progress); may be empty.
  std::function<void(const PiEvaluation&)> on_evaluation;
  std::string Validate() const;   ///< empty if usable
};

/// The default starts: the SIMC baseline (fixed:pi) and the centre of the
/// bounds in scaled coordinates (a start of the optimiser's own, away from
/// SIMC on every gain).
std::vector<tuners::Gains> DefaultPiTuningStarts(const tuners::GainEnvelope& bounds = {});

/// Gains at scaled coordinates x in [0, 1]^3 over `bounds` (clamped to them),
/// and back.
tuners::Gains GainsFromScaled(const std::vector<double>& x, const tuners::GainEnvelope& bounds);
std::vector<double> ScaledFromGains(const tuners::Gains& g, const tuners::GainEnvelope& bounds);

/// The margin term's operating points for `config` (GM and penalty of the
/// given gains filled in): the plant's steady state on 515 degC at each
/// flow and exhaust temperature, linearised on the reduced model that goes
/// with the plant (supervisor/runner.h: supervisor::ModelFor). @throws
/// std::runtime_error if a point cannot be reached (the valve cannot hold
/// 515 degC there).
std::vector<PiMarginPoint> PiMargins(const tuners::Gains& gains, const PiTuningConfig& config);

/// One evaluation of the objective at `gains` over `training` (every
/// scenario run under fixed:pi with the candidate as the only tuner).
/// @throws std::runtime_error naming the scenario if a run fails.
PiEvaluation EvaluatePiGains(const std::vector<scenarios::Scenario>& training, const tuners::Gains& gains,
                             const PiTuningConfig& config);

struct PiTuningResult {
  std::vector<std::string> scenario_files;   ///< as given
  std::vector<std::string> scenario_sha256;  ///< of each file's bytes
  std::vector<std::string> scenario_names;
  std::vector<PiStartResult> starts;
  std::vector<PiEvaluation> evaluations;     ///< every evaluation, in order
  tuners::Gains best;                        ///< the best evaluation over every start
  int best_start{0};
  double best_objective{0.0};
  /// Largest distance, in scaled coordinates (max over the three gains),
  /// between a start's optimum and the best one, and the tolerance the
  /// restarts are said to agree within (0.01: 1 % of every gain's range).
  double restart_spread{0.0};
  double restart_tolerance{0.01};
  bool restarts_agree() const { return restart_spread <= restart_tolerance; }
  double wall_time_s{0.0};                   ///< not reproducible
};

/// Loads the training scenarios (a bad file throws scenarios::ScenarioError,
/// naming it, before anything runs) and tunes. @throws std::invalid_argument
/// for an invalid config or no scenario, std::runtime_error if a run fails.
PiTuningResult TunePi(const std::vector<std::string>& scenario_files, const PiTuningConfig& config);

/// pi_tuned.toml's text: [gains] kp, ki, kff, then the objective, the
/// optimiser, the training files with their SHA-256, the per-start results
/// and `command_line`.
std::string PiTunedToml(const PiTuningResult& result, const PiTuningConfig& config, const std::string& command_line);
/// evaluations.csv's text: one row per evaluation (start, gains, J, its
/// terms, then the IAE, the CEV and the MO of every scenario).
std::string PiEvaluationsCsv(const PiTuningResult& result);
/// Writes DIR/pi_tuned.toml and DIR/evaluations.csv (DIR created), each
/// through a temporary file renamed into place. @throws std::runtime_error
/// naming the path if it cannot.
void WritePiTuning(const std::string& dir, const PiTuningResult& result, const PiTuningConfig& config,
                   const std::string& command_line);


/// What `hrsg tune-pi` writes into --out (WritePiTuning): pi_tuned.toml and
/// evaluations.csv.
const formats::OutputSpec& PiTuningOutputs();

}  // namespace hrsg::studies
