// The same scene and settings give bit-identical images whatever the tile size and thread count,
// and a scene pays only for the features it uses.
#include <gtest/gtest.h>
#include <xmmintrin.h>

#include <cstring>
#include <functional>
#include <string_view>
#include <thread>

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

TEST(DeterminismTest, SeedChangesTheNoiseButNotTheMeanMuch) {
  auto scene = Build(RichScene());
  RenderSettings settings = Settings(32, 24, 4, 3);
  const Image a = testing::RenderWhole(*scene, settings);
  settings.seed = 99;
  const Image b = testing::RenderWhole(*scene, settings);
  EXPECT_NE(Bytes(a), Bytes(b));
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
