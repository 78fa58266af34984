// The same scene and settings give bit-identical images whatever the tile size and thread count,
// and a scene pays only for the features it uses.
#include <gtest/gtest.h>
#include <xmmintrin.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string_view>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "tests/core/test_scenes.h"

namespace tilecast {
namespace {

using testing::AddMaterial;
using testing::AddQuad;
using testing::Build;
using testing::Diffuse;
using testing::Settings;

// Everything at once: spheres (mirror, glass), an instanced mesh, area and point lights.
SceneDesc RichScene() {
  SceneDesc desc;
  desc.camera.eye = {0, 1.5, 6};
  desc.camera.look_at = {0, 0.5, 0};
  desc.camera.vfov_deg = 50;
  desc.background = Rgb(0.2f, 0.3f, 0.5f);
  desc.ambient = Rgb(0.05f);
  const uint32_t floor = AddMaterial(desc, Diffuse(Rgb(0.7f)));
  MaterialDesc mirror = Diffuse(Rgb(0.1f));
  mirror.reflectivity = Rgb(0.8f);
  mirror.specular = Rgb(0.5f);
  const uint32_t mirror_id = AddMaterial(desc, mirror);
  MaterialDesc glass = Diffuse(Rgb(0.0f));
  glass.transparency = Rgb(0.9f);
  glass.ior = 1.5f;
  const uint32_t glass_id = AddMaterial(desc, glass);
  AddQuad(desc, {-5, 0, 5}, {10, 0, 0}, {0, 0, -10}, floor);
  AddQuad(desc, {-1, 0, -2}, {1, 0, 0}, {0, 1, 0}, mirror_id);
  desc.mesh_instances.push_back(desc.mesh_instances.back());  // Second placement: instancing.
  desc.mesh_instances.back().object_to_world[3] = glm::dvec4(1, 0, -2, 1);
  desc.spheres.push_back({{-1, 1, 0}, 1.0, mirror_id});
  desc.spheres.push_back({{1.2, 0.7, 0.5}, 0.7, glass_id});
  LightDesc area;
  area.type = LightType::kArea;
  area.position = {-1, 4, 1};
  area.edge_u = {0, 0, -2};
  area.edge_v = {2, 0, 0};  // edge_u x edge_v = (0, -4, 0): the emitting side faces down.
  area.intensity = 20;
  area.samples = 4;
  desc.lights.push_back(area);
  LightDesc point;
  point.position = {3, 3, 3};
  point.intensity = 10;
  desc.lights.push_back(point);
  return desc;
}

std::string Bytes(const Image& image) {
  return std::string(reinterpret_cast<const char*>(image.rgba.data()),
                     image.rgba.size() * sizeof(float));
}

TEST(DeterminismTest, SameBitsForEveryTileSizeAndThreadCount) {
  auto scene = Build(RichScene());
  const RenderSettings settings = Settings(67, 41, /*spp=*/4, /*max_depth=*/4);
  FrameOptions options;
  options.tile_size = 1 << 20;
  options.threads = 1;
  auto reference = RenderFrame(*scene, settings, options);
  ASSERT_TRUE(reference.ok()) << reference.status();
  const std::string reference_bytes = Bytes(reference->image);
  // The image is not trivial: some pixels differ from the background.
  int non_background = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      non_background += reference->image.pixel(x, y)[0] != 0.2f;
    }
  }
  EXPECT_GT(non_background, settings.width * settings.height / 2);
  EXPECT_GT(reference->stats.shadow_rays, 0u);
  EXPECT_GT(reference->stats.secondary_rays, 0u);

  for (int tile : {1, 7, 64, 1 << 20}) {
    for (int threads : {1, 2}) {
      options.tile_size = tile;
      options.threads = threads;
      auto frame = RenderFrame(*scene, settings, options);
      ASSERT_TRUE(frame.ok()) << frame.status();
      EXPECT_TRUE(Bytes(frame->image) == reference_bytes)
          << "tile " << tile << " threads " << threads;
      EXPECT_EQ(frame->stats.total_rays(), reference->stats.total_rays());
    }
  }
}

// Mean of channel c over the `width` x `height` pixels from (x0, y0).
double BlockMean(const Image& image, int x0, int y0, int width, int height, int c) {
  double sum = 0.0;
  for (int y = y0; y < y0 + height; ++y) {
    for (int x = x0; x < x0 + width; ++x) sum += image.pixel(x, y)[c];
  }
  return sum / double(width * height);
}

double ImageMean(const Image& image, int c) {
  return BlockMean(image, 0, 0, image.width, image.height, c);
}

// The seed only re-draws the random numbers (pixel jitter, area-light samples): the picture
// is another estimate of the same radiance. So the noise changes pixel by pixel, but the image
// mean and the means of 16x16 blocks stay put. Budgets: RichScene's penumbrae and silhouettes
// carry per-pixel noise of up to ~0.3 at 4 spp x 4 light samples; averaged over a 16x16 block
// (256 pixels with independent noise) the worst block moves by 2.3e-3 and the whole image by
// 1.4e-4 (measured); the budgets, 0.01 and 1e-3, are 4x and 7x that, well below the shift of a
// biased estimator (a light sampled over half its area, or jitter outside the pixel).
TEST(DeterminismTest, SeedChangesTheNoiseButNotTheMeanMuch) {
  auto scene = Build(RichScene());
  RenderSettings settings = Settings(96, 64, /*spp=*/4, /*max_depth=*/3);
  const Image a = testing::RenderWhole(*scene, settings);
  settings.seed = 99;
  const Image b = testing::RenderWhole(*scene, settings);

  // Real noise: a good share of the pixels (every edge and penumbra) changes visibly, while
  // the pixels nothing random touches (sky, fully lit floor away from edges) stay identical.
  int64_t noisy = 0, identical = 0;
  double largest = 0.0;
  for (size_t i = 0; i < a.rgba.size(); i += 4) {
    double diff = 0.0;
    for (int c = 0; c < 3; ++c) {
      diff = std::max(diff, double(std::abs(a.rgba[i + c] - b.rgba[i + c])));
    }
    largest = std::max(largest, diff);
    noisy += diff > 1e-3;
    identical += diff == 0.0;
  }
  const int64_t pixels = int64_t(settings.width) * settings.height;
  std::printf("noisy %lld identical %lld of %lld, largest %.3g\n", (long long)noisy,
              (long long)identical, (long long)pixels, largest);
  EXPECT_GT(noisy, pixels / 20) << "the seed should change the noise";
  EXPECT_GT(largest, 0.02);
  EXPECT_GT(identical, pixels / 10) << "the sky and plain surfaces have no noise";

  for (int c = 0; c < 3; ++c) {
    const double mean_a = ImageMean(a, c);
    const double mean_b = ImageMean(b, c);
    std::printf("channel %d mean %.5f vs %.5f\n", c, mean_a, mean_b);
    EXPECT_NEAR(mean_a, mean_b, 1e-3) << "channel " << c;
    EXPECT_GT(mean_a, 0.05);  // Not a black frame.
  }
  double worst_block = 0.0;
  for (int y0 = 0; y0 + 16 <= settings.height; y0 += 16) {
    for (int x0 = 0; x0 + 16 <= settings.width; x0 += 16) {
      for (int c = 0; c < 3; ++c) {
        const double delta =
            std::abs(BlockMean(a, x0, y0, 16, 16, c) - BlockMean(b, x0, y0, 16, 16, c));
        worst_block = std::max(worst_block, delta);
        EXPECT_LE(delta, 0.01) << "block at " << x0 << "," << y0 << " channel " << c;
      }
    }
  }
  std::printf("worst block %.4f\n", worst_block);
}

TEST(FeatureTest, NoShadowRaysWithoutShadowCastingLights) {
  SceneDesc desc = RichScene();
  for (LightDesc& light : desc.lights) light.casts_shadows = false;
  auto scene = Build(desc);
  RenderStats stats;
  testing::RenderWhole(*scene, Settings(32, 24, 1, 4), &stats);
  EXPECT_EQ(stats.shadow_rays, 0u);
  EXPECT_GT(stats.secondary_rays, 0u);
  EXPECT_FALSE(scene->features().shadow_rays);
}

TEST(FeatureTest, NoSecondaryRaysWithoutReflectiveOrTransparentMaterials) {
  SceneDesc desc = RichScene();
  for (MaterialDesc& m : desc.materials) {
    m.reflectivity = Rgb(0.0f);
    m.transparency = Rgb(0.0f);
  }
  auto scene = Build(desc);
  RenderStats stats;
  testing::RenderWhole(*scene, Settings(32, 24, 1, 8), &stats);
  EXPECT_EQ(stats.secondary_rays, 0u);
  EXPECT_GT(stats.shadow_rays, 0u);
  EXPECT_EQ(stats.primary_rays, 32u * 24u);
}

TEST(FeatureTest, NoRefractionRaysWithoutTransparentMaterials) {
  SceneDesc desc = RichScene();
  for (MaterialDesc& m : desc.materials) m.transparency = Rgb(0.0f);
  auto scene = Build(desc);
  EXPECT_FALSE(scene->features().refraction);
  EXPECT_TRUE(scene->features().reflection);
}

TEST(RenderTileTest, RejectsBadRectsAndBuffers) {
  auto scene = Build(RichScene());
  const RenderSettings settings = Settings(16, 8);
  std::vector<float> buffer(16 * 8 * 4);
  EXPECT_EQ(RenderTile(*scene, settings, {0, 0, 17, 8}, nullptr, buffer, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RenderTile(*scene, settings, {4, 0, 4, 8}, nullptr, buffer, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RenderTile(*scene, settings, {0, 0, 8, 8}, nullptr, buffer, nullptr).code(),
            absl::StatusCode::kInvalidArgument);  // Buffer is for 16x8, rect is 8x8.
  RenderSettings bad = settings;
  bad.spp = 0;
  auto status = RenderTile(*scene, bad, {0, 0, 16, 8}, nullptr, buffer, nullptr);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("spp"), std::string_view::npos);
}

// A tile rendered in place into a whole image (what RenderFrame does) holds the bits RenderTile
// gives in a buffer of its own, and no pixel outside the rect is touched: with the box filter at
// 1 and 4 samples, and with a splatting filter (whose tiles trace a border around themselves).
TEST(RenderTileTest, InPlaceWritesTheTilesBitsAndNothingElse) {
  auto scene = Build(RichScene());
  const TileRect rect{5, 3, 19, 11};  // 14 x 8, away from every edge.
  for (const int spp : {1, 4}) {
    for (const bool splat : {false, true}) {
      RenderSettings settings = Settings(23, 17, spp, 3);
      if (splat) {
        settings.filter.type = PixelFilterType::kMitchell;
        settings.filter.radius = 2.0;
        settings.filter_estimator = FilterEstimator::kSplat;
      }
      std::vector<float> buffer(size_t(rect.pixel_count()) * 4);
      ASSERT_TRUE(RenderTile(*scene, settings, rect, nullptr, buffer, nullptr).ok());
      Image image(settings.width, settings.height);
      std::fill(image.rgba.begin(), image.rgba.end(), -7.0f);  // Nothing renders -7.
      RenderStats stats;
      ASSERT_TRUE(RenderTileInPlace(*scene, settings, rect, nullptr, &image, &stats).ok());
      EXPECT_GT(stats.primary_rays, 0u);
      for (int y = 0; y < settings.height; ++y) {
        for (int x = 0; x < settings.width; ++x) {
          const float* pixel = image.pixel(x, y);
          const bool inside = x >= rect.x0 && x < rect.x1 && y >= rect.y0 && y < rect.y1;
          for (int c = 0; c < 4; ++c) {
            const float expected =
                inside ? buffer[(size_t(y - rect.y0) * size_t(rect.width()) + size_t(x - rect.x0)) *
                                    4 +
                                size_t(c)]
                       : -7.0f;
            ASSERT_EQ(std::bit_cast<uint32_t>(pixel[c]), std::bit_cast<uint32_t>(expected))
                << "spp " << spp << " splat " << splat << " pixel " << x << "," << y << " c " << c;
          }
        }
      }
    }
  }
  // The image must be the settings' size.
  const RenderSettings settings = Settings(23, 17);
  Image small(22, 17);
  const absl::Status status = RenderTileInPlace(*scene, settings, rect, nullptr, &small, nullptr);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("22x17"), std::string_view::npos) << status.message();
  Image right(23, 17);
  EXPECT_EQ(RenderTileInPlace(*scene, settings, {0, 0, 24, 17}, nullptr, &right, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
}

// A frame buffer kept across frames: every pixel is overwritten with RenderFrame's bits, and a
// buffer of another size is refused.
TEST(RenderFrameTest, IntoAKeptImageGivesRenderFramesBits) {
  auto scene = Build(RichScene());
  const RenderSettings settings = Settings(37, 29, /*spp=*/2, /*max_depth=*/3);
  FrameOptions options;
  options.tile_size = 8;
  options.threads = 2;
  auto fresh = RenderFrame(*scene, settings, options);
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  Image kept(settings.width, settings.height);
  std::fill(kept.rgba.begin(), kept.rgba.end(), -7.0f);  // Stale contents of an earlier frame.
  for (int frame = 0; frame < 2; ++frame) {
    auto into = RenderFrameInto(*scene, settings, options, &kept);
    ASSERT_TRUE(into.ok()) << into.status();
    EXPECT_TRUE(Bytes(kept) == Bytes(fresh->image)) << "frame " << frame;
    EXPECT_EQ(into->stats.total_rays(), fresh->stats.total_rays());
  }
  for (const auto& [width, height] : {std::pair{37, 28}, std::pair{38, 29}, std::pair{29, 37}}) {
    Image other(width, height);
    auto refused = RenderFrameInto(*scene, settings, options, &other);
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find(absl::StrCat(width, "x", height)),
              std::string_view::npos)
        << refused.status().message();
  }
}

TEST(RenderTileTest, CancelStopsTheTile) {
  auto scene = Build(RichScene());
  const RenderSettings settings = Settings(16, 8);
  std::vector<float> buffer(16 * 8 * 4);
  CancelToken cancel;
  cancel.Cancel();
  EXPECT_EQ(RenderTile(*scene, settings, {0, 0, 16, 8}, &cancel, buffer, nullptr).code(),
            absl::StatusCode::kCancelled);
}

TEST(RenderTileTest, FlushesDenormalsOnTheRenderThread) {
  auto scene = Build(RichScene());
  const RenderSettings settings = Settings(4, 4);
  unsigned mxcsr = 0;
  std::thread render_thread([&] {
    std::vector<float> buffer(4 * 4 * 4);
    ASSERT_TRUE(RenderTile(*scene, settings, {0, 0, 4, 4}, nullptr, buffer, nullptr).ok());
    mxcsr = _mm_getcsr();
  });
  render_thread.join();
  EXPECT_TRUE(mxcsr & (1u << 15)) << "FTZ";
  EXPECT_TRUE(mxcsr & (1u << 6)) << "DAZ";
}

}  // namespace
}  // namespace tilecast
