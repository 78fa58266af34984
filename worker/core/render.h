// The renderer core's public entry points. No gRPC, no Protobuf, no file I/O: the local
// renderer, the workers and the benchmarks all render through RenderTile.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/types/image.h"
#include "common/types/render_settings.h"
#include "worker/core/scene_desc.h"

namespace tilecast {

class RenderScene;  // Defined in render_scene.h.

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

// The same, written in place into `image` (settings.width x settings.height): rect's pixels and
// no others. Threads may render disjoint rects of one image at once.
absl::Status RenderTileInPlace(const RenderScene& scene, const RenderSettings& settings,
                               const TileRect& rect, const CancelToken* cancel, Image* image,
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
struct FrameStats {
  RenderStats stats;
  double seconds = 0.0;  // Wall time of the call.
};
struct FrameResult : FrameStats {
  Image image;
};
absl::StatusOr<FrameResult> RenderFrame(const RenderScene& scene, const RenderSettings& settings,
                                        const FrameOptions& options);
// The same into `image` (settings.width x settings.height), every pixel overwritten: a frame
// buffer kept across frames, as an interactive viewer keeps one, pays for its memory once.
absl::StatusOr<FrameStats> RenderFrameInto(const RenderScene& scene, const RenderSettings& settings,
                                           const FrameOptions& options, Image* image);

}  // namespace tilecast
