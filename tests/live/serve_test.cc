// live/modbus_server.h and live/serve.h (docs/live.md "hrsg serve"): the
// read-only Modbus TCP server answers a libmodbus client with the published
// values, refuses every write, survives clients that drop or send garbage,
// serves several at once with whole samples; the served tag map; a served run
// stopped midway commits its logs.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <memory>
#include <numeric>
#include <thread>
#include <vector>

#include "live/modbus_server.h"
#include "live/registers.h"
#include "live/serve.h"
#include "live/tag_map.h"
#include "scenarios/scenario.h"
#include "supervisor/runner.h"
#include "tests/support/files.h"
#include "tests/support/process.h"

namespace hrsg::live {
namespace {

using test_support::Has;

scenarios::Scenario ShortScenario(double duration_s = 60.0) {
  scenarios::Scenario sc = scenarios::ParseScenario(test_support::kShortScenarioToml, "short.toml");
  sc.duration_s = duration_s;
  return sc;
}

/// A libmodbus client connected to 127.0.0.1:port (freed on destruction).
struct Client {
  modbus_t* ctx{nullptr};
  explicit Client(int port) {
    ctx = modbus_new_tcp("127.0.0.1", port);
    modbus_set_response_timeout(ctx, 2, 0);
    connected = ctx != nullptr && modbus_connect(ctx) == 0;
  }
  ~Client() {
    if (ctx == nullptr) return;
    modbus_close(ctx);
    modbus_free(ctx);
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  bool connected{false};
  /// `n` registers from `address` of the table, or empty on an error.
  std::vector<std::uint16_t> Read(RegisterTable table, int address, int n) {
    std::vector<std::uint16_t> regs(static_cast<size_t>(n));
    const int got = table == RegisterTable::kHolding ? modbus_read_registers(ctx, address, n, regs.data())
                                                     : modbus_read_input_registers(ctx, address, n, regs.data());
    if (got != n) regs.clear();
    return regs;
  }
};

/// A raw TCP connection to 127.0.0.1:port (closed on destruction).
struct RawSocket {
  int fd{-1};
  explicit RawSocket(int port) {
    fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok = connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0;
  }
  ~RawSocket() { Close(); }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;
  void Send(const std::vector<std::uint8_t>& bytes) const {
    ASSERT_EQ(send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL), static_cast<ssize_t>(bytes.size()));
  }
  void Close() {
    if (fd >= 0) close(fd);
    fd = -1;
  }
  bool ok{false};
};

int RegisterCount(const TagMap& map) {
  int n = 0;
  for (const auto& [role, tag] : map.tags) n = std::max(n, tag.address + tag.RegisterCount());
  return n;
}

/// The values a sample of the short scenario might carry, by role.
std::map<std::string, double> SampleValues(double t_s) {
  return {{"t", t_s},     {"y", 515.0371},         {"x2", 402.5188}, {"t_in", 455.9021},
          {"tgt", 530.44}, {"steam_flow", 65.0123}, {"u", 0.73219},   {"r", 515.0}};
}

TEST(ModbusServer, AnswersReadsWithThePublishedValuesWithinTheirQuantisation) {
  for (const ServeRegisterType type : {ServeRegisterType::kFloat32, ServeRegisterType::kInt16}) {
    SCOPED_TRACE(ToString(type));
    const TagMap map = ServeTagMap(type, ShortScenario(), "tags.toml");
    const int n = RegisterCount(map);
    ModbusServerOptions o;
    o.holding_registers = n;
    o.input_registers = n;
    ModbusServer server(o);
    const auto values = SampleValues(1234.0);
    const std::vector<std::uint16_t> regs = EncodeSample(map, values);
    ASSERT_EQ(static_cast<int>(regs.size()), n);
    // The input table holds the same sample shifted by one register's worth of
    // value, so a read of the wrong table cannot pass.
    auto shifted = values;
    for (auto& [role, v] : shifted) v += 1.0;
    server.Publish(regs, EncodeSample(map, shifted));

    Client c(server.port());
    ASSERT_TRUE(c.connected);
    const std::vector<std::uint16_t> holding = c.Read(RegisterTable::kHolding, 0, n);
    const std::vector<std::uint16_t> input = c.Read(RegisterTable::kInput, 0, n);
    ASSERT_EQ(static_cast<int>(holding.size()), n);
    ASSERT_EQ(static_cast<int>(input.size()), n);
    for (const auto& [role, tag] : map.tags) {
      SCOPED_TRACE(role);
      const std::span<const std::uint16_t> h(holding.data() + tag.address, static_cast<size_t>(tag.RegisterCount()));
      const std::span<const std::uint16_t> in(input.data() + tag.address, static_cast<size_t>(tag.RegisterCount()));
      const double v = values.at(role);
      EXPECT_LE(std::abs(DecodeTag(tag, h) - v), QuantisationError(tag, v));
      EXPECT_LE(std::abs(DecodeTag(tag, in) - (v + 1.0)), QuantisationError(tag, v + 1.0));
    }
    // One tag alone, read at its own address (as a shadow reads each role).
    const Tag& y = map.tags.at("y");
    const auto one = c.Read(RegisterTable::kHolding, y.address, y.RegisterCount());
    ASSERT_EQ(static_cast<int>(one.size()), y.RegisterCount());
    EXPECT_LE(std::abs(DecodeTag(y, one) - values.at("y")), QuantisationError(y, values.at("y")));
    // Beyond the table: ILLEGAL DATA ADDRESS, and the connection still serves.
    std::vector<std::uint16_t> beyond(2);
    EXPECT_EQ(modbus_read_registers(c.ctx, n - 1, 2, beyond.data()), -1);
    EXPECT_EQ(errno, EMBXILADD);
    EXPECT_EQ(c.Read(RegisterTable::kHolding, 0, n), holding);
    const ModbusServerCounts counts = server.counts();
    EXPECT_EQ(counts.requests_by_function.at(0x03), 4);
    EXPECT_EQ(counts.requests_by_function.at(0x04), 1);
    EXPECT_EQ(counts.reads_answered, 5);
    EXPECT_EQ(counts.refused_functions, 0);
  }
}

TEST(ModbusServer, RefusesEveryWriteWithIllegalFunctionAndChangesNothing) {
  ModbusServerOptions o;
  o.holding_registers = 8;
  ModbusServer server(o);
  const std::vector<std::uint16_t> published{1, 2, 3, 4, 5, 6, 7, 8};
  server.Publish(published, {});
  Client c(server.port());
  ASSERT_TRUE(c.connected);
  EXPECT_EQ(modbus_write_register(c.ctx, 0, 999), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  const std::vector<std::uint16_t> many{9, 9, 9};
  EXPECT_EQ(modbus_write_registers(c.ctx, 2, 3, many.data()), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  std::vector<std::uint16_t> back(3);
  EXPECT_EQ(modbus_write_and_read_registers(c.ctx, 0, 3, many.data(), 0, 3, back.data()), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_write_bit(c.ctx, 0, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_mask_write_register(c.ctx, 1, 0, 0xFFFF), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  // Not a write, not served either: coils are no part of a unit's map.
  std::uint8_t bits[4];
  EXPECT_EQ(modbus_read_bits(c.ctx, 0, 4, bits), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(c.Read(RegisterTable::kHolding, 0, 8), published);

  const ModbusServerCounts counts = server.counts();
  for (const int fc : {0x06, 0x10, 0x17, 0x05, 0x16, 0x01}) {
    SCOPED_TRACE(fc);
    ASSERT_TRUE(counts.requests_by_function.contains(fc));
    EXPECT_EQ(counts.requests_by_function.at(fc), 1);
  }
  EXPECT_EQ(counts.refused_functions, 6);
  EXPECT_EQ(counts.reads_answered, 1);
  long writes = 0;
  for (const auto& [fc, n] : counts.requests_by_function)
    if (IsWriteFunction(fc)) writes += n;
  EXPECT_EQ(writes, 5);
}

TEST(ModbusServer, SurvivesClientsThatDropMidRequestOrSendGarbage) {
  ModbusServerOptions o;
  o.holding_registers = 4;
  o.byte_timeout_s = 0.1;  // a stalled request is dropped quickly
  ModbusServer server(o);
  const std::vector<std::uint16_t> published{11, 22, 33, 44};
  server.Publish(published, {});
  {
    RawSocket half(server.port());  // the MBAP header of a read, cut after 5 bytes, then closed
    ASSERT_TRUE(half.ok);
    half.Send({0x00, 0x01, 0x00, 0x00, 0x00});
  }
  RawSocket garbage(server.port());  // a length field of 0xFFFF: not Modbus
  ASSERT_TRUE(garbage.ok);
  garbage.Send({0xDE, 0xAD, 0xBE, 0xEF, 0xFF, 0xFF, 0x01, 0x03, 0x00});
  RawSocket stalled(server.port());  // a read request missing its last bytes, left open
  ASSERT_TRUE(stalled.ok);
  stalled.Send({0x00, 0x02, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00});
  RawSocket binary(server.port());   // random bytes
  ASSERT_TRUE(binary.ok);
  std::vector<std::uint8_t> noise(300);
  std::uint32_t x = 12345;
  for (auto& b : noise) b = static_cast<std::uint8_t>((x = x * 1664525U + 1013904223U) >> 24);
  binary.Send(noise);

  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // > byte_timeout: the stalled one is dropped
  Client c(server.port());
  ASSERT_TRUE(c.connected);
  EXPECT_EQ(c.Read(RegisterTable::kHolding, 0, 4), published);
  const ModbusServerCounts counts = server.counts();
  EXPECT_EQ(counts.connections, 5);
  EXPECT_GE(counts.dropped_connections, 3);  // half, garbage, stalled (the noise may still be open)
  EXPECT_EQ(counts.reads_answered, 1);
  // A well-formed request on a connection that sent garbage before is not
  // needed: that connection is gone, and the server keeps the others.
}

TEST(ModbusServer, ServesSeveralClientsAtOnceAndNoReadSeesHalfASample) {
  ModbusServerOptions o;
  o.holding_registers = 16;
  ModbusServer server(o);
  std::atomic<bool> done{false};
  // Every sample has all 16 registers equal to its number: a read that mixes
  // two samples has two different values in it.
  std::thread publisher([&] {
    std::vector<std::uint16_t> regs(16);
    for (std::uint16_t k = 1; !done.load(); ++k) {
      std::fill(regs.begin(), regs.end(), k);
      server.Publish(regs, {});
    }
  });
  constexpr int kClients = 4, kReads = 200;
  std::vector<int> mixed(kClients, 0), failed(kClients, 0), advanced(kClients, 0);
  std::vector<std::thread> readers;
  for (int i = 0; i < kClients; ++i)
    readers.emplace_back([&, i] {
      Client c(server.port());
      if (!c.connected) {
        failed[static_cast<size_t>(i)] = kReads;
        return;
      }
      std::uint16_t last = 0;
      for (int r = 0; r < kReads; ++r) {
        const auto regs = c.Read(RegisterTable::kHolding, 0, 16);
        if (regs.empty()) {
          ++failed[static_cast<size_t>(i)];
          continue;
        }
        if (std::any_of(regs.begin(), regs.end(), [&](std::uint16_t v) { return v != regs[0]; }))
          ++mixed[static_cast<size_t>(i)];
        if (regs[0] != last) ++advanced[static_cast<size_t>(i)];
        last = regs[0];
      }
    });
  for (auto& t : readers) t.join();
  done.store(true);
  publisher.join();
  for (int i = 0; i < kClients; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(failed[static_cast<size_t>(i)], 0);
    EXPECT_EQ(mixed[static_cast<size_t>(i)], 0);
    EXPECT_GT(advanced[static_cast<size_t>(i)], 1);  // the samples did change under the readers
  }
  EXPECT_EQ(server.counts().connections, kClients);
  EXPECT_EQ(server.counts().reads_answered, kClients * kReads);
}

TEST(ModbusServer, LockstepAnswersEachSampleToExactlyOneReadInOrder) {
  ModbusServerOptions o;
  o.holding_registers = 4;
  o.lockstep = true;
  ModbusServer server(o);
  server.Publish(std::vector<std::uint16_t>(4, 0xFFFF), {}, /*fresh=*/false);  // no sample yet
  constexpr int kSamples = 50;
  std::thread owner([&] {
    for (std::uint16_t k = 1; k <= kSamples; ++k) {
      const std::uint64_t number = server.Publish(std::vector<std::uint16_t>(4, k), {});
      if (!server.WaitUntilRead(number, nullptr)) return;
      // A slow step: the reader's next request arrives before the next sample.
      if (k % 10 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
  });
  Client c(server.port());
  ASSERT_TRUE(c.connected);
  std::vector<std::uint16_t> seen;
  for (int r = 0; r < kSamples; ++r) {  // back to back, as fast as the server answers
    const auto regs = c.Read(RegisterTable::kHolding, 0, 4);
    ASSERT_EQ(regs.size(), 4U);
    seen.push_back(regs[0]);
  }
  owner.join();
  std::vector<std::uint16_t> want(kSamples);
  std::iota(want.begin(), want.end(), std::uint16_t{1});
  EXPECT_EQ(seen, want);
  // Ended: a read is answered at once with the last sample.
  server.EndLockstep();
  EXPECT_EQ(c.Read(RegisterTable::kHolding, 0, 4), std::vector<std::uint16_t>(4, kSamples));
}

TEST(ModbusServer, PortZeroGivesARealPortAndAPortInUseIsAClearError) {
  ModbusServerOptions o;
  o.holding_registers = 2;
  ModbusServer server(o);
  ASSERT_GT(server.port(), 0);
  Client c(server.port());
  EXPECT_TRUE(c.connected);
  ModbusServerOptions same = o;
  same.port = server.port();
  try {
    ModbusServer second(same);
    FAIL() << "a second server bound the port in use";
  } catch (const std::runtime_error& e) {
    EXPECT_TRUE(Has(e.what(), "cannot listen on 127.0.0.1:" + std::to_string(server.port()))) << e.what();
    EXPECT_TRUE(Has(e.what(), "in use")) << e.what();
  }
  ModbusServerOptions named = o;
  named.address = "localhost";
  try {
    ModbusServer third(named);
    FAIL() << "a host name was taken for an IPv4 address";
  } catch (const std::runtime_error& e) {
    EXPECT_TRUE(Has(e.what(), "'localhost' is not an IPv4 address")) << e.what();
  }
}

TEST(ServeTagMap, IsContiguousFromZeroAndRoundTripsThroughTheTagMapFormat) {
  const scenarios::Scenario sc = ShortScenario();
  for (const ServeRegisterType type : {ServeRegisterType::kFloat32, ServeRegisterType::kInt16}) {
    SCOPED_TRACE(ToString(type));
    const TagMap map = ServeTagMap(type, sc, "tags.toml");
    for (const std::string& role : RequiredRoles()) EXPECT_NE(map.Find(role), nullptr) << role;
    ASSERT_NE(map.Find("t"), nullptr);
    ASSERT_NE(map.Find("r"), nullptr);
    EXPECT_EQ(map.Find("mode"), nullptr);
    int next = 0;
    for (const char* role : {"t", "y", "x2", "t_in", "tgt", "steam_flow", "u", "r"}) {
      const Tag& tag = map.tags.at(role);
      EXPECT_EQ(tag.address, next) << role;
      EXPECT_EQ(tag.table, RegisterTable::kHolding);
      EXPECT_EQ(tag.unit_id, 1);
      EXPECT_LT(tag.min, tag.max) << role;
      next += tag.RegisterCount();
    }
    EXPECT_EQ(next, type == ServeRegisterType::kFloat32 ? 16 : 9);
    EXPECT_EQ(map.tags.at("t").max, sc.duration_s);
    const TagMap back = ParseTagMapText(FormatTagMap(map), "tags.toml");
    ASSERT_EQ(back.tags.size(), map.tags.size());
    for (const auto& [role, tag] : map.tags) {
      const Tag& b = back.tags.at(role);
      EXPECT_EQ(b.address, tag.address) << role;
      EXPECT_EQ(b.type, tag.type) << role;
      EXPECT_EQ(b.scale, tag.scale) << role;
      EXPECT_EQ(b.min, tag.min) << role;
      EXPECT_EQ(b.max, tag.max) << role;
      EXPECT_EQ(b.unit, tag.unit) << role;
    }
  }
}

TEST(ServeTagMap, AValueWithoutASampleIsRefusedByEveryReader) {
  for (const ServeRegisterType type : {ServeRegisterType::kFloat32, ServeRegisterType::kInt16}) {
    SCOPED_TRACE(ToString(type));
    const TagMap map = ServeTagMap(type, ShortScenario(), "tags.toml");
    auto values = SampleValues(10.0);
    values["y"] = std::numeric_limits<double>::quiet_NaN();  // a dropout of the outlet thermocouple
    const std::vector<std::uint16_t> regs = EncodeSample(map, values);
    const Tag& y = map.tags.at("y");
    const double back = DecodeTag(y, std::span(regs).subspan(static_cast<size_t>(y.address),
                                                               static_cast<size_t>(y.RegisterCount())));
    EXPECT_FALSE(std::isfinite(back) && back >= y.min && back <= y.max) << back;
    const Tag& x2 = map.tags.at("x2");  // its neighbour is intact
    EXPECT_LE(std::abs(DecodeTag(x2, std::span(regs).subspan(static_cast<size_t>(x2.address),
                                                             static_cast<size_t>(x2.RegisterCount()))) -
                       values.at("x2")),
              QuantisationError(x2, values.at("x2")));
  }
}

TEST(RunServe, AStopMidwayEndsAfterThatStepWithTheLogsCommitted) {
  test_support::ScratchDir dir("serve_stop");
  const scenarios::Scenario sc = ShortScenario();
  std::atomic<bool> stop{false};
  ServeOptions o;
  o.run.out_dir = (dir / "out").string();
  o.tags_out = (dir / "tags.toml").string();
  o.port_file = (dir / "port").string();
  o.speed = 1000.0;
  o.stop = &stop;
  long seen = 0;
  o.run.on_step = [&](const supervisor::StepTrace&) {
    if (++seen == 12) stop.store(true);
  };
  const ServeResult r = RunServe(sc, o);
  EXPECT_TRUE(r.interrupted);
  EXPECT_EQ(r.run.steps, 12);
  EXPECT_EQ(r.periods, 12);
  EXPECT_EQ(test_support::ReadCsv(dir / "out" / "timeseries.csv").rows.size(), 12U);
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "kpis.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "manifest.json"));
  EXPECT_EQ(test_support::Slurp(dir / "port"), std::to_string(r.port) + "\n");
  EXPECT_NO_THROW(ParseTagMap((dir / "tags.toml").string()));
}

TEST(RunServe, BeforeSampleZeroEveryRegisterReadsAsNoValueNotAsASampleAtTimeZero) {
  test_support::ScratchDir dir("serve_before_zero");
  for (const ServeRegisterType type : {ServeRegisterType::kFloat32, ServeRegisterType::kInt16}) {
    SCOPED_TRACE(ToString(type));
    ServeOptions o;
    o.run.out_dir = (dir / "out").string();
    o.tags_out = (dir / "tags.toml").string();
    o.register_type = type;
    o.speed = 1000.0;
    const TagMap map = ServeTagMap(type, ShortScenario(10.0), o.tags_out);
    int port = 0;
    o.on_listening = [&](int p) { port = p; };
    std::vector<std::uint16_t> before;
    o.run.on_step = [&](const supervisor::StepTrace& s) {
      if (s.t_s != 0.0) return;  // called before serve publishes the step's sample
      Client c(port);
      before = c.Read(RegisterTable::kHolding, 0, RegisterCount(map));
    };
    RunServe(ShortScenario(10.0), o);
    ASSERT_EQ(static_cast<int>(before.size()), RegisterCount(map));
    for (const auto& [role, tag] : map.tags) {
      const double v = DecodeTag(tag, std::span(before).subspan(static_cast<size_t>(tag.address),
                                                                static_cast<size_t>(tag.RegisterCount())));
      EXPECT_FALSE(std::isfinite(v) && v >= tag.min && v <= tag.max) << role << " = " << v;
    }
  }
}

TEST(RunServe, AStopWhileWaitingForAClientEndsTheRunAfterSampleZero) {
  test_support::ScratchDir dir("serve_stop_waiting");
  std::atomic<bool> stop{false};
  ServeOptions o;
  o.run.out_dir = (dir / "out").string();
  o.tags_out = (dir / "tags.toml").string();
  o.wait_for_client = true;
  o.stop = &stop;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    stop.store(true);
  });
  const ServeResult r = RunServe(ShortScenario(), o);
  stopper.join();
  EXPECT_TRUE(r.interrupted);
  EXPECT_EQ(r.run.steps, 1);
  EXPECT_EQ(r.counts.connections, 0);
  EXPECT_EQ(test_support::ReadCsv(dir / "out" / "timeseries.csv").rows.size(), 1U);
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "kpis.json"));
}

TEST(RunServe, AnAddressInUseLeavesNoTagMapAndRunsNothing) {
  test_support::ScratchDir dir("serve_in_use");
  ModbusServerOptions taken;
  taken.holding_registers = 1;
  ModbusServer holder(taken);
  ServeOptions o;
  o.run.out_dir = (dir / "out").string();
  o.tags_out = (dir / "tags.toml").string();
  o.port = holder.port();
  EXPECT_THROW(RunServe(ShortScenario(), o), std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(dir / "tags.toml"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "timeseries.csv"));
}

}  // namespace
}  // namespace hrsg::live
