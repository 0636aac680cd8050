#pragma once
/// @file A read-only Modbus TCP server on libmodbus (docs/live.md "hrsg
/// serve"): the simulated unit's side of a hardware-in-the-loop test.
///
/// The owner publishes register values between requests (Publish: a whole
/// sample at once, under a mutex, so that no read sees half of one); the
/// server answers reads of holding (0x03) and input (0x04) registers from
/// the last published sample, and every other function, every write above
/// all, with the exception ILLEGAL FUNCTION: a simulated unit is read-only
/// to its clients, as the unit is to the shadow. Every request is counted by
/// function code. Clients may connect, drop (mid-request too) and send
/// garbage: the server closes that connection and serves the others.
///
/// Threads: the server runs select(2) over the listening socket and its
/// clients in a thread of its own; Publish only copies the registers into a
/// staging buffer under the mutex (the server copies them out before each
/// reply), so the simulation never waits for a client.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

namespace hrsg::live {

struct ModbusServerOptions {
  /// IPv4 address to bind, dotted ("127.0.0.1": loopback only, the default; a
  /// unit's simulation is not served beyond the machine unless asked).
  std::string address{"127.0.0.1"};
  int port{0};                ///< TCP port; 0: an ephemeral port (ModbusServer::port() says which)
  int holding_registers{0};   ///< size of the holding table, from address 0 (0..65536)
  int input_registers{0};     ///< size of the input table, from address 0 (0..65536)
  /// Clients served at once; a connection beyond is accepted and closed at
  /// once (counted as refused). 32: a HIL bench has one or two.
  int max_clients{32};
  /// How long a request that has begun may take to arrive whole [s]: a
  /// client that stops mid-request is dropped after it (libmodbus's byte
  /// timeout). 0.5 s: libmodbus's default.
  double byte_timeout_s{0.5};
  /// Lock-step (`hrsg serve --lockstep`, one reader): each read is answered
  /// with a sample no earlier read was answered with; a read that finds the
  /// newest sample already read waits for the next Publish (up to
  /// lockstep_timeout_s, then it is answered with the old one). Off: every
  /// read gets the newest sample at once.
  bool lockstep{false};
  /// 10 s: far above a step's cost (ms), so it acts only if the owner died.
  double lockstep_timeout_s{10.0};
};

/// What the server has seen (counters since it started).
struct ModbusServerCounts {
  std::map<int, long> requests_by_function;  ///< function code -> whole requests received
  long reads_answered{0};       ///< 0x03/0x04 answered (with data or ILLEGAL DATA ADDRESS)
  long refused_functions{0};    ///< requests answered ILLEGAL FUNCTION (writes and everything else)
  long connections{0};          ///< connections accepted
  long refused_connections{0};  ///< connections closed at once: max_clients reached
  long dropped_connections{0};  ///< connections closed on a receive error: the client closed, timed out or sent garbage
  int clients{0};               ///< connected now
};

/// Modbus function codes that write (0x05, 0x06, 0x0F, 0x10, 0x16, 0x17):
/// what a read-only server must refuse and a test counts.
bool IsWriteFunction(int function_code);

class ModbusServer {
 public:
  /// Binds and listens, then starts the server thread. Every register is 0
  /// until the first Publish.
  /// @throws std::runtime_error "cannot listen on ADDRESS:PORT: REASON" (an
  ///   address in use, one that is not this machine's, not an IPv4 address).
  explicit ModbusServer(const ModbusServerOptions& options);
  /// Stops the thread, closes every connection and the listening socket.
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  /// The bound port (getsockname of the listening socket: port 0's choice).
  int port() const { return port_; }
  const std::string& address() const { return options_.address; }

  /// Replaces both tables at once with `holding` and `input` (each exactly
  /// the size given at construction) and returns the sample's number (1,
  /// 2, ...). `fresh` false: the values are no sample (a placeholder before
  /// the first one), which a lock-step read does not wait for nor count.
  /// @throws std::invalid_argument if a size differs.
  std::uint64_t Publish(std::span<const std::uint16_t> holding, std::span<const std::uint16_t> input,
                        bool fresh = true);
  /// Blocks until a read has been answered with sample `number` or a later
  /// one, or `stop` becomes true (checked every 20 ms); true if it was.
  bool WaitUntilRead(std::uint64_t number, const std::atomic<bool>* stop) const;
  /// Ends lock-step: waiting reads are answered at once, later ones too.
  void EndLockstep();

  ModbusServerCounts counts() const;
  /// Blocks until a read (0x03/0x04) is answered after this call's start,
  /// or `stop` becomes true (checked every 20 ms). The steady-clock time the
  /// read was received at, or nullopt if stopped.
  std::optional<std::chrono::steady_clock::time_point> WaitForRead(const std::atomic<bool>* stop) const;

 private:
  void Serve();
  void Accept();
  /// One request from the client on `fd`; false: that connection is to be closed.
  bool Answer(int fd);
  void CloseClient(size_t i);

  ModbusServerOptions options_;
  int port_{0};
  struct Context;  // libmodbus context and mapping (modbus_t, modbus_mapping_t)
  std::unique_ptr<Context> ctx_;
  int listen_fd_{-1};
  int wake_pipe_[2]{-1, -1};  // the destructor writes a byte: select returns at once
  std::vector<int> clients_;

  mutable std::mutex mutex_;  // guards staged_*, counts_, published_
  std::vector<std::uint16_t> staged_holding_, staged_input_;
  std::uint64_t published_{0};  // Publish calls; the server copies staged_* when it changed
  std::uint64_t copied_{0};     // the sample in the mapping
  std::uint64_t answered_{0};   // the newest sample a read was answered with (or the placeholder)
  bool lockstep_{false};
  std::condition_variable published_cv_;  // notified by Publish and EndLockstep
  ModbusServerCounts counts_;
  std::chrono::steady_clock::time_point last_read_{};  // when the newest read was received
  mutable std::condition_variable read_answered_;      // notified after each read

  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

}  // namespace hrsg::live
