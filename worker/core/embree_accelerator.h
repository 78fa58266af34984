// The only module that talks to Embree: one device per process; per scene, one committed BVH
// per kind of geometry (meshes, spheres, instances), traced as Embree traces one mixed scene.
// Queries are const and thread-safe: any number of render threads trace one accelerator.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <glm/glm.hpp>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "worker/core/scene_desc.h"

// Embree's packet type, named (not defined) so that only embree_accelerator.cpp sees Embree.
struct RTCRayHit8;

namespace tilecast {

struct Ray {
  glm::vec3 origin{0.0f};
  float t_near = 0.0f;
  glm::vec3 dir{0.0f, 0.0f, -1.0f};
  float t_far = std::numeric_limits<float>::infinity();
};

// kPacketSize rays lane by lane (structure of arrays, as Embree's packets and SIMD code want
// them). Trivially constructible: whoever fills one writes every lane it traces.
struct RayPacket {
  static constexpr int kSize = 8;
  float org_x[kSize], org_y[kSize], org_z[kSize];
  float dir_x[kSize], dir_y[kSize], dir_z[kSize];
  float t_near[kSize], t_far[kSize];
  Ray ray(int i) const {
    Ray r;
    r.origin = glm::vec3(org_x[i], org_y[i], org_z[i]);
    r.t_near = t_near[i];
    r.dir = glm::vec3(dir_x[i], dir_y[i], dir_z[i]);
    r.t_far = t_far[i];
    return r;
  }
};

// What a closest-hit query found, decoded from Embree's geometry/instance ids.
struct RayHit {
  enum class Kind : uint8_t { kSphere, kTopMesh, kInstancedMesh };
  Kind kind = Kind::kSphere;
  uint32_t geometry = 0;   // Sphere: 0; top mesh: its index; instanced mesh: the instance index.
  uint32_t primitive = 0;  // Sphere index or triangle index.
  float t = 0.0f;
  // Triangles: the barycentrics of vertices 1 and 2. Spheres: the bits of t in double as the
  // intersection callback solved it (SphereHitExactT), so that shading need not solve again.
  float u = 0.0f;
  float v = 0.0f;
};

// The halves of a double, as a sphere's hit carries it in u and v (Embree copies them as bits).
inline std::array<float, 2> SplitSphereHitT(double t) {
  return std::bit_cast<std::array<float, 2>>(t);
}
inline double SphereHitExactT(const RayHit& hit) {
  return std::bit_cast<double>(std::array<float, 2>{hit.u, hit.v});
}

// Geometry handed to the accelerator. The arrays must outlive it: Embree reads them in place
// (shared buffers), so the BVH costs no second copy of the vertices.
struct TriangleMeshView {
  std::span<const glm::vec3> positions;
  std::span<const std::array<uint32_t, 3>> triangles;
};
struct SphereView {
  glm::dvec3 center;  // Render space (camera-relative), double precision.
  double radius;
};

// Where a ray leaving a sphere starts, exactly: `offset` from the centre of spheres[sphere], in
// double. Render-space float origins are only good to ulp(distance from the camera) (8 units
// at 1e8), too coarse to shade a unit sphere there or to leave it without hitting it again;
// this keeps the origin exact relative to the sphere it leaves, and in double relative to
// every other sphere. The ray's float origin (which Embree traverses with, and triangles are
// intersected from) is its nearest float: float(center + offset).
struct SphereOrigin {
  uint32_t sphere = 0;
  glm::dvec3 offset{0.0};
};

// The origin of a ray relative to the centre of spheres[sphere], in double: from `exact` when
// the ray leaves a sphere (nullptr otherwise), else from its float origin. The sphere
// intersection callbacks and RenderScene::Surface both use it, so they solve the same
// equation and find the same root.
inline glm::dvec3 RayOriginFromCenter(const glm::vec3& float_origin, const SphereOrigin* exact,
                                      std::span<const SphereView> spheres, uint32_t sphere) {
  const glm::dvec3& center = spheres[sphere].center;
  if (exact == nullptr) return glm::dvec3(float_origin) - center;
  if (exact->sphere == sphere) return exact->offset;
  return (spheres[exact->sphere].center - center) + exact->offset;
}

struct InstanceView {
  uint32_t mesh;  // Index into AccelInput::instanced_meshes.
  glm::mat4 object_to_render;
};
struct AccelInput {
  std::span<const SphereView> spheres;
  std::vector<TriangleMeshView> top_meshes;        // Already in render space.
  std::vector<TriangleMeshView> instanced_meshes;  // In object space, one BVH each.
  std::vector<InstanceView> instances;
};

class EmbreeAccelerator {
 public:
  static absl::StatusOr<std::unique_ptr<EmbreeAccelerator>> Build(const AccelInput& input,
                                                                  const AccelOptions& options);
  ~EmbreeAccelerator();
  EmbreeAccelerator(const EmbreeAccelerator&) = delete;
  EmbreeAccelerator& operator=(const EmbreeAccelerator&) = delete;

  // Closest hit in (ray.t_near, ray.t_far). `coherent` selects Embree's coherent traversal
  // hint (camera rays of one tile), otherwise incoherent (secondary rays). `origin`: the ray
  // leaves a sphere and starts exactly there (its spheres are then intersected from it).
  bool Intersect(const Ray& ray, bool coherent, RayHit* hit,
                 const SphereOrigin* origin = nullptr) const;
  // Closest hits of kPacketSize coherent rays traced as one Embree packet (camera rays).
  // Inactive lanes are not traced and report no hit. A lane's result depends only on the
  // packet's rays, so callers that always group the same rays get bit-identical hits.
  static constexpr int kPacketSize = RayPacket::kSize;
  // A packet's hits as Embree returns them, lane by lane. Trivially constructible on purpose:
  // Intersect8 writes every `found` and the other fields of every found lane, and a hot loop
  // that declares one pays no clearing.
  struct PacketHits {
    bool found[kPacketSize];
    RayHit::Kind kind[kPacketSize];
    uint32_t geometry[kPacketSize];
    uint32_t primitive[kPacketSize];
    float t[kPacketSize];
    float u[kPacketSize];
    float v[kPacketSize];
    // Lane i's hit (found lanes only).
    RayHit hit(int i) const {
      RayHit h;
      h.kind = kind[i];
      h.geometry = geometry[i];
      h.primitive = primitive[i];
      h.t = t[i];
      h.u = u[i];
      h.v = v[i];
      return h;
    }
  };
  void Intersect8(const RayPacket& rays, const bool (&active)[kPacketSize], PacketHits* hits) const;
  // The closest hits of kPacketSize packets traced as one coherent stream (rtcIntersectNM), for
  // the packets of a block of camera rays; a packet with no active lane costs nothing. As for
  // Intersect8, a lane's result may depend on the stream's other rays (Embree's stream traversal
  // visits nodes for the whole stream), so callers must always trace the same rays together.
  void IntersectStream(const RayPacket (&rays)[kPacketSize],
                       const bool (&active)[kPacketSize][kPacketSize],
                       PacketHits (&hits)[kPacketSize]) const;
  // Any hit in (ray.t_near, ray.t_far), for shadow rays; `origin` as for Intersect.
  bool Occluded(const Ray& ray, bool coherent, const SphereOrigin* origin = nullptr) const;

  // Bytes Embree allocated for this scene's BVHs (from the device memory monitor).
  int64_t bvh_bytes() const { return bvh_bytes_; }

 private:
  struct Impl;
  RayHit::Kind Decode(unsigned geometry_id, unsigned instance_id, uint32_t* geometry) const;
  void ReadHits(const RTCRayHit8& packet, const bool (&active)[kPacketSize],
                PacketHits* hits) const;
  explicit EmbreeAccelerator(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  int64_t bvh_bytes_ = 0;
};

// Number of BVH builds (scene commits) this process has done; servers expose it as a counter.
int64_t EmbreeBuildCount();

}  // namespace tilecast
