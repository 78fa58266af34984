// A mesh placed once is flattened into the top-level BVH (its vertices transformed in double);
// a mesh placed several times is instanced (one BVH in object space, the hit point and normals
// transformed per hit). Both paths must render the same picture for every kind of placement.
#include <gtest/gtest.h>

#include <cstdio>
#include <glm/gtc/matrix_transform.hpp>

#include "tests/numerics/numerics_scenes.h"

namespace tilecast {
namespace {

using numerics::Compare;
using numerics::CubeMesh;
using numerics::IcosphereMesh;
using numerics::ImageDiff;
using testing::AddMaterial;
using testing::AddQuad;
using testing::Build;
using testing::Diffuse;
using testing::RenderWhole;
using testing::Settings;

constexpr int kWidth = 160;
constexpr int kHeight = 120;

glm::dmat4 Rotate(double degrees, const glm::dvec3& axis) {
  return glm::rotate(glm::dmat4(1.0), glm::radians(degrees), glm::normalize(axis));
}
glm::dmat4 Scale(const glm::dvec3& s) { return glm::scale(glm::dmat4(1.0), s); }
glm::dmat4 Translate(const glm::dvec3& t) { return glm::translate(glm::dmat4(1.0), t); }

enum class Layout {
  kFlattened,  // Each mesh placed once: top-level meshes.
  kInstanced,  // Each mesh placed twice, the second copy behind the camera: instances.
  kWithoutMeshes,
};

// A floor, a smooth-shaded icosphere (vertex normals) and a flat-shaded cube (geometric
// normals), both placed by `placement`, lit by a point light (shading depends on the hit
// point) and a directional light (it depends on the normal), both casting shadows.
SceneDesc PlacementScene(const glm::dmat4& placement, Layout layout) {
  SceneDesc desc;
  desc.camera.eye = {0.4, 1.8, 5.5};
  desc.camera.look_at = {0.0, 0.1, 0.0};
  desc.camera.vfov_deg = 42;
  desc.background = Rgb(0.1f, 0.15f, 0.2f);
  desc.ambient = Rgb(0.04f);
  MaterialDesc floor_material = Diffuse(Rgb(0.7f));
  floor_material.ambient = Rgb(1.0f);
  const uint32_t floor = AddMaterial(desc, floor_material);
  MaterialDesc shiny = Diffuse(Rgb(0.8f, 0.5f, 0.3f));
  shiny.specular = Rgb(0.4f);
  shiny.shininess = 24.0f;
  const uint32_t mesh_material = AddMaterial(desc, shiny);
  AddQuad(desc, {-6, -1.3, 6}, {12, 0, 0}, {0, 0, -12}, floor);  // y = -1.3, facing +y.

  if (layout != Layout::kWithoutMeshes) {
    auto sphere = IcosphereMesh(2);
    sphere->normals = sphere->positions;  // Unit sphere: the position is the normal.
    sphere->triangle_materials.assign(sphere->triangles.size(), mesh_material);
    auto cube = CubeMesh("cube");
    cube->triangle_materials.assign(cube->triangles.size(), mesh_material);
    const std::pair<std::shared_ptr<MeshData>, glm::dmat4> meshes[] = {
        {sphere, Translate({-0.8, 0.1, 0.0}) * Scale(glm::dvec3(0.7))},
        {cube, Translate({0.2, -0.5, -0.4})}};
    for (const auto& [mesh, local] : meshes) {
      desc.meshes.push_back(mesh);
      MeshInstanceDesc instance;
      instance.mesh = uint32_t(desc.meshes.size() - 1);
      instance.object_to_world = placement * local;
      desc.mesh_instances.push_back(instance);
      if (layout == Layout::kInstanced) {
        // Far behind the camera (which looks down -z from z = 5.5), out of every camera and
        // shadow ray's way, so the picture is the same as with one placement.
        instance.object_to_world = Translate({0, 0, 1e3}) * instance.object_to_world;
        desc.mesh_instances.push_back(instance);
      }
    }
  }

  LightDesc lamp;
  lamp.position = {3, 6, 4};
  lamp.intensity = 45.0f;
  desc.lights.push_back(lamp);
  LightDesc sun;
  sun.type = LightType::kDirectional;
  sun.direction = {-0.3, -1.0, -0.5};
  sun.intensity = 0.6f;
  desc.lights.push_back(sun);
  return desc;
}

struct PlacementCase {
  const char* name;
  glm::dmat4 placement;
};

// Group transforms compose parent * child, as the scene loader does for nested groups.
std::vector<PlacementCase> PlacementCases() {
  const glm::dmat4 outer_group =
      Translate({0.2, 0.0, 0.1}) * Rotate(30, {0, 1, 0}) * Scale(glm::dvec3(1.2));
  const glm::dmat4 middle_group = Rotate(-20, {1, 0, 0}) * Scale({1.0, 0.75, 1.25});
  const glm::dmat4 inner_group = Translate({0.0, 0.1, 0.0}) * Rotate(15, {0, 0, 1});
  return {
      {"Rotation", Translate({0.1, 0.2, -0.3}) * Rotate(40, {1, 2, 0.5})},
      // Rotations on both sides: a non-uniform scale alone is its own inverse transpose.
      {"NonUniformScale",
       Rotate(25, {0, 1, 0.3}) * Scale({1.6, 0.6, 1.1}) * Rotate(-35, {1, 0, 0})},
      {"Mirror", Rotate(-30, {0.2, 1, 0}) * Scale({-1.0, 1.2, 0.8}) * Rotate(20, {0, 0, 1})},
      {"NestedGroups", outer_group * middle_group * inner_group},
  };
}

void PrintTo(const PlacementCase& c, std::ostream* out) { *out << c.name; }

class InstancingTest : public ::testing::TestWithParam<PlacementCase> {};

TEST_P(InstancingTest, InstancedMeshRendersLikeTheSameMeshPlacedOnce) {
  const glm::dmat4& placement = GetParam().placement;
  const auto flattened = Build(PlacementScene(placement, Layout::kFlattened));
  const auto instanced = Build(PlacementScene(placement, Layout::kInstanced));
  // The two scenes really take the two code paths.
  EXPECT_EQ(flattened->top_mesh_count(), 3u);
  EXPECT_EQ(flattened->instance_count(), 0u);
  EXPECT_EQ(instanced->top_mesh_count(), 1u);  // The floor.
  EXPECT_EQ(instanced->instance_count(), 4u);

  const RenderSettings settings = Settings(kWidth, kHeight, /*spp=*/1, /*max_depth=*/0);
  const Image once = RenderWhole(*flattened, settings);
  const Image twice = RenderWhole(*instanced, settings);

  // The meshes cover a good part of the picture (so a wrong placement cannot hide).
  const Image without =
      RenderWhole(*Build(PlacementScene(placement, Layout::kWithoutMeshes)), settings);
  const ImageDiff mesh_coverage = Compare(once, without, 0.02);
  EXPECT_GT(mesh_coverage.fraction_over(), 0.10);

  // Float budget. The two paths round differently: flattened vertices are transformed in
  // double and intersected in render space; an instance is intersected in object space with a
  // ray Embree transforms in float, and its hit point and normals are transformed per hit. The
  // hit points agree to a few float ulps, which moves shading by ~1e-5 (measured max 1.2e-5,
  // RMSE 1.4e-7): the tolerance is 8x that. Only a pixel whose centre ray passes within that
  // rounding of a silhouette or shadow edge may flip (measured: none); 0.1 % allows a thin line
  // of them on another Embree build. A wrong hit point, a transposed placement, normals
  // transformed by the inverse instead of the inverse transpose, or vertex normals reweighted
  // under a non-uniform scale each change whole surfaces: 3 % to 13 % of the pixels.
  constexpr double kShadingTolerance = 1e-4;
  constexpr double kMaxFlippedFraction = 0.001;  // 19 of 19200 pixels.
  const ImageDiff d = Compare(twice, once, kShadingTolerance);
  std::printf("%s: max abs %.3g, rmse %.3g, %lld pixels over %.0e (%.3f %%)\n", GetParam().name,
              d.max_abs, d.rmse, (long long)d.pixels_over, kShadingTolerance,
              100.0 * d.fraction_over());
  EXPECT_LE(d.fraction_over(), kMaxFlippedFraction)
      << d.pixels_over << " pixels differ by more than " << kShadingTolerance << " (max "
      << d.max_abs << ")";
}

INSTANTIATE_TEST_SUITE_P(Placements, InstancingTest, ::testing::ValuesIn(PlacementCases()),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

}  // namespace
}  // namespace tilecast
