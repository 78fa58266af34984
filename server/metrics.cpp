#include "server/metrics.h"

#include <string>
#include <utility>

#include "absl/strings/ascii.h"
#include "common/metrics/metrics.h"

namespace tilecast::server {

std::vector<prometheus::MetricFamily> CoordinatorMetricFamilies(
    const CoordinatorMetricsSnapshot& snapshot) {
  const v1::CoordinatorStats& s = snapshot.stats;
  metrics::MetricFamilies f;

  // Gauges: what is waiting and who could take it (the autoscaling signals).
  std::vector<std::pair<std::string, double>> queued;
  for (const auto& [priority, tiles] : snapshot.queued_tiles_by_priority) {
    queued.emplace_back(std::to_string(priority), double(tiles));
  }
  f.LabelledGauge("tilecast_queue_tiles",
                  "Tiles waiting for a worker, per job priority (only priorities with an "
                  "unfinished job have a series)",
                  "priority", queued);
  std::vector<std::pair<std::string, double>> jobs;
  for (const auto& [state, count] : snapshot.jobs_by_state) {
    jobs.emplace_back(absl::AsciiStrToLower(JobStateName(state)), double(count));
  }
  f.LabelledGauge("tilecast_jobs",
                  "Jobs the coordinator holds, per state (finished ones until "
                  "retention removes them)",
                  "state", jobs);
  f.LabelledGauge("tilecast_workers",
                  "Registered workers: idle (no tile out), busy (tiles out), draining", "state",
                  {{"idle", double(snapshot.workers_idle)},
                   {"busy", double(snapshot.workers_busy)},
                   {"draining", double(snapshot.workers_draining)}});
  f.Gauge("tilecast_worker_threads", "Render threads of the registered workers",
          double(snapshot.worker_threads));
  f.Gauge("tilecast_tiles_in_flight",
          "Tiles assigned to workers and not returned yet (a duplicate counts per holder)",
          double(snapshot.tiles_in_flight));
  f.Gauge("tilecast_memory_reserved_bytes",
          "Memory held for unfinished jobs, counted against --memory-budget-mb",
          double(s.memory_reserved_bytes()));
  f.Gauge("tilecast_memory_budget_bytes", "--memory-budget-mb, in bytes",
          double(snapshot.memory_budget_bytes));
  f.Gauge("tilecast_files_stored", "Scene files stored (uploads)", double(s.files_stored()));
  f.Gauge("tilecast_draining", "1 while the coordinator drains (refuses new jobs)",
          s.draining() ? 1 : 0);

  // Counters since the coordinator started: CoordinatorStats, field for field.
  f.Counter("tilecast_tiles_completed_total",
            "Tiles whose accepted result was stored and counted toward its job",
            double(s.tiles_completed()));
  f.Counter("tilecast_tiles_dispatched_total",
            "Tile assignments sent to workers, duplicates "
            "included",
            double(s.tiles_dispatched()));
  f.Counter("tilecast_tiles_duplicated_total",
            "Speculative duplicate assignments of straggling tiles to idle workers",
            double(s.duplicates_dispatched()));
  f.Counter("tilecast_duplicate_results_total",
            "Results discarded because another copy of the tile was accepted first",
            double(s.duplicate_results()));
  f.Counter("tilecast_tiles_requeued_total",
            "Tiles queued again because their worker was lost or their lease expired",
            double(s.tiles_requeued()));
  f.Counter("tilecast_tiles_returned_total", "Tiles draining workers handed back unrendered",
            double(s.tiles_returned()));
  f.Counter("tilecast_results_rejected_total",
            "Results and job failures refused from a worker without the lease",
            double(s.results_rejected()));
  f.Counter("tilecast_bad_tiles_total",
            "Unusable results from the lease holder (wrong rectangle or byte count)",
            double(s.bad_tiles()));
  f.Counter("tilecast_workers_lost_total",
            "Workers removed for a broken stream or a missed heartbeat", double(s.workers_lost()));
  f.Counter("tilecast_workers_blocklisted_total", "Times a worker was blocklisted for a job",
            double(s.workers_blocklisted()));
  f.Counter("tilecast_jobs_submitted_total", "Jobs accepted", double(s.jobs_submitted()));
  f.Counter("tilecast_jobs_refused_memory_total",
            "Submissions refused for the memory budget (--memory-budget-mb)",
            double(s.jobs_refused_memory()));
  f.Counter("tilecast_jobs_expired_total",
            "Finished jobs removed by retention (--retain-jobs, --retain-hours)",
            double(s.jobs_expired()));
  f.Counter("tilecast_files_uploaded_total", "Scene files received through UploadBlob",
            double(s.files_uploaded()));
  f.Counter("tilecast_files_served_total", "Scene files sent to workers through FetchBlob",
            double(s.files_served()));
  f.Counter("tilecast_bytes_received_total",
            "Payload bytes received: tile result pixels and UploadBlob data",
            double(s.bytes_received()));
  f.Counter("tilecast_bytes_sent_total",
            "Payload bytes sent: FetchBlob data to workers, FetchImage data to clients",
            double(s.bytes_sent()));

  f.Histogram("tilecast_tile_latency_seconds",
              "Seconds from a tile's assignment to its accepted result (of the worker whose "
              "result was accepted)",
              snapshot.tile_latency);
  return f.Take();
}

}  // namespace tilecast::server
