// A scene ready to trace: geometry rebased around the camera, converted to float, and built
// into one Embree BVH. Immutable after BuildRenderScene; shared by all render threads.
#pragma once

#include <array>
#include <cmath>
#include <glm/glm.hpp>
#include <memory>
#include <optional>
#include <vector>

#include "worker/core/embree_accelerator.h"
#include "worker/core/render.h"
#include "worker/core/scene_desc.h"
#include "worker/core/texture.h"

namespace tilecast {

// A light in render space (camera-relative, float).
struct RenderLight {
  LightType type = LightType::kPoint;
  // colour * intensity, times the rectangle's area for an area light (whose intensity is its
  // emitted radiance): the radiant intensity along the light's normal, which divided by d^2 is
  // the irradiance it gives at normal incidence (for a directional light: the irradiance).
  Rgb strength{1.0f};
  bool casts_shadows = true;
  glm::vec3 position{0.0f};  // Point, spot; area: corner.
  // The same in double: shading points on spheres (known in double, relative to the centre)
  // take light vectors from it, since a float position far from the camera is coarse (8 units
  // at 1e8).
  glm::dvec3 exact_position{0.0};
  glm::vec3 direction{0.0f};  // Normalised. Directional: travel direction; spot: cone axis.
  float cos_inner = 1.0f;     // Spot cone.
  float cos_outer = 1.0f;
  glm::vec3 edge_u{0.0f};  // Area rectangle.
  glm::vec3 edge_v{0.0f};
  glm::vec3 normal{0.0f};  // Area: front-side unit normal (edge_u x edge_v).
  int samples = 1;         // Area: shadow samples per shading point.
};

// Everything the shading code needs to know about a ray's hit point.
struct SurfacePoint {
  static constexpr uint32_t kNoSphere = ~0u;

  SurfacePoint()
      : position(0.0f),
        position_error(0.0f),
        geometric_normal(0.0f, 0.0f, 1.0f),
        shading_normal(0.0f, 0.0f, 1.0f),
        material(0),
        sphere(kNoSphere),
        sphere_offset(0.0) {}
  // A point that RenderScene::Surface is about to write: nothing is initialised. Surface writes
  // every field that shading reads for the hit's kind (sphere_offset only on spheres, the
  // texture's lattice only with a texture), and the ray caster clears nothing per secondary
  // ray (152 bytes of `rep stos`, 2 % of the Whitted render).
  struct ForOverwrite {};
  explicit SurfacePoint(ForOverwrite) : texture(TextureSite::ForOverwrite{}) {}

  glm::vec3 position;
  glm::vec3 position_error;    // Conservative absolute error bound per component.
  glm::vec3 geometric_normal;  // Unit, outward (front side).
  glm::vec3 shading_normal;    // Unit, same hemisphere as geometric_normal.
  uint32_t material;
  // Sphere hits: the sphere, and the hit point relative to its centre in double (on the
  // sphere, radius * outward normal). Exact whatever the distance from the camera, where
  // `position` is only good to ulp(distance): light vectors and the origins of shadow and
  // secondary rays leaving a sphere are computed from it. kNoSphere for triangles.
  uint32_t sphere;
  glm::dvec3 sphere_offset;
  // Where the hit is in its material's texture (MaterialDesc::diffuse_texture or
  // diffuse_image); both pointers are null for untextured materials, whose hits pay nothing
  // more. The ray caster evaluates it over its ray cone's footprint.
  TextureSite texture;
};

// Which optional features the scene uses; the ray caster skips the others entirely.
struct SceneFeatures {
  bool reflection = false;   // Some material reflects.
  bool refraction = false;   // Some material is transparent.
  bool shadow_rays = false;  // Some light casts shadows.
  bool textures = false;     // Some material has a texture.
};

class RenderScene {
  struct Mesh;  // Private; named here for MeshHitParts.
  struct Instance;

 public:
  // Use BuildRenderScene (render.h).
  static absl::StatusOr<std::shared_ptr<const RenderScene>> Build(const SceneDesc& desc);

  const CameraDesc& camera() const { return camera_; }
  const std::vector<MaterialDesc>& materials() const { return materials_; }
  const std::vector<RenderLight>& lights() const { return lights_; }
  const SceneFeatures& features() const { return features_; }
  TextureFiltering texture_filtering() const { return texture_filtering_; }
  // Lookups of the scene's image textures (null without them).
  const ImageTextureSampler* texture_images() const { return texture_images_.get(); }
  Rgb background() const { return background_; }
  Rgb ambient() const { return ambient_; }
  // World position of the render-space origin (the camera's eye): render = world - origin.
  glm::dvec3 world_origin() const { return world_origin_; }
  const EmbreeAccelerator& accelerator() const { return *accelerator_; }
  int64_t bvh_bytes() const { return accelerator_->bvh_bytes(); }
  int64_t triangle_count() const { return triangle_count_; }
  // How the meshes were laid out: placed-once meshes flattened into the top-level BVH, and
  // placements of meshes used several times (instances of a shared BVH). Lets tests and
  // benchmarks know which code path a scene exercises.
  size_t top_mesh_count() const { return top_meshes_.size(); }
  size_t instance_count() const { return instances_.size(); }

  // Recomputes the hit point from the primitive (never from origin + t*dir) with its error
  // bound, and the normals. `origin`: the one the ray was traced with (a ray leaving a sphere).
  // Written through a pointer rather than returned: the hot path then stores each field once.
  void Surface(const RayHit& hit, const Ray& ray, SurfacePoint* surface,
               const SphereOrigin* origin = nullptr) const;
  SurfacePoint Surface(const RayHit& hit, const Ray& ray,
                       const SphereOrigin* origin = nullptr) const {
    SurfacePoint surface;
    Surface(hit, ray, &surface, origin);
    return surface;
  }
  // The material of a hit, without its surface: all that shading reads in a scene whose
  // colours are emission and ambient only (RayCaster: no lights and no bounces).
  uint32_t HitMaterial(const RayHit& hit) const {
    switch (hit.kind) {
      case RayHit::Kind::kSphere:
        return sphere_materials_[hit.primitive];
      case RayHit::Kind::kTopMesh:
        return TriangleMaterial(top_meshes_[hit.geometry], nullptr, hit.primitive);
      case RayHit::Kind::kInstancedMesh:
        break;
    }
    const Instance& instance = instances_[hit.geometry];
    return TriangleMaterial(instanced_meshes_[instance.mesh], &instance, hit.primitive);
  }
  // A mesh hit's surface in two steps, so that a packet of hits can take the square roots and
  // divisions of its normals lane by lane in SIMD between them (Surface does both at once):
  // StartSurface rebuilds the hit point and the unnormalised normals (false for a sphere hit,
  // which it leaves alone); FinishSurface normalises them with NormalizingScale of each squared
  // length, computed by the caller, and fills `surface` exactly as Surface does.
  struct MeshHitParts {
    glm::vec3 position, error;
    glm::vec3 geometric, shading;  // Not unit length; shading is zero without vertex normals.
    float geometric_length2, shading_length2;  // glm::dot of each with itself.
    uint32_t material;
    float b1, b2;
    uint32_t triangle;
    const Mesh* mesh;
    const Instance* instance;
  };
  bool StartSurface(const RayHit& hit, MeshHitParts* parts) const {
    return StartSurface(hit.kind, hit.geometry, hit.primitive, hit.u, hit.v, parts);
  }
  // The same for a hit given by its fields, as a packet's lanes hand them over from
  // PacketHits' arrays: a RayHit assembled on the stack for the call and read back at once cost
  // every camera hit a store-forwarding stall (its u and v loaded as one 8-byte word over the
  // two 4-byte stores that had just written them).
  bool StartSurface(RayHit::Kind kind, uint32_t geometry, uint32_t primitive, float u, float v,
                    MeshHitParts* parts) const;
  void FinishSurface(const MeshHitParts& parts, float geometric_scale, float shading_scale,
                     const Ray& ray, SurfacePoint* surface) const;
  // 1 / |v| from |v|^2, as glm::normalize scales by it.
  static float NormalizingScale(float length2) { return 1.0f / std::sqrt(length2); }
  // Sphere `index` in render space (centre in double).
  const SphereView& sphere(uint32_t index) const { return spheres_[index]; }

 private:
  struct Mesh {                        // Float geometry in the space its BVH was built in.
    std::vector<glm::vec3> positions;  // Padded by one element for Embree's vector loads.
    size_t vertex_count = 0;
    std::vector<glm::vec3> normals;  // Empty, or one per vertex; not unit length in general.
    std::vector<std::array<uint32_t, 3>> triangles;
    std::vector<uint32_t> triangle_materials;
    // Where the mesh came from: its object-space positions and UVs, read only to evaluate
    // textures (the positions above may already be in render space).
    std::shared_ptr<const MeshData> source;
  };
  struct Instance {
    uint32_t mesh = 0;  // Index into instanced_meshes_.
    glm::mat4 object_to_render{1.0f};
    glm::mat3 normal_to_render{1.0f};  // Inverse transpose of the linear part.
    std::optional<uint32_t> material;
  };

  RenderScene() = default;
  // Where a mesh hit (barycentrics b1, b2 of `triangle`) is in the cells of a texture mapped
  // by `mapping` with `scale` cells per unit; the caller says which texture.
  TextureSite MeshTextureSite(TextureMapping mapping, double scale, const Mesh& mesh,
                              const Instance* instance, uint32_t triangle, float b1,
                              float b2) const;
  // StartSurface for a triangle hit; `instance` is null for a placed-once mesh (kInstanced
  // false).
  template <bool kInstanced>
  void StartMeshSurface(const Mesh& mesh, const Instance* instance, uint32_t triangle, float b1,
                        float b2, MeshHitParts* parts) const;
  // A triangle's material; `instance` (null for a placed-once mesh) may override the mesh's.
  static uint32_t TriangleMaterial(const Mesh& mesh, const Instance* instance, uint32_t triangle) {
    return instance != nullptr && instance->material ? *instance->material
                                                     : mesh.triangle_materials[triangle];
  }
  // surface->texture of a textured material's mesh hit (out of line: most scenes have none).
  [[gnu::noinline]] void MeshTexture(const Mesh& mesh, const Instance* instance, uint32_t triangle,
                                     float b1, float b2, SurfacePoint* surface) const;
  void SphereSurface(const RayHit& hit, const Ray& ray, const SphereOrigin* origin,
                     SurfacePoint* surface) const;

  CameraDesc camera_;
  glm::dvec3 world_origin_{0.0};
  std::vector<MaterialDesc> materials_;
  std::vector<RenderLight> lights_;
  SceneFeatures features_;
  TextureFiltering texture_filtering_ = TextureFiltering::kCone;
  std::shared_ptr<const ImageTextureSampler> texture_images_;
  Rgb background_{0.0f};
  Rgb ambient_{0.0f};
  std::vector<SphereView> spheres_;
  std::vector<uint32_t> sphere_materials_;
  std::vector<Mesh> top_meshes_;
  std::vector<Mesh> instanced_meshes_;
  std::vector<Instance> instances_;
  int64_t triangle_count_ = 0;
  std::unique_ptr<EmbreeAccelerator> accelerator_;
};

}  // namespace tilecast
