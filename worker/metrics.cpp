#include "worker/metrics.h"

#include "common/metrics/metrics.h"

namespace tilecast::worker {

std::vector<prometheus::MetricFamily> WorkerMetricFamilies(const WorkerMetricsSnapshot& s) {
  metrics::MetricFamilies f;
  f.Gauge("tilecast_worker_registered", "1 while the worker is attached to its coordinator",
          s.registered ? 1 : 0);
  f.Gauge("tilecast_worker_render_threads", "Render threads (--threads)", s.render_threads);
  f.Gauge("tilecast_worker_render_threads_busy", "Render threads rendering a tile",
          s.render_threads_busy);
  f.Gauge("tilecast_worker_tiles_queued",
          "Tiles assigned to the worker waiting for a render thread or their scene",
          s.tiles_queued);
  f.Counter("tilecast_worker_tiles_rendered_total",
            "Tiles rendered to completion (discarded duplicates included)",
            double(s.tiles_rendered));
  f.Counter("tilecast_worker_tiles_cancelled_total",
            "Tiles dropped because their job or the tile was cancelled", double(s.tiles_cancelled));
  f.Counter("tilecast_worker_rays_total", "Rays traced", double(s.rays));
  f.Histogram("tilecast_worker_tile_render_seconds",
              "Seconds a render thread took for one tile (tiles rendered to the end)",
              s.tile_render);
  f.Counter("tilecast_worker_scene_cache_hits_total",
            "Scene lookups of a job that found the scene in the memory cache",
            double(s.scene_cache_hits));
  f.Counter("tilecast_worker_scene_cache_misses_total",
            "Scene lookups of a job that loaded and built the scene (or failed to)",
            double(s.scene_cache_misses));
  f.Gauge("tilecast_worker_scene_cache_scenes", "Scenes in the memory cache", s.cached_scenes);
  f.Gauge("tilecast_worker_scene_cache_bytes",
          "Estimated memory of the cached scenes (geometry and BVH), bounded by --cache-mb",
          double(s.scene_cache_bytes));
  f.Counter("tilecast_worker_scene_cache_evictions_total",
            "Scenes evicted from the memory cache to stay within --cache-mb",
            double(s.scene_cache_evictions));
  f.Gauge("tilecast_worker_disk_cache_bytes",
          "Bytes of scene files in --cache-dir, bounded by --disk-cache-mb",
          double(s.disk_cache_bytes));
  f.Counter("tilecast_worker_disk_cache_evictions_total",
            "Scene files deleted from the disk cache to stay within its bound",
            double(s.disk_cache_evictions));
  f.Counter("tilecast_worker_files_fetched_total", "Scene files downloaded from the coordinator",
            double(s.files_fetched));
  f.Counter("tilecast_worker_bytes_received_total",
            "Payload bytes received: scene file data downloaded from the coordinator",
            double(s.bytes_received));
  f.Counter("tilecast_worker_bytes_sent_total",
            "Payload bytes sent: tile result pixels written to the coordinator",
            double(s.bytes_sent));
  return f.Take();
}

}  // namespace tilecast::worker
