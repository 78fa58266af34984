// Shading far from the camera: the pixels a user sees, not only coverage and t. A scene built
// around a unit sphere at distance D from the camera, with the field of view scaled so that it
// fills the same part of the frame, must give the same image at every D: fewer than 0.1 % of
// the pixels may differ by more than 0.01 from D = 1e4. Those that do are real: the scene is
// not scale-similar along the view axis (the second sphere is 0.9 r nearer than the first, a
// relative 1e-4 at D = 1e4 and 1e-8 at 1e8), so a ray within ~1e-4 r of its silhouette may hit
// at 1e4 and miss farther away (measured: 1 pixel of 16384 in the mirror and glass cases, 4 in
// the shadow case).
//
// Before spheres were shaded relative to their centres (hit points from float t, light vectors
// and shadow/secondary ray origins in float render space, ties in float t), pixels off by > 0.01
// at D = 1e5 / 1e6 / 1e7 / 1e8: directional 0 / 0.24 / 11.0 / 14.2 % (a bright ring at the limb,
// then a black sphere), point light and a second sphere's shadow 0.29 / 3.5 / 14.3 / 13.9 %,
// mirror 0.17 / 1.5 / 13.3 / 24.2 %, glass 2.2 / 11.3 / 20.9 / 22.9 % (at 1e8 the sphere behind
// the glass was drawn in front of it). Now: 0 %, 0.024 % at most, 0.006 %, 0.006 %.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "tests/numerics/numerics_scenes.h"

namespace tilecast::numerics {
namespace {

constexpr int kSize = 128;
constexpr double kThreshold = 0.01;     // A pixel differs if any channel is off by more.
constexpr double kMaxFraction = 0.001;  // 0.1 % of the pixels (16 of 128 x 128).

enum class FarCase { kDirectional, kShadowingSphere, kMirror, kGlass };
constexpr FarCase kSphereCases[] = {FarCase::kDirectional, FarCase::kShadowingSphere,
                                    FarCase::kMirror, FarCase::kGlass};

const char* Name(FarCase c) {
  switch (c) {
    case FarCase::kDirectional:
      return "directional light";
    case FarCase::kShadowingSphere:
      return "point light, second sphere's shadow";
    case FarCase::kMirror:
      return "mirror sphere reflecting a second one";
    case FarCase::kGlass:
      return "glass sphere before a second one";
  }
  return "?";
}

// The camera sits at the world origin and looks down -z at C = (0, 0, -D): on the view axis
// float ray directions are exact to ~1e-14 rad, so the images differ only by what the
// renderer does with them. Everything else is placed relative to C, in double.
SceneDesc FarScene(FarCase which, double D, double half_extent = 2.0) {
  SceneDesc desc;
  const glm::dvec3 C(0.0, 0.0, -D);
  desc.camera.eye = {0, 0, 0};
  desc.camera.look_at = C;
  desc.camera.vfov_deg = 2.0 * glm::degrees(std::atan(half_extent / D));
  desc.background = Rgb(0.2f, 0.3f, 0.5f);
  desc.ambient = Rgb(0.05f);

  MaterialDesc main = Diffuse(Rgb(0.8f, 0.7f, 0.6f));
  main.specular = Rgb(0.3f);
  main.ambient = Rgb(1.0f);
  if (which == FarCase::kMirror) {
    main.diffuse = Rgb(0.2f);
    main.reflectivity = Rgb(0.7f);
  } else if (which == FarCase::kGlass) {
    main.diffuse = Rgb(0.0f);
    main.specular = Rgb(0.2f);
    main.transparency = Rgb(0.9f);
  }
  MaterialDesc other = Diffuse(Rgb(0.2f, 0.7f, 0.3f));
  other.ambient = Rgb(1.0f);
  const uint32_t main_id = AddMaterial(desc, main);
  const uint32_t other_id = AddMaterial(desc, other);
  desc.spheres.push_back({C, 1.0, main_id});

  LightDesc light;
  light.type = LightType::kDirectional;
  light.direction = {-1.0, -1.2, -0.8};  // From the upper right, in front of the sphere.
  light.intensity = 1.0f;
  switch (which) {
    case FarCase::kDirectional:
      break;
    case FarCase::kShadowingSphere: {
      // A point light 5.8 r from the sphere and a small sphere on the way, whose shadow falls
      // on the visible side: shadow rays from one far sphere to another, and light vectors
      // from a far point to a far light.
      light.type = LightType::kPoint;
      const glm::dvec3 to_light(3.0, 3.0, 4.0);
      light.position = C + to_light;
      light.intensity = 30.0f;
      const glm::dvec3 lit_point = glm::normalize(to_light);
      desc.spheres.push_back({C + lit_point + 0.3 * (to_light - lit_point), 0.3, other_id});
      break;
    }
    case FarCase::kMirror:
      // Seen in the mirror: reflection rays leave one far sphere and hit another.
      desc.spheres.push_back({C + glm::dvec3(1.3, -0.4, 0.9), 0.5, other_id});
      break;
    case FarCase::kGlass:
      // Seen through the glass: refraction rays start inside the far sphere.
      desc.spheres.push_back({C + glm::dvec3(-0.5, 0.3, -2.5), 0.8, other_id});
      break;
  }
  desc.lights.push_back(light);
  return desc;
}

// A flat-shaded icosphere (unit circumradius, 320 triangles) in place of the sphere, lit as
// kDirectional. Placed once its vertices become float in render space; `instanced` adds a
// second placement behind the camera, so the mesh is instanced instead (object-space
// vertices, a float transform).
SceneDesc FarMeshScene(double D, bool instanced) {
  SceneDesc desc = FarScene(FarCase::kDirectional, D);
  const uint32_t material = desc.spheres[0].material;
  desc.spheres.clear();
  AddMesh(desc, IcosphereMesh(2), Placement(glm::dvec3(0.0, 0.0, -D), 1.0), material);
  if (instanced) {
    desc.mesh_instances.push_back(desc.mesh_instances[0]);
    desc.mesh_instances.back().object_to_world = Placement(glm::dvec3(0.0, 0.0, D), 1.0);
  }
  return desc;
}

Image RenderFar(const SceneDesc& desc) {
  return Render(desc, Settings(kSize, kSize, /*spp=*/1, /*max_depth=*/4));
}

TEST(FarShading, SphereImagesMatchDistance1e4UpTo1e8) {
  for (FarCase which : kSphereCases) {
    const Image reference = RenderFar(FarScene(which, 1e4));
    // Not a blank frame: the spheres cover a good part of it.
    int covered = 0;
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        const float* p = reference.pixel(x, y);
        covered += p[0] != 0.2f || p[1] != 0.3f || p[2] != 0.5f;
      }
    }
    EXPECT_GT(covered, kSize * kSize / 6) << Name(which);
    for (double D : {1e5, 1e6, 1e7, 1e8}) {
      const Image image = RenderFar(FarScene(which, D));
      const ImageDiff d = Compare(image, reference, kThreshold);
      std::printf("far sphere, %-38s D %-6g pixels off by > %g: %6.3f %%, max %.3g\n", Name(which),
                  D, kThreshold, 100.0 * d.fraction_over(), d.max_abs);
      EXPECT_EQ(NonFiniteValues(image), 0) << Name(which) << " D " << D;
      EXPECT_LT(d.fraction_over(), kMaxFraction) << Name(which) << " D " << D;
    }
  }
}

// The same check for a small mesh, which stays float: its vertices (placed once) or its
// instance transform (placed several times) are float in render space, and Embree traverses
// and intersects triangles in float, so precision is ulp(distance from the camera), not the
// mesh's size. Measured against D = 1e4 (pixels off by > 0.01):
//   placed once: 0 % to 3e4, 0.23 % at 5e4, 2.1 % at 1e5, 10 % at 1e6, 19 % at 1e8. The
//     vertices are rounded to ulp(D) (2^-8 at 5e4): on its 0.26-unit edges the face normals
//     turn by ~1 %, so its flat shading moves by > 0.01.
//   instanced: 0 % to 7e4, 0.006 % at 1e5, 0.04 % at 1e6, 2.5 % at 1e7, 11 % at 1e8. The
//     object-space vertices (and so the face normals) stay exact; the float translation and the
//     ray moved into object space in float shift the whole mesh by up to ulp(D)/2 (0.5 at 1e7),
//     which moves its silhouette.
// Asserted: the range where each holds, 3e4 and 1e6.
TEST(FarShading, SmallMeshMatchesDistance1e4UpTo3e4PlacedOnceAnd1e6Instanced) {
  for (const bool instanced : {false, true}) {
    const Image reference = RenderFar(FarMeshScene(1e4, instanced));
    for (double D : {2e4, 3e4, 5e4, 1e5, 1e6, 1e7, 1e8}) {
      const Image image = RenderFar(FarMeshScene(D, instanced));
      const ImageDiff d = Compare(image, reference, kThreshold);
      std::printf("far mesh, %-11s D %-6g pixels off by > %g: %6.3f %%, max %.3g\n",
                  instanced ? "instanced" : "placed once", D, kThreshold, 100.0 * d.fraction_over(),
                  d.max_abs);
      EXPECT_EQ(NonFiniteValues(image), 0) << D;
      if (D <= (instanced ? 1e6 : 3e4)) {
        EXPECT_LT(d.fraction_over(), kMaxFraction)
            << (instanced ? "instanced" : "placed once") << " D " << D;
      }
    }
  }
}

}  // namespace
}  // namespace tilecast::numerics
