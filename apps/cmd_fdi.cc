// hrsg fdi-eval --out DIR [--policy P] [--plant truth|reduced] [--fault-free-days D] [--sizes LIST]
//               [--onsets LIST] [--profiles LIST] [--incipient-s T] [--seeds-per-cell N] [--onset-s T]
//               [--noise-free-reference]
//               [--keep-runs] [--no-figure]
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "apps/model_options.h"
#include "scenarios/scenario.h"
#include "studies/distributed.h"
#include "studies/fdi_eval.h"

namespace hrsg::apps {

void RegisterFdi(CLI::App& app) {
  auto opt = std::make_shared<studies::FdiEvalOptions>();
  auto out = std::make_shared<std::string>();
  auto no_figure = std::make_shared<bool>(false);
  auto force = std::make_shared<bool>(false);
  auto onsets = std::make_shared<std::vector<std::string>>(std::vector<std::string>{"steady", "load_ramp", "flow_change"});
  auto profiles = std::make_shared<std::vector<std::string>>(std::vector<std::string>{"step", "incipient"});
  auto* cmd = app.add_subcommand(
      "fdi-eval", "Leak-detection tests: leak size x onset x profile grid plus a long fault-free run, in parallel");
  SetExample(cmd, "hrsg fdi-eval --sizes 0.05,0.1,0.2 --onsets steady,load_ramp --fault-free-days 0.5 "
                  "--out out/fdi");
  cmd->add_option("--out", *out, "Output folder (fdi.csv, fdi.json, fdi.md)")->required();
  cmd->add_option("--policy", opt->policy, "Policy of every run")->transform(Trimmed())->capture_default_str();
  cmd->add_option("--plant", opt->plant, "Simulated plant: truth or reduced")
      ->transform(Trimmed())
      ->capture_default_str();
  // The ranges are FdiEvalOptions::Validate's (the seed's and --threads'
  // are the CLI's conventions).
  cmd->add_option("--fault-free-days", opt->fault_free_days, "Simulated fault-free days (0: none)")
      ->check(Number(0.0, 3650.0, "days"))
      ->capture_default_str();
  cmd->add_option("--sizes", opt->sizes_kg_s, "Leak sizes [kg/s] (comma-separated)")
      ->delimiter(',')
      ->transform(Trimmed())
      ->check(Number(1e-4, 2.0, "kg/s"))
      ->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Base seed")
      ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
      ->capture_default_str();
  cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")
      ->check(ThreadCount())
      ->capture_default_str();
  cmd->add_option("--onsets", *onsets, "Onset conditions: steady, load_ramp, flow_change (comma-separated)")
      ->delimiter(',')
      ->transform(Trimmed())
      ->check(CLI::IsMember({"steady", "load_ramp", "flow_change"}))
      ->capture_default_str();
  cmd->add_option("--profiles", *profiles, "Leak profiles: step, incipient (600 s growth) (comma-separated)")
      ->delimiter(',')
      ->transform(Trimmed())
      ->check(CLI::IsMember({"step", "incipient"}))
      ->capture_default_str();
  cmd->add_option("--seeds-per-cell", opt->seeds_per_cell,
                  "Runs per cell, each with its own seed; the delays are then reported as their spread "
                  "(docs/reliability.md T26: 200)")
      ->check(WholeNumber(1, 10000))
      ->capture_default_str();
  cmd->add_option("--onset-s", opt->onset_s, "Leak onset of every cell [s] (T26: 1500)")
      ->check(Number(300.0, 1e5, "s"))
      ->capture_default_str();
  auto incipient_s = std::make_shared<double>(600.0);
  // A profile's growth time may be 0..1e5 s; 0 is the step profile, so an
  // incipient leak grows for at least 1 s.
  cmd->add_option("--incipient-s", *incipient_s, "Growth time of an incipient leak [s] (T28: 3600)")
      ->check(Number(1.0, 1e5, "s"))
      ->capture_default_str();
  cmd->add_flag("--noise-free-reference", opt->noise_free_reference,
                "Also run every cell once without sensor noise: the delay of the residual's mean response");
  cmd->add_flag("--keep-runs", opt->keep_runs, "Also write every run's files under DIR/runs/<scenario>");
  cmd->add_flag("--no-figure", *no_figure,
                "Do not draw DIR/delay_vs_size.svg and DIR/sizing_since_alarm.svg (they need gnuplot)");
  auto quiet = std::make_shared<bool>(false);
  cmd->add_flag("--quiet", *quiet, "No progress lines on stderr (errors and warnings still print)");
  cmd->add_flag("--force", *force, ForceHelp("fdi-eval"));
  cmd->add_flag("--resume", opt->resume, ResumeHelp("fdi-eval"));
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  cmd->callback([opt, out, no_figure, onsets, profiles, incipient_s, quiet, force, models] {
    opt->out_dir = *out;
    opt->models = models->Spec();
    supervisor::CheckModelFiles(opt->plant, "", opt->models);  // before a study that may take hours
    opt->onsets.clear();
    for (const auto& o : *onsets)
      opt->onsets.push_back(o == "steady"      ? studies::FdiOnset::kSteady
                            : o == "load_ramp" ? studies::FdiOnset::kLoadRamp
                                               : studies::FdiOnset::kFlowChange);
    opt->ramps_s.clear();
    for (const auto& p : *profiles) opt->ramps_s.push_back(p == "step" ? 0.0 : *incipient_s);
    if (!*no_figure) studies::RequireFdiFigureTools();  // before a run that may take hours
    // An older evaluation's runs/ and figures too; a resume keeps OUT as the
    // stopped evaluation left it. Only rank 0 touches OUT.
    if (!opt->resume && studies::IsRootRank()) PrepareOutFolder(*out, studies::FdiEvalOutputs(), *force);
    const auto progress = studies::StderrProgress("fdi-eval", "runs", *quiet || !studies::IsRootRank());
    opt->progress = progress.get();
    const studies::FdiReport rep = studies::RunFdiEval(*opt);
    opt->progress = nullptr;
    std::cout << studies::FdiMarkdown(rep);
    std::cout << "wrote " << *out << "/{fdi.csv,fdi.json,fdi.md} (" << rep.wall_time_s << " s)\n";
    if (!*no_figure) {
      std::vector<std::string> notes;
      for (const auto& f : studies::WriteFdiFigures(rep, *out, notes)) std::cout << "wrote " << f.string() << "\n";
      for (const auto& n : notes) std::cout << "  " << n << "\n";
    }
  });
}

}  // namespace hrsg::apps
