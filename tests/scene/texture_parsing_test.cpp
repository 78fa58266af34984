// Scene-file side of textures: "diffuse_texture" on materials, "uvs" on inline meshes, the
// first UV set of mesh files; every bad value is refused naming its field.
#include <gtest/gtest.h>

#include "scene_test_util.h"

namespace tilecast::testing {
namespace {

json CheckerMaterial(json texture) { return json{{"diffuse_texture", std::move(texture)}}; }

json InlineQuad(json uvs) {
  json quad{{"type", "mesh"},
            {"positions", {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}}},
            {"triangles", {{0, 1, 2}, {0, 2, 3}}},
            {"material", "checker"}};
  if (!uvs.is_null()) quad["uvs"] = std::move(uvs);
  return quad;
}

TEST(TextureParsing, CheckerFieldsAreReadWithTheirDefaults) {
  json scene = MinimalScene();
  scene["materials"]["checker"] = CheckerMaterial({{"type", "checker"},
                                                   {"mapping", "object"},
                                                   {"scale", 4},
                                                   {"colors", {0.9, {0.1, 0.2, 0.3}}}});
  scene["materials"]["plain"] = CheckerMaterial({{"type", "checker"}});
  scene["objects"] = {Sphere()};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const auto find = [&](const std::string& name) -> const MaterialDesc& {
    for (const MaterialDesc& m : parsed->materials) {
      if (m.name == name) return m;
    }
    throw std::runtime_error(name);
  };
  const CheckerTexture& checker = *find("checker").diffuse_texture;
  EXPECT_EQ(checker.mapping, TextureMapping::kObject);
  EXPECT_EQ(checker.scale, 4.0);
  EXPECT_EQ(checker.color0, Rgb(0.9f));
  EXPECT_EQ(checker.color1, Rgb(0.1f, 0.2f, 0.3f));
  const CheckerTexture& plain = *find("plain").diffuse_texture;
  EXPECT_EQ(plain.mapping, TextureMapping::kUv);
  EXPECT_EQ(plain.scale, 8.0);
  EXPECT_FALSE(find("white").diffuse_texture.has_value());
}

TEST(TextureParsing, EveryBadTextureFieldIsNamed) {
  struct Case {
    json texture;
    std::string path, fragment;
  };
  const std::vector<Case> cases = {
      {{{"type", "marble"}},
       "materials.checker.diffuse_texture.type: ",
       "expected \"checker\" or \"image\""},
      {json::object(), "materials.checker.diffuse_texture.type: ", "missing required field"},
      {{{"type", "checker"}, {"mapping", "planar"}},
       "materials.checker.diffuse_texture.mapping: ",
       "\"uv\" or \"object\""},
      {{{"type", "checker"}, {"scale", 0}},
       "materials.checker.diffuse_texture.scale: ",
       "(0, 1e9]"},
      {{{"type", "checker"}, {"colors", {0.5}}},
       "materials.checker.diffuse_texture.colors: ",
       "two colours"},
      {{{"type", "checker"}, {"colors", {0.5, 1.5}}},
       "materials.checker.diffuse_texture.colors[1]: ",
       "[0, 1]"},
      {{{"type", "checker"}, {"sacle", 2}},
       "materials.checker.diffuse_texture.sacle: ",
       "did you mean \"scale\""},
  };
  for (const Case& c : cases) {
    json scene = MinimalScene();
    scene["materials"]["checker"] = CheckerMaterial(c.texture);
    EXPECT_TRUE(IsInvalidAt(scene, c.path, c.fragment)) << c.texture.dump();
  }
  json both = MinimalScene();
  both["materials"]["checker"] = CheckerMaterial({{"type", "checker"}});
  both["materials"]["checker"]["diffuse"] = 0.5;
  EXPECT_TRUE(IsInvalidAt(both, "materials.checker.diffuse_texture: ", "not both"));
}

TEST(TextureParsing, InlineUvsAreReadAndCheckedOnePerPosition) {
  json scene = MinimalScene();
  scene["materials"]["checker"] = CheckerMaterial({{"type", "checker"}});
  scene["objects"] = {InlineQuad({{0, 0}, {1, 0}, {1, 1}, {0, 1}})};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->meshes[0]->uvs.size(), 4u);
  EXPECT_EQ(parsed->meshes[0]->uvs[2], glm::vec2(1, 1));

  scene["objects"] = {InlineQuad({{0, 0}, {1, 0}, {1, 1}})};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].uvs: ", "4 [u, v] pairs"));
  scene["objects"] = {InlineQuad({{0, 0}, {1, 0}, {1, 1}, {0, 1, 2}})};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].uvs[3]: ", "[u, v]"));
  scene["objects"] = {InlineQuad({{0, 0}, {1, 0}, {1, "x"}, {0, 1}})};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].uvs[2][1]: "));
}

// The first UV set of an OBJ (vt) reaches the mesh, so a uv-mapped checker can use it; without
// vt the same material is refused when the scene is built.
TEST(TextureParsing, ObjTexCoordsAreImported) {
  TempDir dir;
  dir.Write("quad.obj",
            "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
            "vt 0 0\nvt 2 0\nvt 2 2\nvt 0 2\n"
            "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n");
  json scene = MinimalScene();
  scene["materials"]["checker"] = CheckerMaterial({{"type", "checker"}});
  scene["objects"] = {json{{"type", "mesh"}, {"file", "quad.obj"}, {"material", "checker"}}};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const MeshData& mesh = *parsed->meshes[0];
  ASSERT_EQ(mesh.uvs.size(), mesh.positions.size());
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    // vt = (p + 1) for these corners: each uv follows its own vertex.
    EXPECT_EQ(mesh.uvs[i], glm::vec2(mesh.positions[i].x + 1, mesh.positions[i].y + 1)) << i;
  }
  scene["objects"][0]["uvs"] = {{0, 0}};
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "objects[0].uvs: ", "only for inline meshes"));
}

TEST(TextureParsing, TextureFilteringIsConeUnlessTheSceneSaysPoint) {
  json scene = MinimalScene();
  scene["objects"] = {Sphere()};
  absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->defaults.texture_filtering, TextureFiltering::kCone);
  scene["render"] = {{"texture_filtering", "point"}};
  parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->defaults.texture_filtering, TextureFiltering::kPoint);
  scene["render"] = {{"texture_filtering", "mip"}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.texture_filtering: ", "\"cone\" or \"point\""));
}

}  // namespace
}  // namespace tilecast::testing
