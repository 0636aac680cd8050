// The register codec (live/registers.h): hand-computed encodings for every
// type x word order x byte order, round trips within QuantisationError over
// seeded random values, saturation of the integer types.

#include "live/registers.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace hrsg::live {
namespace {

Tag MakeTag(ValueType type, WordOrder w = WordOrder::kHighFirst, ByteOrder b = ByteOrder::kBig, double scale = 1.0,
            double offset = 0.0) {
  Tag t;
  t.role = "y";
  t.type = type;
  t.word_order = w;
  t.byte_order = b;
  t.scale = scale;
  t.offset = offset;
  return t;
}

using Regs = std::vector<std::uint16_t>;

struct Case {
  ValueType type;
  WordOrder w;
  ByteOrder b;
  double value;
  Regs regs;  ///< computed by hand from the IEEE / two's complement bit patterns
};

TEST(Registers, HandComputedEncodings) {
  const auto H = WordOrder::kHighFirst, L = WordOrder::kLowFirst;
  const auto B = ByteOrder::kBig, S = ByteOrder::kSwapped;
  const std::vector<Case> cases = {
      // int16 -2 = 0xFFFE; 300 = 0x012C
      {ValueType::kInt16, H, B, -2.0, {0xFFFE}},
      {ValueType::kInt16, H, B, 300.0, {0x012C}},
      {ValueType::kInt16, H, S, 300.0, {0x2C01}},
      {ValueType::kInt16, L, S, 300.0, {0x2C01}},  // word order means nothing for one register
      // uint16 65535, 4660 = 0x1234
      {ValueType::kUint16, H, B, 65535.0, {0xFFFF}},
      {ValueType::kUint16, H, B, 4660.0, {0x1234}},
      {ValueType::kUint16, L, S, 4660.0, {0x3412}},
      // int32 0x12345678 = 305419896 ("ABCD" / "CDAB" / "BADC" / "DCBA")
      {ValueType::kInt32, H, B, 305419896.0, {0x1234, 0x5678}},
      {ValueType::kInt32, L, B, 305419896.0, {0x5678, 0x1234}},
      {ValueType::kInt32, H, S, 305419896.0, {0x3412, 0x7856}},
      {ValueType::kInt32, L, S, 305419896.0, {0x7856, 0x3412}},
      // int32 -2 = 0xFFFFFFFE
      {ValueType::kInt32, H, B, -2.0, {0xFFFF, 0xFFFE}},
      {ValueType::kInt32, L, S, -2.0, {0xFEFF, 0xFFFF}},
      // uint32 0xDEADBEEF = 3735928559
      {ValueType::kUint32, H, B, 3735928559.0, {0xDEAD, 0xBEEF}},
      {ValueType::kUint32, L, B, 3735928559.0, {0xBEEF, 0xDEAD}},
      {ValueType::kUint32, H, S, 3735928559.0, {0xADDE, 0xEFBE}},
      {ValueType::kUint32, L, S, 3735928559.0, {0xEFBE, 0xADDE}},
      // float32 1.0f = 0x3F800000; -2.5f = 0xC0200000; 515.25f = 0x4400D000
      {ValueType::kFloat32, H, B, 1.0, {0x3F80, 0x0000}},
      {ValueType::kFloat32, L, B, 1.0, {0x0000, 0x3F80}},
      {ValueType::kFloat32, H, S, 1.0, {0x803F, 0x0000}},
      {ValueType::kFloat32, L, S, 1.0, {0x0000, 0x803F}},
      {ValueType::kFloat32, H, B, -2.5, {0xC020, 0x0000}},
      {ValueType::kFloat32, H, B, 515.25, {0x4400, 0xD000}},
      {ValueType::kFloat32, L, S, 515.25, {0x00D0, 0x0044}},
  };
  for (const auto& c : cases) {
    const Tag t = MakeTag(c.type, c.w, c.b);
    const Regs got = EncodeTag(t, c.value);
    EXPECT_EQ(got, c.regs) << ToString(c.type) << " " << c.value;
    EXPECT_EQ(DecodeTag(t, c.regs), c.value) << ToString(c.type) << " " << c.value;
  }
}

TEST(Registers, ScaleAndOffset) {
  // 515.0 degC in tenths: raw 5150 = 0x141E.
  const Tag t = MakeTag(ValueType::kInt16, WordOrder::kHighFirst, ByteOrder::kBig, 0.1);
  EXPECT_EQ(EncodeTag(t, 515.0), Regs{0x141E});
  EXPECT_NEAR(DecodeTag(t, Regs{0x141E}), 515.0, 1e-12);
  // offset -50, scale 0.01: 20.0 -> raw 7000 = 0x1B58.
  const Tag o = MakeTag(ValueType::kUint16, WordOrder::kHighFirst, ByteOrder::kBig, 0.01, -50.0);
  EXPECT_EQ(EncodeTag(o, 20.0), Regs{0x1B58});
  EXPECT_NEAR(DecodeTag(o, Regs{0x1B58}), 20.0, 1e-12);
  // A negative scale flips the sign: -0.5 per count, 10 -> raw -20.
  const Tag n = MakeTag(ValueType::kInt16, WordOrder::kHighFirst, ByteOrder::kBig, -0.5);
  EXPECT_EQ(EncodeTag(n, 10.0), Regs{0xFFEC});
}

TEST(Registers, IntegerTypesSaturate) {
  const double inf = std::numeric_limits<double>::infinity();
  struct Sat {
    ValueType type;
    double too_low, too_high;
    Regs low, high;
  };
  const std::vector<Sat> sats = {
      {ValueType::kInt16, -1e9, 1e9, {0x8000}, {0x7FFF}},
      {ValueType::kUint16, -5.0, 70000.0, {0x0000}, {0xFFFF}},
      {ValueType::kInt32, -1e12, 1e12, {0x8000, 0x0000}, {0x7FFF, 0xFFFF}},
      {ValueType::kUint32, -1.0, 1e12, {0x0000, 0x0000}, {0xFFFF, 0xFFFF}},
  };
  for (const auto& s : sats) {
    const Tag t = MakeTag(s.type);
    EXPECT_EQ(EncodeTag(t, s.too_low), s.low) << ToString(s.type);
    EXPECT_EQ(EncodeTag(t, s.too_high), s.high) << ToString(s.type);
    EXPECT_EQ(EncodeTag(t, -inf), s.low) << ToString(s.type);
    EXPECT_EQ(EncodeTag(t, inf), s.high) << ToString(s.type);
    EXPECT_EQ(DecodeTag(t, EncodeTag(t, std::nan(""))), 0.0) << ToString(s.type) << ": NaN is raw 0";
  }
  // float32 beyond its range is infinite, as IEEE rounding makes it.
  const Tag f = MakeTag(ValueType::kFloat32);
  EXPECT_EQ(DecodeTag(f, EncodeTag(f, 1e300)), inf);
  EXPECT_EQ(DecodeTag(f, EncodeTag(f, -1e300)), -inf);
  EXPECT_TRUE(std::isnan(DecodeTag(f, EncodeTag(f, std::nan("")))));
}

TEST(Registers, RoundTripWithinQuantisationError) {
  std::mt19937_64 rng(2023);
  const ValueType types[] = {ValueType::kInt16, ValueType::kUint16, ValueType::kInt32, ValueType::kUint32,
                             ValueType::kFloat32};
  std::uniform_real_distribution<double> unit01(0.0, 1.0);
  int checked = 0, exact_float = 0;
  for (ValueType type : types)
    for (WordOrder w : {WordOrder::kHighFirst, WordOrder::kLowFirst})
      for (ByteOrder b : {ByteOrder::kBig, ByteOrder::kSwapped})
        for (double scale : {0.1, 0.01, 1.0, -0.25, 3.7e-5})
          for (double offset : {0.0, -50.0, 273.15}) {
            const Tag t = MakeTag(type, w, b, scale, offset);
            double lo = 0.0, hi = 0.0;  // the engineering range of the raw type
            switch (type) {
              case ValueType::kInt16: lo = -32768; hi = 32767; break;
              case ValueType::kUint16: lo = 0; hi = 65535; break;
              case ValueType::kInt32: lo = -2147483648.0; hi = 2147483647.0; break;
              case ValueType::kUint32: lo = 0; hi = 4294967295.0; break;
              case ValueType::kFloat32: lo = -1e6; hi = 1e6; break;
            }
            for (int i = 0; i < 200; ++i) {
              const double raw = lo + (hi - lo) * unit01(rng);
              const double v = raw * scale + offset;
              const Regs regs = EncodeTag(t, v);
              ASSERT_EQ(static_cast<int>(regs.size()), t.RegisterCount());
              const double back = DecodeTag(t, regs);
              const double q = QuantisationError(t, v);
              EXPECT_LE(std::fabs(back - v), q) << ToString(type) << " scale " << scale << " v " << v;
              if (type == ValueType::kFloat32 && back == v) ++exact_float;
              ++checked;
            }
          }
  EXPECT_EQ(checked, 5 * 2 * 2 * 5 * 3 * 200);
  EXPECT_LT(exact_float, 100) << "random doubles are rarely floats: the test would not see a bad bound";
}

TEST(Registers, QuantisationErrorIsTheStatedBound) {
  // Integer types: half a count, plus a few double ulps.
  const Tag t = MakeTag(ValueType::kInt16, WordOrder::kHighFirst, ByteOrder::kBig, 0.1);
  EXPECT_NEAR(QuantisationError(t, 515.0), 0.05, 1e-12);
  // float32, scale 1: half the float spacing at |v| (2^-14 for 512 <= v < 1024).
  const Tag f = MakeTag(ValueType::kFloat32);
  EXPECT_NEAR(QuantisationError(f, 515.0), std::ldexp(1.0, -15), 1e-12);
  EXPECT_NEAR(QuantisationError(f, 1.5), std::ldexp(1.0, -24), 1e-14);
}

TEST(Registers, WrongRegisterCountThrows) {
  EXPECT_THROW(DecodeTag(MakeTag(ValueType::kFloat32), Regs{1}), std::invalid_argument);
  EXPECT_THROW(DecodeTag(MakeTag(ValueType::kInt16), Regs{1, 2}), std::invalid_argument);
}

}  // namespace
}  // namespace hrsg::live
