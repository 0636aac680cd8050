#include "tests/support/modbus_server.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <iterator>
#include <random>
#include <stdexcept>
#include <thread>

#include <nlohmann/json.hpp>

#include "formats/text.h"
#include "tests/support/files.h"

namespace hrsg::test_support {

namespace fs = std::filesystem;

namespace {
constexpr const char* kPython = "/usr/bin/python3";  // Debian's, where python3-pymodbus is installed
constexpr double kStartTimeoutS = 15.0;
}  // namespace

std::uint64_t ModbusServerCounts::NonReads() const {
  std::uint64_t n = 0;
  for (const auto& [fc, count] : by_function)
    if (fc != 3 && fc != 4) n += count;
  return n;
}

void WriteSyntheticRecord(const fs::path& path, int rows, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::string text = "t_s,r_c,y_meas_c,x2_meas_c,t_in_meas_c,tgt_meas_c,steam_flow_meas_kg_s,u_cmd_kg_s\n";
  for (int i = 0; i < rows; ++i) {
    const double s = std::sin(0.05 * i);
    const double cells[] = {static_cast<double>(i),     515.0,
                            515.0 + 2.0 * s + 0.3 * noise(rng), 430.0 + 5.0 * s + 0.3 * noise(rng),
                            480.0 + 0.3 * noise(rng),   530.0 + 10.0 * s,
                            65.0 + 0.2 * noise(rng),    0.8 + 0.3 * s};
    for (std::size_t k = 0; k < std::size(cells); ++k) {
      if (k) text += ',';
      formats::AppendNumber(text, cells[k]);
    }
    text += '\n';
  }
  WriteFile(path, text);
}

fs::path ModbusTestServerScript() { return fs::path(HRSG_TEST_SOURCE_DIR) / "tests/live/modbus_test_server.py"; }

ModbusTestServer::ModbusTestServer(const fs::path& record, const fs::path& tags, const fs::path& scratch,
                                   std::vector<std::string> args, int port, const std::string& name)
    : port_file_(scratch / (name + ".port")),
      counts_file_(scratch / (name + ".counts.json")),
      log_file_(scratch / (name + ".log")) {
  fs::remove(port_file_);
  fs::remove(counts_file_);
  std::vector<std::string> argv{kPython,         ModbusTestServerScript().string(),
                                "--record",      record.string(),
                                "--tags",        tags.string(),
                                "--port",        std::to_string(port),
                                "--port-file",   port_file_.string(),
                                "--counts-file", counts_file_.string()};
  for (auto& a : args) argv.push_back(std::move(a));
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  const std::string log = log_file_.string();
  pid_ = fork();
  if (pid_ < 0) throw std::runtime_error("ModbusTestServer: fork failed");
  if (pid_ == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    execv(kPython, cargv.data());
    _exit(127);
  }
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(kStartTimeoutS);
  while (std::chrono::steady_clock::now() < until) {
    const std::string text = Slurp(port_file_);
    if (!text.empty()) {
      port_ = std::stoi(text);
      return;
    }
    if (!Running()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  Reap(SIGKILL, 1.0);
  throw std::runtime_error("ModbusTestServer: " + ModbusTestServerScript().string() + " did not listen; its log:\n" +
                           Slurp(log_file_));
}

ModbusTestServer::~ModbusTestServer() { Stop(); }

std::string ModbusTestServer::url() const { return "modbus://127.0.0.1:" + std::to_string(port_); }

bool ModbusTestServer::Running() {
  if (pid_ <= 0) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == pid_) {
    pid_ = -1;
    return false;
  }
  return true;
}

bool ModbusTestServer::WaitExit(double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (Running()) {
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

void ModbusTestServer::Reap(int sig, double timeout_s) {
  if (!Running()) return;
  kill(pid_, sig);
  if (WaitExit(timeout_s)) return;
  kill(pid_, SIGKILL);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
}

void ModbusTestServer::Kill() { Reap(SIGKILL, 5.0); }

void ModbusTestServer::Stop() { Reap(SIGTERM, 5.0); }

ModbusServerCounts ModbusTestServer::Counts() const {
  const std::string text = Slurp(counts_file_);
  if (text.empty()) throw std::runtime_error("ModbusTestServer: no counts in " + counts_file_.string());
  const auto j = nlohmann::json::parse(text);
  ModbusServerCounts c;
  for (const auto& [fc, n] : j.at("by_function").items()) c.by_function[std::stoi(fc)] = n.get<std::uint64_t>();
  c.requests = j.at("requests").get<std::uint64_t>();
  c.row = j.at("row").get<std::int64_t>();
  return c;
}

std::string ModbusTestServer::Log() const { return Slurp(log_file_); }

}  // namespace hrsg::test_support
