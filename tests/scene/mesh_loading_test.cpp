// Mesh files through assimp: OBJ (+MTL, negative indices, quads), PLY, glTF node transforms,
// instancing, file materials, and rejection of bad vertex data.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_replace.h"
#include "scene_test_util.h"

namespace tilecast::testing {
namespace {

struct Bounds {
  glm::vec3 min{std::numeric_limits<float>::max()};
  glm::vec3 max{-std::numeric_limits<float>::max()};
};

Bounds BoundsOf(const MeshData& mesh) {
  Bounds bounds;
  for (const glm::vec3& p : mesh.positions) {
    bounds.min = glm::min(bounds.min, p);
    bounds.max = glm::max(bounds.max, p);
  }
  return bounds;
}

void ExpectNear(const glm::vec3& actual, const glm::vec3& expected, float tolerance = 1e-5f) {
  EXPECT_NEAR(actual.x, expected.x, tolerance);
  EXPECT_NEAR(actual.y, expected.y, tolerance);
  EXPECT_NEAR(actual.z, expected.z, tolerance);
}

json MeshObject(const std::string& file) { return json{{"type", "mesh"}, {"file", file}}; }

json MeshObject(const std::string& file, const std::string& material) {
  json object = MeshObject(file);
  object["material"] = material;
  return object;
}

std::filesystem::path CornellObj() {
  return SharedScenesDir() / "cornell_box" / "mcguire_cornellbox_original" /
         "CornellBox-Original.obj";
}

// The Cornell box .obj and .mtl copied into `dir`, referenced relatively.
void CopyCornellBox(const TempDir& dir) {
  dir.Copy(CornellObj(), "meshes/CornellBox-Original.obj");
  dir.Copy(CornellObj().parent_path() / "CornellBox-Original.mtl",
           "meshes/CornellBox-Original.mtl");
}

const MaterialDesc* FindMaterial(const SceneDesc& scene, const std::string& name) {
  for (const MaterialDesc& material : scene.materials) {
    if (material.name == name) return &material;
  }
  return nullptr;
}

TEST(MeshLoading, CornellBoxObjWithNegativeIndicesQuadsAndMtlMaterials) {
  SKIP_WITHOUT_SHARED_SCENES();
  TempDir dir;
  CopyCornellBox(dir);
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("meshes/CornellBox-Original.obj")};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->meshes.size(), 1u);
  const MeshData& mesh = *parsed->meshes[0];
  EXPECT_EQ(mesh.name, "meshes/CornellBox-Original.obj");
  EXPECT_EQ(mesh.triangles.size(), 36u);  // 18 quads.
  EXPECT_TRUE(mesh.normals.empty());      // The file has none, and none are made up.
  const Bounds bounds = BoundsOf(mesh);
  ExpectNear(bounds.min, {-1.02f, 0.0f, -1.04f});
  ExpectNear(bounds.max, {1.00f, 1.99f, 0.99f});

  // "white" plus the 8 MTL materials.
  EXPECT_EQ(parsed->materials.size(), 1u + 8u);
  const MaterialDesc* light = FindMaterial(*parsed, "meshes/CornellBox-Original.obj:light");
  ASSERT_NE(light, nullptr);
  EXPECT_EQ(light->emission, Rgb(17, 12, 4));         // Ke
  ExpectNear(light->diffuse, {0.78f, 0.78f, 0.78f});  // Kd
  ExpectNear(light->ambient, {0.78f, 0.78f, 0.78f});  // Ka
  EXPECT_EQ(light->shininess, 10.0f);                 // Ns
  const MaterialDesc* left = FindMaterial(*parsed, "meshes/CornellBox-Original.obj:leftWall");
  ASSERT_NE(left, nullptr);
  ExpectNear(left->diffuse, {0.63f, 0.065f, 0.05f});
  EXPECT_EQ(left->specular, Rgb(0.0f));  // Ks

  ASSERT_EQ(mesh.triangle_materials.size(), 36u);
  const uint32_t light_index = static_cast<uint32_t>(light - parsed->materials.data());
  EXPECT_EQ(std::count(mesh.triangle_materials.begin(), mesh.triangle_materials.end(), light_index),
            2);
  for (const uint32_t material : mesh.triangle_materials) {
    EXPECT_GE(material, 1u);  // Never the scene's own "white".
    EXPECT_LT(material, parsed->materials.size());
  }
  ASSERT_EQ(parsed->mesh_instances.size(), 1u);
  EXPECT_FALSE(parsed->mesh_instances[0].material.has_value());
}

TEST(MeshLoading, InstancingSharesOneMeshData) {
  SKIP_WITHOUT_SHARED_SCENES();
  TempDir dir;
  dir.Copy(SharedScenesDir() / "meshes" / "keenan_crane_spot_cow_6k_tris.obj", "cow.obj");
  json scene = MinimalScene();
  json moved = MeshObject("./cow.obj", "white");
  moved["transform"] = {{"translate", {3, 0, 0}}};
  scene["objects"] = {MeshObject("cow.obj", "white"),
                      moved,
                      {{"type", "group"},
                       {"transform", {{"translate", {0, 0, 3}}}},
                       {"children", {MeshObject("sub/../cow.obj", "white")}}}};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->meshes.size(), 1u);
  ASSERT_EQ(parsed->mesh_instances.size(), 3u);
  for (const MeshInstanceDesc& instance : parsed->mesh_instances) EXPECT_EQ(instance.mesh, 0u);
  EXPECT_EQ(parsed->mesh_instances[1].object_to_world[3], glm::dvec4(3, 0, 0, 1));
  EXPECT_EQ(parsed->mesh_instances[2].object_to_world[3], glm::dvec4(0, 0, 3, 1));
  const MeshData& cow = *parsed->meshes[0];
  EXPECT_EQ(cow.triangles.size(), 5856u);
  EXPECT_TRUE(cow.normals.empty());
  EXPECT_TRUE(cow.triangle_materials.empty());  // Every instance overrides the material.
}

TEST(MeshLoading, FileWithoutMaterialsNeedsOne) {
  SKIP_WITHOUT_SHARED_SCENES();
  json scene = MinimalScene();
  scene["objects"] = {
      MeshObject((SharedScenesDir() / "meshes" / "keenan_crane_spot_cow_6k_tris.obj").string())};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].material: ", "has no materials of its own"));
}

TEST(MeshLoading, FileMaterialsAreImportedOnceWhenSomeInstancesOverride) {
  SKIP_WITHOUT_SHARED_SCENES();
  TempDir dir;
  CopyCornellBox(dir);
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("meshes/CornellBox-Original.obj", "white"),
                      MeshObject("meshes/CornellBox-Original.obj"),
                      MeshObject("meshes/CornellBox-Original.obj")};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->meshes.size(), 1u);
  EXPECT_EQ(parsed->materials.size(), 9u);
  EXPECT_EQ(parsed->meshes[0]->triangle_materials.size(), 36u);
  EXPECT_EQ(parsed->mesh_instances[0].material, std::optional<uint32_t>(0));
  EXPECT_FALSE(parsed->mesh_instances[1].material.has_value());
}

TEST(MeshLoading, SuzanneKeepsItsFileNormals) {
  SKIP_WITHOUT_SHARED_SCENES();
  json scene = MinimalScene();
  scene["objects"] = {MeshObject(
      (SharedScenesDir() / "meshes" / "blender_suzanne_quads_968_tris.obj").string(), "white")};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& suzanne = *parsed->meshes[0];
  EXPECT_EQ(suzanne.triangles.size(), 968u);  // 468 quads + 32 triangles.
  ASSERT_FALSE(suzanne.normals.empty());
  EXPECT_EQ(suzanne.normals.size(), suzanne.positions.size());
  for (const glm::vec3& normal : suzanne.normals) {
    EXPECT_NEAR(glm::length(normal), 1.0f, 1e-3f);
  }
  const Bounds bounds = BoundsOf(suzanne);
  ExpectNear(bounds.min, {-3.86125f, 0.26731f, 3.25233f});
  ExpectNear(bounds.max, {-1.12688f, 2.23606f, 4.95545f});
}

TEST(MeshLoading, GltfNodeTransformsAreApplied) {
  SKIP_WITHOUT_SHARED_SCENES();
  const std::filesystem::path box = SharedScenesDir() / "gltf" / "khronos_Box_embedded.gltf";
  TempDir dir;
  json scene = MinimalScene();
  scene["objects"] = {MeshObject(box.string(), "white")};
  dir.Write("box.json", scene.dump());
  absl::StatusOr<SceneDesc> parsed = LoadSceneFile(dir.path() / "box.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& mesh = *parsed->meshes[0];
  EXPECT_EQ(mesh.triangles.size(), 12u);
  ASSERT_EQ(mesh.normals.size(), mesh.positions.size());
  // The unit cube is symmetric under the root's Z-up -> Y-up rotation.
  Bounds bounds = BoundsOf(mesh);
  ExpectNear(bounds.min, glm::vec3(-0.5f));
  ExpectNear(bounds.max, glm::vec3(0.5f));

  // Give the mesh node a scale of (1, 2, 3) and a translation: the root rotation (y -> -z,
  // z -> y) must then act on the scaled box, so the box ends up 3 tall and 2 deep.
  json gltf = json::parse(std::ifstream(box));
  gltf["nodes"][1]["matrix"] = {1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 3, 0, 10, 0, 0, 1};  // Column-major.
  dir.Write("scaled_box.gltf", gltf.dump());
  scene["objects"] = {MeshObject("scaled_box.gltf", "white")};
  dir.Write("scaled_box.json", scene.dump());
  parsed = LoadSceneFile(dir.path() / "scaled_box.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  bounds = BoundsOf(*parsed->meshes[0]);
  ExpectNear(bounds.min, {9.5f, -1.5f, -1.0f});
  ExpectNear(bounds.max, {10.5f, 1.5f, 1.0f});
  // Normals follow the transform and stay unit length and axis-aligned.
  for (const glm::vec3& normal : parsed->meshes[0]->normals) {
    EXPECT_NEAR(glm::length(normal), 1.0f, 1e-5f);
    EXPECT_NEAR(std::abs(normal.x) + std::abs(normal.y) + std::abs(normal.z), 1.0f, 1e-5f);
  }
  // The glTF's material comes along when the scene gives none.
  scene["objects"] = {MeshObject(box.string())};
  parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->materials.size(), 2u);
  EXPECT_NEAR(parsed->materials[1].diffuse.r, 0.8f, 1e-6f);  // baseColorFactor
}

TEST(MeshLoading, PlyFile) {
  TempDir dir;
  dir.Write("tri.ply",
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("tri.ply", "white")};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->meshes[0]->triangles.size(), 2u);
  EXPECT_EQ(parsed->meshes[0]->positions.size(), 4u);
}

TEST(MeshLoading, NanInfAndHugeObjVerticesAreCounted) {
  TempDir dir;
  dir.Write("bad.obj",
            "v 0 0 0\nv nan 0 0\nv 1 inf 0\nv 0 1 1e19\nv 1 1 0\n"
            "f 1 2 3\nf 1 3 4\nf 1 4 5\n");
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("bad.obj", "white")};
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "mesh \"bad.obj\": 3 vertex coordinates are NaN, Inf or larger than 1e18"));
}

TEST(MeshLoading, ObjIndexOutOfRangeNamesTheMesh) {
  TempDir dir;
  dir.Write("bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("bad_index.obj", "white")};
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "mesh \"bad_index.obj\": "));
}

TEST(MeshLoading, DirectoryInsteadOfAFile) {
  TempDir dir;
  std::filesystem::create_directories(dir.path() / "folder.obj");
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("folder.obj", "white")};
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "objects[0].file: ", "not a regular file"));
}

}  // namespace
}  // namespace tilecast::testing
