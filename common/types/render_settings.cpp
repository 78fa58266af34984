#include "common/types/render_settings.h"

#include "absl/strings/str_cat.h"

namespace tilecast {

absl::Status ValidateRenderSettings(const RenderSettings& settings) {
  if (settings.width < 1 || settings.width > kMaxImageSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("width: must be in [1, ", kMaxImageSide, "], got ", settings.width));
  }
  if (settings.height < 1 || settings.height > kMaxImageSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("height: must be in [1, ", kMaxImageSide, "], got ", settings.height));
  }
  if (settings.spp < 1 || settings.spp > kMaxSpp) {
    return absl::InvalidArgumentError(
        absl::StrCat("spp: must be in [1, ", kMaxSpp, "], got ", settings.spp));
  }
  if (settings.max_depth < 0 || settings.max_depth > kMaxDepth) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_depth: must be in [0, ", kMaxDepth, "], got ", settings.max_depth));
  }
  if (settings.light_samples < 0 || settings.light_samples > kMaxLightSamples) {
    return absl::InvalidArgumentError(absl::StrCat(
        "light_samples: must be in [0, ", kMaxLightSamples, "], got ", settings.light_samples));
  }
  return ValidatePixelFilter(settings.filter);
}

}  // namespace tilecast
