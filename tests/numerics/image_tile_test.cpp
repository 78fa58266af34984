// Image and tile sizes at the extremes, denormal flushing on render threads, and frames that
// hit nothing.
#include <gtest/gtest.h>
#include <pmmintrin.h>
#include <xmmintrin.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>

#include "tests/numerics/numerics_scenes.h"

namespace tilecast::numerics {
namespace {

// An emissive unit sphere in front of a camera at the origin: each pixel is 1 (hit) or the
// background, and which is known from the double oracle.
SceneDesc CoverageScene() {
  SceneDesc desc;
  desc.background = Rgb(0.25f, 0.5f, 0.125f);
  const uint32_t m = AddMaterial(desc, Emissive(Rgb(1.0f)));
  desc.spheres.push_back({{0.2, -0.1, -4.0}, 1.0, m});
  desc.camera.eye = {0, 0, 0};
  desc.camera.look_at = {0, 0, -1};
  desc.camera.vfov_deg = 45.0;
  return desc;
}

// Returns the number of pixels that disagree with the oracle away from the silhouette.
int64_t CoverageMismatches(const SceneDesc& desc, const Image& image, int64_t* checked) {
  const OracleCamera oracle(desc.camera, image.width, image.height);
  const SphereDesc& s = desc.spheres[0];
  int64_t mismatches = 0;
  const auto check = [&](int x, int y) {
    const glm::dvec3 d = oracle.Direction(x + 0.5, y + 0.5);
    const LineDistance line = DistanceToRay(oracle.eye, d, s.center);
    const float* p = image.pixel(x, y);
    const bool hit = p[0] == 1.0f && p[1] == 1.0f && p[2] == 1.0f;
    const bool background = p[0] == 0.25f && p[1] == 0.5f && p[2] == 0.125f;
    if (!hit && !background) return void(++mismatches);
    if (p[3] != 1.0f) return void(++mismatches);
    if (std::abs(double(line.distance) - s.radius) < 1e-4) return;
    ++*checked;
    mismatches += hit != (line.distance < s.radius);
  };
  // Every pixel of small images; a strided subset (plus corners and centre) of large ones.
  const int64_t pixels = int64_t(image.width) * image.height;
  const int stride = pixels > 1'000'000 ? 997 : 1;
  for (int y = 0; y < image.height; y += (image.height > 1000 ? 331 : 1)) {
    for (int x = 0; x < image.width; x += stride) check(x, y);
  }
  check(image.width - 1, image.height - 1);
  check(image.width / 2, image.height / 2);
  return mismatches;
}

TEST(ImageSizes, SmallAndThinImagesHaveExactSizeAndOracleCoverage) {
  const SceneDesc desc = CoverageScene();
  auto scene = Build(desc);
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{
           {1, 1}, {1, 257}, {257, 1}, {2, 3}, {3, 2}, {1, 4099}, {4099, 1}}) {
    FrameOptions options;
    options.tile_size = 64;
    options.threads = 2;
    auto frame = RenderFrame(*scene, Settings(w, h), options);
    ASSERT_TRUE(frame.ok()) << frame.status();
    ASSERT_EQ(frame->image.width, w);
    ASSERT_EQ(frame->image.height, h);
    ASSERT_EQ(frame->image.rgba.size(), size_t(w) * size_t(h) * 4);
    int64_t checked = 0;
    EXPECT_EQ(CoverageMismatches(desc, frame->image, &checked), 0) << w << "x" << h;
    EXPECT_EQ(NonFiniteValues(frame->image), 0);
  }
  // 1x1 is the centre ray of any odd square image.
  const Image one = RenderWhole(*scene, Settings(1, 1));
  const Image big = RenderWhole(*scene, Settings(101, 101));
  for (int c = 0; c < 4; ++c) EXPECT_EQ(one.rgba[c], big.pixel(50, 50)[c]);
}

TEST(ImageSizes, VeryWideImage32768x1) {
  const SceneDesc desc = CoverageScene();
  auto scene = Build(desc);
  FrameOptions options;
  options.tile_size = 64;
  options.threads = 2;
  auto frame = RenderFrame(*scene, Settings(32768, 1), options);
  ASSERT_TRUE(frame.ok()) << frame.status();
  ASSERT_EQ(frame->image.width, 32768);
  ASSERT_EQ(frame->image.height, 1);
  ASSERT_EQ(frame->image.rgba.size(), size_t(32768) * 4);
  int64_t checked = 0;
  EXPECT_EQ(CoverageMismatches(desc, frame->image, &checked), 0);
  EXPECT_GT(checked, 30000);
}

// 16384 x 16384 = 268M pixels, 4 GiB of float RGBA (plus one tile buffer per thread). The
// scene is one sphere, so traversal is trivial; the test checks the exact size, a strided
// oracle sample (~270k pixels) and that the last pixel was written.
TEST(ImageSizes, Huge16384x16384) {
  const SceneDesc desc = CoverageScene();
  auto scene = Build(desc);
  FrameOptions options;
  options.tile_size = 256;
  options.threads = 2;
  auto frame = RenderFrame(*scene, Settings(16384, 16384), options);
  ASSERT_TRUE(frame.ok()) << frame.status();
  ASSERT_EQ(frame->image.width, 16384);
  ASSERT_EQ(frame->image.height, 16384);
  ASSERT_EQ(frame->image.rgba.size(), size_t(16384) * 16384 * 4);
  int64_t checked = 0;
  EXPECT_EQ(CoverageMismatches(desc, frame->image, &checked), 0);
  EXPECT_GT(checked, 700);
  EXPECT_EQ(frame->image.pixel(16383, 16383)[3], 1.0f);
  EXPECT_EQ(frame->image.pixel(8192, 8192)[0], 1.0f);  // Near the centre: the sphere.
}

// Tile sizes 1x1, 7x13, the whole image and larger than the image give identical bits, with
// spp > 1, soft shadows and reflections (per-pixel random streams).
TEST(TileSizes, IdenticalBitsForAnyTiling) {
  SceneDesc desc = ReferenceScene(1.0, {0, 0, 0});
  LightDesc area;
  area.type = LightType::kArea;
  area.position = {-1.0, 4.0, 1.0};
  area.edge_u = {1.0, 0.0, 0.0};
  area.edge_v = {0.0, 0.0, -1.0};
  area.intensity = 15.0f;
  area.samples = 4;
  desc.lights.push_back(area);
  auto scene = Build(desc);
  const RenderSettings settings = Settings(45, 31, /*spp=*/4, /*max_depth=*/3);
  const Image whole = RenderWhole(*scene, settings);
  ASSERT_EQ(NonFiniteValues(whole), 0);
  for (const auto& [tw, th] : std::vector<std::pair<int, int>>{
           {1, 1}, {7, 13}, {13, 7}, {45, 31}, {64, 64}, {1000, 1}, {1, 1000}}) {
    Image tiled(settings.width, settings.height);
    for (const TileRect& rect : SplitIntoTiles(settings.width, settings.height, tw, th)) {
      std::vector<float> buffer(size_t(rect.pixel_count()) * 4);
      ASSERT_TRUE(RenderTile(*scene, settings, rect, nullptr, buffer, nullptr).ok());
      tiled.PasteTile(rect, buffer.data());
    }
    EXPECT_TRUE(BitIdentical(tiled, whole)) << "tiles " << tw << "x" << th;
  }
  for (int tile : {1, 7, 45, 100}) {
    FrameOptions options;
    options.tile_size = tile;
    options.threads = 2;
    auto frame = RenderFrame(*scene, settings, options);
    ASSERT_TRUE(frame.ok());
    EXPECT_TRUE(BitIdentical(frame->image, whole)) << "RenderFrame tile " << tile;
  }
}

// Every render thread flushes denormals: asserted from inside the render threads (the tile
// callback runs on them) by reading MXCSR's FTZ (bit 15) and DAZ (bit 6).
TEST(Denormals, FtzAndDazSetOnEveryRenderThread) {
  auto scene = Build(ReferenceScene(1.0, {0, 0, 0}));
  std::mutex mutex;
  std::set<std::thread::id> threads;
  std::atomic<int> tiles_without_flush{0};
  FrameOptions options;
  options.tile_size = 8;
  options.threads = 3;
  options.on_tile_done = [&](int64_t, int64_t) {
    const unsigned mxcsr = _mm_getcsr();
    if ((mxcsr & (1u << 15)) == 0 || (mxcsr & (1u << 6)) == 0) ++tiles_without_flush;
    {
      std::lock_guard lock(mutex);
      threads.insert(std::this_thread::get_id());
    }
    // Slow the callback down so that every thread gets tiles on a fast machine.
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  };
  // Start from flushing off, so that the renderer itself must turn it on (threads inherit the
  // creating thread's MXCSR).
  const unsigned saved = _mm_getcsr();
  _mm_setcsr(saved & ~((1u << 15) | (1u << 6)));
  auto frame = RenderFrame(*scene, Settings(96, 96), options);
  _mm_setcsr(saved);
  ASSERT_TRUE(frame.ok());
  EXPECT_EQ(tiles_without_flush.load(), 0);
  EXPECT_GE(threads.size(), 2u);
}

// A scene at 1e-30 (coordinates near the bottom of float's normal range, squared terms
// subnormal) renders finitely; with flushing the result is a clean image, never NaN. It must
// also be lit: ReferenceScene's point light (intensity 30 s^2 = 3e-59) underflows to 0 in
// float, so a directional light, whose irradiance does not depend on the scale, replaces it.
// ReferenceScene at a tiny scale, lit by a directional light: ReferenceScene's point light
// (intensity 30 s^2) underflows to 0 in float below s ~ 1e-22, and a directional light's
// irradiance does not depend on the scale.
SceneDesc TinyScene(double s) {
  SceneDesc desc = ReferenceScene(s, {0, 0, 0});
  LightDesc sun;
  sun.type = LightType::kDirectional;
  sun.direction = {-0.4, -1.0, -0.3};
  sun.intensity = 1.5f;
  desc.lights = {sun};
  return desc;
}

// Scenes near the bottom of float's range render finitely (with flushing, never NaN) and
// correctly lit, checked against the double oracle. At s = 1e-12 the whole scene: triangle
// edge cross products (~s^2) have squared lengths (~s^4 = 1e-48) that flush to zero, which the
// rescaling normalisation must survive. At s = 1e-30 (squared terms subnormal) the spheres,
// which are solved in double: triangles are only scale-exact to ~1e+-12 (docs/numerics.md);
// measured, at s <= 2e-14 every triangle disappears (its pixels show what is behind it).
TEST(Denormals, TinySceneRendersFinitely) {
  {
    const SceneDesc desc = TinyScene(1e-12);
    const Image image = Render(desc, Settings(96, 72, 1, 3));
    EXPECT_EQ(NonFiniteValues(image), 0);
    const OracleTally tally = CheckAgainstOracle(desc, image, 1e-4 * 1e-12, 1e-4, "s 1e-12");
    EXPECT_EQ(tally.mismatches, 0);
    EXPECT_GT(tally.red, 500);
    EXPECT_GT(tally.cube, 200);
    EXPECT_GT(tally.floor_lit, 2000);
    EXPECT_GT(tally.floor_shadowed, 100);
    EXPECT_GT(tally.directly_lit, 2000);
  }
  {
    SceneDesc desc = TinyScene(1e-30);
    desc.meshes.clear();
    desc.mesh_instances.clear();
    const Image image = Render(desc, Settings(96, 72, 1, 3));
    EXPECT_EQ(NonFiniteValues(image), 0);
    const OracleTally tally = CheckAgainstOracle(desc, image, 1e-4 * 1e-30, 1e-4, "s 1e-30");
    EXPECT_EQ(tally.mismatches, 0);
    EXPECT_GT(tally.red, 500);
    EXPECT_GT(tally.directly_lit, 300);  // Lit by the sun, not only ambient.
    EXPECT_GT(tally.mirror, 300);
  }
}

TEST(EmptyFrames, EmptySceneIsBackgroundEverywhere) {
  SceneDesc desc;
  desc.background = Rgb(0.1f, 0.2f, 0.3f);
  AddMaterial(desc, Diffuse(Rgb(1.0f)));
  LightDesc light;
  desc.lights.push_back(light);
  const Image image = Render(desc, Settings(37, 23, 4, 5));
  for (size_t i = 0; i < image.rgba.size(); i += 4) {
    ASSERT_EQ(image.rgba[i], 0.1f);
    ASSERT_EQ(image.rgba[i + 1], 0.2f);
    ASSERT_EQ(image.rgba[i + 2], 0.3f);
    ASSERT_EQ(image.rgba[i + 3], 1.0f);
  }
}

// Geometry entirely behind the camera, t_far = infinity: every ray misses, no Inf builds up.
TEST(EmptyFrames, MissOnlyFrameIsBackgroundEverywhere) {
  SceneDesc desc = ReferenceScene(1.0, {0, 0, 0});
  desc.camera.look_at = desc.camera.eye + (desc.camera.eye - desc.camera.look_at);
  desc.camera.vfov_deg = 30;
  const Image image = Render(desc, Settings(40, 30, 2, 5));
  for (size_t i = 0; i < image.rgba.size(); i += 4) {
    ASSERT_EQ(image.rgba[i], 0.2f);
    ASSERT_EQ(image.rgba[i + 1], 0.3f);
    ASSERT_EQ(image.rgba[i + 2], 0.5f);
  }
}

}  // namespace
}  // namespace tilecast::numerics
