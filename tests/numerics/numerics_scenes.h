// Scenes and oracles shared by the numerics suite. Every scene takes a uniform scale `s` and a
// translation `T` so that one description can be rendered at the comfortable scale (s = 1,
// T = 0) and at the extremes, and compared against itself.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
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

}  // namespace tilecast::numerics
