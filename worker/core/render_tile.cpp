#include <pmmintrin.h>
#include <xmmintrin.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"
#include "worker/core/ray_caster.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"

namespace tilecast {

namespace {

constexpr int kPacket = RayCaster::kPacketSize;

// The multiple of kPacket at or below x, also for negative x (the splatting border).
int PacketStart(int x) {
  return x >= 0 ? x - x % kPacket : -((-x + kPacket - 1) / kPacket) * kPacket;
}

bool Cancelled(const CancelToken* cancel) { return cancel != nullptr && cancel->cancelled(); }

// Where a tile's pixels go: rows of RGBA floats `row_stride` floats apart (a tile buffer's own
// width, or a whole image's).
struct TileOut {
  float* first;
  size_t row_stride;
  float* pixel(int tile_x, int tile_y) const {
    return first + size_t(tile_y) * row_stride + size_t(tile_x) * 4;
  }
};

void WritePixel(const Rgb& color, float* pixel) {
  pixel[0] = color.r;
  pixel[1] = color.g;
  pixel[2] = color.b;
  pixel[3] = 1.0f;
}

// Each pixel is the weighted mean of its own samples: the box filter, and filter importance
// sampling. Camera rays are traced by blocks of kPacket x kPacket pixels aligned to the image
// (RayCaster::SamplePixelBlock); a tile traces every block it touches whole and keeps its own
// pixels, so tiles whose edges are multiples of kPacket trace nothing twice. Returns false if
// cancelled.
bool AverageOwnSamples(const RayCaster& caster, const RenderSettings& settings,
                       const TileRect& rect, const CancelToken* cancel, const TileOut& out) {
  const float inverse_spp = 1.0f / float(settings.spp);
  const float signed_weight_scale = caster.filter().abs_integral();
  RayCaster::PacketSamples samples[kPacket];
  for (int block_y = PacketStart(rect.y0); block_y < rect.y1; block_y += kPacket) {
    if (Cancelled(cancel)) return false;
    const int row_begin = std::max(rect.y0, block_y) - block_y;
    const int row_end = std::min(rect.y1, block_y + kPacket) - block_y;
    for (int block_x = PacketStart(rect.x0); block_x < rect.x1; block_x += kPacket) {
      const int lane_begin = std::max(rect.x0, block_x) - block_x;
      const int lane_end = std::min(rect.x1, block_x + kPacket) - block_x;
      const auto pixel = [&](int row, int lane) {
        return out.pixel(block_x + lane - rect.x0, block_y + row - rect.y0);
      };
      if (settings.spp == 1) {
        // One sample per pixel, of weight 1 (SamplePixelPacket weighs only jittered samples):
        // the mean below is then 0 + 1 * c times 1 / 1, which is c with -0 made +0. The same
        // bits without the bookkeeping.
        caster.SamplePixelBlock(block_x, block_y, 0, row_begin, row_end, lane_begin, lane_end,
                                samples);
        for (int row = row_begin; row < row_end; ++row) {
          for (int i = lane_begin; i < lane_end; ++i) {
            WritePixel(samples[row].colors[i] + 0.0f, pixel(row, i));
          }
        }
        continue;
      }
      Rgb sums[kPacket][kPacket] = {};
      float weight_sums[kPacket][kPacket] = {};
      for (int s = 0; s < settings.spp; ++s) {
        caster.SamplePixelBlock(block_x, block_y, s, row_begin, row_end, lane_begin, lane_end,
                                samples);
        for (int row = row_begin; row < row_end; ++row) {
          for (int i = lane_begin; i < lane_end; ++i) {
            sums[row][i] += samples[row].weights[i] * samples[row].colors[i];
            weight_sums[row][i] += samples[row].weights[i];
          }
        }
      }
      for (int row = row_begin; row < row_end; ++row) {
        for (int i = lane_begin; i < lane_end; ++i) {
          // Filters with negative lobes normalise by the weights they drew (pbrt-v4's film), so
          // a flat region stays exactly flat; in the rare case those cancel out, by the unbiased
          // factor instead. Box, tent and Gaussian weights are all 1: the plain mean.
          // (A weight sum of exactly 1, one sample of weight 1, needs no division: 1 / 1 is 1.)
          const float weight_sum = weight_sums[row][i];
          const float normaliser = weight_sum == 1.0f  ? 1.0f
                                   : weight_sum > 0.0f ? 1.0f / weight_sum
                                                       : inverse_spp * signed_weight_scale;
          WritePixel(sums[row][i] * normaliser, pixel(row, i));
        }
      }
    }
  }
  return true;
}

// Splatting (FilterEstimator::kSplat): every sample of the tile and of the border around it is
// added into each tile pixel whose centre lies within the filter's radius, weighted by the
// filter, and a pixel is the weight-normalised sum (pbrt-v3's film). A pixel's sum receives its
// terms in one order, by the sample's row, packet, sample index and lane, which depends only on
// where the samples lie relative to it, so every tile that holds the pixel computes the same
// bits. The border (RayCaster::splat_border: b pixels) costs (T + 2b)^2 / T^2 the samples of a T x
// T tile. Returns false if cancelled.
bool SplatTile(const RayCaster& caster, const RenderSettings& settings, const TileRect& rect,
               const CancelToken* cancel, const TileOut& out) {
  const std::shared_ptr<const FilterProfile> profile = SharedFilterProfile(settings.filter);
  const float radius = float(profile->radius());
  const int border = caster.splat_border();
  const size_t width = size_t(rect.width());
  std::vector<double> sums(size_t(rect.pixel_count()) * 3, 0.0);
  std::vector<double> weight_sums(size_t(rect.pixel_count()), 0.0);
  std::vector<double> abs_weight_sums(size_t(rect.pixel_count()), 0.0);
  std::vector<double> column_weights(size_t(2 * border + 1));
  std::vector<double> row_weights(size_t(2 * border + 1));
  const int trace_x0 = rect.x0 - border;
  const int trace_x1 = rect.x1 + border;
  RayCaster::PacketSamples samples;
  for (int y = rect.y0 - border; y < rect.y1 + border; ++y) {
    if (Cancelled(cancel)) return false;
    const int first_row = std::max(rect.y0, y - border);
    const int last_row = std::min(rect.y1 - 1, y + border);
    for (int block_x = PacketStart(trace_x0); block_x < trace_x1; block_x += kPacket) {
      const int lane_begin = std::max(trace_x0, block_x) - block_x;
      const int lane_end = std::min(trace_x1, block_x + kPacket) - block_x;
      for (int s = 0; s < settings.spp; ++s) {
        caster.SamplePixelPacket(block_x, y, s, lane_begin, lane_end, samples);
        for (int i = lane_begin; i < lane_end; ++i) {
          const int x = block_x + i;
          const int first_column = std::max(rect.x0, x - border);
          const int last_column = std::min(rect.x1 - 1, x + border);
          // The filter is separable: one weight per row and one per column reached.
          const auto weigh = [&](int pixel, float at) {
            const float offset = float(pixel) + 0.5f - at;
            return std::abs(offset) < radius ? double(profile->Lookup(offset)) : 0.0;
          };
          for (int row = first_row; row <= last_row; ++row) {
            row_weights[size_t(row - first_row)] = weigh(row, samples.y[i]);
          }
          for (int column = first_column; column <= last_column; ++column) {
            column_weights[size_t(column - first_column)] = weigh(column, samples.x[i]);
          }
          const Rgb& color = samples.colors[i];
          for (int row = first_row; row <= last_row; ++row) {
            const double row_weight = row_weights[size_t(row - first_row)];
            if (row_weight == 0.0) continue;
            for (int column = first_column; column <= last_column; ++column) {
              const double w = row_weight * column_weights[size_t(column - first_column)];
              if (w == 0.0) continue;
              const size_t p = size_t(row - rect.y0) * width + size_t(column - rect.x0);
              sums[p * 3 + 0] += w * color.r;
              sums[p * 3 + 1] += w * color.g;
              sums[p * 3 + 2] += w * color.b;
              weight_sums[p] += w;
              abs_weight_sums[p] += std::abs(w);
            }
          }
        }
      }
    }
  }
  // Filters with negative lobes can gather weights that nearly cancel; dividing by their sum
  // would then amplify noise without bound, so the divisor is at least a quarter of the
  // weights' absolute sum (reached only under heavy cancellation, rare beyond a few samples).
  // Without negative lobes the two sums are equal: the weighted mean, and a flat region stays flat.
  for (size_t p = 0; p < weight_sums.size(); ++p) {
    const double divisor = std::max(weight_sums[p], 0.25 * abs_weight_sums[p]);
    const double normaliser = divisor > 0.0 ? 1.0 / divisor : 0.0;
    WritePixel(Rgb(float(sums[p * 3] * normaliser), float(sums[p * 3 + 1] * normaliser),
                   float(sums[p * 3 + 2] * normaliser)),
               out.pixel(int(p % width), int(p / width)));
  }
  return true;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const RenderScene>> BuildRenderScene(const SceneDesc& desc) {
  return RenderScene::Build(desc);
}

namespace {

absl::Status CheckTile(const RenderSettings& settings, const TileRect& rect) {
  if (absl::Status status = ValidateRenderSettings(settings); !status.ok()) return status;
  if (rect.empty() || rect.x0 < 0 || rect.y0 < 0 || rect.x1 > settings.width ||
      rect.y1 > settings.height) {
    return absl::InvalidArgumentError(absl::StrCat("tile [", rect.x0, ",", rect.x1, ")x[", rect.y0,
                                                   ",", rect.y1, ") is empty or outside the ",
                                                   settings.width, "x", settings.height, " image"));
  }
  return absl::OkStatus();
}

absl::Status RenderCheckedTile(const RenderScene& scene, const RenderSettings& settings,
                               const TileRect& rect, const CancelToken* cancel, const TileOut& out,
                               RenderStats* stats) {
  // Denormals are flushed on every thread that traces: Embree recommends it, and it removes
  // slow paths without changing any normal-range result.
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);

  RenderStats tile_stats;
  const RayCaster caster(scene, settings, &tile_stats);
  const bool splat = SplatsFilter(settings);
  const bool finished = splat ? SplatTile(caster, settings, rect, cancel, out)
                              : AverageOwnSamples(caster, settings, rect, cancel, out);
  if (stats != nullptr) *stats += tile_stats;
  if (!finished) return absl::CancelledError("render cancelled");
  return absl::OkStatus();
}

}  // namespace

absl::Status RenderTile(const RenderScene& scene, const RenderSettings& settings,
                        const TileRect& rect, const CancelToken* cancel, std::span<float> rgba_out,
                        RenderStats* stats) {
  if (absl::Status status = CheckTile(settings, rect); !status.ok()) return status;
  if (rgba_out.size() != size_t(rect.pixel_count()) * 4) {
    return absl::InvalidArgumentError(absl::StrCat("tile buffer holds ", rgba_out.size(),
                                                   " floats, needs ", rect.pixel_count() * 4));
  }
  return RenderCheckedTile(scene, settings, rect, cancel,
                           TileOut{rgba_out.data(), size_t(rect.width()) * 4}, stats);
}

absl::Status RenderTileInPlace(const RenderScene& scene, const RenderSettings& settings,
                               const TileRect& rect, const CancelToken* cancel, Image* image,
                               RenderStats* stats) {
  if (absl::Status status = CheckTile(settings, rect); !status.ok()) return status;
  if (image->width != settings.width || image->height != settings.height) {
    return absl::InvalidArgumentError(absl::StrCat("image is ", image->width, "x", image->height,
                                                   ", the settings say ", settings.width, "x",
                                                   settings.height));
  }
  return RenderCheckedTile(scene, settings, rect, cancel,
                           TileOut{image->pixel(rect.x0, rect.y0), size_t(image->width) * 4},
                           stats);
}

}  // namespace tilecast
