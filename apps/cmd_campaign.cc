// hrsg campaign [--scripts N] [--script-s S] [--seed K] [--policies LIST] --out DIR
// hrsg soak [--days D] [--policy P] [--seed K] --out DIR
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "scenarios/scenario.h"
#include "studies/campaign.h"

namespace hrsg::apps {

void RegisterCampaign(CLI::App& app) {
  {
    auto opt = std::make_shared<studies::CampaignOptions>();
    auto force = std::make_shared<bool>(false);
    auto* cmd = app.add_subcommand(
        "campaign", "Randomized fault campaign: sensor, leak and tuner faults; every step checked against the invariants");
    SetExample(cmd, "hrsg campaign --scripts 10 --policies fixed:pi,simplex:pinn --out out/campaign");
    cmd->add_option("--out", opt->out_dir, "Output folder (campaign.json, campaign.csv, campaign.md)")->required();
    // CampaignOptions::Validate takes >= 1 script, >= 600 s, >= 0 ms with no
    // upper bound; the CLI's: 1e6 scripts (the default 1000 are 30 days of
    // plant time), a script as long as a scenario may be (400 days), and a
    // stall of one minute, 300 times the supervisor's 0.2 s tuner budget.
    cmd->add_option("--scripts", opt->scripts, "Fault scripts")
        ->check(WholeNumber(1, 1000000))
        ->capture_default_str();
    cmd->add_option("--script-s", opt->script_s, "Length of each script [s]")
        ->check(Number(600.0, 400.0 * 86400.0, "s"))
        ->capture_default_str();
    cmd->add_option("--seed", opt->seed, "Base seed (script i uses seed + i)")
        ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
        ->capture_default_str();
    cmd->add_option("--policies", opt->policies, "Policies used in turn (default: all)")
        ->delimiter(',')
        ->transform(Trimmed());
    cmd->add_option("--plant", opt->plant, "Simulated plant: truth or reduced")
        ->transform(Trimmed())
        ->capture_default_str();
    cmd->add_option("--stall-ms", opt->stall_ms, "Wall time a stalled tuner blocks per call [ms]")
        ->check(Number(0.0, 60000.0, "ms"))
        ->capture_default_str();
    cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")
        ->check(ThreadCount())
        ->capture_default_str();
    auto quiet = std::make_shared<bool>(false);
    cmd->add_flag("--quiet", *quiet, "No progress lines on stderr (errors and warnings still print)");
    cmd->add_flag("--force", *force, ForceHelp("campaign"));
    cmd->callback([opt, quiet, force] {
      PrepareOutFolder(opt->out_dir, studies::CampaignOutputs(), *force);
      const auto progress = studies::StderrProgress("campaign", "scripts", *quiet);
      studies::CampaignOptions run = *opt;
      run.progress = progress.get();
      const studies::CampaignReport rep = studies::RunCampaign(run);
      std::cout << studies::CampaignMarkdown(rep);
      std::cout << "wrote " << opt->out_dir << "/{campaign.json,campaign.csv,campaign.md}\n";
      if (rep.invariants.violations() > 0 || rep.failed_runs > 0) throw std::runtime_error("campaign: invariants violated");
    });
  }
  {
    auto opt = std::make_shared<studies::SoakOptions>();
    auto force = std::make_shared<bool>(false);
    auto* cmd = app.add_subcommand("soak", "Nominal soak: fault-free days, ISA-18.2 alarm-rate and switching figures");
    SetExample(cmd, "hrsg soak --days 1 --policy simplex:pinn --out out/soak");
    cmd->add_option("--out", opt->out_dir, "Output folder (soak.json, soak.md)")->required();
    // SoakOptions::Validate takes any days > 0; the CLI's: up to ten years,
    // as fdi-eval's fault-free days.
    cmd->add_option("--days", opt->days, "Simulated fault-free days")
        ->check(Number(0.0, 3650.0, "days", Ends::kAboveLo))
        ->capture_default_str();
    cmd->add_option("--seed", opt->seed, "Base seed (day d uses seed + d)")
        ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
        ->capture_default_str();
    cmd->add_option("--policy", opt->policy, "Policy of every day")->transform(Trimmed())->capture_default_str();
    cmd->add_option("--plant", opt->plant, "Simulated plant: truth or reduced")
        ->transform(Trimmed())
        ->capture_default_str();
    cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")
        ->check(ThreadCount())
        ->capture_default_str();
    auto quiet = std::make_shared<bool>(false);
    cmd->add_flag("--quiet", *quiet, "No progress lines on stderr (errors and warnings still print)");
    cmd->add_flag("--force", *force, ForceHelp("soak"));
    cmd->callback([opt, quiet, force] {
      PrepareOutFolder(opt->out_dir, studies::SoakOutputs(), *force);
      const auto progress = studies::StderrProgress("soak", "days", *quiet);
      studies::SoakOptions run = *opt;
      run.progress = progress.get();
      const studies::SoakReport rep = studies::RunSoak(run);
      std::cout << studies::SoakMarkdown(rep);
      std::cout << "wrote " << opt->out_dir << "/{soak.json,soak.md}\n";
      if (rep.invariants.violations() > 0) throw std::runtime_error("soak: invariants violated");
    });
  }
}

}  // namespace hrsg::apps
