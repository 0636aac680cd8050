#pragma once
/// @file `hrsg serve` (docs/live.md "hrsg serve"): the simulated unit as a
/// Modbus TCP server, for hardware-in-the-loop tests of `hrsg shadow` and of
/// anything else that reads a unit over Modbus.
///
/// RunServe runs the scenario's truth plant under the incumbent controller
/// (supervisor::RunScenario: the same outputs as `hrsg run` of that scenario
/// and policy, bit for bit) and, every control period, publishes what the DCS
/// sees in holding registers (ModbusServer): the measurements (the sensors'
/// outputs, noise and the scenario's sensor faults included, as
/// timeseries.csv logs them), the DCS's valve command u (the applied
/// command), the setpoint r and the unit's sample clock t. ServeTagMap says
/// where each sits, in the format `hrsg shadow --tags` reads.
///
/// Timing contract: the sample of step k (and its t = k dt) is published
/// before the server sleeps to step k+1; period k of the wall clock is
/// [t0 + k P, t0 + (k+1) P), P = dt / speed, t0 the publication of sample 0
/// (steady clock). A client that polls in the middle of each period reads
/// each sample once. A step that is published after the middle of its period
/// is late (counted, ServeResult::late_periods); no step is ever skipped: the
/// plant's time is the scenario's, only the wall clock slips.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "live/modbus_server.h"
#include "live/tag_map.h"
#include "scenarios/scenario.h"
#include "supervisor/runner.h"

namespace hrsg::live {

/// How the published values are encoded (`--register-type`).
enum class ServeRegisterType {
  /// Every value a float32 (big-endian word order, 2 registers): the sample
  /// clock is exact, the measurements within half a float ulp.
  kFloat32,
  /// The measurements, u and r int16 scaled (ServeTagMap gives each scale:
  /// temperatures 0.025 degC, flows 0.01 kg/s, u 0.0001 kg/s); the clock t a
  /// uint32 of 0.01 s (int16 would wrap after 9 hours).
  kInt16,
};
/// "float32", "int16".
const char* ToString(ServeRegisterType t);
/// @throws std::invalid_argument naming the known types.
ServeRegisterType ParseServeRegisterType(const std::string& name);

/// The tag map of what RunServe publishes: holding registers of unit id 1
/// from address 0, in the order t, y, x2, t_in, tgt, steam_flow, u, r, with
/// no gap; each role's plausible range the loop's input check's
/// (estimators::DefaultInputQualityConfig), u's the valve's command range
/// [u_min, u_max], t's [0, the scenario's duration]. `origin` names the map
/// in messages (the --tags-out path).
TagMap ServeTagMap(ServeRegisterType type, const scenarios::Scenario& scenario, const std::string& origin);

/// The registers of one sample under `map` (holding table, from address 0,
/// as many as the map covers). A value that is not finite (a channel with no
/// sample this step: the scenario's dropout) is written as NaN in float32
/// and as the type's minimum in the integer types, which is outside every
/// role's plausible range, so a reader sees it refused either way.
std::vector<std::uint16_t> EncodeSample(const TagMap& map, const std::map<std::string, double>& values_by_role);

struct ServeOptions {
  /// The run: policy (default fixed:pi, the DCS's PI), plant, out_dir (the
  /// run's outputs), the supervisor spec; its on_step and stop are RunServe's.
  supervisor::RunOptions run;
  std::string bind_address{"127.0.0.1"};  ///< loopback unless told otherwise
  int port{0};                            ///< 0: ephemeral (port_file says which)
  /// Unit time per wall time (>= 1): the period is dt / speed. 1: real time.
  double speed{1.0};
  ServeRegisterType register_type{ServeRegisterType::kFloat32};
  std::string tags_out;    ///< the tag map's path (written before listening); required
  /// Empty: none; else the bound port and a newline, written once listening
  /// (with wait_for_client: once sample 0 is published).
  std::string port_file;
  /// After the scenario ends: keep serving the last sample this long [s,
  /// wall], so that a client can read the end. 0: stop at once.
  double linger_s{0.0};
  /// `--wait-client`: sample 0 is published (then the port file written),
  /// the run waits for the first read after it, and the period grid is
  /// placed so that the middle of period k is that read's time + k P (t0 =
  /// first read - P/2): a client that polls on connecting and every P after
  /// (hrsg shadow) reads each sample once, from sample 0. A stop while
  /// waiting ends the run after step 0 (interrupted, nothing served).
  bool wait_for_client{false};
  /// `--lockstep` (one reader): each read is answered with the next sample
  /// and the run advances one step per read (ModbusServerOptions::lockstep);
  /// no clock, `speed` unused: a HIL test then reads every sample exactly
  /// once however loaded the machine is. The port file comes once sample 0
  /// is published. Lingering serves the last sample to every read.
  bool lockstep{false};
  /// Set (by a signal handler) to stop: the run ends after the current step
  /// with its logs committed, lingering is cut short. May be null.
  const std::atomic<bool>* stop{nullptr};
  /// Called once the server listens (the bound port), before the first step.
  std::function<void(int)> on_listening;
};

struct ServeResult {
  supervisor::RunResult run;
  int port{0};
  long periods{0};         ///< samples published
  long late_periods{0};    ///< published after the middle of their period
  double max_late_s{0.0};  ///< largest publication delay past the start of a period [s, wall]
  bool interrupted{false}; ///< ended by ServeOptions::stop before the scenario's end
  ModbusServerCounts counts;
};

/// Runs the scenario served over Modbus (see the file comment).
/// @throws std::runtime_error if the tag map cannot be written or the
///   address cannot be bound (nothing run then, and the tag map removed);
///   whatever RunScenario throws (the tag map and port file removed);
///   std::invalid_argument for a speed below 1 or a negative linger.
ServeResult RunServe(const scenarios::Scenario& scenario, const ServeOptions& options);

/// What RunServe writes into the run folder: the run's outputs.
const formats::OutputSpec& ServeFolderOutputs();

}  // namespace hrsg::live
