// Dynamic tile scheduling across jobs and workers: pure logic, no network, no clock of its own
// (every call takes `now`), so leases and heartbeats are tested without sleeping.
//
// - Workers pull: Assign() fills a worker's window of tiles in flight. The window adapts to the
//   worker's measured tile rate (threads + rate * window_target), so fast workers get more tiles
//   and trivial tiles do not starve on round trips. There is no static partition.
// - Jobs: strictly higher priority first; equal priorities share workers fairly (each tile goes
//   to the job with the fewest tiles in flight, then the oldest job).
// - Losses: RemoveWorker() and Expire() (missed heartbeat, lease deadline) put tiles back at the
//   front of their job's queue.
// - Tail: a worker with nothing in flight while no job has queued tiles gets duplicates of tiles
//   still out (newest assignment first, i.e. the ones most likely still waiting in a slow
//   worker's queue); the first result wins and the other holders are told to drop the tile.
// - Leases are the only way in: a result counts only from a worker holding a lease on that
//   (job, tile), for the rectangle assigned. A holder's unusable result fails that attempt (the
//   tile is queued again); after `bad_tile_limit` of them in one job the worker is blocklisted
//   for that job (as Flamenco does), and so is a worker that reports the job failed.
// Not thread-safe; the coordinator calls it under its lock.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <span>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/container/inlined_vector.h"
#include "absl/time/time.h"
#include "common/types/image.h"

namespace tilecast::server {

using JobNumber = uint64_t;
using WorkerNumber = uint64_t;

// Splits the image into tiles of tile_size (clipped at the edges) ordered centre-out: by distance
// of the tile centre to the image centre, ties in row-major order. The middle of the image, where
// the subject usually is, shows up first in previews.
// Tiles of tile_size in a width x height image (edge tiles clipped), in 64 bits: a tile_size
// near INT32_MAX must not overflow the rounding up.
inline int64_t TileCount(int width, int height, int tile_size) {
  return ((int64_t(width) + tile_size - 1) / tile_size) *
         ((int64_t(height) + tile_size - 1) / tile_size);
}
std::vector<TileRect> OrderTilesCenterOut(int width, int height, int tile_size);

// The tile size `--default-tile auto` (the default) gives a job that leaves tile_size at 0: the
// largest multiple of 8 that still cuts the image into at least 8 tiles per render thread, within
// [16, 64]. The load tests' cost model (bench/results/loadtest.md) found a tile's fixed cost
// (dispatch, round trip, encode, assembly: about 0.05 ms on 2 cores) worth only a few dozen
// pixels of rendering, so tiles should be as large as load balance allows; the end of a job
// waits for its last tiles, and 8 per thread keeps that tail within about 1/8 of a thread's
// share when cost is even. At 64 px that fixed cost is about 0.5 % of a mean tile's render at
// 4 spp (10.6-11.6 ms), so larger tiles buy nothing measurable, while one costly feature (the
// uneven scene's glass sphere fits one 80-px tile at 12x the mean cost) then bounds the job.
// `worker_threads` counts the registered workers' threads when the job is submitted; 0 (none yet)
// counts as 1, which gives 64 px for any frame of 32,768 pixels or more, so workers that register
// after the job change nothing there.
inline constexpr int kSmallestAutoTile = 16;
inline constexpr int kLargestAutoTile = 64;
int AutoTileSize(int width, int height, int64_t worker_threads);

struct TileRef {
  JobNumber job = 0;
  int32_t tile = 0;
  friend bool operator==(const TileRef&, const TileRef&) = default;
  template <typename H>
  friend H AbslHashValue(H h, const TileRef& t) {
    return H::combine(std::move(h), t.job, t.tile);
  }
};

class TileScheduler {
 public:
  struct Options {
    absl::Duration tile_lease = absl::Seconds(120);         // Result deadline per assignment.
    absl::Duration heartbeat_timeout = absl::Seconds(6);    // Silence that marks a worker lost.
    absl::Duration window_target = absl::Milliseconds(50);  // Work queued ahead per worker.
    int max_window = 512;    // Upper bound on any worker's tiles in flight.
    int max_copies = 2;      // Holders of one tile at once (1 disables duplicates).
    int bad_tile_limit = 3;  // Unusable results from one worker in one job before its blocklist.
  };
  struct Assignment {
    TileRef ref;
    TileRect rect;
    absl::Time deadline;
    bool duplicate = false;
  };
  // What a result for `ref` from a worker would be, before anything changes.
  enum class ResultCheck {
    kHeld,        // The worker holds the current lease and sent the assigned rectangle.
    kDone,        // The tile is already done (a duplicate's late copy).
    kNotHeld,     // No lease: never assigned to this worker, expired, or reassigned.
    kWrongRect,   // Held, but not the rectangle that was assigned.
    kUnknownJob,  // No such job (finished, cancelled, failed) or no such tile.
  };
  struct CompleteResult {
    enum Outcome { kAccepted, kDuplicate, kUnknownJob, kNotHeld } outcome = kUnknownJob;
    bool job_done = false;                    // This result was the job's last tile.
    std::vector<WorkerNumber> other_holders;  // Should drop the tile (kAccepted only).
    // When the accepted holder was assigned the tile (kAccepted only): its latency's start.
    absl::Time assigned = absl::InfinitePast();
  };
  struct ExpireResult {
    std::vector<WorkerNumber> lost_workers;  // Removed for a missed heartbeat.
    std::vector<std::pair<WorkerNumber, TileRef>> expired_leases;  // Past their deadline.
    int64_t requeued = 0;                                          // Tiles put back in a queue.
  };

  explicit TileScheduler(Options options) : options_(options) {}

  // `already_done`: tiles finished before (a job taken over from the store after a restart);
  // they are never dispatched.
  void AddJob(JobNumber job, int priority, std::vector<TileRect> tiles,
              std::span<const int32_t> already_done = {});
  // From the next assignment on; tiles already out stay where they are.
  void SetPriority(JobNumber job, int priority);
  // Drops a job (cancelled, failed). Returns the workers that held its tiles.
  std::vector<WorkerNumber> RemoveJob(JobNumber job);

  void AddWorker(WorkerNumber worker, int threads, int max_in_flight, absl::Time now);
  // Requeues the worker's tiles; returns how many.
  int64_t RemoveWorker(WorkerNumber worker);
  void SetDraining(WorkerNumber worker);            // No new tiles for it.
  void Touch(WorkerNumber worker, absl::Time now);  // Any message from the worker.

  // New tiles for the worker, up to its free window.
  std::vector<Assignment> Assign(WorkerNumber worker, absl::Time now);
  ResultCheck CheckResult(WorkerNumber worker, TileRef ref, const TileRect& rect) const;
  // Marks the tile done if the worker holds its lease (kNotHeld otherwise: nothing changes).
  // `render_time` and `held_time` (arrival at the worker to the end of the render), as the
  // worker measured them, size the worker's window to cover its round trip (see UpdateWindow);
  // zero when unknown.
  CompleteResult Complete(WorkerNumber worker, TileRef ref, absl::Time now,
                          absl::Duration render_time = absl::ZeroDuration(),
                          absl::Duration held_time = absl::ZeroDuration());
  // The holder of `ref` sent an unusable result: that attempt fails and the tile is queued
  // again. Returns true when this made the worker reach bad_tile_limit in the job, which
  // blocklists it there (see Blocklist). False, and nothing changes, if it did not hold the tile.
  bool BadTile(WorkerNumber worker, TileRef ref);
  // No more tiles of `job` for `worker`; the tiles of the job it holds are queued again.
  void Blocklist(WorkerNumber worker, JobNumber job);
  bool Blocklisted(WorkerNumber worker, JobNumber job) const;
  // Some registered worker that is not draining may still take tiles of the job.
  bool HasEligibleWorker(JobNumber job) const;
  // The worker gives a tile back unrendered; false if it did not hold that tile (already done,
  // cancelled or reassigned), in which case nothing changes.
  bool Return(WorkerNumber worker, TileRef ref);
  ExpireResult Expire(absl::Time now);

  bool HasWorker(WorkerNumber worker) const { return workers_.contains(worker); }
  int InFlight(WorkerNumber worker) const;
  int Window(WorkerNumber worker) const;
  int64_t TilesDone(JobNumber job) const;
  int64_t TilesInFlight(JobNumber job) const;  // Distinct tiles out.
  bool Started(JobNumber job) const;           // Any tile assigned yet.
  // Jobs that have not started, in the order they will get tiles.
  std::vector<JobNumber> QueuedJobs() const;
  bool AnyQueuedTiles() const;
  // Tiles waiting for a worker (neither done nor out), per job priority, for every priority
  // that has a job here: 0 when all its tiles are out, absent once its jobs are gone. One step
  // per job, not per tile: a metrics scrape reads it under the coordinator's lock.
  std::map<int, int64_t> QueuedTilesByPriority() const;
  int64_t duplicates_dispatched() const { return duplicates_dispatched_; }

 private:
  struct Outstanding {
    uint64_t last_assign_seq = 0;  // Larger: assigned more recently.
    absl::InlinedVector<WorkerNumber, 2> holders;
  };
  struct Job {
    int priority = 0;
    uint64_t seq = 0;
    std::vector<TileRect> tiles;
    std::vector<uint8_t> done;
    std::deque<int32_t> pending;  // Front: next to dispatch. May hold done tiles (skipped).
    std::vector<uint8_t> queued;  // Tile is in `pending`.
    absl::flat_hash_map<int32_t, Outstanding> outstanding;
    int64_t done_count = 0;
    bool started = false;
  };
  struct Lease {
    absl::Time assigned;
    absl::Time deadline;
  };
  struct Worker {
    int threads = 1;
    int max_in_flight = 1;
    int window = 1;
    bool draining = false;
    absl::Time last_seen;
    absl::flat_hash_map<TileRef, Lease> leases;
    absl::Time rate_start;
    int64_t rate_count = 0;
    double rate = 0.0;  // Tiles per second, smoothed.
    // From results that carry the worker's times: seconds per tile of one render thread, and
    // the time a tile spends outside the worker (assignment and result in transit, batching,
    // the coordinator's handling), both smoothed.
    double render_seconds = 0.0;
    double round_trip = 0.0;
    absl::flat_hash_map<JobNumber, int> bad_tiles;  // Unusable results sent, per job.
    absl::flat_hash_set<JobNumber> blocklist;       // Jobs it gets no more tiles of.
  };

  Job* PickJob(const Worker& w, JobNumber* number);
  bool PickDuplicate(WorkerNumber worker, const Worker& w, TileRef* ref);
  void Requeue(TileRef ref, WorkerNumber holder);  // Drops holder; requeues if none left.
  void UpdateRate(Worker& w, absl::Time now);
  void UpdateWindow(Worker& w, absl::Duration round_trip, absl::Duration render_time);
  void SetWindow(Worker& w, double ahead) const;

  Options options_;
  std::map<JobNumber, Job> jobs_;
  std::map<WorkerNumber, Worker> workers_;
  uint64_t next_seq_ = 0;
  uint64_t next_assign_seq_ = 1;
  int64_t duplicates_dispatched_ = 0;
};

}  // namespace tilecast::server
