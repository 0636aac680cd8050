// hrsg replay DATA.csv --out DIR: shadow-mode evaluation on recorded data.
#include <iomanip>
#include <iostream>
#include <optional>

#include "apps/column_option.h"
#include "apps/commands.h"
#include "apps/out_folder.h"
#include "apps/fallback_options.h"
#include "apps/model_options.h"
#include "supervisor/runner.h"
#include "scenarios/scenario.h"
#include "supervisor/replay.h"
#include "studies/progress.h"
#include "studies/report.h"

namespace hrsg::apps {

void RegisterReplay(CLI::App& app) {
  struct Args {
    std::string data, out, policy, policy_file, gaps{"hold"}, model{"truth"}, time_format{"auto"}, manifest;
    std::vector<std::string> columns;
    double dt{0.0}, setpoint{515.0}, from{0.0}, band{1.0};
    std::uint64_t seed{0};
    bool no_report{false}, force{false}, quiet{false};
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("replay", "Run the estimator and every tuner in shadow mode on recorded data");
  SetExample(cmd, "hrsg replay out/run/timeseries.csv --policy fixed:pi --out out/replay");
  cmd->add_option("data", args->data,
                  "Recorded data (CSV with a header; a run's own timeseries.csv works as is; - reads standard input)")
      ->required();
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--policy", args->policy,
                  "Policy whose choice is recorded (default: the policy file's, else fixed:pi)")
                        ->transform(Trimmed());
  cmd->add_option("--policy-file", args->policy_file,
                  "TOML file with a [supervisor] table: the policy and its parameters (docs/scenarios.md)");
  cmd->add_option("--gaps", args->gaps, "Gaps, bad cells and bad timestamps: hold, skip or refuse")
      ->transform(Trimmed())
      ->check(CLI::IsMember({"hold", "skip", "refuse"}))
      ->capture_default_str();
  AddColumnOption(cmd, args->columns, supervisor::DefaultReplayColumns());
  cmd->add_option("--time-format", args->time_format,
                  "Time column: auto (seconds or ISO 8601), seconds, iso (YYYY-MM-DD[T ]HH:MM:SS[.f][Z|+HH:MM]), "
                  "dmy (DD/MM/YYYY HH:MM:SS[.f]) or mdy (MM/DD/YYYY ...)")
      ->transform(Trimmed())
      ->check(CLI::IsMember({"auto", "seconds", "iso", "dmy", "mdy"}))
      ->capture_default_str();
  // --dt and --setpoint: the library takes any positive step and any
  // setpoint; the CLI takes a scenario's ranges (a control step of at most
  // 60 s, a superheated-steam setpoint of 300..600 C).
  cmd->add_option("--dt", args->dt, "Nominal step [s] (0: the median time difference of the first 101 rows)")
      ->check(Number(0.0, 60.0, "s"))
      ->capture_default_str();
  cmd->add_option("--setpoint", args->setpoint, "Setpoint [C] when the data has no setpoint column")
      ->check(Number(300.0, 600.0, "C"))
      ->capture_default_str();
  cmd->add_option("--estimator-model", args->model, "Estimator calibration: truth or reduced")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of the learning tuners (a recorded run's own seed reproduces it)")
      ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
      ->capture_default_str();
  cmd->add_flag("--no-report", args->no_report, "Do not write OUT/report.html and OUT/figures/ (hrsg report)");
  cmd->add_flag("--force", args->force, ForceHelp("replay"));
  cmd->add_flag("--quiet", args->quiet, "No progress lines on stderr (errors and warnings still print)");
  // --kpi-start-s is a time on the recording's own axis, which may be Unix
  // time (1.7e9 s in 2024) or start below 0: any time up to +-1e10 s (year
  // 2286). --kpi-from: its older name, kept so that scripts keep working (an
  // option of its own, so that --help shows each with its range).
  auto* kpi_start = cmd->add_option("--kpi-start-s", args->from,
                                    "KPIs from this time on [s] (default: the recorded run's, from its manifest.json; "
                                    "else 0, with a warning)")
                        ->check(Number(-1e10, 1e10, "s"));
  auto* kpi_from = cmd->add_option("--kpi-from", args->from, "Old name of --kpi-start-s")
                       ->check(Number(-1e10, 1e10, "s"))
                       ->excludes(kpi_start);
  cmd->add_option("--manifest", args->manifest,
                  "The recorded run's manifest.json, for its KPI window (default: manifest.json beside DATA when "
                  "DATA is a run folder's timeseries.csv)")
      ->check(CLI::ExistingFile);
  // --band: a scenario's kpi.band_c range.
  auto* band = cmd->add_option("--band", args->band, "Settling band [C] (default: the recorded run's, else 1)")
                   ->check(Number(0.0, 50.0, "C", Ends::kAboveLo));
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  auto fallback = std::make_shared<FallbackOptions>();
  AddFallbackOptions(cmd, fallback);
  cmd->callback([args, fallback, models, kpi_start, kpi_from, band] {
    supervisor::ReplayOptions opt;
    opt.columns = ParseColumnOption(args->columns, supervisor::DefaultReplayColumns(), "replay");
    opt.time_format = supervisor::ParseTimeFormat(args->time_format);
    if (!args->policy_file.empty()) opt.supervisor = scenarios::LoadPolicyFile(args->policy_file);
    opt.policy = supervisor::ResolvePolicyName(args->policy, opt.supervisor);
    opt.supervisor.models = models->Over(opt.supervisor.models);  // option > policy file
    opt.out_dir = args->out;
    opt.gaps = supervisor::ParseGapPolicy(args->gaps);
    opt.estimator_model = args->model;
    opt.dt_s = args->dt;
    opt.seed = args->seed;
    opt.setpoint_c = args->setpoint;
    // The KPI window: the option, else the recorded run's manifest, else a
    // guess (warned below with the replay's other warnings).
    const bool start_given = kpi_start->count() + kpi_from->count() > 0;
    const supervisor::ReplayKpiWindow window = supervisor::ResolveReplayKpiWindow(
        args->data, args->manifest, start_given ? std::optional<double>(args->from) : std::nullopt,
        band->count() ? std::optional<double>(args->band) : std::nullopt);
    opt.kpi = window.kpi;
    opt.kpi_window = window.source;
    opt.fallback = fallback->Spec();  // the flags over the fallback file's table
    // A run folder and its report, as run's; the data file is never removed
    // (a replay may read DIR/timeseries.csv of its own --out).
    static const formats::OutputSpec own{
        .command = "replay", .includes = {&supervisor::RunFolderOutputs(), &studies::ReportOutputs()}};
    PrepareOutFolder(args->out, own, args->force, {args->data});
    // Rows replayed so far, on stderr (a stream's length is not known ahead).
    const auto progress = studies::StderrProgress("replay", "rows", args->quiet);
    if (progress) {
      progress->Start(0);
      opt.progress = [p = progress.get()](long done, long total) { p->Set(done, total); };
    }
    const auto r = supervisor::ReplayRecording(args->data, opt);
    if (progress) progress->Finish();
    std::cout << supervisor::KpiTable({r});
    const auto& q = *r.replay;
    for (const auto& w : q.warnings) std::cerr << "hrsg: warning: " << w << "\n";
    std::cout << "KPIs from t = " << opt.kpi.from_s << " s (" << window.source
              << (window.source == "manifest" ? " " + window.manifest_path : std::string()) << "); leak: "
              << supervisor::FaultVerdict(r.fault) << "; estimator at " << q.estimator_period_s << " s, rejected "
              << q.estimator_rejected_steps << " of " << q.estimator_offered_steps << " valid steps\n";
    std::cout << "replayed " << q.rows << " rows as " << q.steps << " steps: " << q.rejected_rows << " rejected rows, "
              << q.gaps << " gaps (" << q.gap_steps << " steps), " << q.invalid_cells << " invalid cells; wrote "
              << args->out << "\n";
    if (!args->no_report) std::cout << "wrote " << studies::WriteReport(args->out).html.string() << "\n";
  });
}

}  // namespace hrsg::apps
