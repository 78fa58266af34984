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

// Per-job settings. Every value is validated by ValidateRenderSettings.
struct RenderSettings {
  int width = 640;  // Image size in pixels.
  int height = 480;
  int spp = 4;            // Camera samples per pixel, stratified; 1 samples the pixel centre.
  int max_depth = 5;      // Maximum number of reflection/refraction bounces (0: primary rays only).
  int light_samples = 0;  // Area-light samples per shading point; 0 uses each light's own.
  uint32_t seed = 0;      // Mixed into every per-pixel random sequence.
  // How camera samples spread around a pixel and weigh in its value; the default one-pixel box
  // is a plain average. With spp 1 every filter samples the pixel centre.
  PixelFilter filter;
};

absl::Status ValidateRenderSettings(const RenderSettings& settings);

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
