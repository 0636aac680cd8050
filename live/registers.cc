// From Modbus registers to engineering values and back (live/registers.h,
// docs/live.md "Tag map"). The 16-bit words are in host order as libmodbus
// hands them over; a tag's byte order swaps the two bytes of each word, its
// word order says which word holds the high half of a 32-bit value.

#include "live/registers.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace hrsg::live {

namespace {

std::uint16_t SwapBytes(std::uint16_t w) { return static_cast<std::uint16_t>((w >> 8) | (w << 8)); }

std::uint16_t Word(const Tag& tag, std::uint16_t w) { return tag.byte_order == ByteOrder::kSwapped ? SwapBytes(w) : w; }

/// The 32 raw bits of a 2-register tag.
std::uint32_t Bits32(const Tag& tag, std::span<const std::uint16_t> regs) {
  const std::uint16_t a = Word(tag, regs[0]);
  const std::uint16_t b = Word(tag, regs[1]);
  const std::uint16_t hi = tag.word_order == WordOrder::kHighFirst ? a : b;
  const std::uint16_t lo = tag.word_order == WordOrder::kHighFirst ? b : a;
  return (static_cast<std::uint32_t>(hi) << 16) | lo;
}

std::vector<std::uint16_t> Regs32(const Tag& tag, std::uint32_t bits) {
  const auto hi = static_cast<std::uint16_t>(bits >> 16);
  const auto lo = static_cast<std::uint16_t>(bits & 0xFFFFu);
  if (tag.word_order == WordOrder::kHighFirst) return {Word(tag, hi), Word(tag, lo)};
  return {Word(tag, lo), Word(tag, hi)};
}

/// The integer type's raw range.
void RawRange(ValueType t, double& lo, double& hi) {
  switch (t) {
    case ValueType::kInt16: lo = -32768.0; hi = 32767.0; return;
    case ValueType::kUint16: lo = 0.0; hi = 65535.0; return;
    case ValueType::kInt32: lo = -2147483648.0; hi = 2147483647.0; return;
    case ValueType::kUint32: lo = 0.0; hi = 4294967295.0; return;
    case ValueType::kFloat32: break;
  }
  lo = -std::numeric_limits<double>::infinity();
  hi = std::numeric_limits<double>::infinity();
}

/// Slack for the double arithmetic of (v - offset) / scale and raw * scale
/// + offset: a few ulps of the magnitudes involved.
double ArithmeticSlack(const Tag& tag, double v) {
  return 8.0 * std::numeric_limits<double>::epsilon() * (std::fabs(v) + std::fabs(tag.offset) + std::fabs(tag.scale));
}

/// The float nearest x; beyond the float range, the infinity of its sign
/// (as IEEE rounding gives; a plain cast would be undefined there).
float ToFloat(double x) {
  if (std::isfinite(x) && std::fabs(x) > static_cast<double>(std::numeric_limits<float>::max()))
    return std::copysign(std::numeric_limits<float>::infinity(), static_cast<float>(x > 0 ? 1 : -1));
  return static_cast<float>(x);
}

}  // namespace

double DecodeTag(const Tag& tag, std::span<const std::uint16_t> regs) {
  if (static_cast<int>(regs.size()) != tag.RegisterCount())
    throw std::invalid_argument("DecodeTag: role '" + tag.role + "' (" + ToString(tag.type) + ") needs " +
                                std::to_string(tag.RegisterCount()) + " registers, got " +
                                std::to_string(regs.size()));
  double raw = 0.0;
  switch (tag.type) {
    case ValueType::kInt16: raw = static_cast<std::int16_t>(Word(tag, regs[0])); break;
    case ValueType::kUint16: raw = Word(tag, regs[0]); break;
    case ValueType::kInt32: raw = static_cast<std::int32_t>(Bits32(tag, regs)); break;
    case ValueType::kUint32: raw = Bits32(tag, regs); break;
    case ValueType::kFloat32: raw = std::bit_cast<float>(Bits32(tag, regs)); break;
  }
  return raw * tag.scale + tag.offset;
}

std::vector<std::uint16_t> EncodeTag(const Tag& tag, double value_eng) {
  const double x = (value_eng - tag.offset) / tag.scale;
  if (tag.type == ValueType::kFloat32) return Regs32(tag, std::bit_cast<std::uint32_t>(ToFloat(x)));
  double lo = 0.0, hi = 0.0;
  RawRange(tag.type, lo, hi);
  // Integer types have no NaN: it is raw 0 (a map that must mark bad data
  // uses float32 or a mode word). Infinities saturate like any large value.
  double raw = std::isnan(x) ? 0.0 : std::nearbyint(x);
  raw = std::clamp(raw, lo, hi);
  switch (tag.type) {
    case ValueType::kInt16:
      return {Word(tag, static_cast<std::uint16_t>(static_cast<std::int16_t>(raw)))};
    case ValueType::kUint16: return {Word(tag, static_cast<std::uint16_t>(raw))};
    case ValueType::kInt32:
      return Regs32(tag, static_cast<std::uint32_t>(static_cast<std::int32_t>(raw)));
    case ValueType::kUint32: return Regs32(tag, static_cast<std::uint32_t>(raw));
    case ValueType::kFloat32: break;
  }
  return {};
}

double QuantisationError(const Tag& tag, double value_eng) {
  if (tag.type != ValueType::kFloat32) return std::fabs(tag.scale) / 2.0 + ArithmeticSlack(tag, value_eng);
  const float f = std::fabs(ToFloat((value_eng - tag.offset) / tag.scale));
  // The spacing of floats at |raw| (the larger of the two around a power of
  // two); the nearest float is within half of it.
  const float up = std::nextafter(f, std::numeric_limits<float>::infinity());
  const double ulp = static_cast<double>(up) - static_cast<double>(f);
  return 0.5 * ulp * std::fabs(tag.scale) + ArithmeticSlack(tag, value_eng);
}

}  // namespace hrsg::live
