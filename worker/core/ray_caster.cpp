#include "worker/core/ray_caster.h"

#include <algorithm>
#include <cmath>

#include "worker/core/float_util.h"

namespace tilecast {
namespace {

// Shadow rays towards a light position stop short of it (pbrt's ShadowEpsilon), so that
// geometry exactly at the light does not occlude it.
constexpr float kShadowEpsilon = 1e-4f;

// Radiance per camera sample is capped so that no NaN or Inf ever reaches a pixel, even when a
// huge (finite) light intensity overflows float: NaN becomes 0, anything above kMaxSampleValue
// becomes kMaxSampleValue (low enough that 65536 samples still sum to a finite float).
constexpr float kMaxSampleValue = 1e30f;
Rgb KeepFinite(Rgb c, RenderStats* stats) {
  bool clamped = false;
  for (int i = 0; i < 3; ++i) {
    if (std::isnan(c[i])) {
      c[i] = 0.0f;
      clamped = true;
    } else if (c[i] > kMaxSampleValue) {
      c[i] = kMaxSampleValue;
      clamped = true;
    }
  }
  stats->clamped_samples += clamped;
  return c;
}

bool IsBlack(const Rgb& c) { return c.r <= 0.0f && c.g <= 0.0f && c.b <= 0.0f; }

float SmoothStep(float edge0, float edge1, float x) {
  if (edge1 <= edge0) return x >= edge1 ? 1.0f : 0.0f;
  const float t = std::clamp((x - edge0) / (edge1 - edge0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

// Unpolarised Fresnel reflectance of a dielectric interface; eta = n_incident / n_transmitted.
float FresnelDielectric(float cos_incident, float cos_transmitted, float eta) {
  const float rs = (eta * cos_incident - cos_transmitted) / (eta * cos_incident + cos_transmitted);
  const float rp = (cos_incident - eta * cos_transmitted) / (cos_incident + eta * cos_transmitted);
  return 0.5f * (rs * rs + rp * rp);
}

}  // namespace

RayCaster::RayCaster(const RenderScene& scene, const RenderSettings& settings, RenderStats* stats)
    : scene_(scene),
      settings_(settings),
      stats_(stats),
      camera_(scene.camera(), settings.width, settings.height),
      // No recursion at all when nothing in the scene reflects or refracts.
      max_depth_(scene.features().reflection || scene.features().refraction ? settings.max_depth
                                                                            : 0) {}

void RayCaster::SamplePixelPacket(int block_x, int y, int sample_index, int lane_begin,
                                  int lane_end, Rgb (&colors)[kPacketSize]) const {
  Ray rays[kPacketSize];
  bool active[kPacketSize];
  for (int i = 0; i < kPacketSize; ++i) {
    const int x = block_x + i;
    // Lanes beyond the image edge stay empty; which lanes those are depends only on the image.
    active[i] = x < settings_.width;
    if (!active[i]) continue;
    float jitter_x = 0.5f;
    float jitter_y = 0.5f;
    if (settings_.spp > 1) {
      const uint32_t pattern = HashUint32(
          settings_.seed ^ HashUint32(uint32_t(x) * 0x9e3779b1u ^ HashUint32(uint32_t(y))));
      CorrelatedMultiJitter(uint32_t(sample_index), uint32_t(settings_.spp), pattern, &jitter_x,
                            &jitter_y);
    }
    rays[i] = camera_.ConstructRayThroughPixel(float(x) + jitter_x, float(y) + jitter_y);
  }
  RayHit hits[kPacketSize];
  bool found[kPacketSize];
  scene_.accelerator().Intersect8(rays, active, hits, found);
  stats_->primary_rays += uint64_t(lane_end - lane_begin);
  for (int i = lane_begin; i < lane_end; ++i) {
    if (!found[i]) {
      colors[i] = scene_.background();
      continue;
    }
    SurfacePoint surface;
    scene_.Surface(hits[i], rays[i], &surface);
    SampleStream random(settings_.seed, uint32_t(block_x + i), uint32_t(y), uint32_t(sample_index));
    colors[i] = KeepFinite(Shade(rays[i], surface, 0, random), stats_);
  }
}

bool RayCaster::FindIntersection(const Ray& ray, bool coherent, SurfacePoint* surface) const {
  RayHit hit;
  if (!scene_.accelerator().Intersect(ray, coherent, &hit)) return false;
  scene_.Surface(hit, ray, surface);
  return true;
}

Rgb RayCaster::GetColor(const Ray& ray, int depth, bool coherent, SampleStream& random) const {
  SurfacePoint surface;
  if (!FindIntersection(ray, coherent, &surface)) return scene_.background();
  return Shade(ray, surface, depth, random);
}

Rgb RayCaster::Shade(const Ray& ray, const SurfacePoint& surface, int depth,
                     SampleStream& random) const {
  const MaterialDesc& material = scene_.materials()[surface.material];

  // Orient both normals towards the side the ray came from.
  const bool front_face = glm::dot(ray.dir, surface.geometric_normal) < 0.0f;
  const glm::vec3 facing_geometric =
      front_face ? surface.geometric_normal : -surface.geometric_normal;
  const glm::vec3 normal = front_face ? surface.shading_normal : -surface.shading_normal;
  const glm::vec3 to_eye = -ray.dir;

  Rgb color = material.emission + scene_.ambient() * material.ambient;
  if (!IsBlack(material.diffuse) || !IsBlack(material.specular)) {
    // Direct lighting works with the normal on the viewer's side (shadow-ray offsets too).
    SurfacePoint facing = surface;
    facing.geometric_normal = facing_geometric;
    color += DirectLight(facing, material, normal, to_eye, random);
  }
  if (depth >= max_depth_) return color;

  Rgb reflect_weight = material.reflectivity;
  Rgb refract_weight(0.0f);
  glm::vec3 refracted(0.0f);
  if (material.IsTransparent()) {
    const float eta = front_face ? 1.0f / material.ior : material.ior;
    const float cos_incident = std::clamp(glm::dot(to_eye, normal), 0.0f, 1.0f);
    const float sin2_transmitted = eta * eta * (1.0f - cos_incident * cos_incident);
    float reflectance = 1.0f;  // Total internal reflection unless refraction is possible.
    if (sin2_transmitted < 1.0f) {
      const float cos_transmitted = std::sqrt(1.0f - sin2_transmitted);
      reflectance = FresnelDielectric(cos_incident, cos_transmitted, eta);
      refracted = glm::normalize(eta * ray.dir + (eta * cos_incident - cos_transmitted) * normal);
      refract_weight = material.transparency * (1.0f - reflectance);
    }
    reflect_weight += material.transparency * reflectance;
  }

  if (!IsBlack(reflect_weight)) {
    glm::vec3 reflected = glm::reflect(ray.dir, normal);
    // An interpolated normal can send the mirror ray below the surface; use the true one then.
    if (glm::dot(reflected, facing_geometric) <= 0.0f)
      reflected = glm::reflect(ray.dir, facing_geometric);
    color += reflect_weight * TraceSecondary(surface, facing_geometric, reflected, depth, random);
  }
  if (!IsBlack(refract_weight) && glm::dot(refracted, facing_geometric) < 0.0f) {
    color += refract_weight * TraceSecondary(surface, facing_geometric, refracted, depth, random);
  }
  return color;
}

Rgb RayCaster::TraceSecondary(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                              const glm::vec3& dir, int depth, SampleStream& random) const {
  Ray next;
  // The offset goes to whichever side `dir` leaves towards: outside for reflection, inside for
  // refraction.
  next.origin = OffsetRayOrigin(surface.position, surface.position_error, facing_geometric, dir);
  next.dir = dir;
  ++stats_->secondary_rays;
  return GetColor(next, depth + 1, /*coherent=*/false, random);
}

bool RayCaster::Visible(const SurfacePoint& surface, const glm::vec3& to_light,
                        const glm::vec3* light_position) const {
  Ray shadow;
  shadow.origin =
      OffsetRayOrigin(surface.position, surface.position_error, surface.geometric_normal, to_light);
  if (light_position != nullptr) {
    // Segment from the offset origin to the light: t in [0, 1 - epsilon].
    shadow.dir = *light_position - shadow.origin;
    shadow.t_far = 1.0f - kShadowEpsilon;
  } else {
    shadow.dir = to_light;
  }
  ++stats_->shadow_rays;
  return !scene_.accelerator().Occluded(shadow, /*coherent=*/false);
}

Rgb RayCaster::DirectLight(const SurfacePoint& surface, const MaterialDesc& material,
                           const glm::vec3& normal, const glm::vec3& to_eye,
                           SampleStream& random) const {
  Rgb total(0.0f);
  // Lambert + Blinn-Phong for light arriving from unit direction `l` with irradiance `e`.
  const auto shade = [&](const glm::vec3& l, const Rgb& e) {
    const float n_dot_l = glm::dot(normal, l);
    const glm::vec3 half_vector = glm::normalize(l + to_eye);
    const float n_dot_h = std::max(0.0f, glm::dot(normal, half_vector));
    return e *
           (material.diffuse * n_dot_l + material.specular * std::pow(n_dot_h, material.shininess));
  };
  // Light from a point: shadow ray to exactly short of the point itself.
  const auto point_contribution = [&](const RenderLight& light, const glm::vec3& target,
                                      const Rgb& strength) {
    const glm::vec3 to_target = target - surface.position;
    const float distance2 = glm::dot(to_target, to_target);
    if (!(distance2 > 0.0f)) return Rgb(0.0f);
    const glm::vec3 l = to_target / std::sqrt(distance2);
    if (glm::dot(normal, l) <= 0.0f || glm::dot(surface.geometric_normal, l) <= 0.0f) {
      return Rgb(0.0f);
    }
    if (light.casts_shadows && !Visible(surface, l, &target)) return Rgb(0.0f);
    return shade(l, strength / distance2);
  };

  for (const RenderLight& light : scene_.lights()) {
    switch (light.type) {
      case LightType::kDirectional: {
        const glm::vec3 l = -light.direction;
        if (glm::dot(normal, l) <= 0.0f || glm::dot(surface.geometric_normal, l) <= 0.0f) break;
        if (light.casts_shadows && !Visible(surface, l, nullptr)) break;
        total += shade(l, light.radiance);
        break;
      }
      case LightType::kPoint:
        total += point_contribution(light, light.position, light.radiance);
        break;
      case LightType::kSpot: {
        const glm::vec3 from_light = glm::normalize(surface.position - light.position);
        const float falloff =
            SmoothStep(light.cos_outer, light.cos_inner, glm::dot(from_light, light.direction));
        if (falloff > 0.0f)
          total += point_contribution(light, light.position, light.radiance * falloff);
        break;
      }
      case LightType::kArea: {
        const int requested = settings_.light_samples > 0 ? settings_.light_samples : light.samples;
        const Strata grid = StrataFor(requested);
        const int side = grid.cols;  // Square grid: side * side >= requested.
        const float weight = 1.0f / float(side * side);
        for (int j = 0; j < side; ++j) {
          for (int i = 0; i < side; ++i) {
            const float a = (float(i) + random.Next()) / float(side);
            const float b = (float(j) + random.Next()) / float(side);
            const glm::vec3 target = light.position + a * light.edge_u + b * light.edge_v;
            const glm::vec3 from_light = surface.position - target;
            const float length = glm::length(from_light);
            if (!(length > 0.0f)) continue;
            const float cos_light = glm::dot(light.normal, from_light / length);
            if (cos_light <= 0.0f) continue;  // Behind the one-sided emitter.
            total += point_contribution(light, target, light.radiance * (cos_light * weight));
          }
        }
        break;
      }
    }
  }
  return total;
}

}  // namespace tilecast
