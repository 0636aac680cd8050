#include "live/modbus_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace hrsg::live {

struct ModbusServer::Context {
  modbus_t* ctx{nullptr};
  modbus_mapping_t* map{nullptr};
  ~Context() {
    if (map != nullptr) modbus_mapping_free(map);
    if (ctx != nullptr) modbus_free(ctx);
  }
};

bool IsWriteFunction(int fc) {
  switch (fc) {
    case 0x05:  // write single coil
    case 0x06:  // write single register
    case 0x0F:  // write multiple coils
    case 0x10:  // write multiple registers
    case 0x16:  // mask write register
    case 0x17:  // write/read multiple registers
      return true;
    default:
      return false;
  }
}

namespace {

std::string Where(const ModbusServerOptions& o) { return o.address + ":" + std::to_string(o.port); }

[[noreturn]] void CannotListen(const ModbusServerOptions& o, const std::string& why) {
  throw std::runtime_error("cannot listen on " + Where(o) + ": " + why);
}

/// The whole seconds and microseconds of a timeout [s].
void SplitSeconds(double s, std::uint32_t& sec, std::uint32_t& usec) {
  const double whole = std::floor(s);
  sec = static_cast<std::uint32_t>(whole);
  usec = static_cast<std::uint32_t>(std::lround((s - whole) * 1e6));
  if (usec >= 1000000U) {
    ++sec;
    usec -= 1000000U;
  }
}

}  // namespace

ModbusServer::ModbusServer(const ModbusServerOptions& options) : options_(options), ctx_(std::make_unique<Context>()) {
  in_addr probe{};
  if (inet_pton(AF_INET, options_.address.c_str(), &probe) != 1)
    CannotListen(options_, "'" + options_.address + "' is not an IPv4 address (dotted, e.g. 127.0.0.1)");
  if (options_.port < 0 || options_.port > 65535) CannotListen(options_, "the port must be 0..65535");
  if (options_.holding_registers < 0 || options_.holding_registers > 65536 || options_.input_registers < 0 ||
      options_.input_registers > 65536)
    throw std::invalid_argument("ModbusServer: a register table holds 0..65536 registers");
  if (options_.max_clients < 1) throw std::invalid_argument("ModbusServer: max_clients must be at least 1");
  if (!(options_.byte_timeout_s > 0.0)) throw std::invalid_argument("ModbusServer: byte_timeout_s must be > 0");

  ctx_->ctx = modbus_new_tcp(options_.address.c_str(), options_.port);
  if (ctx_->ctx == nullptr) CannotListen(options_, modbus_strerror(errno));
  std::uint32_t sec = 0, usec = 0;
  SplitSeconds(options_.byte_timeout_s, sec, usec);
  modbus_set_byte_timeout(ctx_->ctx, sec, usec);
  lockstep_ = options_.lockstep;
  if (options_.lockstep && !(options_.lockstep_timeout_s > 0.0))
    throw std::invalid_argument("ModbusServer: lockstep_timeout_s must be > 0");
  ctx_->map = modbus_mapping_new_start_address(0, 0, 0, 0, 0, static_cast<unsigned>(options_.holding_registers), 0,
                                               static_cast<unsigned>(options_.input_registers));
  if (ctx_->map == nullptr) throw std::runtime_error(std::string("ModbusServer: ") + modbus_strerror(errno));
  staged_holding_.assign(static_cast<size_t>(options_.holding_registers), 0);
  staged_input_.assign(static_cast<size_t>(options_.input_registers), 0);

  listen_fd_ = modbus_tcp_listen(ctx_->ctx, 8);
  if (listen_fd_ < 0) CannotListen(options_, modbus_strerror(errno));
  sockaddr_in bound{};
  socklen_t len = sizeof(bound);
  if (getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&bound), &len) != 0) {
    const std::string why = std::strerror(errno);
    close(listen_fd_);
    CannotListen(options_, why);
  }
  port_ = ntohs(bound.sin_port);
  if (pipe2(wake_pipe_, O_CLOEXEC) != 0) {
    const std::string why = std::strerror(errno);
    close(listen_fd_);
    CannotListen(options_, why);
  }
  thread_ = std::thread([this] { Serve(); });
}

ModbusServer::~ModbusServer() {
  stopping_.store(true);
  const char byte = 1;
  [[maybe_unused]] const ssize_t w = write(wake_pipe_[1], &byte, 1);
  if (thread_.joinable()) thread_.join();
  for (int fd : clients_) close(fd);
  if (listen_fd_ >= 0) close(listen_fd_);
  for (int fd : wake_pipe_)
    if (fd >= 0) close(fd);
  // modbus_free does not close the context's socket: every one was closed above.
  if (ctx_->ctx != nullptr) modbus_set_socket(ctx_->ctx, -1);
}

std::uint64_t ModbusServer::Publish(std::span<const std::uint16_t> holding, std::span<const std::uint16_t> input,
                                    bool fresh) {
  if (holding.size() != staged_holding_.size() || input.size() != staged_input_.size())
    throw std::invalid_argument("ModbusServer::Publish: " + std::to_string(holding.size()) + " holding and " +
                                std::to_string(input.size()) + " input registers given, the tables hold " +
                                std::to_string(staged_holding_.size()) + " and " +
                                std::to_string(staged_input_.size()));
  std::uint64_t number = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    std::copy(holding.begin(), holding.end(), staged_holding_.begin());
    std::copy(input.begin(), input.end(), staged_input_.begin());
    number = ++published_;
    if (!fresh) answered_ = published_;  // nothing to read once
  }
  published_cv_.notify_all();
  return number;
}

bool ModbusServer::WaitUntilRead(std::uint64_t number, const std::atomic<bool>* stop) const {
  std::unique_lock<std::mutex> lock(mutex_);
  while (answered_ < number) {
    if (stop != nullptr && stop->load()) return false;
    read_answered_.wait_for(lock, std::chrono::milliseconds(20));
  }
  return true;
}

void ModbusServer::EndLockstep() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    lockstep_ = false;
  }
  published_cv_.notify_all();
}

ModbusServerCounts ModbusServer::counts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counts_;
}

std::optional<std::chrono::steady_clock::time_point> ModbusServer::WaitForRead(const std::atomic<bool>* stop) const {
  std::unique_lock<std::mutex> lock(mutex_);
  const long before = counts_.reads_answered;
  while (counts_.reads_answered == before) {
    if (stop != nullptr && stop->load()) return std::nullopt;
    read_answered_.wait_for(lock, std::chrono::milliseconds(20));
  }
  return last_read_;
}

void ModbusServer::Serve() {
  while (!stopping_.load()) {
    fd_set readable;
    FD_ZERO(&readable);
    FD_SET(listen_fd_, &readable);
    FD_SET(wake_pipe_[0], &readable);
    int max_fd = std::max(listen_fd_, wake_pipe_[0]);
    for (int fd : clients_) {
      FD_SET(fd, &readable);
      max_fd = std::max(max_fd, fd);
    }
    const int rc = select(max_fd + 1, &readable, nullptr, nullptr, nullptr);
    if (rc < 0) {
      if (errno == EINTR) continue;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));  // not expected: do not spin
      continue;
    }
    if (stopping_.load()) break;
    // Clients first (from the back: CloseClient erases), then new ones.
    for (size_t i = clients_.size(); i-- > 0;)
      if (FD_ISSET(clients_[i], &readable) && !Answer(clients_[i])) CloseClient(i);
    if (FD_ISSET(listen_fd_, &readable)) Accept();
  }
}

void ModbusServer::Accept() {
  int listening = listen_fd_;
  const int fd = modbus_tcp_accept(ctx_->ctx, &listening);
  if (fd < 0) return;  // the client gave up between select and accept
  std::lock_guard<std::mutex> lock(mutex_);
  if (static_cast<int>(clients_.size()) >= options_.max_clients || fd >= FD_SETSIZE) {
    close(fd);
    ++counts_.refused_connections;
    return;
  }
  // A client that stops reading its replies must not hold the server: a
  // reply that cannot be sent within 1 s drops that client.
  timeval send_timeout{1, 0};
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof(send_timeout));
  clients_.push_back(fd);
  ++counts_.connections;
  counts_.clients = static_cast<int>(clients_.size());
}

bool ModbusServer::Answer(int fd) {
  modbus_set_socket(ctx_->ctx, fd);
  std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  const int n = modbus_receive(ctx_->ctx, query);
  if (n == 0) return true;   // a request libmodbus ignored: keep the connection
  if (n < 0) return false;   // closed, timed out mid-request or not Modbus: drop it
  const auto received = std::chrono::steady_clock::now();
  const int fc = query[modbus_get_header_length(ctx_->ctx)];
  const bool read = fc == 0x03 || fc == 0x04;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    ++counts_.requests_by_function[fc];
    if (read) {
      // Lock-step: a sample is read once; wait for the next (bounded).
      const auto give_up = received + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                          std::chrono::duration<double>(options_.lockstep_timeout_s));
      while (lockstep_ && answered_ >= published_ && !stopping_.load() &&
             std::chrono::steady_clock::now() < give_up)
        published_cv_.wait_for(lock, std::chrono::milliseconds(20));
      ++counts_.reads_answered;
      last_read_ = received;
      if (copied_ != published_) {  // the newest whole sample, copied under the lock
        std::copy(staged_holding_.begin(), staged_holding_.end(), ctx_->map->tab_registers);
        std::copy(staged_input_.begin(), staged_input_.end(), ctx_->map->tab_input_registers);
        copied_ = published_;
      }
      answered_ = std::max(answered_, copied_);
    } else {
      ++counts_.refused_functions;
    }
  }
  // Only the two reads reach modbus_reply, which would also serve writes.
  const int sent = read ? modbus_reply(ctx_->ctx, query, n, ctx_->map)
                        : modbus_reply_exception(ctx_->ctx, query, MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
  if (read) read_answered_.notify_all();
  return sent >= 0;
}

void ModbusServer::CloseClient(size_t i) {
  close(clients_[i]);
  std::lock_guard<std::mutex> lock(mutex_);
  clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
  ++counts_.dropped_connections;
  counts_.clients = static_cast<int>(clients_.size());
}

}  // namespace hrsg::live
