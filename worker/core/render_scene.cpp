#include "worker/core/render_scene.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_inverse.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>
#include <numbers>
#include <optional>

#include "absl/strings/str_cat.h"
#include "worker/core/float_util.h"
#include "worker/core/sphere_intersect.h"

namespace tilecast {
namespace {

// TryNormalize's rare case: tiny vectors (whose squared length flushes to zero) and huge ones,
// rescaled first. Out of line, so that the common case inlines into the hit-point code.
[[gnu::noinline]] bool TryNormalizeRescaled(const glm::vec3& v, glm::vec3* unit) {
  if (!AllFinite(v)) return false;
  const float largest = std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
  if (!(largest > 0.0f)) return false;
  const glm::vec3 scaled = v / largest;
  *unit = scaled * (1.0f / std::sqrt(glm::dot(scaled, scaled)));
  return true;
}

// TryNormalize with v's squared length and 1 / |v| (RenderScene::NormalizingScale) already
// computed, maybe for several vectors at once.
inline bool TryNormalizeScaled(const glm::vec3& v, float length2, float scale, glm::vec3* unit) {
  if (length2 > 1e-30f && length2 < 1e30f) {  // The common case: one rsqrt-free division.
    *unit = v * scale;
    return true;
  }
  return TryNormalizeRescaled(v, unit);
}

// Writes v normalised to *unit and returns true; false (and *unit untouched) when v has no
// usable direction (zero, NaN or Inf). Not a std::optional: on the hit-point path GCC moved
// the optional through the stack, and the wide reload of its narrow stores stalled on store
// forwarding (11 % of a primary-ray profile). `unit` may alias `v`.
inline bool TryNormalize(const glm::vec3& v, glm::vec3* unit) {
  const float length2 = glm::dot(v, v);
  return TryNormalizeScaled(v, length2, RenderScene::NormalizingScale(length2), unit);
}

glm::vec3 SafeNormalize(const glm::vec3& v, const glm::vec3& fallback) {
  glm::vec3 unit;
  return TryNormalize(v, &unit) ? unit : fallback;
}

bool Finite(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

bool FiniteRgb(const Rgb& c) {
  return std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b);
}

// Embree's commit silently drops primitives with coordinates beyond ~1.844e18 (or NaN/Inf):
// render-space values must stay inside this bound, with margin.
constexpr double kMaxRenderCoordinate = 1e18;

// Number of vertex coordinates that `to_render` (object to render space) makes non-finite or
// larger than kMaxRenderCoordinate. Checks the 8 corners of the bounding box first (an affine
// map's extremes), so that the common, valid case costs O(1) per placement.
int64_t CoordinatesOutOfRange(const MeshData& mesh, const glm::dmat4& to_render) {
  const auto out_of_range = [&](const glm::dvec3& p) {
    const glm::dvec3 q(to_render * glm::dvec4(p, 1.0));
    int64_t count = 0;
    for (int c = 0; c < 3; ++c) count += !(std::abs(q[c]) <= kMaxRenderCoordinate);
    return count;
  };
  if (mesh.positions.empty()) return 0;
  glm::dvec3 lo(mesh.positions[0]), hi(mesh.positions[0]);
  for (const glm::vec3& p : mesh.positions) {
    lo = glm::min(lo, glm::dvec3(p));
    hi = glm::max(hi, glm::dvec3(p));
  }
  int64_t corners = 0;
  for (int corner = 0; corner < 8; ++corner) {
    corners += out_of_range(
        {corner & 1 ? hi.x : lo.x, corner & 2 ? hi.y : lo.y, corner & 4 ? hi.z : lo.z});
  }
  if (corners == 0) return 0;
  int64_t count = 0;
  for (const glm::vec3& p : mesh.positions) count += out_of_range(glm::dvec3(p));
  return std::max<int64_t>(count, 1);  // A NaN transform may leave no single vertex "out".
}

// The renderer's own safety net. The scene loader gives friendlier, path-named messages; this
// catches scenes built in code (tests, benchmarks) so that nothing invalid reaches Embree.
absl::Status ValidateSceneDesc(const SceneDesc& desc) {
  const CameraDesc& cam = desc.camera;
  if (!Finite(cam.eye) || !Finite(cam.look_at) || !Finite(cam.up) || !std::isfinite(cam.vfov_deg)) {
    return absl::InvalidArgumentError("camera: values must be finite");
  }
  if (!(cam.vfov_deg > 0.0 && cam.vfov_deg < 180.0)) {
    return absl::InvalidArgumentError("camera.vfov_deg: must be in (0, 180)");
  }
  const glm::dvec3 forward = cam.look_at - cam.eye;
  if (glm::length(forward) == 0.0) {
    return absl::InvalidArgumentError("camera.look_at: must differ from camera.eye");
  }
  if (glm::length(glm::cross(forward, cam.up)) <=
      1e-12 * glm::length(forward) * glm::length(cam.up)) {
    return absl::InvalidArgumentError("camera.up: must not be parallel to the view direction");
  }
  const auto material_ok = [&](uint32_t m) { return m < desc.materials.size(); };
  for (size_t i = 0; i < desc.spheres.size(); ++i) {
    const SphereDesc& s = desc.spheres[i];
    if (!Finite(s.center) || !std::isfinite(s.radius) || !(s.radius > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("spheres[", i, "]: centre must be finite and radius > 0"));
    }
    if (!material_ok(s.material)) {
      return absl::InvalidArgumentError(absl::StrCat("spheres[", i, "].material: out of range"));
    }
    const glm::dvec3 render_center = s.center - cam.eye;
    const double extent = std::max({std::abs(render_center.x), std::abs(render_center.y),
                                    std::abs(render_center.z)}) +
                          s.radius;
    if (!(extent <= kMaxRenderCoordinate)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "spheres[", i, "]: reaches ", extent, " from the camera, beyond the supported 1e18"));
    }
  }
  for (size_t i = 0; i < desc.meshes.size(); ++i) {
    const MeshData& mesh = *desc.meshes[i];
    int64_t bad_values = 0;
    for (const glm::vec3& p : mesh.positions) {
      for (int c = 0; c < 3; ++c) bad_values += !(std::abs(p[c]) <= 1e18f);
    }
    if (bad_values > 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh \"", mesh.name, "\": ", bad_values,
                       " vertex coordinates are NaN, Inf or larger than 1e18"));
    }
    for (const auto& tri : mesh.triangles) {
      for (uint32_t index : tri) {
        if (index >= mesh.positions.size()) {
          return absl::InvalidArgumentError(
              absl::StrCat("mesh \"", mesh.name, "\": vertex index ", index, " out of range"));
        }
      }
    }
    if (!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh \"", mesh.name, "\": needs one normal per vertex"));
    }
    if (!mesh.uvs.empty() && mesh.uvs.size() != mesh.positions.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh \"", mesh.name, "\": needs one uv per vertex"));
    }
    for (const glm::vec2& uv : mesh.uvs) {
      if (!std::isfinite(uv.x) || !std::isfinite(uv.y)) {
        return absl::InvalidArgumentError(
            absl::StrCat("mesh \"", mesh.name, "\": uvs must be finite"));
      }
    }
    if (!mesh.triangle_materials.empty() &&
        mesh.triangle_materials.size() != mesh.triangles.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh \"", mesh.name, "\": needs one material per triangle"));
    }
    for (uint32_t m : mesh.triangle_materials) {
      if (!material_ok(m)) {
        return absl::InvalidArgumentError(
            absl::StrCat("mesh \"", mesh.name, "\": material index out of range"));
      }
    }
  }
  for (const MaterialDesc& m : desc.materials) {
    if (m.diffuse_texture && m.diffuse_image) {
      return absl::InvalidArgumentError(absl::StrCat(
          "material \"", m.name, "\": a checker and an image texture; give one of them"));
    }
    if (m.diffuse_image &&
        (desc.texture_images == nullptr || m.diffuse_image->prepared_index == ~0u)) {
      return absl::FailedPreconditionError(
          absl::StrCat("material \"", m.name, "\": image texture ", m.diffuse_image->name,
                       " was not prepared (PrepareImageTextures) before the scene was built"));
    }
  }
  const auto maps_by_uv = [&](uint32_t m) {
    return material_ok(m) && (desc.materials[m].diffuse_image ||
                              (desc.materials[m].diffuse_texture &&
                               desc.materials[m].diffuse_texture->mapping == TextureMapping::kUv));
  };
  for (size_t i = 0; i < desc.mesh_instances.size(); ++i) {
    const MeshInstanceDesc& inst = desc.mesh_instances[i];
    if (inst.mesh >= desc.meshes.size()) {
      return absl::InvalidArgumentError(absl::StrCat("mesh_instances[", i, "].mesh: out of range"));
    }
    const MeshData& mesh = *desc.meshes[inst.mesh];
    if (mesh.uvs.empty()) {
      const std::optional<uint32_t> uv_material =
          inst.material ? (maps_by_uv(*inst.material) ? inst.material : std::nullopt)
                        : [&]() -> std::optional<uint32_t> {
        for (uint32_t m : mesh.triangle_materials) {
          if (maps_by_uv(m)) return m;
        }
        return std::nullopt;
      }();
      if (uv_material && desc.materials[*uv_material].diffuse_image) {
        return absl::InvalidArgumentError(absl::StrCat(
            "mesh \"", mesh.name, "\": material \"", desc.materials[*uv_material].name,
            "\" has an image texture, but the mesh has no uvs (TEXCOORD_0, OBJ vt or \"uvs\")"));
      }
      if (uv_material) {
        return absl::InvalidArgumentError(absl::StrCat(
            "mesh \"", mesh.name, "\": material \"", desc.materials[*uv_material].name,
            "\" maps its diffuse_texture by uv, but the mesh has no uvs (give it uvs, or use "
            "\"mapping\": \"object\")"));
      }
    }
    if (inst.material ? !material_ok(*inst.material)
                      : desc.meshes[inst.mesh]->triangle_materials.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh_instances[", i, "].material: missing or out of range"));
    }
    const glm::dmat4 to_render = glm::translate(glm::dmat4(1.0), -cam.eye) * inst.object_to_world;
    if (const int64_t bad = CoordinatesOutOfRange(*desc.meshes[inst.mesh], to_render); bad > 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "mesh \"", desc.meshes[inst.mesh]->name, "\" (mesh_instances[", i, "]): ", bad,
          " vertex coordinates are NaN, Inf or beyond 1e18 after placement"));
    }
  }
  for (size_t i = 0; i < desc.lights.size(); ++i) {
    const LightDesc& light = desc.lights[i];
    if (light.type == LightType::kArea && light.samples < 1) {
      return absl::InvalidArgumentError(absl::StrCat("lights[", i, "].samples: must be >= 1"));
    }
    // A non-finite light value, or a direction/normal that cannot be normalised, would reach
    // every lit pixel as NaN.
    if (!FiniteRgb(light.color) || !std::isfinite(light.intensity) || !Finite(light.position) ||
        !Finite(light.direction) || !Finite(light.edge_u) || !Finite(light.edge_v) ||
        !std::isfinite(light.inner_angle_deg) || !std::isfinite(light.outer_angle_deg)) {
      return absl::InvalidArgumentError(absl::StrCat("lights[", i, "]: values must be finite"));
    }
    if ((light.type == LightType::kDirectional || light.type == LightType::kSpot) &&
        !(glm::length(light.direction) > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("lights[", i, "].direction: must not be zero"));
    }
    if (light.type == LightType::kArea &&
        !(glm::length(glm::cross(light.edge_u, light.edge_v)) > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("lights[", i, "]: edge_u and edge_v must span a rectangle"));
    }
  }
  for (size_t i = 0; i < desc.materials.size(); ++i) {
    const MaterialDesc& m = desc.materials[i];
    if (!FiniteRgb(m.ambient) || !FiniteRgb(m.diffuse) || !FiniteRgb(m.specular) ||
        !FiniteRgb(m.reflectivity) || !FiniteRgb(m.transparency) || !FiniteRgb(m.emission) ||
        !std::isfinite(m.shininess) || !std::isfinite(m.ior) || !(m.ior > 0.0f)) {
      return absl::InvalidArgumentError(
          absl::StrCat("materials[", i, "] (\"", m.name, "\"): values must be finite and ior > 0"));
    }
  }
  if (!FiniteRgb(desc.background)) {
    return absl::InvalidArgumentError("background: must be finite");
  }
  if (!FiniteRgb(desc.ambient)) return absl::InvalidArgumentError("ambient: must be finite");
  return absl::OkStatus();
}

// (u, v) of a unit direction from a sphere's centre (CheckerTexture).
glm::dvec2 SphereUv(const glm::dvec3& normal) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  return {0.5 + std::atan2(normal.z, normal.x) / kTwoPi,
          std::acos(std::clamp(normal.y, -1.0, 1.0)) / std::numbers::pi};
}

RenderLight ConvertLight(const LightDesc& light, const glm::dvec3& origin) {
  RenderLight out;
  out.type = light.type;
  out.strength = light.color * light.intensity;
  if (light.type == LightType::kArea) {
    out.strength *= float(glm::length(glm::cross(light.edge_u, light.edge_v)));
  }
  out.casts_shadows = light.casts_shadows;
  out.exact_position = light.position - origin;
  out.position = glm::vec3(out.exact_position);
  out.direction = glm::vec3(glm::normalize(light.direction));
  out.cos_inner = float(std::cos(glm::radians(light.inner_angle_deg)));
  out.cos_outer = float(std::cos(glm::radians(light.outer_angle_deg)));
  out.edge_u = glm::vec3(light.edge_u);
  out.edge_v = glm::vec3(light.edge_v);
  out.normal = glm::vec3(glm::normalize(glm::cross(light.edge_u, light.edge_v)));
  out.samples = std::max(1, light.samples);
  return out;
}

// m divided by its largest absolute entry. Normals only need a direction, and a uniform
// factor keeps the map linear while its entries stay near 1 at any scale (an inverse
// transpose grows as 1/scale).
glm::dmat3 ScaledToUnitEntries(const glm::dmat3& m) {
  double largest = 0.0;
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) largest = std::max(largest, std::abs(m[c][r]));
  }
  return largest > 0.0 && std::isfinite(largest) ? m / largest : m;
}

struct PointWithError {
  glm::vec3 point;
  glm::vec3 error;  // Conservative absolute bound per component.
};

// Transform of a point with error bounds (pbrt-v4 Transform::operator()(Point3fi)). Returns
// its result: every output row reads all three input components, so writing the output in
// place (the caller's natural `p = Transform(m, p)`) would feed row 0's result into rows 1
// and 2.
PointWithError TransformPoint(const glm::mat4& m, const glm::vec3& p, const glm::vec3& p_error) {
  constexpr float g3 = Gamma(3);
  PointWithError out;
  for (int i = 0; i < 3; ++i) {
    const float value = m[0][i] * p.x + m[1][i] * p.y + m[2][i] * p.z + m[3][i];
    const float magnitude = std::abs(m[0][i] * p.x) + std::abs(m[1][i] * p.y) +
                            std::abs(m[2][i] * p.z) + std::abs(m[3][i]);
    const float carried = std::abs(m[0][i]) * p_error.x + std::abs(m[1][i]) * p_error.y +
                          std::abs(m[2][i]) * p_error.z;
    out.point[i] = value;
    out.error[i] = (g3 + 1.0f) * carried + g3 * magnitude;
  }
  return out;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const RenderScene>> RenderScene::Build(const SceneDesc& desc) {
  if (absl::Status status = ValidateSceneDesc(desc); !status.ok()) return status;

  std::shared_ptr<RenderScene> scene(new RenderScene);
  scene->camera_ = desc.camera;
  // Rebase the world around the eye, in double, before anything becomes float: a scene far
  // from the world origin then renders like the same scene at the origin.
  scene->world_origin_ = desc.camera.eye;
  const glm::dvec3 origin = scene->world_origin_;
  scene->materials_ = desc.materials;
  scene->texture_filtering_ = desc.defaults.texture_filtering;
  scene->background_ = desc.background;
  scene->ambient_ = desc.ambient;
  for (const LightDesc& light : desc.lights) {
    scene->lights_.push_back(ConvertLight(light, origin));
    scene->features_.shadow_rays |= light.casts_shadows;
  }
  for (const MaterialDesc& m : desc.materials) {
    scene->features_.reflection |= m.IsReflective();
    scene->features_.refraction |= m.IsTransparent();
    scene->features_.textures |= m.IsTextured();
  }
  scene->texture_images_ = desc.texture_images;
  for (const SphereDesc& s : desc.spheres) {
    scene->spheres_.push_back({s.center - origin, s.radius});
    scene->sphere_materials_.push_back(s.material);
  }

  // Meshes placed once are transformed into render space and traced directly; meshes placed
  // several times get one BVH of their own and are instanced (one BVH, many placements).
  std::vector<int> uses(desc.meshes.size(), 0);
  for (const MeshInstanceDesc& inst : desc.mesh_instances) ++uses[inst.mesh];
  std::vector<int> instanced_index(desc.meshes.size(), -1);
  const auto triangle_materials = [](const MeshData& data, std::optional<uint32_t> override) {
    return override ? std::vector<uint32_t>(data.triangles.size(), *override)
                    : data.triangle_materials;
  };
  for (const MeshInstanceDesc& inst : desc.mesh_instances) {
    const MeshData& data = *desc.meshes[inst.mesh];
    scene->triangle_count_ += int64_t(data.triangles.size());
    const glm::dmat4 to_render = glm::translate(glm::dmat4(1.0), -origin) * inst.object_to_world;
    const glm::dmat3 normal_matrix =
        ScaledToUnitEntries(glm::inverseTranspose(glm::dmat3(to_render)));
    if (uses[inst.mesh] == 1) {
      Mesh mesh;
      mesh.vertex_count = data.positions.size();
      mesh.positions.reserve(mesh.vertex_count + 1);
      for (const glm::vec3& p : data.positions) {
        mesh.positions.push_back(glm::vec3(to_render * glm::dvec4(glm::dvec3(p), 1.0)));
      }
      mesh.positions.push_back(glm::vec3(0.0f));  // Padding for Embree's 16-byte loads.
      for (const glm::vec3& n : data.normals) {
        // Transformed, not normalised: per-vertex normalisation would reweight the
        // interpolation under a non-uniform scale, and the mesh would shade differently from
        // the same mesh instanced (whose object-space normals are interpolated, then
        // transformed). Surface() normalises the interpolated normal.
        mesh.normals.push_back(glm::vec3(normal_matrix * glm::dvec3(n)));
      }
      mesh.triangles = data.triangles;
      mesh.triangle_materials = triangle_materials(data, inst.material);
      mesh.source = desc.meshes[inst.mesh];
      scene->top_meshes_.push_back(std::move(mesh));
      continue;
    }
    if (instanced_index[inst.mesh] < 0) {
      instanced_index[inst.mesh] = int(scene->instanced_meshes_.size());
      Mesh mesh;
      mesh.vertex_count = data.positions.size();
      // Copy into room for the padding element, so the push_back does not reallocate.
      mesh.positions.reserve(mesh.vertex_count + 1);
      mesh.positions.assign(data.positions.begin(), data.positions.end());
      mesh.positions.push_back(glm::vec3(0.0f));  // Padding for Embree's 16-byte loads.
      mesh.normals = data.normals;
      mesh.triangles = data.triangles;
      mesh.triangle_materials = data.triangle_materials;
      mesh.source = desc.meshes[inst.mesh];
      scene->instanced_meshes_.push_back(std::move(mesh));
    }
    Instance instance;
    instance.mesh = uint32_t(instanced_index[inst.mesh]);
    instance.object_to_render = glm::mat4(to_render);
    instance.normal_to_render = glm::mat3(normal_matrix);
    instance.material = inst.material;
    scene->instances_.push_back(instance);
  }

  AccelInput input;
  input.spheres = scene->spheres_;
  const auto view = [](const Mesh& m) {
    return TriangleMeshView{std::span(m.positions.data(), m.vertex_count), m.triangles};
  };
  for (const Mesh& m : scene->top_meshes_) input.top_meshes.push_back(view(m));
  for (const Mesh& m : scene->instanced_meshes_) input.instanced_meshes.push_back(view(m));
  for (const Instance& inst : scene->instances_) {
    input.instances.push_back({inst.mesh, inst.object_to_render});
  }
  auto accelerator = EmbreeAccelerator::Build(input, desc.accel);
  if (!accelerator.ok()) return accelerator.status();
  scene->accelerator_ = *std::move(accelerator);
  return scene;
}

namespace {

// A sphere hit's place in a uv-mapped texture of `scale` cells (or repeats) per unit of u and v:
// u runs once around a circle of latitude (2 pi r sin(theta) long), v from pole to pole.
TextureSite SphereUvSite(const glm::dvec3& normal, double radius, double scale) {
  TextureSite site;
  const double sin_theta = std::sqrt(std::max(0.0, 1.0 - normal.y * normal.y));
  site.axes = 2;
  site.cells = glm::dvec3(SphereUv(normal) * scale, 0.0);
  site.cells_per_length =
      glm::dvec3(scale / (2.0 * std::numbers::pi * radius * std::max(sin_theta, 1e-6)),
                 scale / (std::numbers::pi * radius), 0.0);
  return site;
}

}  // namespace

void RenderScene::SphereSurface(const RayHit& hit, const Ray& ray, const SphereOrigin* origin,
                                SurfacePoint* surface) const {
  const uint32_t sphere = hit.primitive;
  const SphereView& s = spheres_[sphere];
  // The hit in double relative to the centre, from t in double as the intersection callback
  // solved it: Embree's float t is too coarse far away (ulp(1e8) = 8, so origin + float(t) * dir
  // can miss a unit sphere at 1e8 by several radii). The callback hands it over in the hit's u
  // and v; should they not hold it (float(t) must be Embree's t), it is solved again, exactly as
  // the callback solved it (same origin, same equation, the smallest root past t_near).
  const glm::dvec3 dir(ray.dir);
  const glm::dvec3 from_center = RayOriginFromCenter(ray.origin, origin, spheres_, sphere);
  double t_exact = SphereHitExactT(hit);
  if (!(float(t_exact) == hit.t)) [[unlikely]] {
    t_exact = IntersectSphereFrom(from_center, dir, s.radius, double(ray.t_near),
                                  std::numeric_limits<double>::infinity());
    if (!(t_exact >= 0.0)) t_exact = double(hit.t);  // Unreachable; keeps a hit a hit.
  }
  const glm::dvec3 along = from_center + t_exact * dir;
  const double length = glm::length(along);
  const glm::dvec3 normal = length > 0.0 ? along / length : -glm::normalize(dir);
  // Re-projected onto the sphere: the point's error is then only the final rounding.
  const glm::dvec3 offset = s.radius * normal;
  SurfacePoint& sp = *surface;
  sp.position = glm::vec3(s.center + offset);
  sp.position_error = Gamma(5) * glm::abs(sp.position);
  sp.geometric_normal = glm::vec3(normal);
  sp.shading_normal = sp.geometric_normal;
  sp.material = HitMaterial(hit);
  sp.sphere = sphere;
  sp.sphere_offset = offset;
  sp.texture.checker = nullptr;  // No texture unless the material has one (MeshSurface).
  sp.texture.image = nullptr;
  if (features_.textures) {
    const MaterialDesc& material = materials_[sp.material];
    if (const auto& image = material.diffuse_image) {
      // Image (s, t): u around, t = v from the north pole down, as the image's rows run.
      sp.texture = SphereUvSite(normal, s.radius, image->scale);
      sp.texture.image = &*image;
    } else if (const auto& texture = material.diffuse_texture) {
      TextureSite& site = sp.texture;
      site.checker = &*texture;
      const double scale = texture->scale;
      if (texture->mapping == TextureMapping::kObject) {
        // Object space is the offset from the centre; its cells are centred on it.
        site.axes = 3;
        site.cells = offset * scale + 0.5;
        site.cells_per_length = glm::dvec3(scale);
      } else {
        site = SphereUvSite(normal, s.radius, scale);
        site.checker = &*texture;
      }
    }
  }
}

TextureSite RenderScene::MeshTextureSite(TextureMapping mapping, double scale, const Mesh& mesh,
                                         const Instance* instance, uint32_t triangle, float b1,
                                         float b2) const {
  const MeshData& source = *mesh.source;
  const auto& tri = source.triangles[triangle];
  const double w1 = b1, w2 = b2, w0 = 1.0 - w1 - w2;
  // The triangle in render space, for its area: footprints are render-space lengths.
  glm::dvec3 q[3];
  for (int i = 0; i < 3; ++i) {
    q[i] = glm::dvec3(mesh.positions[tri[i]]);
    if (instance) q[i] = glm::dvec3(instance->object_to_render * glm::vec4(glm::vec3(q[i]), 1.0f));
  }
  const double render_area = glm::length(glm::cross(q[1] - q[0], q[2] - q[0]));
  // Texture units per unit length: the square root of the triangle's area ratio (the
  // isotropic "triangle LOD" of Ray Tracing Gems ch. 20).
  const auto per_length = [&](double texture_area) {
    return render_area > 0.0 ? scale * std::sqrt(texture_area / render_area) : 0.0;
  };
  TextureSite site;
  if (mapping == TextureMapping::kObject) {
    const glm::dvec3 p0(source.positions[tri[0]]), p1(source.positions[tri[1]]),
        p2(source.positions[tri[2]]);
    site.axes = 3;
    site.cells = (w0 * p0 + w1 * p1 + w2 * p2) * scale + 0.5;
    site.cells_per_length = glm::dvec3(per_length(glm::length(glm::cross(p1 - p0, p2 - p0))));
    return site;
  }
  // Build() refused uv-mapped textures on meshes without UVs.
  const glm::dvec2 t0(source.uvs[tri[0]]), t1(source.uvs[tri[1]]), t2(source.uvs[tri[2]]);
  const glm::dvec2 e1 = t1 - t0, e2 = t2 - t0;
  site.axes = 2;
  site.cells = glm::dvec3((w0 * t0 + w1 * t1 + w2 * t2) * scale, 0.0);
  site.cells_per_length =
      glm::dvec3(glm::dvec2(per_length(std::abs(e1.x * e2.y - e1.y * e2.x))), 0.0);
  return site;
}

void RenderScene::Surface(const RayHit& hit, const Ray& ray, SurfacePoint* surface,
                          const SphereOrigin* origin) const {
  switch (hit.kind) {
    case RayHit::Kind::kSphere:
      return SphereSurface(hit, ray, origin, surface);
    case RayHit::Kind::kTopMesh:
    case RayHit::Kind::kInstancedMesh: {
      MeshHitParts parts;
      StartSurface(hit, &parts);
      FinishSurface(parts, NormalizingScale(parts.geometric_length2),
                    NormalizingScale(parts.shading_length2), ray, surface);
      return;
    }
  }
}

// One copy per kind of mesh: a placed-once mesh's hit (the common one) then carries no transform
// code, and the register pressure of the instanced path stays out of it.
template <bool kInstanced>
void RenderScene::StartMeshSurface(const Mesh& mesh, const Instance* instance, uint32_t triangle,
                                   float b1, float b2, MeshHitParts* parts) const {
  const auto& tri = mesh.triangles[triangle];
  const glm::vec3 p0 = mesh.positions[tri[0]];
  const glm::vec3 p1 = mesh.positions[tri[1]];
  const glm::vec3 p2 = mesh.positions[tri[2]];
  const float b0 = 1.0f - b1 - b2;

  // Hit point from the triangle's vertices and barycentrics, with pbrt's bound. The bound takes
  // magnitudes with fabs (one `andps`): glm::abs is `x >= 0 ? x : -x`, a compare and blend per
  // component, and differs only in keeping -0 negative, which no user of the bound can see.
  const auto magnitude = [](const glm::vec3& v) {
    return glm::vec3(std::fabs(v.x), std::fabs(v.y), std::fabs(v.z));
  };
  glm::vec3 position = b0 * p0 + b1 * p1 + b2 * p2;
  glm::vec3 error = Gamma(7) * (magnitude(b0 * p0) + magnitude(b1 * p1) + magnitude(b2 * p2));
  glm::vec3 geometric = glm::cross(p1 - p0, p2 - p0);
  glm::vec3 shading(0.0f);
  if (!mesh.normals.empty()) {
    shading = b0 * mesh.normals[tri[0]] + b1 * mesh.normals[tri[1]] + b2 * mesh.normals[tri[2]];
  }
  if constexpr (kInstanced) {
    const PointWithError transformed = TransformPoint(instance->object_to_render, position, error);
    position = transformed.point;
    error = transformed.error;
    geometric = instance->normal_to_render * geometric;
    if (!mesh.normals.empty()) shading = instance->normal_to_render * shading;
  }
  parts->position = position;
  parts->error = error;
  parts->geometric = geometric;
  parts->shading = shading;
  parts->geometric_length2 = glm::dot(geometric, geometric);
  parts->shading_length2 = glm::dot(shading, shading);
  parts->material = TriangleMaterial(mesh, instance, triangle);
  parts->mesh = &mesh;
  parts->instance = instance;
  parts->triangle = triangle;
  parts->b1 = b1;
  parts->b2 = b2;
}

void RenderScene::FinishSurface(const MeshHitParts& parts, float geometric_scale,
                                float shading_scale, const Ray& ray, SurfacePoint* surface) const {
  const Mesh& mesh = *parts.mesh;
  SurfacePoint& sp = *surface;
  sp.position = parts.position;
  sp.position_error = parts.error;
  // Degenerate (zero-area) triangles have no normal; face the ray so shading stays finite.
  glm::vec3 geometric_normal;
  if (!TryNormalizeScaled(parts.geometric, parts.geometric_length2, geometric_scale,
                          &geometric_normal)) {
    geometric_normal = SafeNormalize(-ray.dir, glm::vec3(0.0f, 0.0f, 1.0f));
  }
  sp.geometric_normal = geometric_normal;
  glm::vec3 shading_normal;
  if (mesh.normals.empty() ||
      !TryNormalizeScaled(parts.shading, parts.shading_length2, shading_scale, &shading_normal)) {
    sp.shading_normal = geometric_normal;
  } else if (glm::dot(shading_normal, geometric_normal) < 0.0f) {
    sp.shading_normal = -shading_normal;
  } else {
    sp.shading_normal = shading_normal;
  }
  sp.material = parts.material;
  sp.sphere = SurfacePoint::kNoSphere;
  // No texture unless the material has one: the two pointers say so (TextureSite), and the rest
  // of the site is read only through them.
  sp.texture.checker = nullptr;
  sp.texture.image = nullptr;
  if (features_.textures) [[unlikely]] {
    MeshTexture(mesh, parts.instance, parts.triangle, parts.b1, parts.b2, &sp);
  }
}

bool RenderScene::StartSurface(RayHit::Kind kind, uint32_t geometry, uint32_t primitive, float u,
                               float v, MeshHitParts* parts) const {
  switch (kind) {
    case RayHit::Kind::kSphere:
      return false;
    case RayHit::Kind::kTopMesh:
      StartMeshSurface<false>(top_meshes_[geometry], nullptr, primitive, u, v, parts);
      return true;
    case RayHit::Kind::kInstancedMesh: {
      const Instance& instance = instances_[geometry];
      StartMeshSurface<true>(instanced_meshes_[instance.mesh], &instance, primitive, u, v, parts);
      return true;
    }
  }
  return false;
}

void RenderScene::MeshTexture(const Mesh& mesh, const Instance* instance, uint32_t triangle,
                              float b1, float b2, SurfacePoint* surface) const {
  const MaterialDesc& material = materials_[surface->material];
  if (const auto& image = material.diffuse_image) {
    surface->texture =
        MeshTextureSite(TextureMapping::kUv, image->scale, mesh, instance, triangle, b1, b2);
    surface->texture.image = &*image;
    surface->texture.cells.y = 1.0 - surface->texture.cells.y;  // v up; the image's rows run down.
  } else if (const auto& texture = material.diffuse_texture) {
    surface->texture =
        MeshTextureSite(texture->mapping, texture->scale, mesh, instance, triangle, b1, b2);
    surface->texture.checker = &*texture;
  }
}

}  // namespace tilecast
