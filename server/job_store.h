// The coordinator's durable job store: job specs and states, which tiles are finished and their
// pixels, and who uploaded which file. A coordinator killed at any moment and started again on
// the same --data-dir resumes every queued and running job from it, rendering again only the
// tiles that were not stored; finished jobs keep their records until retention removes them.
//
// Everything in memory (JobTable, the scheduler) is rebuilt from the store at start; the store
// is written at each state change, each batch of accepted tiles and each upload, before the
// change is acknowledged to anyone (a client's SubmitJob reply, a job's COMPLETED state).
//
// A JobStore is thread-safe. Writes are serialised; ReadTiles reads a snapshot of its own, so a
// large job's image being assembled does not hold up the tiles of the others being stored.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/types/image.h"
#include "common/types/render_settings.h"
#include "server/job_table.h"

namespace tilecast::server {

// One accepted tile result, as it is stored.
struct StoredTile {
  int32_t index = 0;
  TileRect rect;
  std::string_view worker_id;
  RenderStats rays;
  std::string_view pixels;  // As they came on the wire, in the job's tile precision.
};

// An unfinished or finished job as the store has it. For unfinished jobs, tiles_done, rays and
// worker_tiles of `record` are summed from the stored tiles.
struct RecoveredJob {
  JobRecord record;
  std::vector<int32_t> stored_tiles;  // Unfinished jobs only: indices already rendered.
};

class JobStore {
 public:
  virtual ~JobStore() = default;

  // Stores a new job and returns its number, larger than every number this store ever gave
  // (so never reused, also after a job was removed). ALREADY_EXISTS if the same owner already
  // has a job with this non-empty job.request_id.
  virtual absl::StatusOr<uint64_t> InsertJob(const JobRecord& job) = 0;
  // Writes the job's state, times, counts, error and image (everything but its tiles).
  virtual absl::Status UpdateJob(const JobRecord& job) = 0;
  // Stores a batch of tiles of one job in one transaction; a tile stored before is kept as it
  // was (a result is accepted once; a late copy changes nothing).
  virtual absl::Status PutTiles(uint64_t job, std::span<const StoredTile> tiles) = 0;
  // Calls `row` for every stored tile of the job in image row order (by y0, then x0), so the
  // image can be written band by band without holding it whole.
  using TileRowFunction =
      std::function<absl::Status(const TileRect& rect, std::string_view pixels)>;
  virtual absl::Status ReadTiles(uint64_t job, const TileRowFunction& row) = 0;
  // One page of the job's stored tiles by index, for a watcher that joins late: tiles with an
  // index above `after_index`, in index order, until `max_bytes` of pixels were passed (at
  // least one tile). Returns whether more tiles follow the last one passed.
  using TilePageFunction = std::function<void(int32_t index, const TileRect& rect,
                                              std::string_view worker_id, std::string_view pixels)>;
  virtual absl::StatusOr<bool> ReadTilePage(uint64_t job, int32_t after_index, int64_t max_bytes,
                                            const TilePageFunction& tile) = 0;
  // Drops a job's tiles (once its image is written, or it was cancelled or failed).
  virtual absl::Status DeleteTiles(uint64_t job) = 0;
  // Drops the job and its tiles (retention).
  virtual absl::Status DeleteJob(uint64_t job) = 0;
  // Every job, oldest first.
  virtual absl::StatusOr<std::vector<RecoveredJob>> LoadJobs() = 0;

  // Who uploaded which stored file (a file is visible to a user only if that user uploaded it).
  virtual absl::Status AddBlobUser(const std::string& digest, const std::string& user) = 0;
  virtual absl::StatusOr<std::vector<std::pair<std::string, std::string>>> LoadBlobUsers() = 0;

  // A number for a newly registered worker, never given before by this store (worker ids name
  // the renderer of each tile in job records, across restarts).
  virtual absl::StatusOr<uint64_t> NextWorkerNumber() = 0;

  // Gives free pages back to the file system after deletions; cheap when there is nothing.
  virtual absl::Status Compact() = 0;
};

// How far a committed write survives. kNormal: a killed coordinator loses nothing; a power loss
// or kernel crash may lose the last transactions before a checkpoint (SQLite WAL with
// synchronous=NORMAL). kFull: each commit waits for the disk (synchronous=FULL). kNone: nothing
// survives the process (rollback journal in memory, synchronous=OFF), for a store that nobody
// opens again: a coordinator's own temporary folder, removed at exit, where a write-ahead log
// only cost the render's cores a second copy of every tile (16 % of a 2-thread render's tile
// phase on the Whitted scene, bench/results/speed.md).
enum class StoreSync { kNone, kNormal, kFull };

// The embedded store: one SQLite database file (WAL mode but for kNone), created if missing.
// FAILED_PRECONDITION naming the file if it cannot be opened or is not a tilecast store.
absl::StatusOr<std::unique_ptr<JobStore>> OpenSqliteJobStore(const std::filesystem::path& file,
                                                             StoreSync sync = StoreSync::kNormal);

}  // namespace tilecast::server
