// hrsg campaign [--scripts N] [--script-s S] [--seed K] [--policies LIST] --out DIR
// hrsg soak [--days D] [--policy P] [--seed K] --out DIR
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "apps/model_options.h"
#include "scenarios/scenario.h"
#include "studies/campaign.h"
#include "studies/distributed.h"
#include "studies/progress.h"

namespace hrsg::apps {
namespace {

/// The flags campaign and soak share (--quiet, --force, --resume, the model files),
/// and their callback's common start: the model files checked before the
/// first of many runs, OUT prepared (formats/output_folder.h), then `run`
/// on a copy of the options that carries the progress line on stderr.
template <class Options, class Run>
void AddStudyFlags(CLI::App* cmd, const std::shared_ptr<Options>& opt, const char* name, const char* unit,
                   const formats::OutputSpec& outputs, Run run) {
  auto quiet = std::make_shared<bool>(false);
  auto force = std::make_shared<bool>(false);
  cmd->add_flag("--quiet", *quiet, "No progress lines on stderr (errors and warnings still print)");
  cmd->add_flag("--force", *force, ForceHelp(name));
  cmd->add_flag("--resume", opt->resume, ResumeHelp(name));
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  cmd->callback([opt, quiet, force, models, name, unit, &outputs, run] {
    opt->models = models->Spec();
    supervisor::CheckModelFiles(opt->plant, "", opt->models);
    // A resume keeps OUT as the stopped study left it; only rank 0 touches OUT.
    if (!opt->resume && studies::IsRootRank()) PrepareOutFolder(opt->out_dir, outputs, *force);
    const auto progress = studies::StderrProgress(name, unit, *quiet || !studies::IsRootRank());
    Options with_progress = *opt;
    with_progress.progress = progress.get();
    run(with_progress);
  });
}

}  // namespace

void RegisterCampaign(CLI::App& app) {
  {
    auto opt = std::make_shared<studies::CampaignOptions>();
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
    const auto run_campaign = [opt](const studies::CampaignOptions& run) {
      const studies::CampaignReport rep = studies::RunCampaign(run);
      std::cout << studies::CampaignMarkdown(rep);
      std::cout << "wrote " << opt->out_dir << "/{campaign.json,campaign.csv,campaign.md}\n";
      if (rep.invariants.violations() > 0 || rep.failed_runs > 0)
        throw std::runtime_error("campaign: invariants violated");
    };
    AddStudyFlags(cmd, opt, "campaign", "scripts", studies::CampaignOutputs(), run_campaign);
  }
  {
    auto opt = std::make_shared<studies::SoakOptions>();
    auto* cmd = app.add_subcommand("soak", "Nominal soak: fault-free days, ISA-18.2 alarm-rate and switching figures, the leak detector's MTBFA");
    SetExample(cmd, "hrsg soak --days 1 --policy simplex:pinn --out out/soak");
    cmd->add_option("--out", opt->out_dir, "Output folder (soak.json with its false_alarm study, soak.md)")->required();
    // SoakOptions::Validate takes any days > 0; the CLI's: up to ten years,
    // as fdi-eval's fault-free days.
    cmd->add_option("--days", opt->days, "Simulated fault-free days")
        ->check(Number(0.0, 3650.0, "days", Ends::kAboveLo))
        ->capture_default_str();
    // Each day is one independent cell (its own seed, the detector restarted):
    // the days are the shards of the false-alarm study (docs/studies.md).
    cmd->add_option("--seed", opt->seed, "Base seed (day d uses seed + d; each day an independent restart)")
        ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
        ->capture_default_str();
    cmd->add_option("--policy", opt->policy, "Policy of every day")->transform(Trimmed())->capture_default_str();
    cmd->add_option("--plant", opt->plant, "Simulated plant: truth or reduced")
        ->transform(Trimmed())
        ->capture_default_str();
    cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")
        ->check(ThreadCount())
        ->capture_default_str();
    const auto run_soak = [opt](const studies::SoakOptions& run) {
      const studies::SoakReport rep = studies::RunSoak(run);
      std::cout << studies::SoakMarkdown(rep);
      std::cout << "wrote " << opt->out_dir << "/{soak.json,soak.md}\n";
      if (rep.invariants.violations() > 0) throw std::runtime_error("soak: invariants violated");
    };
    AddStudyFlags(cmd, opt, "soak", "days", studies::SoakOutputs(), run_soak);
  }
}

}  // namespace hrsg::apps
