// Mesh files through assimp: OBJ (+MTL, negative indices, quads), PLY, glTF node transforms,
// instancing, file materials, and rejection of bad vertex data.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <vector>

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

// The public-domain meshes shipped in scenes/meshes (scenes/LICENSES.md) and the test
// fixtures in tests/scene/fixtures (PROVENANCE.md there): no test depends on ../shared.
std::filesystem::path CornellObj() {
  return SourceDir() / "scenes" / "meshes" / "CornellBox-Original.obj";
}
std::filesystem::path SpotCowObj() {
  return SourceDir() / "scenes" / "meshes" / "keenan_crane_spot_cow_6k_tris.obj";
}
std::filesystem::path KhronosBoxGltf() {
  return SourceDir() / "tests" / "scene" / "fixtures" / "khronos_Box_embedded.gltf";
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
  // The file has none, so they are generated. The box's edges are 90 degrees, sharper than the
  // default crease angle, so each corner keeps its face's normal, up to the half degree by which
  // the two triangles of the file's slightly warped quads differ.
  ASSERT_EQ(mesh.normals.size(), mesh.positions.size());
  for (const auto& tri : mesh.triangles) {
    const glm::dvec3 p0(mesh.positions[tri[0]]), p1(mesh.positions[tri[1]]),
        p2(mesh.positions[tri[2]]);
    const glm::dvec3 face = glm::normalize(glm::cross(p1 - p0, p2 - p0));
    for (const uint32_t corner : tri) {
      EXPECT_GT(glm::dot(glm::dvec3(mesh.normals[corner]), face), std::cos(0.01));  // 0.57 deg
    }
  }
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
  TempDir dir;
  dir.Copy(SpotCowObj(), "cow.obj");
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
  EXPECT_EQ(cow.normals.size(), cow.positions.size());  // Generated: the file has none.
  EXPECT_TRUE(cow.triangle_materials.empty());          // Every instance overrides the material.
}

TEST(MeshLoading, FileWithoutMaterialsNeedsOne) {
  json scene = MinimalScene();
  scene["objects"] = {MeshObject(SpotCowObj().filename().string())};
  EXPECT_TRUE(HasError(Parse(scene, SpotCowObj().parent_path()).status(),
                       absl::StatusCode::kInvalidArgument, "objects[0].material: ",
                       "has no materials of its own"));
}

TEST(MeshLoading, FileMaterialsAreImportedOnceWhenSomeInstancesOverride) {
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

// What Suzanne (no stated licence, so not in the repository) exercised: quads mixed with
// triangles, `f v//vn` faces whose normal indices differ from their vertex indices, and a
// model off the origin. The OBJ is written here: a 3x2 grid of planar quads on a curved roof
// (y = 1 + 0.25 i^2) plus two triangles closing one gable, every face with its own file normal,
// tilted away from the geometric one so that a made-up normal cannot pass for it.
TEST(MeshLoading, QuadObjKeepsItsFileNormals) {
  const glm::dvec3 kOffset(10.0, 2.0, -5.0);
  const glm::dvec3 kTilt(0.3, 0.0, 0.2);
  std::vector<glm::dvec3> v;
  for (int j = 0; j <= 2; ++j) {
    for (int i = 0; i <= 3; ++i) v.push_back(kOffset + glm::dvec3(i, 1.0 + 0.25 * i * i, j));
  }
  v.push_back(kOffset + glm::dvec3(-1.0, 1.0, 0.5));  // Gable apex, at i = 0 in front.
  const auto index = [](int i, int j) { return j * 4 + i; };
  std::vector<std::vector<int>> faces;
  for (int j = 0; j < 2; ++j) {
    for (int i = 0; i < 3; ++i) {
      faces.push_back({index(i, j), index(i, j + 1), index(i + 1, j + 1), index(i + 1, j)});
    }
  }
  faces.push_back({index(0, 0), 12, index(0, 1)});
  faces.push_back({index(0, 1), 12, index(0, 2)});
  // The file normal of a face with geometric normal g.
  const auto file_normal = [&](const glm::dvec3& g) { return glm::normalize(g + kTilt); };
  std::ostringstream obj;
  obj << "# generated by mesh_loading_test.cpp\n";
  for (const glm::dvec3& p : v) obj << "v " << p.x << " " << p.y << " " << p.z << "\n";
  for (const auto& face : faces) {
    const glm::dvec3 g =
        glm::normalize(glm::cross(v[face[1]] - v[face[0]], v[face[2]] - v[face[0]]));
    const glm::dvec3 n = file_normal(g);
    obj << std::setprecision(17) << "vn " << n.x << " " << n.y << " " << n.z << "\n";
  }
  for (size_t f = 0; f < faces.size(); ++f) {
    obj << "f";
    for (int vertex : faces[f]) obj << " " << vertex + 1 << "//" << f + 1;
    obj << "\n";
  }
  TempDir dir;
  dir.Write("roof.obj", obj.str());
  json scene = MinimalScene();
  scene["objects"] = {MeshObject("roof.obj", "white")};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& roof = *parsed->meshes[0];
  EXPECT_EQ(roof.triangles.size(), 6u * 2u + 2u);  // 6 quads + 2 triangles.
  ASSERT_EQ(roof.normals.size(), roof.positions.size());
  // Each corner carries its own face's file normal (vertices on a crease are split).
  for (const auto& tri : roof.triangles) {
    const glm::dvec3 p0(roof.positions[tri[0]]), p1(roof.positions[tri[1]]),
        p2(roof.positions[tri[2]]);
    const glm::vec3 want(file_normal(glm::normalize(glm::cross(p1 - p0, p2 - p0))));
    for (uint32_t corner : tri) ExpectNear(roof.normals[corner], want, 1e-5f);
  }
  const Bounds bounds = BoundsOf(roof);
  ExpectNear(bounds.min, glm::vec3(kOffset + glm::dvec3(-1.0, 1.0, 0.0)));
  ExpectNear(bounds.max, glm::vec3(kOffset + glm::dvec3(3.0, 3.25, 2.0)));
}

TEST(MeshLoading, GltfNodeTransformsAreApplied) {
  const std::filesystem::path box = KhronosBoxGltf();
  TempDir dir;
  json scene = MinimalScene();
  dir.Copy(box, "box.gltf");
  scene["objects"] = {MeshObject("box.gltf", "white")};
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
  scene["objects"] = {MeshObject("box.gltf")};
  parsed = Parse(scene, dir.path());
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
