// Embree-backed hits against a double-precision brute-force oracle on random rays.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <random>

#include "tests/core/test_scenes.h"
#include "worker/core/sphere_intersect.h"

namespace tilecast {
namespace {

using testing::AddMaterial;
using testing::Build;
using testing::Diffuse;

struct OracleHit {
  double t;
  double margin;  // How far the ray is from grazing/missing this primitive (relative).
};

// Textbook quadratic in long double: an independent formulation, exact enough for these sizes.
std::optional<OracleHit> OracleSphere(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& c,
                                      double r) {
  const long double fx = o.x - c.x, fy = o.y - c.y, fz = o.z - c.z;
  const long double a = (long double)d.x * d.x + (long double)d.y * d.y + (long double)d.z * d.z;
  const long double b = 2 * (fx * d.x + fy * d.y + fz * d.z);
  const long double cc = fx * fx + fy * fy + fz * fz - (long double)r * r;
  const long double disc = b * b - 4 * a * cc;
  if (disc < 0) return std::nullopt;
  const long double s = std::sqrt(disc);
  const long double t0 = (-b - s) / (2 * a), t1 = (-b + s) / (2 * a);
  const long double t = t0 > 0 ? t0 : t1;
  if (t <= 0) return std::nullopt;
  return OracleHit{double(t), double(s / (2 * a)) / r};
}

// Moeller-Trumbore in double.
std::optional<OracleHit> OracleTriangle(const glm::dvec3& o, const glm::dvec3& d,
                                        const glm::dvec3& p0, const glm::dvec3& p1,
                                        const glm::dvec3& p2) {
  const glm::dvec3 e1 = p1 - p0, e2 = p2 - p0;
  const glm::dvec3 pv = glm::cross(d, e2);
  const double det = glm::dot(e1, pv);
  if (std::abs(det) < 1e-300) return std::nullopt;
  const glm::dvec3 tv = o - p0;
  const double u = glm::dot(tv, pv) / det;
  const glm::dvec3 qv = glm::cross(tv, e1);
  const double v = glm::dot(d, qv) / det;
  const double t = glm::dot(e2, qv) / det;
  if (u < 0 || v < 0 || u + v > 1 || t <= 0) return std::nullopt;
  return OracleHit{t, std::min({u, v, 1 - u - v})};
}

glm::dvec3 RandomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
}

TEST(IntersectionTest, SpheresMatchDoubleOracleOnRandomRays) {
  SceneDesc desc;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1)));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(-5, 5), rad(0.2, 1.5);
  for (int i = 0; i < 40; ++i)
    desc.spheres.push_back({{pos(rng), pos(rng), pos(rng)}, rad(rng), m});
  desc.camera.eye = {0, 0, 0};  // Render space == world space.
  desc.camera.look_at = {0, 0, -1};
  auto scene = Build(desc);

  int checked = 0, hits = 0;
  for (int i = 0; i < 20000; ++i) {
    const glm::dvec3 o(pos(rng) * 2, pos(rng) * 2, pos(rng) * 2);
    const glm::dvec3 d = RandomUnit(rng);
    std::optional<OracleHit> best;
    for (const SphereDesc& s : desc.spheres) {
      auto h = OracleSphere(o, d, s.center, s.radius);
      if (h && (!best || h->t < best->t)) best = h;
    }
    Ray ray;
    ray.origin = glm::vec3(o);
    ray.dir = glm::vec3(d);
    RayHit hit;
    const bool found = scene->accelerator().Intersect(ray, false, &hit);
    // Skip rays within float noise of a silhouette, where either answer is right.
    if (best && best->margin < 1e-4) continue;
    ++checked;
    ASSERT_EQ(found, best.has_value()) << "ray " << i;
    if (found) {
      ++hits;
      EXPECT_EQ(hit.kind, RayHit::Kind::kSphere);
      EXPECT_NEAR(hit.t, best->t, 1e-5 * std::max(1.0, best->t)) << "ray " << i;
    }
  }
  EXPECT_GT(checked, 19000);
  EXPECT_GT(hits, 2000);
}

TEST(IntersectionTest, TrianglesMatchDoubleOracleOnRandomRays) {
  SceneDesc desc;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1)));
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> pos(-5, 5);
  auto mesh = std::make_shared<MeshData>();
  mesh->name = "random";
  for (uint32_t i = 0; i < 300; ++i) {
    const glm::dvec3 c(pos(rng), pos(rng), pos(rng));
    for (int k = 0; k < 3; ++k) mesh->positions.push_back(glm::vec3(c + 0.8 * RandomUnit(rng)));
    mesh->triangles.push_back({3 * i, 3 * i + 1, 3 * i + 2});
    mesh->triangle_materials.push_back(m);
  }
  desc.meshes.push_back(mesh);
  desc.mesh_instances.push_back({0, glm::dmat4(1.0), std::nullopt});
  desc.camera.eye = {0, 0, 0};
  desc.camera.look_at = {0, 0, -1};
  auto scene = Build(desc);

  int checked = 0, hits = 0;
  for (int i = 0; i < 20000; ++i) {
    const glm::dvec3 o(pos(rng) * 2, pos(rng) * 2, pos(rng) * 2);
    const glm::dvec3 d = RandomUnit(rng);
    std::optional<OracleHit> best;
    int best_index = -1;
    for (size_t t = 0; t < mesh->triangles.size(); ++t) {
      const auto& tri = mesh->triangles[t];
      auto h = OracleTriangle(o, d, mesh->positions[tri[0]], mesh->positions[tri[1]],
                              mesh->positions[tri[2]]);
      if (h && (!best || h->t < best->t)) best = h, best_index = int(t);
    }
    Ray ray;
    ray.origin = glm::vec3(o);
    ray.dir = glm::vec3(d);
    RayHit hit;
    const bool found = scene->accelerator().Intersect(ray, false, &hit);
    if (best && best->margin < 1e-4) continue;  // Within float noise of an edge.
    ++checked;
    ASSERT_EQ(found, best.has_value()) << "ray " << i;
    if (found) {
      ++hits;
      EXPECT_EQ(hit.kind, RayHit::Kind::kTopMesh);
      EXPECT_EQ(int(hit.primitive), best_index);
      EXPECT_NEAR(hit.t, best->t, 1e-4 * std::max(1.0, best->t)) << "ray " << i;
      // The recomputed hit point lies on the oracle's hit point within its error bound.
      const SurfacePoint sp = scene->Surface(hit, ray);
      const glm::dvec3 expected = o + best->t * d;
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(sp.position[c], expected[c], 1e-4);
    }
  }
  EXPECT_GT(checked, 19000);
  EXPECT_GT(hits, 500);
}

TEST(IntersectionTest, InstancedMeshHitsMatchTheTransformedOracle) {
  SceneDesc desc;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1)));
  auto mesh = std::make_shared<MeshData>();
  mesh->name = "tri";
  mesh->positions = {{-1, -1, 0}, {1, -1, 0}, {0, 1, 0}};
  mesh->triangles = {{0, 1, 2}};
  mesh->triangle_materials = {m};
  desc.meshes.push_back(mesh);
  // Two placements: one BVH, two instances.
  desc.mesh_instances.push_back({0, glm::dmat4(1.0), std::nullopt});
  glm::dmat4 moved(1.0);
  moved[3] = glm::dvec4(10, 0, -3, 1);
  moved[0][0] = 2.0;  // Non-uniform scale along x.
  desc.mesh_instances.push_back({0, moved, std::nullopt});
  desc.camera.eye = {0, 0, 5};
  desc.camera.look_at = {0, 0, 0};
  auto scene = Build(desc);

  Ray ray;  // Render space is camera-relative: world = render + eye.
  ray.origin = glm::vec3(glm::dvec3(11.0, -0.5, 10) - desc.camera.eye);
  ray.dir = {0, 0, -1};
  RayHit hit;
  ASSERT_TRUE(scene->accelerator().Intersect(ray, false, &hit));
  EXPECT_EQ(hit.kind, RayHit::Kind::kInstancedMesh);
  EXPECT_EQ(hit.geometry, 1u);
  EXPECT_NEAR(hit.t, 13.0, 1e-5);
  const SurfacePoint sp = scene->Surface(hit, ray);
  EXPECT_NEAR(sp.position.x, 11.0, 1e-5);
  EXPECT_NEAR(sp.position.z + desc.camera.eye.z, -3.0, 1e-5);
  EXPECT_NEAR(std::abs(sp.geometric_normal.z), 1.0, 1e-6);
  // At y = -0.5 the scaled triangle spans x in [8.5, 11.5]: a ray at x = 11.6 misses it.
  ray.origin.x = 11.6f;
  EXPECT_FALSE(scene->accelerator().Intersect(ray, false, &hit));
}

TEST(IntersectionTest, StableSphereFormulaMatchesOracleFarAway) {
  // The double-precision RTG7 sphere stays exact where float formulations fail (numerics §2.3).
  for (double distance : {10.0, 1e3, 1e5, 1e7}) {
    const glm::dvec3 center(0, 0, -distance);
    for (double offset : {0.0, 0.5, 0.99}) {
      const glm::dvec3 target = center + glm::dvec3(offset, 0, 0);
      const glm::dvec3 dir = glm::normalize(target);
      const double t = IntersectSphere(glm::dvec3(0), dir, center, 1.0, 0.0, 1e300);
      auto oracle = OracleSphere(glm::dvec3(0), dir, center, 1.0);
      ASSERT_TRUE(oracle.has_value());
      EXPECT_NEAR(t, oracle->t, 1e-9 * distance) << distance << " " << offset;
    }
    const glm::dvec3 miss_dir = glm::normalize(center + glm::dvec3(1.01, 0, 0));
    EXPECT_LT(IntersectSphere(glm::dvec3(0), miss_dir, center, 1.0, 0.0, 1e300), 0.0);
  }
}

}  // namespace
}  // namespace tilecast
