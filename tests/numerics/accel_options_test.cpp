// Embree's build quality, ROBUST and COMPACT change the BVH and the triangle test, never the
// picture: every combination matches the default build except at exact ties (edge pixels).
#include <gtest/gtest.h>

#include <cstdio>

#include "tests/numerics/numerics_scenes.h"

namespace tilecast::numerics {
namespace {

TEST(AccelOptions, AllBuildSettingsGiveTheSameImage) {
  SceneDesc desc = ReferenceScene(1.0, {0, 0, 0});
  // An icosphere adds many shared edges and vertices, where ROBUST's Pluecker test and the
  // default Moeller-Trumbore test can disagree on which triangle was hit.
  MaterialDesc glass = Diffuse(Rgb(0.0f));
  glass.transparency = Rgb(0.9f);
  const uint32_t glass_id = AddMaterial(desc, glass);
  AddMesh(desc, IcosphereMesh(3), Placement({-0.2, 1.9, 0.8}, 0.45), glass_id);
  const RenderSettings settings = Settings(96, 72, 1, 4);
  const Image reference = Render(desc, settings);
  for (BuildQuality quality : {BuildQuality::kLow, BuildQuality::kMedium, BuildQuality::kHigh}) {
    for (bool robust : {false, true}) {
      for (bool compact : {false, true}) {
        desc.accel = {quality, robust, compact};
        const Image image = Render(desc, settings);
        ASSERT_EQ(NonFiniteValues(image), 0);
        const ImageDiff d = Compare(image, reference);
        std::printf("quality %d robust %d compact %d: pixels>1e-3 %lld max_abs %.3g\n",
                    int(quality), robust, compact, (long long)d.pixels_over, d.max_abs);
        // Ties are a handful of pixels along shared edges of the glass mesh.
        EXPECT_LE(d.fraction_over(), 0.003)
            << "quality " << int(quality) << " robust " << robust << " compact " << compact;
      }
    }
  }
}

}  // namespace
}  // namespace tilecast::numerics
