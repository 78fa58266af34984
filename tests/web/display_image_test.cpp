// The dashboard's display picture (server/web/display_image.h): sizes, the nearest-sample
// mapping, and that any tiling of an image paints every display pixel exactly once, with the
// image pixel at its centre, whatever the tile sizes.
#include "server/web/display_image.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

namespace tilecast::server::web {
namespace {

TEST(DisplayImage, SizesFitTheLongerSideAndNeverEnlarge) {
  EXPECT_EQ(DisplaySizeFor(320, 240, 1024).width, 320);
  EXPECT_EQ(DisplaySizeFor(320, 240, 1024).height, 240);
  const DisplaySize uhd = DisplaySizeFor(3840, 2160, 1024);
  EXPECT_EQ(uhd.width, 1024);
  EXPECT_EQ(uhd.height, 576);
  const DisplaySize tall = DisplaySizeFor(10, 100000, 1000);
  EXPECT_EQ(tall.width, 1);  // Never below one pixel.
  EXPECT_EQ(tall.height, 1000);
  EXPECT_EQ(DisplaySizeFor(1, 1, 1024).pixel_count(), 1);
}

TEST(DisplayImage, EachDisplayPixelShowsTheImagePixelAtItsCentre) {
  // 10 image pixels on 4 display pixels: centres at 1.25, 3.75, 6.25, 8.75.
  EXPECT_EQ(SourceIndex(0, 10, 4), 1);
  EXPECT_EQ(SourceIndex(1, 10, 4), 3);
  EXPECT_EQ(SourceIndex(2, 10, 4), 6);
  EXPECT_EQ(SourceIndex(3, 10, 4), 8);
  for (int u = 0; u < 7; ++u) EXPECT_EQ(SourceIndex(u, 7, 7), u);  // Same size: identity.
}

// Tiles of `tile` px over a width x height image, each pixel's red its index: the painted
// display picture must hold every display pixel once, showing its centre pixel.
void CheckTiling(int width, int height, int tile, int max_side) {
  const DisplaySize display = DisplaySizeFor(width, height, max_side);
  std::vector<int> painted(size_t(display.pixel_count()), 0);
  std::vector<float> red(size_t(display.pixel_count()), -1.0f);
  for (int y0 = 0; y0 < height; y0 += tile) {
    for (int x0 = 0; x0 < width; x0 += tile) {
      const TileRect rect{x0, y0, std::min(width, x0 + tile), std::min(height, y0 + tile)};
      std::vector<float> rgba(size_t(rect.pixel_count()) * 4);
      for (int y = rect.y0; y < rect.y1; ++y) {
        for (int x = rect.x0; x < rect.x1; ++x) {
          const size_t at = (size_t(y - rect.y0) * size_t(rect.width()) + size_t(x - rect.x0)) * 4;
          rgba[at] = float(y * width + x);  // Exact in binary16 up to 2048.
          rgba[at + 3] = 1.0f;
        }
      }
      TileRect d;
      absl::StatusOr<std::vector<uint16_t>> halves = DecimateTile(
          rect,
          std::string_view(reinterpret_cast<const char*>(rgba.data()), rgba.size() * sizeof(float)),
          /*float16=*/false, width, height, display, &d);
      ASSERT_TRUE(halves.ok()) << halves.status();
      ASSERT_EQ(halves->size(), size_t(d.empty() ? 0 : d.pixel_count()) * 4);
      size_t at = 0;
      for (int v = d.y0; v < d.y1; ++v) {
        for (int u = d.x0; u < d.x1; ++u, at += 4) {
          ++painted[size_t(v) * size_t(display.width) + size_t(u)];
          red[size_t(v) * size_t(display.width) + size_t(u)] = HalfToFloat((*halves)[at]);
        }
      }
    }
  }
  for (int v = 0; v < display.height; ++v) {
    for (int u = 0; u < display.width; ++u) {
      const size_t i = size_t(v) * size_t(display.width) + size_t(u);
      ASSERT_EQ(painted[i], 1) << width << "x" << height << " tile " << tile << " at " << u << ","
                               << v;
      const int expected =
          SourceIndex(v, height, display.height) * width + SourceIndex(u, width, display.width);
      ASSERT_EQ(red[i], float(expected)) << u << "," << v;
    }
  }
}

TEST(DisplayImage, AnyTilingPaintsEveryDisplayPixelOnce) {
  CheckTiling(40, 30, 8, 1024);  // Display at image size.
  CheckTiling(40, 30, 7, 16);    // Odd tiles, scaled down.
  CheckTiling(45, 31, 1, 10);    // One-pixel tiles, most of them hold no display centre.
  CheckTiling(33, 17, 64, 5);    // One tile bigger than the image.
}

TEST(DisplayImage, Float16TilesAreCopiedAndBadSizesNameTheField) {
  const TileRect rect{0, 0, 2, 1};
  const std::vector<uint16_t> halves = {FloatToHalf(0.5f),
                                        FloatToHalf(1.0f),
                                        FloatToHalf(2.0f),
                                        FloatToHalf(1.0f),
                                        FloatToHalf(0.25f),
                                        0,
                                        0,
                                        FloatToHalf(1.0f)};
  const std::string bytes(reinterpret_cast<const char*>(halves.data()), halves.size() * 2);
  TileRect d;
  absl::StatusOr<std::vector<uint16_t>> out =
      DecimateTile(rect, bytes, /*float16=*/true, 2, 1, DisplaySize{2, 1}, &d);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(*out, halves);
  out = DecimateTile(rect, bytes.substr(2), true, 2, 1, DisplaySize{2, 1}, &d);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(out.status().message(), "rgba: 14 bytes for a 2x1 tile");
}

TEST(DisplayImage, HalvesRoundToNearestEven) {
  EXPECT_EQ(FloatToHalf(1.0f), 0x3c00);
  EXPECT_EQ(FloatToHalf(65504.0f), 0x7bff);
  EXPECT_EQ(FloatToHalf(1e6f), 0x7c00);                // Overflow: infinity.
  EXPECT_EQ(FloatToHalf(1.0f + 1.0f / 2048), 0x3c00);  // Halfway: to the even neighbour.
  EXPECT_EQ(FloatToHalf(1.0f + 3.0f / 2048), 0x3c02);
  EXPECT_EQ(HalfToFloat(0x0001), 5.9604644775390625e-8f);  // Smallest subnormal.
}

}  // namespace
}  // namespace tilecast::server::web
