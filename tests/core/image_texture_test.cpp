// Image textures (worker/image/texture_images.h) against an independent expectation: PNG files
// written here, decoded with the sRGB curve and interpolated bilinearly in this file, give the
// radiance of a quad lit so that a diffuse surface facing the light has radiance rho.
#include <OpenImageIO/imagebuf.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "tests/core/test_scenes.h"
#include "worker/core/camera.h"
#include "worker/image/texture_images.h"

namespace tilecast {
namespace {

namespace fs = std::filesystem;
using testing::AddMaterial;
using testing::Build;
using testing::RenderWhole;
using testing::Settings;

class TempFolder {
 public:
  TempFolder() {
    path_ = fs::temp_directory_path() /
            ("tilecast-image-texture-test-" +
             std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempFolder() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// An 8-bit RGB PNG of `width` x `height` texels, row 0 at the top.
struct Texels {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;  // Row-major, 3 per texel.
  unsigned char at(int x, int y, int c) const { return rgb[(size_t(y) * width + x) * 3 + c]; }
};

void WritePng(const fs::path& path, const Texels& texels) {
  OIIO::ImageBuf image(OIIO::ImageSpec(texels.width, texels.height, 3, OIIO::TypeDesc::UINT8),
                       const_cast<unsigned char*>(texels.rgb.data()));
  ASSERT_TRUE(image.write(path.string())) << image.geterror();
}

double DecodeSrgb(unsigned char code) {
  const double c = code / 255.0;
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// Bilinear interpolation of the decoded texels at (s, t), texel centres at (i + 0.5) / width,
// repeating.
double Bilinear(const Texels& texels, double s, double t, int channel) {
  const double x = s * texels.width - 0.5, y = t * texels.height - 0.5;
  const double x0 = std::floor(x), y0 = std::floor(y);
  const double fx = x - x0, fy = y - y0;
  const auto texel = [&](double xi, double yi) {
    const int wx = int(((int64_t(xi) % texels.width) + texels.width) % texels.width);
    const int wy = int(((int64_t(yi) % texels.height) + texels.height) % texels.height);
    return DecodeSrgb(texels.at(wx, wy, channel));
  };
  return (1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0)) +
         fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1));
}

// A 2 x 2 quad at z = 0 with uvs over [0, 1]^2 (v up), lit so that radiance = reflectance, seen
// head-on from z = 3.
SceneDesc QuadScene(const fs::path& image_file, TextureFiltering filtering, double eye_z = 3) {
  SceneDesc desc;
  desc.camera.eye = {0, 0, eye_z};
  desc.camera.look_at = {0, 0, 0};
  desc.camera.vfov_deg = 45;
  desc.defaults.texture_filtering = filtering;
  auto quad = std::make_shared<MeshData>();
  quad->name = "quad";
  quad->positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  quad->uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  quad->triangles = {{0, 1, 2}, {0, 2, 3}};
  MaterialDesc material;
  material.name = "pictured";
  material.diffuse = Rgb(0.5f);  // Must not show: the image replaces it.
  ImageTexture texture;
  texture.name = image_file.filename().string();
  texture.file = image_file;
  material.diffuse_image = texture;
  testing::AddMesh(desc, quad, glm::dmat4(1.0), AddMaterial(desc, material));
  LightDesc sun;
  sun.type = LightType::kDirectional;
  sun.direction = {0, 0, -1};
  sun.intensity = float(std::numbers::pi);
  sun.casts_shadows = false;
  desc.lights.push_back(sun);
  return desc;
}

TEST(ImageTexture, QuadShowsItsTexelsDecodedFromSrgbAndInterpolated) {
  TempFolder folder;
  Texels texels{5, 3, {}};
  for (int y = 0; y < texels.height; ++y) {
    for (int x = 0; x < texels.width; ++x) {
      texels.rgb.push_back((unsigned char)(20 + 50 * x));
      texels.rgb.push_back((unsigned char)(240 - 90 * y));
      texels.rgb.push_back((unsigned char)(x == y ? 255 : 10));
    }
  }
  WritePng(folder.path() / "texels.png", texels);
  SceneDesc desc = QuadScene(folder.path() / "texels.png", TextureFiltering::kPoint);
  ASSERT_TRUE(PrepareImageTextures(&desc, {folder.path() / "converted"}).ok());
  const RenderSettings settings = Settings(60, 60);
  const Image image = RenderWhole(*Build(desc), settings);

  const Camera camera(desc.camera, settings.width, settings.height);
  int checked = 0;
  double worst = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const glm::dvec3 dir(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      const glm::dvec3 p = desc.camera.eye + (-desc.camera.eye.z / dir.z) * dir;
      if (std::abs(p.x) > 0.99 || std::abs(p.y) > 0.99) continue;
      const double u = (p.x + 1) / 2, v = (p.y + 1) / 2;
      for (int c = 0; c < 3; ++c) {
        const double expected = Bilinear(texels, u, 1 - v, c);  // The top row is at v = 1.
        // Half floats: 11 significant bits.
        EXPECT_NEAR(image.pixel(x, y)[c], expected, 2e-3 * std::max(expected, 0.05))
            << x << "," << y << " channel " << c;
        worst = std::max(worst, std::abs(image.pixel(x, y)[c] - expected));
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
  RecordProperty("worst_abs_error", std::to_string(worst));
}

TEST(ImageTexture, ConesPickCoarseMipLevelsThatAverageInLinearLight) {
  // A 60 x 60 checkerboard of single black and white texels, seen from so far that one pixel
  // covers about 7.5 x 7.5 of them. Averaged in linear light the quad is 0.5 everywhere
  // (averaging the sRGB codes would give 0.21); point sampled it is the finest level's bilinear
  // value at the hit, whatever the footprint. (Not 64: pixel centres would then hit texel
  // corners, where the finest level's bilinear value is 0.5 too, and a renderer ignoring the
  // mip levels would pass.)
  TempFolder folder;
  Texels texels{60, 60, {}};
  for (int y = 0; y < 60; ++y) {
    for (int x = 0; x < 60; ++x) {
      const unsigned char code = (x + y) % 2 == 0 ? 255 : 0;
      texels.rgb.insert(texels.rgb.end(), {code, code, code});
    }
  }
  WritePng(folder.path() / "fine_checker.png", texels);
  // At z = 3 with vfov 45 the frame is 2.49 wide: 8 pixels cover the 2-wide quad at 10 x 10.
  const RenderSettings settings = Settings(10, 10);
  const auto render = [&](TextureFiltering filtering) {
    SceneDesc desc = QuadScene(folder.path() / "fine_checker.png", filtering);
    EXPECT_TRUE(PrepareImageTextures(&desc, {folder.path() / "converted"}).ok());
    return RenderWhole(*Build(desc), settings);
  };
  const Image cone = render(TextureFiltering::kCone);
  const Image point = render(TextureFiltering::kPoint);
  const Camera camera(QuadScene({}, TextureFiltering::kCone).camera, settings.width,
                      settings.height);
  int checked = 0;
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      const glm::dvec3 dir(camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f).dir);
      const glm::dvec3 p = glm::dvec3(0, 0, 3) + (-3.0 / dir.z) * dir;
      if (std::abs(p.x) > 0.85 || std::abs(p.y) > 0.85) continue;
      EXPECT_NEAR(cone.pixel(x, y)[0], 0.5, 0.03) << x << "," << y;
      const double u = (p.x + 1) / 2, v = (p.y + 1) / 2;
      EXPECT_NEAR(point.pixel(x, y)[0], Bilinear(texels, u, 1 - v, 0), 2e-3) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GE(checked, 36);
}

TEST(ImageTexture, TheSameImageConvertsOnceAndIsNamedByItsTexels) {
  TempFolder folder;
  Texels texels{2, 2, {255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255}};
  WritePng(folder.path() / "a.png", texels);
  WritePng(folder.path() / "copy_of_a.png", texels);
  const fs::path converted = folder.path() / "converted";
  SceneDesc first = QuadScene(folder.path() / "a.png", TextureFiltering::kCone);
  ASSERT_TRUE(PrepareImageTextures(&first, {converted}).ok());
  SceneDesc second = QuadScene(folder.path() / "copy_of_a.png", TextureFiltering::kCone);
  ASSERT_TRUE(PrepareImageTextures(&second, {converted}).ok());
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(converted)) files.push_back(entry.path());
  ASSERT_EQ(files.size(), 1u);
  EXPECT_EQ(files[0].extension(), ".exr");
  EXPECT_EQ(files[0].stem().string().size(), 40u) << "SHA-1 of the texels: " << files[0];
}

TEST(ImageTexture, MissingUnreadableAndUnpreparedImagesAreClearErrors) {
  TempFolder folder;
  SceneDesc missing = QuadScene(folder.path() / "absent.png", TextureFiltering::kCone);
  absl::Status status = PrepareImageTextures(&missing, {folder.path() / "converted"});
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound) << status;
  EXPECT_EQ(status.message(), "material \"pictured\": image texture absent.png: file not found");

  std::ofstream(folder.path() / "not_an_image.png") << "this is text, not a PNG\n";
  SceneDesc unreadable = QuadScene(folder.path() / "not_an_image.png", TextureFiltering::kCone);
  status = PrepareImageTextures(&unreadable, {folder.path() / "converted"});
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_TRUE(absl::StartsWith(status.message(),
                               "material \"pictured\": image texture not_an_image.png: not an "
                               "image OpenImageIO can read"))
      << status;

  // A float image is taken as stored ("linear"), so it may hold what no reflectance can.
  OIIO::ImageBuf bright(OIIO::ImageSpec(2, 1, 3, OIIO::TypeDesc::FLOAT));
  const float values[6] = {0.5f, 0.5f, 0.5f, 0.25f, 3.5f, 0.25f};
  bright.set_pixels(OIIO::ROI::All(), OIIO::TypeDesc::FLOAT, values);
  ASSERT_TRUE(bright.write((folder.path() / "bright.exr").string())) << bright.geterror();
  SceneDesc too_bright = QuadScene(folder.path() / "bright.exr", TextureFiltering::kCone);
  too_bright.materials[0].diffuse_image->color_space = TextureColorSpace::kLinear;
  status = PrepareImageTextures(&too_bright, {folder.path() / "converted"});
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_EQ(status.message(),
            "material \"pictured\": image texture bright.exr: texel (1, 0) is 3.5; texels are "
            "reflectances in [0, 1]");

  const SceneDesc unprepared = QuadScene(folder.path() / "absent.png", TextureFiltering::kCone);
  const auto built = BuildRenderScene(unprepared);
  EXPECT_EQ(built.status().code(), absl::StatusCode::kFailedPrecondition) << built.status();
  EXPECT_TRUE(absl::StrContains(built.status().message(), "was not prepared")) << built.status();
}

TEST(ImageTexture, ScenesWithoutImagesAreLeftAlone) {
  SceneDesc desc;
  desc.materials.push_back(testing::Diffuse(Rgb(0.5f)));
  ASSERT_TRUE(PrepareImageTextures(&desc, {"/nonexistent/never/created"}).ok());
  EXPECT_EQ(desc.texture_images, nullptr);
  EXPECT_FALSE(fs::exists("/nonexistent/never/created"));
}

}  // namespace
}  // namespace tilecast
