// hrsg serve --scenario SC --modbus HOST:PORT --tags-out TAGS.toml --out DIR [--speed N] ...
// The simulated unit as a Modbus TCP server (live/serve.h, docs/live.md "hrsg serve").
#include <arpa/inet.h>

#include <atomic>
#include <csignal>
#include <cstdint>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <system_error>

#include "apps/commands.h"
#include "apps/model_options.h"
#include "apps/out_folder.h"
#include "live/serve.h"
#include "scenarios/scenario.h"
#include "studies/progress.h"
#include "supervisor/runner.h"

namespace hrsg::apps {
namespace {

/// Set by SIGINT and SIGTERM: the run ends after its current step, its logs committed.
std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void OnStopSignal(int) { g_stop.store(true); }

void InstallStopHandlers() {
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking call returns at once
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

/// HOST:PORT with HOST a dotted IPv4 address and PORT 0..65535 (0: ephemeral).
bool SplitEndpoint(const std::string& text, std::string& host, int& port, std::string& why) {
  const size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) {
    why = "'" + text + "' is not HOST:PORT (e.g. 127.0.0.1:5020)";
    return false;
  }
  host = text.substr(0, colon);
  in_addr probe{};
  if (inet_pton(AF_INET, host.c_str(), &probe) != 1) {
    why = "'" + host + "' is not an IPv4 address (dotted, e.g. 127.0.0.1)";
    return false;
  }
  const std::string p = text.substr(colon + 1);
  if (p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos || std::stoi(p) > 65535) {
    why = "'" + p + "' is not a port (0..65535)";
    return false;
  }
  port = std::stoi(p);
  return true;
}

CLI::Validator Endpoint() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        std::string host, why;
        int port = 0;
        return SplitEndpoint(s, host, port, why) ? std::string() : why;
      },
      "HOST:PORT");
}

}  // namespace

void RegisterServe(CLI::App& app) {
  struct Args {
    std::string scenario, modbus, tags_out, out, policy, policy_file, register_type{"float32"}, port_file;
    std::uint64_t seed{0};
    double speed{1.0};
    double linger_s{0.0};
    bool wait_client{false};
    bool lockstep{false};
    bool force{false};
    bool quiet{false};
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand(
      "serve", "Serve a simulated unit over Modbus TCP (read-only) for hardware-in-the-loop tests");
  SetExample(cmd,
             "hrsg serve --scenario scenarios/paper_load_ramp_leak.toml --modbus 127.0.0.1:5020 "
             "--tags-out out/serve/tags.toml --out out/serve --speed 10");
  cmd->add_option("--scenario", args->scenario, "Scenario file (TOML, docs/scenarios.md)")->required();
  cmd->add_option("--modbus", args->modbus,
                  "Address to serve on, HOST:PORT (IPv4; 127.0.0.1 keeps it on this machine; port 0: any free "
                  "port, see --port-file)")
      ->required()
      ->check(Endpoint());
  cmd->add_option("--tags-out", args->tags_out,
                  "Where to write the tag map of the served registers (TOML, the format hrsg shadow --tags reads)")
      ->required();
  cmd->add_option("--out", args->out, "Output folder (timeseries.csv, events.csv, kpis.json, manifest.json)")
      ->required();
  cmd->add_option("--speed", args->speed, "Unit time per wall time: the period is dt/N (1: real time)")
      ->check(Number(1.0, 1e6, "-"))
      ->capture_default_str();
  cmd->add_option("--policy", args->policy,
                  "The unit's controller (default: the policy file's, else the scenario's [supervisor] policy, "
                  "else fixed:pi, the DCS's PI)")
      ->transform(Trimmed());
  cmd->add_option("--policy-file", args->policy_file,
                  "TOML file with a [supervisor] table: the policy and its parameters (docs/scenarios.md)");
  auto* seed_opt = cmd->add_option("--seed", args->seed, "Seed in place of the scenario's own (the sensor noise)");
  seed_opt->check(WholeNumber(0, scenarios::kSeedLimit - 1));
  cmd->add_option("--register-type", args->register_type,
                  "How values are encoded: float32 (2 registers each) or int16 (scaled; the clock a uint32)")
      ->check(CLI::IsMember({"float32", "int16"}))
      ->capture_default_str();
  cmd->add_option("--port-file", args->port_file,
                  "Write the bound port to this file once listening (with port 0)");
  cmd->add_option("--linger-s", args->linger_s,
                  "After the scenario ends, keep serving its last sample this long [s, wall]")
      ->check(Number(0.0, 86400.0, "s"))
      ->capture_default_str();
  cmd->add_flag("--wait-client", args->wait_client,
                "Publish sample 0, then wait for a client's first read (--port-file is written in between): "
                "the periods' middles are that read + k dt/N, so a client polling then and every dt/N after "
                "reads every sample");
  cmd->add_flag("--lockstep", args->lockstep,
                "One step per read, for one client (hrsg shadow --speed 0): each read gets the next sample, "
                "whatever the timing; --speed is not used");
  cmd->add_flag("--force", args->force, ForceHelp("serve"));
  cmd->add_flag("--quiet", args->quiet, "No progress lines on stderr (errors and warnings still print)");
  auto models = std::make_shared<ModelOptions>();
  AddModelOptions(cmd, models);
  cmd->callback([args, seed_opt, models] {
    // The tag map and the port file are serve's own too when they are in OUT.
    formats::OutputSpec own{.command = "serve", .includes = {&live::ServeFolderOutputs()}};
    for (const std::string& file : {args->tags_out, args->port_file}) {
      std::error_code ec;
      const std::filesystem::path p(file);
      if (!file.empty() && std::filesystem::weakly_canonical(std::filesystem::absolute(p).parent_path(), ec) ==
                               std::filesystem::weakly_canonical(std::filesystem::absolute(args->out), ec))
        own.names.push_back(p.filename().string());
    }
    PrepareOutFolder(args->out, own, args->force);
    // A bad scenario or policy file is refused (FILE:LINE) before anything is bound.
    scenarios::Scenario sc = scenarios::LoadScenario(args->scenario);
    if (seed_opt->count() > 0) sc.seed = args->seed;
    live::ServeOptions opt;
    if (!args->policy_file.empty()) opt.run.supervisor = scenarios::LoadPolicyFile(args->policy_file);
    opt.run.policy = supervisor::ResolvePolicyName(args->policy, sc.supervisor.Overlay(opt.run.supervisor));
    opt.run.supervisor.models = models->Over(opt.run.supervisor.models);
    opt.run.out_dir = args->out;
    std::string why;
    SplitEndpoint(args->modbus, opt.bind_address, opt.port, why);  // checked at parse time
    opt.speed = args->speed;
    opt.register_type = live::ParseServeRegisterType(args->register_type);
    opt.tags_out = args->tags_out;
    opt.port_file = args->port_file;
    opt.linger_s = args->linger_s;
    opt.wait_for_client = args->wait_client;
    opt.lockstep = args->lockstep;
    opt.stop = &g_stop;
    const auto progress = studies::StderrProgress("serve", "steps", args->quiet);
    opt.on_listening = [&](int port) {
      if (!args->quiet)
        std::cerr << "serving " << sc.name << " on " << opt.bind_address << ":" << port << " (tags "
                  << args->tags_out << ", speed " << args->speed << ")\n";
      if (progress) progress->Start(0);
    };
    if (progress) opt.run.progress = [p = progress.get()](long done, long total) { p->Set(done, total); };
    InstallStopHandlers();
    const live::ServeResult r = live::RunServe(sc, opt);
    if (progress) progress->Finish();
    std::cout << supervisor::KpiTable({r.run});
    std::cout << "served " << r.periods << " periods on port " << r.port << " (" << r.late_periods
              << " late, latest " << std::fixed << std::setprecision(3) << r.max_late_s << " s past its start)"
              << (r.interrupted ? ", stopped by a signal" : "") << "\n";
    long writes = 0, requests = 0;
    for (const auto& [fc, n] : r.counts.requests_by_function) {
      requests += n;
      if (live::IsWriteFunction(fc)) writes += n;
    }
    std::cout << requests << " requests from " << r.counts.connections << " connections, " << writes
              << " write requests refused\n";
    std::cout << "wrote " << args->out << "/{timeseries.csv,events.csv,kpis.json} and " << args->tags_out << "\n";
  });
}

}  // namespace hrsg::apps
