#pragma once
/// @file From Modbus registers to engineering values and back (docs/live.md
/// "Tag map"). Registers are 16-bit words as libmodbus hands them over (host
/// order, the protocol's big-endian already undone); the tag's byte and word
/// order say how the device packed its value into them.

#include <cstdint>
#include <span>
#include <vector>

#include "live/tag_map.h"

namespace hrsg::live {

/// The engineering value of `regs` (tag.RegisterCount() words, the first
/// being the register at tag.address): raw * scale + offset. A float32 that
/// is NaN or infinite decodes as it is (the loop's input check rejects it).
/// @throws std::invalid_argument if regs.size() != tag.RegisterCount().
double DecodeTag(const Tag& tag, std::span<const std::uint16_t> regs);

/// The registers that DecodeTag reads back as the value nearest `value_eng`:
/// integer types round (raw = round((value - offset) / scale)) and saturate
/// at the type's range; float32 rounds to the nearest float.
std::vector<std::uint16_t> EncodeTag(const Tag& tag, double value_eng);

/// Largest |DecodeTag(EncodeTag(v)) - v| for a v inside the type's range:
/// |scale| / 2 for the integer types; for float32, half a float ulp at |v|.
double QuantisationError(const Tag& tag, double value_eng);

}  // namespace hrsg::live
