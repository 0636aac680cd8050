// `hrsg serve` on the real binary (docs/live.md "hrsg serve"): its run
// folder is `hrsg run`'s byte for byte; a libmodbus client polling in the
// middle of each period reads the samples of timeseries.csv in order, through
// the tag map serve wrote; a bad scenario is refused before anything is
// bound; an address in use is exit 1; SIGINT commits the logs. The 60 s
// short scenario at --speed 20: 3 s of wall time a served run.
#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "live/modbus_server.h"
#include "live/registers.h"
#include "live/tag_map.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::apps {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using test_support::CliResult;
using test_support::Has;

std::string Quote(const fs::path& p) { return test_support::ShellQuoted(p); }

/// The timeseries column each served role is, as hrsg run logs it.
const std::vector<std::pair<std::string, std::string>>& RoleColumns() {
  static const std::vector<std::pair<std::string, std::string>> c{
      {"t", "t_s"},          {"y", "y_meas_c"},   {"x2", "x2_meas_c"},
      {"t_in", "t_in_meas_c"}, {"tgt", "tgt_meas_c"}, {"steam_flow", "steam_flow_meas_kg_s"},
      {"u", "u_cmd_kg_s"},   {"r", "r_c"}};
  return c;
}

/// One poll of every served register, decoded by role.
struct Read {
  std::map<std::string, double> by_role;
};

class ServeCli : public ::testing::Test {
 protected:
  ServeCli() : scratch_("hrsg_serve_cli_test", ::testing::UnitTest::GetInstance()->current_test_info()->name()) {
    test_support::WriteFile(scratch_ / "short.toml", test_support::kShortScenarioToml);
  }
  CliResult Run(const std::string& args) { return test_support::RunCli(args, scratch_.path()); }
  /// Waits up to 15 s for serve's port file; 0 if it did not come.
  int WaitForPort(const fs::path& file) const {
    const auto until = Clock::now() + std::chrono::seconds(15);
    while (Clock::now() < until) {
      const std::string text = test_support::Slurp(file);
      if (!text.empty() && text.back() == '\n') return std::stoi(text);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return 0;
  }
  test_support::ScratchDir scratch_;
};

/// `hrsg serve` on a thread of the test, joined however the test ends; under
/// timeout(1), so that a test that fails before its client connects (serve
/// --wait-client waits for one) still ends.
class Background {
 public:
  Background(const std::string& args, const fs::path& scratch)
      : thread_([this, args, scratch] {
          result_ = test_support::RunProgram("timeout", "60 " + Quote(HRSG_CLI_PATH) + " " + args, scratch);
        }) {}
  ~Background() { Join(); }
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;
  const CliResult& Join() {
    if (thread_.joinable()) thread_.join();
    return result_;
  }

 private:
  CliResult result_;
  std::thread thread_;
};

int RegisterCount(const live::TagMap& map) {
  int n = 0;
  for (const auto& [role, tag] : map.tags) n = std::max(n, tag.address + tag.RegisterCount());
  return n;
}

Read Decode(const live::TagMap& map, const std::vector<std::uint16_t>& regs) {
  Read r;
  for (const auto& [role, tag] : map.tags)
    r.by_role[role] = live::DecodeTag(
        tag, std::span(regs).subspan(static_cast<size_t>(tag.address), static_cast<size_t>(tag.RegisterCount())));
  return r;
}

TEST_F(ServeCli, ItsRunFolderIsRunsAndAClientPollingMidPeriodReadsEverySampleInOrder) {
  constexpr double kSpeed = 20.0, kDtS = 1.0, kPeriodS = kDtS / kSpeed;
  const fs::path port_file = scratch_ / "port";
  // The run starts when the client connects (--wait-client), so that the
  // client reads from the first sample on; --linger-s: the last can be read.
  Background server("serve --scenario " + Quote(scratch_ / "short.toml") + " --modbus 127.0.0.1:0 --tags-out " +
                        Quote(scratch_ / "tags.toml") + " --out " + Quote(scratch_ / "serve") +
                        " --speed 20 --port-file " + Quote(port_file) + " --wait-client --linger-s 1 --quiet",
                    scratch_.path());
  const int port = WaitForPort(port_file);
  ASSERT_GT(port, 0) << "no port file";
  // The map is written before the port file: it is there, whole.
  const live::TagMap map = live::ParseTagMap((scratch_ / "tags.toml").string());
  const int n = RegisterCount(map);
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  ASSERT_NE(ctx, nullptr);
  ASSERT_EQ(modbus_connect(ctx), 0) << modbus_strerror(errno);
  std::vector<std::uint16_t> regs(static_cast<size_t>(n));
  auto poll = [&]() -> Read {
    EXPECT_EQ(modbus_read_registers(ctx, 0, n, regs.data()), n) << modbus_strerror(errno);
    return Decode(map, regs);
  };
  // --wait-client: the port file comes once sample 0 is published, and the
  // middle of period k is the first read + k P: poll now and every P after.
  const Clock::time_point c0 = Clock::now();
  std::vector<Read> reads{poll()};
  for (int k = 1; k < 60; ++k) {
    std::this_thread::sleep_until(
        c0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(k * kPeriodS)));
    reads.push_back(poll());
  }
  // The register after the map's last is not served: the map is the table.
  std::uint16_t beyond = 0;
  EXPECT_EQ(modbus_read_registers(ctx, n, 1, &beyond), -1);
  EXPECT_EQ(errno, EMBXILADD);
  modbus_close(ctx);
  modbus_free(ctx);
  const CliResult& served = server.Join();
  ASSERT_EQ(served.exit_code, 0) << served.err;
  EXPECT_TRUE(Has(served.out, "served 60 periods")) << served.out;
  EXPECT_TRUE(Has(served.out, " 0 write requests refused")) << served.out;

  // The same scenario run: every output byte-identical.
  const CliResult ran = Run("run " + Quote(scratch_ / "short.toml") + " --no-report --quiet --out " +
                            Quote(scratch_ / "run"));
  ASSERT_EQ(ran.exit_code, 0) << ran.err;
  for (const char* f : {"timeseries.csv", "events.csv", "kpis.json", "manifest.json"}) {
    SCOPED_TRACE(f);
    const std::string a = test_support::Slurp(scratch_ / "run" / f);
    EXPECT_FALSE(a.empty());
    EXPECT_EQ(a, test_support::Slurp(scratch_ / "serve" / f));
  }

  // Each read is the row of its t, within the register's quantisation.
  const test_support::Csv ts = test_support::ReadCsv(scratch_ / "serve" / "timeseries.csv");
  ASSERT_EQ(ts.rows.size(), 60U);
  std::map<std::string, std::vector<double>> col;
  for (const auto& [role, name] : RoleColumns()) col[role] = ts.Numbers(name);
  long advanced_by_one = 0;
  double last_t = -1.0;
  for (size_t i = 0; i < reads.size(); ++i) {
    SCOPED_TRACE("read " + std::to_string(i));
    const double t = reads[i].by_role.at("t");
    ASSERT_EQ(t, std::round(t));
    ASSERT_GE(t, 0.0);
    ASSERT_LT(t, 60.0);
    const auto row = static_cast<size_t>(t / kDtS);
    for (const auto& [role, name] : RoleColumns()) {
      const double want = col.at(role)[row];
      EXPECT_LE(std::abs(reads[i].by_role.at(role) - want), live::QuantisationError(map.tags.at(role), want))
          << role << " at t = " << t;
    }
    EXPECT_GE(t, last_t);  // in order
    if (t == last_t + kDtS) ++advanced_by_one;
    last_t = t;
  }
  EXPECT_EQ(reads.front().by_role.at("t"), 0.0);
  // t counts the periods: one sample a poll. A loaded machine may delay one
  // poll past a period's end (a sample read twice or skipped), never many.
  EXPECT_GE(advanced_by_one, 54) << "of 59 polls";
}

TEST_F(ServeCli, LockstepGivesOneClientEverySampleOnceHoweverFastItReads) {
  const fs::path port_file = scratch_ / "port";
  Background server("serve --scenario " + Quote(scratch_ / "short.toml") + " --modbus 127.0.0.1:0 --tags-out " +
                        Quote(scratch_ / "tags.toml") + " --out " + Quote(scratch_ / "serve") + " --lockstep --port-file " +
                        Quote(port_file) + " --quiet",
                    scratch_.path());
  const int port = WaitForPort(port_file);
  ASSERT_GT(port, 0) << "no port file";
  const live::TagMap map = live::ParseTagMap((scratch_ / "tags.toml").string());
  const int n = RegisterCount(map);
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  ASSERT_EQ(modbus_connect(ctx), 0);
  std::vector<Read> reads;
  std::vector<std::uint16_t> regs(static_cast<size_t>(n));
  for (int k = 0; k < 60; ++k) {  // back to back: no clock on either side
    ASSERT_EQ(modbus_read_registers(ctx, 0, n, regs.data()), n) << modbus_strerror(errno);
    reads.push_back(Decode(map, regs));
  }
  modbus_close(ctx);
  modbus_free(ctx);
  const CliResult& served = server.Join();
  ASSERT_EQ(served.exit_code, 0) << served.err;
  EXPECT_TRUE(Has(served.out, "served 60 periods")) << served.out;
  const test_support::Csv ts = test_support::ReadCsv(scratch_ / "serve" / "timeseries.csv");
  ASSERT_EQ(ts.rows.size(), 60U);
  for (const auto& [role, name] : RoleColumns()) {
    const std::vector<double> want = ts.Numbers(name);
    for (size_t k = 0; k < reads.size(); ++k)
      EXPECT_LE(std::abs(reads[k].by_role.at(role) - want[k]), live::QuantisationError(map.tags.at(role), want[k]))
          << role << " read " << k;
  }
}

TEST_F(ServeCli, Int16RegistersServeTheLastSampleWhileLingering) {
  const fs::path port_file = scratch_ / "port";
  Background server("serve --scenario " + Quote(scratch_ / "short.toml") + " --modbus 127.0.0.1:0 --tags-out " +
                        Quote(scratch_ / "serve" / "tags.toml") + " --out " + Quote(scratch_ / "serve") +
                        " --speed 1000 --register-type int16 --port-file " + Quote(port_file) +
                        " --linger-s 2 --quiet",
                    scratch_.path());
  const int port = WaitForPort(port_file);
  ASSERT_GT(port, 0);
  // The run ends within a second at 1000x (kpis.json committed last); then it lingers 2 s.
  const auto until = Clock::now() + std::chrono::seconds(10);
  while (!fs::exists(scratch_ / "serve" / "kpis.json") && Clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const live::TagMap map = live::ParseTagMap((scratch_ / "serve" / "tags.toml").string());
  EXPECT_EQ(map.tags.at("y").type, live::ValueType::kInt16);
  EXPECT_EQ(map.tags.at("t").type, live::ValueType::kUint32);
  const int n = RegisterCount(map);
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  ASSERT_EQ(modbus_connect(ctx), 0);
  std::vector<std::uint16_t> regs(static_cast<size_t>(n));
  ASSERT_EQ(modbus_read_registers(ctx, 0, n, regs.data()), n);
  modbus_close(ctx);
  modbus_free(ctx);
  const CliResult& served = server.Join();
  ASSERT_EQ(served.exit_code, 0) << served.err;
  const Read last = Decode(map, regs);
  const test_support::Csv ts = test_support::ReadCsv(scratch_ / "serve" / "timeseries.csv");
  ASSERT_EQ(ts.rows.size(), 60U);
  for (const auto& [role, name] : RoleColumns()) {
    const double want = ts.Numbers(name).back();
    EXPECT_LE(std::abs(last.by_role.at(role) - want), live::QuantisationError(map.tags.at(role), want)) << role;
  }
  // A second serve into the same folder: the map (in OUT) is serve's own, not foreign.
  const CliResult again = Run("serve --scenario " + Quote(scratch_ / "short.toml") +
                              " --modbus 127.0.0.1:0 --tags-out " + Quote(scratch_ / "serve" / "tags.toml") +
                              " --out " + Quote(scratch_ / "serve") + " --speed 1000 --quiet");
  EXPECT_EQ(again.exit_code, 0) << again.err;
}

TEST_F(ServeCli, ABadScenarioIsRefusedBeforeAnythingIsBound) {
  test_support::WriteFile(scratch_ / "bad.toml", std::string(test_support::kShortScenarioToml) + "dt_s = 2.0\n");
  const CliResult r = Run("serve --scenario " + Quote(scratch_ / "bad.toml") + " --modbus 127.0.0.1:0 --tags-out " +
                          Quote(scratch_ / "tags.toml") + " --out " + Quote(scratch_ / "serve") + " --port-file " +
                          Quote(scratch_ / "port"));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(Has(r.err, "bad.toml")) << r.err;
  EXPECT_FALSE(fs::exists(scratch_ / "tags.toml"));
  EXPECT_FALSE(fs::exists(scratch_ / "port"));  // written once listening: it never listened
  const CliResult host = Run("serve --scenario " + Quote(scratch_ / "short.toml") +
                             " --modbus localhost:5020 --tags-out " + Quote(scratch_ / "tags.toml") + " --out " +
                             Quote(scratch_ / "serve"));
  EXPECT_EQ(host.exit_code, 2) << host.err;
  EXPECT_TRUE(Has(host.err, "'localhost' is not an IPv4 address")) << host.err;
}

TEST_F(ServeCli, AnAddressInUseIsExitOneWithTheAddressNamed) {
  live::ModbusServerOptions o;
  o.holding_registers = 1;
  live::ModbusServer holder(o);
  const CliResult r = Run("serve --scenario " + Quote(scratch_ / "short.toml") + " --modbus 127.0.0.1:" +
                          std::to_string(holder.port()) + " --tags-out " + Quote(scratch_ / "tags.toml") +
                          " --out " + Quote(scratch_ / "serve"));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(Has(r.err, "cannot listen on 127.0.0.1:" + std::to_string(holder.port()))) << r.err;
  EXPECT_TRUE(Has(r.err, "in use")) << r.err;
  EXPECT_FALSE(fs::exists(scratch_ / "tags.toml"));
  EXPECT_FALSE(fs::exists(scratch_ / "serve" / "timeseries.csv"));
}

TEST_F(ServeCli, SigintEndsTheRunWithItsLogsCommittedAndLogCheckFindsEveryRow) {
  // In real time (1 s a step), stopped after about 2 s: a few rows, whole.
  const std::string script =
      Quote(HRSG_CLI_PATH) + " serve --scenario " + Quote(scratch_ / "short.toml") +
      " --modbus 127.0.0.1:0 --tags-out " + Quote(scratch_ / "tags.toml") + " --out " + Quote(scratch_ / "serve") +
      " --port-file " + Quote(scratch_ / "port") + " --quiet & p=$!; i=0; while [ ! -s " + Quote(scratch_ / "port") +
      " ] && [ $i -lt 300 ]; do sleep 0.05; i=$((i+1)); done; sleep 2; kill -INT $p; wait $p";
  // In single quotes: the script's own $p and $! are its shell's, not RunProgram's.
  const CliResult r = test_support::RunProgram("/bin/sh", "-c '" + script + "'", scratch_.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "stopped by a signal")) << r.out;
  const size_t rows = test_support::ReadCsv(scratch_ / "serve" / "timeseries.csv").rows.size();
  EXPECT_GE(rows, 2U);
  EXPECT_LE(rows, 10U);
  EXPECT_TRUE(fs::exists(scratch_ / "serve" / "kpis.json"));
  const CliResult check = Run("log-check " + Quote(scratch_ / "serve"));
  EXPECT_EQ(check.exit_code, 0) << check.out << check.err;
  EXPECT_TRUE(Has(check.out, "timeseries.csv: " + std::to_string(rows) + " records")) << check.out;
}

}  // namespace
}  // namespace hrsg::apps
