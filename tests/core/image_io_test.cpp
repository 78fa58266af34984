#include "worker/image/image_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string_view>

namespace tilecast {
namespace {

std::filesystem::path TempPath(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("tilecast_image_io_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir / name;
}

Image Gradient() {
  Image image(7, 3);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 7; ++x) {
      float* p = image.pixel(x, y);
      p[0] = x / 6.0f;
      p[1] = y / 2.0f;
      p[2] = 3.5f;  // HDR value: kept by EXR, clamped by 8-bit formats.
      p[3] = 1.0f;
    }
  }
  return image;
}

TEST(ImageIoTest, ExrKeepsLinearFloatBitForBit) {
  const Image image = Gradient();
  const auto path = TempPath("a.exr");
  ASSERT_TRUE(WriteImage(image, path).ok());
  auto read = ReadImage(path);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->width, 7);
  EXPECT_EQ(read->height, 3);
  EXPECT_EQ(read->rgba, image.rgba);
}

TEST(ImageIoTest, PngIsEightBitSrgbClamped) {
  const Image image = Gradient();
  const auto path = TempPath("a.png");
  ASSERT_TRUE(WriteImage(image, path).ok());
  auto read = ReadImage(path);
  ASSERT_TRUE(read.ok()) << read.status();
  // Linear 0.5 encodes to sRGB 188/255 (0.7354); decoding gives back 0.5 within 8-bit steps.
  const float* mid = read->pixel(3, 0);
  EXPECT_NEAR(mid[0], 0.5f, 0.005f);
  EXPECT_EQ(read->pixel(0, 0)[0], 0.0f);
  EXPECT_EQ(read->pixel(6, 0)[0], 1.0f);
  EXPECT_EQ(mid[2], 1.0f);  // 3.5 clamped.
}

TEST(ImageIoTest, TiffAndJpegAreWritten) {
  for (const char* name : {"a.tif", "a.tiff", "a.jpg", "a.jpeg"}) {
    const auto path = TempPath(name);
    ASSERT_TRUE(WriteImage(Gradient(), path).ok()) << name;
    auto read = ReadImage(path);
    ASSERT_TRUE(read.ok()) << name;
    EXPECT_EQ(read->width, 7);
  }
}

TEST(ImageIoTest, UnknownExtensionIsAnErrorNamingIt) {
  auto status = WriteImage(Gradient(), TempPath("a.bmpx"));
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(".bmpx"), std::string_view::npos);
  EXPECT_EQ(WriteImage(Gradient(), TempPath("noext")).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ImageIoTest, UnwritablePathIsAnError) {
  EXPECT_FALSE(WriteImage(Gradient(), "/nonexistent-dir/x/a.png").ok());
}

}  // namespace
}  // namespace tilecast
