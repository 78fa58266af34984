// Embree-backed hits against a double-precision brute-force oracle on random rays.
#include <gtest/gtest.h>

#include <bit>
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

// Each kind of geometry is its own Embree scene, and a ray whose origin lies beyond a face of a
// scene's bounds, not moving back towards it, skips that scene. At those bounds' edges: a floor
// (bounds of zero height) and a sphere above it, rays from one float above the floor, level with
// it, from below it and from above everything, each must find exactly what is there.
TEST(IntersectionTest, RaysSkipOnlyTheGeometryTheyCannotReach) {
  SceneDesc desc;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1)));
  testing::AddQuad(desc, {-10, 0, 10}, {20, 0, 0}, {0, 0, -20}, m);  // y = 0, facing +y.
  desc.spheres.push_back({glm::dvec3(0, 1, -5), 1.0, m});
  desc.camera.eye = {0, 0, 0};  // Render space == world space.
  desc.camera.look_at = {0, 0, -1};
  auto scene = Build(desc);
  const auto trace = [&](glm::vec3 origin, glm::vec3 dir, RayHit* hit) {
    Ray ray;
    ray.origin = origin;
    ray.dir = dir;
    const bool found = scene->accelerator().Intersect(ray, false, hit);
    EXPECT_EQ(scene->accelerator().Occluded(ray, false), found) << origin.y << " " << dir.y;
    return found;
  };
  const float just_above = std::nextafter(0.0f, 1.0f);
  RayHit hit;
  // Up from one float above the floor, into the sphere: the sphere, not the floor behind.
  ASSERT_TRUE(trace({0.5f, just_above, -5}, {0, 1, 0}, &hit));
  EXPECT_EQ(hit.kind, RayHit::Kind::kSphere);
  EXPECT_NEAR(hit.t, 1.0f - std::sqrt(0.75f), 1e-6f);
  // Level with the floor, above it: the sphere.
  ASSERT_TRUE(trace({0, 0.5f, 0}, {0, 0, -1}, &hit));
  EXPECT_EQ(hit.kind, RayHit::Kind::kSphere);
  EXPECT_NEAR(hit.t, 5.0f - std::sqrt(0.75f), 1e-5f);
  // Down from just above, at a slant: the floor.
  ASSERT_TRUE(trace({0, 1e-3f, 0}, {0, -1e-3f, 1}, &hit));
  EXPECT_EQ(hit.kind, RayHit::Kind::kTopMesh);
  EXPECT_NEAR(hit.t, 1.0f, 1e-5f);
  // Up from below: the floor's back.
  ASSERT_TRUE(trace({3, -1, 3}, {0, 1, 0}, &hit));
  EXPECT_EQ(hit.kind, RayHit::Kind::kTopMesh);
  EXPECT_NEAR(hit.t, 1.0f, 1e-6f);
  // Up, or level, from above both: nothing.
  EXPECT_FALSE(trace({0, 2.5f, -5}, {0, 1, 0}, &hit));
  EXPECT_FALSE(trace({0, 2.5f, -5}, {1, 0, 0}, &hit));
  // Down from above both, onto the sphere's top.
  ASSERT_TRUE(trace({0, 2.5f, -5}, {0, -1, 0}, &hit));
  EXPECT_EQ(hit.kind, RayHit::Kind::kSphere);
  EXPECT_NEAR(hit.t, 0.5f, 1e-6f);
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

// Where a sphere and a mesh are hit at the same float t, the winner is the one a single Embree
// scene of all the geometry picks (it traces triangles, then user geometry, then instances, and
// a later part must be strictly nearer): a placed-once mesh beats the sphere, the sphere beats
// an instanced mesh. The accelerator's separate scenes must keep that, or images would change.
TEST(IntersectionTest, TiesBetweenKindsOfGeometryGoAsInOneEmbreeScene) {
  for (const bool instanced : {false, true}) {
    SceneDesc desc;
    const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1)));
    auto mesh = std::make_shared<MeshData>();
    mesh->name = "square";
    mesh->positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
    mesh->triangles = {{0, 1, 2}, {0, 2, 3}};
    mesh->triangle_materials = {m, m};
    desc.meshes.push_back(mesh);
    // Placed once (flattened into the top-level meshes) or twice (instanced), at z = -5.
    glm::dmat4 at_z(1.0);
    at_z[3] = glm::dvec4(0, 0, -5, 1);
    desc.mesh_instances.push_back({0, at_z, std::nullopt});
    if (instanced) {
      glm::dmat4 elsewhere = at_z;
      elsewhere[3].x = 100;
      desc.mesh_instances.push_back({0, elsewhere, std::nullopt});
    }
    desc.camera.eye = {0, 0, 0};  // Render space == world space.
    desc.camera.look_at = {0, 0, -1};
    Ray ray;  // Off the square's diagonal edge.
    ray.origin = {0.25f, -0.25f, 0.0f};
    ray.dir = {0, 0, -1};
    RayHit mesh_hit;
    ASSERT_TRUE(Build(desc)->accelerator().Intersect(ray, false, &mesh_hit));
    // A unit sphere on the ray whose front is where Embree put the square's hit: the same
    // float t (its t in double is within 1e-15 of that float).
    desc.spheres.push_back({glm::dvec3(0.25, -0.25, -(double(mesh_hit.t) + 1.0)), 1.0, m});
    auto scene = Build(desc);
    SceneDesc only_sphere = desc;
    only_sphere.meshes.clear();
    only_sphere.mesh_instances.clear();
    RayHit sphere_hit;
    ASSERT_TRUE(Build(only_sphere)->accelerator().Intersect(ray, false, &sphere_hit));
    ASSERT_EQ(mesh_hit.t, sphere_hit.t) << "not a tie";
    RayHit hit;
    ASSERT_TRUE(scene->accelerator().Intersect(ray, false, &hit));
    EXPECT_EQ(hit.kind, instanced ? RayHit::Kind::kSphere : RayHit::Kind::kTopMesh) << instanced;
  }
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

// The sphere solver without any of its early exits: a, b, the perpendicular's length, then the
// discriminant and the stable roots (the solver's own NearestRootInRange), every time.
double FullSphereSolve(const glm::dvec3& f, const glm::dvec3& dir, double radius, double t_min,
                       double t_max) {
  const double a = glm::dot(dir, dir);
  if (!(a > 0.0)) return -1.0;
  const double b = glm::dot(f, dir);
  const glm::dvec3 perpendicular = f - (b / a) * dir;
  const double distance = std::sqrt(glm::dot(perpendicular, perpendicular));
  return sphere_detail::NearestRootInRange(a, b, glm::dot(f, f) - radius * radius, distance, radius,
                                           t_min, t_max);
}

// The solver's early exits (a ray leaving outwards, a clear miss found without a division, a
// blocked shadow ray found without a square root) exist only for speed: on rays leaving a
// sphere's surface (as LeaveSphere places them), rays from near and from 1e7 radii away, rays
// that graze the sphere within 1e-15 to 1e-3 of its radius, and segments that end just short of
// or just past a root, IntersectSphereFrom must give the full solver's t bit for bit and
// SphereBlocksRay its answer, every time.
TEST(IntersectionTest, SphereEarlyExitsGiveTheFullSolversAnswersBitForBit) {
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto log_uniform = [&](double lo, double hi) {
    return std::pow(10.0, lo + (hi - lo) * unit(rng));
  };
  const auto sign = [&] { return unit(rng) < 0.5 ? -1.0 : 1.0; };
  int hits = 0, blocked = 0, checked = 0;
  for (int kind = 0; kind < 3; ++kind) {
    for (int i = 0; i < 300000; ++i) {
      const double radius = log_uniform(-3, 3);
      glm::dvec3 f, dir;
      if (kind == 0) {  // Leaving the surface, just outside or just inside, any direction.
        f = radius * RandomUnit(rng) * (1.0 + sign() * 0x1p-44);
        dir = RandomUnit(rng) * log_uniform(-2, 2);
      } else {  // From near or far, passing `reach` radii from the centre.
        const double reach = kind == 1 ? unit(rng) * 1.2 : 1.0 + sign() * log_uniform(-15, -3);
        const glm::dvec3 along = RandomUnit(rng);
        const glm::dvec3 any = RandomUnit(rng);
        const glm::dvec3 across = glm::normalize(any - glm::dot(any, along) * along);
        // The closest approach, reach * radius * across, comes after (or before) a run from
        // the origin of up to 1e7 radii.
        f = radius * (reach * across - sign() * log_uniform(-0.3, 7) * along);
        dir = along * log_uniform(-2, 2);
      }
      const double full_t = FullSphereSolve(f, dir, radius, 0.0, HUGE_VAL);
      // t_max: none, just before or after the nearest root, or anywhere.
      const double t_max_choices[] = {
          HUGE_VAL,
          full_t > 0 ? full_t * (1.0 + sign() * log_uniform(-15, -5)) : log_uniform(-3, 3),
          log_uniform(-3, 3)};
      for (const double t_max : t_max_choices) {
        // t_min: none, short of the nearest root, or past it (towards the far one).
        for (const double t_min : {0.0, full_t > 0 ? full_t * unit(rng) : 0.0,
                                   full_t > 0 ? full_t * (1.0 + log_uniform(-6, 0)) : 1.0}) {
          const double expected = FullSphereSolve(f, dir, radius, t_min, t_max);
          const double t = IntersectSphereFrom(f, dir, radius, t_min, t_max);
          ASSERT_EQ(std::bit_cast<uint64_t>(t < 0.0 ? -1.0 : t),
                    std::bit_cast<uint64_t>(expected < 0.0 ? -1.0 : expected))
              << "kind " << kind << " case " << i << ": t " << t << " expected " << expected;
          ASSERT_EQ(SphereBlocksRay(f, dir, radius, t_min, t_max), expected >= 0.0)
              << "kind " << kind << " case " << i;
          hits += expected >= 0.0;
          blocked += SphereBlocksRay(f, dir, radius, t_min, t_max);
          ++checked;
        }
      }
    }
  }
  // Each kind of ray both hits and misses often enough to have exercised every exit.
  EXPECT_GT(hits, checked / 5);
  EXPECT_LT(hits, checked * 4 / 5);
  EXPECT_EQ(blocked, hits);
}

}  // namespace
}  // namespace tilecast
