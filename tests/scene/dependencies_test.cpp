// ListSceneDependencies: mesh files plus what they pull in (OBJ mtllib, glTF buffers/images).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "scene_test_util.h"

namespace tilecast::testing {
namespace {

using Paths = std::vector<std::string>;

std::string GlbWithJson(const std::string& json_chunk) {
  std::string padded = json_chunk;
  while (padded.size() % 4 != 0) padded.push_back(' ');
  const auto u32 = [](uint32_t value) {
    std::string bytes(4, '\0');
    for (int i = 0; i < 4; ++i) bytes[i] = static_cast<char>((value >> (8 * i)) & 0xFF);
    return bytes;
  };
  return "glTF" + u32(2) + u32(static_cast<uint32_t>(12 + 8 + padded.size())) +
         u32(static_cast<uint32_t>(padded.size())) + "JSON" + padded;
}

TEST(SceneDependencies, MeshFilesAndWhatTheyPullIn) {
  TempDir dir;
  dir.Write("meshes/a.obj", "# header\r\nmtllib a.mtl\r\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  dir.Write("meshes/a.mtl", "newmtl x\nKd 1 1 1\n");
  dir.Write("meshes/no_mtl.obj", "mtllib missing.mtl\nv 0 0 0\n");  // missing.mtl is absent.
  dir.Write("gltf/model.gltf",
            R"({"asset": {"version": "2.0"},
                "buffers": [{"uri": "buf%20one.bin", "byteLength": 4},
                            {"uri": "data:application/octet-stream;base64,AAAA", "byteLength": 3}],
                "images": [{"uri": "../textures/wood.png"}, {"bufferView": 0}]})");
  dir.Write("gltf/buf one.bin", "1234");
  dir.Write("textures/wood.png", "png");
  dir.Write("binary.glb", GlbWithJson(R"({"buffers": [{"uri": "external.bin"}]})"));
  dir.Write("external.bin", "x");
  json scene = MinimalScene();
  scene["objects"] = {
      {{"type", "mesh"}, {"file", "meshes/a.obj"}},
      {{"type", "mesh"}, {"file", "./meshes/a.obj"}},  // The same file, spelt differently.
      {{"type", "mesh"}, {"file", "meshes/no_mtl.obj"}},
      {{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}, {"material", "white"}},
      {{"type", "group"},
       {"children",
        {{{"type", "mesh"}, {"file", "gltf/model.gltf"}},
         {{"type", "group"}, {"children", {{{"type", "mesh"}, {"file", "binary.glb"}}}}},
         {{"type", "mesh"}, {"positions", {{0, 0, 0}}}, {"triangles", {{0, 0, 0}}}}}}}};
  dir.Write("scene.json", scene.dump());

  const absl::StatusOr<Paths> dependencies = ListSceneDependencies(dir.path() / "scene.json");
  ASSERT_TRUE(dependencies.ok()) << dependencies.status();
  EXPECT_EQ(*dependencies,
            (Paths{"binary.glb", "external.bin", "gltf/buf one.bin", "gltf/model.gltf",
                   "meshes/a.mtl", "meshes/a.obj", "meshes/no_mtl.obj", "textures/wood.png"}));
}

TEST(SceneDependencies, SceneWithoutMeshFilesHasNone) {
  TempDir dir;
  dir.Write("scene.json", MinimalScene().dump());
  const absl::StatusOr<Paths> dependencies = ListSceneDependencies(dir.path() / "scene.json");
  ASSERT_TRUE(dependencies.ok()) << dependencies.status();
  EXPECT_TRUE(dependencies->empty());
}

TEST(SceneDependencies, MissingMeshOrSceneIsNotFound) {
  TempDir dir;
  json scene = MinimalScene();
  scene["objects"] = {{{"type", "mesh"}, {"file", "gone.obj"}}};
  dir.Write("scene.json", scene.dump());
  EXPECT_TRUE(HasError(ListSceneDependencies(dir.path() / "scene.json").status(),
                       absl::StatusCode::kNotFound, "mesh \"gone.obj\": file not found"));
  EXPECT_TRUE(HasError(ListSceneDependencies(dir.path() / "absent.json").status(),
                       absl::StatusCode::kNotFound, "scene file not found"));
}

TEST(SceneDependencies, MalformedSceneIsInvalid) {
  TempDir dir;
  dir.Write("scene.json", "{\"objects\": [");
  EXPECT_TRUE(HasError(ListSceneDependencies(dir.path() / "scene.json").status(),
                       absl::StatusCode::kInvalidArgument, "JSON syntax error"));
}

TEST(SceneDependencies, CornellBoxPullsInItsMtl) {
  TempDir dir;
  // The public-domain Cornell box shipped in scenes/meshes (scenes/LICENSES.md).
  const std::filesystem::path obj = SourceDir() / "scenes" / "meshes" / "CornellBox-Original.obj";
  dir.Copy(obj, "CornellBox-Original.obj");
  dir.Copy(obj.parent_path() / "CornellBox-Original.mtl", "CornellBox-Original.mtl");
  json scene = MinimalScene();
  scene["objects"] = {{{"type", "mesh"}, {"file", "CornellBox-Original.obj"}}};
  dir.Write("scene.json", scene.dump());
  const absl::StatusOr<Paths> dependencies = ListSceneDependencies(dir.path() / "scene.json");
  ASSERT_TRUE(dependencies.ok()) << dependencies.status();
  EXPECT_EQ(*dependencies, (Paths{"CornellBox-Original.mtl", "CornellBox-Original.obj"}));
}

}  // namespace
}  // namespace tilecast::testing
