// Per-job render settings, ray statistics and cancellation: plain values shared by the renderer
// core, the coordinator, the worker service and the CLI. No Embree, no gRPC.
#pragma once

#include <atomic>
#include <cstdint>

#include "absl/status/status.h"
#include "common/types/pixel_filter.h"

namespace tilecast {

// Limits of RenderSettings, enforced by ValidateRenderSettings; the CLI and the docs quote them.
inline constexpr int kMaxImageSide = 65536;
inline constexpr int kMaxSpp = 65536;
inline constexpr int kMaxDepth = 64;
inline constexpr int kMaxLightSamples = 4096;

// How camera samples become pixels under a filter other than the one-pixel box.
enum class FilterEstimator {
  // Each sample is added into every pixel whose filter reaches it, weighted by the filter, and a
  // pixel is the weight-normalised sum. A tile also traces the samples of the border its own
  // pixels' filters reach (TracedBorder pixels wide), so tiles stay independent and the image is
  // the same bits at any tile size. What jobs use, for filters wider than a pixel (radius above
  // 1/2): a narrower one cannot share samples between pixels, and may reach none of a pixel's
  // samples, so its pixels are importance sampled.
  kSplat,
  // Filter importance sampling (pbrt-v4): each sample's offset is drawn from the filter and it
  // counts only for its own pixel, with weight +1 or -1. No border, but noisier at equal
  // samples, much so for Mitchell and Lanczos (bench/results/filter_splatting.md). Kept for
  // that comparison; jobs cannot select it.
  kImportanceSampling,
};

// Per-job settings. Every value is validated by ValidateRenderSettings.
struct RenderSettings {
  int width = 640;  // Image size in pixels.
  int height = 480;
  int spp = 4;            // Camera samples per pixel, stratified; 1 samples the pixel centre.
  int max_depth = 5;      // Maximum number of reflection/refraction bounces (0: primary rays only).
  int light_samples = 0;  // Area-light samples per shading point; 0 uses each light's own.
  // Adaptive tree depth: a reflection or refraction ray whose weight in its pixel (the product of
  // the reflection and transmission factors along its path) is below this in every channel is
  // not traced (POV-Ray's adc_bailout, 1/255 there). 0 traces every ray to max_depth. In [0, 1].
  float min_ray_weight = 0.0f;
  uint32_t seed = 0;  // Mixed into every per-pixel random sequence.
  // How camera samples weigh in the pixels around them; the default one-pixel box is the plain
  // average of a pixel's own samples. With spp 1 each pixel's one sample is at its centre (a
  // wider filter then blends those of its neighbours).
  PixelFilter filter;
  FilterEstimator filter_estimator = FilterEstimator::kSplat;
};

absl::Status ValidateRenderSettings(const RenderSettings& settings);

// True when the render splats its filter's samples (FilterEstimator::kSplat).
bool SplatsFilter(const RenderSettings& settings);

// How many pixels of border a tile of this render traces around itself: SplatBorder(filter) when
// splatting, 0 otherwise; less at 1 spp, where each sample sits on its pixel's centre and a
// neighbour k pixels away counts only if the filter is non-zero at k (the tent of radius 1 and
// Lanczos, zero at every integer offset, need none: their 1-spp image is the box's).
int TracedBorder(const RenderSettings& settings);

// Ray counts of one render. Adding them up over tiles gives the frame's counts.
struct RenderStats {
  uint64_t primary_rays = 0;
  uint64_t shadow_rays = 0;
  uint64_t secondary_rays = 0;  // Reflection and refraction rays.
  // Camera samples whose radiance was NaN or above 1e30 (float overflow from extreme light
  // intensities) and was clamped so that every pixel stays finite. Normally 0.
  uint64_t clamped_samples = 0;

  uint64_t total_rays() const { return primary_rays + shadow_rays + secondary_rays; }
  RenderStats& operator+=(const RenderStats& other) {
    primary_rays += other.primary_rays;
    shadow_rays += other.shadow_rays;
    secondary_rays += other.secondary_rays;
    clamped_samples += other.clamped_samples;
    return *this;
  }
};

// Set by another thread to stop a render; RenderTile polls it between rows.
class CancelToken {
 public:
  void Cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> cancelled_{false};
};

}  // namespace tilecast
