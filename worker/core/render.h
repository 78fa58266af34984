// The renderer core's public entry points. No gRPC, no Protobuf, no file I/O: the local
// renderer, the workers and the benchmarks all render through RenderTile.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "worker/core/image.h"
#include "worker/core/scene_desc.h"

namespace tilecast {

class RenderScene;  // Defined in render_scene.h.

// Per-job settings. Every value is validated by ValidateRenderSettings.
struct RenderSettings {
  int width = 640;  // Image size in pixels.
  int height = 480;
  int spp = 4;            // Camera samples per pixel, stratified; 1 samples the pixel centre.
  int max_depth = 5;      // Maximum number of reflection/refraction bounces (0: primary rays only).
  int light_samples = 0;  // Area-light samples per shading point; 0 uses each light's own.
  uint32_t seed = 0;      // Mixed into every per-pixel random sequence.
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

// Builds the Embree scene (the shared BVH) for a scene description. The result is immutable and
// may be traced by any number of threads at once.
absl::StatusOr<std::shared_ptr<const RenderScene>> BuildRenderScene(const SceneDesc& desc);

// Renders the pixels of `rect` into `rgba_out` (rect.pixel_count() * 4 floats, row-major, linear
// RGBA, alpha 1). The result depends only on the scene, the settings and the pixel coordinates,
// never on the tile size or the calling thread. Returns CANCELLED if `cancel` fired (the buffer
// is then incomplete), INVALID_ARGUMENT for a rect outside the image or a wrong buffer size.
// Sets FTZ/DAZ on the calling thread.
absl::Status RenderTile(const RenderScene& scene, const RenderSettings& settings,
                        const TileRect& rect, const CancelToken* cancel, std::span<float> rgba_out,
                        RenderStats* stats);

// Local multi-threaded frame render: tiles of tile_size x tile_size handed out dynamically to
// `threads` threads (0: hardware concurrency). `on_tile_done(done, total)` is called from the
// render threads after each tile.
struct FrameOptions {
  int tile_size = 32;
  int threads = 0;
  std::function<void(int64_t done, int64_t total)> on_tile_done;
  const CancelToken* cancel = nullptr;
};
struct FrameResult {
  Image image;
  RenderStats stats;
  double seconds = 0.0;
};
absl::StatusOr<FrameResult> RenderFrame(const RenderScene& scene, const RenderSettings& settings,
                                        const FrameOptions& options);

}  // namespace tilecast
