#include "worker/image/image_io.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <span>
#include <string>
#include <string_view>

namespace tilecast {
namespace {

std::filesystem::path TempDir() {
  return std::filesystem::temp_directory_path() /
         ("tilecast_image_io_" + std::to_string(::getpid()));
}

std::filesystem::path TempPath(const std::string& name) {
  std::filesystem::create_directories(TempDir());
  return TempDir() / name;
}

// The files these tests write go when the test process ends.
class RemoveTempDir : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(TempDir(), ec);
  }
};
const auto* const kRemoveTempDir = ::testing::AddGlobalTestEnvironment(new RemoveTempDir);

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

// A 7x3 image with every channel varying, alpha included, inside and outside [0, 1].
Image ColourfulPattern() {
  Image image(7, 3);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 7; ++x) {
      float* p = image.pixel(x, y);
      p[0] = x / 6.0f;
      p[1] = 0.002f + 0.4f * float(y);  // 0.002 is on the linear segment of the sRGB curve.
      p[2] = x % 2 ? 3.5f : 0.05f * float(x + y);  // 3.5: clamped to 1.
      p[3] = 0.25f + 0.1f * float(x);              // x * 255 never near a rounding tie.
    }
  }
  return image;
}

// 32x16, slowly varying in every channel (blue beyond 1 on the right: clamped), the kind of
// content JPEG keeps well even with its chroma subsampled.
Image SmoothPattern() {
  Image image(32, 16);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) {
      float* p = image.pixel(x, y);
      p[0] = 0.1f + 0.6f * float(x) / 31.0f;
      p[1] = 0.5f - 0.3f * float(y) / 15.0f;
      p[2] = 0.4f + 0.8f * float(x + y) / 46.0f;
      p[3] = 1.0f;
    }
  }
  return image;
}

// The 8-bit sRGB code of a linear value (IEC 61966-2-1), computed in double.
int ExpectedSrgbCode(double linear) {
  if (!(linear > 0.0)) return 0;
  if (linear >= 1.0) return 255;
  const double encoded =
      linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
  return int(std::lround(encoded * 255.0));
}

double DecodedSrgbCode(int code) {
  const double encoded = code / 255.0;
  return encoded <= 0.04045 ? encoded / 12.92 : std::pow((encoded + 0.055) / 1.055, 2.4);
}

struct RawFile {
  int width = 0, height = 0, channels = 0;
  OIIO::TypeDesc format;
  std::vector<uint8_t> codes;
};

// The file's own pixel codes, read without ReadImage's conversion.
RawFile ReadRaw(const std::filesystem::path& path) {
  RawFile raw;
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) {
    ADD_FAILURE() << "cannot open " << path;
    return raw;
  }
  const OIIO::ImageSpec& spec = in->spec();
  raw.width = spec.width;
  raw.height = spec.height;
  raw.channels = spec.nchannels;
  raw.format = spec.format;
  raw.codes.resize(size_t(spec.width) * spec.height * spec.nchannels);
  EXPECT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, raw.codes.data()));
  return raw;
}

// EncodeSrgb8 is a table of the curve's 255 boundaries, not the curve: every float within 300
// steps of each boundary gets the double-precision curve's code, as does a sweep of [0, 1].
TEST(ImageIoTest, SrgbCodesAreTheDoublePrecisionCurvesAtEveryBoundary) {
  int checked = 0, wrong = 0;
  std::string first_wrong;
  auto check = [&](float value) {
    ++checked;
    const int expected = ExpectedSrgbCode(value);
    if (EncodeSrgb8(value) != expected && wrong++ == 0) {
      first_wrong = std::to_string(value) + " -> " + std::to_string(EncodeSrgb8(value)) +
                    ", expected " + std::to_string(expected);
    }
  };
  for (int code = 1; code < 256; ++code) {
    float value =
        float(DecodedSrgbCode(code) - (DecodedSrgbCode(code) - DecodedSrgbCode(code - 1)) / 2);
    for (int step = 0; step < 300; ++step) value = std::nextafter(value, 0.0f);
    for (int step = 0; step < 600; ++step, value = std::nextafter(value, 1.0f)) check(value);
  }
  for (int i = 0; i <= 1'000'000; ++i) check(float(i) / 1'000'000.0f);
  EXPECT_EQ(wrong, 0) << "of " << checked << "; first: " << first_wrong;
  EXPECT_EQ(EncodeSrgb8(0.0f), 0);
  EXPECT_EQ(EncodeSrgb8(-0.5f), 0);
  EXPECT_EQ(EncodeSrgb8(std::nanf("")), 0);
  EXPECT_EQ(EncodeSrgb8(std::numeric_limits<float>::denorm_min()), 0);
  EXPECT_EQ(EncodeSrgb8(1.0f), 255);
  EXPECT_EQ(EncodeSrgb8(std::nextafter(1.0f, 0.0f)), 255);
  EXPECT_EQ(EncodeSrgb8(std::numeric_limits<float>::infinity()), 255);
  EXPECT_EQ(EncodeSrgb8(0.5f), 188);
}

// TIFF: 8-bit sRGB RGBA, every code exactly the sRGB encoding of the clamped value; reading it
// back gives the decoded code (so within half an 8-bit sRGB step of the original).
TEST(ImageIoTest, TiffStoresExactSrgbCodesAndAlpha) {
  const Image image = ColourfulPattern();
  for (const char* name : {"b.tif", "b.tiff"}) {
    const auto path = TempPath(name);
    ASSERT_TRUE(WriteImage(image, path).ok()) << name;
    const RawFile raw = ReadRaw(path);
    ASSERT_EQ(raw.width, 7) << name;
    ASSERT_EQ(raw.height, 3) << name;
    ASSERT_EQ(raw.channels, 4) << name;
    EXPECT_EQ(raw.format, OIIO::TypeDesc::UINT8) << name;
    auto read = ReadImage(path);
    ASSERT_TRUE(read.ok()) << read.status();
    ASSERT_EQ(read->width, 7);
    ASSERT_EQ(read->height, 3);
    for (int y = 0; y < 3; ++y) {
      for (int x = 0; x < 7; ++x) {
        const float* original = image.pixel(x, y);
        const uint8_t* codes = &raw.codes[(size_t(y) * 7 + x) * 4];
        const float* back = read->pixel(x, y);
        for (int c = 0; c < 3; ++c) {
          const int expected = ExpectedSrgbCode(original[c]);
          EXPECT_EQ(codes[c], expected) << name << " pixel " << x << "," << y << " channel " << c;
          EXPECT_NEAR(back[c], DecodedSrgbCode(expected), 1e-6)
              << name << " pixel " << x << "," << y << " channel " << c;
        }
        // Alpha is linear: round(alpha * 255).
        EXPECT_EQ(codes[3], std::lround(original[3] * 255.0)) << name << " " << x << "," << y;
        EXPECT_NEAR(back[3], std::lround(original[3] * 255.0) / 255.0, 1e-6);
      }
    }
  }
}

// JPEG: 8-bit sRGB RGB (no alpha: it reads back as 1), lossy. At quality 95 (with 4:2:0
// chroma subsampling) the smooth pattern comes back within a few codes (measured: 6); the
// budget, 12 codes, is twice that, yet far below what a wrong channel order, a missing sRGB
// encoding (linear 0.5 would be code 128 instead of 188) or a clamping bug produces.
TEST(ImageIoTest, JpegIsSrgbRgbWithinLossyTolerance) {
  const Image image = SmoothPattern();
  for (const char* name : {"b.jpg", "b.jpeg"}) {
    const auto path = TempPath(name);
    ASSERT_TRUE(WriteImage(image, path).ok()) << name;
    const RawFile raw = ReadRaw(path);
    ASSERT_EQ(raw.width, 32) << name;
    ASSERT_EQ(raw.height, 16) << name;
    ASSERT_EQ(raw.channels, 3) << name;
    auto read = ReadImage(path);
    ASSERT_TRUE(read.ok()) << read.status();
    ASSERT_EQ(read->width, 32);
    ASSERT_EQ(read->height, 16);
    int worst = 0;
    for (int y = 0; y < 16; ++y) {
      for (int x = 0; x < 32; ++x) {
        const uint8_t* codes = &raw.codes[(size_t(y) * 32 + x) * 3];
        for (int c = 0; c < 3; ++c) {
          const int error = std::abs(int(codes[c]) - ExpectedSrgbCode(image.pixel(x, y)[c]));
          worst = std::max(worst, error);
          EXPECT_LE(error, 12) << name << " pixel " << x << "," << y << " channel " << c;
          // ReadImage decodes the stored code to linear.
          EXPECT_NEAR(read->pixel(x, y)[c], DecodedSrgbCode(codes[c]), 1e-6);
        }
        EXPECT_EQ(read->pixel(x, y)[3], 1.0f);
      }
    }
    std::printf("%s: worst code error %d\n", name, worst);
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

// The coordinator writes images band by band (ImageBandWriter); the file must hold the same
// pixels as one written whole, and bands out of order or short are refused.
TEST(ImageIoTest, BandWriterWritesTheSameImageAsWriteImage) {
  const Image image = Gradient();
  for (const char* name : {"whole.exr", "whole.png"}) {
    const auto whole = TempPath(name);
    const auto banded = TempPath(std::string("banded-") + name);
    ASSERT_TRUE(WriteImage(image, whole).ok());
    const ImageFormat format = *ImageFormatFromPath(whole);
    auto writer = ImageBandWriter::Open(banded, format, image.width, image.height);
    ASSERT_TRUE(writer.ok()) << writer.status();
    const size_t row = size_t(image.width) * 4;
    ASSERT_TRUE((*writer)->WriteRows(0, 2, std::span(image.rgba).subspan(0, 2 * row)).ok());
    ASSERT_TRUE((*writer)->WriteRows(2, 1, std::span(image.rgba).subspan(2 * row, row)).ok());
    ASSERT_TRUE((*writer)->Close().ok());
    auto a = ReadImage(whole);
    auto b = ReadImage(banded);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->rgba, b->rgba) << name;
  }
}

TEST(ImageIoTest, BandWriterRefusesRowsOutOfOrderAndAShortImage) {
  const Image image = Gradient();
  const size_t row = size_t(image.width) * 4;
  auto writer = ImageBandWriter::Open(TempPath("bands.exr"), ImageFormat::kExr, 7, 3);
  ASSERT_TRUE(writer.ok());
  EXPECT_EQ((*writer)->WriteRows(1, 1, std::span(image.rgba).subspan(row, row)).code(),
            absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE((*writer)->WriteRows(0, 1, std::span(image.rgba).subspan(0, row)).ok());
  const absl::Status closed = (*writer)->Close();
  EXPECT_EQ(closed.code(), absl::StatusCode::kInternal);
  EXPECT_NE(closed.message().find("only 1 of 3 rows were written"), std::string::npos) << closed;
}

}  // namespace
}  // namespace tilecast
