// Degenerate geometry renders finitely; invalid values are rejected with a message that names
// the offending object, before anything reaches Embree (which drops NaN/Inf/huge primitives
// silently) or a pixel.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "tests/numerics/numerics_scenes.h"
#include "worker/core/ray_caster.h"
#include "worker/core/sampling.h"

namespace tilecast::numerics {
namespace {

using ::testing::HasSubstr;

// Zero-area (repeated index, collinear), sliver (aspect 1e7) and needle triangles in front of
// a backdrop. Rays aimed at their centroids and vertices give unit, finite normals and finite
// colours; the frame is finite and differs from the backdrop-only frame in at most the pixels
// the slivers can cover.
TEST(DegenerateGeometry, ZeroAreaCollinearAndSliverTrianglesStayFinite) {
  for (bool robust : {false, true}) {
    const auto make = [&](bool with_degenerates) {
      SceneDesc desc;
      desc.accel.robust = robust;
      const uint32_t m = AddMaterial(desc, Diffuse(Rgb(0.6f)));
      MaterialDesc mirror = Diffuse(Rgb(0.2f));
      mirror.reflectivity = Rgb(0.5f);
      const uint32_t mirror_id = AddMaterial(desc, mirror);
      AddQuad(desc, {-3, -3, -2}, {6, 0, 0}, {0, 6, 0}, m);
      if (with_degenerates) {
        auto mesh = std::make_shared<MeshData>();
        mesh->name = "degenerates";
        mesh->positions = {
            {0, 0, 0},   {1, 0, 0},      {0.5f, 0, 0},           // collinear
            {0, 1, 0},                                           // repeated index uses it
            {-1, -1, 0}, {1, -1, 1e-7f}, {0, -1, 0},             // sliver, aspect ~1e7
            {-1, 1, 0},  {-1, 1, 1e-7f}, {-1, 1 + 1e-7f, 1.0f},  // needle
        };
        mesh->triangles = {{0, 1, 2}, {3, 3, 1}, {0, 0, 0}, {4, 5, 6}, {7, 8, 9}, {4, 6, 5}};
        AddMesh(desc, mesh, Placement({0, 0, 0}, 1.0), mirror_id);
      }
      desc.camera.eye = {0.1, 0.2, 4};
      desc.camera.look_at = {0, 0, 0};
      LightDesc light;
      light.position = {1, 2, 3};
      light.intensity = 20.0f;
      desc.lights.push_back(light);
      return desc;
    };
    const SceneDesc with = make(true);
    auto scene = Build(with);
    const RenderSettings settings = Settings(64, 64, 1, 3);
    const Image image = RenderWhole(*scene, settings);
    ASSERT_EQ(NonFiniteValues(image), 0);
    const ImageDiff d = Compare(image, Render(make(false), settings));
    EXPECT_LE(d.pixels_over, 64) << "robust " << robust;  // The sliver row and needle only.

    RenderStats stats;
    const RayCaster caster(*scene, settings, &stats);
    const MeshData& mesh = *with.meshes[1];
    int hits = 0;
    for (const auto& tri : mesh.triangles) {
      const glm::vec3 a = mesh.positions[tri[0]], b = mesh.positions[tri[1]],
                      c = mesh.positions[tri[2]];
      for (const glm::vec3& target : {(a + b + c) / 3.0f, a, b, c, 0.5f * (a + b)}) {
        // Render space is camera-relative: the eye is the origin. A NaN direction would trip
        // Embree's own assertion (Debian builds it with asserts on), so none may be traced.
        Ray ray;
        ray.dir = glm::normalize(glm::vec3(glm::dvec3(target) - scene->world_origin()));
        SurfacePoint sp;
        if (caster.FindIntersection(ray, false, &sp)) {
          ++hits;
          ASSERT_TRUE(AllFinite(sp.position) && AllFinite(sp.geometric_normal) &&
                      AllFinite(sp.shading_normal));
          EXPECT_NEAR(glm::length(sp.geometric_normal), 1.0f, 1e-5f);
          EXPECT_NEAR(glm::length(sp.shading_normal), 1.0f, 1e-5f);
        }
        SampleStream random(1, 2, 3, 4);
        ASSERT_TRUE(AllFinite(caster.GetColor(ray, 0, false, random)));
      }
    }
    EXPECT_GT(hits, 0);  // At least the backdrop or a sliver; every hit was checked.
  }
}

SceneDesc OneMeshScene(std::vector<glm::vec3> positions, const std::string& name,
                       const glm::dmat4& placement = glm::dmat4(1.0)) {
  SceneDesc desc;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1.0f)));
  auto mesh = std::make_shared<MeshData>();
  mesh->name = name;
  mesh->positions = std::move(positions);
  for (uint32_t i = 0; i + 2 < mesh->positions.size(); i += 3)
    mesh->triangles.push_back({i, i + 1, i + 2});
  AddMesh(desc, mesh, placement, m);
  return desc;
}

TEST(InvalidInput, NanInfAndHugeVerticesRejectedNamingMeshAndCount) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const SceneDesc desc = OneMeshScene(
      {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {nan, 0, 0}, {0, inf, -inf}, {2e18f, 0, 0}}, "bad.obj");
  const auto scene = BuildRenderScene(desc);
  ASSERT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(scene.status().message()), HasSubstr("bad.obj"));
  EXPECT_THAT(std::string(scene.status().message()), HasSubstr("4 vertex coordinates"));
}

// Finite object-space vertices that a placement pushes to NaN, Inf or beyond Embree's 1.844e18
// limit would be dropped silently by Embree's commit: they must be rejected the same way.
TEST(InvalidInput, PlacementsThatOverflowRejectedNamingMeshAndCount) {
  const std::vector<glm::vec3> tri = {{0, 0, 0}, {1e17f, 0, 0}, {0, 1, 0}};
  const auto huge = BuildRenderScene(OneMeshScene(tri, "far.obj", Placement({0, 0, 0}, 100.0)));
  ASSERT_EQ(huge.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(huge.status().message()), HasSubstr("far.obj"));
  EXPECT_THAT(std::string(huge.status().message()), HasSubstr("1 vertex coordinates"));

  glm::dmat4 nan_placement(1.0);
  nan_placement[3][1] = std::numeric_limits<double>::quiet_NaN();
  const auto nan = BuildRenderScene(OneMeshScene(tri, "nan_transform.obj", nan_placement));
  ASSERT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(nan.status().message()), HasSubstr("nan_transform.obj"));
}

TEST(InvalidInput, HugeSpheresRejected) {
  SceneDesc desc;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1.0f)));
  desc.spheres.push_back({{0, 0, -5}, 1.0, m});
  desc.spheres.push_back({{0, 0, -5}, 1e30, m});
  const auto scene = BuildRenderScene(desc);
  ASSERT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(scene.status().message()), HasSubstr("spheres[1]"));
}

TEST(InvalidInput, InvalidCameraValuesRejected) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const auto rejected = [](const std::function<void(CameraDesc&)>& edit) {
    SceneDesc desc = ReferenceScene(1.0, {0, 0, 0});
    edit(desc.camera);
    return BuildRenderScene(desc).status();
  };
  const std::vector<std::pair<std::string, std::function<void(CameraDesc&)>>> cases = {
      {"NaN eye", [&](CameraDesc& c) { c.eye.x = nan; }},
      {"Inf look_at", [&](CameraDesc& c) { c.look_at.z = -inf; }},
      {"NaN up", [&](CameraDesc& c) { c.up.y = nan; }},
      {"zero view direction", [](CameraDesc& c) { c.look_at = c.eye; }},
      {"zero up", [](CameraDesc& c) { c.up = glm::dvec3(0.0); }},
      {"up parallel to view", [](CameraDesc& c) { c.up = c.look_at - c.eye; }},
      {"fov 0", [](CameraDesc& c) { c.vfov_deg = 0.0; }},
      {"fov 180", [](CameraDesc& c) { c.vfov_deg = 180.0; }},
      {"fov negative", [](CameraDesc& c) { c.vfov_deg = -30.0; }},
      {"fov NaN", [&](CameraDesc& c) { c.vfov_deg = nan; }},
  };
  for (const auto& [name, edit] : cases) {
    const absl::Status status = rejected(edit);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(std::string(status.message()), HasSubstr("camera")) << name;
  }
  EXPECT_TRUE(rejected([](CameraDesc&) {}).ok());
}

// Non-finite light and material values would reach pixels as NaN/Inf: rejected, naming them.
TEST(InvalidInput, NonFiniteLightsAndMaterialsRejected) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const auto status_of = [](const std::function<void(SceneDesc&)>& edit) {
    SceneDesc desc = ReferenceScene(1.0, {0, 0, 0});
    edit(desc);
    return BuildRenderScene(desc).status();
  };
  const std::vector<std::tuple<std::string, std::string, std::function<void(SceneDesc&)>>> cases = {
      {"NaN intensity", "lights[0]", [&](SceneDesc& d) { d.lights[0].intensity = nan; }},
      {"Inf colour", "lights[0]",
       [](SceneDesc& d) { d.lights[0].color.g = std::numeric_limits<float>::infinity(); }},
      {"NaN position", "lights[0]",
       [](SceneDesc& d) { d.lights[0].position.x = std::numeric_limits<double>::quiet_NaN(); }},
      {"zero direction", "lights[1]",
       [](SceneDesc& d) {
         LightDesc l;
         l.type = LightType::kDirectional;
         l.direction = glm::dvec3(0.0);
         d.lights.push_back(l);
       }},
      {"parallel area edges", "lights[1]",
       [](SceneDesc& d) {
         LightDesc l;
         l.type = LightType::kArea;
         l.edge_u = {1, 0, 0};
         l.edge_v = {2, 0, 0};
         d.lights.push_back(l);
       }},
      {"NaN diffuse", "materials[0]", [&](SceneDesc& d) { d.materials[0].diffuse.r = nan; }},
      {"NaN ior", "materials[2]", [&](SceneDesc& d) { d.materials[2].ior = nan; }},
      {"NaN background", "background", [&](SceneDesc& d) { d.background.b = nan; }},
  };
  for (const auto& [name, field, edit] : cases) {
    const absl::Status status = status_of(edit);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(std::string(status.message()), HasSubstr(field)) << name << ": " << status;
  }
}

TEST(InvalidInput, InvalidRenderSettingsRejected) {
  auto scene = Build(ReferenceScene(1.0, {0, 0, 0}));
  for (const auto& [w, h, spp] : std::vector<std::tuple<int, int, int>>{
           {0, 10, 1}, {10, 0, 1}, {-1, 10, 1}, {10, 10, 0}, {70000, 1, 1}}) {
    Image image(std::max(w, 1), std::max(h, 1));
    const absl::Status status =
        RenderTile(*scene, Settings(w, h, spp), {0, 0, std::max(w, 1), std::max(h, 1)}, nullptr,
                   image.rgba, nullptr);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << w << "x" << h << " spp " << spp;
  }
}

}  // namespace
}  // namespace tilecast::numerics
