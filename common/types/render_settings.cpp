#include "common/types/render_settings.h"

#include <cmath>
#include <memory>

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
  // Written so that NaN fails too.
  if (!(settings.min_ray_weight >= 0.0f && settings.min_ray_weight <= 1.0f)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_ray_weight: must be in [0, 1], got ", settings.min_ray_weight));
  }
  if (settings.filter_estimator != FilterEstimator::kSplat &&
      settings.filter_estimator != FilterEstimator::kImportanceSampling) {
    return absl::InvalidArgumentError("filter_estimator: must be splat or importance sampling");
  }
  return ValidatePixelFilter(settings.filter);
}

bool SplatsFilter(const RenderSettings& settings) {
  // Past half a pixel: the one-pixel box and narrower filters reach no neighbour.
  return settings.filter_estimator == FilterEstimator::kSplat &&
         EffectiveRadius(settings.filter) > 0.5;
}

int TracedBorder(const RenderSettings& settings) {
  if (!SplatsFilter(settings)) return 0;
  const int border = SplatBorder(settings.filter);
  if (settings.spp > 1) return border;
  const std::shared_ptr<const FilterProfile> shared = SharedFilterProfile(settings.filter);
  const FilterProfile& profile = *shared;
  // sin(pi k) is not exactly 0 in floating point: Lanczos is ~1e-17 at its zeros.
  const double negligible = 1e-9 * std::abs(profile(0.0));
  int reach = 0;
  for (int k = 1; k <= border; ++k) {
    if (k < profile.radius() && std::abs(profile(double(k))) > negligible) reach = k;
  }
  return reach;
}

}  // namespace tilecast
