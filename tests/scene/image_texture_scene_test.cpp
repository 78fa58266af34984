// Image textures from scene files and mesh files: the "image" diffuse_texture and its errors,
// base colour textures of glTF and MTL materials, the files a bundle carries for them, and
// textured assets rendered against an expectation computed here (the image decoded with the
// sRGB curve and interpolated bilinearly, at the UVs of the hit found by this file's own ray
// and triangle intersection).
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebuf.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>

#include "scene_test_util.h"
#include "worker/core/camera.h"
#include "worker/core/render.h"
#include "worker/image/texture_images.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

// Decoded (linear) RGB texels of an image, row 0 at the top.
struct LinearImage {
  int width = 0, height = 0;
  std::vector<float> rgb;

  static LinearImage Read(OIIO::ImageBuf& buffer) {
    LinearImage out;
    EXPECT_TRUE(buffer.read(0, 0, true, OIIO::TypeDesc::FLOAT)) << buffer.geterror();
    out.width = buffer.spec().width;
    out.height = buffer.spec().height;
    out.rgb.resize(size_t(out.width) * out.height * 3);
    OIIO::ROI roi = buffer.roi();
    roi.chbegin = 0;
    roi.chend = 3;
    buffer.get_pixels(roi, OIIO::TypeDesc::FLOAT, out.rgb.data());
    for (float& v : out.rgb) {
      v = v <= 0.04045f ? v / 12.92f : float(std::pow((v + 0.055) / 1.055, 2.4));
    }
    return out;
  }
  static LinearImage FromFile(const fs::path& path) {
    OIIO::ImageBuf buffer(path.string());
    return Read(buffer);
  }
  static LinearImage FromBytes(const std::string& bytes, const std::string& extension) {
    OIIO::Filesystem::IOMemReader memory(bytes.data(), bytes.size());
    OIIO::ImageBuf buffer("image" + extension, 0, 0, nullptr, nullptr, &memory);
    return Read(buffer);
  }

  // Bilinear at (s, t), texel centres at (i + 0.5) / width, repeating.
  double Sample(double s, double t, int channel) const {
    const double x = s * width - 0.5, y = t * height - 0.5;
    const double x0 = std::floor(x), y0 = std::floor(y), fx = x - x0, fy = y - y0;
    const auto at = [&](double xi, double yi) {
      const int64_t wx = ((int64_t(xi) % width) + width) % width;
      const int64_t wy = ((int64_t(yi) % height) + height) % height;
      return double(rgb[(size_t(wy) * width + size_t(wx)) * 3 + channel]);
    };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
           fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
  }
};

// A scene that shows one mesh file from `eye`, lit along the view direction with irradiance pi,
// so that a diffuse surface has radiance rho * cos(angle to the view axis); point-sampled
// textures, one sample per pixel.
json AssetScene(const std::string& mesh_file, glm::dvec3 eye, int size) {
  const glm::dvec3 towards = -glm::normalize(eye);
  return json{
      {"camera", {{"eye", {eye.x, eye.y, eye.z}}, {"look_at", {0, 0, 0}}, {"vfov_deg", 40}}},
      {"image", {{"width", size}, {"height", size}}},
      {"render", {{"spp", 1}, {"max_depth", 1}, {"texture_filtering", "point"}}},
      {"lights",
       {{{"type", "directional"},
         {"direction", {towards.x, towards.y, towards.z}},
         {"intensity", std::numbers::pi},
         {"casts_shadows", false}}}},
      {"objects", {{{"type", "mesh"}, {"file", mesh_file}}}}};
}

struct TriangleHit {
  double t, b1, b2;
};
std::optional<TriangleHit> IntersectTriangle(glm::dvec3 o, glm::dvec3 d, glm::dvec3 p0,
                                             glm::dvec3 p1, glm::dvec3 p2) {
  const glm::dvec3 e1 = p1 - p0, e2 = p2 - p0, pv = glm::cross(d, e2);
  const double det = glm::dot(e1, pv);
  if (std::abs(det) < 1e-12) return std::nullopt;
  const glm::dvec3 tv = o - p0, qv = glm::cross(tv, e1);
  const double b1 = glm::dot(tv, pv) / det, b2 = glm::dot(d, qv) / det;
  const double t = glm::dot(e2, qv) / det;
  if (b1 < 0 || b2 < 0 || b1 + b2 > 1 || t <= 0) return std::nullopt;
  return TriangleHit{t, b1, b2};
}

// Renders the scene and compares every pixel whose ray hits the mesh well inside a triangle
// with factor * image(s, t) * cos, s = u, t = 1 - v of the mesh's UVs. Returns how many pixels
// were compared.
int CompareWithTexture(const fs::path& scene_path, const LinearImage& image, Rgb factor,
                       const TempDir& dir) {
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(scene_path);
  EXPECT_TRUE(desc.ok()) << desc.status();
  if (!desc.ok()) return 0;
  const absl::Status prepared = PrepareImageTextures(&*desc, {dir.path() / "converted"});
  EXPECT_TRUE(prepared.ok()) << prepared;
  auto scene = BuildRenderScene(*desc);
  EXPECT_TRUE(scene.ok()) << scene.status();
  if (!scene.ok()) return 0;
  RenderSettings settings;
  settings.width = settings.height = desc->defaults.width;
  settings.spp = 1;
  settings.max_depth = 1;
  Image rendered(settings.width, settings.height);
  EXPECT_TRUE(RenderTile(**scene, settings, {0, 0, settings.width, settings.height}, nullptr,
                         rendered.rgba, nullptr)
                  .ok());
  const MeshData& mesh = *desc->meshes.at(0);
  const glm::dvec3 eye = desc->camera.eye;
  const Camera camera(desc->camera, settings.width, settings.height);
  int compared = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const glm::dvec3 d(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      std::optional<TriangleHit> best;
      size_t best_triangle = 0;
      for (size_t i = 0; i < mesh.triangles.size(); ++i) {
        const auto& tri = mesh.triangles[i];
        auto hit = IntersectTriangle(eye, d, glm::dvec3(mesh.positions[tri[0]]),
                                     glm::dvec3(mesh.positions[tri[1]]),
                                     glm::dvec3(mesh.positions[tri[2]]));
        if (hit && (!best || hit->t < best->t)) {
          best = hit;
          best_triangle = i;
        }
      }
      if (!best) continue;
      const double b0 = 1 - best->b1 - best->b2;
      if (std::min({b0, best->b1, best->b2}) < 0.02) continue;  // Edges: either side may win.
      const auto& tri = mesh.triangles[best_triangle];
      const glm::dvec2 uv = b0 * glm::dvec2(mesh.uvs[tri[0]]) +
                            best->b1 * glm::dvec2(mesh.uvs[tri[1]]) +
                            best->b2 * glm::dvec2(mesh.uvs[tri[2]]);
      const glm::dvec3 p0(mesh.positions[tri[0]]), p1(mesh.positions[tri[1]]),
          p2(mesh.positions[tri[2]]);
      const double cosine =
          std::abs(glm::dot(glm::normalize(glm::cross(p1 - p0, p2 - p0)), glm::normalize(eye)));
      for (int c = 0; c < 3; ++c) {
        const double expected = factor[c] * image.Sample(uv.x, 1 - uv.y, c) * cosine;
        EXPECT_NEAR(rendered.pixel(x, y)[c], expected, 3e-3 + 3e-3 * expected)
            << "pixel " << x << "," << y << " channel " << c << " uv " << uv.x << "," << uv.y;
      }
      ++compared;
    }
  }
  return compared;
}

TEST(ImageTextureScene, TheShippedCrateShowsItsImageUprightOnEveryFace) {
  // The crate's glTF UVs put the image's top row at the top of each side face; seen from the
  // front, right and above, the three faces must show it that way up (a flipped v would show
  // the arrow pointing down, and fail).
  TempDir dir;
  const fs::path meshes = SourceDir() / "scenes" / "meshes";
  for (const char* file : {"textured_crate.gltf", "textured_crate.bin", "textured_crate.png"}) {
    dir.Copy(meshes / file, fs::path("meshes") / file);
  }
  const fs::path scene =
      dir.Write("scene.json", AssetScene("meshes/textured_crate.gltf", {1.3, 1.0, 1.9}, 96).dump());
  const LinearImage image = LinearImage::FromFile(meshes / "textured_crate.png");
  EXPECT_GT(CompareWithTexture(scene, image, Rgb(0.9f), dir), 2500);

  // And the arrow itself, without the mesh's UVs: the front face (z = 0.5) seen head-on has
  // the image's top row at its top edge.
  const fs::path front =
      dir.Write("front.json", AssetScene("meshes/textured_crate.gltf", {0, 0, 3}, 64).dump());
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(front);
  ASSERT_TRUE(desc.ok()) << desc.status();
  ASSERT_TRUE(PrepareImageTextures(&*desc, {dir.path() / "converted"}).ok());
  auto built = BuildRenderScene(*desc);
  ASSERT_TRUE(built.ok()) << built.status();
  RenderSettings settings;
  settings.width = settings.height = 64;
  settings.spp = 1;  // At the pixel centre.
  settings.max_depth = 1;
  Image rendered(64, 64);
  ASSERT_TRUE(RenderTile(**built, settings, {0, 0, 64, 64}, nullptr, rendered.rgba, nullptr).ok());
  const Camera camera(desc->camera, 64, 64);
  int compared = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const glm::dvec3 d(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      const glm::dvec3 p = desc->camera.eye + ((0.5 - desc->camera.eye.z) / d.z) * d;  // z = 0.5.
      const double px = p.x, py = p.y;
      if (std::abs(px) > 0.48 || std::abs(py) > 0.48) continue;  // On the face, off its edges.
      for (int c = 0; c < 3; ++c) {
        const double expected = 0.9 * image.Sample(px + 0.5, 0.5 - py, c);
        EXPECT_NEAR(rendered.pixel(x, y)[c], expected, 3e-3 + 3e-3 * expected)
            << x << "," << y << " channel " << c;
      }
      ++compared;
    }
  }
  EXPECT_GT(compared, 1000);
}

TEST(ImageTextureScene, TheKhronosTexturedBoxRendersItsEmbeddedTexture) {
  TempDir dir;
  dir.Copy(SourceDir() / "tests/scene/fixtures/khronos_BoxTextured_embedded.gltf", "box.gltf");
  const fs::path scene =
      dir.Write("scene.json", AssetScene("box.gltf", {1.4, 1.1, 1.8}, 96).dump());
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(scene);
  ASSERT_TRUE(desc.ok()) << desc.status();
  const MaterialDesc* textured = nullptr;
  for (const MaterialDesc& m : desc->materials) {
    if (m.diffuse_image) textured = &m;
  }
  ASSERT_NE(textured, nullptr) << "baseColorTexture was not imported";
  const ImageTexture& texture = *textured->diffuse_image;
  ASSERT_NE(texture.encoded, nullptr) << "the texture is a data: URI, embedded";
  EXPECT_EQ(texture.encoded_extension, ".png");
  EXPECT_EQ(texture.encoded->size(), 2433u);  // The CesiumLogoFlat PNG.
  EXPECT_EQ(texture.color_space, TextureColorSpace::kSrgb);
  EXPECT_EQ(texture.wrap, TextureWrap::kRepeat);  // Sampler wrapS = wrapT = 10497 (REPEAT).
  EXPECT_EQ(texture.factor, Rgb(1.0f));           // No baseColorFactor.
  const LinearImage image = LinearImage::FromBytes(*texture.encoded, ".png");
  EXPECT_GT(CompareWithTexture(scene, image, Rgb(1.0f), dir), 2500);
}

TEST(ImageTextureScene, ImageFieldsAreReadWithTheirDefaults) {
  TempDir dir;
  dir.Write("textures/wood.png", "not decoded when parsing");
  json scene = MinimalScene();
  scene["materials"]["wood"] = {
      {"diffuse_texture", {{"type", "image"}, {"file", "textures/wood.png"}}}};
  scene["materials"]["tiled"] = {{"diffuse_texture",
                                  {{"type", "image"},
                                   {"file", "./textures/wood.png"},
                                   {"color_space", "linear"},
                                   {"wrap", "mirror"},
                                   {"scale", 4},
                                   {"factor", {0.5, 0.6, 0.7}}}}};
  scene["objects"] = {Sphere()};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const auto find = [&](const std::string& name) -> const ImageTexture& {
    for (const MaterialDesc& m : parsed->materials) {
      if (m.name == name && m.diffuse_image) return *m.diffuse_image;
    }
    throw std::runtime_error(name);
  };
  const ImageTexture& wood = find("wood");
  EXPECT_EQ(wood.file, fs::canonical(dir.path() / "textures/wood.png"));
  EXPECT_EQ(wood.name, "\"textures/wood.png\"");
  EXPECT_EQ(wood.color_space, TextureColorSpace::kSrgb);
  EXPECT_EQ(wood.wrap, TextureWrap::kRepeat);
  EXPECT_EQ(wood.scale, 1.0);
  EXPECT_EQ(wood.factor, Rgb(1.0f));
  const ImageTexture& tiled = find("tiled");
  EXPECT_EQ(tiled.file, wood.file);
  EXPECT_EQ(tiled.color_space, TextureColorSpace::kLinear);
  EXPECT_EQ(tiled.wrap, TextureWrap::kMirror);
  EXPECT_EQ(tiled.scale, 4.0);
  EXPECT_EQ(tiled.factor, Rgb(0.5f, 0.6f, 0.7f));
}

TEST(ImageTextureScene, EveryBadImageFieldIsNamed) {
  TempDir dir;
  dir.Write("wood.png", "x");
  struct Case {
    json texture;
    absl::StatusCode code;
    std::string path, fragment;
  };
  const std::string at = "materials.wood.diffuse_texture.";
  const std::vector<Case> cases = {
      {{{"type", "image"}},
       absl::StatusCode::kInvalidArgument,
       at + "file: ",
       "missing required field"},
      {{{"type", "image"}, {"file", "absent.png"}},
       absl::StatusCode::kNotFound,
       at + "file: ",
       "\"absent.png\": file not found"},
      {{{"type", "image"}, {"file", "../wood.png"}},
       absl::StatusCode::kInvalidArgument,
       at + "file: ",
       "must be a relative path inside the scene's folder"},
      {{{"type", "image"}, {"file", "wood.png"}, {"fiel", "wood.png"}},
       absl::StatusCode::kInvalidArgument,
       at + "fiel: ",
       "unknown key"},
      {{{"type", "image"}, {"file", "wood.png"}, {"mapping", "uv"}},
       absl::StatusCode::kInvalidArgument,
       at + "mapping: ",
       "unknown key"},
      {{{"type", "image"}, {"file", "wood.png"}, {"color_space", "rec709"}},
       absl::StatusCode::kInvalidArgument,
       at + "color_space: ",
       "\"srgb\" or \"linear\""},
      {{{"type", "image"}, {"file", "wood.png"}, {"wrap", "tile"}},
       absl::StatusCode::kInvalidArgument,
       at + "wrap: ",
       "\"repeat\", \"clamp\" or \"mirror\""},
      {{{"type", "image"}, {"file", "wood.png"}, {"scale", 0}},
       absl::StatusCode::kInvalidArgument,
       at + "scale: ",
       "(0, 1e9]"},
      {{{"type", "image"}, {"file", "wood.png"}, {"factor", 2}},
       absl::StatusCode::kInvalidArgument,
       at + "factor: ",
       "[0, 1]"},
      {{{"type", "photo"}, {"file", "wood.png"}},
       absl::StatusCode::kInvalidArgument,
       at + "type: ",
       "expected \"checker\" or \"image\""},
  };
  for (const Case& c : cases) {
    json scene = MinimalScene();
    scene["materials"]["wood"] = {{"diffuse_texture", c.texture}};
    scene["objects"] = {Sphere()};
    const absl::StatusOr<SceneDesc> parsed = Parse(scene, dir.path());
    ASSERT_FALSE(parsed.ok()) << c.texture.dump();
    EXPECT_EQ(parsed.status().code(), c.code) << parsed.status();
    EXPECT_TRUE(absl::StartsWith(parsed.status().message(), c.path)) << parsed.status();
    EXPECT_TRUE(absl::StrContains(parsed.status().message(), c.fragment)) << parsed.status();
  }
}

// A one-quad OBJ whose MTL gives its material a map_Kd texture.
void WriteTexturedObj(const TempDir& dir, const std::string& map_kd_line) {
  dir.Write("meshes/quad.obj",
            "mtllib quad.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl painted\nf 1/1 2/2 3/3 4/4\n");
  dir.Write("meshes/quad.mtl", "newmtl painted\nKd 0.5 0.6 0.7\n" + map_kd_line + "\n");
}

TEST(ImageTextureScene, MtlMapKdIsTheMaterialsImageAndTravelsInTheBundle) {
  TempDir dir;
  WriteTexturedObj(dir, "map_Kd -s 1 1 1 textures/paint.png");
  dir.Write("meshes/textures/paint.png", "x");
  dir.Write("floor.png", "x");
  json scene = MinimalScene();
  scene["materials"]["floor"] = {{"diffuse_texture", {{"type", "image"}, {"file", "floor.png"}}}};
  scene["objects"] = {{{"type", "mesh"}, {"file", "meshes/quad.obj"}}};
  dir.Write("scene.json", scene.dump());

  const absl::StatusOr<std::vector<std::string>> files =
      ListSceneDependencies(dir.path() / "scene.json");
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_EQ(*files, (std::vector<std::string>{"floor.png", "meshes/quad.mtl", "meshes/quad.obj",
                                              "meshes/textures/paint.png"}));

  const absl::StatusOr<SceneDesc> loaded = LoadSceneFile(dir.path() / "scene.json");
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  const MaterialDesc* painted = nullptr;
  for (const MaterialDesc& m : loaded->materials) {
    if (m.name == "meshes/quad.obj:painted") painted = &m;
  }
  ASSERT_NE(painted, nullptr);
  ASSERT_TRUE(painted->diffuse_image.has_value());
  EXPECT_EQ(painted->diffuse_image->file, fs::canonical(dir.path() / "meshes/textures/paint.png"));
  EXPECT_EQ(painted->diffuse_image->factor, Rgb(0.5f, 0.6f, 0.7f));  // Kd times the image.
  EXPECT_EQ(painted->diffuse_image->color_space, TextureColorSpace::kSrgb);
}

TEST(ImageTextureScene, AMissingTextureOfAMeshFileIsNotFoundAtSubmitAndAtLoad) {
  TempDir dir;
  WriteTexturedObj(dir, "map_Kd absent.png");
  json scene = MinimalScene();
  scene["objects"] = {{{"type", "mesh"}, {"file", "meshes/quad.obj"}}};
  dir.Write("scene.json", scene.dump());
  const auto listed = ListSceneDependencies(dir.path() / "scene.json");
  EXPECT_EQ(listed.status().code(), absl::StatusCode::kNotFound) << listed.status();
  EXPECT_TRUE(absl::StrContains(listed.status().message(),
                                "mesh \"meshes/quad.obj\": texture image \"absent.png\" named in "
                                "meshes/quad.mtl: file not found"))
      << listed.status();
  const auto loaded = LoadSceneFile(dir.path() / "scene.json");
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kNotFound) << loaded.status();
  EXPECT_TRUE(absl::StrContains(loaded.status().message(),
                                "material \"meshes/quad.obj:painted\": texture image "
                                "\"absent.png\": file not found"))
      << loaded.status();
}

TEST(ImageTextureScene, ATextureOnAnotherUvSetIsRefusedNamingIt) {
  // The Khronos box with its baseColorTexture moved to TEXCOORD_1 (which it does not have):
  // tilecast imports the first UV set only, and says so rather than texturing with it.
  TempDir dir;
  std::ifstream in(SourceDir() / "tests/scene/fixtures/khronos_BoxTextured_embedded.gltf");
  json gltf = json::parse(in);
  gltf["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["texCoord"] = 1;
  dir.Write("box.gltf", gltf.dump());
  dir.Write("scene.json", AssetScene("box.gltf", {2, 2, 2}, 8).dump());
  const auto loaded = LoadSceneFile(dir.path() / "scene.json");
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kInvalidArgument) << loaded.status();
  EXPECT_TRUE(absl::StrContains(loaded.status().message(),
                                "its base colour texture reads UV set 1 (TEXCOORD_1); tilecast "
                                "reads TEXCOORD_0 only"))
      << loaded.status();
}

}  // namespace
}  // namespace tilecast::testing
