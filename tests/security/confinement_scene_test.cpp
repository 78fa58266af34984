// The scene loader and the CLI's dependency listing read only files inside the scene's folder:
// absolute paths, '..' escapes and symlinks pointing out are refused with one message naming the
// field, the same whether the outside target exists or not (no probing of the worker's disk).
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "tests/integration/harness.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr char kTriangleObj[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

void Write(const fs::path& path, const std::string& contents) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << contents;
}

// <tmp>/scene holds the scene; <tmp>/outside holds files a scene must never read: a valid mesh,
// material file and glTF buffer, each readable if the confinement failed.
class ConfinementScene : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_ = MakeTempDir("confinement-scene");
    root_ = tmp_ / "scene";
    outside_ = tmp_ / "outside";
    Write(outside_ / "secret.obj", kTriangleObj);
    Write(outside_ / "secret.mtl", "newmtl red\nKd 1 0 0\n");
    Write(outside_ / "secret.bin", TriangleBuffer());
    Write(root_ / "meshes" / "quad.obj", kTriangleObj);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  static std::string TriangleBuffer() {
    const float positions[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    std::string bytes(sizeof(positions), '\0');
    std::memcpy(bytes.data(), positions, sizeof(positions));
    return bytes;
  }
  static std::string GltfWithBuffer(const std::string& uri) {
    return json{{"asset", {{"version", "2.0"}}},
                {"scene", 0},
                {"scenes", {{{"nodes", {0}}}}},
                {"nodes", {{{"mesh", 0}}}},
                {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}}}}}}},
                {"buffers", {{{"uri", uri}, {"byteLength", 36}}}},
                {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 36}}}},
                {"accessors",
                 {{{"bufferView", 0},
                   {"componentType", 5126},
                   {"count", 3},
                   {"type", "VEC3"},
                   {"min", {0, 0, 0}},
                   {"max", {1, 1, 0}}}}}}
        .dump();
  }
  // A scene with a sphere first (so the mesh is objects[1]) and one mesh object.
  fs::path WriteScene(const std::string& mesh_file, bool with_material = true) {
    json mesh = {{"type", "mesh"}, {"file", mesh_file}};
    if (with_material) mesh["material"] = "white";
    const json scene = {
        {"camera", {{"eye", {0, 0, 5}}, {"look_at", {0, 0, 0}}}},
        {"materials", {{"white", {{"diffuse", 0.8}}}}},
        {"objects",
         {{{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}, {"material", "white"}},
          mesh}}};
    Write(root_ / "scene.json", scene.dump());
    return root_ / "scene.json";
  }
  static std::string Refusal(const std::string& written) {
    return "objects[1].file: \"" + absl::CEscape(written) +
           "\" must be a relative path inside the scene's folder";
  }
  // Loading and listing the scene both refuse `written` with exactly Refusal(written).
  void ExpectRefused(const std::string& written) {
    const fs::path scene = WriteScene(written);
    const absl::StatusOr<SceneDesc> loaded = LoadSceneFile(scene);
    EXPECT_EQ(loaded.status().code(), absl::StatusCode::kInvalidArgument) << written;
    EXPECT_EQ(loaded.status().message(), Refusal(written));
    const absl::StatusOr<std::vector<std::string>> listed = ListSceneDependencies(scene);
    EXPECT_EQ(listed.status().code(), absl::StatusCode::kInvalidArgument) << written;
    EXPECT_EQ(listed.status().message(), Refusal(written));
  }

  fs::path tmp_, root_, outside_;
};

TEST_F(ConfinementScene, AMeshInsideTheFolderLoads) {
  const fs::path scene = WriteScene("meshes/../meshes/quad.obj");
  const absl::StatusOr<SceneDesc> loaded = LoadSceneFile(scene);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->meshes.size(), 1u);
  const absl::StatusOr<std::vector<std::string>> listed = ListSceneDependencies(scene);
  ASSERT_TRUE(listed.ok()) << listed.status();
  EXPECT_EQ(*listed, std::vector<std::string>{"meshes/quad.obj"});
}

TEST_F(ConfinementScene, AbsolutePathsAreRefusedWhetherOrNotTheFileExists) {
  ExpectRefused((outside_ / "secret.obj").string());
  ExpectRefused((outside_ / "absent.obj").string());
  ExpectRefused("/etc/passwd");
}

TEST_F(ConfinementScene, EscapesAreRefusedWhetherOrNotTheFileExists) {
  ExpectRefused("../outside/secret.obj");
  ExpectRefused("../outside/absent.obj");
  ExpectRefused("meshes/../../outside/secret.obj");
  ExpectRefused("meshes/../../outside/absent.obj");
  ExpectRefused("meshes\\..\\..\\outside\\secret.obj");
}

TEST_F(ConfinementScene, SymlinksPointingOutAreRefusedWhetherOrNotTheTargetExists) {
  fs::create_symlink(outside_ / "secret.obj", root_ / "absolute_link.obj");
  fs::create_symlink("../outside/secret.obj", root_ / "relative_link.obj");
  fs::create_symlink("../outside/absent.obj", root_ / "dangling_link.obj");
  fs::create_symlink("../outside", root_ / "folder_link");
  fs::create_symlink("loop_b", root_ / "loop_a");
  fs::create_symlink("loop_a", root_ / "loop_b");
  ExpectRefused("absolute_link.obj");
  ExpectRefused("relative_link.obj");
  ExpectRefused("dangling_link.obj");
  ExpectRefused("folder_link/secret.obj");
  ExpectRefused("folder_link/absent.obj");
  ExpectRefused("loop_a");
}

TEST_F(ConfinementScene, SymlinksStayingInsideStillWork) {
  fs::create_symlink("meshes/quad.obj", root_ / "alias.obj");
  fs::create_symlink(root_ / "meshes", root_ / "models");
  for (const std::string written : {"alias.obj", "models/quad.obj"}) {
    const absl::StatusOr<SceneDesc> loaded = LoadSceneFile(WriteScene(written));
    ASSERT_TRUE(loaded.ok()) << written << ": " << loaded.status();
    EXPECT_EQ(loaded->meshes.size(), 1u);
  }
}

// An OBJ's mtllib pointing out is never read: the scene loads exactly as with a missing .mtl
// (no red material from it), and the listing refuses it at submit time.
TEST_F(ConfinementScene, AnObjMaterialFileOutsideIsNotRead) {
  // What a load shows of the file's materials: the error, or every material's diffuse colour.
  const auto loaded_materials = [](const absl::StatusOr<SceneDesc>& scene) {
    if (!scene.ok()) return std::string(scene.status().message());
    std::string colours;
    for (const MaterialDesc& m : scene->materials) {
      colours += absl::StrCat(m.diffuse.r, ",", m.diffuse.g, ",", m.diffuse.b, ";");
    }
    return colours;
  };
  Write(root_ / "inside.mtl", "newmtl red\nKd 1 0 0\n");
  Write(root_ / "uses.obj", std::string("mtllib inside.mtl\nusemtl red\n") + kTriangleObj);
  const std::string with_red =
      loaded_materials(LoadSceneFile(WriteScene("uses.obj", /*with_material=*/false)));
  ASSERT_TRUE(absl::StrContains(with_red, "1,0,0;")) << with_red;

  std::string shown[2];
  int i = 0;
  for (const std::string mtl : {"../outside/secret.mtl", "../outside/absent.mtl"}) {
    Write(root_ / "uses.obj", "mtllib " + mtl + "\nusemtl red\n" + kTriangleObj);
    const fs::path scene = WriteScene("uses.obj", /*with_material=*/false);
    shown[i++] = loaded_materials(LoadSceneFile(scene));
    EXPECT_EQ(ListSceneDependencies(scene).status().message(),
              "mesh \"uses.obj\": \"" + mtl +
                  "\" must be a relative path inside the scene's folder");
  }
  EXPECT_EQ(shown[0], shown[1]);
  EXPECT_FALSE(absl::StrContains(shown[0], "1,0,0;")) << shown[0];
}

// A glTF buffer outside is never read (its bytes would become geometry in the image): the import
// fails the same way as for a missing buffer.
TEST_F(ConfinementScene, AGltfBufferOutsideIsNotRead) {
  Write(root_ / "inside.bin", TriangleBuffer());
  Write(root_ / "model.gltf", GltfWithBuffer("inside.bin"));
  const absl::StatusOr<SceneDesc> inside = LoadSceneFile(WriteScene("model.gltf"));
  ASSERT_TRUE(inside.ok()) << inside.status();
  ASSERT_EQ(inside->meshes.size(), 1u);

  std::string messages[2];
  int i = 0;
  for (const std::string uri : {"../outside/secret.bin", "../outside/absent.bin"}) {
    Write(root_ / "model.gltf", GltfWithBuffer(uri));
    const fs::path scene = WriteScene("model.gltf");
    const absl::Status loaded = LoadSceneFile(scene).status();
    EXPECT_EQ(loaded.code(), absl::StatusCode::kInvalidArgument) << uri;
    messages[i++] = absl::StrReplaceAll(loaded.message(), {{"secret", "NAME"}, {"absent", "NAME"}});
    EXPECT_EQ(
        ListSceneDependencies(scene).status().message(),
        "mesh \"model.gltf\": \"" + uri + "\" must be a relative path inside the scene's folder");
  }
  EXPECT_EQ(messages[0], messages[1]);
}

}  // namespace
}  // namespace tilecast::testing
