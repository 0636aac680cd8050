#pragma once
/// @file A live measurement source (docs/live.md): what the shadow loop reads
/// every control period. The loop does not know which source it has; the
/// Modbus TCP one (live/modbus_source.h) is the real one, tests also use
/// scripted sources.
///
/// Faults never throw out of Poll(): a dropped connection, a timeout, an
/// exception response, a value that fails to decode, a mode word that says
/// "bad" leave the affected channels not present for that period (the loop
/// holds as on lost data: estimators/input_quality.h INPUT_GAP) and are
/// reported as SourceEvents (episode start and end, with evidence) and
/// counted in SourceCounters. Values outside a tag's plausible range are
/// passed on as read (the loop's range check, configured from the map,
/// flags them INPUT_RANGE) and reported as events too.

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "estimators/input_quality.h"
#include "plant/sensors.h"

namespace hrsg::live {

using Clock = std::chrono::steady_clock;

/// Cause codes of source events (the `reason` of a `source` event in
/// events.csv).
namespace source_cause {
inline constexpr const char* kConnectFailed = "SOURCE_CONNECT_FAILED";  ///< refused / unreachable (each retry is not logged: the episode is)
inline constexpr const char* kDisconnected = "SOURCE_DISCONNECTED";     ///< an established connection dropped
inline constexpr const char* kConnected = "SOURCE_CONNECTED";           ///< (re)connected: the end of a connection episode
inline constexpr const char* kTimeout = "SOURCE_TIMEOUT";               ///< no response within the timeout
inline constexpr const char* kException = "SOURCE_EXCEPTION";           ///< a Modbus exception response (code in the evidence)
inline constexpr const char* kGarbage = "SOURCE_GARBAGE";               ///< a malformed response (wrong unit id, length, function)
inline constexpr const char* kOutOfRange = "SOURCE_OUT_OF_RANGE";       ///< a value outside its tag's plausible range
inline constexpr const char* kStale = "SOURCE_STALE";                   ///< the unit's sample clock (tag t) did not advance
inline constexpr const char* kModeBad = "SOURCE_MODE_BAD";              ///< the mode/quality word is not one of good_values
inline constexpr const char* kRecovered = "SOURCE_RECOVERED";           ///< a fault episode of a channel ended
}  // namespace source_cause

/// One source event: kind "source" in events.csv; `channel` is the role or
/// "connection"; `evidence` a JSON object text (address, unit id, exception
/// code, value, range, attempt count, back-off, duration of the episode ...).
struct SourceEvent {
  double t_s{0.0};         ///< the loop time of the poll it was seen in
  std::string channel;
  std::string reason;      ///< a source_cause code
  std::string evidence;
};

/// What one poll delivered.
struct LiveSample {
  plant::Measurements m;       ///< y, x2, t_in, t_gt, steam flow (NaN where not present)
  double u_kg_s{0.0};          ///< the DCS's valve command (NaN if not present)
  std::optional<double> r_c;   ///< the DCS's setpoint, if the map has it and it was read
  std::optional<double> unit_time_s;  ///< the unit's sample clock (tag t), if read
  /// Per estimators::Channel: a fresh value was read this period.
  std::array<bool, estimators::kChannelCount> present{};
  bool connected{false};
};

/// Running totals (kpis.json's `live` object, the status line).
struct SourceCounters {
  std::uint64_t polls{0}, polls_ok{0};          ///< polls, polls with every channel present
  std::uint64_t requests{0};                    ///< read requests sent (0x03/0x04 only)
  std::uint64_t timeouts{0}, exceptions{0}, garbage{0};
  std::uint64_t connect_attempts{0}, reconnects{0};
  std::uint64_t out_of_range{0}, stale{0}, mode_bad{0};
};

class LiveSource {
 public:
  virtual ~LiveSource() = default;
  /// Reads every tag once, giving up at `deadline` (the channels not read by
  /// then are not present). `t_s` is the loop time the sample is for (event
  /// times). Never throws for faults of the source or the network.
  virtual LiveSample Poll(double t_s, Clock::time_point deadline) = 0;
  /// The events seen since the last call, in order.
  virtual std::vector<SourceEvent> TakeEvents() = 0;
  virtual const SourceCounters& counters() const = 0;
};

}  // namespace hrsg::live
