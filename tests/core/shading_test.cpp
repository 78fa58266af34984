// Shading against independent, hand-computed truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>
#include <numbers>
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

// Lambert's BRDF is rho / pi: a diffuse surface of reflectance rho under irradiance E has
// radiance rho / pi * E.
constexpr double kInvPi = 0.318309886183790672;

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
      const double expected = 0.5 * kInvPi * 2.0 * std::max(0.0, glm::dot(normal, to_sun));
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

// A glass sphere (ior 1.5) straight ahead on a red background, a green glow behind the camera:
// at the image centre each path's colour says which way it left the glass.
SceneDesc GlassSphereBeforeGreenGlow() {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(20);
  desc.background = Rgb(1.0f, 0.0f, 0.0f);
  MaterialDesc glass = Diffuse(Rgb(0.0f));
  glass.transparency = Rgb(1.0f);
  glass.ior = 1.5f;
  desc.spheres.push_back({{0, 0, -5}, 1.0, AddMaterial(desc, glass)});
  AddGlowBehindCamera(desc, Rgb(0.0f, 1.0f, 0.0f));
  return desc;
}

TEST(ShadingTest, GlassSphereAtNormalIncidenceFollowsFresnel) {
  auto scene = Build(GlassSphereBeforeGreenGlow());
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

// Adaptive tree depth on the glass sphere above: at normal incidence the paths' weights are
// known (reflection 0.04, transmission 0.96 at each face), so each cut-off removes exactly the
// paths whose weight falls below it.
TEST(ShadingTest, MinRayWeightDropsExactlyThePathsWeighingLessThanIt) {
  auto scene = Build(GlassSphereBeforeGreenGlow());
  const double f = 0.04;
  const auto render = [&](float min_ray_weight, RenderStats* stats) {
    RenderSettings settings = Settings(9, 9, 1, 4);
    settings.min_ray_weight = min_ray_weight;
    return RenderWhole(*scene, settings, stats);
  };
  RenderStats all_stats, cut_stats, deeper_stats;
  const Image all = render(0.0f, &all_stats);
  {
    // 0.039: the front reflection (0.04) stays; the first internal reflection (0.96 * 0.04 =
    // 0.0384) and everything after it go, so the glow's second path and the red light that
    // took two internal reflections are gone.
    const Image image = render(0.039f, &cut_stats);
    const float* c = image.pixel(4, 4);
    EXPECT_NEAR(c[1], f, 1e-5);
    EXPECT_NEAR(c[0], (1 - f) * (1 - f), 1e-5);
    EXPECT_LT(cut_stats.secondary_rays, all_stats.secondary_rays);
  }
  {
    // 0.03: the internal reflection (0.0384) and its way out to the glow (0.0369) stay; the
    // second internal reflection (0.0015) goes, and with it the red path reflected twice.
    const Image image = render(0.03f, &deeper_stats);
    const float* c = image.pixel(4, 4);
    EXPECT_NEAR(c[1], f + (1 - f) * f * (1 - f), 1e-5);
    EXPECT_NEAR(c[0], (1 - f) * (1 - f), 1e-5);
    EXPECT_GT(deeper_stats.secondary_rays, cut_stats.secondary_rays);
    EXPECT_LT(deeper_stats.secondary_rays, all_stats.secondary_rays);
  }
  // No cut-off: the full depth-4 answer of the test above.
  EXPECT_NEAR(all.pixel(4, 4)[0], (1 - f) * (1 - f) + (1 - f) * f * f * (1 - f), 1e-5);
}

// A ray is cut only when all three channels of its weight are below the cut-off: a mirror that
// reflects red strongly keeps bouncing for red's sake. Between two such mirrors the weights are
// 0.5^k (red): 0.5, 0.25, 0.125 stay above 0.1 and 0.0625 does not, so the image is bit for bit
// the one of max_depth 3 with no cut-off.
TEST(ShadingTest, MinRayWeightCutsARayOnlyWhenEveryChannelIsBelowIt) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(20);
  desc.camera.eye = {0, 0, -0.5};
  desc.camera.look_at = {0, 0, -1.5};
  desc.ambient = Rgb(0.2f);
  MaterialDesc mirror = Diffuse(Rgb(0.3f));
  mirror.ambient = Rgb(1.0f);
  mirror.reflectivity = Rgb(0.5f, 0.05f, 0.05f);
  const uint32_t m = AddMaterial(desc, mirror);
  AddQuad(desc, {-50, -50, -3}, {100, 0, 0}, {0, 100, 0}, m);  // In front of the camera.
  AddQuad(desc, {-50, -50, 0}, {0, 100, 0}, {100, 0, 0}, m);   // Behind it, facing it.
  auto scene = Build(desc);
  RenderSettings cut = Settings(5, 5, 1, 8);
  cut.min_ray_weight = 0.1f;
  const Image cut_image = RenderWhole(*scene, cut);
  const Image depth3 = RenderWhole(*scene, Settings(5, 5, 1, 3));
  const Image depth8 = RenderWhole(*scene, Settings(5, 5, 1, 8));
  EXPECT_EQ(cut_image.rgba, depth3.rgba);
  EXPECT_NE(cut_image.rgba, depth8.rgba);  // The cut-off did remove bounces.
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
        const double expected = kInvPi * 9.0 * (seg.y / std::sqrt(d2)) / d2;
        EXPECT_NEAR(value, expected, 1e-4 * expected) << "should be lit: " << x << "," << y;
        ++lit;
      }
    }
  }
  EXPECT_GT(shadowed, 20);
  EXPECT_GT(lit, 1000);
}

// The inside of a sphere is lit by a light inside it and by no light outside it: a shadow ray
// into the sphere it leaves is blocked on its way out. The ray caster answers that without a
// query when the light is more than a diameter from the centre (the stats count no shadow
// ray); nearer, or inside, the query decides. Either way the pixels must be the truth.
TEST(ShadingTest, TheInsideOfASphereSeesOnlyTheLightsInsideIt) {
  constexpr double kRadius = 10.0;
  constexpr float kIntensity = 50.0f;
  const auto render = [&](const LightDesc& light, RenderStats* stats) {
    SceneDesc desc;
    desc.camera = LookDownMinusZ(10);  // From the centre towards (0, 0, -10).
    desc.spheres.push_back({glm::dvec3(0.0), kRadius, AddMaterial(desc, Diffuse(Rgb(0.5f)))});
    desc.lights.push_back(light);
    auto scene = Build(desc);
    const Image image = RenderWhole(*scene, Settings(21, 21, 1, 0), stats);
    return image.pixel(10, 10)[0];  // The ray along -z, at normal incidence.
  };
  const auto point_light = [&](double z) {
    LightDesc light;
    light.position = {0.0, 0.0, z};
    light.intensity = kIntensity;
    return light;
  };

  for (const double z : {3.0, -6.0}) {  // Inside: lit at normal incidence, E = I / d^2.
    RenderStats stats;
    const double d = z + kRadius;
    const double expected = 0.5 * kInvPi * kIntensity / (d * d);
    EXPECT_NEAR(render(point_light(z), &stats), expected, 1e-5 * expected) << z;
    EXPECT_GT(stats.shadow_rays, 0u) << z;
  }
  for (const double z : {15.0, 19.9, 20.1, 200.0}) {  // Outside: dark, near or far.
    RenderStats stats;
    EXPECT_EQ(render(point_light(z), &stats), 0.0f) << z;
    if (z > 2 * kRadius) {
      EXPECT_EQ(stats.shadow_rays, 0u) << z << ": answered without a query";
    } else {
      EXPECT_GT(stats.shadow_rays, 0u) << z << ": the query decides";
    }
  }
  LightDesc sun;  // At infinity, shining down -z onto the far inner wall: dark too.
  sun.type = LightType::kDirectional;
  sun.direction = {0, 0, -1};
  sun.intensity = kIntensity;
  RenderStats stats;
  EXPECT_EQ(render(sun, &stats), 0.0f);
  EXPECT_EQ(stats.shadow_rays, 0u);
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
  area.intensity = 1e6f;       // Radiance: 1e-4 m^2 of it is a point of intensity 100.
  area.samples = 16;
  desc.lights.push_back(area);
  auto scene = Build(desc);
  const Image image = RenderWhole(*scene, Settings(5, 5, 1, 0));
  // Centre pixel: wall point (0,0,-10), distance 10, both cosines 1: E = 100 / 100 = 1.
  EXPECT_NEAR(image.pixel(2, 2)[0], kInvPi, 1e-4 * kInvPi);
}

// A 1x1 area light at height H = 4 above a white floor, half of it hidden by an opaque
// half-plane at height h = 2 whose edge runs along z at x = 0. By similar triangles the floor
// point at x sees the part x_light > -x of the light: all of it for x > 0.5, none for
// x < -0.5, so the penumbra is L * h / (H - h) = 1 wide, a ramp through x = 0. The camera
// sits between the occluder and the floor (y = 1, looking straight down), so image columns
// map linearly to floor x in [-1.5, 1.5].
TEST(ShadingTest, AreaLightGivesAPenumbraRampAcrossAShadowEdge) {
  constexpr double kLightHeight = 4.0, kOccluderHeight = 2.0;
  // Radiance 16 pi: the fully lit floor has radiance ~1, the scale the tolerances below assume.
  constexpr double kIntensity = 16.0 * std::numbers::pi;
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

  // Oracle, in double: E(q) = L * integral over the visible part of the light of
  // cos_light * cos_floor / d^2 = L * area * mean of H^2 / d^4 (unit-area light); the white
  // floor's radiance is E / pi.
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
    return kInvPi * kIntensity * sum / (n * n) * visible_width;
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

namespace tilecast {
namespace {

// At Brewster's angle the p-polarised reflectance vanishes, so the unpolarised reflectance is
// half the s-polarised one: an oblique case that the normal-incidence test above cannot tell
// apart from other mixes of the two terms.
TEST(ShadingTest, GlassAtBrewstersAngleReflectsHalfTheSPolarisedReflectance) {
  const double n2 = 1.5;
  const double incidence = std::atan(n2);  // Brewster's angle for air -> glass.
  const glm::dvec3 along(std::cos(incidence), 0.0, -std::sin(incidence));
  SceneDesc desc;
  desc.camera = LookDownMinusZ(1.0);
  desc.background = Rgb(0.0f);
  MaterialDesc glass = Diffuse(Rgb(0.0f));
  glass.transparency = Rgb(1.0f);
  glass.ior = float(n2);
  // A glass sheet through (0, 0, -5) tilted so the camera's rays meet it at Brewster's angle;
  // its front side (along x up) is (sin, 0, cos) of that angle, towards the camera.
  const glm::dvec3 centre(0, 0, -5);
  AddQuad(desc, centre - 5.0 * along - glm::dvec3(0, 5, 0), 10.0 * along, {0, 10, 0},
          AddMaterial(desc, glass));
  // The mirror direction leaves towards +x and meets this glowing wall; the refracted ray goes
  // on inside the sheet and sees the black background.
  AddQuad(desc, {20, -50, -60}, {0, 100, 0}, {0, 0, 100}, AddMaterial(desc, Emissive(Rgb(1.0f))));
  auto scene = Build(desc);
  const Image image = RenderWhole(*scene, Settings(9, 9, 1, 2));

  const double cos_i = std::cos(incidence);
  const double cos_t = std::sqrt(1.0 - std::pow(std::sin(incidence) / n2, 2.0));
  const double rs = (cos_i - n2 * cos_t) / (cos_i + n2 * cos_t);
  const double rp = (n2 * cos_i - cos_t) / (n2 * cos_i + cos_t);
  ASSERT_NEAR(rp, 0.0, 1e-12);                        // The oracle really is at Brewster's angle.
  const double expected = 0.5 * (rs * rs + rp * rp);  // 0.0740
  const float* c = image.pixel(4, 4);
  EXPECT_NEAR(c[0], expected, 2e-4);
  EXPECT_NEAR(c[1], expected, 2e-4);
  EXPECT_NEAR(c[2], expected, 2e-4);
}

// A spot light's cone: full inside the inner angle, nothing outside the outer one, and between
// them the smoothstep of the cosine, checked against the same falloff computed here in double
// for every pixel of a row across the cone.
TEST(ShadingTest, SpotLightFallsOffSmoothlyBetweenItsInnerAndOuterAngles) {
  constexpr int kWidth = 81;
  const double max_angle = 26.0;  // Degrees from the axis at the row's ends.
  const double half_height = std::tan(glm::radians(max_angle)) / kWidth;
  SceneDesc desc;
  desc.camera = LookDownMinusZ(glm::degrees(2.0 * std::atan(half_height)));
  desc.background = Rgb(0.0f);
  const double wall_z = -10.0;
  AddQuad(desc, {-50, -50, wall_z}, {100, 0, 0}, {0, 100, 0},
          AddMaterial(desc, Diffuse(Rgb(1.0f))));
  LightDesc spot;
  spot.type = LightType::kSpot;
  spot.position = {0, 0, 0};
  spot.direction = {0, 0, -1};
  spot.inner_angle_deg = 10.0;
  spot.outer_angle_deg = 20.0;
  spot.intensity = 100.0f;
  desc.lights.push_back(spot);
  auto scene = Build(desc);
  const RenderSettings settings = Settings(kWidth, 1, 1, 0);
  const Image image = RenderWhole(*scene, settings);
  const Camera camera(desc.camera, kWidth, 1);

  int inner = 0, between = 0, outside = 0;
  for (int x = 0; x < kWidth; ++x) {
    const Ray ray = camera.ConstructRayThroughPixel(float(x) + 0.5f, 0.5f);
    const glm::dvec3 d = glm::normalize(glm::dvec3(ray.dir));
    const glm::dvec3 p = d * (wall_z / d.z);  // Camera and light both at the origin.
    const double cos_axis = -d.z;
    const double lo = std::cos(glm::radians(20.0)), hi = std::cos(glm::radians(10.0));
    const double t = std::clamp((cos_axis - lo) / (hi - lo), 0.0, 1.0);
    const double falloff = t * t * (3.0 - 2.0 * t);
    const double expected = kInvPi * 100.0 * falloff / glm::dot(p, p) * cos_axis;  // n = +z.
    EXPECT_NEAR(image.pixel(x, 0)[0], expected, 1e-5 + 1e-4 * expected)
        << "pixel " << x << " at " << glm::degrees(std::acos(cos_axis)) << " degrees";
    inner += falloff == 1.0;
    between += falloff > 0.0 && falloff < 1.0;
    outside += falloff == 0.0;
  }
  // The row really crosses all three zones.
  EXPECT_GT(inner, 5);
  EXPECT_GT(between, 10);
  EXPECT_GT(outside, 5);
}

// Light must reach the surface's front side, not just the interpolated normal's: a triangle lit
// from just below its plane stays dark even though its vertex normals lean towards the light.
TEST(ShadingTest, LightBelowTheGeometricSurfaceDoesNotLeakThroughShadingNormals) {
  const auto render = [](double light_z) {
    SceneDesc desc;
    desc.camera.eye = {0, 0, 5};
    desc.camera.look_at = {0, 0, 0};
    desc.camera.vfov_deg = 20.0;
    desc.background = Rgb(0.0f);
    auto mesh = std::make_shared<MeshData>();
    mesh->name = "leaning_normals";
    mesh->positions = {{-1, -1, 0}, {1, -1, 0}, {0, 1, 0}};  // Faces +z, the camera.
    const glm::vec3 leaning = glm::normalize(glm::vec3(0.7f, 0.0f, 0.7f));
    mesh->normals = {leaning, leaning, leaning};
    mesh->triangles = {{0, 1, 2}};
    testing::AddMesh(desc, mesh, glm::dmat4(1.0), AddMaterial(desc, Diffuse(Rgb(1.0f))));
    LightDesc sun;
    sun.type = LightType::kDirectional;
    sun.direction = -glm::normalize(glm::dvec3(1.0, 0.0, light_z));  // Travel direction.
    sun.casts_shadows = false;  // Only the normal tests decide.
    desc.lights.push_back(sun);
    return RenderWhole(*Build(desc), Settings(15, 15, 1, 0));
  };
  const Image above = render(+0.1);  // Just above the plane: lit through the leaning normal.
  const Image below = render(-0.1);  // Just below: the front side gets no light.
  const float* lit = above.pixel(7, 7);
  const double expected_lit = kInvPi * glm::dot(glm::normalize(glm::dvec3(0.7, 0, 0.7)),
                                                glm::normalize(glm::dvec3(1.0, 0.0, 0.1)));
  EXPECT_NEAR(lit[0], expected_lit, 1e-5);
  for (int y = 0; y < 15; ++y) {
    for (int x = 0; x < 15; ++x) EXPECT_EQ(below.pixel(x, y)[0], 0.0f) << x << "," << y;
  }
}

// Without area lights the seed moves only the anti-aliasing jitter: pixels on the sphere's
// silhouette change with it, pixels wholly inside or outside do not.
TEST(ShadingTest, SeedMovesTheAntiAliasingJitter) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(30.0);
  desc.background = Rgb(0.0f);
  desc.spheres.push_back({{0, 0, -5}, 1.0, AddMaterial(desc, Emissive(Rgb(1.0f)))});
  auto scene = Build(desc);
  RenderSettings settings = Settings(48, 48, 4, 0);
  settings.seed = 1;
  const Image a = RenderWhole(*scene, settings);
  settings.seed = 2;
  const Image b = RenderWhole(*scene, settings);
  int changed = 0, edge = 0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 48; ++x) {
      const float va = a.pixel(x, y)[0], vb = b.pixel(x, y)[0];
      const bool partial = va > 0.0f && va < 1.0f;
      edge += partial;
      changed += va != vb;
    }
  }
  EXPECT_GT(edge, 20);
  EXPECT_GT(changed, edge / 4) << "the seed does not move the jitter";
  // Centre and corner: whole pixels, the same under any seed.
  EXPECT_EQ(a.pixel(24, 24)[0], 1.0f);
  EXPECT_EQ(b.pixel(24, 24)[0], 1.0f);
  EXPECT_EQ(a.pixel(0, 0)[0], 0.0f);
  EXPECT_EQ(b.pixel(0, 0)[0], 0.0f);
}

}  // namespace
}  // namespace tilecast

namespace tilecast {
namespace {

// Without lights, bounces or textures a hit's colour is its material's emission plus the ambient
// term, and the ray caster reads nothing else of the hit (no hit point, no normals). Each kind of
// hit must still find its own material: a sphere, a mesh placed once, and a mesh placed twice
// (instanced), once with its own material and once with an override.
TEST(ShadingTest, UnlitSceneShowsEachHitsEmissionPlusAmbient) {
  SceneDesc desc;
  desc.camera = LookDownMinusZ(60);
  desc.background = Rgb(0.25f, 0.0f, 0.5f);
  desc.ambient = Rgb(0.5f, 1.0f, 0.25f);
  const auto material = [&](Rgb ambient, Rgb emission) {
    MaterialDesc m = Diffuse(Rgb(0.8f));
    m.ambient = ambient;
    m.emission = emission;
    return AddMaterial(desc, m);
  };
  const uint32_t sphere = material(Rgb(0.5f), Rgb(0.0f));
  const uint32_t quad = material(Rgb(0.25f, 0.5f, 1.0f), Rgb(0.125f, 0.0f, 0.0f));
  const uint32_t shared_own = material(Rgb(1.0f), Rgb(0.0f, 0.0625f, 0.0f));
  const uint32_t shared_override = material(Rgb(0.0f), Rgb(0.75f, 0.75f, 0.0f));
  desc.spheres.push_back({{-1.5, 1.5, -5}, 0.9, sphere});         // Top left.
  AddQuad(desc, {0.5, 0.5, -5}, {1.5, 0, 0}, {0, 1.5, 0}, quad);  // Top right.
  // One mesh, two placements (bottom left, bottom right): instanced.
  auto shared = std::make_shared<MeshData>();
  shared->positions = {{0, 0, 0}, {1.5, 0, 0}, {1.5, 1.5, 0}, {0, 1.5, 0}};
  shared->triangles = {{0, 1, 2}, {0, 2, 3}};
  shared->triangle_materials.assign(2, shared_own);
  desc.meshes.push_back(shared);
  MeshInstanceDesc left;
  left.mesh = uint32_t(desc.meshes.size() - 1);
  left.object_to_world = glm::translate(glm::dmat4(1.0), glm::dvec3(-2.0, -2.0, -5.0));
  MeshInstanceDesc right = left;
  right.object_to_world = glm::translate(glm::dmat4(1.0), glm::dvec3(0.5, -2.0, -5.0));
  right.material = shared_override;
  desc.mesh_instances.push_back(left);
  desc.mesh_instances.push_back(right);
  auto scene = Build(desc);
  ASSERT_EQ(scene->instance_count(), 2u);
  ASSERT_EQ(scene->top_mesh_count(), 1u);
  ASSERT_TRUE(scene->lights().empty());

  const auto expected = [&](uint32_t m) {
    return desc.materials[m].emission + desc.ambient * desc.materials[m].ambient;
  };
  const auto rgb = [](const float* p) { return Rgb(p[0], p[1], p[2]); };
  // 5 world units across 64 pixels at z = -5 (vfov 60: half-height 5 tan 30 = 2.89).
  const RenderSettings settings = Settings(64, 64, 1, 0);
  const auto pixel_at = [&](double wx, double wy) {
    const double half = 5.0 * std::tan(glm::radians(30.0));
    return glm::ivec2(int((wx / half + 1.0) * 32.0), int((1.0 - wy / half) * 32.0));
  };
  for (const int spp : {1, 4}) {
    RenderSettings s = settings;
    s.spp = spp;
    const Image image = RenderWhole(*scene, s);
    const auto at = [&](double wx, double wy) {
      const glm::ivec2 p = pixel_at(wx, wy);
      return rgb(image.pixel(p.x, p.y));
    };
    EXPECT_EQ(at(-1.5, 1.5), expected(sphere)) << "spp " << spp;
    EXPECT_EQ(at(1.25, 1.25), expected(quad)) << "spp " << spp;
    EXPECT_EQ(at(-1.25, -1.25), expected(shared_own)) << "spp " << spp;
    EXPECT_EQ(at(1.25, -1.25), expected(shared_override)) << "spp " << spp;
    EXPECT_EQ(at(0.0, 0.0), desc.background) << "spp " << spp;
    EXPECT_EQ(at(-2.7, -2.7), desc.background) << "spp " << spp;
  }
}

// The unlit path caps colours as the lit one does, whichever channel overflows.
TEST(ShadingTest, OverflowingEmissionWithoutLightsIsCappedToo) {
  for (int channel = 0; channel < 3; ++channel) {
    SceneDesc desc;
    desc.camera = LookDownMinusZ(60);
    desc.ambient = Rgb(1.0f);
    MaterialDesc hot = Emissive(Rgb(1.0f));
    hot.ambient = Rgb(0.0f);
    // max + max overflows to inf in this channel only.
    hot.emission[channel] = std::numeric_limits<float>::max();
    hot.ambient[channel] = std::numeric_limits<float>::max();
    desc.spheres.push_back({{0, 0, -5}, 1.0, AddMaterial(desc, hot)});
    auto scene = Build(desc);
    RenderStats stats;
    const Image image = RenderWhole(*scene, Settings(8, 8, 1, 0), &stats);
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(image.pixel(4, 4)[c], c == channel ? 1e30f : 1.0f)
          << "overflowing channel " << channel << ", channel " << c;
    }
    EXPECT_GT(stats.clamped_samples, 0u) << "channel " << channel;
  }
}

}  // namespace
}  // namespace tilecast
