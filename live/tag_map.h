#pragma once
/// @file The tag map of a live unit (docs/live.md "Tag map"): for each
/// measurement role, where its value sits in the unit's Modbus registers and
/// how to read it. `hrsg shadow --tags TAGS.toml` reads one (ParseTagMap);
/// `hrsg serve --tags-out TAGS.toml` writes the map of what it serves
/// (FormatTagMap), in the same format, so the two round-trip.
///
/// Roles (the replay's column roles, supervisor/record_reader.h):
///   required  y, x2, t_in, tgt (degC), steam_flow (kg/s), u (kg/s: the
///             DCS's valve command, what the DCS applies; the shadow's
///             "recorded" command);
///   optional  r (degC: the DCS's setpoint; else --setpoint-c),
///             t (s: the unit's sample clock, a counter or seconds, used to
///             tell a new sample from the same one read twice),
///             mode (no unit: a DCS mode or quality word; a value outside
///             `good_values` makes every channel of that poll not present).
///
/// Sign and unit conventions: engineering value = raw * scale + offset, in
/// the role's unit (degC for temperatures, kg/s for flows and the valve
/// command, s for t); `unit` must name that unit as written here (a map in
/// degF or t/h is refused, not converted). Addresses are 0-based PDU
/// addresses (register 40001 of the old notation is holding address 0).
///
/// Errors: a map that does not parse, names an unknown role or key, misses
/// a required role or key, gives a role twice, or whose registers overlap
/// (same unit id and table, intersecting address ranges) is refused with
/// std::runtime_error "FILE:LINE: KEY: what is wrong", before anything
/// connects.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace hrsg::live {

/// Which Modbus table a tag is read from: holding registers (function 0x03)
/// or input registers (0x04). Nothing else is ever read, or written.
enum class RegisterTable { kHolding, kInput };
/// "holding", "input".
const char* ToString(RegisterTable t);

/// How the register(s) encode the value.
enum class ValueType { kInt16, kUint16, kInt32, kUint32, kFloat32 };
/// "int16", "uint16", "int32", "uint32", "float32".
const char* ToString(ValueType t);

/// 32-bit types: which register holds the high 16 bits. kHighFirst
/// (big-endian word order, "ABCD": the Modbus convention) or kLowFirst
/// ("CDAB", common in PLCs).
enum class WordOrder { kHighFirst, kLowFirst };
/// Within each register: kBig (as the protocol sends, high byte first) or
/// kSwapped (the two bytes exchanged: "BADC"/"DCBA" devices).
enum class ByteOrder { kBig, kSwapped };

/// One role's register(s).
struct Tag {
  std::string role;
  int unit_id{1};                          ///< Modbus unit (slave) id, 0..255
  RegisterTable table{RegisterTable::kHolding};
  int address{0};                          ///< first register, 0-based, 0..65535
  ValueType type{ValueType::kFloat32};
  WordOrder word_order{WordOrder::kHighFirst};
  ByteOrder byte_order{ByteOrder::kBig};
  double scale{1.0};                       ///< engineering = raw * scale + offset
  double offset{0.0};
  std::string unit;                        ///< "degC", "kg/s", "s", "" (mode)
  /// Plausible range of the engineering value [unit]: a value outside is
  /// reported (event) and refused by the loop's range check. Required for
  /// every role but mode.
  double min{0.0}, max{0.0};
  std::vector<std::int64_t> good_values;   ///< mode only: raw values meaning "data good"
  int line{0};                             ///< line of the tag's table in the file (messages)

  int RegisterCount() const;               ///< 1 (16-bit) or 2 (32-bit types)
};

/// Connection settings a map may carry (command-line options override).
struct ConnectionSpec {
  double timeout_s{0.5};   ///< response timeout of one request [s]
};

struct TagMap {
  std::string origin;                      ///< the file (or a name given to a text), for messages
  std::map<std::string, Tag> tags;         ///< by role
  ConnectionSpec connection;
  const Tag* Find(const std::string& role) const;  ///< nullptr if the map has no such role
};

/// Roles a map must have, and may have.
const std::vector<std::string>& RequiredRoles();
const std::vector<std::string>& OptionalRoles();
/// The unit a role's `unit` must name ("degC", "kg/s", "s", "" for mode).
/// @throws std::invalid_argument for an unknown role.
const char* RoleUnit(const std::string& role);

/// @throws std::runtime_error "FILE:LINE: KEY: ..." (see the file comment).
TagMap ParseTagMap(const std::string& path);
/// The same for a text; `origin` stands for the file name in messages.
TagMap ParseTagMapText(const std::string& text, const std::string& origin);
/// The map as TOML that ParseTagMapText reads back to an equal map (every
/// key written; numbers in shortest round-trip form).
std::string FormatTagMap(const TagMap& map);

}  // namespace hrsg::live
