// Rays aimed exactly at mesh vertices and edges, and rays along the coordinate axes (zero and
// negative-zero direction components), against the analytic geometry.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "tests/numerics/numerics_scenes.h"
#include "worker/core/ray_caster.h"
#include "worker/core/sampling.h"

namespace tilecast::numerics {
namespace {

// A jittered height field over [0, n]^2, triangulated along alternating diagonals; every
// interior vertex and edge is shared, so a ray aimed at one can only miss through a crack.
std::shared_ptr<MeshData> HeightField(int n, uint32_t seed) {
  auto mesh = std::make_shared<MeshData>();
  mesh->name = "heightfield";
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> jitter(-0.3f, 0.3f);
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const bool interior = i > 0 && j > 0 && i < n && j < n;
      const float dx = interior ? jitter(rng) : 0.0f;
      const float dz = interior ? jitter(rng) : 0.0f;
      mesh->positions.push_back({float(i) + dx, jitter(rng), float(j) + dz});
    }
  }
  const auto index = [n](int i, int j) { return uint32_t(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const uint32_t a = index(i, j), b = index(i + 1, j), c = index(i + 1, j + 1),
                     d = index(i, j + 1);
      if ((i + j) % 2 == 0) {
        mesh->triangles.push_back({a, c, b});
        mesh->triangles.push_back({a, d, c});
      } else {
        mesh->triangles.push_back({a, d, b});
        mesh->triangles.push_back({b, d, c});
      }
    }
  }
  return mesh;
}

struct MissCounts {
  int vertex_rays = 0, vertex_misses = 0;
  int edge_rays = 0, edge_misses = 0;
};

MissCounts ShootAtVerticesAndEdges(bool robust, double offset) {
  constexpr int kN = 48;
  auto mesh = HeightField(kN, 17);
  SceneDesc desc;
  desc.accel.robust = robust;
  const uint32_t m = AddMaterial(desc, Diffuse(Rgb(1.0f)));
  const glm::dvec3 T(offset, 0.0, offset);
  const std::shared_ptr<const MeshData> data = mesh;
  AddMesh(desc, mesh, Placement(T, 1.0), m);
  desc.camera.eye = T + glm::dvec3(kN / 2.0, 20.0, kN / 2.0);
  desc.camera.look_at = T + glm::dvec3(kN / 2.0, 0.0, kN / 2.0);
  desc.camera.up = {0, 0, -1};
  auto scene = Build(desc);
  const glm::dvec3 origin = scene->world_origin();
  // Targets in render space, exactly as float as the renderer's vertices: the rebased
  // translation is exact here (offsets are integers), so the float targets are the vertices.
  const auto to_render = [&](const glm::vec3& p) { return glm::vec3(glm::dvec3(p) + T - origin); };
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> around(-6.0f, 6.0f);
  MissCounts counts;
  const auto shoot = [&](const glm::vec3& target) {
    Ray ray;
    ray.origin = glm::vec3(around(rng), 15.0f + around(rng), around(rng)) + target;
    ray.dir = target - ray.origin;  // Unnormalised: t = 1 at the target.
    RayHit hit;
    return scene->accelerator().Intersect(ray, false, &hit);
  };
  for (int j = 1; j < kN; ++j) {
    for (int i = 1; i < kN; ++i) {
      const uint32_t v = uint32_t(j * (kN + 1) + i);
      ++counts.vertex_rays;
      counts.vertex_misses += !shoot(to_render(data->positions[v]));
    }
  }
  for (const auto& tri : data->triangles) {
    for (int e = 0; e < 3; ++e) {
      const glm::vec3 a = data->positions[tri[e]], b = data->positions[tri[(e + 1) % 3]];
      const glm::vec3 mid = 0.5f * (a + b);
      // Boundary edges have only one triangle; a ray there may legitimately miss.
      if (mid.x <= 0.5f || mid.z <= 0.5f || mid.x >= kN - 0.5f || mid.z >= kN - 0.5f) continue;
      ++counts.edge_rays;
      counts.edge_misses += !shoot(to_render(mid));
    }
  }
  return counts;
}

// ROBUST mode is watertight along shared edges: zero edge misses. At exact vertices Embree
// 3.13.5 keeps tiny cracks (RenderKit/embree #188, #174): a measured, documented budget.
TEST(Watertight, RobustModeHasNoEdgeMissesAndFewVertexMisses) {
  for (double offset : {0.0, 1e4}) {
    const MissCounts robust = ShootAtVerticesAndEdges(true, offset);
    const MissCounts fast = ShootAtVerticesAndEdges(false, offset);
    std::printf("offset %g robust: vertex %d/%d edge %d/%d; default: vertex %d/%d edge %d/%d\n",
                offset, robust.vertex_misses, robust.vertex_rays, robust.edge_misses,
                robust.edge_rays, fast.vertex_misses, fast.vertex_rays, fast.edge_misses,
                fast.edge_rays);
    ASSERT_GT(robust.edge_rays, 5000);
    EXPECT_EQ(robust.edge_misses, 0) << "offset " << offset;
    EXPECT_LE(robust.vertex_misses, robust.vertex_rays / 50) << "offset " << offset;
  }
}

// Rays from inside the box [-1, 1]^3 along the axes, with +0.0 and -0.0 in the other
// components, hit the face at t = 1 exactly with the axis normal; rays from outside lying in
// a face plane never produce a non-finite result, and -0.0 behaves like +0.0.
TEST(AxisAligned, ZeroComponentDirectionsGiveFiniteConsistentHits) {
  for (bool robust : {false, true}) {
    SceneDesc desc;
    desc.accel.robust = robust;
    const uint32_t m = AddMaterial(desc, Diffuse(Rgb(0.5f)));
    AddMesh(desc, CubeMesh("box"), Placement({-1, -1, -1}, 2.0), m);
    desc.spheres.push_back({{0, 0, -10}, 1.0, m});
    desc.camera.eye = {0, 0, 0};
    desc.camera.look_at = {0, 0, -1};
    auto scene = Build(desc);
    for (int axis = 0; axis < 3; ++axis) {
      for (float sign : {1.0f, -1.0f}) {
        for (float zero : {0.0f, -0.0f}) {
          Ray ray;
          ray.dir = glm::vec3(zero);
          ray.dir[axis] = sign;
          RayHit hit;
          ASSERT_TRUE(scene->accelerator().Intersect(ray, true, &hit));
          EXPECT_NEAR(hit.t, 1.0f, 1e-6f);
          const SurfacePoint sp = scene->Surface(hit, ray);
          ASSERT_TRUE(AllFinite(sp.position) && AllFinite(sp.geometric_normal));
          EXPECT_NEAR(std::abs(sp.geometric_normal[axis]), 1.0f, 1e-6f);
          EXPECT_NEAR(sp.position[axis], sign, 1e-6f);
        }
      }
    }
    // In the plane of the face y = 1 and along an edge line, from outside.
    const RenderSettings settings = Settings(8, 8);
    RenderStats stats;
    const RayCaster caster(*scene, settings, &stats);
    for (const glm::vec3& start : {glm::vec3(-5, 1, 0), glm::vec3(-5, 1, 1), glm::vec3(-5, 0, 1)}) {
      RayHit plus_hit, minus_hit;
      Ray plus;
      plus.origin = start;
      plus.dir = {1.0f, 0.0f, 0.0f};
      Ray minus = plus;
      minus.dir = {1.0f, -0.0f, -0.0f};
      const bool got_plus = scene->accelerator().Intersect(plus, false, &plus_hit);
      const bool got_minus = scene->accelerator().Intersect(minus, false, &minus_hit);
      EXPECT_EQ(got_plus, got_minus);
      if (got_plus) {
        EXPECT_GE(plus_hit.t, 4.0f - 1e-5f);
        EXPECT_LE(plus_hit.t, 6.0f + 1e-5f);
        EXPECT_EQ(plus_hit.t, minus_hit.t);
      }
      SampleStream random(0, 0, 0, 0);
      ASSERT_TRUE(AllFinite(caster.GetColor(plus, 0, false, random)));
      ASSERT_TRUE(AllFinite(caster.GetColor(minus, 0, false, random)));
    }
  }
}

// A camera looking exactly down an axis with an odd image size: the centre row and column have
// zero direction components. Everything is finite and the image is mirror-symmetric where the
// scene is (a sphere centred on the axis), to within rounding.
TEST(AxisAligned, AxisCameraImageIsFiniteAndSymmetric) {
  for (int axis = 0; axis < 3; ++axis) {
    SceneDesc desc;
    const uint32_t m = AddMaterial(desc, Diffuse(Rgb(0.8f)));
    glm::dvec3 forward(0.0);
    forward[axis] = -1.0;
    glm::dvec3 up(0.0);
    up[(axis + 1) % 3] = 1.0;
    desc.spheres.push_back({4.0 * forward, 1.0, m});
    desc.camera.eye = {0, 0, 0};
    desc.camera.look_at = forward;
    desc.camera.up = up;
    LightDesc light;
    light.type = LightType::kPoint;
    light.position = glm::dvec3(0.0);  // At the eye: shading is symmetric too.
    light.intensity = 10.0f;
    desc.lights.push_back(light);
    const Image image = Render(desc, Settings(33, 33));
    ASSERT_EQ(NonFiniteValues(image), 0);
    double worst = 0.0;
    for (int y = 0; y < 33; ++y) {
      for (int x = 0; x < 33; ++x) {
        worst = std::max(worst, double(std::abs(image.pixel(x, y)[0] - image.pixel(32 - x, y)[0])));
        worst = std::max(worst, double(std::abs(image.pixel(x, y)[0] - image.pixel(x, 32 - y)[0])));
      }
    }
    EXPECT_LE(worst, 1e-5) << "axis " << axis;
    EXPECT_GT(image.pixel(16, 16)[0], 0.1f);  // The centre pixel (zero x, y) hits and is lit.
  }
}

}  // namespace
}  // namespace tilecast::numerics
