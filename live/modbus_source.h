#pragma once
/// @file The live unit read over Modbus TCP (libmodbus), read-only by
/// construction: this file's implementation calls modbus_read_registers
/// (0x03) and modbus_read_input_registers (0x04) and no other libmodbus
/// function that sends a request (docs/live.md "Security"; the test counts
/// every request the server receives by function code).
///
/// Tags of one unit id and table whose registers are adjacent (gaps up to
/// ModbusSourceOptions::max_gap_registers) are read in one request (at most
/// 125 registers, the protocol's limit).
///
/// Connection: connected lazily on the first poll; a refused or dropped
/// connection is retried with bounded exponential back-off (initial_backoff_s
/// doubling to max_backoff_s, never blocking a poll past its deadline);
/// meanwhile every channel is not present and the loop holds.

#include <memory>
#include <string>

#include "live/source.h"
#include "live/tag_map.h"

namespace hrsg::live {

struct ModbusEndpoint {
  std::string host{"127.0.0.1"};
  int port{502};
};

/// "modbus://HOST:PORT" (PORT defaults to 502; HOST a name or an IPv4/IPv6
/// literal, [::1] bracketed). @throws std::invalid_argument naming the text.
ModbusEndpoint ParseModbusUrl(const std::string& url);

struct ModbusSourceOptions {
  double timeout_s{0.5};          ///< response timeout per request [s] (the map's connection.timeout_s unless given)
  double initial_backoff_s{0.5};  ///< first reconnect delay [s]
  double max_backoff_s{30.0};     ///< reconnect delays double up to this [s]
  int max_gap_registers{8};       ///< unused registers a coalesced read may span
};

/// @throws std::invalid_argument for bad options (never for network faults).
std::unique_ptr<LiveSource> MakeModbusSource(const ModbusEndpoint& endpoint, const TagMap& map,
                                             const ModbusSourceOptions& options);

}  // namespace hrsg::live
