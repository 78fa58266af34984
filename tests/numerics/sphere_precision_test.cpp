// Sphere precision from distance/radius 10 to 1e7 against a long-double oracle, and cameras
// inside spheres and closed meshes (every primary ray must hit).
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "tests/numerics/numerics_scenes.h"
#include "worker/core/camera.h"
#include "worker/core/float_util.h"
#include "worker/core/ray_caster.h"

namespace tilecast::numerics {
namespace {

float FloatUlp(float v) {
  v = std::abs(v);
  return std::nextafter(v, std::numeric_limits<float>::infinity()) - v;
}

SceneDesc EmissiveSphereScene(const glm::dvec3& eye, const glm::dvec3& center, double radius,
                              double vfov_deg) {
  SceneDesc desc;
  const uint32_t light = AddMaterial(desc, Emissive(Rgb(1.0f)));
  desc.spheres.push_back({center, radius, light});
  desc.camera.eye = eye;
  desc.camera.look_at = center;
  desc.camera.vfov_deg = vfov_deg;
  return desc;
}

// A unit sphere at distance D framed to fill ~80 % of the image, on the view axis (where the
// float ray directions are exact to ~1e-14 rad) and slightly off-centre. Coverage must match
// a double camera + long-double perpendicular-distance oracle for every pixel whose ray is
// farther than 1e-6 r from the silhouette.
TEST(FarSphere, CoverageMatchesDoubleReferenceFrom10To1e7) {
  constexpr int kSize = 64;
  for (double D : {1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7}) {
    const glm::dvec3 center(0.13, -0.07, -D);
    const double vfov = 2.0 * glm::degrees(std::atan(1.25 / D));
    SceneDesc desc = EmissiveSphereScene({0, 0, 0}, center, 1.0, vfov);
    desc.camera.look_at = {0, 0, -1};
    const Image image = Render(desc, Settings(kSize, kSize));
    const OracleCamera oracle(desc.camera, kSize, kSize);
    int hits = 0, mismatches = 0, near_silhouette = 0;
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        const glm::dvec3 d = oracle.Direction(x + 0.5, y + 0.5);
        const LineDistance line = DistanceToRay(oracle.eye, d, center);
        const bool expected_hit = line.distance < 1.0 && line.t_foot > 0;
        const bool hit = image.pixel(x, y)[0] == 1.0f;
        ASSERT_TRUE(hit || image.pixel(x, y)[0] == 0.0f);
        hits += hit;
        if (std::abs(double(line.distance) - 1.0) < 1e-6) {
          ++near_silhouette;
          continue;
        }
        mismatches += hit != expected_hit;
      }
    }
    std::printf("far sphere D %-6g hits %d mismatches %d near-silhouette %d\n", D, hits, mismatches,
                near_silhouette);
    EXPECT_EQ(mismatches, 0) << "D = " << D;
    EXPECT_GT(hits, kSize * kSize / 3) << "D = " << D;
  }
}

// Off the axis the float ray directions quantise to ~6e-8 rad, i.e. ~0.6 units at 1e7: the
// oracle then solves the renderer's own float rays in long double (the notes' §2.3 protocol).
// Hit/miss must agree away from a 1e-9 r band, and t must be within one float ulp.
TEST(FarSphere, OffAxisHitsAndDistancesMatchOracleOnTheSameRays) {
  constexpr int kSize = 48;
  const glm::dvec3 axis = glm::normalize(glm::dvec3(1.0, 0.7, -2.0));
  for (double D : {1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7}) {
    const glm::dvec3 center = D * axis;
    const double vfov = 2.0 * glm::degrees(std::atan(1.25 / D));
    const SceneDesc desc = EmissiveSphereScene({0, 0, 0}, center, 1.0, vfov);
    auto scene = Build(desc);
    const Camera camera(desc.camera, kSize, kSize);
    int hits = 0, mismatches = 0;
    double worst_t_ulps = 0.0;
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        const Ray ray = camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f);
        const glm::dvec3 d = glm::dvec3(ray.dir);
        const long double length =
            std::sqrt((long double)d.x * d.x + (long double)d.y * d.y + (long double)d.z * d.z);
        const glm::dvec3 unit(double(d.x / length), double(d.y / length), double(d.z / length));
        const LineDistance line = DistanceToRay(glm::dvec3(0), unit, center);
        RayHit hit;
        const bool got = scene->accelerator().Intersect(ray, true, &hit);
        hits += got;
        if (std::abs(double(line.distance) - 1.0) < 1e-9) continue;
        const bool expected = line.distance < 1.0;
        mismatches += got != expected;
        if (got && expected) {
          // t along the float direction (|dir| may differ from 1 by an ulp).
          const long double half_chord = std::sqrt(1.0L - line.distance * line.distance);
          const long double t_ref = (line.t_foot - half_chord) / length;
          worst_t_ulps =
              std::max(worst_t_ulps, double(std::abs(hit.t - t_ref) / FloatUlp(float(t_ref))));
        }
      }
    }
    std::printf("off-axis sphere D %-6g hits %d mismatches %d worst |t-t_ref| %.2f ulp\n", D, hits,
                mismatches, worst_t_ulps);
    EXPECT_EQ(mismatches, 0) << "D = " << D;
    EXPECT_GT(hits, kSize * kSize / 3) << "D = " << D;
    EXPECT_LE(worst_t_ulps, 1.0) << "D = " << D;
  }
}

// Camera inside a sphere at several scales and offsets: every pixel sees the emissive inside,
// every hit lies within [r - |o - C|, r + |o - C|] and on the sphere.
TEST(CameraInside, SphereEveryRayHitsWithinAnalyticRange) {
  for (double r : {1e-6, 1.0, 1e6}) {
    for (double t : {0.0, 1e7}) {
      const glm::dvec3 eye(t, -t, 0.5 * t);
      const glm::dvec3 center = eye + 0.6 * r * glm::normalize(glm::dvec3(0.3, 0.5, -0.2));
      SceneDesc desc = EmissiveSphereScene(eye, center, r, 100.0);
      desc.camera.look_at = eye + glm::dvec3(0.2, -0.1, -1.0);
      const RenderSettings settings = Settings(40, 30);
      auto scene = Build(desc);
      const Image image = RenderWhole(*scene, settings);
      for (size_t i = 0; i < image.rgba.size(); i += 4) {
        ASSERT_EQ(image.rgba[i], 1.0f) << "r " << r << " T " << t << " pixel " << i / 4;
      }
      const double offset = glm::length(center - eye);
      const glm::dvec3 c = center - scene->world_origin();
      const Camera camera(desc.camera, settings.width, settings.height);
      std::mt19937 rng(3);
      std::uniform_real_distribution<float> px(0.0f, 40.0f), py(0.0f, 30.0f);
      for (int i = 0; i < 4000; ++i) {
        const Ray ray = camera.ConstructRayThroughPixel(px(rng), py(rng));
        RayHit hit;
        ASSERT_TRUE(scene->accelerator().Intersect(ray, true, &hit));
        const double travelled = double(hit.t) * glm::length(glm::dvec3(ray.dir));
        EXPECT_GE(travelled, (r - offset) * (1 - 1e-6));
        EXPECT_LE(travelled, (r + offset) * (1 + 1e-6));
        const SurfacePoint sp = scene->Surface(hit, ray);
        EXPECT_NEAR(glm::length(glm::dvec3(sp.position) - c), r, 1e-6 * r);
      }
    }
  }
}

// A ray leaving a sphere from its own surface (secondary rays of a glass sphere) must find
// only the far root, never the surface it starts on. Checked for many points and directions
// at several scales against the analytic chord length 2 r cos(angle to the inward normal).
TEST(SphereSurfaceRays, OnlyTheFarRootFromOffsetOrigins) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n;
  for (double r : {1e-6, 1.0, 1e4, 1e7}) {
    SceneDesc desc = EmissiveSphereScene({0, 0, 0}, {0.0, 0.0, -3.0 * r}, r, 40.0);
    auto scene = Build(desc);
    const glm::dvec3 c = glm::dvec3(0.0, 0.0, -3.0 * r) - scene->world_origin();
    int self_hits = 0, checked = 0;
    for (int i = 0; i < 5000; ++i) {
      const glm::dvec3 normal = glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
      // The surface point as the renderer computes it (re-projected, float). The probe may hit
      // the near side instead of c + r * normal; the inward direction is chosen at the real hit.
      Ray probe;
      probe.origin = glm::vec3(0.0f);
      probe.dir = glm::vec3(glm::normalize(c + r * normal));
      RayHit first;
      if (!scene->accelerator().Intersect(probe, true, &first)) continue;
      const SurfacePoint sp = scene->Surface(first, probe);
      const glm::dvec3 outward(sp.geometric_normal);
      glm::dvec3 inward = glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
      if (glm::dot(inward, outward) > 0) inward = -inward;
      // Near-tangent chords are shorter than the error of the surface point itself.
      if (-glm::dot(inward, outward) < 0.01) continue;
      Ray inside;
      inside.origin =
          OffsetRayOrigin(sp.position, sp.position_error, sp.geometric_normal, glm::vec3(inward));
      inside.dir = glm::vec3(inward);
      RayHit exit;
      ASSERT_TRUE(scene->accelerator().Intersect(inside, false, &exit)) << "r " << r;
      const glm::dvec3 n_hit = glm::normalize(glm::dvec3(sp.position) - c);
      const double chord = -2.0 * r * glm::dot(glm::dvec3(inside.dir), n_hit);
      ++checked;
      if (exit.t < 0.5 * chord) ++self_hits;
      EXPECT_NEAR(exit.t, chord, 1e-4 * r + 1e-5 * chord) << "r " << r;
    }
    EXPECT_EQ(self_hits, 0) << "r " << r;
    EXPECT_GT(checked, 2000) << "r " << r;
  }
}

// Camera inside closed meshes (cube, icosphere) with ROBUST traversal: no primary ray escapes,
// including the image diagonals that run exactly along the cube's edges.
TEST(CameraInside, ClosedMeshesNoRayEscapes) {
  for (double scale : {1e-4, 1.0, 1e5}) {
    for (double t : {0.0, 1e6}) {
      for (int which = 0; which < 2; ++which) {
        SceneDesc desc;
        desc.accel.robust = true;
        const uint32_t light = AddMaterial(desc, Emissive(Rgb(1.0f)));
        const glm::dvec3 eye(t, 0.5 * t, -t);
        if (which == 0) {
          // Eye at the cube's centre, looking at a face centre with a 90-degree view: the four
          // image diagonals are the cube edges.
          AddMesh(desc, CubeMesh("cube"), Placement(eye - glm::dvec3(scale), 2.0 * scale), light);
          desc.camera.look_at = eye + glm::dvec3(0, 0, -1);
          desc.camera.vfov_deg = 90.0;
        } else {
          AddMesh(desc, IcosphereMesh(3),
                  Placement(eye + glm::dvec3(0.2, -0.1, 0.3) * scale, scale), light);
          desc.camera.look_at = eye + glm::dvec3(0.3, 0.1, -1);
          desc.camera.vfov_deg = 120.0;
        }
        desc.camera.eye = eye;
        const Image image = Render(desc, Settings(65, 65));
        int escapes = 0;
        for (size_t i = 0; i < image.rgba.size(); i += 4) escapes += image.rgba[i] != 1.0f;
        EXPECT_EQ(escapes, 0) << (which ? "icosphere" : "cube") << " scale " << scale << " T " << t;
      }
    }
  }
}

// Random and axis-aligned directions from inside the icosphere, ROBUST: none escapes.
TEST(CameraInside, IcosphereRandomAndAxisRaysNeverEscape) {
  SceneDesc desc;
  desc.accel.robust = true;
  const uint32_t light = AddMaterial(desc, Emissive(Rgb(1.0f)));
  AddMesh(desc, IcosphereMesh(4), Placement({0.1, -0.05, 0.02}, 1.0), light);
  desc.camera.eye = {0, 0, 0};
  desc.camera.look_at = {0, 0, -1};
  auto scene = Build(desc);
  std::vector<glm::vec3> dirs = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0},         {0, -1, 0},
                                 {0, 0, 1}, {0, 0, -1}, {-0.0f, 1, -0.0f}, {1, -0.0f, 0}};
  std::mt19937 rng(5);
  std::normal_distribution<float> n;
  for (int i = 0; i < 50000; ++i) dirs.push_back(glm::normalize(glm::vec3(n(rng), n(rng), n(rng))));
  int escapes = 0;
  for (const glm::vec3& d : dirs) {
    Ray ray;
    ray.dir = d;
    RayHit hit;
    escapes += !scene->accelerator().Intersect(ray, false, &hit);
  }
  EXPECT_EQ(escapes, 0);
}

}  // namespace
}  // namespace tilecast::numerics
