// Scenes and oracles shared by the numerics suite. Every scene takes a uniform scale `s` and a
// translation `T` so that one description can be rendered at the comfortable scale (s = 1,
// T = 0) and at the extremes, and compared against itself.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "common/types/image.h"
#include "tests/core/test_scenes.h"
#include "worker/core/float_util.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/core/scene_desc.h"

namespace tilecast::numerics {

using testing::AddMaterial;
using testing::AddMesh;
using testing::AddQuad;
using testing::Build;
using testing::Diffuse;
using testing::Emissive;
using testing::RenderWhole;
using testing::Settings;

// The closed unit cube [0,1]^3, outward-facing triangles.
inline std::shared_ptr<MeshData> CubeMesh(const std::string& name) {
  auto mesh = std::make_shared<MeshData>();
  mesh->name = name;
  mesh->positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                     {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  mesh->triangles = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                     {3, 6, 2}, {3, 7, 6}, {0, 4, 7}, {0, 7, 3}, {1, 2, 6}, {1, 6, 5}};
  return mesh;
}

// Subdivided icosahedron projected onto the unit sphere: a closed, watertight mesh.
inline std::shared_ptr<MeshData> IcosphereMesh(int subdivisions) {
  auto mesh = std::make_shared<MeshData>();
  mesh->name = "icosphere";
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<glm::dvec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                               {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                               {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<uint32_t, 3>> f = {
      {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : v) p = glm::normalize(p);
  for (int level = 0; level < subdivisions; ++level) {
    std::vector<std::array<uint32_t, 3>> next;
    std::vector<std::pair<uint64_t, uint32_t>> cache;
    const auto midpoint = [&](uint32_t a, uint32_t b) {
      const uint64_t key = (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
      for (const auto& [k, index] : cache) {
        if (k == key) return index;
      }
      v.push_back(glm::normalize(v[a] + v[b]));
      cache.push_back({key, uint32_t(v.size() - 1)});
      return uint32_t(v.size() - 1);
    };
    for (const auto& tri : f) {
      const uint32_t a = midpoint(tri[0], tri[1]);
      const uint32_t b = midpoint(tri[1], tri[2]);
      const uint32_t c = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], a, c});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], c, b});
      next.push_back({a, b, c});
    }
    f = std::move(next);
  }
  for (const auto& p : v) mesh->positions.push_back(glm::vec3(p));
  mesh->triangles = f;
  return mesh;
}

inline glm::dmat4 Placement(const glm::dvec3& translation, double scale,
                            double rotate_y_deg = 0.0) {
  glm::dmat4 m = glm::translate(glm::dmat4(1.0), translation);
  m = glm::rotate(m, glm::radians(rotate_y_deg), glm::dvec3(0, 1, 0));
  return glm::scale(m, glm::dvec3(scale));
}

// The comfortable scene, scaled by s and moved by T: a floor, a diffuse and a mirror sphere, a
// rotated cube, one point light (intensity * s^2, so the irradiance does not change with s).
inline SceneDesc ReferenceScene(double s, const glm::dvec3& T) {
  SceneDesc desc;
  desc.camera.eye = T + s * glm::dvec3(0.3, 1.6, 6.0);
  desc.camera.look_at = T + s * glm::dvec3(0.0, 0.5, 0.0);
  desc.camera.vfov_deg = 40.0;
  desc.background = Rgb(0.2f, 0.3f, 0.5f);
  desc.ambient = Rgb(0.05f);
  MaterialDesc floor_material = Diffuse(Rgb(0.7f, 0.7f, 0.6f));
  floor_material.ambient = Rgb(1.0f);
  const uint32_t floor = AddMaterial(desc, floor_material);
  MaterialDesc red = Diffuse(Rgb(0.8f, 0.2f, 0.2f));
  red.specular = Rgb(0.4f);
  red.ambient = Rgb(1.0f);
  const uint32_t red_id = AddMaterial(desc, red);
  MaterialDesc mirror = Diffuse(Rgb(0.05f));
  mirror.reflectivity = Rgb(0.85f);
  const uint32_t mirror_id = AddMaterial(desc, mirror);
  const uint32_t blue = AddMaterial(desc, Diffuse(Rgb(0.2f, 0.3f, 0.8f)));

  AddQuad(desc, T + s * glm::dvec3(-4, 0, -4), s * glm::dvec3(0, 0, 8), s * glm::dvec3(8, 0, 0),
          floor);
  desc.spheres.push_back({T + s * glm::dvec3(-1.1, 1.0, 0.0), s * 1.0, red_id});
  desc.spheres.push_back({T + s * glm::dvec3(1.2, 0.7, 0.6), s * 0.7, mirror_id});
  AddMesh(desc, CubeMesh("cube"), Placement(T + s * glm::dvec3(0.1, 0.0, 1.6), s * 0.6, 30.0),
          blue);
  LightDesc light;
  light.type = LightType::kPoint;
  light.position = T + s * glm::dvec3(2.0, 5.0, 3.0);
  light.intensity = float(30.0 * s * s);
  desc.lights.push_back(light);
  return desc;
}

inline Image Render(const SceneDesc& desc, const RenderSettings& settings) {
  return RenderWhole(*Build(desc), settings);
}

struct ImageDiff {
  double max_abs = 0.0;
  double rmse = 0.0;
  int64_t pixels_over = 0;  // Pixels with any channel differing by more than the threshold.
  int64_t pixels = 0;
  double fraction_over() const { return pixels ? double(pixels_over) / double(pixels) : 0.0; }
};

inline ImageDiff Compare(const Image& a, const Image& b, double threshold = 1e-3) {
  if (a.width != b.width || a.height != b.height) throw std::runtime_error("size mismatch");
  ImageDiff d;
  d.pixels = int64_t(a.width) * a.height;
  double sum = 0.0;
  for (int64_t p = 0; p < d.pixels; ++p) {
    bool over = false;
    for (int c = 0; c < 3; ++c) {
      const double e = std::abs(double(a.rgba[p * 4 + c]) - double(b.rgba[p * 4 + c]));
      d.max_abs = std::max(d.max_abs, e);
      sum += e * e;
      over |= e > threshold;
    }
    d.pixels_over += over;
  }
  d.rmse = std::sqrt(sum / double(d.pixels * 3));
  return d;
}

inline bool BitIdentical(const Image& a, const Image& b) {
  return a.width == b.width && a.height == b.height &&
         std::memcmp(a.rgba.data(), b.rgba.data(), a.rgba.size() * sizeof(float)) == 0;
}

inline int64_t NonFiniteValues(const Image& image) {
  int64_t count = 0;
  for (float v : image.rgba) count += !std::isfinite(v);
  return count;
}

// Independent double-precision pinhole camera (the same convention as camera.h: pixel (x, y)
// has its centre at (x + 0.5, y + 0.5), (0, 0) is the top-left corner), in world space.
struct OracleCamera {
  glm::dvec3 eye, forward, right, up;
  double half_width, half_height;
  int width, height;

  OracleCamera(const CameraDesc& c, int w, int h) : eye(c.eye), width(w), height(h) {
    forward = glm::normalize(c.look_at - c.eye);
    right = glm::normalize(glm::cross(forward, c.up));
    up = glm::cross(right, forward);
    half_height = std::tan(glm::radians(c.vfov_deg) * 0.5);
    half_width = half_height * double(w) / double(h);
  }
  // Unit direction through image position (px, py) in pixels.
  glm::dvec3 Direction(double px, double py) const {
    const double sx = (2.0 * px / width - 1.0) * half_width;
    const double sy = (1.0 - 2.0 * py / height) * half_height;
    return glm::normalize(forward + sx * right + sy * up);
  }
};

// Distance of the line through o along unit d from the point c, in long double, with t of the
// foot of the perpendicular.
struct LineDistance {
  long double distance;
  long double t_foot;
};
inline LineDistance DistanceToRay(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& c) {
  const long double fx = (long double)c.x - o.x, fy = (long double)c.y - o.y,
                    fz = (long double)c.z - o.z;
  const long double t = fx * d.x + fy * d.y + fz * d.z;
  const long double px = fx - t * d.x, py = fy - t * d.y, pz = fz - t * d.z;
  return {std::sqrt(px * px + py * py + pz * pz), t};
}

// What an independent double-precision ray caster says about one pixel of ReferenceScene (or
// a variant that keeps its five objects and replaces its light).
struct OraclePixel {
  enum class Seen { kSky, kFloor, kRedSphere, kMirrorSphere, kCube, kAmbiguous };
  Seen seen = Seen::kAmbiguous;
  const char* seen_name() const {
    constexpr const char* kNames[] = {"sky",           "floor", "red sphere",
                                      "mirror sphere", "cube",  "ambiguous"};
    return kNames[int(seen)];
  }
  bool shadowed = false;  // By the scene's light (floor, red sphere, cube).
  glm::dvec3 color{0.0};  // Direct lighting + ambient + emission (floor, red sphere, cube).
};

// Traces ReferenceScene's objects in double, from the SceneDesc itself: the floor quad
// (mesh_instances[0], the unit square placed by its transform), the red and mirror spheres
// (spheres[0], [1]) and the cube (mesh_instances[1], the unit cube placed by its transform;
// floor and cube are left out when a variant drops the meshes),
// lit by lights[0] (point or directional) with Lambert + Blinn-Phong, as scene_desc.h defines
// the radiometry. It shares nothing with the renderer but the scene description.
// A pixel is kAmbiguous when its answer could flip within `margin` (world units): its ray or
// its shadow ray passes that close to a silhouette or an edge, or two surfaces are that
// close along the ray (where the spheres and the cube touch the floor).
class ReferenceSceneOracle {
 public:
  ReferenceSceneOracle(const SceneDesc& desc, int width, int height, double margin)
      : desc_(desc), camera_(desc.camera, width, height), margin_(margin) {
    has_meshes_ = desc.mesh_instances.size() >= 2;  // Without them: the two spheres only.
    if (has_meshes_) {
      floor_ = desc.mesh_instances[0].object_to_world;
      cube_ = desc.mesh_instances[1].object_to_world;
      cube_inverse_ = glm::inverse(cube_);
      cube_scale_ = std::cbrt(std::abs(glm::determinant(glm::dmat3(cube_))));
    }
  }

  OraclePixel Pixel(int x, int y) const {
    const glm::dvec3 o = camera_.eye;
    const glm::dvec3 d = camera_.Direction(x + 0.5, y + 0.5);
    OraclePixel out;
    // Nearest hit with every object shrunk by the margin, and with every object grown by it:
    // where the two disagree on which object is first, the pixel is ambiguous.
    const Hit shrunk = Nearest(o, d, -margin_, kInfinity);
    const Hit grown = Nearest(o, d, margin_, kInfinity);
    if (shrunk.object != grown.object) return out;
    if (shrunk.object == kNone) {
      out.seen = OraclePixel::Seen::kSky;
      return out;
    }
    // A second surface just behind the first (a sphere or the cube touching the floor).
    const Hit behind = Nearest(o, d, margin_, kInfinity, shrunk.object);
    if (behind.object != kNone && behind.t - shrunk.t < margin_) return out;
    const Hit exact = Nearest(o, d, 0.0, kInfinity);
    if (exact.object != shrunk.object) return out;
    out.seen = kSeen[exact.object];
    if (out.seen == OraclePixel::Seen::kMirrorSphere) return out;

    const glm::dvec3 q = o + exact.t * d;
    glm::dvec3 n = exact.normal;
    if (glm::dot(n, d) > 0.0) n = -n;  // Two-sided: face the viewer.
    const MaterialDesc& m = desc_.materials[Material(exact.object)];
    glm::dvec3 color = glm::dvec3(m.emission) + glm::dvec3(desc_.ambient) * glm::dvec3(m.ambient);
    const LightDesc& light = desc_.lights.at(0);
    glm::dvec3 l;
    double irradiance_scale = 1.0;
    double shadow_t = kInfinity;
    if (light.type == LightType::kDirectional) {
      l = -glm::normalize(light.direction);
    } else {
      const glm::dvec3 to_light = light.position - q;
      const double d2 = glm::dot(to_light, to_light);
      l = to_light / std::sqrt(d2);
      irradiance_scale = 1.0 / d2;
      shadow_t = std::sqrt(d2);
    }
    const double n_dot_l = glm::dot(n, l);
    if (std::abs(n_dot_l) < 1e-6) return OraclePixel{};  // Terminator: ambiguous.
    if (n_dot_l > 0.0) {
      // Shadow ray from q towards the light, past the surface itself by the margin.
      const bool blocked_grown = Nearest(q, l, margin_, shadow_t, exact.object).object != kNone;
      const bool blocked_shrunk = Nearest(q, l, -margin_, shadow_t, exact.object).object != kNone;
      if (blocked_grown != blocked_shrunk) return OraclePixel{};
      out.shadowed = blocked_shrunk;
      if (!out.shadowed) {
        const glm::dvec3 e = glm::dvec3(light.color) * double(light.intensity) * irradiance_scale;
        const glm::dvec3 h = glm::normalize(l - d);
        const double n_dot_h = std::max(0.0, glm::dot(n, h));
        // Lambert rho / pi plus energy-normalised Blinn-Phong (scene_desc.h).
        constexpr double kInvPi = 0.318309886183790672;
        const double specular_scale = (double(m.shininess) + 8.0) * kInvPi / 8.0;
        color += e * n_dot_l *
                 (glm::dvec3(m.diffuse) * kInvPi +
                  glm::dvec3(m.specular) * specular_scale * std::pow(n_dot_h, double(m.shininess)));
      }
    } else {
      out.shadowed = true;  // Facing away from the light.
    }
    out.color = color;
    return out;
  }

 private:
  static constexpr double kInfinity = std::numeric_limits<double>::infinity();
  static constexpr int kNone = -1, kFloor = 0, kRed = 1, kMirror = 2, kCube = 3;
  static constexpr OraclePixel::Seen kSeen[] = {
      OraclePixel::Seen::kFloor, OraclePixel::Seen::kRedSphere, OraclePixel::Seen::kMirrorSphere,
      OraclePixel::Seen::kCube};
  struct Hit {
    int object = kNone;
    double t = kInfinity;
    glm::dvec3 normal{0.0};
  };

  uint32_t Material(int object) const {
    switch (object) {
      case kFloor:
        return desc_.meshes[desc_.mesh_instances[0].mesh]->triangle_materials.at(0);
      case kRed:
        return desc_.spheres[0].material;
      case kMirror:
        return desc_.spheres[1].material;
      default:
        return desc_.meshes[desc_.mesh_instances[1].mesh]->triangle_materials.at(0);
    }
  }

  // Nearest object along o + t d, t in (0, t_max), every object grown by `grow` (negative:
  // shrunk), `skip` left out.
  Hit Nearest(const glm::dvec3& o, const glm::dvec3& d, double grow, double t_max,
              int skip = kNone) const {
    Hit best;
    best.t = t_max;
    const auto consider = [&](int object, std::optional<std::pair<double, glm::dvec3>> hit) {
      if (object != skip && hit && hit->first > 0.0 && hit->first < best.t) {
        best = {object, hit->first, hit->second};
      }
    };
    consider(kRed, HitSphere(o, d, desc_.spheres[0], grow));
    consider(kMirror, HitSphere(o, d, desc_.spheres[1], grow));
    if (has_meshes_) {
      consider(kFloor, HitQuad(o, d, grow));
      consider(kCube, HitCube(o, d, grow));
    }
    return best;
  }

  static std::optional<std::pair<double, glm::dvec3>> HitSphere(const glm::dvec3& o,
                                                                const glm::dvec3& d,
                                                                const SphereDesc& sphere,
                                                                double grow) {
    const double r = sphere.radius + grow;
    const glm::dvec3 f = o - sphere.center;
    const double b = glm::dot(f, d);
    const double c = glm::dot(f, f) - r * r;
    const double disc = b * b - c;  // d is unit.
    if (disc < 0.0) return std::nullopt;
    const double root = std::sqrt(disc);
    // Nearest positive root: from outside the near one; from inside (shadow rays leaving the
    // sphere itself are skipped by the caller) the far one.
    const double t = c > 0.0 ? -b - root : -b + root;
    if (!(t > 0.0)) return std::nullopt;
    return std::make_pair(t, glm::normalize(o + t * d - sphere.center));
  }

  std::optional<std::pair<double, glm::dvec3>> HitQuad(const glm::dvec3& o, const glm::dvec3& d,
                                                       double grow) const {
    const glm::dvec3 corner(floor_[3]), edge_u(floor_[0]), edge_v(floor_[1]);
    const glm::dvec3 n = glm::normalize(glm::cross(edge_u, edge_v));
    const double denominator = glm::dot(d, n);
    if (denominator == 0.0) return std::nullopt;
    const double t = glm::dot(corner - o, n) / denominator;
    const glm::dvec3 in_plane = o + t * d - corner;
    // The floor's edges are orthogonal: coordinates along each, in world units.
    const double u = glm::dot(in_plane, edge_u) / glm::length(edge_u);
    const double v = glm::dot(in_plane, edge_v) / glm::length(edge_v);
    if (u < -grow || v < -grow || u > glm::length(edge_u) + grow ||
        v > glm::length(edge_v) + grow) {
      return std::nullopt;
    }
    return std::make_pair(t, n);
  }

  // Slab test in the cube's object space (the unit cube, grown by grow / scale).
  std::optional<std::pair<double, glm::dvec3>> HitCube(const glm::dvec3& o, const glm::dvec3& d,
                                                       double grow) const {
    const glm::dvec3 oo(cube_inverse_ * glm::dvec4(o, 1.0));
    const glm::dvec3 dd(cube_inverse_ * glm::dvec4(d, 0.0));  // Same t as in world space.
    const double lo = -grow / cube_scale_, hi = 1.0 + grow / cube_scale_;
    double t_enter = -kInfinity, t_exit = kInfinity;
    int enter_axis = -1, exit_axis = -1;
    for (int axis = 0; axis < 3; ++axis) {
      if (dd[axis] == 0.0) {
        if (oo[axis] < lo || oo[axis] > hi) return std::nullopt;
        continue;
      }
      double t0 = (lo - oo[axis]) / dd[axis], t1 = (hi - oo[axis]) / dd[axis];
      if (t0 > t1) std::swap(t0, t1);
      if (t0 > t_enter) t_enter = t0, enter_axis = axis;
      if (t1 < t_exit) t_exit = t1, exit_axis = axis;
    }
    if (t_enter > t_exit || t_exit <= 0.0) return std::nullopt;
    const bool outside = t_enter > 0.0;
    const double t = outside ? t_enter : t_exit;
    const int axis = outside ? enter_axis : exit_axis;
    glm::dvec3 object_normal(0.0);
    object_normal[axis] = 1.0;
    const glm::dvec3 world_normal =
        glm::normalize(glm::transpose(glm::dmat3(cube_inverse_)) * object_normal);
    return std::make_pair(t, world_normal);
  }

  const SceneDesc& desc_;
  OracleCamera camera_;
  double margin_;
  bool has_meshes_ = false;
  glm::dmat4 floor_{1.0}, cube_{1.0}, cube_inverse_{1.0};
  double cube_scale_ = 1.0;
};

struct OracleTally {
  int64_t sky = 0, floor_lit = 0, floor_shadowed = 0, red = 0, cube = 0, mirror = 0;
  int64_t directly_lit = 0;  // Floor, red sphere or cube pixels the light reaches.
  int64_t ambiguous = 0, mismatches = 0;
  double worst_relative = 0.0;
};

// Compares every pixel of `image` (ReferenceScene-like `desc`, spp 1) with the double oracle:
// sky pixels must be the background exactly, the mirror sphere must not be, and floor, red
// sphere and cube pixels must match the oracle's shading within `relative` (+ 1e-6 absolute).
inline OracleTally CheckAgainstOracle(const SceneDesc& desc, const Image& image, double margin,
                                      double relative, const std::string& label) {
  const ReferenceSceneOracle oracle(desc, image.width, image.height, margin);
  OracleTally tally;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const OraclePixel want = oracle.Pixel(x, y);
      const float* got = image.pixel(x, y);
      const bool background =
          got[0] == desc.background.r && got[1] == desc.background.g && got[2] == desc.background.b;
      bool ok = true;
      switch (want.seen) {
        case OraclePixel::Seen::kAmbiguous:
          ++tally.ambiguous;
          continue;
        case OraclePixel::Seen::kSky:
          ++tally.sky;
          ok = background;
          break;
        case OraclePixel::Seen::kMirrorSphere:
          ++tally.mirror;
          ok = !background;
          break;
        default:
          if (want.seen == OraclePixel::Seen::kFloor) {
            ++(want.shadowed ? tally.floor_shadowed : tally.floor_lit);
          }
          tally.red += want.seen == OraclePixel::Seen::kRedSphere;
          tally.directly_lit += !want.shadowed;
          tally.cube += want.seen == OraclePixel::Seen::kCube;
          for (int c = 0; c < 3; ++c) {
            const double error = std::abs(double(got[c]) - want.color[c]);
            tally.worst_relative = std::max(tally.worst_relative, error / want.color[c]);
            ok &= error <= relative * want.color[c] + 1e-6;
          }
      }
      if (!ok && ++tally.mismatches <= 5) {
        ADD_FAILURE() << label << ": pixel " << x << "," << y << " is (" << got[0] << ", " << got[1]
                      << ", " << got[2] << "), oracle sees the " << want.seen_name()
                      << (want.shadowed ? " (shadowed)" : "") << " colour (" << want.color.r << ", "
                      << want.color.g << ", " << want.color.b << ")";
      }
    }
  }
  std::printf(
      "%s: sky %lld floor %lld lit + %lld shadowed, red %lld, cube %lld, mirror %lld, "
      "ambiguous %lld, mismatches %lld, worst relative %.3g\n",
      label.c_str(), (long long)tally.sky, (long long)tally.floor_lit,
      (long long)tally.floor_shadowed, (long long)tally.red, (long long)tally.cube,
      (long long)tally.mirror, (long long)tally.ambiguous, (long long)tally.mismatches,
      tally.worst_relative);
  return tally;
}

}  // namespace tilecast::numerics
