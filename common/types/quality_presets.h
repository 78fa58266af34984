// Named quality presets: the RenderSettings knobs that trade speed for accuracy (samples per
// pixel, bounce depth, area-light samples, the ray-weight cut-off), chosen from the measured Pareto
// front in bench/results/accuracy.md (docs/quality-presets.md explains the choice).
#pragma once

#include <span>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/types/render_settings.h"

namespace tilecast {

struct QualityPreset {
  std::string_view name;
  int spp;
  int max_depth;
  int light_samples;     // Per shading point for area lights (RenderSettings::light_samples).
  float min_ray_weight;  // Adaptive tree depth (RenderSettings::min_ray_weight).
};

// All presets, fastest first.
std::span<const QualityPreset> QualityPresets();

// The preset called `name`; INVALID_ARGUMENT naming the field and the valid names otherwise.
absl::StatusOr<QualityPreset> FindQualityPreset(std::string_view name);

// Sets settings->spp, max_depth, light_samples and min_ray_weight from the preset called `name`;
// leaves the other fields (size, seed) alone. Same errors as FindQualityPreset.
absl::Status ApplyQualityPreset(std::string_view name, RenderSettings* settings);

}  // namespace tilecast
