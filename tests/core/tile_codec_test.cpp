// Tile pixels on the wire: float32 is exact, float16 stays within binary16's rounding error,
// never produces Inf, and gives the same bits every time.
#include "common/types/tile_codec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace tilecast {
namespace {

// A spread of radiance-like values: many magnitudes, including exact zeros and ones.
std::vector<float> SampleChannels() {
  std::vector<float> rgba = {0.0f, 1.0f, 0.5f, 1.0f, 1e-3f, 0.18f, 3.75f, 1.0f};
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> exponent(-14.0f, 15.0f);
  for (int i = 0; i < 4000; ++i) rgba.push_back(std::exp2(exponent(rng)));
  return rgba;
}

std::vector<float> RoundTrip(const std::vector<float>& rgba, TilePrecision precision) {
  const std::string bytes = EncodeTilePixels(rgba, precision);
  EXPECT_EQ(bytes.size(), rgba.size() / 4 * TileBytesPerPixel(precision));
  std::vector<float> decoded(rgba.size());
  EXPECT_TRUE(DecodeTilePixels(bytes, precision, decoded).ok());
  return decoded;
}

TEST(TileCodec, Float32RoundTripIsExact) {
  std::vector<float> rgba = SampleChannels();
  rgba.push_back(1e30f);
  rgba.push_back(std::numeric_limits<float>::denorm_min());
  rgba.push_back(-0.0f);
  rgba.push_back(123456.789f);
  const std::vector<float> decoded = RoundTrip(rgba, TilePrecision::kFloat32);
  ASSERT_EQ(decoded.size(), rgba.size());
  EXPECT_EQ(std::memcmp(decoded.data(), rgba.data(), rgba.size() * sizeof(float)), 0);
  EXPECT_EQ(TileBytesPerPixel(TilePrecision::kFloat32), 16u);
}

TEST(TileCodec, Float16RelativeErrorIsAtMostHalfAnUlp) {
  const std::vector<float> rgba = SampleChannels();
  const std::vector<float> decoded = RoundTrip(rgba, TilePrecision::kFloat16);
  const double bound = std::ldexp(1.0, -11);
  for (size_t i = 0; i < rgba.size(); ++i) {
    if (rgba[i] == 0.0f) {
      EXPECT_EQ(decoded[i], 0.0f);
      continue;
    }
    ASSERT_GE(rgba[i], std::ldexp(1.0f, -14)) << "the sample should stay in the normal range";
    const double relative = std::abs(double(decoded[i]) - rgba[i]) / rgba[i];
    EXPECT_LE(relative, bound) << rgba[i] << " -> " << decoded[i];
  }
  EXPECT_EQ(TileBytesPerPixel(TilePrecision::kFloat16), 8u);
  // Values binary16 represents exactly come back exactly.
  EXPECT_EQ(RoundTrip({1.0f, 0.5f, 0.25f, 2048.0f}, TilePrecision::kFloat16),
            (std::vector<float>{1.0f, 0.5f, 0.25f, 2048.0f}));
}

TEST(TileCodec, Float16RoundsToNearestEven) {
  // 1 + 2^-11 lies halfway between 1 and the next half, 1 + 2^-10: ties go to the even one.
  const float tie_down = 1.0f + std::ldexp(1.0f, -11);
  const float tie_up = 1.0f + 3 * std::ldexp(1.0f, -11);
  const std::vector<float> decoded = RoundTrip({tie_down, tie_up, 0, 0}, TilePrecision::kFloat16);
  EXPECT_EQ(decoded[0], 1.0f);
  EXPECT_EQ(decoded[1], 1.0f + 2 * std::ldexp(1.0f, -10));
}

TEST(TileCodec, Float16ClampsHugeValuesInsteadOfOverflowingToInf) {
  const std::vector<float> rgba = {65504.0f, 65520.0f, 1e9f, std::numeric_limits<float>::max(),
                                   -1e9f,    1.0f,     0.0f, 1.0f};
  const std::vector<float> decoded = RoundTrip(rgba, TilePrecision::kFloat16);
  for (float v : decoded) EXPECT_TRUE(std::isfinite(v)) << v;
  EXPECT_EQ(decoded[0], kMaxFloat16);
  EXPECT_EQ(decoded[1], kMaxFloat16);
  EXPECT_EQ(decoded[2], kMaxFloat16);
  EXPECT_EQ(decoded[3], kMaxFloat16);
  EXPECT_EQ(decoded[4], -kMaxFloat16);
}

// IEEE 754 binary16 bits of `value`, computed from the format's definition in double (exact
// for every float input) with round-half-to-even, after the codec's documented clamp to the
// largest finite half. Independent of Imath, which the codec uses.
uint16_t ReferenceHalfBits(float value) {
  const uint16_t sign = std::signbit(value) ? 0x8000 : 0;
  const double magnitude = std::abs(double(value));
  if (magnitude >= 65504.0) return sign | 0x7BFF;  // Clamped: never Inf.
  if (magnitude < 0x1p-14) {
    // Subnormal: a count of 2^-24 units. 1024 units carry into the smallest normal, 0x0400.
    return sign | uint16_t(std::nearbyint(magnitude * 0x1p24));
  }
  int frexp_exponent = 0;
  std::frexp(magnitude, &frexp_exponent);
  const int exponent = frexp_exponent - 1;  // magnitude in [2^exponent, 2^(exponent + 1)).
  const double mantissa = std::nearbyint((std::ldexp(magnitude, -exponent) - 1.0) * 1024.0);
  // A mantissa rounded up to 1024 carries into the exponent, as in the hardware format.
  return sign | uint16_t((uint32_t(exponent + 15) << 10) + uint32_t(mantissa));
}

std::vector<uint16_t> EncodedHalfBits(const std::vector<float>& values) {
  const std::string bytes = EncodeTilePixels(values, TilePrecision::kFloat16);
  EXPECT_EQ(bytes.size(), values.size() * 2);
  std::vector<uint16_t> bits;
  for (size_t i = 0; i + 1 < bytes.size(); i += 2) {
    // Little-endian on the wire, whatever the host.
    bits.push_back(uint16_t(uint8_t(bytes[i]) | (uint16_t(uint8_t(bytes[i + 1])) << 8)));
  }
  return bits;
}

TEST(TileCodec, Float16BitsAreIeeeBinary16AndLittleEndian) {
  // Known binary16 encodings (IEEE 754-2008 table values), covering ties to even, the
  // subnormal range and the clamp to the largest finite value instead of Inf.
  const struct {
    float value;
    uint16_t bits;
  } known[] = {
      {1.0f, 0x3C00},
      {0.5f, 0x3800},
      {-2.0f, 0xC000},
      {0.0f, 0x0000},
      {-0.0f, 0x8000},
      {0.1f, 0x2E66},
      {1.0f / 3.0f, 0x3555},
      {65504.0f, 0x7BFF},                                // Largest finite.
      {65520.0f, 0x7BFF},                                // IEEE rounds this to Inf: clamped.
      {1e9f, 0x7BFF},                                    // Clamped.
      {-1e9f, 0xFBFF},                                   // Clamped, sign kept.
      {std::numeric_limits<float>::infinity(), 0x7BFF},  // Clamped.
      {0x1p-14f, 0x0400},                                // Smallest normal.
      {0x1p-24f, 0x0001},                                // Smallest subnormal.
      {1023 * 0x1p-24f, 0x03FF},                         // Largest subnormal.
      {0x1p-25f, 0x0000},                                // Tie between 0 and 2^-24: even, 0.
      {3 * 0x1p-25f, 0x0002},                            // Tie between 1 and 2 units: 2.
      {1.0f + 0x1p-11f, 0x3C00},                         // Tie: down to the even 1.0.
      {1.0f + 3 * 0x1p-11f, 0x3C02},                     // Tie: up to the even mantissa 2.
      {2049.0f, 0x6800},                                 // Tie between 2048 and 2050: 2048.
      {2051.0f, 0x6802},                                 // Tie between 2050 and 2052: 2052.
      {1.0f + 0x1p-11f + 0x1p-20f, 0x3C01},              // Just above a tie: up.
  };
  std::vector<float> values;
  for (const auto& k : known) values.push_back(k.value);
  const std::vector<uint16_t> bits = EncodedHalfBits(values);
  ASSERT_EQ(bits.size(), values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    EXPECT_EQ(bits[i], known[i].bits)
        << std::hexfloat << values[i] << std::defaultfloat << " (" << values[i] << ")";
    // The reference encoder agrees with the table, so it can be trusted on the sweep below.
    EXPECT_EQ(ReferenceHalfBits(values[i]), known[i].bits) << values[i];
  }
  // Byte order on the wire: 1.0 is 0x3C00, so its bytes are 00 3C.
  EXPECT_EQ(EncodeTilePixels(std::vector<float>{1.0f, 0.5f, 0.0f, 1.0f}, TilePrecision::kFloat16),
            std::string("\x00\x3C\x00\x38\x00\x00\x00\x3C", 8));

  // A sweep over every magnitude the codec sees, both signs, and the subnormal half range.
  std::vector<float> sweep = SampleChannels();
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> exponent(-26.0f, 17.0f);
  for (int i = 0; i < 4000; ++i) sweep.push_back((i % 2 ? -1.0f : 1.0f) * std::exp2(exponent(rng)));
  const std::vector<uint16_t> sweep_bits = EncodedHalfBits(sweep);
  ASSERT_EQ(sweep_bits.size(), sweep.size());
  int mismatches = 0;
  for (size_t i = 0; i < sweep.size(); ++i) {
    if (sweep_bits[i] != ReferenceHalfBits(sweep[i]) && ++mismatches <= 10) {
      ADD_FAILURE() << sweep[i] << ": codec 0x" << std::hex << sweep_bits[i] << ", binary16 0x"
                    << ReferenceHalfBits(sweep[i]);
    }
  }
  EXPECT_EQ(mismatches, 0);
}

TEST(TileCodec, DecodeRejectsAWrongSizeNamingBothSizes) {
  std::vector<float> out(8);
  const absl::Status status = DecodeTilePixels(std::string(15, '\0'), TilePrecision::kFloat16, out);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("15 bytes"), std::string_view::npos) << status;
  EXPECT_NE(status.message().find("expected 16"), std::string_view::npos) << status;
  EXPECT_EQ(DecodeTilePixels(std::string(16, '\0'), TilePrecision::kFloat32, out).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(TileCodec, PrecisionNamesParse) {
  EXPECT_EQ(*ParseTilePrecision("float16"), TilePrecision::kFloat16);
  EXPECT_EQ(*ParseTilePrecision("float32"), TilePrecision::kFloat32);
  const auto bad = ParseTilePrecision("fp8", "--tile-precision");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("--tile-precision"), std::string_view::npos);
  EXPECT_EQ(TilePrecisionName(TilePrecision::kFloat16), "float16");
}

}  // namespace
}  // namespace tilecast
