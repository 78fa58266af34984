// Quality presets: known names set exactly the documented knobs; unknown names are rejected
// naming the field and the valid presets.
#include "common/types/quality_presets.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace tilecast {
namespace {

using ::testing::HasSubstr;

TEST(QualityPresets, KnownPresetsSetDocumentedKnobsOnly) {
  const struct {
    const char* name;
    int spp, max_depth, light_samples;
    float min_ray_weight;
  } expected[] = {{"draft", 1, 2, 1, 1.0f / 64},
                  {"preview", 8, 4, 4, 1.0f / 255},
                  {"final", 16, 8, 16, 1.0f / 1024}};
  ASSERT_EQ(QualityPresets().size(), std::size(expected));
  for (const auto& e : expected) {
    RenderSettings settings;
    settings.width = 123;
    settings.seed = 9;
    ASSERT_TRUE(ApplyQualityPreset(e.name, &settings).ok()) << e.name;
    EXPECT_EQ(settings.spp, e.spp) << e.name;
    EXPECT_EQ(settings.max_depth, e.max_depth) << e.name;
    EXPECT_EQ(settings.light_samples, e.light_samples) << e.name;
    EXPECT_EQ(settings.min_ray_weight, e.min_ray_weight) << e.name;
    EXPECT_EQ(settings.width, 123);
    EXPECT_EQ(settings.seed, 9u);
    EXPECT_TRUE(ValidateRenderSettings(settings).ok()) << e.name;
  }
  // Fastest first, each preset strictly more work than the previous one.
  for (size_t i = 1; i < QualityPresets().size(); ++i) {
    EXPECT_GT(QualityPresets()[i].spp, QualityPresets()[i - 1].spp);
  }
}

TEST(QualityPresets, UnknownPresetRejectedNamingFieldAndValidNames) {
  RenderSettings settings;
  const RenderSettings before = settings;
  const absl::Status status = ApplyQualityPreset("ultra", &settings);
  ASSERT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("quality"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("\"ultra\""));
  EXPECT_THAT(std::string(status.message()), HasSubstr("draft, preview, final"));
  EXPECT_EQ(settings.spp, before.spp);
  EXPECT_EQ(FindQualityPreset("").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FindQualityPreset("Draft").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace tilecast
