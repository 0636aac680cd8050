#include "live/serve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <system_error>
#include <thread>

#include "estimators/input_quality.h"
#include "live/registers.h"
#include "plant/truth_plant.h"
#include "supervisor/run_log.h"

namespace hrsg::live {
namespace {

using Clock = std::chrono::steady_clock;
using Seconds = std::chrono::duration<double>;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The published roles, in register order.
const std::vector<std::string>& ServedRoles() {
  static const std::vector<std::string> roles{"t", "y", "x2", "t_in", "tgt", "steam_flow", "u", "r"};
  return roles;
}

/// int16 scales [unit per count], each with the range it spans (+-32767 counts):
/// temperatures 0.025 degC (+-819 degC, above the exhaust's 750 degC limit;
/// 0.0125 degC quantisation, finer than a thermocouple transmitter's usual
/// 0.1 degC resolution), flows 0.01 kg/s (+-327 kg/s, the steam flow's
/// limit is 180), the valve command 0.0001 kg/s (+-3.3 kg/s, the valve's
/// range is 0..2). The clock a uint32 of 0.01 s: 497 days, any control
/// period that is a multiple of 10 ms exact.
constexpr double kTemperatureScaleC = 0.025;
constexpr double kFlowScaleKgS = 0.01;
constexpr double kValveScaleKgS = 0.0001;
constexpr double kClockScaleS = 0.01;

/// The value whose encoding is the type's most negative raw value (the most
/// positive for unsigned types): what a sample without a value is written as.
double NoValue(const Tag& tag) {
  double raw = 0.0;
  switch (tag.type) {
    case ValueType::kInt16: raw = -32768.0; break;
    case ValueType::kInt32: raw = -2147483648.0; break;
    case ValueType::kUint16: raw = 65535.0; break;
    case ValueType::kUint32: raw = 4294967295.0; break;
    case ValueType::kFloat32: return kNaN;
  }
  return raw * tag.scale + tag.offset;
}

/// Sleeps until `until`, in slices of at most 20 ms so that `stop` is seen.
void SleepUntil(Clock::time_point until, const std::atomic<bool>* stop) {
  while (true) {
    if (stop != nullptr && stop->load()) return;
    const auto now = Clock::now();
    if (now >= until) return;
    std::this_thread::sleep_for(std::min<Clock::duration>(until - now, std::chrono::milliseconds(20)));
  }
}

/// The folder `path` is to be written in (the tag map may go into OUT, which
/// the run creates only later). @throws std::runtime_error naming it.
void CreateParent(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (parent.empty()) return;
  std::error_code ec;
  std::filesystem::create_directories(parent, ec);
  if (ec) throw std::runtime_error("cannot create " + parent.string() + ": " + ec.message());
}

void RemoveQuietly(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  std::filesystem::remove(path, ec);
}

}  // namespace

const char* ToString(ServeRegisterType t) { return t == ServeRegisterType::kFloat32 ? "float32" : "int16"; }

ServeRegisterType ParseServeRegisterType(const std::string& name) {
  if (name == "float32") return ServeRegisterType::kFloat32;
  if (name == "int16") return ServeRegisterType::kInt16;
  throw std::invalid_argument("unknown register type '" + name + "' (known: float32, int16)");
}

TagMap ServeTagMap(ServeRegisterType type, const scenarios::Scenario& sc, const std::string& origin) {
  // The plausible ranges are the loop's own input check's (the same noise
  // figures do not move them: only the rate allowances depend on noise).
  const estimators::InputQualityConfig q = estimators::DefaultInputQualityConfig(
      sc.sensors.temperature_noise_sd_c, sc.sensors.exhaust_noise_sd_c, sc.sensors.flow_noise_sd_kg_s);
  auto range = [&](estimators::Channel c) { return q.channels[static_cast<size_t>(c)]; };
  const plant::ValveParams valve = plant::TruthPlant().valve();
  TagMap map;
  map.origin = origin;
  int address = 0;
  for (const std::string& role : ServedRoles()) {
    Tag tag;
    tag.role = role;
    tag.unit_id = 1;
    tag.table = RegisterTable::kHolding;
    tag.unit = RoleUnit(role);
    double scale = kTemperatureScaleC;
    if (role == "t") {
      tag.min = 0.0;
      tag.max = sc.duration_s;
      scale = kClockScaleS;
    } else if (role == "y" || role == "r") {
      tag.min = range(estimators::Channel::kY).min;
      tag.max = range(estimators::Channel::kY).max;
    } else if (role == "x2") {
      tag.min = range(estimators::Channel::kX2).min;
      tag.max = range(estimators::Channel::kX2).max;
    } else if (role == "t_in") {
      tag.min = range(estimators::Channel::kTin).min;
      tag.max = range(estimators::Channel::kTin).max;
    } else if (role == "tgt") {
      tag.min = range(estimators::Channel::kTgt).min;
      tag.max = range(estimators::Channel::kTgt).max;
    } else if (role == "steam_flow") {
      tag.min = range(estimators::Channel::kSteamFlow).min;
      tag.max = range(estimators::Channel::kSteamFlow).max;
      scale = kFlowScaleKgS;
    } else {  // u
      tag.min = valve.u_min_kg_s;
      tag.max = valve.u_max_kg_s;
      scale = kValveScaleKgS;
    }
    if (type == ServeRegisterType::kFloat32) {
      tag.type = ValueType::kFloat32;
    } else {
      tag.type = role == "t" ? ValueType::kUint32 : ValueType::kInt16;
      tag.scale = scale;
    }
    tag.address = address;
    address += tag.RegisterCount();
    map.tags[role] = tag;
  }
  return map;
}

std::vector<std::uint16_t> EncodeSample(const TagMap& map, const std::map<std::string, double>& values) {
  int size = 0;
  for (const auto& [role, tag] : map.tags) size = std::max(size, tag.address + tag.RegisterCount());
  std::vector<std::uint16_t> regs(static_cast<size_t>(size), 0);
  for (const auto& [role, tag] : map.tags) {
    const auto it = values.find(role);
    const double v = it != values.end() && std::isfinite(it->second) ? it->second : NoValue(tag);
    const std::vector<std::uint16_t> words = EncodeTag(tag, v);
    std::copy(words.begin(), words.end(), regs.begin() + tag.address);
  }
  return regs;
}

ServeResult RunServe(const scenarios::Scenario& sc, const ServeOptions& options) {
  if (!(options.speed >= 1.0) || !std::isfinite(options.speed))
    throw std::invalid_argument("serve: speed must be a finite number >= 1");
  if (!(options.linger_s >= 0.0) || !std::isfinite(options.linger_s))
    throw std::invalid_argument("serve: linger_s must be a finite number >= 0");
  if (options.tags_out.empty()) throw std::invalid_argument("serve: a path for the tag map is required");

  const TagMap map = ServeTagMap(options.register_type, sc, options.tags_out);
  int registers = 0;
  for (const auto& [role, tag] : map.tags) registers = std::max(registers, tag.address + tag.RegisterCount());
  // The map first, so that a client that finds the port also finds the map.
  CreateParent(options.tags_out);
  supervisor::WriteFileAtomically(options.tags_out, FormatTagMap(map));

  ServeResult res;
  std::unique_ptr<ModbusServer> server;
  try {
    ModbusServerOptions so;
    so.address = options.bind_address;
    so.port = options.port;
    so.holding_registers = registers;
    so.lockstep = options.lockstep;
    server = std::make_unique<ModbusServer>(so);
  } catch (...) {
    RemoveQuietly(options.tags_out);  // no map of a unit that is not served
    throw;
  }
  res.port = server->port();
  // Until sample 0: every register "no value" (NaN, or the integer type's
  // extreme), never zeros that would read as a sample at t = 0.
  server->Publish(EncodeSample(map, {}), {}, /*fresh=*/false);
  try {
    auto write_port_file = [&] {
      if (options.port_file.empty()) return;
      CreateParent(options.port_file);
      supervisor::WriteFileAtomically(options.port_file, std::to_string(res.port) + "\n");
    };
    // --wait-client: the port file once sample 0 is there, so that a client
    // that waits for the file never reads the registers before it.
    const bool port_after_sample_0 = options.wait_for_client || options.lockstep;
    if (!port_after_sample_0) write_port_file();
    if (options.on_listening) options.on_listening(res.port);

    const std::vector<std::uint16_t> no_input;
    const Seconds period(sc.dt_s / options.speed);
    Clock::time_point t0{};
    supervisor::RunOptions run = options.run;
    run.on_step = [&, user = options.run.on_step](const supervisor::StepTrace& s) {
      if (user) user(s);
      const plant::Measurements& m = *s.measurements;
      const std::map<std::string, double> values{{"t", s.t_s},
                                                 {"y", m.y_c},
                                                 {"x2", m.x2_c},
                                                 {"t_in", m.t_in_c},
                                                 {"tgt", m.t_gt_c},
                                                 {"steam_flow", m.steam_flow_kg_s},
                                                 {"u", s.out->u_kg_s},
                                                 {"r", s.setpoint_c}};
      const std::vector<std::uint16_t> regs = EncodeSample(map, values);
      Clock::time_point now = Clock::now();
      const std::uint64_t number = server->Publish(regs, no_input);
      const long k = res.periods++;
      if (options.lockstep) {  // one step per read: no clock, nothing late
        if (k == 0) write_port_file();
        server->WaitUntilRead(number, options.stop);
        return;
      }
      if (k == 0 && options.wait_for_client) {
        // Sample 0 is there before the client's first read; the grid is
        // placed so that the middle of period k is that read + k P: a client
        // that polls then and every P after reads each sample once.
        write_port_file();
        const auto first_read = server->WaitForRead(options.stop);
        if (!first_read) return;  // stopped: run.stop ends the run after this step
        now = Clock::now();
        t0 = *first_read - std::chrono::duration_cast<Clock::duration>(period * 0.5);
      } else if (k == 0) {
        t0 = now;
      }
      const auto start = t0 + std::chrono::duration_cast<Clock::duration>(period * static_cast<double>(k));
      // Sample 0 of --wait-client was there before the grid: never late.
      const double late_s = k == 0 && options.wait_for_client ? 0.0 : Seconds(now - start).count();
      res.max_late_s = std::max(res.max_late_s, late_s);
      if (late_s > 0.5 * period.count()) ++res.late_periods;
      SleepUntil(t0 + std::chrono::duration_cast<Clock::duration>(period * static_cast<double>(k + 1)), options.stop);
    };
    run.stop = [stop = options.stop] { return stop != nullptr && stop->load(); };
    res.run = supervisor::RunScenario(sc, run);
    server->EndLockstep();  // the last sample, lingering, to every read
    res.interrupted = res.run.steps < sc.steps();
    if (!res.interrupted)
      SleepUntil(Clock::now() + std::chrono::duration_cast<Clock::duration>(Seconds(options.linger_s)), options.stop);
  } catch (...) {
    server.reset();
    RemoveQuietly(options.port_file);
    RemoveQuietly(options.tags_out);
    throw;
  }
  res.counts = server->counts();
  return res;
}

const formats::OutputSpec& ServeFolderOutputs() {
  static const formats::OutputSpec spec{.command = "serve", .includes = {&supervisor::RunFolderOutputs()}};
  return spec;
}

}  // namespace hrsg::live
