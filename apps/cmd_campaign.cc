// hrsg campaign [--scripts N] [--script-s S] [--seed K] [--policies LIST] --out DIR
// hrsg soak [--days D] [--policy P] [--seed K] --out DIR
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "studies/campaign.h"

namespace hrsg::apps {

void RegisterCampaign(CLI::App& app) {
  {
    auto opt = std::make_shared<studies::CampaignOptions>();
    auto* cmd = app.add_subcommand(
        "campaign", "Randomized fault campaign: sensor, leak and tuner faults; every step checked against the invariants");
    cmd->add_option("--out", opt->out_dir, "Output folder (campaign.json, campaign.csv, campaign.md)")->required();
    cmd->add_option("--scripts", opt->scripts, "Fault scripts")->capture_default_str();
    cmd->add_option("--script-s", opt->script_s, "Length of each script [s]")->capture_default_str();
    cmd->add_option("--seed", opt->seed, "Base seed (script i uses seed + i)")->capture_default_str();
    cmd->add_option("--policies", opt->policies, "Policies used in turn (default: all)")->delimiter(',');
    cmd->add_option("--plant", opt->plant, "Simulated plant: truth or reduced")->capture_default_str();
    cmd->add_option("--stall-ms", opt->stall_ms, "Wall time a stalled tuner blocks per call [ms]")->capture_default_str();
    cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")->capture_default_str();
    cmd->callback([opt] {
      const studies::CampaignReport rep = studies::RunCampaign(*opt);
      std::cout << studies::CampaignMarkdown(rep);
      std::cout << "wrote " << opt->out_dir << "/{campaign.json,campaign.csv,campaign.md}\n";
      if (rep.invariants.violations() > 0 || rep.failed_runs > 0) throw std::runtime_error("campaign: invariants violated");
    });
  }
  {
    auto opt = std::make_shared<studies::SoakOptions>();
    auto* cmd = app.add_subcommand("soak", "Nominal soak: fault-free days, ISA-18.2 alarm-rate and switching figures");
    cmd->add_option("--out", opt->out_dir, "Output folder (soak.json, soak.md)")->required();
    cmd->add_option("--days", opt->days, "Simulated fault-free days")->capture_default_str();
    cmd->add_option("--seed", opt->seed, "Base seed (day d uses seed + d)")->capture_default_str();
    cmd->add_option("--policy", opt->policy, "Policy of every day")->capture_default_str();
    cmd->add_option("--plant", opt->plant, "Simulated plant: truth or reduced")->capture_default_str();
    cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")->capture_default_str();
    cmd->callback([opt] {
      const studies::SoakReport rep = studies::RunSoak(*opt);
      std::cout << studies::SoakMarkdown(rep);
      std::cout << "wrote " << opt->out_dir << "/{soak.json,soak.md}\n";
      if (rep.invariants.violations() > 0) throw std::runtime_error("soak: invariants violated");
    });
  }
}

}  // namespace hrsg::apps
