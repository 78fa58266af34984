// What a valid scene turns into: every field mapped, defaults, and transforms of groups applied
// to spheres and mesh instances.
#include <gtest/gtest.h>

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

#include "scene_test_util.h"

namespace tilecast::testing {
namespace {

void ExpectNear(const glm::dvec3& actual, const glm::dvec3& expected, double tolerance = 1e-9) {
  EXPECT_NEAR(actual.x, expected.x, tolerance);
  EXPECT_NEAR(actual.y, expected.y, tolerance);
  EXPECT_NEAR(actual.z, expected.z, tolerance);
}

void ExpectNear(const glm::dmat4& actual, const glm::dmat4& expected, double tolerance = 1e-9) {
  for (int column = 0; column < 4; ++column) {
    for (int row = 0; row < 4; ++row) {
      EXPECT_NEAR(actual[column][row], expected[column][row], tolerance)
          << "column " << column << " row " << row;
    }
  }
}

json InlineQuad() {
  return json{{"type", "mesh"},
              {"positions", {{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}}},
              {"triangles", {{0, 2, 1}, {0, 3, 2}}},
              {"material", "white"}};
}

TEST(SceneParsing, EveryTopLevelFieldIsMapped) {
  const json scene = {
      {"$schema", "../docs/scene.schema.json"},
      {"camera", {{"eye", {1, 2, 3}}, {"look_at", {0, 1, 0}}, {"up", {0, 0, 1}}, {"vfov_deg", 60}}},
      {"image", {{"width", 320}, {"height", 200}}},
      {"render", {{"spp", 16}, {"max_depth", 3}}},
      {"background", {0.1, 0.2, 0.3}},
      {"ambient", 0.05},
      {"accel", {{"build_quality", "high"}, {"robust", true}, {"compact", true}}},
      {"materials",
       {{"glass",
         {{"ambient", 0.1},
          {"diffuse", {0.1, 0.2, 0.3}},
          {"specular", 1},
          {"shininess", 100},
          {"reflectivity", 0.1},
          {"transparency", {0.9, 0.8, 0.7}},
          {"ior", 1.5},
          {"emission", {2, 3, 4}}}},
        {"white", json::object()}}},
  };
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ExpectNear(parsed->camera.eye, {1, 2, 3});
  ExpectNear(parsed->camera.look_at, {0, 1, 0});
  ExpectNear(parsed->camera.up, {0, 0, 1});
  EXPECT_EQ(parsed->camera.vfov_deg, 60);
  EXPECT_EQ(parsed->defaults.width, 320);
  EXPECT_EQ(parsed->defaults.height, 200);
  EXPECT_EQ(parsed->defaults.spp, 16);
  EXPECT_EQ(parsed->defaults.max_depth, 3);
  EXPECT_EQ(parsed->background, Rgb(0.1f, 0.2f, 0.3f));
  EXPECT_EQ(parsed->ambient, Rgb(0.05f));
  EXPECT_EQ(parsed->accel.build_quality, BuildQuality::kHigh);
  EXPECT_TRUE(parsed->accel.robust);
  EXPECT_TRUE(parsed->accel.compact);

  ASSERT_EQ(parsed->materials.size(), 2u);
  const MaterialDesc& glass = parsed->materials[0];  // Materials come in name order.
  EXPECT_EQ(glass.name, "glass");
  EXPECT_EQ(glass.ambient, Rgb(0.1f));
  EXPECT_EQ(glass.diffuse, Rgb(0.1f, 0.2f, 0.3f));
  EXPECT_EQ(glass.specular, Rgb(1.0f));
  EXPECT_EQ(glass.shininess, 100.0f);
  EXPECT_EQ(glass.reflectivity, Rgb(0.1f));
  EXPECT_EQ(glass.transparency, Rgb(0.9f, 0.8f, 0.7f));
  EXPECT_EQ(glass.ior, 1.5f);
  EXPECT_EQ(glass.emission, Rgb(2, 3, 4));
  const MaterialDesc defaults;
  const MaterialDesc& white = parsed->materials[1];
  EXPECT_EQ(white.name, "white");
  EXPECT_EQ(white.diffuse, defaults.diffuse);
  EXPECT_EQ(white.shininess, defaults.shininess);
  EXPECT_EQ(white.ior, defaults.ior);
}

TEST(SceneParsing, DefaultsApplyWhenFieldsAreAbsent) {
  const absl::StatusOr<SceneDesc> parsed = Parse(MinimalScene());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const SceneDesc defaults;
  EXPECT_EQ(parsed->camera.vfov_deg, defaults.camera.vfov_deg);
  ExpectNear(parsed->camera.up, defaults.camera.up);
  EXPECT_EQ(parsed->defaults.width, defaults.defaults.width);
  EXPECT_EQ(parsed->defaults.height, defaults.defaults.height);
  EXPECT_EQ(parsed->defaults.spp, defaults.defaults.spp);
  EXPECT_EQ(parsed->defaults.max_depth, defaults.defaults.max_depth);
  EXPECT_EQ(parsed->background, defaults.background);
  EXPECT_EQ(parsed->accel.build_quality, BuildQuality::kMedium);
  EXPECT_FALSE(parsed->accel.robust);
  EXPECT_TRUE(parsed->lights.empty());
  EXPECT_TRUE(parsed->spheres.empty());
  EXPECT_TRUE(parsed->meshes.empty());
}

TEST(SceneParsing, RenderFilterLongAndShortForms) {
  json scene = MinimalScene();
  scene["render"] = {{"filter", {{"type", "gaussian"}, {"radius", 1.5}, {"sigma", 0.25}}}};
  absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->defaults.filter.type, PixelFilterType::kGaussian);
  EXPECT_EQ(parsed->defaults.filter.radius, 1.5);
  EXPECT_EQ(parsed->defaults.filter.sigma, 0.25);
  // Mitchell with B = 0 (Catmull-Rom): 0 is a value, not "absent".
  scene["render"] = {{"filter", {{"type", "mitchell"}, {"b", 0}, {"c", 0.5}}}};
  parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->defaults.filter.type, PixelFilterType::kMitchell);
  EXPECT_EQ(parsed->defaults.filter.radius, 0.0);  // The type's default, 2.
  EXPECT_EQ(parsed->defaults.filter.b, 0.0);
  EXPECT_EQ(parsed->defaults.filter.c, 0.5);
  // The short form is the type with its defaults.
  for (PixelFilterType type :
       {PixelFilterType::kBox, PixelFilterType::kTent, PixelFilterType::kGaussian,
        PixelFilterType::kMitchell, PixelFilterType::kLanczos}) {
    scene["render"] = {{"spp", 2}, {"filter", std::string(PixelFilterName(type))}};
    parsed = Parse(scene);
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    PixelFilter expected;
    expected.type = type;
    EXPECT_EQ(parsed->defaults.filter, expected) << PixelFilterName(type);
    EXPECT_EQ(parsed->defaults.spp, 2);
  }
  // Absent: the one-pixel box.
  parsed = Parse(MinimalScene());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->defaults.filter, PixelFilter{});
}

TEST(SceneParsing, LightsOfEveryType) {
  json scene = MinimalScene();
  scene["lights"] = {
      {{"type", "point"}, {"position", {1, 2, 3}}, {"color", {1, 0.5, 0.25}}, {"intensity", 10}},
      {{"type", "directional"}, {"direction", {0, -2, 0}}, {"casts_shadows", false}},
      {{"type", "spot"},
       {"position", {0, 4, 0}},
       {"direction", {0, 0, -3}},
       {"inner_angle_deg", 15},
       {"outer_angle_deg", 25}},
      {{"type", "area"},
       {"name", "ceiling"},
       {"corner", {-1, 3, -1}},
       {"edge_u", {2, 0, 0}},
       {"edge_v", {0, 0, 2}},
       {"samples", 9}},
  };
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->lights.size(), 4u);
  const LightDesc& point = parsed->lights[0];
  EXPECT_EQ(point.type, LightType::kPoint);
  ExpectNear(point.position, {1, 2, 3});
  EXPECT_EQ(point.color, Rgb(1, 0.5f, 0.25f));
  EXPECT_EQ(point.intensity, 10.0f);
  EXPECT_TRUE(point.casts_shadows);
  const LightDesc& directional = parsed->lights[1];
  EXPECT_EQ(directional.type, LightType::kDirectional);
  ExpectNear(directional.direction, {0, -1, 0});  // Normalised.
  EXPECT_FALSE(directional.casts_shadows);
  const LightDesc& spot = parsed->lights[2];
  EXPECT_EQ(spot.type, LightType::kSpot);
  ExpectNear(spot.direction, {0, 0, -1});
  EXPECT_EQ(spot.inner_angle_deg, 15);
  EXPECT_EQ(spot.outer_angle_deg, 25);
  const LightDesc& area = parsed->lights[3];
  EXPECT_EQ(area.type, LightType::kArea);
  ExpectNear(area.position, {-1, 3, -1});
  ExpectNear(area.edge_u, {2, 0, 0});  // Edges keep their length: they give the size.
  ExpectNear(area.edge_v, {0, 0, 2});
  EXPECT_EQ(area.samples, 9);
}

TEST(SceneParsing, SpheresUnderNestedGroups) {
  json scene = MinimalScene();
  json inner_group = {{"type", "group"},
                      {"transform", {{"rotate", {{"axis", {0, 0, 1}}, {"degrees", 90}}}}},
                      {"children", {Sphere({1, 0, 0}, 0.5)}}};
  scene["objects"] = {
      Sphere({0, 0, 0}, 1.0),
      {{"type", "group"},
       {"transform", {{"translate", {10, 0, 0}}, {"scale", 2}}},
       {"children", {Sphere({1, 0, 0}, 0.5), inner_group}}},
  };
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->spheres.size(), 3u);
  ExpectNear(parsed->spheres[0].center, {0, 0, 0});
  EXPECT_DOUBLE_EQ(parsed->spheres[0].radius, 1.0);
  // Parent * child: scaled by 2 about the origin, then moved by 10 in x.
  ExpectNear(parsed->spheres[1].center, {12, 0, 0});
  EXPECT_NEAR(parsed->spheres[1].radius, 1.0, 1e-12);
  // The inner rotation acts first: (1, 0, 0) -> (0, 1, 0) -> scaled (0, 2, 0) -> (10, 2, 0).
  ExpectNear(parsed->spheres[2].center, {10, 2, 0});
  EXPECT_NEAR(parsed->spheres[2].radius, 1.0, 1e-12);
  EXPECT_EQ(parsed->spheres[2].material, 0u);
}

TEST(SceneParsing, SphereOwnTransformAndMirroring) {
  json scene = MinimalScene();
  json sphere = Sphere({1, 1, 1}, 2.0);
  sphere["transform"] = {{"scale", -0.5}};  // A uniform mirror keeps a sphere a sphere.
  scene["objects"] = {sphere};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ExpectNear(parsed->spheres[0].center, {-0.5, -0.5, -0.5});
  EXPECT_NEAR(parsed->spheres[0].radius, 1.0, 1e-12);
}

TEST(SceneParsing, TransformIsTranslateRotateScaleWhateverTheKeyOrder) {
  json scene = MinimalScene();
  json quad = InlineQuad();
  // Written S, R, T; applied as T * R * S.
  quad["transform"] = {{"scale", {1, 2, 3}},
                       {"rotate", {{"axis", {0, 1, 0}}, {"degrees", 90}}},
                       {"translate", {5, 6, 7}}};
  scene["objects"] = {quad};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->mesh_instances.size(), 1u);
  const glm::dmat4 expected =
      glm::translate(glm::dmat4(1.0), glm::dvec3(5, 6, 7)) *
      glm::rotate(glm::dmat4(1.0), glm::radians(90.0), glm::dvec3(0, 1, 0)) *
      glm::scale(glm::dmat4(1.0), glm::dvec3(1, 2, 3));
  ExpectNear(parsed->mesh_instances[0].object_to_world, expected);
}

TEST(SceneParsing, MatrixIsRowMajor) {
  json scene = MinimalScene();
  json quad = InlineQuad();
  quad["transform"] = {{"matrix", {2, 0, 0, 1, 0, 2, 0, 2, 0, 0, 2, 3, 0, 0, 0, 1}}};
  scene["objects"] = {quad};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const glm::dmat4& m = parsed->mesh_instances[0].object_to_world;
  ExpectNear(glm::dvec3(m * glm::dvec4(1, 1, 1, 1)), {3, 4, 5});
}

TEST(SceneParsing, MeshInstancesUnderGroups) {
  json scene = MinimalScene();
  json quad = InlineQuad();
  quad["transform"] = {{"translate", {0, 1, 0}}};
  scene["objects"] = {
      {{"type", "group"},
       {"transform", {{"scale", {2, 1, 1}}}},
       {"children",
        {{{"type", "group"}, {"transform", {{"translate", {3, 0, 0}}}}, {"children", {quad}}}}}}};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->mesh_instances.size(), 1u);
  const glm::dmat4& m = parsed->mesh_instances[0].object_to_world;
  // Non-uniform scale is fine for meshes. (1, 0, 0) -> +(0, 1, 0) -> +(3, 0, 0) -> x * 2.
  ExpectNear(glm::dvec3(m * glm::dvec4(1, 0, 0, 1)), {8, 1, 0});
  ASSERT_TRUE(parsed->mesh_instances[0].material.has_value());
  EXPECT_EQ(*parsed->mesh_instances[0].material, 0u);
  ASSERT_EQ(parsed->meshes.size(), 1u);
  EXPECT_EQ(parsed->meshes[0]->name, "objects[0].children[0].children[0]");
  EXPECT_EQ(parsed->meshes[0]->triangles.size(), 2u);
  EXPECT_TRUE(parsed->meshes[0]->normals.empty());
}

TEST(SceneParsing, InlineMeshNormalsAreNormalised) {
  json scene = MinimalScene();
  json quad = InlineQuad();
  quad["normals"] = {{0, 2, 0}, {0, 1, 0}, {0, 1, 0}, {0, 0.5, 0}};
  scene["objects"] = {quad};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->meshes[0]->normals.size(), 4u);
  for (const glm::vec3& normal : parsed->meshes[0]->normals) {
    EXPECT_EQ(normal, glm::vec3(0, 1, 0));
  }
}

TEST(SceneParsing, ZeroAreaTrianglesAreAllowed) {
  json scene = MinimalScene();
  scene["objects"] = {{{"type", "mesh"},
                       {"positions", {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}},
                       {"triangles", {{0, 1, 2}, {0, 0, 1}}},
                       {"material", "white"}}};
  EXPECT_TRUE(Parse(scene).ok());
}

// A client that has every setting but the filter reads only the scene's defaults: a mesh the
// scene names is not imported (here it does not even exist), and a bad "render" value is still
// refused, naming it.
TEST(SceneParsing, LoadSceneDefaultsReadsImageAndRenderOnly) {
  TempDir dir;
  json scene = MinimalScene();
  scene["image"] = {{"width", 32}, {"height", 24}};
  scene["render"] = {{"spp", 3}, {"filter", "gaussian"}};
  scene["objects"] = {json{{"type", "mesh"}, {"file", "missing.obj"}, {"material", "white"}}};
  const std::filesystem::path path = dir.Write("scene.json", scene.dump());
  const absl::StatusOr<RenderDefaults> defaults = LoadSceneDefaults(path);
  ASSERT_TRUE(defaults.ok()) << defaults.status();
  EXPECT_EQ(defaults->width, 32);
  EXPECT_EQ(defaults->spp, 3);
  EXPECT_EQ(defaults->filter.type, PixelFilterType::kGaussian);
  EXPECT_FALSE(LoadSceneFile(path).ok());  // The full load does import, and fails.

  scene["render"] = {{"filter", "sinc"}};
  EXPECT_TRUE(HasError(LoadSceneDefaults(dir.Write("bad.json", scene.dump())).status(),
                       absl::StatusCode::kInvalidArgument, "render.filter"));
}

}  // namespace
}  // namespace tilecast::testing
