// Scale and translation invariance, and shadow/reflection acne, against the same scene at the
// comfortable scale (s = 1, T = 0) and against analytic shading.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "tests/numerics/numerics_scenes.h"

namespace tilecast::numerics {
namespace {

constexpr int kWidth = 192;
constexpr int kHeight = 144;

Image RenderReference(double s, const glm::dvec3& T) {
  return Render(ReferenceScene(s, T), Settings(kWidth, kHeight, /*spp=*/1, /*max_depth=*/3));
}

// The sweeps below compare the renderer with its own s = 1 render, which a bug present at
// every scale would pass. This pins the s = 1 render (and a few others) to an independent
// double-precision ray caster: which object each pixel sees, whether it is in shadow, and its
// Lambert + Blinn-Phong value. Budget: float hit points and directions are good to ~1e-6
// relative, which moves the shading by <= ~1e-5 relative (shininess 32 amplifies n.h errors
// 32x); 1e-4 relative is 4x the measured worst (2.3e-5). Pixels within
// 1e-4 s of a silhouette, shadow edge or contact line are left out (< 2 % of the image).
TEST(ScaleSweep, ReferenceRenderMatchesAnIndependentDoubleOracle) {
  const struct {
    double s;
    glm::dvec3 T;
  } cases[] = {{1.0, {0, 0, 0}},
               {std::ldexp(1.0, -10), {0, 0, 0}},
               {1e4, {0, 0, 0}},
               {1.0, {1e6, -1e6, 3e5}}};
  for (const auto& [s, T] : cases) {
    const SceneDesc desc = ReferenceScene(s, T);
    const Image image = Render(desc, Settings(kWidth, kHeight, /*spp=*/1, /*max_depth=*/3));
    char label[96];
    std::snprintf(label, sizeof(label), "s %g T %g,%g,%g", s, T.x, T.y, T.z);
    const OracleTally tally = CheckAgainstOracle(desc, image, 1e-4 * s, 1e-4, label);
    EXPECT_EQ(tally.mismatches, 0) << label;
    // Every kind of pixel is there, in numbers.
    const int64_t pixels = int64_t(kWidth) * kHeight;
    EXPECT_GT(tally.sky, pixels / 20) << label;
    EXPECT_GT(tally.floor_lit, pixels / 10) << label;
    EXPECT_GT(tally.floor_shadowed, 200) << label;
    EXPECT_GT(tally.red, 500) << label;
    EXPECT_GT(tally.cube, 300) << label;
    EXPECT_GT(tally.mirror, 300) << label;
    EXPECT_LT(tally.ambiguous, pixels / 50) << label;
  }
}

// Float arithmetic is exactly scale-equivariant under powers of two (barring overflow and
// subnormals), and so is every offset the core computes: a fixed epsilon anywhere would break
// this. The image is therefore bit-identical from 2^-20 (~1e-6) to 2^25 (~3.4e7); at 2^26 and
// 2^27 a few pixels of the cube differ by one float ulp (Embree's triangle test; measured
// 8.9e-8), never by a flipped hit.
TEST(ScaleSweep, PowerOfTwoScalesGiveIdenticalBits) {
  const Image reference = RenderReference(1.0, {0, 0, 0});
  for (int e = -20; e <= 27; e += 1) {
    const double s = std::ldexp(1.0, e);
    const Image image = RenderReference(s, {0, 0, 0});
    const ImageDiff d = Compare(image, reference, 1e-6);
    if (e <= 25) {
      EXPECT_TRUE(BitIdentical(image, reference))
          << "s = 2^" << e << ": max abs " << d.max_abs << ", " << d.pixels_over << " over 1e-6";
    }
    EXPECT_EQ(d.pixels_over, 0) << "s = 2^" << e << ": max abs " << d.max_abs;
  }
}

// Far outside the supported range the normals of triangles must still be right: their
// squared length (~s^4) overflows float above s ~ 1e9 and flushes to zero below ~1e-10, which
// a plain normalisation turns into the fallback normal (wrong shading).
TEST(ScaleSweep, TriangleNormalsSurviveScalesBeyondTheRange) {
  const Image reference = RenderReference(1.0, {0, 0, 0});
  for (int e : {-36, -32, 32, 36}) {
    const Image image = RenderReference(std::ldexp(1.0, e), {0, 0, 0});
    const ImageDiff d = Compare(image, reference, 1e-6);
    EXPECT_EQ(d.pixels_over, 0) << "s = 2^" << e << ": max abs " << d.max_abs;
  }
}

// Decimal scales round every coordinate differently, so silhouette and shadow-edge pixels may
// flip; the budget is on how many and how much (measured: see docs/numerics.md).
TEST(ScaleSweep, DecimalScalesMatchUnitScaleWithinBudget) {
  const Image reference = RenderReference(1.0, {0, 0, 0});
  for (double s : {1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8}) {
    const Image image = RenderReference(s, {0, 0, 0});
    ASSERT_EQ(NonFiniteValues(image), 0) << "s = " << s;
    const ImageDiff d = Compare(image, reference, 1e-4);
    std::printf("scale %-6g  max_abs %.3g  rmse %.3g  pixels>1e-3 %lld (%.3f%%)\n", s, d.max_abs,
                d.rmse, (long long)d.pixels_over, 100.0 * d.fraction_over());
    // Budget (measured max 9.4e-6 at 192x144): no pixel off by more than 1e-4, i.e. no
    // silhouette, shadow-edge or reflection flips at all; the rest is shading rounding.
    EXPECT_EQ(d.pixels_over, 0) << "s = " << s;
    EXPECT_LE(d.max_abs, 1e-4) << "s = " << s;
  }
}

// The whole scene and the camera move by T. The world is rebased around the eye in double, so
// the render-space coordinates differ from T = 0 only by double rounding of T + x (ulp(1e7) is
// 1.9e-9); after conversion to float that is at most one float ulp of a unit-sized feature.
TEST(TranslationSweep, MatchesOriginWithinBudget) {
  const Image reference = RenderReference(1.0, {0, 0, 0});
  for (double t : {1e3, 1e4, 1e5, 1e6, 1e7, 1e8}) {
    for (const glm::dvec3& T : {glm::dvec3(t, 0, 0), glm::dvec3(-t, t, t / 3)}) {
      const Image image = RenderReference(1.0, T);
      ASSERT_EQ(NonFiniteValues(image), 0) << "T = " << T.x;
      const ImageDiff d = Compare(image, reference);
      std::printf("translate %-6g,%g,%g  max_abs %.3g  rmse %.3g  pixels>1e-3 %lld\n", T.x, T.y,
                  T.z, d.max_abs, d.rmse, (long long)d.pixels_over);
      // Budget: bit-identical up to 1e4; at 1e5 at most one float ulp; from 1e6 to 1e8 shading
      // rounding only (measured max 1.2e-7 at 1e5, 4.2e-7 at 1e6, 6.6e-7 at 1e7, 9.5e-7 at 1e8), no
      // flipped pixel. Not bit-identical at 1e5 because the scene itself is not: T + x rounds
      // in double (the mirror sphere's centre moves by 5.8e-12), and the exact sphere normal
      // (hit from t in double) sits that close to a float rounding midpoint in one pixel
      // (131, 73): its x rounds the other way, one ulp (1.2e-7) in that pixel's colour.
      if (t <= 1e4) {
        EXPECT_TRUE(BitIdentical(image, reference)) << "T = " << T.x;
      } else if (t <= 1e5) {
        EXPECT_LE(d.max_abs, 1.2e-7) << "T = " << T.x;
      }
      EXPECT_EQ(d.pixels_over, 0) << "T = " << T.x << "," << T.y << "," << T.z;
      EXPECT_LE(d.max_abs, 1e-5) << "T = " << T.x << "," << T.y << "," << T.z;
    }
  }
}

// A tilted plane lit by a directional light from cos(theta) = 1e-3 to 1, no occluders, at every
// scale and offset: each plane pixel must equal the analytic Lambert value; an acne pixel (a
// shadow ray hitting its own surface) is black. A mirror plane must reflect only the
// background: a reflection ray that re-hits the plane returns the plane's ambient instead.
struct AcneCase {
  double s;
  double T;
};

class ShadowAcne : public ::testing::TestWithParam<AcneCase> {};

TEST_P(ShadowAcne, GrazingLightNeverSelfShadows) {
  const auto [s, t] = GetParam();
  const glm::dvec3 T(t, -0.5 * t, 0.25 * t);
  // Plane through T with a tilted normal; built from two edges in double.
  const glm::dvec3 edge_u = glm::normalize(glm::dvec3(1.0, 0.3, -0.2));
  const glm::dvec3 edge_v = glm::normalize(glm::cross(glm::dvec3(0.1, 1.0, 0.35), edge_u));
  const glm::dvec3 normal = glm::normalize(glm::cross(edge_u, edge_v));
  int64_t checked = 0;
  for (double cos_theta : {1e-3, 1e-2, 0.1, 0.5, 1.0}) {
    SceneDesc desc;
    const uint32_t white = AddMaterial(desc, Diffuse(Rgb(1.0f)));
    AddQuad(desc, T - s * 10.0 * (edge_u + edge_v), s * 20.0 * edge_u, s * 20.0 * edge_v, white);
    desc.camera.eye = T + s * (3.0 * normal + 1.0 * edge_u);
    desc.camera.look_at = T;
    desc.camera.up = edge_v;
    desc.camera.vfov_deg = 60;
    // Light direction at angle theta from the normal, in the (normal, edge_u) plane.
    const double sin_theta = std::sqrt(1.0 - cos_theta * cos_theta);
    const glm::dvec3 to_light = cos_theta * normal + sin_theta * glm::normalize(edge_u + edge_v);
    LightDesc light;
    light.type = LightType::kDirectional;
    light.direction = -to_light;
    light.intensity = float(std::numbers::pi);
    desc.lights.push_back(light);
    const Image image = Render(desc, Settings(48, 48));
    const double expected = cos_theta;  // diffuse 1 / pi * irradiance pi * n.l
    for (int y = 0; y < image.height; ++y) {
      for (int x = 0; x < image.width; ++x) {
        const float value = image.pixel(x, y)[0];
        ASSERT_NEAR(value, expected, 1e-3 * expected + 1e-7)
            << "s " << s << " T " << t << " cos " << cos_theta << " pixel " << x << "," << y;
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 5 * 48 * 48);
}

TEST_P(ShadowAcne, GrazingMirrorReflectsOnlyTheBackground) {
  const auto [s, t] = GetParam();
  const glm::dvec3 T(-t, 0.75 * t, t);
  SceneDesc desc;
  desc.background = Rgb(0.25f, 0.5f, 0.75f);
  desc.ambient = Rgb(1.0f);
  MaterialDesc mirror = Diffuse(Rgb(0.0f));
  mirror.ambient = Rgb(0.9f, 0.0f, 0.0f);  // What a self-hit would add: red.
  mirror.reflectivity = Rgb(1.0f);
  const uint32_t id = AddMaterial(desc, mirror);
  const glm::dvec3 edge_u = glm::normalize(glm::dvec3(1.0, 0.02, 0.1));
  const glm::dvec3 edge_v = glm::normalize(glm::cross(glm::dvec3(0.05, 1.0, 0.0), edge_u));
  const glm::dvec3 normal = glm::normalize(glm::cross(edge_u, edge_v));
  AddQuad(desc, T - s * 1e3 * (edge_u + edge_v), s * 2e3 * edge_u, s * 2e3 * edge_v, id);
  // Eye just above the plane looking almost along it: grazing angles down to ~1e-3 rad.
  desc.camera.eye = T + s * 0.05 * normal;
  desc.camera.look_at = T + s * (0.05 * normal + 10.0 * edge_u - 0.2 * normal);
  desc.camera.up = normal;
  desc.camera.vfov_deg = 3;
  const Image image = Render(desc, Settings(32, 32, 1, /*max_depth=*/4));
  int64_t plane_pixels = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const float* p = image.pixel(x, y);
      // Every pixel is either the background (sky) or the plane: ambient 0.9 red + mirror of sky.
      const bool sky = p[0] == 0.25f;
      if (!sky) {
        ++plane_pixels;
        ASSERT_NEAR(p[0], 0.9f + 0.25f, 1e-5) << "s " << s << " T " << t << " at " << x << "," << y;
      }
      ASSERT_EQ(p[1], 0.5f) << "s " << s << " T " << t << " at " << x << "," << y;
      ASSERT_EQ(p[2], 0.75f) << "s " << s << " T " << t << " at " << x << "," << y;
    }
  }
  EXPECT_GT(plane_pixels, 100);  // The plane fills most of the lower image.
}

std::vector<AcneCase> AcneCases() {
  std::vector<AcneCase> cases;
  for (double s : {1e-6, 1e-3, 1.0, 1e3, 1e6, 1e8}) {
    for (double t : {0.0, 1e3, 1e5, 1e7}) cases.push_back({s, t});
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(AllScalesAndOffsets, ShadowAcne, ::testing::ValuesIn(AcneCases()),
                         [](const auto& param_info) {
                           char name[64];
                           std::snprintf(name, sizeof(name), "s%g_T%g", param_info.param.s,
                                         param_info.param.T);
                           std::string out(name);
                           for (char& c : out) {
                             if (c == '-') c = 'm';
                             if (c == '+') c = 'p';
                             if (c == '.') c = '_';
                           }
                           return out;
                         });

}  // namespace
}  // namespace tilecast::numerics
