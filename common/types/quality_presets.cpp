#include "common/types/quality_presets.h"

#include <array>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace tilecast {
namespace {

// Chosen from the measured Pareto fronts of cornell_box, business_card and mesh_scene
// (bench/results/accuracy.md): in two quiet runs, on every scene, each preset took at most
// 1.22x the time of the fastest measured setting with no more error (single-row timing noise is
// up to ~30 %), and the tiers are about an order of magnitude apart in time. final keeps
// depth 8 for glass. The ray-weight cut-offs come from the preset_weight rows of business_card
// and whitted_spheres: each is the largest of 1/1024, 1/255 and 1/64 that adds at most ~1 % to
// the preset's relMSE (final 1/1024: 36-41 % less time; preview 1/255: 13-21 % less; draft's
// depth 2 leaves little to cut).
constexpr std::array<QualityPreset, 3> kPresets = {{
    {"draft", 1, 2, 1, 1.0f / 64},
    {"preview", 8, 4, 4, 1.0f / 255},
    {"final", 16, 8, 16, 1.0f / 1024},
}};

}  // namespace

std::span<const QualityPreset> QualityPresets() { return kPresets; }

absl::StatusOr<QualityPreset> FindQualityPreset(std::string_view name) {
  for (const QualityPreset& preset : kPresets) {
    if (preset.name == name) return preset;
  }
  // This absl's string_view is not std::string_view: hand it std::strings.
  std::vector<std::string> names;
  for (const QualityPreset& preset : kPresets) names.emplace_back(preset.name);
  return absl::InvalidArgumentError(absl::StrCat("quality: unknown preset \"", std::string(name),
                                                 "\"; valid presets are ",
                                                 absl::StrJoin(names, ", ")));
}

absl::Status ApplyQualityPreset(std::string_view name, RenderSettings* settings) {
  absl::StatusOr<QualityPreset> preset = FindQualityPreset(name);
  if (!preset.ok()) return preset.status();
  settings->spp = preset->spp;
  settings->max_depth = preset->max_depth;
  settings->light_samples = preset->light_samples;
  settings->min_ray_weight = preset->min_ray_weight;
  return absl::OkStatus();
}

}  // namespace tilecast
