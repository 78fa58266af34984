// The coordinator's Prometheus metrics (docs/operations.md, "Metrics"): what one scrape reads in
// one critical section of the coordinator's lock, and the metric families made of it after the
// lock is released. The counters are the CoordinatorStats that ListWorkers reports, read in the
// same place, so the two never disagree.
#pragma once

#include <cstdint>
#include <map>
#include <vector>

#include "common/metrics/histogram.h"
#include "common/types/job_state.h"
#include "tilecast/v1/types.pb.h"

namespace prometheus {
struct MetricFamily;
}  // namespace prometheus

namespace tilecast::server {

struct CoordinatorMetricsSnapshot {
  v1::CoordinatorStats stats;
  std::map<int, int64_t> queued_tiles_by_priority;  // TileScheduler::QueuedTilesByPriority.
  std::map<JobState, int64_t> jobs_by_state;        // Every state, 0 included.
  int64_t workers_idle = 0;                         // Registered, not draining, no tile out.
  int64_t workers_busy = 0;                         // Not draining, at least one tile out.
  int64_t workers_draining = 0;  // Finishing their tiles before they leave; get no new ones.
  int64_t worker_threads = 0;    // Render threads the registered workers advertised.
  int64_t tiles_in_flight = 0;   // Leases held (a duplicated tile counts once per holder).
  int64_t memory_budget_bytes = 0;
  metrics::HistogramCounts tile_latency{metrics::LatencyBucketsSeconds()};
};

std::vector<prometheus::MetricFamily> CoordinatorMetricFamilies(
    const CoordinatorMetricsSnapshot& snapshot);

}  // namespace tilecast::server
