// The scenes shipped in scenes/ load, and docs/scene.schema.json agrees with the loader on which
// keys exist.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_split.h"
#include "scene_test_util.h"

namespace tilecast::testing {
namespace {

std::vector<std::filesystem::path> ShippedScenes() {
  std::vector<std::filesystem::path> scenes;
  for (const auto& entry : std::filesystem::directory_iterator(SourceDir() / "scenes")) {
    if (entry.path().extension() == ".json") scenes.push_back(entry.path());
  }
  std::sort(scenes.begin(), scenes.end());
  return scenes;
}

TEST(SampleScenes, EveryShippedSceneLoads) {
  const std::vector<std::filesystem::path> scenes = ShippedScenes();
  EXPECT_GE(scenes.size(), 3u);
  for (const std::filesystem::path& scene : scenes) {
    const absl::StatusOr<SceneDesc> loaded = LoadSceneFile(scene);
    EXPECT_TRUE(loaded.ok()) << scene << ": " << loaded.status();
    const absl::StatusOr<std::vector<std::string>> dependencies = ListSceneDependencies(scene);
    ASSERT_TRUE(dependencies.ok()) << scene << ": " << dependencies.status();
    for (const std::string& dependency : *dependencies) {
      EXPECT_TRUE(std::filesystem::is_regular_file(scene.parent_path() / dependency)) << dependency;
      EXPECT_EQ(dependency.find(".."), std::string::npos) << "escapes scenes/: " << dependency;
    }
  }
}

TEST(SampleScenes, TexturedCrateBundlesItsGltfBufferAndImage) {
  const std::filesystem::path scene = SourceDir() / "scenes/textured_crate.json";
  const absl::StatusOr<std::vector<std::string>> files = ListSceneDependencies(scene);
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_EQ(*files,
            (std::vector<std::string>{"meshes/textured_crate.bin", "meshes/textured_crate.gltf",
                                      "meshes/textured_crate.png"}));
  const absl::StatusOr<SceneDesc> loaded = LoadSceneFile(scene);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  int textured = 0;
  for (const MaterialDesc& m : loaded->materials) {
    if (!m.diffuse_image) continue;
    ++textured;
    EXPECT_EQ(m.name, "meshes/textured_crate.gltf:planks");
    EXPECT_EQ(m.diffuse_image->file.filename(), "textured_crate.png");
    EXPECT_EQ(m.diffuse_image->factor, Rgb(0.9f));  // baseColorFactor.
  }
  EXPECT_EQ(textured, 1) << "two crates, one file, one material";
}

TEST(SampleScenes, CornellBox) {
  const absl::StatusOr<SceneDesc> scene = LoadSceneFile(SourceDir() / "scenes/cornell_box.json");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_EQ(scene->defaults.width, 512);
  EXPECT_EQ(scene->defaults.height, 512);
  ASSERT_EQ(scene->meshes.size(), 1u);
  EXPECT_EQ(scene->meshes[0]->triangles.size(), 36u);
  bool has_area_light = false;
  for (const LightDesc& light : scene->lights) {
    if (light.type != LightType::kArea) continue;
    has_area_light = true;
    // Just under the ceiling light quad, facing down.
    EXPECT_LT(light.position.y, 1.98);
    EXPECT_GT(light.position.y, 1.9);
    EXPECT_LT(glm::cross(light.edge_u, light.edge_v).y, 0.0);
  }
  EXPECT_TRUE(has_area_light);
}

TEST(SampleScenes, MeshSceneInstancesTheCow) {
  const absl::StatusOr<SceneDesc> scene = LoadSceneFile(SourceDir() / "scenes/mesh_scene.json");
  ASSERT_TRUE(scene.ok()) << scene.status();
  size_t cow_instances = 0;
  for (const MeshInstanceDesc& instance : scene->mesh_instances) {
    if (scene->meshes[instance.mesh]->name.find("spot") != std::string::npos) ++cow_instances;
  }
  EXPECT_EQ(cow_instances, 3u);
  size_t cow_meshes = 0;
  for (const auto& mesh : scene->meshes) cow_meshes += mesh->name.find("spot") != std::string::npos;
  EXPECT_EQ(cow_meshes, 1u);
}

TEST(SampleScenes, TheExampleInTheFormatDocLoads) {
  std::ifstream in(SourceDir() / "docs/scene-format.md");
  ASSERT_TRUE(in.is_open());
  const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string heading = "## Complete example";
  const size_t section = doc.find(heading);
  ASSERT_NE(section, std::string::npos);
  const size_t start = doc.find("```json\n", section);
  ASSERT_NE(start, std::string::npos);
  const size_t end = doc.find("```", start + 8);
  ASSERT_NE(end, std::string::npos);
  const std::string example = doc.substr(start + 8, end - start - 8);
  // Its mesh paths are relative to scenes/, like the shipped scenes'.
  const absl::StatusOr<SceneDesc> scene = ParseScene(example, SourceDir() / "scenes");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_EQ(scene->meshes.size(), 2u);  // The ground and the cow, shared by two instances.
  EXPECT_EQ(scene->mesh_instances.size(), 3u);
}

// The keys the loader accepts for some object, read from its "unknown key" message, which lists
// them ("...; expected one of: a, b, c").
std::set<std::string> KeysAcceptedByLoader(const json& scene) {
  const absl::Status status = Parse(scene).status();
  const std::string message(status.message());
  const std::string marker = "expected one of: ";
  const size_t start = message.find(marker);
  if (start == std::string::npos) {
    ADD_FAILURE() << "no key list in: " << status;
    return {};
  }
  std::set<std::string> keys;
  for (absl::string_view key : absl::StrSplit(message.substr(start + marker.size()), ", ")) {
    keys.emplace(key);
  }
  return keys;
}

std::set<std::string> PropertiesIn(const json& schema_object) {
  std::set<std::string> keys;
  for (const auto& [key, unused] : schema_object.at("properties").items()) keys.insert(key);
  return keys;
}

TEST(SceneSchema, AgreesWithTheLoaderOnKeys) {
  std::ifstream in(SourceDir() / "docs/scene.schema.json");
  ASSERT_TRUE(in.is_open());
  const json schema = json::parse(in);
  EXPECT_EQ(schema.at("$schema"), "https://json-schema.org/draft/2020-12/schema");
  const json& defs = schema.at("$defs");

  json scene = MinimalScene();
  scene["zzz"] = 1;
  EXPECT_EQ(KeysAcceptedByLoader(scene), PropertiesIn(schema));

  scene = MinimalScene();
  scene["materials"]["white"]["zzz"] = 1;
  EXPECT_EQ(KeysAcceptedByLoader(scene), PropertiesIn(defs.at("material")));

  for (const char* part : {"camera", "image", "render", "accel"}) {
    scene = MinimalScene();
    scene[part]["zzz"] = 1;
    if (std::string(part) == "camera") scene[part] = {{"zzz", 1}};
    EXPECT_EQ(KeysAcceptedByLoader(scene), PropertiesIn(defs.at(part))) << part;
  }
  scene = MinimalScene();
  scene["render"] = {{"filter", {{"type", "box"}, {"zzz", 1}}}};
  EXPECT_EQ(KeysAcceptedByLoader(scene), PropertiesIn(defs.at("pixel_filter_object")));
  for (const char* type : {"point", "directional", "spot", "area"}) {
    scene = MinimalScene();
    scene["lights"] = {{{"type", type}, {"zzz", 1}}};
    EXPECT_EQ(KeysAcceptedByLoader(scene), PropertiesIn(defs.at(std::string(type) + "_light")))
        << type;
  }
  for (const char* type : {"sphere", "mesh", "group"}) {
    scene = MinimalScene();
    scene["objects"] = {{{"type", type}, {"zzz", 1}}};
    EXPECT_EQ(KeysAcceptedByLoader(scene), PropertiesIn(defs.at(type))) << type;
  }
  scene = MinimalScene();
  scene["objects"] = {
      {{"type", "group"}, {"children", json::array()}, {"transform", {{"zzz", 1}}}}};
  std::set<std::string> transform_keys = PropertiesIn(defs.at("transform_trs"));
  transform_keys.merge(PropertiesIn(defs.at("transform_matrix")));
  EXPECT_EQ(KeysAcceptedByLoader(scene), transform_keys);
}

}  // namespace
}  // namespace tilecast::testing
