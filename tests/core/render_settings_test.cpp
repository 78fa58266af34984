// The render limits: every bound is accepted exactly at its value and rejected one past it, with
// a message that names the field and the range (the CLI and docs quote the same constants).
#include "common/types/render_settings.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tilecast {
namespace {

RenderSettings Valid() {
  RenderSettings s;
  s.width = 4;
  s.height = 3;
  return s;
}

TEST(RenderSettingsTest, EveryLimitHoldsExactlyAtItsBound) {
  struct Case {
    int RenderSettings::*field;
    int lowest, highest;
    const char* message_past_highest;
  };
  const Case cases[] = {
      {&RenderSettings::width, 1, kMaxImageSide, "width: must be in [1, 65536], got 65537"},
      {&RenderSettings::height, 1, kMaxImageSide, "height: must be in [1, 65536], got 65537"},
      {&RenderSettings::spp, 1, kMaxSpp, "spp: must be in [1, 65536], got 65537"},
      {&RenderSettings::max_depth, 0, kMaxDepth, "max_depth: must be in [0, 64], got 65"},
      {&RenderSettings::light_samples, 0, kMaxLightSamples,
       "light_samples: must be in [0, 4096], got 4097"},
  };
  for (const Case& c : cases) {
    RenderSettings s = Valid();
    s.*c.field = c.lowest;
    EXPECT_TRUE(ValidateRenderSettings(s).ok()) << c.message_past_highest;
    s.*c.field = c.highest;
    EXPECT_TRUE(ValidateRenderSettings(s).ok()) << c.message_past_highest;
    s.*c.field = c.highest + 1;
    const absl::Status past = ValidateRenderSettings(s);
    EXPECT_EQ(past.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(past.message(), c.message_past_highest);
    s.*c.field = c.lowest - 1;
    EXPECT_EQ(ValidateRenderSettings(s).code(), absl::StatusCode::kInvalidArgument);
  }
}

TEST(RenderSettingsTest, MinRayWeightIsAFractionAndNeverNan) {
  RenderSettings s = Valid();
  for (float ok : {0.0f, 1.0f / 255, 1.0f}) {
    s.min_ray_weight = ok;
    EXPECT_TRUE(ValidateRenderSettings(s).ok()) << ok;
  }
  s.min_ray_weight = std::nextafter(1.0f, 2.0f);
  EXPECT_EQ(ValidateRenderSettings(s).message(), "min_ray_weight: must be in [0, 1], got 1");
  s.min_ray_weight = -0.25f;
  EXPECT_EQ(ValidateRenderSettings(s).message(), "min_ray_weight: must be in [0, 1], got -0.25");
  s.min_ray_weight = std::nanf("");
  const absl::Status nan = ValidateRenderSettings(s);
  EXPECT_EQ(nan.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(nan.message(), "min_ray_weight: must be in [0, 1], got nan");
}

}  // namespace
}  // namespace tilecast
