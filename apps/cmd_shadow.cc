// hrsg shadow --source modbus://HOST:PORT --tags TAGS.toml --out DIR: the
// control loop in shadow mode beside a running unit (docs/live.md).
#include <signal.h>

#include <atomic>
#include <iostream>

#include "apps/commands.h"
#include "apps/fallback_options.h"
#include "apps/model_options.h"
#include "apps/out_folder.h"
#include "live/modbus_source.h"
#include "live/shadow.h"
#include "live/tag_map.h"
#include "scenarios/scenario.h"
#include "supervisor/runner.h"

namespace hrsg::apps {
namespace {

/// Set by SIGINT and SIGTERM: the run finishes its period and commits.
/// A lock-free atomic store is async-signal-safe.
std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void ShadowOnStopSignal(int) { g_stop.store(true); }

/// SIGINT and SIGTERM set g_stop (sigaction, no SA_RESTART: a sleeping poll
/// wakes as soon as the system lets it).
void InstallStopHandlers() {
  struct sigaction sa {};
  sa.sa_handler = ShadowOnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace

void RegisterShadow(CLI::App& app) {
  struct Args {
    std::string source, tags, out, policy, policy_file, model{"truth"};
    double dt{1.0}, speed{1.0}, duration{0.0}, setpoint{515.0}, from{0.0}, band{1.0};
    double status_minutes{10.0}, snapshot_minutes{10.0}, snapshot_window_minutes{60.0}, timeout{0.0};
    double rotate_hours{0.0}, rotate_mb{0.0};
    std::uint64_t seed{0};
    bool force{false}, quiet{false};
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("shadow", "Run the estimator and every tuner in shadow mode beside a live unit "
                                           "(read-only Modbus TCP; nothing is actuated)");
  SetExample(cmd, "hrsg shadow --source modbus://127.0.0.1:5020 --tags tags.toml --out out/shadow");
  cmd->add_option("--source", args->source, "The unit: modbus://HOST[:PORT] (port 502 by default)")
      ->required()
      ->transform(Trimmed());
  cmd->add_option("--tags", args->tags, "Tag map (TOML, docs/live.md \"Tag map\")")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--policy", args->policy, "Policy whose choice is recorded (default: the policy file's, else fixed:pi)")
      ->transform(Trimmed());
  cmd->add_option("--policy-file", args->policy_file,
                  "TOML file with a [supervisor] table: the policy and its parameters (docs/scenarios.md)");
  cmd->add_option("--dt", args->dt, "Control period [s]")->check(Number(0.0, 60.0, "s", Ends::kAboveLo))->capture_default_str();
  cmd->add_option("--speed", args->speed,
                  "Clock acceleration, >= 1 (the period in wall time is dt/speed; a test unit such as hrsg serve "
                  "runs as fast); 0: unpaced, for lock-step test servers only")
      ->check(Number(0.0, 1e6, "x"))
      ->capture_default_str();
  cmd->add_option("--duration-s", args->duration, "Unit time to run [s] (0: until SIGINT or SIGTERM)")
      ->check(Number(0.0, 1e9, "s"))
      ->capture_default_str();
  cmd->add_option("--setpoint", args->setpoint, "Setpoint [C] when the tag map has no r tag")
      ->check(Number(300.0, 600.0, "C"))
      ->capture_default_str();
  cmd->add_option("--status-minutes", args->status_minutes, "Unit time between status lines on stderr [min] (0: none)")
      ->check(Number(0.0, 1e6, "min"))
      ->capture_default_str();
  cmd->add_option("--snapshot-minutes", args->snapshot_minutes,
                  "Unit time between OUT/kpis.snapshot.json writes [min] (0: none)")
      ->check(Number(0.0, 1e6, "min"))
      ->capture_default_str();
  cmd->add_option("--snapshot-window-minutes", args->snapshot_window_minutes,
                  "The snapshot's rolling KPI window [min], up to 30 days")
      ->check(Number(0.0, 43200.0, "min", Ends::kAboveLo))
      ->capture_default_str();
  cmd->add_option("--rotate-hours", args->rotate_hours,
                  "Start new timeseries/events files every H hours of unit time (0: never; docs/logging.md \"Rotation\")")
      ->check(Number(0.0, 1e5, "h"))
      ->capture_default_str();
  cmd->add_option("--rotate-mb", args->rotate_mb, "Start a new log file once one reaches this size [MiB] (0: never)")
      ->check(Number(0.0, 1e6, "MiB"))
      ->capture_default_str();
  cmd->add_option("--timeout-s", args->timeout,
                  "Response timeout of one Modbus request [s] (default: the tag map's, else 0.5)")
      ->check(Number(0.0, 60.0, "s", Ends::kAboveLo));
  cmd->add_option("--estimator-model", args->model, "Estimator calibration: truth or reduced")
      ->transform(Trimmed())
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of the learning tuners")
      ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
      ->capture_default_str();
  cmd->add_option("--kpi-start-s", args->from, "KPIs from this unit time on [s]")
      ->check(Number(0.0, 1e10, "s"))
      ->capture_default_str();
  cmd->add_option("--band", args->band, "Settling band [C]")
      ->check(Number(0.0, 50.0, "C", Ends::kAboveLo))
      ->capture_default_str();
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  auto fallback = std::make_shared<FallbackOptions>();
  AddFallbackOptions(cmd, fallback);
  cmd->add_flag("--force", args->force, ForceHelp("shadow"));
  cmd->add_flag("--quiet", args->quiet, "No status lines on stderr (errors and warnings still print)");
  cmd->callback([args, fallback, models] {
    if (args->speed > 0.0 && args->speed < 1.0) throw CLI::ValidationError("--speed must be 0 (unpaced) or >= 1");
    // The source and the tag map, checked before anything connects or is written.
    live::ModbusEndpoint endpoint;
    try {
      endpoint = live::ParseModbusUrl(args->source);
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(std::string("--source: ") + e.what());
    }
    live::TagMap map;
    try {
      map = live::ParseTagMap(args->tags);
    } catch (const std::runtime_error& e) {
      throw CLI::ValidationError(e.what());  // FILE:LINE: KEY: what is wrong
    }
    live::ShadowOptions opt;
    try {
      live::ShadowInputQuality(map);  // the map's ranges against the loop's
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(e.what());
    }
    if (!args->policy_file.empty()) opt.supervisor = scenarios::LoadPolicyFile(args->policy_file);
    opt.policy = supervisor::ResolvePolicyName(args->policy, opt.supervisor);
    opt.supervisor.models = models->Over(opt.supervisor.models);
    opt.out_dir = args->out;
    opt.estimator_model = args->model;
    opt.seed = args->seed;
    opt.setpoint_c = args->setpoint;
    opt.kpi = {.from_s = args->from, .band_c = args->band};
    opt.dt_s = args->dt;
    opt.speed = args->speed;
    opt.duration_s = args->duration;
    opt.status_interval_s = args->status_minutes * 60.0;
    opt.snapshot_interval_s = args->snapshot_minutes * 60.0;
    opt.snapshot_window_s = args->snapshot_window_minutes * 60.0;
    opt.rotate_interval_s = args->rotate_hours * 3600.0;
    opt.rotate_bytes = static_cast<std::uint64_t>(args->rotate_mb * 1048576.0);
    if (opt.rotate_interval_s > 0.0 && opt.rotate_interval_s < opt.dt_s)
      throw CLI::ValidationError("--rotate-hours must be 0 or at least one period (--dt)");
    opt.source_url = args->source;
    opt.tags_path = args->tags;
    opt.fallback = fallback->Spec();  // the flags over the fallback file's table
    if (!args->quiet) opt.status = [](const std::string& line) { std::cerr << line << std::endl; };
    live::ModbusSourceOptions so;
    so.timeout_s = args->timeout > 0.0 ? args->timeout : map.connection.timeout_s;
    PrepareOutFolder(args->out, live::ShadowFolderOutputs(), args->force, {args->tags});
    std::unique_ptr<live::LiveSource> source = live::MakeModbusSource(endpoint, map, so);
    g_stop = false;
    opt.stop = &g_stop;
    InstallStopHandlers();
    const live::ShadowResult r = live::RunShadow(*source, map, opt);
    const live::ShadowStats& s = r.stats;
    if (s.steps == 0)
      std::cerr << "hrsg: warning: no complete sample was read from " << args->source << " in " << s.periods
                << " periods: the logs hold no row\n";
    std::cout << supervisor::KpiTable({r.run});
    std::cout << "shadow of " << args->source << ": " << s.steps << " steps (" << s.unit_time_s << " s of unit time in "
              << s.wall_time_s << " s), " << s.waiting_periods << " waiting, " << s.late_periods << " late, "
              << s.missed_periods << " missed periods; " << r.source.reconnects << " reconnects, " << s.source_events
              << " source events; ended by " << (s.stopped ? "signal" : "duration") << "; wrote " << args->out << "\n";
  });
}

}  // namespace hrsg::apps
