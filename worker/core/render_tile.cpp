#include <pmmintrin.h>
#include <xmmintrin.h>

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "worker/core/ray_caster.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"

namespace tilecast {

absl::StatusOr<std::shared_ptr<const RenderScene>> BuildRenderScene(const SceneDesc& desc) {
  return RenderScene::Build(desc);
}

absl::Status RenderTile(const RenderScene& scene, const RenderSettings& settings,
                        const TileRect& rect, const CancelToken* cancel, std::span<float> rgba_out,
                        RenderStats* stats) {
  if (absl::Status status = ValidateRenderSettings(settings); !status.ok()) return status;
  if (rect.empty() || rect.x0 < 0 || rect.y0 < 0 || rect.x1 > settings.width ||
      rect.y1 > settings.height) {
    return absl::InvalidArgumentError(absl::StrCat("tile [", rect.x0, ",", rect.x1, ")x[", rect.y0,
                                                   ",", rect.y1, ") is empty or outside the ",
                                                   settings.width, "x", settings.height, " image"));
  }
  if (rgba_out.size() != size_t(rect.pixel_count()) * 4) {
    return absl::InvalidArgumentError(absl::StrCat("tile buffer holds ", rgba_out.size(),
                                                   " floats, needs ", rect.pixel_count() * 4));
  }
  // Denormals are flushed on every thread that traces: Embree recommends it, and it removes
  // slow paths without changing any normal-range result.
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);

  RenderStats tile_stats;
  const RayCaster caster(scene, settings, &tile_stats);
  const float inverse_spp = 1.0f / float(settings.spp);
  const float signed_weight_scale = caster.filter().abs_integral();
  float* out = rgba_out.data();
  constexpr int kPacket = RayCaster::kPacketSize;
  for (int y = rect.y0; y < rect.y1; ++y) {
    if (cancel != nullptr && cancel->cancelled()) {
      if (stats != nullptr) *stats += tile_stats;
      return absl::CancelledError("render cancelled");
    }
    // Packets are aligned to the image, not to the tile (see RayCaster::SamplePixelPacket).
    for (int block_x = rect.x0 - rect.x0 % kPacket; block_x < rect.x1; block_x += kPacket) {
      const int lane_begin = std::max(rect.x0, block_x) - block_x;
      const int lane_end = std::min(rect.x1, block_x + kPacket) - block_x;
      Rgb sums[kPacket] = {};
      float weight_sums[kPacket] = {};
      Rgb colors[kPacket];
      float weights[kPacket];
      for (int s = 0; s < settings.spp; ++s) {
        caster.SamplePixelPacket(block_x, y, s, lane_begin, lane_end, colors, weights);
        for (int i = lane_begin; i < lane_end; ++i) {
          sums[i] += weights[i] * colors[i];
          weight_sums[i] += weights[i];
        }
      }
      for (int i = lane_begin; i < lane_end; ++i) {
        // Filters with negative lobes normalise by the weights they drew (pbrt-v4's film), so a
        // flat region stays exactly flat; in the rare case those cancel out, by the unbiased
        // factor instead. Box, tent and Gaussian weights are all 1: the plain mean.
        const float normaliser =
            weight_sums[i] > 0.0f ? 1.0f / weight_sums[i] : inverse_spp * signed_weight_scale;
        const Rgb mean = sums[i] * normaliser;
        float* pixel =
            out + (size_t(y - rect.y0) * size_t(rect.width()) + size_t(block_x + i - rect.x0)) * 4;
        pixel[0] = mean.r;
        pixel[1] = mean.g;
        pixel[2] = mean.b;
        pixel[3] = 1.0f;
      }
    }
  }
  if (stats != nullptr) *stats += tile_stats;
  return absl::OkStatus();
}

}  // namespace tilecast
