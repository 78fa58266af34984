#include "worker/core/quality_presets.h"

#include <array>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace tilecast {
namespace {

// Measured on cornell_box, business_card and mesh_scene (bench/results/accuracy.md): each
// preset sits on or next to the Pareto front of error against time.
constexpr std::array<QualityPreset, 3> kPresets = {{
    {"draft", 1, 2, 1},
    {"preview", 4, 4, 4},
    {"final", 16, 8, 16},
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
  return absl::OkStatus();
}

}  // namespace tilecast
