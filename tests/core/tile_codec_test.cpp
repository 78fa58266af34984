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

TEST(TileCodec, Float16BitsAreDeterministicAndLittleEndian) {
  const std::vector<float> rgba = SampleChannels();
  EXPECT_EQ(EncodeTilePixels(rgba, TilePrecision::kFloat16),
            EncodeTilePixels(rgba, TilePrecision::kFloat16));
  // 1.0 is 0x3C00 in binary16; 0.5 is 0x3800.
  const std::string bytes =
      EncodeTilePixels(std::vector<float>{1.0f, 0.5f, 0.0f, 1.0f}, TilePrecision::kFloat16);
  EXPECT_EQ(bytes, std::string("\x00\x3C\x00\x38\x00\x00\x00\x3C", 8));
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
