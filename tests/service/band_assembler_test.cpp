#include "server/band_assembler.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace tilecast::server {
namespace {

// Tile pixels as they travel and are stored: value = 100 * y + x in every channel.
std::string TileBytes(const TileRect& rect, TilePrecision precision = TilePrecision::kFloat32) {
  std::vector<float> rgba;
  for (int y = rect.y0; y < rect.y1; ++y) {
    for (int x = rect.x0; x < rect.x1; ++x) {
      for (int c = 0; c < 4; ++c) rgba.push_back(float(100 * y + x));
    }
  }
  return EncodeTilePixels(rgba, precision);
}

struct Band {
  int y, rows;
  std::vector<float> rgba;
};

TEST(BandAssembler, SendsEachBandOnceItIsComplete) {
  std::vector<Band> bands;
  BandAssembler a(5, 3, 2, TilePrecision::kFloat32, [&](int y, int rows, std::span<const float> p) {
    bands.push_back({y, rows, {p.begin(), p.end()}});
    return absl::OkStatus();
  });
  // Row order, as the store reads them: band [0, 2) then the clipped band [2, 3).
  for (TileRect r : {TileRect{0, 0, 2, 2}, TileRect{2, 0, 4, 2}, TileRect{4, 0, 5, 2}}) {
    ASSERT_TRUE(a.Add(r, TileBytes(r)).ok());
  }
  EXPECT_TRUE(bands.empty());  // Not sent until a tile of the next band (or Finish) arrives.
  for (TileRect r : {TileRect{0, 2, 2, 3}, TileRect{2, 2, 4, 3}, TileRect{4, 2, 5, 3}}) {
    ASSERT_TRUE(a.Add(r, TileBytes(r)).ok());
  }
  ASSERT_EQ(bands.size(), 1u);
  ASSERT_TRUE(a.Finish().ok());
  ASSERT_EQ(bands.size(), 2u);
  EXPECT_EQ(bands[0].y, 0);
  EXPECT_EQ(bands[0].rows, 2);
  EXPECT_EQ(bands[1].y, 2);
  EXPECT_EQ(bands[1].rows, 1);
  ASSERT_EQ(bands[1].rgba.size(), 5u * 1 * 4);
  for (int y = 0; y < 2; ++y) {
    for (int x = 0; x < 5; ++x) EXPECT_EQ(bands[0].rgba[(y * 5 + x) * 4], float(100 * y + x));
  }
  EXPECT_EQ(bands[1].rgba[4 * 4 + 3], 204.0f);
}

TEST(BandAssembler, DecodesHalfPrecisionTiles) {
  std::vector<float> out;
  BandAssembler a(2, 1, 4, TilePrecision::kFloat16, [&](int, int, std::span<const float> p) {
    out.assign(p.begin(), p.end());
    return absl::OkStatus();
  });
  ASSERT_TRUE(a.Add({0, 0, 2, 1}, TileBytes({0, 0, 2, 1}, TilePrecision::kFloat16)).ok());
  ASSERT_TRUE(a.Finish().ok());
  ASSERT_EQ(out.size(), 8u);
  EXPECT_EQ(out[4], 1.0f);
}

TEST(BandAssembler, MissingTileIsDataLossNamingTheBand) {
  BandAssembler a(4, 4, 2, TilePrecision::kFloat32,
                  [](int, int, std::span<const float>) { return absl::OkStatus(); });
  ASSERT_TRUE(a.Add({0, 0, 2, 2}, TileBytes({0, 0, 2, 2})).ok());
  // The tile [2, 4) x [0, 2) never came: moving on to the next band finds the hole.
  const absl::Status next = a.Add({0, 2, 2, 4}, TileBytes({0, 2, 2, 4}));
  EXPECT_EQ(next.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(next.message().find("band at y 0: 4 of 8 pixels"), std::string::npos) << next;
}

TEST(BandAssembler, RefusesTilesOutOfOrderOrOfTheWrongSize) {
  BandAssembler a(4, 4, 2, TilePrecision::kFloat32,
                  [](int, int, std::span<const float>) { return absl::OkStatus(); });
  ASSERT_TRUE(a.Add({0, 0, 2, 2}, TileBytes({0, 0, 2, 2})).ok());
  ASSERT_TRUE(a.Add({2, 0, 4, 2}, TileBytes({2, 0, 4, 2})).ok());
  ASSERT_TRUE(a.Add({0, 2, 2, 4}, TileBytes({0, 2, 2, 4})).ok());
  // A tile of the band already sent.
  EXPECT_EQ(a.Add({0, 0, 2, 2}, TileBytes({0, 0, 2, 2})).code(), absl::StatusCode::kDataLoss);
  // Wrong byte count for its rectangle.
  EXPECT_EQ(a.Add({2, 2, 4, 4}, "abc").code(), absl::StatusCode::kDataLoss);
  // Outside the image.
  EXPECT_EQ(a.Add({3, 2, 5, 4}, TileBytes({3, 2, 5, 4})).code(), absl::StatusCode::kDataLoss);
  // Finish with the last tile missing.
  EXPECT_EQ(a.Finish().code(), absl::StatusCode::kDataLoss);
}

TEST(BandAssembler, SinkErrorsStopTheAssembly) {
  BandAssembler a(1, 2, 1, TilePrecision::kFloat32, [](int, int, std::span<const float>) {
    return absl::ResourceExhaustedError("disk full");
  });
  ASSERT_TRUE(a.Add({0, 0, 1, 1}, TileBytes({0, 0, 1, 1})).ok());
  EXPECT_EQ(a.Add({0, 1, 1, 2}, TileBytes({0, 1, 1, 2})).code(),
            absl::StatusCode::kResourceExhausted);
}

TEST(BandAssembler, BandBytesIsOneBandOfFloatRgba) {
  EXPECT_EQ(BandAssembler::BandBytes(16384, 16384, 32), int64_t(16384) * 32 * 16);
  EXPECT_EQ(BandAssembler::BandBytes(100, 10, 32), int64_t(100) * 10 * 16);  // Clipped.
}

}  // namespace
}  // namespace tilecast::server
