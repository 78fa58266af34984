// A mesh object's "normals" and "crease_angle_deg": validation, flat, smooth with creases on a
// cube, smooth against the analytic normals of a sphere (OBJ with a texture seam, and PLY with
// shared vertices, where assimp's own generator is wrong), the shipped cow's default, MeshData
// sharing, and a render showing that smooth normals remove the facets.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "scene_test_util.h"
#include "worker/core/render.h"

namespace tilecast::testing {
namespace {

json MeshFile(const std::string& file) {
  return json{{"type", "mesh"}, {"file", file}, {"material", "white"}};
}

json MeshFile(const std::string& file, const json& normals) {
  json object = MeshFile(file);
  object["normals"] = normals;
  return object;
}

json SmoothMeshFile(const std::string& file, double crease_angle_deg) {
  json object = MeshFile(file, "smooth");
  object["crease_angle_deg"] = crease_angle_deg;
  return object;
}

std::filesystem::path SpotCowObj() {
  return SourceDir() / "scenes" / "meshes" / "keenan_crane_spot_cow_6k_tris.obj";
}

// The one mesh of a scene with the given objects, loaded from `dir`.
absl::StatusOr<SceneDesc> ParseObjects(const std::vector<json>& objects,
                                       const std::filesystem::path& dir) {
  json scene = MinimalScene();
  scene["objects"] = objects;
  return Parse(scene, dir);
}

glm::dvec3 FaceNormal(const MeshData& mesh, const std::array<uint32_t, 3>& tri) {
  const glm::dvec3 p0(mesh.positions[tri[0]]), p1(mesh.positions[tri[1]]),
      p2(mesh.positions[tri[2]]);
  return glm::normalize(glm::cross(p1 - p0, p2 - p0));
}

double AngleDeg(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0, 1.0)) * 180.0 /
         std::numbers::pi;
}

// A unit cube around the origin: 8 shared vertices, 6 quads (assimp triangulates them).
std::string CubeObj() {
  std::ostringstream obj;
  for (int i = 0; i < 8; ++i) {
    obj << "v " << (i & 1 ? 0.5 : -0.5) << " " << (i & 2 ? 0.5 : -0.5) << " "
        << (i & 4 ? 0.5 : -0.5) << "\n";
  }
  // 1-based, counter-clockwise seen from outside.
  obj << "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  return obj.str();
}

// A UV sphere of radius 1 around `center`, 24 segments by 12 rings. The OBJ repeats the first
// column of vertices as a last one with other texture coordinates (a texture seam: equal
// positions that assimp keeps apart); the PLY shares every vertex.
struct SphereFiles {
  std::string obj;
  std::string ply;
};
SphereFiles UvSphere(const glm::dvec3& center) {
  constexpr int kSegments = 24, kRings = 12;
  std::vector<glm::vec3> positions;
  std::vector<glm::dvec2> uvs;
  positions.emplace_back(center + glm::dvec3(0, 1, 0));
  uvs.emplace_back(0.5, 1.0);
  for (int j = 1; j < kRings; ++j) {
    const double theta = std::numbers::pi * j / kRings;
    for (int i = 0; i <= kSegments; ++i) {
      const double phi = 2.0 * std::numbers::pi * (i % kSegments) / kSegments;
      // The seam column copies the first one's floats exactly.
      positions.push_back(
          i == kSegments
              ? positions[positions.size() - kSegments]
              : glm::vec3(center + glm::dvec3(std::sin(theta) * std::cos(phi), std::cos(theta),
                                              std::sin(theta) * std::sin(phi))));
      uvs.emplace_back(double(i) / kSegments, 1.0 - double(j) / kRings);
    }
  }
  positions.emplace_back(center + glm::dvec3(0, -1, 0));
  uvs.emplace_back(0.5, 0.0);
  const int south = int(positions.size()) - 1;
  const auto at = [](int j, int i) { return 1 + (j - 1) * (kSegments + 1) + i; };
  std::vector<std::array<int, 3>> obj_faces;  // Outward winding.
  for (int i = 0; i < kSegments; ++i) obj_faces.push_back({0, at(1, i + 1), at(1, i)});
  for (int j = 1; j + 1 < kRings; ++j) {
    for (int i = 0; i < kSegments; ++i) {
      obj_faces.push_back({at(j, i), at(j, i + 1), at(j + 1, i + 1)});
      obj_faces.push_back({at(j, i), at(j + 1, i + 1), at(j + 1, i)});
    }
  }
  for (int i = 0; i < kSegments; ++i)
    obj_faces.push_back({south, at(kRings - 1, i), at(kRings - 1, i + 1)});

  SphereFiles files;
  std::ostringstream obj;
  obj << std::setprecision(9);
  for (const glm::vec3& p : positions) obj << "v " << p.x << " " << p.y << " " << p.z << "\n";
  for (const glm::dvec2& uv : uvs) obj << "vt " << uv.x << " " << uv.y << "\n";
  for (const auto& f : obj_faces) {
    obj << "f";
    for (const int v : f) obj << " " << v + 1 << "/" << v + 1;
    obj << "\n";
  }
  files.obj = obj.str();

  // The PLY without the seam column: its vertices map onto the first column.
  std::vector<int> ply_index(positions.size());
  std::vector<glm::vec3> ply_positions;
  for (size_t v = 0; v < positions.size(); ++v) {
    const bool seam = v > 0 && int(v) < south && (int(v) - 1) % (kSegments + 1) == kSegments;
    ply_index[v] = seam ? ply_index[v - kSegments] : int(ply_positions.size());
    if (!seam) ply_positions.push_back(positions[v]);
  }
  std::ostringstream ply;
  ply << std::setprecision(9) << "ply\nformat ascii 1.0\nelement vertex " << ply_positions.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << obj_faces.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const glm::vec3& p : ply_positions) ply << p.x << " " << p.y << " " << p.z << "\n";
  for (const auto& f : obj_faces) {
    ply << "3 " << ply_index[f[0]] << " " << ply_index[f[1]] << " " << ply_index[f[2]] << "\n";
  }
  files.ply = ply.str();
  return files;
}

TEST(MeshNormals, ValidationErrorsNameTheField) {
  // Checked before the file is read, so no file is needed.
  json scene = MinimalScene();
  scene["objects"] = {MeshFile("a.obj", "smoth")};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].normals: ",
                          "unknown normals \"smoth\" (did you mean \"smooth\"?); expected one "
                          "of: file, flat, smooth"));
  scene["objects"] = {MeshFile("a.obj", 3)};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].normals: ", "not a number"));
  scene["objects"] = {MeshFile("a.obj", json::array({{0, 0, 1}}))};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].normals: ", "only for inline meshes"));
  scene["objects"] = {{{"type", "mesh"},
                       {"positions", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}},
                       {"triangles", {{0, 1, 2}}},
                       {"normals", "file"},
                       {"material", "white"}}};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].normals: ", "only for mesh files"));

  for (const double angle : {-1.0, 180.5, 360.0}) {
    scene["objects"] = {SmoothMeshFile("a.obj", angle)};
    EXPECT_TRUE(IsInvalidAt(scene, "objects[0].crease_angle_deg: ", "must be in [0, 180]"))
        << angle;
  }
  scene["objects"] = {MeshFile("a.obj", "smooth")};
  scene["objects"][0]["crease_angle_deg"] = "60";
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].crease_angle_deg: ", "must be a number"));
  for (const json& normals : {json("flat"), json("file"), json()}) {
    scene["objects"] = {SmoothMeshFile("a.obj", 30)};
    if (normals.is_null()) {
      scene["objects"][0].erase("normals");
    } else {
      scene["objects"][0]["normals"] = normals;
    }
    EXPECT_TRUE(IsInvalidAt(
        scene, "objects[0].crease_angle_deg: ", "only allowed with \"normals\": \"smooth\""))
        << normals;
  }
}

TEST(MeshNormals, FileNormalsOnAFileWithoutThemIsAnError) {
  const absl::StatusOr<SceneDesc> parsed = ParseObjects(
      {MeshFile(SpotCowObj().filename().string(), "file")}, SpotCowObj().parent_path());
  EXPECT_TRUE(HasError(parsed.status(), absl::StatusCode::kInvalidArgument, "objects[0].normals: ",
                       "mesh \"keenan_crane_spot_cow_6k_tris.obj\" has no normals"));
}

TEST(MeshNormals, FlatDropsTheFileNormalsAndFileKeepsThem) {
  const std::filesystem::path box = SourceDir() / "tests" / "scene" / "fixtures";
  absl::StatusOr<SceneDesc> parsed =
      ParseObjects({MeshFile("khronos_Box_embedded.gltf", "flat")}, box);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->meshes[0]->normals.empty());
  EXPECT_EQ(parsed->meshes[0]->triangles.size(), 12u);

  parsed = ParseObjects({MeshFile("khronos_Box_embedded.gltf", "file")}, box);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& mesh = *parsed->meshes[0];
  ASSERT_EQ(mesh.normals.size(), mesh.positions.size());
  // The file's normals are the faces' own (the box has 24 vertices, 4 per face).
  for (const auto& tri : mesh.triangles) {
    for (const uint32_t v : tri) EXPECT_LT(AngleDeg(mesh.normals[v], FaceNormal(mesh, tri)), 1e-3);
  }

  parsed = ParseObjects({MeshFile(SpotCowObj().filename().string(), "flat")},
                        SpotCowObj().parent_path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->meshes[0]->normals.empty());
}

TEST(MeshNormals, CubeKeepsItsEdgesBelowTheCreaseAngleAndRoundsThemAbove) {
  TempDir dir;
  dir.Write("cube.obj", CubeObj());
  // Below 90 degrees, and by default (60), every corner has its face's normal: each cube vertex
  // becomes three, one per face.
  for (const json& object : {SmoothMeshFile("cube.obj", 30), MeshFile("cube.obj")}) {
    const absl::StatusOr<SceneDesc> parsed = ParseObjects({object}, dir.path());
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    const MeshData& cube = *parsed->meshes[0];
    ASSERT_EQ(cube.triangles.size(), 12u);
    ASSERT_EQ(cube.normals.size(), cube.positions.size());
    EXPECT_EQ(cube.positions.size(), 24u) << object;
    for (const auto& tri : cube.triangles) {
      const glm::dvec3 face = FaceNormal(cube, tri);
      for (const uint32_t v : tri) {
        EXPECT_NEAR(glm::length(glm::dvec3(cube.normals[v]) - face), 0.0, 1e-6) << object;
      }
    }
  }
  // Above 90 degrees the three faces at a corner are averaged. Weighted by their angles there
  // (90 degrees per square face, however it is cut into triangles), the normal points exactly
  // along the diagonal.
  const absl::StatusOr<SceneDesc> parsed =
      ParseObjects({SmoothMeshFile("cube.obj", 100)}, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& cube = *parsed->meshes[0];
  EXPECT_EQ(cube.positions.size(), 8u);
  ASSERT_EQ(cube.normals.size(), 8u);
  for (size_t v = 0; v < 8; ++v) {
    const glm::dvec3 diagonal = glm::normalize(glm::dvec3(cube.positions[v]));
    EXPECT_NEAR(glm::length(glm::dvec3(cube.normals[v]) - diagonal), 0.0, 1e-6) << v;
  }
}

// The largest angle between a generated normal and the sphere's own, in degrees.
double WorstSphereNormalError(const MeshData& sphere, const glm::dvec3& center) {
  double worst = 0.0;
  for (size_t v = 0; v < sphere.positions.size(); ++v) {
    worst = std::max(worst, AngleDeg(sphere.normals[v], glm::dvec3(sphere.positions[v]) - center));
  }
  return worst;
}

TEST(MeshNormals, SmoothSphereNormalsAreCloseToTheAnalyticOnes) {
  const glm::dvec3 center(3.0, -2.0, 1.0);
  const SphereFiles files = UvSphere(center);
  TempDir dir;
  dir.Write("sphere.obj", files.obj);
  dir.Write("sphere.ply", files.ply);
  absl::StatusOr<SceneDesc> parsed = ParseObjects(
      {MeshFile("sphere.obj"), MeshFile("sphere.obj", "flat"), MeshFile("sphere.ply")}, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->meshes.size(), 3u);
  const MeshData& obj = *parsed->meshes[0];
  const MeshData& flat = *parsed->meshes[1];
  const MeshData& ply = *parsed->meshes[2];
  ASSERT_EQ(obj.normals.size(), obj.positions.size());
  ASSERT_EQ(ply.normals.size(), ply.positions.size());
  // No creases on a 15-degree tessellation: no vertex is split, the seam's included.
  EXPECT_EQ(obj.positions.size(), flat.positions.size());
  EXPECT_EQ(obj.positions.size(), 11u * 25u + 2u);
  EXPECT_EQ(ply.positions.size(), 11u * 24u + 2u);
  // The averaged face normals of a 15-degree tessellation are within 1.6 degrees of the
  // sphere's (worst near the poles); assimp's generator is 10.5 degrees off on the PLY.
  EXPECT_LT(WorstSphereNormalError(obj, center), 1.7);
  EXPECT_LT(WorstSphereNormalError(ply, center), 1.7);
  // Across the texture seam, the two copies of a vertex get the same normal.
  for (size_t v = 0; v < obj.positions.size(); ++v) {
    for (size_t w = v + 1; w < obj.positions.size(); ++w) {
      if (obj.positions[v] == obj.positions[w]) {
        EXPECT_EQ(obj.normals[v], obj.normals[w]) << v;
      }
    }
  }
}

TEST(MeshNormals, ShippedCowIsSmoothByDefault) {
  const absl::StatusOr<SceneDesc> parsed =
      ParseObjects({MeshFile(SpotCowObj().filename().string()),
                    MeshFile(SpotCowObj().filename().string(), "flat")},
                   SpotCowObj().parent_path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->meshes.size(), 2u);
  const MeshData& cow = *parsed->meshes[0];
  const MeshData& flat = *parsed->meshes[1];
  EXPECT_EQ(cow.triangles.size(), 5856u);
  ASSERT_EQ(cow.normals.size(), cow.positions.size());
  for (const glm::vec3& normal : cow.normals) EXPECT_NEAR(glm::length(normal), 1.0f, 1e-5f);
  // Only the vertices at its few creases sharper than 60 degrees are split (76 of 3,225).
  EXPECT_GT(cow.positions.size(), flat.positions.size());
  EXPECT_LT(double(cow.positions.size()), 1.03 * double(flat.positions.size()));
  // The triangles are the file's, in order, only re-indexed to split vertices.
  ASSERT_EQ(cow.triangles.size(), flat.triangles.size());
  for (size_t t = 0; t < cow.triangles.size(); ++t) {
    for (int corner = 0; corner < 3; ++corner) {
      EXPECT_EQ(cow.positions[cow.triangles[t][corner]], flat.positions[flat.triangles[t][corner]]);
    }
  }
}

TEST(MeshNormals, ObjectsAskingForDifferentNormalsGetTheirOwnMeshData) {
  TempDir dir;
  dir.Write("cube.obj", CubeObj());
  dir.Copy(SourceDir() / "scenes" / "meshes" / "CornellBox-Original.obj", "box.obj");
  dir.Copy(SourceDir() / "scenes" / "meshes" / "CornellBox-Original.mtl",
           "CornellBox-Original.mtl");
  json cornell_flat = {{"type", "mesh"}, {"file", "box.obj"}, {"normals", "flat"}};
  json cornell_smooth = {{"type", "mesh"}, {"file", "./box.obj"}};
  // Default and explicit smooth at the default angle are one MeshData; flat, 30 and 100
  // degrees are others.
  const absl::StatusOr<SceneDesc> parsed = ParseObjects(
      {MeshFile("cube.obj"), MeshFile("cube.obj", "smooth"), MeshFile("cube.obj", "flat"),
       SmoothMeshFile("cube.obj", 30), SmoothMeshFile("cube.obj", 100),
       SmoothMeshFile("./cube.obj", 100), cornell_flat, cornell_smooth},
      dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->mesh_instances.size(), 8u);
  std::vector<uint32_t> mesh_of;
  for (const MeshInstanceDesc& instance : parsed->mesh_instances) mesh_of.push_back(instance.mesh);
  EXPECT_EQ(mesh_of, (std::vector<uint32_t>{0, 0, 1, 2, 3, 3, 4, 5}));
  ASSERT_EQ(parsed->meshes.size(), 6u);
  EXPECT_EQ(parsed->meshes[0]->positions.size(), 24u);
  EXPECT_TRUE(parsed->meshes[1]->normals.empty());
  EXPECT_EQ(parsed->meshes[2]->positions.size(), 24u);
  EXPECT_EQ(parsed->meshes[3]->positions.size(), 8u);
  // The Cornell box's materials are imported once for both variants, and both map onto them.
  EXPECT_EQ(parsed->materials.size(), 1u + 8u);
  EXPECT_TRUE(parsed->meshes[4]->normals.empty());
  EXPECT_FALSE(parsed->meshes[5]->normals.empty());
  EXPECT_EQ(parsed->meshes[4]->triangle_materials, parsed->meshes[5]->triangle_materials);
  EXPECT_EQ(parsed->meshes[4]->triangle_materials.size(), 36u);
}

TEST(MeshNormals, InlineMeshesStayFlatUnlessAskedToSmooth) {
  // Two faces of a tent, 90 degrees apart.
  json tent = {
      {"type", "mesh"},
      {"positions", {{-1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 1, -2}, {-1, 0, -2}, {1, 0, -2}}},
      {"triangles", {{0, 1, 3}, {0, 3, 4}, {2, 5, 3}, {2, 3, 1}}},
      {"material", "white"}};
  absl::StatusOr<SceneDesc> parsed = ParseObjects({tent}, ".");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->meshes[0]->normals.empty());

  tent["normals"] = "smooth";
  tent["crease_angle_deg"] = 120;
  parsed = ParseObjects({tent}, ".");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& smooth = *parsed->meshes[0];
  ASSERT_EQ(smooth.normals.size(), smooth.positions.size());
  // The ridge (vertices 1 and 3) is shared by both slopes: its normal points straight up.
  EXPECT_NEAR(glm::length(glm::dvec3(smooth.normals[1]) - glm::dvec3(0, 1, 0)), 0.0, 1e-6);
  EXPECT_NEAR(glm::length(glm::dvec3(smooth.normals[3]) - glm::dvec3(0, 1, 0)), 0.0, 1e-6);
}

// Luminance of a rendered image's pixels, row-major.
std::vector<float> RenderLuminance(const SceneDesc& desc, int size) {
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(desc);
  EXPECT_TRUE(scene.ok()) << scene.status();
  if (!scene.ok()) return {};
  RenderSettings settings;
  settings.width = size;
  settings.height = size;
  settings.spp = 1;
  settings.max_depth = 1;
  std::vector<float> rgba(size_t(size) * size * 4);
  const absl::Status status =
      RenderTile(**scene, settings, TileRect{0, 0, size, size}, nullptr, rgba, nullptr);
  EXPECT_TRUE(status.ok()) << status;
  std::vector<float> luminance(size_t(size) * size);
  for (size_t i = 0; i < luminance.size(); ++i) {
    luminance[i] = (rgba[4 * i] + rgba[4 * i + 1] + rgba[4 * i + 2]) / 3.0f;
  }
  return luminance;
}

// The largest step between horizontally or vertically neighbouring pixels inside the middle of
// the sphere's disc (away from the silhouette, where even a smooth sphere darkens fast).
float LargestStepInsideDisc(std::span<const float> luminance, int size, double radius_px) {
  float largest = 0.0f;
  const double middle = (size - 1) / 2.0;
  for (int y = 0; y + 1 < size; ++y) {
    for (int x = 0; x + 1 < size; ++x) {
      if (std::hypot(x - middle, y - middle) > 0.7 * radius_px) continue;
      const float here = luminance[size_t(y) * size + x];
      largest = std::max({largest, std::abs(luminance[size_t(y) * size + x + 1] - here),
                          std::abs(luminance[size_t(y + 1) * size + x] - here)});
    }
  }
  return largest;
}

TEST(MeshNormals, RenderedSmoothSphereHasNoFacetSteps) {
  const glm::dvec3 center(0.0);
  TempDir dir;
  dir.Write("sphere.obj", UvSphere(center).obj);
  json scene = MinimalScene();
  // Seen head-on and lit from a little above and left of the camera, so that the terminator,
  // where a coarse smooth-shaded mesh shadows itself, lies outside the part that is compared.
  // The sphere fills about 80 % of the frame's height.
  const double vfov_deg = 30.0;
  const double distance = 1.0 / std::tan(0.8 * vfov_deg / 2.0 * std::numbers::pi / 180.0);
  scene["camera"] = {{"eye", {0, 0, distance}}, {"look_at", {0, 0, 0}}, {"vfov_deg", vfov_deg}};
  // Irradiance pi: a white diffuse surface facing the light then has radiance 1 (BRDF rho / pi).
  scene["lights"] = {
      {{"type", "directional"}, {"direction", {0.3, -0.3, -1}}, {"intensity", std::numbers::pi}}};
  constexpr int kSize = 96;
  const double radius_px = 0.8 * kSize / 2.0;
  std::array<float, 2> steps{};
  for (int smooth = 0; smooth < 2; ++smooth) {
    scene["objects"] = {smooth ? MeshFile("sphere.obj", "smooth") : MeshFile("sphere.obj", "flat")};
    const absl::StatusOr<SceneDesc> desc = Parse(scene, dir.path());
    ASSERT_TRUE(desc.ok()) << desc.status();
    const std::vector<float> luminance = RenderLuminance(*desc, kSize);
    ASSERT_EQ(luminance.size(), size_t(kSize) * kSize);
    steps[smooth] = LargestStepInsideDisc(luminance, kSize, radius_px);
  }
  // Flat: 15-degree facets change the shade by about 0.15 from one to the next. Smooth: by the
  // shading's own gradient across one pixel, about 0.02.
  EXPECT_GT(steps[0], 0.1f);
  EXPECT_LT(steps[1], 0.03f);
  EXPECT_LT(steps[1], steps[0] / 4.0f);
}

}  // namespace
}  // namespace tilecast::testing
