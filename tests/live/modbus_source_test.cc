// The Modbus TCP source (live/modbus_source.h) against the pymodbus test
// server (tests/live/modbus_test_server.py, served in lock-step: one record
// row per poll): values equal the record within the register quantisation,
// only 0x03/0x04 requests reach the server, reads are coalesced, and every
// plant-network fault (exception responses, a stall, a killed server, a
// refusing port, a frozen sample clock, an out-of-range value, malformed
// responses, a bad mode word) leaves the channels not present or flagged,
// with one event at the start of its episode and one at its end, and no poll
// past its deadline.

#include "live/modbus_source.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <thread>

#include "live/registers.h"
#include "tests/support/files.h"
#include "tests/support/modbus_server.h"

namespace hrsg::live {
namespace {

namespace fs = std::filesystem;
using test_support::ModbusTestServer;
using estimators::Channel;

constexpr int kRows = 40;

bool Present(const LiveSample& s, Channel c) { return s.present[static_cast<std::size_t>(c)]; }
bool AllPresent(const LiveSample& s) {
  for (bool p : s.present)
    if (!p) return false;
  return true;
}
bool NonePresent(const LiveSample& s) {
  for (bool p : s.present)
    if (p) return false;
  return true;
}

/// The events of `reason` among `ev`.
std::vector<SourceEvent> Of(const std::vector<SourceEvent>& ev, const std::string& reason) {
  std::vector<SourceEvent> out;
  for (const auto& e : ev)
    if (e.reason == reason) out.push_back(e);
  return out;
}

std::string Dump(const std::vector<SourceEvent>& ev) {
  std::string s;
  for (const auto& e : ev) s += std::to_string(e.t_s) + " " + e.channel + " " + e.reason + " " + e.evidence + "\n";
  return s;
}

class ModbusSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test_support::FreshTestDir("modbus_source_test", "run");
    fs::create_directories(dir_);
    record_ = dir_ / "record.csv";
    test_support::WriteSyntheticRecord(record_, kRows, 11);
    rec_ = test_support::ReadCsv(record_);
    tags_ = fs::path(HRSG_SOURCE_DIR) / "data/live/example_tags.toml";
    map_ = ParseTagMap(tags_.string());
  }

  std::unique_ptr<LiveSource> Source(int port, ModbusSourceOptions opt = {}) {
    return MakeModbusSource(ModbusEndpoint{"127.0.0.1", port}, map_, opt);
  }

  /// One poll with a deadline `period_s` away; checks it returned by then
  /// (plus 100 ms of scheduling slack on a shared machine) and keeps its events.
  LiveSample PollOnce(LiveSource& src, double t_s, double period_s = 1.0) {
    const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(period_s));
    LiveSample s = src.Poll(t_s, deadline);
    const double late_s = std::chrono::duration<double>(Clock::now() - deadline).count();
    EXPECT_LT(late_s, 0.1) << "poll at t=" << t_s << " returned " << late_s << " s past its deadline";
    for (auto& e : src.TakeEvents()) events_.push_back(std::move(e));
    return s;
  }

  /// The sample equals record row `row` within each tag's quantisation.
  void ExpectRow(const LiveSample& s, int row) {
    const auto i = static_cast<std::size_t>(row);
    const std::pair<const char*, double> want[] = {
        {"y", s.m.y_c}, {"x2", s.m.x2_c}, {"t_in", s.m.t_in_c}, {"tgt", s.m.t_gt_c},
        {"steam_flow", s.m.steam_flow_kg_s}, {"u", s.u_kg_s}};
    const std::map<std::string, std::string> col = {{"y", "y_meas_c"},   {"x2", "x2_meas_c"},
                                                    {"t_in", "t_in_meas_c"}, {"tgt", "tgt_meas_c"},
                                                    {"steam_flow", "steam_flow_meas_kg_s"}, {"u", "u_cmd_kg_s"}};
    for (const auto& [role, got] : want) {
      const double v = rec_.Numbers(col.at(role))[i];
      EXPECT_NEAR(got, v, QuantisationError(*map_.Find(role), v)) << role << " row " << row;
    }
    ASSERT_TRUE(s.r_c.has_value());
    EXPECT_NEAR(*s.r_c, rec_.Numbers("r_c")[i], QuantisationError(*map_.Find("r"), rec_.Numbers("r_c")[i]));
    ASSERT_TRUE(s.unit_time_s.has_value());
    EXPECT_EQ(*s.unit_time_s, static_cast<double>(row));  // t_s = row, a uint16 counter
  }

  fs::path dir_, record_, tags_;
  test_support::Csv rec_;
  TagMap map_;
  std::vector<SourceEvent> events_;
};

TEST(ModbusUrl, Parses) {
  auto ep = ParseModbusUrl("modbus://10.1.2.3:1502");
  EXPECT_EQ(ep.host, "10.1.2.3");
  EXPECT_EQ(ep.port, 1502);
  ep = ParseModbusUrl("modbus://dcs-gw.plant.local");
  EXPECT_EQ(ep.host, "dcs-gw.plant.local");
  EXPECT_EQ(ep.port, 502);
  ep = ParseModbusUrl("modbus://[::1]:5020");
  EXPECT_EQ(ep.host, "::1");
  EXPECT_EQ(ep.port, 5020);
  for (const char* bad : {"tcp://h:1", "modbus://", "modbus://h:", "modbus://h:0", "modbus://h:65536",
                          "modbus://h:12x", "modbus://::1:502", "modbus://[::1", "modbus://a/b:1"})
    EXPECT_THROW(ParseModbusUrl(bad), std::invalid_argument) << bad;
}

TEST_F(ModbusSourceTest, ReadsTheRecordWithinQuantisationAndNeverWrites) {
  ModbusTestServer server(record_, tags_, dir_);
  auto src = Source(server.port());
  const int polls = 20;
  for (int i = 0; i < polls; ++i) {
    const LiveSample s = PollOnce(*src, i);
    ASSERT_TRUE(s.connected);
    ASSERT_TRUE(AllPresent(s)) << "poll " << i;
    ExpectRow(s, i);
  }
  const auto counts = server.Counts();
  EXPECT_EQ(counts.NonReads(), 0u) << "a request other than 0x03/0x04 reached the unit";
  // Two coalesced requests a poll: input 0..6 (y, x2, t_in, tgt, r, t, mode),
  // holding 100..103 (steam_flow, u).
  EXPECT_EQ(counts.by_function.at(4), static_cast<std::uint64_t>(polls));
  EXPECT_EQ(counts.by_function.at(3), static_cast<std::uint64_t>(polls));
  EXPECT_EQ(src->counters().requests, 2u * polls);
  EXPECT_EQ(src->counters().polls, static_cast<std::uint64_t>(polls));
  EXPECT_EQ(src->counters().polls_ok, static_cast<std::uint64_t>(polls));
  EXPECT_EQ(src->counters().connect_attempts, 1u);
  ASSERT_EQ(events_.size(), 1u) << Dump(events_);
  EXPECT_EQ(events_[0].reason, source_cause::kConnected);
}

TEST_F(ModbusSourceTest, CoalescesWithinTheGap) {
  // u moved to holding 200: 96 unused registers after steam_flow (100..101).
  std::string text = test_support::Slurp(tags_);
  const std::string from = "address = 102";
  text.replace(text.find(from), from.size(), "address = 200");
  const fs::path moved = dir_ / "moved.toml";
  test_support::WriteFile(moved, text);
  map_ = ParseTagMap(moved.string());
  for (const auto& [gap, per_poll] : std::vector<std::pair<int, std::uint64_t>>{{8, 3}, {100, 2}}) {
    ModbusTestServer server(record_, moved, dir_);
    ModbusSourceOptions opt;
    opt.max_gap_registers = gap;
    auto src = Source(server.port(), opt);
    for (int i = 0; i < 5; ++i) {
      const LiveSample s = PollOnce(*src, i);
      ASSERT_TRUE(AllPresent(s));
      ExpectRow(s, i);
    }
    EXPECT_EQ(server.Counts().requests, 5 * per_poll) << "gap " << gap;
    EXPECT_EQ(src->counters().requests, 5 * per_poll);
  }
}

TEST_F(ModbusSourceTest, ExceptionResponsesAreAnEpisode) {
  ModbusTestServer server(record_, tags_, dir_,
                          {"--exception-rows", "3:5", "--exception-code", "2", "--exception-role", "u"});
  auto src = Source(server.port());
  for (int i = 0; i < 9; ++i) {
    const LiveSample s = PollOnce(*src, i);
    const bool faulty = i >= 3 && i <= 5;
    EXPECT_TRUE(Present(s, Channel::kY)) << i;  // the input block is fine
    EXPECT_EQ(Present(s, Channel::kU), !faulty) << i;
    EXPECT_EQ(Present(s, Channel::kSteamFlow), !faulty) << i;  // same request as u
    if (faulty) {
      EXPECT_TRUE(std::isnan(s.u_kg_s));
    } else {
      ExpectRow(s, i);
    }
  }
  EXPECT_EQ(src->counters().exceptions, 3u);
  const auto ex = Of(events_, source_cause::kException);
  ASSERT_EQ(ex.size(), 1u) << Dump(events_);
  EXPECT_EQ(ex[0].t_s, 3.0);
  EXPECT_EQ(ex[0].channel, "steam_flow+u");
  const auto ev = nlohmann::json::parse(ex[0].evidence);
  EXPECT_EQ(ev.at("exception_code"), 2);
  EXPECT_EQ(ev.at("address"), 100);
  const auto rec = Of(events_, source_cause::kRecovered);
  ASSERT_EQ(rec.size(), 1u) << Dump(events_);
  EXPECT_EQ(rec[0].t_s, 6.0);
  EXPECT_EQ(nlohmann::json::parse(rec[0].evidence).at("failed_polls"), 3);
  EXPECT_EQ(server.Counts().NonReads(), 0u);
}

TEST_F(ModbusSourceTest, StallTimesOutWithinTheDeadlineAndRecovers) {
  ModbusTestServer server(record_, tags_, dir_, {"--stall-at-row", "3", "--stall-s", "2"});
  ModbusSourceOptions opt;
  opt.timeout_s = 0.5;
  auto src = Source(server.port(), opt);
  int polls = 0, missing = 0, ok_after = 0;
  const auto start = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - start).count() < 4.0 && ok_after < 3) {
    // Odd polls have 1 s to their deadline (the 0.5 s timeout bounds them),
    // even ones 0.3 s (the deadline bounds them: PollOnce checks it).
    const double period_s = polls % 2 ? 1.0 : 0.3;
    const auto t0 = Clock::now();
    const LiveSample s = PollOnce(*src, polls, period_s);
    const double took = std::chrono::duration<double>(Clock::now() - t0).count();
    EXPECT_LT(took, 0.5 + 0.1) << "a request waited past timeout_s";
    if (!AllPresent(s)) {
      ++missing;
    } else if (missing > 0) {
      ++ok_after;
    }
    ++polls;
  }
  EXPECT_GE(src->counters().timeouts, 4u) << "2 s of stall are at least 4 timeouts of 0.3 or 0.5 s";
  EXPECT_GE(missing, 3);
  EXPECT_EQ(ok_after, 3) << "no recovery after the stall";
  ASSERT_EQ(Of(events_, source_cause::kTimeout).size(), 1u) << Dump(events_);
  EXPECT_EQ(Of(events_, source_cause::kTimeout)[0].channel.rfind("y+", 0), 0u);
  EXPECT_EQ(Of(events_, source_cause::kRecovered).size(), 1u) << Dump(events_);
  EXPECT_EQ(Of(events_, source_cause::kDisconnected).size(), 0u) << "a timeout is not a lost connection";
  EXPECT_EQ(server.Counts().NonReads(), 0u);
}

TEST_F(ModbusSourceTest, KilledServerIsReconnectedWithBackoff) {
  auto server = std::make_unique<ModbusTestServer>(record_, tags_, dir_);
  const int port = server->port();
  ModbusSourceOptions opt;
  opt.initial_backoff_s = 0.05;
  opt.max_backoff_s = 0.2;
  auto src = Source(port, opt);
  int t = 0;
  for (; t < 5; ++t) ASSERT_TRUE(AllPresent(PollOnce(*src, t)));
  server->Kill();
  const auto killed = Clock::now();
  LiveSample s = PollOnce(*src, t++);
  EXPECT_TRUE(NonePresent(s));
  EXPECT_FALSE(s.connected);
  ASSERT_EQ(Of(events_, source_cause::kDisconnected).size(), 1u) << Dump(events_);
  // Down for ~0.8 s: the attempts back off (0.05, 0.1, 0.2, 0.2 ...).
  while (std::chrono::duration<double>(Clock::now() - killed).count() < 0.8) {
    EXPECT_TRUE(NonePresent(PollOnce(*src, t++, 0.02)));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const auto attempts_down = src->counters().connect_attempts - 1;
  EXPECT_GE(attempts_down, 3u);
  EXPECT_LE(attempts_down, 7u) << "polled every ~30 ms for 0.8 s: without back-off there would be ~25";
  server = std::make_unique<ModbusTestServer>(record_, tags_, dir_,
                                              std::vector<std::string>{"--start-row", "20"}, port, "restarted");
  bool back = false;
  for (int i = 0; i < 100 && !back; ++i) {
    s = PollOnce(*src, t++, 0.5);
    back = AllPresent(s);
    if (!back) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(back);
  ExpectRow(s, 20);  // the restarted server's first row
  const auto conn = Of(events_, source_cause::kConnected);
  ASSERT_EQ(conn.size(), 2u) << Dump(events_);  // the first connect, and the recovery
  const auto ev = nlohmann::json::parse(conn[1].evidence);
  EXPECT_GT(ev.at("outage_s").get<double>(), 0.0);
  EXPECT_GE(ev.at("attempts").get<int>(), 2);
  EXPECT_EQ(Of(events_, source_cause::kConnectFailed).size(), 0u) << "one episode: the drop, then the recovery";
  EXPECT_EQ(src->counters().reconnects, 1u);
  EXPECT_EQ(server->Counts().NonReads(), 0u);
}

/// A TCP port on 127.0.0.1 with nothing listening on it.
int RefusingPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);  // bound, never listened: connects are refused
  return ntohs(a.sin_port);
}

TEST_F(ModbusSourceTest, RefusingPortBacksOffDoublingToTheCap) {
  ModbusSourceOptions opt;
  opt.initial_backoff_s = 0.05;
  opt.max_backoff_s = 0.4;
  auto src = Source(RefusingPort(), opt);
  std::vector<Clock::time_point> attempt_at;
  const auto start = Clock::now();
  std::uint64_t seen = 0;
  int t = 0;
  while (std::chrono::duration<double>(Clock::now() - start).count() < 2.2) {
    const LiveSample s = PollOnce(*src, t++, 0.05);
    EXPECT_TRUE(NonePresent(s));
    EXPECT_FALSE(s.connected);
    if (src->counters().connect_attempts != seen) {
      seen = src->counters().connect_attempts;
      attempt_at.push_back(Clock::now());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  // Expected gaps 0.05, 0.1, 0.2, 0.4, 0.4, 0.4 ...: 0 + 0.05 + 0.15 + 0.35 +
  // 0.75 + 1.15 + 1.55 + 1.95 -> 8 attempts in 2.2 s.
  ASSERT_GE(attempt_at.size(), 6u);
  EXPECT_LE(attempt_at.size(), 9u);
  for (std::size_t i = 1; i < attempt_at.size(); ++i) {
    const double gap = std::chrono::duration<double>(attempt_at[i] - attempt_at[i - 1]).count();
    const double want = std::min(0.05 * std::pow(2.0, static_cast<double>(i - 1)), 0.4);
    EXPECT_GE(gap, want - 0.005) << "attempt " << i;
    EXPECT_LT(gap, want + 0.1) << "attempt " << i;
  }
  const auto failed = Of(events_, source_cause::kConnectFailed);
  ASSERT_EQ(failed.size(), 1u) << Dump(events_);  // one episode, not one event per attempt
  EXPECT_EQ(nlohmann::json::parse(failed[0].evidence).at("backoff_s"), 0.05);
  EXPECT_EQ(src->counters().polls_ok, 0u);
}

TEST_F(ModbusSourceTest, FrozenSampleClockIsStale) {
  ModbusTestServer server(record_, tags_, dir_, {"--freeze", "t:4"});
  auto src = Source(server.port());
  for (int i = 0; i < 10; ++i) {
    const LiveSample s = PollOnce(*src, i);
    if (i <= 4) {
      EXPECT_TRUE(AllPresent(s)) << i;
    } else {
      EXPECT_TRUE(NonePresent(s)) << i << ": the same sample read twice is not new data";
      EXPECT_EQ(s.unit_time_s, 4.0);
    }
  }
  EXPECT_EQ(src->counters().stale, 5u);
  const auto st = Of(events_, source_cause::kStale);
  ASSERT_EQ(st.size(), 1u) << Dump(events_);
  EXPECT_EQ(st[0].t_s, 5.0);
  EXPECT_EQ(st[0].channel, "t");
}

TEST_F(ModbusSourceTest, OutOfRangeIsPassedOnAndReported) {
  ModbusTestServer server(record_, tags_, dir_, {"--out-of-range", "y:3:4:700"});
  auto src = Source(server.port());
  for (int i = 0; i < 8; ++i) {
    const LiveSample s = PollOnce(*src, i);
    ASSERT_TRUE(AllPresent(s)) << i;
    if (i == 3 || i == 4) {
      EXPECT_NEAR(s.m.y_c, 700.0, 0.05) << "passed on as read";
    } else {
      ExpectRow(s, i);
    }
  }
  EXPECT_EQ(src->counters().out_of_range, 2u);
  const auto oor = Of(events_, source_cause::kOutOfRange);
  ASSERT_EQ(oor.size(), 1u) << Dump(events_);
  EXPECT_EQ(oor[0].channel, "y");
  EXPECT_EQ(oor[0].t_s, 3.0);
  const auto ev = nlohmann::json::parse(oor[0].evidence);
  EXPECT_NEAR(ev.at("value").get<double>(), 700.0, 0.05);
  EXPECT_EQ(ev.at("max"), 620.0);
  const auto rec = Of(events_, source_cause::kRecovered);
  ASSERT_EQ(rec.size(), 1u);
  EXPECT_EQ(rec[0].t_s, 5.0);
}

TEST_F(ModbusSourceTest, BadModeWordMakesEveryChannelNotPresent) {
  ModbusTestServer server(record_, tags_, dir_, {"--out-of-range", "mode:2:3:9"});
  auto src = Source(server.port());
  for (int i = 0; i < 6; ++i) {
    const LiveSample s = PollOnce(*src, i);
    EXPECT_EQ(NonePresent(s), i == 2 || i == 3) << i;
    EXPECT_EQ(AllPresent(s), !(i == 2 || i == 3)) << i;
  }
  EXPECT_EQ(src->counters().mode_bad, 2u);
  ASSERT_EQ(Of(events_, source_cause::kModeBad).size(), 1u) << Dump(events_);
  EXPECT_EQ(nlohmann::json::parse(Of(events_, source_cause::kModeBad)[0].evidence).at("raw"), 9);
}

TEST_F(ModbusSourceTest, MalformedResponsesAreGarbageNotACrash) {
  for (const char* kind : {"function", "length"}) {
    events_.clear();
    ModbusTestServer server(record_, tags_, dir_, {"--garbage-rows", "2:3", "--garbage-kind", kind});
    ModbusSourceOptions opt;
    opt.timeout_s = 0.3;
    auto src = Source(server.port(), opt);
    int ok_after = 0, bad = 0;
    for (int i = 0; i < 12 && ok_after < 2; ++i) {
      const LiveSample s = PollOnce(*src, i);
      for (double v : {s.m.y_c, s.m.x2_c, s.m.t_in_c, s.m.t_gt_c, s.m.steam_flow_kg_s, s.u_kg_s}) {
        if (!std::isnan(v)) {
          EXPECT_TRUE(std::isfinite(v));
        }
      }
      if (!AllPresent(s)) {
        ++bad;
      } else if (bad) {
        ++ok_after;
      }
    }
    EXPECT_GE(bad, 1) << kind;
    EXPECT_EQ(ok_after, 2) << kind << ": no recovery\n" << Dump(events_);
    EXPECT_EQ(src->counters().garbage, 2u) << kind;  // rows 2 and 3
    EXPECT_EQ(src->counters().timeouts, 0u) << kind;
    ASSERT_EQ(Of(events_, source_cause::kGarbage).size(), 1u) << kind << "\n" << Dump(events_);
    EXPECT_EQ(Of(events_, source_cause::kGarbage)[0].t_s, 2.0);
    ASSERT_EQ(Of(events_, source_cause::kRecovered).size(), 1u) << kind << "\n" << Dump(events_);
    EXPECT_EQ(server.Counts().NonReads(), 0u);
  }
}

// A limitation, pinned so that an upgrade that lifts it is noticed: libmodbus
// 3.1.6 checks the transaction and protocol ids of a TCP response but not its
// unit id (it does for RTU), so an answer naming another unit is taken as
// the requested unit's. The source cannot see the raw frame without a raw
// request function, which it must not use (read-only by construction).
TEST_F(ModbusSourceTest, WrongUnitIdIsNotSeenByLibmodbus316) {
  ModbusTestServer server(record_, tags_, dir_, {"--garbage-unit"});
  auto src = Source(server.port());
  for (int i = 0; i < 3; ++i) {
    const LiveSample s = PollOnce(*src, i);
    ASSERT_TRUE(AllPresent(s));
    ExpectRow(s, i);
  }
  EXPECT_EQ(src->counters().garbage, 0u);
}

}  // namespace
}  // namespace hrsg::live
