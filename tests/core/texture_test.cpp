// Checker textures against an independent expectation: point sampled, for every pixel whose
// centre ray hits well inside a cell, the rendered radiance is that cell's reflectance (the light
// gives irradiance pi at normal incidence, so a diffuse surface facing it has radiance rho).
#include "worker/core/texture.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>

#include "tests/core/test_scenes.h"
#include "worker/core/camera.h"

namespace tilecast {
namespace {

using testing::AddMaterial;
using testing::Build;
using testing::RenderWhole;
using testing::Settings;

constexpr float kDark = 0.15f, kLight = 0.85f;

MaterialDesc Checkered(TextureMapping mapping, double scale) {
  MaterialDesc m;
  m.diffuse = Rgb(0.5f);  // Must not show: the texture replaces it.
  CheckerTexture checker;
  checker.mapping = mapping;
  checker.scale = scale;
  checker.color0 = Rgb(kLight, kLight, 0.5f);
  checker.color1 = Rgb(kDark, kDark, 0.5f);
  m.diffuse_texture = checker;
  return m;
}

// Lit head-on from the camera's side: radiance = rho * cos(theta) for a surface at angle theta.
void AddHeadLight(SceneDesc& desc, glm::dvec3 towards) {
  LightDesc sun;
  sun.type = LightType::kDirectional;
  sun.direction = towards;
  sun.intensity = float(std::numbers::pi);
  sun.casts_shadows = false;
  desc.lights.push_back(sun);
}

// Parity of floor(a) + floor(b) (+ floor(c)), and how far the point is from the nearest cell
// edge, in cells.
struct Cell {
  bool odd;
  double margin;
};
Cell CellOf(std::initializer_list<double> cells) {
  double sum = 0, margin = 1;
  for (double c : cells) {
    sum += std::floor(c);
    margin = std::min(margin, std::min(c - std::floor(c), std::ceil(c) - c));
  }
  return {std::fmod(std::abs(sum), 2.0) == 1.0, margin};
}

TEST(CheckerTexture, UvMappedQuadShowsTheCellsOfItsUvs) {
  SceneDesc desc;
  desc.camera.eye = {0, 0, 3};
  desc.camera.look_at = {0, 0, 0};
  desc.camera.vfov_deg = 45;
  desc.defaults.texture_filtering = TextureFiltering::kPoint;  // Where the cells are, exactly.
  // A 2 x 2 quad at z = 0 whose uvs run over [0, 3] x [0, 2]: not the positions, so a texture
  // evaluated from positions instead of uvs fails.
  auto quad = std::make_shared<MeshData>();
  quad->name = "quad";
  quad->positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  quad->uvs = {{0, 0}, {3, 0}, {3, 2}, {0, 2}};
  quad->triangles = {{0, 1, 2}, {0, 2, 3}};
  constexpr double kScale = 2.0;
  testing::AddMesh(desc, quad, glm::dmat4(1.0),
                   AddMaterial(desc, Checkered(TextureMapping::kUv, kScale)));
  AddHeadLight(desc, {0, 0, -1});
  const RenderSettings settings = Settings(64, 64);
  const Image image = RenderWhole(*Build(desc), settings);

  const Camera camera(desc.camera, settings.width, settings.height);
  int checked = 0, light = 0, dark = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const glm::dvec3 dir(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      const glm::dvec3 p = desc.camera.eye + (-desc.camera.eye.z / dir.z) * dir;
      if (std::abs(p.x) > 0.99 || std::abs(p.y) > 0.99) continue;  // Off or at the quad's edge.
      const double u = (p.x + 1) / 2 * 3, v = (p.y + 1) / 2 * 2;   // Bilinear = affine here.
      const Cell cell = CellOf({u * kScale, v * kScale});
      if (cell.margin < 0.02) continue;
      const double rho = cell.odd ? kDark : kLight;  // Lit along the normal: radiance rho.
      EXPECT_NEAR(image.pixel(x, y)[0], rho, 1e-4) << x << "," << y;
      EXPECT_NEAR(image.pixel(x, y)[2], 0.5, 1e-4) << x << "," << y;
      ++checked;
      (cell.odd ? dark : light) += 1;
    }
  }
  EXPECT_GT(checked, 1500);
  EXPECT_GT(light, 500);
  EXPECT_GT(dark, 500);
}

std::optional<double> SphereT(glm::dvec3 o, glm::dvec3 d, glm::dvec3 c, double r) {
  const glm::dvec3 f = o - c;
  const double a = glm::dot(d, d), b = glm::dot(f, d), cc = glm::dot(f, f) - r * r;
  const double disc = b * b - a * cc;
  if (disc < 0) return std::nullopt;
  return (-b - std::sqrt(disc)) / a;
}

// A sphere under a light from the camera: its radiance is rho * cos(theta), with rho the cell
// of `expected_cell(unit offset from the centre)`.
template <typename CellOfNormal>
void CheckSphere(TextureMapping mapping, double scale, CellOfNormal expected_cell) {
  SceneDesc desc;
  desc.camera.eye = {0.3, 0.4, 4};
  desc.camera.look_at = {0.3, 0.4, 0};
  desc.camera.vfov_deg = 40;
  desc.defaults.texture_filtering = TextureFiltering::kPoint;  // Where the cells are, exactly.
  const glm::dvec3 center(0.3, 0.4, 0);
  constexpr double kRadius = 1.2;
  desc.spheres.push_back({center, kRadius, AddMaterial(desc, Checkered(mapping, scale))});
  AddHeadLight(desc, {0, 0, -1});
  const RenderSettings settings = Settings(72, 72);
  const Image image = RenderWhole(*Build(desc), settings);
  const Camera camera(desc.camera, settings.width, settings.height);
  int checked = 0, light = 0, dark = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const glm::dvec3 dir(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      const auto t = SphereT(desc.camera.eye, dir, center, kRadius);
      if (!t) continue;
      const glm::dvec3 n = (desc.camera.eye + *t * dir - center) / kRadius;
      if (n.z < 0.2) continue;  // Near the silhouette.
      const Cell cell = expected_cell(n);
      if (cell.margin < 0.03) continue;
      const double rho = cell.odd ? kDark : kLight;
      EXPECT_NEAR(image.pixel(x, y)[0], rho * n.z, 2e-4) << x << "," << y;
      ++checked;
      (cell.odd ? dark : light) += 1;
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(light, 300);
  EXPECT_GT(dark, 300);
}

TEST(CheckerTexture, ObjectMappedSphereShowsCubesAroundItsCentre) {
  constexpr double kScale = 1.5, kRadius = 1.2;
  CheckSphere(TextureMapping::kObject, kScale, [&](glm::dvec3 n) {
    const glm::dvec3 p = n * kRadius * kScale + 0.5;  // Cells centred on the centre.
    return CellOf({p.x, p.y, p.z});
  });
}

TEST(CheckerTexture, UvMappedSphereUsesLongitudeAndColatitude) {
  constexpr double kScale = 6.0;
  CheckSphere(TextureMapping::kUv, kScale, [&](glm::dvec3 n) {
    const double u = 0.5 + std::atan2(n.z, n.x) / (2 * std::numbers::pi);
    const double v = std::acos(n.y) / std::numbers::pi;
    return CellOf({u * kScale, v * kScale});
  });
}

TEST(CheckerTexture, UvMappingOnAMeshWithoutUvsIsRefusedNamingBoth) {
  SceneDesc desc;
  auto tri = std::make_shared<MeshData>();
  tri->name = "plain.obj";
  tri->positions = {{0, 0, -1}, {1, 0, -1}, {0, 1, -1}};
  tri->triangles = {{0, 1, 2}};
  MaterialDesc checker = Checkered(TextureMapping::kUv, 4);
  checker.name = "floor";
  testing::AddMesh(desc, tri, glm::dmat4(1.0), AddMaterial(desc, checker));
  const auto scene = BuildRenderScene(desc);
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(std::string(scene.status().message()),
            "mesh \"plain.obj\": material \"floor\" maps its diffuse_texture by uv, but the mesh "
            "has no uvs (give it uvs, or use \"mapping\": \"object\")");
}

// The closed-form box-filtered checker against brute force: the mean of point samples on a
// fine grid over the same square footprint.
TEST(CheckerTexture, FilteredValueIsTheMeanOverTheFootprint) {
  CheckerTexture checker;
  checker.color0 = Rgb(1.0f);
  checker.color1 = Rgb(0.0f);
  for (int axes : {2, 3}) {
    for (const double footprint : {0.0, 0.3, 1.0, 2.7, 9.5}) {
      for (const glm::dvec3 at : {glm::dvec3(0.5, 0.5, 0.5), glm::dvec3(-3.2, 7.9, 0.01),
                                  glm::dvec3(100.25, -0.75, 4.5)}) {
        TextureSite site;
        site.checker = &checker;
        site.axes = axes;
        site.cells = at;
        site.cells_per_length = glm::dvec3(1.0, 0.5, 2.0);  // Anisotropic cells per length.
        const double filtered = EvaluateChecker(site, footprint)[0];
        double expected;
        if (footprint == 0.0) {
          double sum = std::floor(at.x) + std::floor(at.y) + (axes == 3 ? std::floor(at.z) : 0);
          expected = std::fmod(std::abs(sum), 2.0) == 0.0 ? 1.0 : 0.0;
        } else {
          constexpr int kSteps = 64;
          double inside = 0.0, total = 0.0;
          for (int i = 0; i < kSteps; ++i) {
            for (int j = 0; j < kSteps; ++j) {
              for (int k = 0; k < (axes == 3 ? kSteps : 1); ++k) {
                const auto offset = [&](int n, double per_length) {
                  return ((n + 0.5) / kSteps - 0.5) * footprint * per_length;
                };
                const double x = at.x + offset(i, 1.0), y = at.y + offset(j, 0.5),
                             z = axes == 3 ? at.z + offset(k, 2.0) : 0.0;
                const double sum = std::floor(x) + std::floor(y) + std::floor(z);
                inside += std::fmod(std::abs(sum), 2.0) == 0.0 ? 1.0 : 0.0;
                total += 1.0;
              }
            }
          }
          expected = inside / total;
        }
        EXPECT_NEAR(filtered, expected, 0.02) << axes << " axes, footprint " << footprint;
      }
    }
  }
}

// A checkerboard floor running to the horizon, seen at 1 spp: point sampling aliases into
// noise where cells shrink below a pixel; ray cones average each pixel's footprint instead.
// Against a 256-spp point-sampled reference (the pixels' true averages) the cone image is
// several times closer far away (8.6x in RMSE when written), and no worse near the camera.
TEST(CheckerTexture, RayConesRemoveTheAliasingOfAFarCheckerboard) {
  const auto render = [](TextureFiltering filtering, int spp) {
    SceneDesc desc;
    desc.camera.eye = {0, 1, 0};
    desc.camera.look_at = {0, 0.8, -4};
    desc.camera.vfov_deg = 50;
    desc.background = Rgb(0.5f);
    desc.defaults.texture_filtering = filtering;
    auto floor = std::make_shared<MeshData>();
    floor->name = "floor";
    floor->positions = {{-500, 0, 2}, {500, 0, 2}, {500, 0, -998}, {-500, 0, -998}};
    floor->triangles = {{0, 1, 2}, {0, 2, 3}};
    testing::AddMesh(desc, floor, glm::dmat4(1.0),
                     AddMaterial(desc, Checkered(TextureMapping::kObject, 2.0)));
    AddHeadLight(desc, {0, -1, 0});
    RenderSettings settings = Settings(96, 64, spp);
    settings.seed = spp == 256 ? 77 : 0;
    return RenderWhole(*Build(desc), settings);
  };
  const Image reference = render(TextureFiltering::kPoint, 256);
  const Image point = render(TextureFiltering::kPoint, 1);
  const Image cone = render(TextureFiltering::kCone, 1);
  const auto rmse = [&](const Image& a, int y0, int y1) {
    double sum = 0;
    int n = 0;
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < a.width; ++x, ++n) {
        const double d = a.pixel(x, y)[0] - reference.pixel(x, y)[0];
        sum += d * d;
      }
    }
    return std::sqrt(sum / n);
  };
  // Rows just below the horizon (y = 25 or so): cells far smaller than a pixel.
  const double point_far = rmse(point, 26, 36), cone_far = rmse(cone, 26, 36);
  std::printf("far rows: point %.4f cone %.4f\n", point_far, cone_far);
  EXPECT_GT(point_far, 0.1);
  EXPECT_LT(cone_far, 0.3 * point_far);
  // The bottom rows: cells many pixels wide. Only pixels whose footprint crosses a cell edge
  // differ (about a third here, at 0.16 cells of footprint), and there the cone is no worse
  // than a single point sample.
  int same = 0, total = 0;
  for (int y = 56; y < 64; ++y) {
    for (int x = 0; x < 96; ++x, ++total) same += cone.pixel(x, y)[0] == point.pixel(x, y)[0];
  }
  EXPECT_GT(same, total / 2);
  const double point_near = rmse(point, 56, 64), cone_near = rmse(cone, 56, 64);
  std::printf("near rows: point %.4f cone %.4f\n", point_near, cone_near);
  EXPECT_LE(cone_near, point_near);
}

}  // namespace
}  // namespace tilecast
