// Shading against independent, hand-computed truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "tests/core/test_scenes.h"
#include "worker/core/camera.h"

namespace tilecast {
namespace {

using testing::AddMaterial;
using testing::AddQuad;
using testing::Build;
using testing::Diffuse;
using testing::Emissive;
using testing::RenderWhole;
using testing::Settings;

// Nearest positive root of a ray/sphere in long double, independent of the renderer's formula.
std::optional<double> OracleSphereT(glm::dvec3 o, glm::dvec3 d, glm::dvec3 c, double r,
                                    double* margin = nullptr) {
  const glm::dvec3 f = o - c;
  const long double b = glm::dot(f, d), cc = (long double)glm::dot(f, f) - (long double)r * r;
  const long double disc = b * b - (long double)glm::dot(d, d) * cc;
  if (disc < 0) return std::nullopt;
  if (margin) *margin = double(std::sqrt(disc)) / r;
  const long double t = (-b - std::sqrt(disc)) / glm::dot(d, d);
  return t > 0 ? std::optional<double>(double(t)) : std::nullopt;
}

CameraDesc LookDownMinusZ(double vfov) {
  CameraDesc camera;
  camera.eye = {0, 0, 0};
  camera.look_at = {0, 0, -1};
  camera.vfov_deg = vfov;
  return camera;
}

TEST(ShadingTest, LambertSphereFollowsTheCosineLaw) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(30);
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(0.5f)));
  const glm::dvec3 center(0, 0, -5);
  desc.spheres.push_back({center, 1.0, m});
  LightDesc sun;
  sun.type = LightType::kDirectional;
  sun.direction = {-1, -1, -1};
  sun.intensity = 2.0f;
  desc.lights.push_back(sun);
  auto scene = Build(desc);
  const RenderSettings settings = Settings(41, 41);
  const Image image = RenderWhole(*scene, settings);

  const Camera camera(desc.camera, settings.width, settings.height);
  const glm::dvec3 to_sun = glm::normalize(glm::dvec3(1, 1, 1));
  int lit = 0, dark = 0, checked = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const Ray ray = camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f);
      double margin = 0;
      auto t = OracleSphereT(glm::dvec3(0), glm::dvec3(ray.dir), center, 1.0, &margin);
      const float value = image.pixel(x, y)[0];
      if (!t) {
        EXPECT_EQ(value, 0.0f) << x << "," << y;  // Background.
        continue;
      }
      if (margin < 1e-3) continue;  // Silhouette pixel: either answer is right.
      const glm::dvec3 normal = glm::dvec3(ray.dir) * *t - center;
      const double expected = 0.5 * 2.0 * std::max(0.0, glm::dot(normal, to_sun));
      EXPECT_NEAR(value, expected, 1e-5 + 1e-4 * expected) << x << "," << y;
      ++checked;
      (expected > 0 ? lit : dark) += 1;
    }
  }
  EXPECT_GT(lit, 100);
  EXPECT_GT(dark, 50);
  EXPECT_GT(checked, 200);
}

// A quad behind the camera that glows `emission` towards -z, where the sphere is.
void AddGlowBehindCamera(SceneDesc& desc, Rgb emission) {
  const uint32_t glow = AddMaterial(desc, Emissive(emission));
  AddQuad(desc, {-50, -50, 1}, {0, 100, 0}, {100, 0, 0}, glow);
}

TEST(ShadingTest, MirrorSphereReflectsWhatIsBehindTheCamera) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(20);
  desc.background = Rgb(0.1f, 0.2f, 0.3f);
  MaterialDesc mirror = Diffuse(Rgb(0.0f));
  mirror.reflectivity = Rgb(0.8f);
  desc.spheres.push_back({{0, 0, -5}, 1.0, AddMaterial(desc, mirror)});
  AddGlowBehindCamera(desc, Rgb(0.5f, 0.25f, 1.0f));
  auto scene = Build(desc);
  const Image image = RenderWhole(*scene, Settings(9, 9, 1, 1));
  // The centre ray hits the sphere head-on and comes straight back to the glowing quad.
  const float* centre = image.pixel(4, 4);
  EXPECT_NEAR(centre[0], 0.8f * 0.5f, 1e-6);
  EXPECT_NEAR(centre[1], 0.8f * 0.25f, 1e-6);
  EXPECT_NEAR(centre[2], 0.8f * 1.0f, 1e-6);
  // A corner ray misses everything: background.
  EXPECT_EQ(image.pixel(0, 0)[2], 0.3f);
}

TEST(ShadingTest, GlassSphereAtNormalIncidenceFollowsFresnel) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(20);
  desc.background = Rgb(1.0f, 0.0f, 0.0f);
  MaterialDesc glass = Diffuse(Rgb(0.0f));
  glass.transparency = Rgb(1.0f);
  glass.ior = 1.5f;
  desc.spheres.push_back({{0, 0, -5}, 1.0, AddMaterial(desc, glass)});
  AddGlowBehindCamera(desc, Rgb(0.0f, 1.0f, 0.0f));
  auto scene = Build(desc);
  // Normal-incidence Fresnel reflectance for ior 1.5: ((1.5-1)/(1.5+1))^2 = 0.04, both ways.
  const double f = 0.04;
  {
    // Depth 2: front reflection (glow) + two transmissions (background); the internal
    // reflection arrives at depth 2 on the front face and contributes nothing.
    const Image image = RenderWhole(*scene, Settings(9, 9, 1, 2));
    const float* c = image.pixel(4, 4);
    EXPECT_NEAR(c[0], (1 - f) * (1 - f), 1e-5);
    EXPECT_NEAR(c[1], f, 1e-5);
    EXPECT_NEAR(c[2], 0.0, 1e-6);
  }
  {
    // Depth 1: only the front reflection reaches a light source.
    const Image image = RenderWhole(*scene, Settings(9, 9, 1, 1));
    const float* c = image.pixel(4, 4);
    EXPECT_NEAR(c[0], 0.0, 1e-6);
    EXPECT_NEAR(c[1], f, 1e-5);
  }
  {
    // Depth 4 adds the path reflected twice inside and transmitted back out towards the glow:
    // 0.96 * 0.04 * 0.96 (out of the front face) on the green channel.
    const Image image = RenderWhole(*scene, Settings(9, 9, 1, 4));
    const float* c = image.pixel(4, 4);
    EXPECT_NEAR(c[1], f + (1 - f) * f * (1 - f), 1e-5);
    // Red: straight through, plus once reflected twice inside then out of the back.
    EXPECT_NEAR(c[0], (1 - f) * (1 - f) + (1 - f) * f * f * (1 - f), 1e-5);
  }
}

TEST(ShadingTest, ShadowOfASphereCoversExactlyTheOccludedFloor) {
  SceneDesc desc;
  desc.camera.eye = {0, 6, 0};
  desc.camera.look_at = {0, 0, 0};
  desc.camera.up = {0, 0, -1};
  desc.camera.vfov_deg = 60;
  const uint32_t white = AddMaterial(desc, Diffuse(Rgb(1.0f)));
  AddQuad(desc, {-10, 0, 10}, {20, 0, 0}, {0, 0, -20}, white);  // Floor y = 0, facing +y.
  const glm::dvec3 center(0.7, 1, 0.3);
  const double radius = 0.5;
  desc.spheres.push_back({center, radius, white});
  LightDesc lamp;
  lamp.position = {0, 3, 0};
  lamp.intensity = 9.0f;
  desc.lights.push_back(lamp);
  auto scene = Build(desc);
  const RenderSettings settings = Settings(64, 64, 1, 0);
  const Image image = RenderWhole(*scene, settings);

  const Camera camera(desc.camera, settings.width, settings.height);
  int shadowed = 0, lit = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const glm::dvec3 dir(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      double margin = 0;
      if (OracleSphereT(desc.camera.eye, dir, center, radius, &margin) || margin > 0) continue;
      const double t = -desc.camera.eye.y / dir.y;  // Floor hit.
      const glm::dvec3 q = desc.camera.eye + t * dir;
      // In shadow iff the segment floor -> lamp passes within `radius` of the centre.
      const glm::dvec3 seg = lamp.position - q;
      const double s = std::clamp(glm::dot(center - q, seg) / glm::dot(seg, seg), 0.0, 1.0);
      const double distance = glm::length(q + s * seg - center);
      if (std::abs(distance - radius) < 2e-3) continue;  // Penumbra-free edge: float noise.
      const float value = image.pixel(x, y)[0];
      if (distance < radius) {
        EXPECT_EQ(value, 0.0f) << "should be in shadow: " << x << "," << y;
        ++shadowed;
      } else {
        const double d2 = glm::dot(seg, seg);
        const double expected = 9.0 * (seg.y / std::sqrt(d2)) / d2;
        EXPECT_NEAR(value, expected, 1e-4 * expected) << "should be lit: " << x << "," << y;
        ++lit;
      }
    }
  }
  EXPECT_GT(shadowed, 20);
  EXPECT_GT(lit, 1000);
}

TEST(ShadingTest, AreaLightFarAwayIsLikeAPointLightOfTheSameIntensity) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(10);
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1.0f)));
  AddQuad(desc, {-5, -5, -10}, {10, 0, 0}, {0, 10, 0}, m);  // Wall z = -10 facing +z.
  LightDesc area;
  area.type = LightType::kArea;
  area.position = {-0.005, -0.005, 0};
  area.edge_u = {0, 0.01, 0};
  area.edge_v = {0.01, 0, 0};  // Faces -z, towards the wall.
  area.intensity = 100.0f;
  area.samples = 16;
  desc.lights.push_back(area);
  auto scene = Build(desc);
  const Image image = RenderWhole(*scene, Settings(5, 5, 1, 0));
  // Centre pixel: wall point (0,0,-10), distance 10, both cosines 1: 100 / 100 = 1.
  EXPECT_NEAR(image.pixel(2, 2)[0], 1.0, 1e-4);
}

// A 1x1 area light at height H = 4 above a white floor, half of it hidden by an opaque
// half-plane at height h = 2 whose edge runs along z at x = 0. By similar triangles the floor
// point at x sees the part x_light > -x of the light: all of it for x > 0.5, none for
// x < -0.5, so the penumbra is L * h / (H - h) = 1 wide, a ramp through x = 0. The camera
// sits between the occluder and the floor (y = 1, looking straight down), so image columns
// map linearly to floor x in [-1.5, 1.5].
TEST(ShadingTest, AreaLightGivesAPenumbraRampAcrossAShadowEdge) {
  constexpr double kLightHeight = 4.0, kOccluderHeight = 2.0, kIntensity = 16.0;
  constexpr int kWidth = 120, kHeight = 20;
  constexpr double kHalfWidth = 1.5;  // Floor x at the image's left and right edges.
  SceneDesc desc;
  desc.camera.eye = {0, 1, 0};
  desc.camera.look_at = {0, 0, 0};
  desc.camera.up = {0, 0, -1};  // Image x runs along world +x.
  desc.camera.vfov_deg = glm::degrees(2.0 * std::atan(kHalfWidth * kHeight / kWidth));
  const uint32_t white = AddMaterial(desc, Diffuse(Rgb(1.0f)));
  AddQuad(desc, {-10, 0, 10}, {20, 0, 0}, {0, 0, -20}, white);  // Floor y = 0, facing +y.
  AddQuad(desc, {-10, kOccluderHeight, -10}, {10, 0, 0}, {0, 0, 20}, white);  // x < 0.
  LightDesc area;
  area.type = LightType::kArea;
  area.position = {-0.5, kLightHeight, -0.5};
  area.edge_u = {1, 0, 0};
  area.edge_v = {0, 0, 1};  // edge_u x edge_v = -y: emits downwards.
  area.intensity = float(kIntensity);
  area.samples = 256;  // 16 x 16 strata.
  desc.lights.push_back(area);
  const Image image = RenderWhole(*Build(desc), Settings(kWidth, kHeight, 1, 0));

  // Oracle, in double: E(q) = I * mean over the visible part of the light of
  // cos_light * cos_floor / d^2 = I * mean of H^2 / d^4 (unit-area light).
  const auto floor_x = [&](int px) { return ((px + 0.5) * 2.0 / kWidth - 1.0) * kHalfWidth; };
  const auto floor_z = [&](int py) {
    return ((py + 0.5) * 2.0 / kHeight - 1.0) * kHalfWidth * kHeight / kWidth;
  };
  const auto oracle = [&](double x, double z) {
    const double visible_from = std::clamp(-x, -0.5, 0.5);  // Visible: x_light > -x.
    const double visible_width = 0.5 - visible_from;
    constexpr int n = 64;
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        const double lx = visible_from + (i + 0.5) / n * visible_width;
        const double lz = -0.5 + (j + 0.5) / n;
        const double d2 = (lx - x) * (lx - x) + kLightHeight * kLightHeight + (lz - z) * (lz - z);
        sum += kLightHeight * kLightHeight / (d2 * d2);
      }
    }
    return kIntensity * sum / (n * n) * visible_width;
  };
  // A column of the image is one floor x: average its pixels, whose noise is independent.
  std::vector<double> rendered(kWidth, 0.0), expected(kWidth, 0.0);
  for (int px = 0; px < kWidth; ++px) {
    for (int py = 0; py < kHeight; ++py) {
      rendered[px] += image.pixel(px, py)[0] / kHeight;
      expected[px] += oracle(floor_x(px), floor_z(py)) / kHeight;
    }
  }
  const double pixel = 2.0 * kHalfWidth / kWidth;  // 0.025 floor units.
  int umbra = 0, lit = 0, penumbra = 0;
  double previous = -1.0;
  for (int px = 0; px < kWidth; ++px) {
    const double x = floor_x(px);
    if (x < -0.5 - pixel) {
      // Umbra: every light sample is blocked, and there is no other light.
      for (int py = 0; py < kHeight; ++py) {
        ASSERT_EQ(image.pixel(px, py)[0], 0.0f) << "umbra pixel " << px << "," << py;
      }
      ++umbra;
    } else if (x > 0.5 + pixel) {
      // Fully lit: no visibility noise, only the jitter of the light samples over a smooth
      // cos/d^2 (<= 0.5 % per pixel).
      for (int py = 0; py < kHeight; ++py) {
        const double want = oracle(x, floor_z(py));
        EXPECT_NEAR(image.pixel(px, py)[0], want, 5e-3 * want) << "lit pixel " << px << "," << py;
      }
      ++lit;
    } else {
      // Penumbra: each 16x16-stratified pixel estimate of the visible fraction is off by at
      // most one stratum column (1/16); a column mean of 20 such pixels by ~1/16 / sqrt(20)
      // at worst, so 0.03 absolute (the ramp rises ~0.025 per column).
      EXPECT_NEAR(rendered[px], expected[px], 0.03) << "penumbra column " << px << " x " << x;
      // Monotonic ramp: the visible part of the light only grows with x.
      EXPECT_GE(rendered[px], previous - 0.01) << "penumbra column " << px << " x " << x;
      ++penumbra;
    }
    previous = rendered[px];
  }
  EXPECT_GT(umbra, 30);
  EXPECT_GT(lit, 30);
  EXPECT_GE(penumbra, 38);  // 1 floor unit / 0.025 per column, plus the boundary columns.

  // Where the ramp crosses 10 % and 90 % of the lit level: its width matches the oracle's to a
  // pixel (for a linear ramp over [-0.5, 0.5] it would be 0.8; cos/d^2 makes it ~0.8 too).
  const double lit_level = expected[kWidth / 2 + int(0.5 / pixel) + 2];
  const auto crossing = [&](const std::vector<double>& profile, double level) {
    for (int px = 1; px < kWidth; ++px) {
      if (profile[px - 1] < level && profile[px] >= level) {
        const double f = (level - profile[px - 1]) / (profile[px] - profile[px - 1]);
        return floor_x(px - 1) + f * pixel;
      }
    }
    return std::nan("");
  };
  const double width = crossing(rendered, 0.9 * lit_level) - crossing(rendered, 0.1 * lit_level);
  const double oracle_width =
      crossing(expected, 0.9 * lit_level) - crossing(expected, 0.1 * lit_level);
  EXPECT_NEAR(oracle_width, 0.8, 0.05);  // Nearly linear: the analytic 1-unit penumbra.
  EXPECT_NEAR(width, oracle_width, pixel) << "penumbra 10-90 % width";
  EXPECT_NEAR(crossing(rendered, 0.5 * lit_level), crossing(expected, 0.5 * lit_level), pixel);
}

}  // namespace
}  // namespace tilecast

namespace tilecast {
namespace {

TEST(ShadingTest, OverflowingLightNeverPutsInfOrNanInAPixel) {
  SceneDesc desc;
  desc.camera.eye = {0, 0, 0};
  desc.camera.look_at = {0, 0, -1};
  const uint32_t m = testing::AddMaterial(desc, testing::Diffuse(Rgb(1.0f)));
  testing::AddQuad(desc, {-1, -1, -1e-3}, {2, 0, 0}, {0, 2, 0}, m);  // Right in front.
  LightDesc lamp;
  lamp.position = {0, 0, 0};
  lamp.intensity = 3e38f;  // Finite, but intensity / d^2 overflows float.
  desc.lights.push_back(lamp);
  auto scene = testing::Build(desc);
  RenderStats stats;
  const Image image = testing::RenderWhole(*scene, testing::Settings(8, 8, 4, 0), &stats);
  for (float v : image.rgba) ASSERT_TRUE(std::isfinite(v));
  EXPECT_GT(stats.clamped_samples, 0u);
  EXPECT_EQ(image.pixel(4, 4)[0], 1e30f);
}

}  // namespace
}  // namespace tilecast
