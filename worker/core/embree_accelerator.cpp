#include "worker/core/embree_accelerator.h"

#include <embree3/rtcore.h>
#include <xmmintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <mutex>
#include <string>
#include <type_traits>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "worker/core/float_util.h"
#include "worker/core/sphere_intersect.h"

namespace tilecast {
namespace {

// ---------------------------------------------------------------------------------------------
// The process-wide device.

struct DeviceState {
  RTCDevice device = nullptr;
  std::atomic<int64_t> allocated_bytes{0};
  std::atomic<int64_t> build_count{0};
  std::mutex build_mutex;  // Serialises builds so that memory deltas belong to one scene.
  std::mutex error_mutex;
  std::string first_error;  // First error since the last TakeError(); empty if none.

  std::string TakeError() {
    std::lock_guard lock(error_mutex);
    return std::exchange(first_error, {});
  }
};

void OnEmbreeError(void* user, RTCError code, const char* message) {
  auto* state = static_cast<DeviceState*>(user);
  std::lock_guard lock(state->error_mutex);
  if (state->first_error.empty()) {
    state->first_error = absl::StrCat("Embree error ", int(code), ": ", message ? message : "");
  }
}

bool OnEmbreeMemory(void* user, ssize_t bytes, bool /*post*/) {
  static_cast<DeviceState*>(user)->allocated_bytes.fetch_add(bytes, std::memory_order_relaxed);
  return true;  // Never refuse: limits are enforced by the callers' budgets.
}

DeviceState& Device() {
  static DeviceState* state = [] {
    auto* s = new DeviceState;
    s->device = rtcNewDevice("verbose=0");
    if (s->device != nullptr) {
      rtcSetDeviceErrorFunction(s->device, OnEmbreeError, s);
      rtcSetDeviceMemoryMonitorFunction(s->device, OnEmbreeMemory, s);
    }
    return s;
  }();
  return *state;
}

// ---------------------------------------------------------------------------------------------
// Spheres as user geometry, intersected in double precision (sphere_intersect.h).

struct SphereGeometryData {
  std::span<const SphereView> spheres;
  unsigned geometry_id = 0;
};

void SphereBounds(const RTCBoundsFunctionArguments* args) {
  const auto* data = static_cast<const SphereGeometryData*>(args->geometryUserPtr);
  const SphereView& s = data->spheres[args->primID];
  RTCBounds* b = args->bounds_o;
  // Round outwards so the float box always contains the double sphere.
  b->lower_x = NextFloatDown(float(s.center.x - s.radius));
  b->lower_y = NextFloatDown(float(s.center.y - s.radius));
  b->lower_z = NextFloatDown(float(s.center.z - s.radius));
  b->upper_x = NextFloatUp(float(s.center.x + s.radius));
  b->upper_y = NextFloatUp(float(s.center.y + s.radius));
  b->upper_z = NextFloatUp(float(s.center.z + s.radius));
}

// Every query passes this extended context (Embree hands the callbacks the pointer it was
// given, so user data may follow the RTCIntersectContext: the Embree tutorials' pattern).
struct SphereRayContext {
  RTCIntersectContext context;
  const SphereOrigin* origin = nullptr;  // The query's rays leave this sphere point, exactly.
};
static_assert(std::is_standard_layout_v<SphereRayContext> &&
              offsetof(SphereRayContext, context) == 0);

const SphereOrigin* QueryOrigin(const RTCIntersectContext* context) {
  return reinterpret_cast<const SphereRayContext*>(context)->origin;
}

// Lane i's ray relative to sphere `prim`, in double.
struct SphereRay {
  glm::dvec3 from_center;
  glm::dvec3 dir;
  double t_near;
};
[[gnu::always_inline]] inline SphereRay LaneRay(const SphereGeometryData& data, unsigned prim,
                                                const SphereOrigin* exact, RTCRayN* ray, unsigned n,
                                                unsigned i) {
  const glm::vec3 origin(RTCRayN_org_x(ray, n, i), RTCRayN_org_y(ray, n, i),
                         RTCRayN_org_z(ray, n, i));
  return {RayOriginFromCenter(origin, exact, data.spheres, prim),
          glm::dvec3(RTCRayN_dir_x(ray, n, i), RTCRayN_dir_y(ray, n, i), RTCRayN_dir_z(ray, n, i)),
          RTCRayN_tnear(ray, n, i)};
}

// The smallest root t in (tnear, t_max) of lane i's ray with sphere `prim`, in double.
double SphereHitT(const SphereGeometryData& data, unsigned prim, const SphereOrigin* exact,
                  RTCRayN* ray, unsigned n, unsigned i, double t_max) {
  const SphereRay r = LaneRay(data, prim, exact, ray, n, i);
  return IntersectSphereFrom(r.from_center, r.dir, data.spheres[prim].radius, r.t_near, t_max);
}

void SphereIntersect(const RTCIntersectFunctionNArguments* args) {
  const auto* data = static_cast<const SphereGeometryData*>(args->geometryUserPtr);
  const SphereOrigin* exact = QueryOrigin(args->context);
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, args->N);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, args->N);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] == 0) continue;
    // The nearest root past tnear, however far: whether it beats the current hit is decided in
    // float below (the same as a t_max of tfar for every ray but the ties).
    const double t = SphereHitT(*data, args->primID, exact, ray, args->N, i,
                                std::numeric_limits<double>::infinity());
    if (t < 0.0) continue;
    const float t_float = float(t);
    const float t_far = RTCRayN_tfar(ray, args->N, i);
    // Keep the query's contract of t < tfar (float(t) may round up to it)...
    if (!(t_float < t_far)) {
      // ...except against another sphere at the same float t. Far from the camera float t is
      // coarse (ulp 8 at 1e8): two spheres a few radii apart along the ray round to the same
      // t, and the first one traversed would hide the other. Their t in double decides.
      if (!(t_float == t_far) || RTCHitN_geomID(hit, args->N, i) != data->geometry_id) continue;
      const double current_t = SphereHitT(*data, RTCHitN_primID(hit, args->N, i), exact, ray,
                                          args->N, i, std::numeric_limits<double>::infinity());
      if (!(t < current_t)) continue;
    }
    RTCRayN_tfar(ray, args->N, i) = t_float;
    RTCHitN_Ng_x(hit, args->N, i) = 0.0f;  // The ray caster recomputes the normal in double.
    RTCHitN_Ng_y(hit, args->N, i) = 0.0f;
    RTCHitN_Ng_z(hit, args->N, i) = 0.0f;
    const std::array<float, 2> exact_t = SplitSphereHitT(t);  // For SphereSurface.
    RTCHitN_u(hit, args->N, i) = exact_t[0];
    RTCHitN_v(hit, args->N, i) = exact_t[1];
    RTCHitN_primID(hit, args->N, i) = args->primID;
    RTCHitN_geomID(hit, args->N, i) = data->geometry_id;
    RTCHitN_instID(hit, args->N, i, 0) = args->context->instID[0];
  }
}

void SphereOccluded(const RTCOccludedFunctionNArguments* args) {
  const auto* data = static_cast<const SphereGeometryData*>(args->geometryUserPtr);
  const SphereOrigin* exact = QueryOrigin(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] == 0) continue;
    const SphereRay r = LaneRay(*data, args->primID, exact, args->ray, args->N, i);
    if (SphereBlocksRay(r.from_center, r.dir, data->spheres[args->primID].radius, r.t_near,
                        RTCRayN_tfar(args->ray, args->N, i))) {
      RTCRayN_tfar(args->ray, args->N, i) = -std::numeric_limits<float>::infinity();
    }
  }
}

RTCBuildQuality ToEmbree(BuildQuality quality) {
  switch (quality) {
    case BuildQuality::kLow:
      return RTC_BUILD_QUALITY_LOW;
    case BuildQuality::kMedium:
      return RTC_BUILD_QUALITY_MEDIUM;
    case BuildQuality::kHigh:
      return RTC_BUILD_QUALITY_HIGH;
  }
  return RTC_BUILD_QUALITY_MEDIUM;
}

}  // namespace

// One kind of the scene's geometry in an Embree scene of its own, with its bounds.
struct ScenePart {
  RTCScene scene = nullptr;
  // Bounds with a fourth lane that never culls (ReachesBounds).
  alignas(16) float lower[4] = {0.0f, 0.0f, 0.0f, -std::numeric_limits<float>::infinity()};
  alignas(16) float upper[4] = {0.0f, 0.0f, 0.0f, std::numeric_limits<float>::infinity()};
};

// The kinds of geometry go to Embree as separate scenes, traced one after the other in the
// order Embree traces the parts of one mixed scene (triangles, user geometry, instances: its
// AccelN), so closest hits, ties included, are those one mixed scene gives. Apart, each can be
// skipped by a ray that cannot reach its bounds: a floor's two triangles are one BVH leaf,
// which Embree tests for every ray of a mixed scene, 40 % of a shadow ray's time above a floor.
// Geometry ids: top meshes 0..T-1, instances T..T+I-1, spheres T+I, as in one scene.
struct EmbreeAccelerator::Impl {
  ScenePart parts[3];  // In tracing order; the first part_count are used.
  int part_count = 0;
  std::vector<RTCScene> mesh_scenes;  // One BVH per instanced mesh.
  SphereGeometryData sphere_data;
  unsigned instance_base = 0;
  unsigned sphere_geometry_id = RTC_INVALID_GEOMETRY_ID;

  // Commits `scene` and adds it as the next part.
  void AddPart(RTCScene scene) {
    rtcCommitScene(scene);
    ScenePart& part = parts[part_count++];
    part.scene = scene;
    alignas(16) RTCBounds bounds;
    rtcGetSceneBounds(scene, &bounds);
    part.lower[0] = bounds.lower_x;
    part.lower[1] = bounds.lower_y;
    part.lower[2] = bounds.lower_z;
    part.upper[0] = bounds.upper_x;
    part.upper[1] = bounds.upper_y;
    part.upper[2] = bounds.upper_z;
  }

  ~Impl() {
    for (int i = 0; i < part_count; ++i) rtcReleaseScene(parts[i].scene);
    for (RTCScene s : mesh_scenes) rtcReleaseScene(s);
  }
};

namespace {

RTCScene NewScene(RTCDevice device, const AccelOptions& options) {
  RTCScene scene = rtcNewScene(device);
  int flags = RTC_SCENE_FLAG_NONE;
  if (options.robust) flags |= RTC_SCENE_FLAG_ROBUST;
  if (options.compact) flags |= RTC_SCENE_FLAG_COMPACT;
  rtcSetSceneFlags(scene, RTCSceneFlags(flags));
  rtcSetSceneBuildQuality(scene, ToEmbree(options.build_quality));
  return scene;
}

void AttachTriangles(RTCDevice device, RTCScene scene, const TriangleMeshView& mesh, unsigned id,
                     const AccelOptions& options) {
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  // Shared buffers: Embree reads our arrays in place. The vertex array is padded by the caller
  // (RenderScene) so that Embree's 16-byte loads of the last vertex stay inside the allocation.
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                             mesh.positions.data(), 0, sizeof(glm::vec3), mesh.positions.size());
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                             mesh.triangles.data(), 0, sizeof(std::array<uint32_t, 3>),
                             mesh.triangles.size());
  rtcSetGeometryBuildQuality(geometry, ToEmbree(options.build_quality));
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(scene, geometry, id);
  rtcReleaseGeometry(geometry);
}

}  // namespace

absl::StatusOr<std::unique_ptr<EmbreeAccelerator>> EmbreeAccelerator::Build(
    const AccelInput& input, const AccelOptions& options) {
  DeviceState& state = Device();
  if (state.device == nullptr) {
    return absl::InternalError(
        absl::StrCat("cannot create the Embree device: error ", int(rtcGetDeviceError(nullptr))));
  }
  std::lock_guard build_lock(state.build_mutex);
  state.TakeError();
  const int64_t bytes_before = state.allocated_bytes.load();

  auto impl = std::make_unique<Impl>();
  RTCDevice device = state.device;

  if (!input.top_meshes.empty()) {
    RTCScene meshes = NewScene(device, options);
    for (unsigned i = 0; i < input.top_meshes.size(); ++i) {
      AttachTriangles(device, meshes, input.top_meshes[i], i, options);
    }
    impl->AddPart(meshes);
  }
  impl->instance_base = unsigned(input.top_meshes.size());
  if (!input.spheres.empty()) {
    RTCScene spheres = NewScene(device, options);
    impl->sphere_geometry_id = impl->instance_base + unsigned(input.instances.size());
    impl->sphere_data.spheres = input.spheres;
    impl->sphere_data.geometry_id = impl->sphere_geometry_id;
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(geometry, unsigned(input.spheres.size()));
    rtcSetGeometryUserData(geometry, &impl->sphere_data);
    rtcSetGeometryBoundsFunction(geometry, SphereBounds, nullptr);
    rtcSetGeometryIntersectFunction(geometry, SphereIntersect);
    rtcSetGeometryOccludedFunction(geometry, SphereOccluded);
    rtcSetGeometryBuildQuality(geometry, ToEmbree(options.build_quality));
    rtcCommitGeometry(geometry);
    rtcAttachGeometryByID(spheres, geometry, impl->sphere_geometry_id);
    rtcReleaseGeometry(geometry);
    impl->AddPart(spheres);
  }
  for (const TriangleMeshView& mesh : input.instanced_meshes) {
    RTCScene child = NewScene(device, options);
    AttachTriangles(device, child, mesh, 0, options);
    rtcCommitScene(child);
    impl->mesh_scenes.push_back(child);
  }
  if (!input.instances.empty()) {
    RTCScene instances = NewScene(device, options);
    for (unsigned i = 0; i < input.instances.size(); ++i) {
      const InstanceView& instance = input.instances[i];
      if (instance.mesh >= impl->mesh_scenes.size()) {
        rtcReleaseScene(instances);
        return absl::InvalidArgumentError(absl::StrCat(
            "instance ", i, " refers to mesh ", instance.mesh, " of ", impl->mesh_scenes.size()));
      }
      RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(geometry, impl->mesh_scenes[instance.mesh]);
      rtcSetGeometryTransform(geometry, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR,
                              &instance.object_to_render[0][0]);
      rtcCommitGeometry(geometry);
      rtcAttachGeometryByID(instances, geometry, impl->instance_base + i);
      rtcReleaseGeometry(geometry);
    }
    impl->AddPart(instances);
  }
  state.build_count.fetch_add(1, std::memory_order_relaxed);

  if (std::string error = state.TakeError(); !error.empty()) {
    return absl::InternalError(absl::StrCat("building the BVH failed: ", error));
  }
  std::unique_ptr<EmbreeAccelerator> accel(new EmbreeAccelerator(std::move(impl)));
  accel->bvh_bytes_ = state.allocated_bytes.load() - bytes_before;
  return accel;
}

EmbreeAccelerator::EmbreeAccelerator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EmbreeAccelerator::~EmbreeAccelerator() = default;

namespace {

// A ray's origin and t_near, and its direction and 0, as two vectors of Embree's RTCRay layout.
struct RayLanes {
  __m128 origin_t_near;
  __m128 dir_time;
};
RayLanes LoadRay(const Ray& ray) {
  // Field by field: callers write a Ray one field at a time, and a 16-byte load of four such
  // stores waits for them to reach the cache (no store forwarding), a stall per ray.
  const auto lanes = [](const float* x, const float* y, const float* z, __m128 w) {
    return _mm_movelh_ps(_mm_unpacklo_ps(_mm_load_ss(x), _mm_load_ss(y)),
                         _mm_unpacklo_ps(_mm_load_ss(z), w));
  };
  return {lanes(&ray.origin.x, &ray.origin.y, &ray.origin.z, _mm_load_ss(&ray.t_near)),
          lanes(&ray.dir.x, &ray.dir.y, &ray.dir.z, _mm_setzero_ps())};
}

void FillRay(const Ray& ray, const RayLanes& lanes, RTCRay* out) {
  // Embree reads org+tnear and dir+time with 16-byte loads; writing them with 16-byte stores
  // avoids a store-forwarding stall per ray (Embree manual, "Performance Recommendations").
  _mm_store_ps(&out->org_x, lanes.origin_t_near);
  _mm_store_ps(&out->dir_x, lanes.dir_time);
  out->tfar = ray.t_far;
  out->mask = 0xFFFFFFFFu;  // Masks are compiled into Debian's Embree: set them.
  out->id = 0;
  out->flags = 0;
}

// False when the ray surely misses the part's bounds: on some axis its origin lies beyond a face
// and it does not move back towards it. Comparisons only, so a ray it culls never comes within
// the bounds at any t >= 0 (Embree could find a hit there only by re-hitting the surface the
// ray leaves, which the ray origins' offsets rule out). The fourth lanes (t_near, 0) never cull.
bool ReachesBounds(const ScenePart& part, const RayLanes& ray) {
  const __m128 zero = _mm_setzero_ps();
  const __m128 beyond_upper = _mm_and_ps(_mm_cmpgt_ps(ray.origin_t_near, _mm_load_ps(part.upper)),
                                         _mm_cmpge_ps(ray.dir_time, zero));
  const __m128 beyond_lower = _mm_and_ps(_mm_cmplt_ps(ray.origin_t_near, _mm_load_ps(part.lower)),
                                         _mm_cmple_ps(ray.dir_time, zero));
  return _mm_movemask_ps(_mm_or_ps(beyond_upper, beyond_lower)) == 0;
}

SphereRayContext MakeContext(bool coherent, const SphereOrigin* origin = nullptr) {
  SphereRayContext context;
  rtcInitIntersectContext(&context.context);
  context.context.flags =
      coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  context.origin = origin;
  return context;
}

}  // namespace

RayHit::Kind EmbreeAccelerator::Decode(unsigned geometry_id, unsigned instance_id,
                                       uint32_t* geometry) const {
  if (instance_id != RTC_INVALID_GEOMETRY_ID) {
    *geometry = instance_id - impl_->instance_base;
    return RayHit::Kind::kInstancedMesh;
  }
  if (geometry_id == impl_->sphere_geometry_id) {
    *geometry = 0;
    return RayHit::Kind::kSphere;
  }
  *geometry = geometry_id;
  return RayHit::Kind::kTopMesh;
}

bool EmbreeAccelerator::Intersect(const Ray& ray, bool coherent, RayHit* hit,
                                  const SphereOrigin* origin) const {
  SphereRayContext context = MakeContext(coherent, origin);
  alignas(16) RTCRayHit ray_hit;
  const RayLanes lanes = LoadRay(ray);
  FillRay(ray, lanes, &ray_hit.ray);
  ray_hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  ray_hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  for (int p = 0; p < impl_->part_count; ++p) {
    const ScenePart& part = impl_->parts[p];
    if (ReachesBounds(part, lanes)) rtcIntersect1(part.scene, &context.context, &ray_hit);
  }
  if (ray_hit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;

  hit->t = ray_hit.ray.tfar;
  // One 8-byte copy: the caller reads u and v together, and a wide load of two narrow stores
  // would stall on store forwarding.
  static_assert(offsetof(RayHit, v) == offsetof(RayHit, u) + sizeof(float));
  static_assert(offsetof(RTCHit, v) == offsetof(RTCHit, u) + sizeof(float));
  std::memcpy(&hit->u, &ray_hit.hit.u, 2 * sizeof(float));
  hit->primitive = ray_hit.hit.primID;
  hit->kind = Decode(ray_hit.hit.geomID, ray_hit.hit.instID[0], &hit->geometry);
  return true;
}

namespace {

// A packet's rays in Embree's layout, with its defaults for what tilecast does not use.
void FillPacket(const RayPacket& rays, RTCRayHit8* packet) {
  // Lane arrays to lane arrays: whole-array copies the compiler turns into vector moves.
  std::memcpy(packet->ray.org_x, rays.org_x, sizeof(rays.org_x));
  std::memcpy(packet->ray.org_y, rays.org_y, sizeof(rays.org_y));
  std::memcpy(packet->ray.org_z, rays.org_z, sizeof(rays.org_z));
  std::memcpy(packet->ray.tnear, rays.t_near, sizeof(rays.t_near));
  std::memcpy(packet->ray.dir_x, rays.dir_x, sizeof(rays.dir_x));
  std::memcpy(packet->ray.dir_y, rays.dir_y, sizeof(rays.dir_y));
  std::memcpy(packet->ray.dir_z, rays.dir_z, sizeof(rays.dir_z));
  std::memcpy(packet->ray.tfar, rays.t_far, sizeof(rays.t_far));
  // One loop per field, so that each becomes a couple of vector stores.
  std::fill_n(packet->ray.time, 8, 0.0f);
  std::fill_n(packet->ray.mask, 8, 0xFFFFFFFFu);
  for (int i = 0; i < 8; ++i) packet->ray.id[i] = unsigned(i);
  std::fill_n(packet->ray.flags, 8, 0u);
  std::fill_n(packet->hit.geomID, 8, unsigned(RTC_INVALID_GEOMETRY_ID));
  std::fill_n(packet->hit.instID[0], 8, unsigned(RTC_INVALID_GEOMETRY_ID));
}

}  // namespace

void EmbreeAccelerator::ReadHits(const RTCRayHit8& packet, const bool (&active)[kPacketSize],
                                 PacketHits* hits) const {
  for (int i = 0; i < 8; ++i) {
    hits->found[i] = active[i] && packet.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    if (!hits->found[i]) continue;
    hits->t[i] = packet.ray.tfar[i];
    hits->u[i] = packet.hit.u[i];
    hits->v[i] = packet.hit.v[i];
    hits->primitive[i] = packet.hit.primID[i];
    hits->kind[i] = Decode(packet.hit.geomID[i], packet.hit.instID[0][i], &hits->geometry[i]);
  }
}

void EmbreeAccelerator::Intersect8(const RayPacket& rays, const bool (&active)[kPacketSize],
                                   PacketHits* hits) const {
  static_assert(kPacketSize == 8);
  SphereRayContext context = MakeContext(/*coherent=*/true);
  alignas(32) RTCRayHit8 packet;
  alignas(32) int valid[8];
  FillPacket(rays, &packet);
  for (int i = 0; i < 8; ++i) valid[i] = active[i] ? -1 : 0;
  for (int p = 0; p < impl_->part_count; ++p) {
    rtcIntersect8(valid, impl_->parts[p].scene, &context.context, &packet);
  }
  ReadHits(packet, active, hits);
}

void EmbreeAccelerator::IntersectStream(const RayPacket (&rays)[kPacketSize],
                                        const bool (&active)[kPacketSize][kPacketSize],
                                        PacketHits (&hits)[kPacketSize]) const {
  // 64 rays: the most Embree traces as one stream (MAX_INTERNAL_STREAM_SIZE).
  SphereRayContext context = MakeContext(/*coherent=*/true);
  alignas(32) RTCRayHit8 packets[kPacketSize];
  for (int p = 0; p < kPacketSize; ++p) {
    FillPacket(rays[p], &packets[p]);
    // A stream has no valid mask: Embree skips the rays whose t_near exceeds t_far.
    for (int i = 0; i < 8; ++i) {
      if (active[p][i]) continue;
      packets[p].ray.tnear[i] = std::numeric_limits<float>::infinity();
      packets[p].ray.tfar[i] = -std::numeric_limits<float>::infinity();
    }
  }
  for (int p = 0; p < impl_->part_count; ++p) {
    rtcIntersectNM(impl_->parts[p].scene, &context.context, reinterpret_cast<RTCRayHitN*>(packets),
                   8, kPacketSize, sizeof(RTCRayHit8));
  }
  for (int p = 0; p < kPacketSize; ++p) ReadHits(packets[p], active[p], &hits[p]);
}

bool EmbreeAccelerator::Occluded(const Ray& ray, bool coherent, const SphereOrigin* origin) const {
  SphereRayContext context = MakeContext(coherent, origin);
  alignas(16) RTCRay shadow_ray;
  const RayLanes lanes = LoadRay(ray);
  FillRay(ray, lanes, &shadow_ray);
  for (int p = 0; p < impl_->part_count; ++p) {
    const ScenePart& part = impl_->parts[p];
    if (!ReachesBounds(part, lanes)) continue;
    rtcOccluded1(part.scene, &context.context, &shadow_ray);
    if (shadow_ray.tfar == -std::numeric_limits<float>::infinity()) return true;
  }
  return false;
}

int64_t EmbreeBuildCount() { return Device().build_count.load(std::memory_order_relaxed); }

}  // namespace tilecast
