#pragma once
/// @file The pymodbus test server of the live tests (tests/live/
/// modbus_test_server.py, docs/live.md "Test server") as a C++ object: the
/// constructor starts it (fork/exec of /usr/bin/python3) on 127.0.0.1 and
/// waits until it listens; the destructor stops it. A recorded run is served
/// in lock-step: each read of the y register advances one row.

#include <sys/types.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace hrsg::test_support {

/// What the server counted (its --counts-file).
struct ModbusServerCounts {
  std::map<int, std::uint64_t> by_function;  ///< requests by Modbus function code
  std::uint64_t requests{0};                 ///< all requests
  std::int64_t row{-1};                      ///< the record row served last (-1: none yet)
  /// Requests of any function but 0x03 and 0x04 (writes among them).
  std::uint64_t NonReads() const;
};

class ModbusTestServer {
 public:
  /// Starts the server for `record` (a timeseries.csv) encoded by `tags` (a
  /// tag map), with `args` more options of the script (faults: e.g.
  /// {"--stall-at-row", "5", "--stall-s", "2"}). `port` 0: an ephemeral
  /// port. Its port file, counts file and log (stdout + stderr) go to
  /// `scratch` (which must exist) under names with `name` in them.
  /// @throws std::runtime_error (with the log) if it does not listen within 15 s.
  ModbusTestServer(const std::filesystem::path& record, const std::filesystem::path& tags,
                   const std::filesystem::path& scratch, std::vector<std::string> args = {}, int port = 0,
                   const std::string& name = "server");
  ~ModbusTestServer();
  ModbusTestServer(const ModbusTestServer&) = delete;
  ModbusTestServer& operator=(const ModbusTestServer&) = delete;

  int port() const { return port_; }
  /// "modbus://127.0.0.1:PORT", what `hrsg shadow --source` takes.
  std::string url() const;
  /// SIGKILL, as a crash: no goodbye to the clients (counts as last written).
  void Kill();
  /// SIGTERM and wait for the exit (SIGKILL after 5 s).
  void Stop();
  /// True while the process runs (it exits by itself after the last row).
  bool Running();
  /// Waits up to `timeout_s` for the process to exit by itself; true if it did.
  bool WaitExit(double timeout_s);
  /// The counts file as last written. @throws std::runtime_error if unreadable.
  ModbusServerCounts Counts() const;
  /// The server's stdout and stderr so far.
  std::string Log() const;

 private:
  void Reap(int sig, double timeout_s);
  pid_t pid_{-1};
  int port_{0};
  std::filesystem::path port_file_, counts_file_, log_file_;
};

/// Writes a record the server can serve: `rows` rows of the replay's columns
/// (t_s, r_c, y_meas_c, x2_meas_c, t_in_meas_c, tgt_meas_c,
/// steam_flow_meas_kg_s, u_cmd_kg_s; supervisor/record_reader.h), t_s = 0, 1,
/// 2, ... and the others smooth, plausible signals with seeded noise (inside
/// the ranges of data/live/example_tags.toml).
void WriteSyntheticRecord(const std::filesystem::path& path, int rows, std::uint64_t seed);

/// The path of tests/live/modbus_test_server.py in the source tree.
std::filesystem::path ModbusTestServerScript();

}  // namespace hrsg::test_support
