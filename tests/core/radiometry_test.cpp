// Physical units against closed forms: Lambert's BRDF is rho / pi, a point light's intensity I
// gives irradiance I cos(theta) / d^2, and an area light's intensity is its emitted radiance
// (scene_desc.h). Each test renders a diffuse floor seen from straight above and checks every
// pixel against the radiance computed in double for the floor point its centre ray hits.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>

#include "tests/core/test_scenes.h"
#include "worker/core/camera.h"

namespace tilecast {
namespace {

using testing::AddMaterial;
using testing::AddQuad;
using testing::Build;
using testing::Diffuse;
using testing::RenderWhole;
using testing::Settings;

constexpr double kInvPi = 1.0 / std::numbers::pi;

// A floor y = 0 of reflectance `rho`, 30 x 30 wide, and a camera at height `eye_height` looking
// straight down with a 90-degree field of view.
SceneDesc FloorScene(double rho, double eye_height) {
  SceneDesc desc;
  desc.camera.eye = {0, eye_height, 0};
  desc.camera.look_at = {0, 0, 0};
  desc.camera.up = {0, 0, -1};
  desc.camera.vfov_deg = 90;
  AddQuad(desc, {-15, 0, 15}, {30, 0, 0}, {0, 0, -30}, AddMaterial(desc, Diffuse(Rgb(float(rho)))));
  return desc;
}

// Calls check(x, y, floor point, rendered red channel) for every pixel's centre ray.
void ForEachFloorPixel(const SceneDesc& desc, const Image& image,
                       const std::function<void(int, int, glm::dvec3, double)>& check) {
  const Camera camera(desc.camera, image.width, image.height);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const glm::dvec3 dir(camera.ConstructRayThroughPixel(float(x) + 0.5f, float(y) + 0.5f).dir);
      const glm::dvec3 floor = desc.camera.eye + (-desc.camera.eye.y / dir.y) * dir;
      check(x, y, floor, double(image.pixel(x, y)[0]));
    }
  }
}

TEST(Radiometry, PointLightOverADiffusePlaneGivesRhoOverPiTimesICosOverDSquared) {
  constexpr double kRho = 0.6, kIntensity = 5.0;
  SceneDesc desc = FloorScene(kRho, 1.0);
  LightDesc lamp;
  lamp.position = {0.3, 1.4, -0.2};
  lamp.intensity = float(kIntensity);
  desc.lights.push_back(lamp);
  const Image image = RenderWhole(*Build(desc), Settings(31, 31));

  double darkest = 1e9, brightest = 0;
  ForEachFloorPixel(desc, image, [&](int x, int y, glm::dvec3 q, double value) {
    const glm::dvec3 to_light = lamp.position - q;
    const double d2 = glm::dot(to_light, to_light);
    const double cos_theta = to_light.y / std::sqrt(d2);
    const double expected = kRho * kInvPi * kIntensity * cos_theta / d2;
    EXPECT_NEAR(value, expected, 1e-4 * expected) << x << "," << y;
    darkest = std::min(darkest, expected);
    brightest = std::max(brightest, expected);
  });
  EXPECT_GT(brightest / darkest, 3.0);  // The frame spans a real range of cos / d^2.
}

// Irradiance at a floor point from the rectangle [0, a] x [0, b] of radiance 1, parallel to the
// floor at height h with its corner straight above the point (signed a, b: the function is odd
// in each). This is pi times the classic parallel-rectangle view factor (Siegel & Howell).
double CornerIrradiance(double a, double b, double h) {
  const double ra = std::sqrt(h * h + a * a);
  const double rb = std::sqrt(h * h + b * b);
  return 0.5 * (a / ra * std::atan(b / ra) + b / rb * std::atan(a / rb));
}

struct AreaCase {
  const char* name;
  double x0, x1, z0, z1;  // The light's extent over the floor.
  double height;
  double radiance;
};

class AreaLightIrradiance : public ::testing::TestWithParam<AreaCase> {};

// A white floor (rho = 1) under a downward-facing rectangular light matches the closed form to
// 1e-3 relative at every pixel. In the large case the light fills most of the floor's
// hemisphere (view factor > 0.9 under its centre) and the white floor's radiance approaches the
// light's own: the furnace limit, where a white Lambertian surface returns exactly what reaches it.
TEST_P(AreaLightIrradiance, WhiteFloorMatchesTheClosedForm) {
  const AreaCase c = GetParam();
  SceneDesc desc = FloorScene(1.0, 0.5 * c.height);
  LightDesc area;
  area.type = LightType::kArea;
  area.position = {c.x0, c.height, c.z0};
  area.edge_u = {c.x1 - c.x0, 0, 0};
  area.edge_v = {0, 0, c.z1 - c.z0};  // edge_u x edge_v = -y: emits downwards.
  area.intensity = float(c.radiance);
  area.casts_shadows = false;  // Nothing to occlude; the test is about the integral alone.
  area.samples = 256 * 256;    // Strata much finer than the integrand's variation.
  desc.lights.push_back(area);
  // One camera sample per pixel, through its centre: the point the closed form is taken at.
  const Image image = RenderWhole(*Build(desc), Settings(9, 9));

  double centre_view_factor = 0;
  ForEachFloorPixel(desc, image, [&](int x, int y, glm::dvec3 q, double value) {
    const double h = c.height;
    const double irradiance =
        c.radiance *
        (CornerIrradiance(c.x1 - q.x, c.z1 - q.z, h) - CornerIrradiance(c.x0 - q.x, c.z1 - q.z, h) -
         CornerIrradiance(c.x1 - q.x, c.z0 - q.z, h) + CornerIrradiance(c.x0 - q.x, c.z0 - q.z, h));
    const double expected = kInvPi * irradiance;
    EXPECT_NEAR(value, expected, 1e-3 * expected) << c.name << " pixel " << x << "," << y;
    if (x == image.width / 2 && y == image.height / 2) {
      centre_view_factor = expected / c.radiance;
    }
  });
  if (std::string_view(c.name) == "large") {
    EXPECT_GT(centre_view_factor, 0.9);
  }
}

INSTANTIATE_TEST_SUITE_P(Rectangles, AreaLightIrradiance,
                         ::testing::Values(AreaCase{"small", -0.5, 0.5, -0.3, 0.3, 1.0, 2.0},
                                           AreaCase{"offset", 0.2, 1.4, -1.0, -0.1, 0.8, 7.0},
                                           AreaCase{"large", -4.0, 4.0, -4.0, 4.0, 1.0, 1.5}),
                         [](const auto& test_info) { return std::string(test_info.param.name); });

// A tiny area light of radiance L and area A far from the floor acts as a point light whose
// intensity is L * A along the light's normal and falls off with the cosine away from it (a
// Lambertian emitter): the two conventions meet where they should.
TEST(Radiometry, TinyAreaLightIsAPointOfIntensityRadianceTimesAreaTimesCosine) {
  constexpr double kSide = 1e-3, kRadiance = 4e6, kHeight = 3.0;
  SceneDesc with_area = FloorScene(0.5, 1.0);
  LightDesc area;
  area.type = LightType::kArea;
  area.position = {-0.5 * kSide, kHeight, -0.5 * kSide};
  area.edge_u = {kSide, 0, 0};
  area.edge_v = {0, 0, kSide};
  area.intensity = float(kRadiance);
  area.samples = 4;
  with_area.lights.push_back(area);
  SceneDesc with_point = FloorScene(0.5, 1.0);
  LightDesc lamp;
  lamp.position = {0, kHeight, 0};
  lamp.intensity = float(kRadiance * kSide * kSide);
  with_point.lights.push_back(lamp);

  const Image a = RenderWhole(*Build(with_area), Settings(11, 11));
  const Image p = RenderWhole(*Build(with_point), Settings(11, 11));
  ForEachFloorPixel(with_area, a, [&](int x, int y, glm::dvec3 q, double value) {
    const double cos_light = kHeight / glm::length(lamp.position - q);
    const double expected = p.pixel(x, y)[0] * cos_light;
    EXPECT_NEAR(value, expected, 1e-4 * expected) << x << "," << y;
  });
}

// The normalised Blinn-Phong lobe: at the mirror direction (n.h = 1) the BRDF is
// ks (s + 8) / (8 pi), so a specular-only plane lit and seen along its normal has radiance
// ks (s + 8) / (8 pi) * E.
TEST(Radiometry, SpecularPeakIsTheNormalisedBlinnPhongLobe) {
  constexpr double kSpecular = 0.25, kShininess = 40, kIrradiance = 3.0;
  SceneDesc desc;
  desc.camera.eye = {0, 0, 5};
  desc.camera.look_at = {0, 0, 0};
  desc.camera.vfov_deg = 1;
  MaterialDesc shiny = Diffuse(Rgb(0.0f));
  shiny.specular = Rgb(float(kSpecular));
  shiny.shininess = float(kShininess);
  AddQuad(desc, {-1, -1, 0}, {2, 0, 0}, {0, 2, 0}, AddMaterial(desc, shiny));  // Faces +z.
  LightDesc sun;
  sun.type = LightType::kDirectional;
  sun.direction = {0, 0, -1};
  sun.intensity = float(kIrradiance);
  desc.lights.push_back(sun);
  const Image image = RenderWhole(*Build(desc), Settings(1, 1));
  const double expected = kSpecular * (kShininess + 8) / 8 * kInvPi * kIrradiance;
  EXPECT_NEAR(image.pixel(0, 0)[0], expected, 1e-4 * expected);
}

}  // namespace
}  // namespace tilecast
