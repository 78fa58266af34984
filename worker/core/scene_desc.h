// The validated, in-memory description of a scene: what the scene loader produces and what the
// renderer core builds its acceleration structures from. Plain data, no Embree, no JSON.
//
// Conventions: world coordinates are double precision (they are rebased relative to the camera
// before they become float, see render_scene.h); colours are linear RGB; angles are degrees.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <glm/glm.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/types/pixel_filter.h"

namespace tilecast {

using Rgb = glm::vec3;

struct CameraDesc {
  glm::dvec3 eye{0.0, 0.0, 5.0};
  glm::dvec3 look_at{0.0, 0.0, 0.0};
  glm::dvec3 up{0.0, 1.0, 0.0};
  double vfov_deg = 45.0;  // Vertical field of view, in (0, 180) degrees.
};

enum class LightType { kPoint, kDirectional, kSpot, kArea };

// Radiometry, in pbrt-v4's and Mitsuba 3's conventions (colour * intensity is the strength):
// - point, spot: radiant intensity I, so the irradiance at normal incidence is I / d^2;
// - directional: irradiance E at normal incidence;
// - area: emitted radiance L from its front side (the side edge_u x edge_v points to), so a
//   rectangle of area A seen along its normal from far away acts as a point of intensity L * A.
// Surfaces reflect with the BRDF of MaterialDesc: a diffuse plane under a point light has
// radiance rho / pi * I cos(theta) / d^2.
struct LightDesc {
  LightType type = LightType::kPoint;
  Rgb color{1.0f};
  float intensity = 1.0f;
  bool casts_shadows = true;
  glm::dvec3 position{0.0};              // point, spot: position; area: one corner.
  glm::dvec3 direction{0.0, -1.0, 0.0};  // directional: travel direction; spot: cone axis.
  double inner_angle_deg = 20.0;         // spot: full intensity inside this half-angle.
  double outer_angle_deg = 30.0;         // spot: zero outside this half-angle.
  glm::dvec3 edge_u{1.0, 0.0, 0.0};      // area: the rectangle is corner + a*edge_u + b*edge_v.
  glm::dvec3 edge_v{0.0, 0.0, 1.0};
  int samples = 16;  // area: shadow samples per shading point (stratified); rounded up to k*k.
};

// A procedural checkerboard of two reflectances, for a material's `diffuse`. kUv: cells of
// 1 / scale in the surface's (u, v) (mesh UVs; spheres: u = 0.5 + atan2(z, x) / (2 pi),
// v = acos(y) / pi of the unit offset from the centre, in world axes). kObject: cubes of edge
// 1 / scale in object space (the mesh file's coordinates; a sphere's offset from its centre),
// centred on the origin so that a plane through it, like a floor at y = 0, sits mid-cell and
// never flickers between two cells.
enum class TextureMapping { kUv, kObject };
struct CheckerTexture {
  TextureMapping mapping = TextureMapping::kUv;
  double scale = 8.0;  // Cells per unit of u and v, or per unit of length.
  Rgb color0{0.9f};    // The cell holding (0, 0) / the origin.
  Rgb color1{0.1f};
};

// An image for a material's diffuse reflectance, looked up at the surface's (u, v) through
// OpenImageIO's TextureSystem: converted once to linear values, mip-mapped, and filtered over
// each ray's cone footprint (worker/image/texture_images.h prepares it; the core only samples).
// Image coordinates: s = u * scale, t = 1 - v * scale (UVs have v up, as in OBJ and in
// assimp's glTF import; the image's top row is t = 0). On spheres t = v * scale, so the top row
// sits at the north pole (+y).
enum class TextureColorSpace { kSrgb, kLinear };
enum class TextureWrap { kRepeat, kClamp, kMirror };
struct ImageTexture {
  std::string name;  // For messages: "\"wood.png\"", or "mesh \"x.gltf\": embedded image *0".
  std::filesystem::path file;  // Resolved; empty when `encoded` holds the image.
  // The encoded file's bytes (PNG, JPEG, ...) of a texture embedded in a mesh file (a glTF data
  // URI or GLB buffer), and the extension that names its format (".png").
  std::shared_ptr<const std::string> encoded;
  std::string encoded_extension;
  // How the stored values encode reflectance: sRGB (8-bit colour images, glTF
  // baseColorTexture) or linear (data, float images).
  TextureColorSpace color_space = TextureColorSpace::kSrgb;
  TextureWrap wrap = TextureWrap::kRepeat;
  double scale = 1.0;  // Repeats of the image per unit of u and v.
  Rgb factor{1.0f};    // Multiplies the image (glTF baseColorFactor, MTL Kd with map_Kd).
  // Index into SceneDesc::texture_images, set by PrepareImageTextures.
  uint32_t prepared_index = ~0u;
};

// Filtered lookups of a scene's prepared images (implemented with OpenImageIO outside the
// core). Thread-safe: every render thread samples it at once.
class ImageTextureSampler {
 public:
  virtual ~ImageTextureSampler() = default;
  // The linear reflectance of image `index` at (s, t), averaged over an axis-aligned footprint
  // `width` image-widths across in s and t (0: the finest level, bilinear).
  virtual Rgb Sample(uint32_t index, double s, double t, double width_s, double width_t) const = 0;
};

// Whitted / COS 426 material. The BRDF is diffuse / pi (Lambert, `diffuse` is the reflectance
// rho in [0, 1]) plus specular * (shininess + 8) / (8 pi) * (n.h)^shininess (energy-normalised
// Blinn-Phong). Ambient is the one non-physical term: ambient light times `ambient`, added as
// radiance. Reflectivity and transparency weight the recursive rays;
// for a transparent material the transparency is split between reflection and refraction by the
// Fresnel equations (all of it reflects under total internal reflection).
struct MaterialDesc {
  std::string name;
  Rgb ambient{0.0f};
  Rgb diffuse{0.8f};
  Rgb specular{0.0f};
  float shininess = 32.0f;  // Blinn-Phong exponent.
  Rgb reflectivity{0.0f};
  Rgb transparency{0.0f};
  float ior = 1.5f;  // Index of refraction of the inside; the outside is 1.
  Rgb emission{0.0f};
  // Replace `diffuse` where set (at most one of them): the reflectance varies over the surface.
  std::optional<CheckerTexture> diffuse_texture;
  std::optional<ImageTexture> diffuse_image;

  bool IsTextured() const { return diffuse_texture.has_value() || diffuse_image.has_value(); }
  bool IsReflective() const { return reflectivity != Rgb(0.0f); }
  bool IsTransparent() const { return transparency != Rgb(0.0f); }
};

// A triangle mesh in its own object space, shared by every instance that places it.
struct MeshData {
  std::string name;  // File name (or generated name), used in error messages.
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // Empty, or one per position (smooth shading).
  std::vector<glm::vec2> uvs;      // Empty, or one per position (texture coordinates).
  std::vector<std::array<uint32_t, 3>> triangles;
  // One entry per triangle: index into SceneDesc::materials. May be empty when every instance
  // overrides the material.
  std::vector<uint32_t> triangle_materials;
};

struct SphereDesc {
  glm::dvec3 center{0.0};
  double radius = 1.0;
  uint32_t material = 0;
};

struct MeshInstanceDesc {
  uint32_t mesh = 0;  // Index into SceneDesc::meshes.
  glm::dmat4 object_to_world{1.0};
  std::optional<uint32_t> material;  // Overrides MeshData::triangle_materials when set.
};

// Embree build settings that trade build time and memory for trace speed and robustness.
enum class BuildQuality { kLow, kMedium, kHigh };
struct AccelOptions {
  BuildQuality build_quality = BuildQuality::kMedium;
  bool robust = false;   // RTC_SCENE_FLAG_ROBUST: watertight edges, ~3-14 % slower.
  bool compact = false;  // RTC_SCENE_FLAG_COMPACT: less memory, slower.
};

enum class TextureFiltering { kCone, kPoint };

struct RenderDefaults {
  int width = 640;
  int height = 480;
  int spp = 4;
  int max_depth = 5;
  // "render.filter"; the one-pixel box unless the scene names another. Validated.
  PixelFilter filter;
  // How textures are looked up: over the footprint of each ray's cone (kCone, the default: no
  // texture aliasing at any spp) or at the hit point alone (kPoint: aliasing that only more
  // samples per pixel average out).
  TextureFiltering texture_filtering = TextureFiltering::kCone;
};

struct SceneDesc {
  CameraDesc camera;
  RenderDefaults defaults;
  Rgb background{0.0f};
  Rgb ambient{0.0f};  // Ambient light intensity, multiplied by each material's ambient colour.
  std::vector<MaterialDesc> materials;
  std::vector<LightDesc> lights;
  std::vector<SphereDesc> spheres;  // World space, group transforms already applied.
  std::vector<std::shared_ptr<const MeshData>> meshes;
  std::vector<MeshInstanceDesc> mesh_instances;
  AccelOptions accel;
  // The images of the materials' diffuse_image textures, ready for lookups; set by
  // PrepareImageTextures (worker/image/texture_images.h), null in scenes without images.
  std::shared_ptr<const ImageTextureSampler> texture_images;

  // Whether some material has an image texture (then PrepareImageTextures has work to do).
  bool UsesImageTextures() const {
    for (const MaterialDesc& material : materials) {
      if (material.diffuse_image.has_value()) return true;
    }
    return false;
  }
};

}  // namespace tilecast
