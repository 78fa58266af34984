#include "worker/core/ray_caster.h"

#include <algorithm>
#include <cmath>

#include "worker/core/float_util.h"

namespace tilecast {
namespace {

// Shadow rays towards a light position stop short of it (pbrt's ShadowEpsilon), so that
// geometry exactly at the light does not occlude it.
constexpr float kShadowEpsilon = 1e-4f;

constexpr float kInvPi = 0.318309886183790672f;
constexpr float kInvEightPi = kInvPi / 8.0f;

// Radiance per camera sample is capped so that no NaN or Inf ever reaches a pixel, even when a
// huge (finite) light intensity overflows float: NaN becomes 0, anything above kMaxSampleValue
// becomes kMaxSampleValue (low enough that 65536 samples still sum to a finite float).
constexpr float kMaxSampleValue = 1e30f;
// Out of line: almost every sample is finite and below the cap, and KeepFinite's check of that
// stays small enough to inline.
[[gnu::noinline]] Rgb ClampToFinite(Rgb c, RenderStats* stats) {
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
inline Rgb KeepFinite(const Rgb& c, RenderStats* stats) {
  // False for NaN as for values above the cap.
  if (c.r <= kMaxSampleValue && c.g <= kMaxSampleValue && c.b <= kMaxSampleValue) [[likely]] {
    return c;
  }
  return ClampToFinite(c, stats);
}

// How far direction w points out of a sphere at a surface point: w . offset, in double (< 0:
// into the sphere), computed once by callers that also branch on it. Where a ray from there
// along w starts, exactly (SphereOrigin): moved radially by 2^-44 r, outwards where that is
// >= 0, inwards otherwise. The sphere's own test from there then cannot find the point again: it
// computes c = |f|^2 - r^2 with ~4 ulps (2^-51 r^2) of error, and the move makes |c| = 2^-43 r^2,
// 256 times more. A relative move keeps images exactly scale-equivariant under powers of two, and
// 6e-14 r is invisible.
double Outwardness(const SurfacePoint& surface, const glm::vec3& w) {
  return glm::dot(glm::dvec3(w), surface.sphere_offset);
}
SphereOrigin LeaveSphere(const SurfacePoint& surface, double outwardness) {
  constexpr double kRadialStep = 0x1p-44;
  const double side = outwardness >= 0.0 ? 1.0 : -1.0;
  return {surface.sphere, surface.sphere_offset * (1.0 + side * kRadialStep)};
}

bool IsBlack(const Rgb& c) { return c.r <= 0.0f && c.g <= 0.0f && c.b <= 0.0f; }

// True when every channel of a path weight is below `cutoff` (0: never).
bool BelowWeight(const Rgb& weight, float cutoff) {
  return weight.r < cutoff && weight.g < cutoff && weight.b < cutoff;
}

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
      // Splatting weighs samples itself (render_tile.cpp); only importance sampling draws them.
      importance_sample_filter_(!IsUnitBox(settings.filter) && !SplatsFilter(settings)),
      filter_(importance_sample_filter_ ? settings.filter : PixelFilter{}),
      splat_border_(TracedBorder(settings)),
      // A camera ray's cone spreads by one pixel's angle, 2 tan(vfov / 2) / height radians,
      // divided by sqrt(spp): the stratified samples of a pixel each stand for their own
      // 1/spp of it, and the pixel average does the rest. Otherwise the texture would be
      // blurred twice, by the cones and by the samples' spread, and more samples would never
      // remove that bias.
      pixel_spread_(scene.features().textures &&
                            scene.texture_filtering() == TextureFiltering::kCone
                        ? float(2.0 * std::tan(glm::radians(scene.camera().vfov_deg) / 2.0) /
                                (settings.height * std::sqrt(double(settings.spp))))
                        : 0.0f),
      max_depth_(scene.features().reflection || scene.features().refraction ? settings.max_depth
                                                                            : 0),
      // Textures only change the diffuse reflectance, which only lights read.
      shading_reads_surface_(!scene.lights().empty() || max_depth_ > 0) {}

void RayCaster::PrepareCameraPacket(int block_x, int y, int sample_index, PacketSamples& out,
                                    RayPacket* rays, bool (&active)[kPacketSize]) const {
  // Rows outside the image and its splatting border stay empty, as lanes do; which those are
  // depends only on the image.
  const bool row_active = y >= -splat_border_ && y < settings_.height + splat_border_;
  // Pixel centres first, one loop per array so that each becomes vector stores: the camera
  // reads them as vectors, and loads over lane-by-lane stores would stall.
  for (int i = 0; i < kPacketSize; ++i) out.weights[i] = 1.0f;
  for (int i = 0; i < kPacketSize; ++i) out.x[i] = float(block_x + i) + 0.5f;
  for (int i = 0; i < kPacketSize; ++i) out.y[i] = float(y) + 0.5f;
  for (int i = 0; i < kPacketSize; ++i) {
    const int x = block_x + i;
    active[i] = row_active && x >= -splat_border_ && x < settings_.width + splat_border_;
  }
  for (int i = 0; i < kPacketSize && settings_.spp > 1; ++i) {
    if (!active[i]) continue;
    const int x = block_x + i;
    float jitter_x = 0.5f;
    float jitter_y = 0.5f;
    const uint32_t pattern = HashUint32(
        settings_.seed ^ HashUint32(uint32_t(x) * 0x9e3779b1u ^ HashUint32(uint32_t(y))));
    CorrelatedMultiJitter(uint32_t(sample_index), uint32_t(settings_.spp), pattern, &jitter_x,
                          &jitter_y);
    if (importance_sample_filter_) {
      // The stratified jitter, warped into offsets distributed as the filter.
      float offset_x = 0.0f;
      float offset_y = 0.0f;
      out.weights[i] = filter_.Sample(jitter_x, &offset_x) * filter_.Sample(jitter_y, &offset_y);
      jitter_x = 0.5f + offset_x;
      jitter_y = 0.5f + offset_y;
    }
    out.x[i] = float(x) + jitter_x;
    out.y[i] = float(y) + jitter_y;
  }
  camera_.ConstructRaysThroughPixels(out.x, out.y, rays);
}

void RayCaster::ShadeCameraPacket(int block_x, int y, int sample_index, int lane_begin,
                                  int lane_end, const RayPacket& rays,
                                  const EmbreeAccelerator::PacketHits& hits,
                                  PacketSamples& out) const {
  stats_->primary_rays += uint64_t(lane_end - lane_begin);
  if (!shading_reads_surface_) {
    // What Shade would return, without the surface it would not read.
    for (int i = lane_begin; i < lane_end; ++i) {
      out.colors[i] =
          hits.found[i]
              ? KeepFinite(EmittedAndAmbient(scene_.materials()[scene_.HitMaterial(hits.hit(i))]),
                           stats_)
              : scene_.background();
    }
    return;
  }
  // Mesh hits in two steps (RenderScene::StartSurface): first every lane's hit point and
  // unnormalised normals, then the normals' square roots and divisions for all lanes at once, in
  // SIMD (the same bits as one by one), then the rest lane by lane.
  RenderScene::MeshHitParts parts[kPacketSize];
  bool mesh_hit[kPacketSize];
  float geometric_length2[kPacketSize];
  float shading_length2[kPacketSize];
  for (int i = 0; i < kPacketSize; ++i) {
    mesh_hit[i] = i >= lane_begin && i < lane_end && hits.found[i] &&
                  scene_.StartSurface(hits.kind[i], hits.geometry[i], hits.primitive[i], hits.u[i],
                                      hits.v[i], &parts[i]);
    geometric_length2[i] = mesh_hit[i] ? parts[i].geometric_length2 : 1.0f;
    shading_length2[i] = mesh_hit[i] ? parts[i].shading_length2 : 1.0f;
  }
  float geometric_scale[kPacketSize];
  float shading_scale[kPacketSize];
  for (int i = 0; i < kPacketSize; ++i) {
    geometric_scale[i] = RenderScene::NormalizingScale(geometric_length2[i]);
  }
  for (int i = 0; i < kPacketSize; ++i) {
    shading_scale[i] = RenderScene::NormalizingScale(shading_length2[i]);
  }
  // One for the packet: Surface overwrites every field a hit's shading reads, so the lanes need
  // not clear their own (a SurfacePoint is ~170 bytes).
  SurfacePoint surface;
  for (int i = lane_begin; i < lane_end; ++i) {
    if (!hits.found[i]) {
      out.colors[i] = scene_.background();
      continue;
    }
    const Ray ray = rays.ray(i);
    if (mesh_hit[i]) {
      scene_.FinishSurface(parts[i], geometric_scale[i], shading_scale[i], ray, &surface);
    } else {
      scene_.Surface(hits.hit(i), ray, &surface);
    }
    SampleStream random(settings_.seed, uint32_t(block_x + i), uint32_t(y), uint32_t(sample_index));
    out.colors[i] =
        KeepFinite(Shade(ray, surface, 0, Rgb(1.0f), random, RayCone{0.0f, pixel_spread_}), stats_);
  }
}

void RayCaster::SamplePixelPacket(int block_x, int y, int sample_index, int lane_begin,
                                  int lane_end, PacketSamples& out) const {
  RayPacket rays;
  bool active[kPacketSize];
  PrepareCameraPacket(block_x, y, sample_index, out, &rays, active);
  EmbreeAccelerator::PacketHits hits;
  scene_.accelerator().Intersect8(rays, active, &hits);
  ShadeCameraPacket(block_x, y, sample_index, lane_begin, lane_end, rays, hits, out);
}

void RayCaster::SamplePixelBlock(int block_x, int block_y, int sample_index, int row_begin,
                                 int row_end, int lane_begin, int lane_end,
                                 PacketSamples (&out)[kPacketSize]) const {
  RayPacket rays[kPacketSize];
  bool active[kPacketSize][kPacketSize];
  for (int row = 0; row < kPacketSize; ++row) {
    PrepareCameraPacket(block_x, block_y + row, sample_index, out[row], &rays[row], active[row]);
  }
  EmbreeAccelerator::PacketHits hits[kPacketSize];
  scene_.accelerator().IntersectStream(rays, active, hits);
  for (int row = row_begin; row < row_end; ++row) {
    ShadeCameraPacket(block_x, block_y + row, sample_index, lane_begin, lane_end, rays[row],
                      hits[row], out[row]);
  }
}

bool RayCaster::FindIntersection(const Ray& ray, bool coherent, SurfacePoint* surface,
                                 const SphereOrigin* origin) const {
  RayHit hit;
  if (!scene_.accelerator().Intersect(ray, coherent, &hit, origin)) return false;
  scene_.Surface(hit, ray, surface, origin);
  return true;
}

Rgb RayCaster::GetColor(const Ray& ray, int depth, bool coherent, SampleStream& random,
                        const SphereOrigin* origin, RayCone cone, const Rgb& weight) const {
  SurfacePoint surface(SurfacePoint::ForOverwrite{});
  if (!FindIntersection(ray, coherent, &surface, origin)) return scene_.background();
  return Shade(ray, surface, depth, weight, random, cone);
}

Rgb RayCaster::Shade(const Ray& ray, const SurfacePoint& surface, int depth, const Rgb& weight,
                     SampleStream& random, RayCone cone) const {
  const MaterialDesc& material = scene_.materials()[surface.material];

  // Orient both normals towards the side the ray came from.
  const bool front_face = glm::dot(ray.dir, surface.geometric_normal) < 0.0f;
  const glm::vec3 facing_geometric =
      front_face ? surface.geometric_normal : -surface.geometric_normal;
  const glm::vec3 normal = front_face ? surface.shading_normal : -surface.shading_normal;
  const glm::vec3 to_eye = -ray.dir;

  Rgb color = EmittedAndAmbient(material);
  // The cone's width where it meets the surface. A converging cone (after a lens-like
  // refraction) passes through a point and widens again, hence the absolute value.
  // Cones exist only in scenes with cone-filtered textures; others skip the distance here.
  const float hit_width =
      pixel_spread_ > 0.0f
          ? std::abs(cone.width + cone.spread * glm::length(surface.position - ray.origin))
          : 0.0f;
  Rgb diffuse = material.diffuse;
  if (surface.texture.checker != nullptr || surface.texture.image != nullptr) {
    const float cos_view = glm::dot(glm::normalize(ray.dir), surface.geometric_normal);
    const double footprint = ConeFootprint(hit_width, cos_view);
    diffuse = surface.texture.checker != nullptr
                  ? EvaluateChecker(surface.texture, footprint)
                  : EvaluateImage(surface.texture, *scene_.texture_images(), footprint);
  }
  if (!scene_.lights().empty() && (!IsBlack(diffuse) || !IsBlack(material.specular))) {
    // Direct lighting works with the normal on the viewer's side (shadow-ray offsets too).
    color += DirectLight(surface, facing_geometric, material, diffuse, normal, to_eye, random);
  }
  if (depth >= max_depth_) return color;

  // How the surface bends the cone (Ray Tracing Gems ch. 20): a sphere's normals turn by
  // width / radius across the footprint, outwards seen from outside (convex), inwards from
  // inside; triangles are treated as flat. Only textured scenes carry cones at all.
  float curvature = 0.0f;
  if (pixel_spread_ > 0.0f && surface.sphere != SurfacePoint::kNoSphere) {
    curvature = float(1.0 / scene_.sphere(surface.sphere).radius) * (front_face ? 1.0f : -1.0f);
  }
  const float cos_incident = std::clamp(glm::dot(to_eye, normal), 0.0f, 1.0f);
  Rgb reflect_weight = material.reflectivity;
  Rgb refract_weight(0.0f);
  glm::vec3 refracted(0.0f);
  RayCone refracted_cone{hit_width, cone.spread};
  if (material.IsTransparent()) {
    const float eta = front_face ? 1.0f / material.ior : material.ior;
    const float sin2_transmitted = eta * eta * (1.0f - cos_incident * cos_incident);
    float reflectance = 1.0f;  // Total internal reflection unless refraction is possible.
    if (sin2_transmitted < 1.0f) {
      const float cos_transmitted = std::sqrt(1.0f - sin2_transmitted);
      reflectance = FresnelDielectric(cos_incident, cos_transmitted, eta);
      refracted = glm::normalize(eta * ray.dir + (eta * cos_incident - cos_transmitted) * normal);
      refract_weight = material.transparency * (1.0f - reflectance);
      // The refracted direction turns by (eta cos_i - cos_t) times the normal's turn.
      refracted_cone.spread += (eta * cos_incident - cos_transmitted) * curvature * hit_width;
    }
    reflect_weight += material.transparency * reflectance;
  }

  // Adaptive tree depth (Hall and Greenberg 1983; POV-Ray's adc_bailout): a ray whose weight in
  // the pixel, the product of the reflection and transmission factors along its path, is below
  // min_ray_weight in every channel is not traced. Its light is lost, at most that fraction of
  // what it would have carried; the cut depends on the path alone, so the bits still do not
  // depend on tiles or threads.
  const Rgb reflect_path_weight = weight * reflect_weight;
  const Rgb refract_path_weight = weight * refract_weight;
  if (!IsBlack(reflect_weight) && !BelowWeight(reflect_path_weight, settings_.min_ray_weight)) {
    glm::vec3 reflected = glm::reflect(ray.dir, normal);
    // An interpolated normal can send the mirror ray below the surface; use the true one then.
    if (glm::dot(reflected, facing_geometric) <= 0.0f)
      reflected = glm::reflect(ray.dir, facing_geometric);
    // The mirror direction turns by 2 cos_i times the normal's turn.
    const RayCone reflected_cone{hit_width,
                                 cone.spread + 2.0f * cos_incident * curvature * hit_width};
    color += reflect_weight * TraceSecondary(surface, facing_geometric, reflected, depth,
                                             reflect_path_weight, random, reflected_cone);
  }
  if (!IsBlack(refract_weight) && !BelowWeight(refract_path_weight, settings_.min_ray_weight) &&
      glm::dot(refracted, facing_geometric) < 0.0f) {
    color += refract_weight * TraceSecondary(surface, facing_geometric, refracted, depth,
                                             refract_path_weight, random, refracted_cone);
  }
  return color;
}

Rgb RayCaster::TraceSecondary(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                              const glm::vec3& dir, int depth, const Rgb& weight,
                              SampleStream& random, RayCone cone) const {
  Ray next;
  next.dir = dir;
  ++stats_->secondary_rays;
  if (surface.sphere != SurfacePoint::kNoSphere) {
    const SphereOrigin origin = LeaveSphere(surface, Outwardness(surface, dir));
    next.origin = glm::vec3(scene_.sphere(origin.sphere).center + origin.offset);
    return GetColor(next, depth + 1, /*coherent=*/false, random, &origin, cone, weight);
  }
  // The offset goes to whichever side `dir` leaves towards: outside for reflection, inside for
  // refraction.
  next.origin = OffsetRayOrigin(surface.position, surface.position_error, facing_geometric, dir);
  return GetColor(next, depth + 1, /*coherent=*/false, random, nullptr, cone, weight);
}

bool RayCaster::Visible(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                        const glm::vec3& to_light, const glm::vec3* light_position,
                        const glm::dvec3* exact_light_position) const {
  Ray shadow;
  if (surface.sphere != SurfacePoint::kNoSphere) {
    const SphereView& sphere = scene_.sphere(surface.sphere);
    const glm::dvec3& center = sphere.center;
    // A shadow ray into the sphere it leaves (from a point seen from inside it, such as the
    // inner surface of glass, which is opaque to shadow rays) is blocked by that sphere on its
    // way out, unless the light is inside too. For a light more than a diameter from the
    // centre the exit lies in the first two thirds of the ray, so the full query could only
    // say "occluded": answered without it. (Every such point of the Whitted glass sphere asked
    // Embree, a fifth of that scene's shadow rays.)
    const double outwardness = Outwardness(surface, to_light);
    if (outwardness < 0.0) {
      if (exact_light_position == nullptr) return false;
      const glm::dvec3 light_from_center = *exact_light_position - center;
      if (glm::dot(light_from_center, light_from_center) >= 4.0 * sphere.radius * sphere.radius) {
        return false;
      }
    }
    ++stats_->shadow_rays;
    const SphereOrigin origin = LeaveSphere(surface, outwardness);
    shadow.origin = glm::vec3(center + origin.offset);
    if (exact_light_position != nullptr) {
      // t in [0, 1 - epsilon] from the exact origin towards the light.
      shadow.dir = glm::vec3((*exact_light_position - center) - origin.offset);
      shadow.t_far = 1.0f - kShadowEpsilon;
    } else {
      shadow.dir = to_light;
    }
    return !scene_.accelerator().Occluded(shadow, /*coherent=*/false, &origin);
  }
  ++stats_->shadow_rays;
  shadow.origin =
      OffsetRayOrigin(surface.position, surface.position_error, facing_geometric, to_light);
  if (light_position != nullptr) {
    // Segment from the offset origin to the light: t in [0, 1 - epsilon].
    shadow.dir = *light_position - shadow.origin;
    shadow.t_far = 1.0f - kShadowEpsilon;
  } else {
    shadow.dir = to_light;
  }
  return !scene_.accelerator().Occluded(shadow, /*coherent=*/false);
}

Rgb RayCaster::DirectLight(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                           const MaterialDesc& material, const Rgb& diffuse,
                           const glm::vec3& normal, const glm::vec3& to_eye,
                           SampleStream& random) const {
  Rgb total(0.0f);
  // Reflected radiance f * E * cos for light arriving from unit direction `l` with irradiance
  // `e` at normal incidence. The BRDF is Lambert's rho/pi plus the energy-normalised Blinn-Phong
  // lobe ks (s + 8) / (8 pi) (n.h)^s (Akenine-Moeller et al., Real-Time Rendering 4th ed.,
  // 9.8.1), so `diffuse` and `specular` are reflectances and a scene lit in pbrt's or Mitsuba's
  // units looks as it does there.
  const bool has_specular = !IsBlack(material.specular);
  const float specular_scale = has_specular ? (material.shininess + 8.0f) * kInvEightPi : 0.0f;
  const Rgb diffuse_brdf = diffuse * kInvPi;
  const auto shade = [&](const glm::vec3& l, const Rgb& e) {
    const float n_dot_l = glm::dot(normal, l);
    Rgb brdf = diffuse_brdf;
    if (has_specular) {
      const glm::vec3 half_vector = glm::normalize(l + to_eye);
      const float n_dot_h = std::max(0.0f, glm::dot(normal, half_vector));
      brdf += material.specular * (specular_scale * std::pow(n_dot_h, material.shininess));
    }
    return e * (brdf * n_dot_l);
  };
  // The vector from the shading point to a point given in float and in double. On a sphere it
  // is taken in double relative to the centre: both float positions are only good to
  // ulp(distance from the camera), far coarser than the sphere far away.
  const bool on_sphere = surface.sphere != SurfacePoint::kNoSphere;
  const auto vector_to = [&](const glm::vec3& target, const glm::dvec3& exact_target) {
    if (!on_sphere) return target - surface.position;
    return glm::vec3((exact_target - scene_.sphere(surface.sphere).center) - surface.sphere_offset);
  };
  // Light from a point: shadow ray to exactly short of the point itself.
  const auto point_contribution = [&](const RenderLight& light, const glm::vec3& target,
                                      const glm::dvec3& exact_target, const Rgb& strength) {
    const glm::vec3 to_target = vector_to(target, exact_target);
    const float distance2 = glm::dot(to_target, to_target);
    if (!(distance2 > 0.0f)) return Rgb(0.0f);
    const glm::vec3 l = to_target / std::sqrt(distance2);
    if (glm::dot(normal, l) <= 0.0f || glm::dot(facing_geometric, l) <= 0.0f) {
      return Rgb(0.0f);
    }
    if (light.casts_shadows && !Visible(surface, facing_geometric, l, &target, &exact_target))
      return Rgb(0.0f);
    return shade(l, strength / distance2);
  };

  for (const RenderLight& light : scene_.lights()) {
    switch (light.type) {
      case LightType::kDirectional: {
        const glm::vec3 l = -light.direction;
        if (glm::dot(normal, l) <= 0.0f || glm::dot(facing_geometric, l) <= 0.0f) break;
        if (light.casts_shadows && !Visible(surface, facing_geometric, l, nullptr, nullptr)) break;
        total += shade(l, light.strength);
        break;
      }
      case LightType::kPoint:
        total += point_contribution(light, light.position, light.exact_position, light.strength);
        break;
      case LightType::kSpot: {
        const glm::vec3 from_light =
            glm::normalize(-vector_to(light.position, light.exact_position));
        const float falloff =
            SmoothStep(light.cos_outer, light.cos_inner, glm::dot(from_light, light.direction));
        if (falloff > 0.0f) {
          total += point_contribution(light, light.position, light.exact_position,
                                      light.strength * falloff);
        }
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
            const glm::dvec3 exact_target = on_sphere ? light.exact_position +
                                                            double(a) * glm::dvec3(light.edge_u) +
                                                            double(b) * glm::dvec3(light.edge_v)
                                                      : glm::dvec3(0.0);
            const glm::vec3 from_light = -vector_to(target, exact_target);
            const float length = glm::length(from_light);
            if (!(length > 0.0f)) continue;
            const float cos_light = glm::dot(light.normal, from_light / length);
            if (cos_light <= 0.0f) continue;  // Behind the one-sided emitter.
            total += point_contribution(light, target, exact_target,
                                        light.strength * (cos_light * weight));
          }
        }
        break;
      }
    }
  }
  return total;
}

}  // namespace tilecast
