// hrsg compare SCENARIO... --policies LIST|all --out DIR [--policy-file FILE]... [--seeds LIST [--baseline POLICY]]
#include <algorithm>
#include <iomanip>
#include <iostream>
#include <stdexcept>
#include <string>

#include "apps/commands.h"
#include "apps/out_folder.h"
#include "apps/model_options.h"
#include "studies/compare.h"
#include "studies/distributed.h"
#include "studies/report.h"
#include "studies/sweep.h"

namespace hrsg::apps {

void RegisterCompare(CLI::App& app) {
  struct Args {
    std::vector<std::string> scenarios;
    std::vector<std::string> policies{"all"};
    std::string out, plant{"truth"}, seeds, baseline;
    std::vector<std::string> policy_files;
    int threads{0};
    bool accommodate{false};
    bool no_report{false};
    bool quiet{false};
    bool force{false};
    bool resume{false};
    std::vector<std::string> highlight;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("compare", "Run every policy on every scenario in parallel and tabulate the KPIs");
  SetExample(cmd, "hrsg compare scenarios/paper_load_ramp_leak.toml scenarios/leak_step.toml --policies "
                  "\"fixed:pi, transient:pinn\" --out out/compare");
  cmd->add_option("scenarios", args->scenarios, "Scenario files (TOML)")->required();
  cmd->add_option("--policies", args->policies, "Policies (comma-separated) or 'all'")
      ->delimiter(',')
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--plant", args->plant, "Simulated plant: truth or reduced")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--policy-file", args->policy_files,
                  "TOML file with a [supervisor] table whose parameters every run uses over its scenario's "
                  "(its policy name is not used: --policies names them). Given more than once, each file is a "
                  "variant labelled by its stem: every policy runs under each, as the row POLICY@LABEL")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->check(ThreadCount())
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_flag("--accommodate", args->accommodate,
                "Fault accommodation in every run: once the leak is sized, reduce the valve command by f_hat");
  cmd->add_flag("--no-report", args->no_report, "Do not write OUT/report.html and OUT/figures/ (hrsg report draws them later)");
  cmd->add_flag("--quiet", args->quiet, "No progress lines on stderr (errors and warnings still print)");
  cmd->add_flag("--force", args->force, ForceHelp("compare"));
  cmd->add_flag("--resume", args->resume, ResumeHelp("compare"));
  auto* seeds_opt = cmd->add_option(
      "--seeds", args->seeds,
      "Seed sweep: repeat the comparison with each seed in place of the scenarios' own (e.g. 1-20 or 3,7,40-42); "
      "writes OUT/seed_K/ per seed, the paired statistics OUT/sweep.{md,csv,json} (docs/supervisor.md) and "
      "OUT/report.html (docs/report.md)");
  // The list is read at parse time: a malformed one is a usage error.
  seeds_opt->transform(Trimmed())->check(
      [](const std::string& spec) -> std::string {
        try {
          studies::ParseSeedList(spec);
        } catch (const std::invalid_argument& e) {
          const std::string what = e.what(), prefix = "--seeds: ";
          return what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what;
        }
        return {};
      },
      "LIST of seeds and ranges A-B in [0, 2^63)");
  cmd->add_option("--baseline", args->baseline,
                  "Seed sweep: the policy every other is paired against (default: per scenario, the fixed:* "
                  "policy with the lowest median IAE)")
      ->transform(Trimmed())
      ->needs(seeds_opt);
  AddHighlightOption(cmd, args->highlight)->excludes(seeds_opt);
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  cmd->callback([args, seeds_opt, models] {
    CheckHighlight(args->highlight);
    std::vector<scenarios::Scenario> scs;
    for (const auto& path : args->scenarios) scs.push_back(scenarios::LoadScenario(path));
    studies::CompareOptions opt;
    opt.policies = args->policies;
    opt.plant = args->plant;
    opt.out_dir = args->out;
    opt.threads = args->threads;
    opt.accommodate = args->accommodate;
    opt.resume = args->resume;
    const auto progress = studies::StderrProgress("compare", "runs", args->quiet || !studies::IsRootRank());
    opt.progress = progress.get();
    if (args->policy_files.size() == 1) {
      opt.supervisor = scenarios::LoadPolicyFile(args->policy_files.front());
    } else {
      for (const auto& path : args->policy_files)
        opt.variants.push_back({studies::VariantLabelOf(path), scenarios::LoadPolicyFile(path)});
    }
    // The options' model files win over every policy file's (each variant's too).
    opt.supervisor.models = models->Over(opt.supervisor.models);
    for (auto& v : opt.variants) v.supervisor.models = models->Over(v.supervisor.models);
    studies::ReportOptions report;
    report.highlight = args->highlight;
    // A highlighted policy that will not run is refused before the runs, not after them
    // (and before OUT is cleaned).
    const bool all = report.highlight.size() == 1 && report.highlight[0] == "all";
    const std::vector<std::string> rows = studies::CheckedPolicies(scs, opt);
    for (const auto& h : report.highlight)
      if (!all && std::find(rows.begin(), rows.end(), h) == rows.end())
        throw std::invalid_argument("--highlight: '" + h + "' is not one of the compared policies");
    // An older comparison's or sweep's run folders, summaries and report go
    // first: OUT never shows runs of another comparison beside this one's.
    // A resume keeps OUT as the stopped study left it (its run folders, its
    // cells); only rank 0 touches OUT.
    if (!args->resume && studies::IsRootRank()) PrepareOutFolder(args->out, studies::CompareOutputs(), args->force);
    if (seeds_opt->count() > 0) {
      studies::SweepOptions so;
      so.seeds = studies::ParseSeedList(args->seeds);
      so.baseline = args->baseline;
      so.compare = opt;
      const auto sweep = studies::SeedSweep(scs, so);
      std::cout << studies::SweepTable(sweep);
      std::cout << "wrote " << args->out << "/{sweep.json,sweep.csv,sweep.md} and " << args->out << "/seed_K/ for K in "
                << studies::FormatSeedList(sweep.seeds) << "\n";
      if (!args->no_report) std::cout << "wrote " << studies::WriteReport(args->out).html.string() << "\n";
      return;
    }
    const auto results = studies::ComparePolicies(scs, opt);
    std::cout << supervisor::KpiTable(results);
    std::cout << "wrote " << args->out << "/{summary.json,summary.csv,summary.md} and one folder per run\n";
    if (!args->no_report) std::cout << "wrote " << studies::WriteReport(args->out, report).html.string() << "\n";
  });
}

}  // namespace hrsg::apps
