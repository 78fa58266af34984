// The one place job state lives: a table of plain-data JobRecords and the life cycle rules
// (docs/job-lifecycle.md). Everything a restartable coordinator would need to persist is in
// JobRecord; the scheduler and assemblers are derived state that can be rebuilt from it.
//
//   QUEUED --first tile assigned--> RUNNING --all tiles + image encoded--> COMPLETED
//   QUEUED|RUNNING --CancelJob--> CANCELLED      QUEUED|RUNNING --scene/render error--> FAILED
//
// Not thread-safe; the coordinator calls it under its lock.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "common/types/image.h"
#include "common/types/image_format.h"
#include "common/types/job_state.h"
#include "common/types/render_settings.h"
#include "common/types/tile_codec.h"

namespace tilecast::server {

// OK when `from -> to` is an edge of the life cycle, FAILED_PRECONDITION naming both otherwise.
absl::Status CheckTransition(JobState from, JobState to);

struct BundleFileRef {
  std::string path;    // Relative to the scene file's folder.
  std::string digest;  // SHA-256, lowercase hex.
  int64_t size_bytes = 0;
};

// What the client asked for, validated and resolved.
struct JobSpec {
  std::string bundle_digest;
  std::string scene_path;
  std::vector<BundleFileRef> files;
  RenderSettings settings;
  int tile_size = 32;
  // The tiles in dispatch order when they were cut by a previous job's costs (tile_plan.h);
  // empty: the grid of tile_size, centre-out (OrderTilesCenterOut). Tile numbers index it.
  std::vector<TileRect> tile_plan;
  int priority = 0;
  ImageFormat format = ImageFormat::kExr;
  TilePrecision tile_precision = TilePrecision::kFloat32;  // Of tile results and previews.
  std::string label;
};

struct JobRecord {
  uint64_t number = 0;
  std::string id;  // "job-" + 32 random lowercase hex digits (unguessable).
  JobSpec spec;
  std::string owner;       // The authenticated user that submitted it ("" with --no-auth).
  std::string request_id;  // The client's idempotency key (SubmitJobRequest.request_id) or "".
  JobState state = JobState::kQueued;
  std::string error;  // Set for FAILED.
  absl::Time create_time = absl::InfinitePast();
  absl::Time start_time = absl::InfinitePast();  // InfinitePast while QUEUED.
  absl::Time end_time = absl::InfinitePast();    // InfinitePast until terminal.
  int64_t tiles_total = 0;
  int64_t tiles_done = 0;
  RenderStats rays;
  std::map<std::string, int64_t> worker_tiles;  // Credited tiles per worker id.
  // Workers that reported the job failed (each is blocklisted for it), and the first report.
  int worker_failures = 0;
  std::string first_worker_failure;
  std::string image_path;  // Encoded image, once COMPLETED.
  int64_t image_size_bytes = 0;
};

class JobTable {
 public:
  // A new QUEUED record with a fresh id, not yet in the table and without a number (the job
  // store hands out numbers, so that none is reused after a restart).
  JobRecord NewRecord(JobSpec spec, int64_t tiles_total, absl::Time now) const;
  // Adds a record whose number is not in the table yet (a new job or one from the store).
  JobRecord& Insert(JobRecord record);
  // NewRecord + Insert with the next number after the largest in the table (tests).
  JobRecord& Create(JobSpec spec, int64_t tiles_total, absl::Time now);
  void Erase(uint64_t number);
  JobRecord* Find(std::string_view id);
  JobRecord* Find(uint64_t number);
  JobRecord* FindByRequest(std::string_view owner, std::string_view request_id);
  // Moves the job along the life cycle, stamping start/end times. FAILED_PRECONDITION (and no
  // change) for an edge that does not exist.
  absl::Status Transition(JobRecord& job, JobState to, absl::Time now, std::string error = {});
  int64_t CountUnfinished() const;  // QUEUED + RUNNING.
  // Jobs in each state, every state listed (0 when none), in one pass over the table.
  std::map<JobState, int64_t> CountByState() const;
  size_t size() const { return jobs_.size(); }
  // Jobs with a number below `below`, newest first, until `visit` returns false.
  void VisitNewestFirst(uint64_t below, const std::function<bool(const JobRecord&)>& visit) const;
  // Finished jobs (COMPLETED, FAILED, CANCELLED), oldest end first.
  std::vector<const JobRecord*> FinishedOldestFirst() const;

 private:
  std::map<uint64_t, std::unique_ptr<JobRecord>> jobs_;
  std::map<std::string, uint64_t, std::less<>> by_id_;
  std::map<std::pair<std::string, std::string>, uint64_t, std::less<>> by_request_;
};

}  // namespace tilecast::server
