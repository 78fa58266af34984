#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "worker/core/render.h"

namespace tilecast {

absl::StatusOr<FrameResult> RenderFrame(const RenderScene& scene, const RenderSettings& settings,
                                        const FrameOptions& options) {
  if (absl::Status status = ValidateRenderSettings(settings); !status.ok()) return status;
  const auto start = std::chrono::steady_clock::now();
  FrameResult result;
  result.image = Image(settings.width, settings.height);
  absl::StatusOr<FrameStats> rendered = RenderFrameInto(scene, settings, options, &result.image);
  if (!rendered.ok()) return rendered.status();
  result.stats = rendered->stats;
  // The image's allocation counts: it is part of this call.
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

absl::StatusOr<FrameStats> RenderFrameInto(const RenderScene& scene, const RenderSettings& settings,
                                           const FrameOptions& options, Image* image) {
  if (absl::Status status = ValidateRenderSettings(settings); !status.ok()) return status;
  if (options.tile_size < 1) {
    return absl::InvalidArgumentError("tile_size: must be >= 1");
  }
  if (options.threads < 0) return absl::InvalidArgumentError("threads: must be >= 0");
  // An image of another size is refused by RenderTileInPlace, tile by tile.
  const auto start = std::chrono::steady_clock::now();
  const std::vector<TileRect> tiles =
      SplitIntoTiles(settings.width, settings.height, options.tile_size, options.tile_size);
  const int thread_count =
      std::max(1, std::min<int>(options.threads > 0 ? options.threads
                                                    : int(std::thread::hardware_concurrency()),
                                int(tiles.size())));

  FrameStats result;
  std::atomic<size_t> next_tile{0};
  std::atomic<int64_t> tiles_done{0};
  std::mutex mutex;  // Guards result.stats and first_error.
  absl::Status first_error;
  CancelToken stop_on_error;

  const auto worker = [&] {
    RenderStats stats;
    while (true) {
      const size_t index = next_tile.fetch_add(1);
      if (index >= tiles.size() || stop_on_error.cancelled()) break;
      const TileRect& rect = tiles[index];
      const CancelToken* cancel = options.cancel ? options.cancel : &stop_on_error;
      // Tiles are disjoint, so threads write into the image without a lock.
      absl::Status status = RenderTileInPlace(scene, settings, rect, cancel, image, &stats);
      if (status.ok() && stop_on_error.cancelled()) break;
      if (!status.ok()) {
        std::lock_guard lock(mutex);
        if (first_error.ok()) first_error = status;
        stop_on_error.Cancel();
        break;
      }
      const int64_t done = tiles_done.fetch_add(1) + 1;
      if (options.on_tile_done) options.on_tile_done(done, int64_t(tiles.size()));
    }
    std::lock_guard lock(mutex);
    result.stats += stats;
  };
  std::vector<std::thread> threads;
  for (int i = 1; i < thread_count; ++i) threads.emplace_back(worker);
  worker();
  for (std::thread& t : threads) t.join();
  if (!first_error.ok()) return first_error;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace tilecast
