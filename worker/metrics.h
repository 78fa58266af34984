// The worker's Prometheus metrics (docs/operations.md, "Metrics"): what one scrape reads (the
// session's counters under the worker's lock, the caches' and the pump's own counters), and the
// metric families made of it. The tile counters are the ones the heartbeat reports.
#pragma once

#include <cstdint>
#include <vector>

#include "common/metrics/histogram.h"

namespace prometheus {
struct MetricFamily;
}  // namespace prometheus

namespace tilecast::worker {

struct WorkerMetricsSnapshot {
  bool registered = false;  // Attached to the coordinator right now.
  int render_threads = 0;
  int render_threads_busy = 0;  // Tiles in the render pool (the session hands it one per thread).
  int tiles_queued = 0;         // Assigned, waiting for a render thread or their scene.
  int64_t tiles_rendered = 0;
  int64_t tiles_cancelled = 0;
  uint64_t rays = 0;
  int64_t scene_cache_hits = 0;    // Scene lookups of a job served by the cache.
  int64_t scene_cache_misses = 0;  // Lookups that loaded and built the scene (or failed to).
  int32_t cached_scenes = 0;
  int64_t scene_cache_bytes = 0;
  int64_t scene_cache_evictions = 0;
  int64_t disk_cache_bytes = 0;
  int64_t disk_cache_evictions = 0;
  int64_t files_fetched = 0;
  int64_t bytes_received = 0;  // Bundle file bytes downloaded (FetchBlob).
  int64_t bytes_sent = 0;      // Tile result pixel bytes written on the Attach stream.
  metrics::HistogramCounts tile_render{metrics::LatencyBucketsSeconds()};
};

std::vector<prometheus::MetricFamily> WorkerMetricFamilies(const WorkerMetricsSnapshot& snapshot);

}  // namespace tilecast::worker
