// The live unit read over Modbus TCP with libmodbus (live/modbus_source.h,
// docs/live.md "The Modbus source").
//
// Read-only by construction: the only libmodbus calls of this file that send
// anything to the unit are modbus_read_registers (function 0x03) and
// modbus_read_input_registers (0x04), besides modbus_connect and modbus_close.
// No write function code can leave this source, whatever the tag map says
// (tests/live/read_only_test.cc greps live/ for libmodbus's write calls;
// docs/live.md "Security").
//
// One poll: connect if down and due (bounded exponential back-off, kept on
// the monotonic clock), then one read request per coalesced block, the block
// holding y first, each with a timeout capped by the time left to the poll's
// deadline. A failed request leaves its tags not present; every fault is an
// episode with one event at its start and one at its end.

#include "live/modbus_source.h"

#include <modbus.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "formats/evidence.h"
#include "live/registers.h"

namespace hrsg::live {

ModbusEndpoint ParseModbusUrl(const std::string& url) {
  const std::string scheme = "modbus://";
  auto bad = [&](const std::string& why) {
    return std::invalid_argument("modbus source '" + url + "': " + why + " (expected modbus://HOST[:PORT])");
  };
  if (url.compare(0, scheme.size(), scheme) != 0) throw bad("not a modbus:// URL");
  std::string rest = url.substr(scheme.size());
  if (!rest.empty() && rest.back() == '/') rest.pop_back();
  ModbusEndpoint ep;
  std::string port_text;
  if (!rest.empty() && rest.front() == '[') {  // [IPv6]
    const auto close = rest.find(']');
    if (close == std::string::npos) throw bad("unclosed '[' of an IPv6 address");
    ep.host = rest.substr(1, close - 1);
    const std::string after = rest.substr(close + 1);
    if (!after.empty()) {
      if (after.front() != ':') throw bad("unexpected text after ']'");
      port_text = after.substr(1);
      if (port_text.empty()) throw bad("empty port");
    }
  } else {
    const auto colon = rest.rfind(':');
    if (colon != std::string::npos && rest.find(':') != colon) throw bad("an IPv6 address must be in brackets");
    ep.host = rest.substr(0, colon);
    if (colon != std::string::npos) {
      port_text = rest.substr(colon + 1);
      if (port_text.empty()) throw bad("empty port");
    }
  }
  if (ep.host.empty()) throw bad("no host");
  if (ep.host.find_first_of("/?#@ ") != std::string::npos) throw bad("the host has '/', '?', '#', '@' or a space");
  if (!port_text.empty()) {
    if (port_text.size() > 5 || port_text.find_first_not_of("0123456789") != std::string::npos)
      throw bad("port '" + port_text + "' is not a number");
    ep.port = std::stoi(port_text);
    if (ep.port < 1 || ep.port > 65535) throw bad("port " + port_text + " outside 1..65535");
  }
  return ep;
}

namespace {

using estimators::Channel;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

/// The loop channel a role feeds, if any.
std::optional<Channel> ChannelOf(const std::string& role) {
  if (role == "y") return Channel::kY;
  if (role == "x2") return Channel::kX2;
  if (role == "t_in") return Channel::kTin;
  if (role == "tgt") return Channel::kTgt;
  if (role == "steam_flow") return Channel::kSteamFlow;
  if (role == "u") return Channel::kU;
  return std::nullopt;
}

/// A libmodbus timeout of `s` seconds, at least 1 ms (0 would mean "wait
/// forever" for the byte timeout and is refused for the response timeout).
void SplitTimeout(double s, std::uint32_t& sec, std::uint32_t& usec) {
  const auto us = static_cast<std::int64_t>(std::max(1000.0, std::floor(s * 1e6)));
  sec = static_cast<std::uint32_t>(us / 1000000);
  usec = static_cast<std::uint32_t>(us % 1000000);
}

/// Which kind of request fault, by libmodbus's errno.
enum class Fault { kNone, kTimeout, kException, kGarbage, kConnection };

Fault Classify(int err) {
  if (err == ETIMEDOUT) return Fault::kTimeout;
  if (err >= EMBXILFUN && err <= EMBXGTAR) return Fault::kException;
  if (err == EMBBADCRC || err == EMBBADDATA || err == EMBBADEXC || err == EMBUNKEXC || err == EMBMDATA ||
      err == EMBBADSLAVE)
    return Fault::kGarbage;
  return Fault::kConnection;  // ECONNRESET, EPIPE, EBADF, ...: the socket is gone
}

const char* CauseOf(Fault f) {
  switch (f) {
    case Fault::kTimeout: return source_cause::kTimeout;
    case Fault::kException: return source_cause::kException;
    case Fault::kGarbage: return source_cause::kGarbage;
    default: return source_cause::kDisconnected;
  }
}

/// One coalesced read: registers [address, address + count) of one unit id
/// and table, holding `tags`.
struct Block {
  int unit_id{1};
  RegisterTable table{RegisterTable::kHolding};
  int address{0};
  int count{0};
  std::vector<const Tag*> tags;
  std::string channel;  ///< the roles, joined by '+': the `channel` of its events
  // The fault episode of this block.
  Fault fault{Fault::kNone};
  double fault_t0_s{0.0};
  std::uint64_t fault_polls{0};
};

/// An episode of one condition (out of range, stale, mode bad).
struct Episode {
  bool open{false};
  double t0_s{0.0};
  std::uint64_t polls{0};
};

class ModbusSource final : public LiveSource {
 public:
  ModbusSource(ModbusEndpoint ep, TagMap map, ModbusSourceOptions opt)
      : ep_(std::move(ep)), map_(std::move(map)), opt_(opt), backoff_s_(opt.initial_backoff_s) {
    BuildBlocks();
    ctx_ = modbus_new_tcp_pi(ep_.host.c_str(), std::to_string(ep_.port).c_str());
    if (!ctx_) throw std::invalid_argument("modbus source: cannot create a context for " + ep_.host);
    next_attempt_ = Clock::now();
  }
  ~ModbusSource() override {
    if (connected_) modbus_close(ctx_);
    modbus_free(ctx_);
  }
  ModbusSource(const ModbusSource&) = delete;
  ModbusSource& operator=(const ModbusSource&) = delete;

  LiveSample Poll(double t_s, Clock::time_point deadline) override;
  std::vector<SourceEvent> TakeEvents() override { return std::exchange(events_, {}); }
  const SourceCounters& counters() const override { return c_; }

 private:
  void BuildBlocks();
  bool EnsureConnected(double t_s, Clock::time_point deadline);
  void Drop(double t_s, int err, bool event);
  void SetTimeouts(Clock::time_point deadline);
  void ReadBlock(Block& b, double t_s, Clock::time_point deadline, std::map<std::string, double>& values);
  void Emit(double t_s, std::string channel, const char* reason, const formats::Evidence& ev) {
    events_.push_back({t_s, std::move(channel), reason, ev.Text()});
  }
  formats::Evidence BlockEvidence(const Block& b) const {
    formats::Evidence ev;
    ev.Int("unit_id", b.unit_id).Str("table", ToString(b.table)).Int("address", b.address).Int("count", b.count);
    return ev;
  }
  /// Opens or closes the episode `e` of `channel` as `bad` says; true if bad.
  bool Track(Episode& e, bool bad, double t_s, const std::string& channel, const char* reason,
             const formats::Evidence& ev);

  ModbusEndpoint ep_;
  TagMap map_;
  ModbusSourceOptions opt_;
  modbus_t* ctx_{nullptr};
  std::vector<Block> blocks_;
  std::vector<SourceEvent> events_;
  SourceCounters c_;

  // Connection.
  bool connected_{false};
  bool ever_connected_{false};
  bool resync_{false};           ///< closed after a timeout or garbage: reconnect at once, no episode
  double backoff_s_;
  Clock::time_point next_attempt_;
  bool conn_episode_{false};     ///< a connect-failed or disconnected episode is open
  double conn_t0_s_{0.0};
  std::uint64_t conn_attempts_{0};

  // Conditions.
  std::map<std::string, Episode> range_;
  Episode stale_, mode_;
  std::optional<double> last_t_;
};

void ModbusSource::BuildBlocks() {
  std::vector<const Tag*> tags;
  for (const auto& [role, tag] : map_.tags) tags.push_back(&tag);
  std::sort(tags.begin(), tags.end(), [](const Tag* a, const Tag* b) {
    return std::tie(a->unit_id, a->table, a->address) < std::tie(b->unit_id, b->table, b->address);
  });
  for (const Tag* t : tags) {
    const int end = t->address + t->RegisterCount();
    if (!blocks_.empty()) {
      Block& b = blocks_.back();
      const int gap = t->address - (b.address + b.count);
      if (b.unit_id == t->unit_id && b.table == t->table && gap <= opt_.max_gap_registers &&
          end - b.address <= 125) {
        b.count = end - b.address;
        b.tags.push_back(t);
        continue;
      }
    }
    blocks_.push_back(Block{t->unit_id, t->table, t->address, t->RegisterCount(), {t}, {}});
  }
  for (Block& b : blocks_)
    for (const Tag* t : b.tags) b.channel += (b.channel.empty() ? "" : "+") + t->role;
  // The block holding y first: every other value of a poll is read after y
  // (the test server's lock-step advances on y; docs/live.md).
  std::stable_partition(blocks_.begin(), blocks_.end(), [](const Block& b) {
    return std::any_of(b.tags.begin(), b.tags.end(), [](const Tag* t) { return t->role == "y"; });
  });
}

void ModbusSource::SetTimeouts(Clock::time_point deadline) {
  // A request waits for the response's first bytes (response timeout), then
  // up to twice for the rest (byte timeout: libmodbus reads a response in at
  // most three parts): the three together stay within min(timeout_s, time left).
  const double budget = std::max(0.0, std::min(opt_.timeout_s, Seconds(deadline - Clock::now())));
  const double byte_s = std::min(0.05, budget / 4.0);
  std::uint32_t s = 0, us = 0;
  SplitTimeout(budget - 2.0 * byte_s, s, us);
  modbus_set_response_timeout(ctx_, s, us);
  SplitTimeout(byte_s, s, us);
  modbus_set_byte_timeout(ctx_, s, us);
}

bool ModbusSource::EnsureConnected(double t_s, Clock::time_point deadline) {
  if (connected_) return true;
  const auto now = Clock::now();
  if (now < next_attempt_ || now >= deadline) return false;
  SetTimeouts(deadline);  // libmodbus bounds the TCP connect by the response timeout
  ++c_.connect_attempts;
  if (modbus_connect(ctx_) == 0) {
    connected_ = true;
    if (conn_episode_ || !ever_connected_) {
      formats::Evidence ev;
      ev.Str("host", ep_.host).Int("port", ep_.port);
      if (conn_episode_) {
        ev.Num("outage_s", t_s - conn_t0_s_).Int("attempts", static_cast<std::int64_t>(conn_attempts_ + 1));
        ++c_.reconnects;
      }
      Emit(t_s, "connection", source_cause::kConnected, ev);
    } else if (resync_) {
      ++c_.reconnects;
    }
    ever_connected_ = true;
    conn_episode_ = false;
    resync_ = false;
    conn_attempts_ = 0;
    backoff_s_ = opt_.initial_backoff_s;
    return true;
  }
  const int err = errno;
  modbus_close(ctx_);  // a failed connect may leave a socket open
  ++conn_attempts_;
  if (!conn_episode_) {
    conn_episode_ = true;
    conn_t0_s_ = t_s;
    formats::Evidence ev;
    ev.Str("host", ep_.host).Int("port", ep_.port).Str("error", modbus_strerror(err)).Int("attempt", 1)
        .Num("backoff_s", backoff_s_);
    Emit(t_s, "connection", source_cause::kConnectFailed, ev);
  }
  resync_ = false;
  next_attempt_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(backoff_s_));
  backoff_s_ = std::min(2.0 * backoff_s_, opt_.max_backoff_s);
  return false;
}

void ModbusSource::Drop(double t_s, int err, bool event) {
  modbus_close(ctx_);
  connected_ = false;
  next_attempt_ = Clock::now();  // the first reconnect is at once; back-off after it fails
  if (!event) {
    resync_ = true;
    return;
  }
  conn_episode_ = true;
  conn_t0_s_ = t_s;
  conn_attempts_ = 0;
  formats::Evidence ev;
  ev.Str("host", ep_.host).Int("port", ep_.port).Str("error", modbus_strerror(err));
  Emit(t_s, "connection", source_cause::kDisconnected, ev);
}

void ModbusSource::ReadBlock(Block& b, double t_s, Clock::time_point deadline,
                             std::map<std::string, double>& values) {
  std::uint16_t regs[125];
  SetTimeouts(deadline);
  modbus_set_slave(ctx_, b.unit_id);
  ++c_.requests;
  const int n = b.table == RegisterTable::kHolding ? modbus_read_registers(ctx_, b.address, b.count, regs)
                                                   : modbus_read_input_registers(ctx_, b.address, b.count, regs);
  Fault f = Fault::kNone;
  int err = 0;
  if (n != b.count) {
    err = n < 0 ? errno : EMBMDATA;
    f = n < 0 ? Classify(err) : Fault::kGarbage;
  }
  if (f == Fault::kNone) {
    if (b.fault != Fault::kNone) {
      formats::Evidence ev = BlockEvidence(b);
      ev.Str("after", CauseOf(b.fault)).Num("duration_s", t_s - b.fault_t0_s)
          .Int("failed_polls", static_cast<std::int64_t>(b.fault_polls));
      Emit(t_s, b.channel, source_cause::kRecovered, ev);
      b.fault = Fault::kNone;
    }
    for (const Tag* t : b.tags) {
      const auto off = static_cast<std::size_t>(t->address - b.address);
      values[t->role] = DecodeTag(*t, std::span<const std::uint16_t>(regs + off, static_cast<std::size_t>(t->RegisterCount())));
    }
    return;
  }
  if (f == Fault::kConnection) {
    Drop(t_s, err, true);
    return;  // the connection episode covers it; the block's own episode is unchanged
  }
  if (f == Fault::kTimeout) ++c_.timeouts;
  if (f == Fault::kException) ++c_.exceptions;
  if (f == Fault::kGarbage) ++c_.garbage;
  if (b.fault != f) {
    b.fault = f;
    b.fault_t0_s = t_s;
    b.fault_polls = 0;
    formats::Evidence ev = BlockEvidence(b);
    ev.Str("error", modbus_strerror(err));
    if (f == Fault::kException) ev.Int("exception_code", err - MODBUS_ENOBASE);
    Emit(t_s, b.channel, CauseOf(f), ev);
  }
  ++b.fault_polls;
  // After a timeout or a malformed response the stream may be out of step
  // (a late answer would be taken for the next request's): start afresh.
  if (f != Fault::kException) Drop(t_s, err, false);
}

bool ModbusSource::Track(Episode& e, bool bad, double t_s, const std::string& channel, const char* reason,
                         const formats::Evidence& ev) {
  if (bad) {
    if (!e.open) {
      e = Episode{true, t_s, 0};
      Emit(t_s, channel, reason, ev);
    }
    ++e.polls;
  } else if (e.open) {
    formats::Evidence end;
    end.Str("after", reason).Num("duration_s", t_s - e.t0_s).Int("polls", static_cast<std::int64_t>(e.polls));
    Emit(t_s, channel, source_cause::kRecovered, end);
    e.open = false;
  }
  return bad;
}

LiveSample ModbusSource::Poll(double t_s, Clock::time_point deadline) {
  ++c_.polls;
  LiveSample s;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  s.m = {t_s, nan, nan, nan, nan, nan};
  s.u_kg_s = nan;
  std::map<std::string, double> values;
  if (EnsureConnected(t_s, deadline)) {
    for (Block& b : blocks_) {
      if (!connected_ || Clock::now() >= deadline) break;  // the rest is not present this period
      ReadBlock(b, t_s, deadline, values);
    }
  }
  s.connected = connected_;
  bool all_bad = false;
  // Plausible ranges: values outside are passed on, and reported.
  for (const auto& [role, v] : values) {
    const Tag& tag = *map_.Find(role);
    if (role == "mode") continue;
    const bool out = !(v >= tag.min && v <= tag.max);
    if (out) ++c_.out_of_range;
    formats::Evidence ev;
    ev.Num("value", v).Num("min", tag.min).Num("max", tag.max).Str("unit", tag.unit);
    Track(range_[role], out, t_s, role, source_cause::kOutOfRange, ev);
  }
  // The unit's sample clock: the same sample read twice is not new data.
  if (auto it = values.find("t"); it != values.end()) {
    s.unit_time_s = it->second;
    const bool same = last_t_ && *last_t_ == it->second;
    if (same) ++c_.stale;
    formats::Evidence ev;
    ev.Num("unit_time_s", it->second);
    all_bad |= Track(stale_, same, t_s, "t", source_cause::kStale, ev);
    last_t_ = it->second;
  }
  if (auto it = values.find("mode"); it != values.end()) {
    const Tag& tag = *map_.Find("mode");
    const auto raw = static_cast<std::int64_t>(it->second);
    const bool bad = std::find(tag.good_values.begin(), tag.good_values.end(), raw) == tag.good_values.end();
    if (bad) ++c_.mode_bad;
    formats::Evidence ev;
    ev.Int("raw", raw);
    all_bad |= Track(mode_, bad, t_s, "mode", source_cause::kModeBad, ev);
  }
  if (!all_bad) {
    auto get = [&](const char* role, double& into) {
      auto it = values.find(role);
      if (it == values.end()) return;
      into = it->second;
      s.present[static_cast<std::size_t>(*ChannelOf(role))] = true;
    };
    get("y", s.m.y_c);
    get("x2", s.m.x2_c);
    get("t_in", s.m.t_in_c);
    get("tgt", s.m.t_gt_c);
    get("steam_flow", s.m.steam_flow_kg_s);
    get("u", s.u_kg_s);
    if (auto it = values.find("r"); it != values.end()) s.r_c = it->second;
  }
  if (std::all_of(s.present.begin(), s.present.end(), [](bool p) { return p; })) ++c_.polls_ok;
  return s;
}

}  // namespace

std::unique_ptr<LiveSource> MakeModbusSource(const ModbusEndpoint& endpoint, const TagMap& map,
                                             const ModbusSourceOptions& options) {
  auto bad = [](const std::string& why) { return std::invalid_argument("modbus source options: " + why); };
  if (!(options.timeout_s > 0.0 && options.timeout_s <= 60.0)) throw bad("timeout_s must be in (0, 60] s");
  if (!(options.initial_backoff_s > 0.0 && std::isfinite(options.initial_backoff_s)))
    throw bad("initial_backoff_s must be > 0 s");
  if (!(options.max_backoff_s >= options.initial_backoff_s && std::isfinite(options.max_backoff_s)))
    throw bad("max_backoff_s must be finite and >= initial_backoff_s");
  if (options.max_gap_registers < 0 || options.max_gap_registers > 123) throw bad("max_gap_registers must be in 0..123");
  if (endpoint.port < 1 || endpoint.port > 65535) throw bad("port outside 1..65535");
  for (const auto& role : RequiredRoles())
    if (!map.Find(role)) throw bad("the tag map " + map.origin + " has no role '" + role + "'");
  return std::make_unique<ModbusSource>(endpoint, map, options);
}

}  // namespace hrsg::live
