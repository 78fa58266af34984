// OpenImageIO is loaded on first use (worker/image/image_module.h): a process that writes no
// image and reads no texture never maps it, and the first image loads it and is the right file.
// This binary links no OpenImageIO itself; ctest runs each test in a process of its own.
#include "worker/image/image_module.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "worker/image/image_io.h"
#include "worker/image/texture_images.h"

namespace tilecast {
namespace {

// Each test needs a process that has not loaded the module yet, as under ctest; run together
// (the binary by hand), the later ones skip.
#define SKIP_IF_ALREADY_LOADED()                                \
  if (image_module::Loaded())                                   \
  GTEST_SKIP() << "OpenImageIO already loaded in this process " \
                  "(ctest runs each test in its own)"

bool MapsOpenImageIo() {
  std::ifstream maps("/proc/self/maps");
  const std::string text((std::istreambuf_iterator<char>(maps)), std::istreambuf_iterator<char>());
  return text.find("libOpenImageIO") != std::string::npos;
}

std::filesystem::path TempFile(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("tilecast-image-module-" + std::to_string(getpid()) + "-" + name);
}

TEST(ImageModule, AProcessWithoutImagesOrTexturesNeverLoadsOpenImageIo) {
  SKIP_IF_ALREADY_LOADED();
  EXPECT_FALSE(MapsOpenImageIo());
  ConfigureTextureCache(64);  // What a worker does at start.
  SceneDesc untextured;
  untextured.materials.push_back(MaterialDesc{});
  EXPECT_TRUE(PrepareImageTextures(&untextured).ok());
  EXPECT_FALSE(untextured.texture_images) << "a scene without image textures gets no sampler";
  EXPECT_FALSE(image_module::Loaded());
  EXPECT_FALSE(MapsOpenImageIo());
}

TEST(ImageModule, TheFirstImageLoadsItAndIsTheRightFile) {
  SKIP_IF_ALREADY_LOADED();
  ASSERT_FALSE(MapsOpenImageIo());
  Image image(2, 1);
  image.rgba = {0.0f, 0.5f, 1.0f, 1.0f, 0.25f, 0.25f, 0.25f, 1.0f};
  const std::filesystem::path png = TempFile("first.png");
  ASSERT_TRUE(WriteImage(image, png).ok());
  EXPECT_TRUE(image_module::Loaded());
  EXPECT_TRUE(MapsOpenImageIo());
  const absl::StatusOr<Image> read = ReadImage(png);
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->width, 2);
  ASSERT_EQ(read->height, 1);
  for (size_t i = 0; i < image.rgba.size(); ++i) {
    EXPECT_NEAR(read->rgba[i], image.rgba[i], 0.01) << "value " << i;  // 8-bit sRGB.
  }
  std::filesystem::remove(png);
  // Errors still come from OpenImageIO, through the module.
  const absl::StatusOr<Image> missing = ReadImage(TempFile("missing.png"));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace tilecast
