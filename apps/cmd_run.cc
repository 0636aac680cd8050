// hrsg run SCENARIO.toml [--policy NAME] [--policy-file FILE.toml] [--seed K] --out DIR
#include <cstdint>
#include <filesystem>
#include <iomanip>
#include <system_error>
#include <iostream>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "apps/model_options.h"
#include "scenarios/scenario.h"
#include "studies/progress.h"
#include "studies/report.h"
#include "supervisor/runner.h"
#include "studies/sweep.h"

namespace hrsg::apps {

void RegisterRun(CLI::App& app) {
  struct Args {
    std::string scenario, policy, policy_file, out, plant{"truth"};
    std::uint64_t seed{0};
    bool accommodate{false};
    bool no_anti_windup{false};
    bool no_report{false};
    bool force{false};
    bool quiet{false};
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("run", "Simulate one scenario in closed loop under one policy");
  SetExample(cmd, "hrsg run scenarios/paper_load_ramp_leak.toml --policy transient:pinn+lstm --out out/run");
  cmd->add_option("scenario", args->scenario, "Scenario file (TOML, docs/scenarios.md)")->required();
  cmd->add_option("--policy", args->policy,
                  "Arbitration policy, e.g. fixed:pi, transient:pinn (default: the policy file's, else the "
                  "scenario's [supervisor] policy, else fixed:pi)")
                        ->transform(Trimmed());
  cmd->add_option("--policy-file", args->policy_file,
                  "TOML file with a [supervisor] table: the policy and its parameters (docs/scenarios.md); "
                  "its keys override the scenario's");
  cmd->add_option("--plant", args->plant, "Simulated plant: truth (distributed, default) or reduced (the paper's model)")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Output folder (timeseries.csv, events.csv, kpis.json)")->required();
  auto* seed_opt = cmd->add_option("--seed", args->seed,
                                   "Seed in place of the scenario's own (it draws the sensor noise and the PINN's "
                                   "initialisation); recorded in the manifest, so hrsg rerun repeats it");
  seed_opt->check(WholeNumber(0, scenarios::kSeedLimit - 1));
  cmd->add_flag("--accommodate", args->accommodate,
                "Fault accommodation: once the leak is sized, reduce the valve command by f_hat");
  cmd->add_flag("--no-anti-windup", args->no_anti_windup,
                "Test baseline only (docs/reliability.md T20/T21): the integrator integrates "
                "through valve saturation; never for a plant");
  cmd->add_flag("--no-report", args->no_report, "Do not write OUT/report.html and OUT/figures/ (hrsg report)");
  cmd->add_flag("--force", args->force, ForceHelp("run"));
  cmd->add_flag("--quiet", args->quiet, "No progress lines on stderr (errors and warnings still print)");
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  cmd->callback([args, seed_opt, models] {
    // A run folder and its report; an older run's go first, so that a refused
    // scenario leaves no kpis.json, and --no-report no report.html, of another run.
    static const formats::OutputSpec own{
        .command = "run", .includes = {&supervisor::RunFolderOutputs(), &studies::ReportOutputs()}};
    PrepareOutFolder(args->out, own, args->force);
    scenarios::Scenario sc = scenarios::LoadScenario(args->scenario);
    if (seed_opt->count() > 0) sc.seed = args->seed;
    supervisor::RunOptions opt;
    if (!args->policy_file.empty()) opt.supervisor = scenarios::LoadPolicyFile(args->policy_file);
    opt.policy = supervisor::ResolvePolicyName(args->policy, sc.supervisor.Overlay(opt.supervisor));
    opt.supervisor.models = models->Over(opt.supervisor.models);  // option > policy file > scenario
    opt.plant = args->plant;
    opt.out_dir = args->out;
    opt.accommodate = args->accommodate;
    opt.law.anti_windup = !args->no_anti_windup;
    // Steps done of the scenario's, on stderr (a 24 h scenario is 86400 steps).
    const auto progress = studies::StderrProgress("run", "steps", args->quiet);
    if (progress) {
      progress->Start(0);
      opt.progress = [p = progress.get()](long done, long total) { p->Set(done, total); };
    }
    const supervisor::RunResult r = supervisor::RunScenario(sc, opt);
    if (progress) progress->Finish();
    std::cout << supervisor::KpiTable({r});
    std::cout << "wrote " << args->out << "/{timeseries.csv,events.csv,kpis.json}  (" << r.steps << " steps, "
              << std::fixed << std::setprecision(3) << r.wall_time_s << " s wall)\n";
    if (!args->no_report) std::cout << "wrote " << studies::WriteReport(args->out).html.string() << "\n";
  });
}

}  // namespace hrsg::apps
