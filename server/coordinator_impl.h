// Internal to the coordinator: the state behind Coordinator and the gRPC reactors that drive it.
// Locking: Impl::mu_ guards all job/scheduler/worker state and is held only for bookkeeping.
// Reactors have their own small mutex for their write queue and the job store has its own; the
// order is always mu_ before those, and no gRPC Start*/Finish call, tile store, image assembly
// or preview copy happens while mu_ is held (sends are collected and flushed after unlocking;
// tiles are stored between two short critical sections). Under mu_ the store only takes small
// writes: a new job, a state change, an upload's owner.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "common/metrics/histogram.h"
#include "common/rpc/channel.h"
#include "common/sync/sync.h"
#include "server/auth.h"
#include "server/coordinator.h"
#include "server/job_store.h"
#include "server/job_table.h"
#include "server/metrics.h"
#include "server/tile_plan.h"
#include "server/tile_scheduler.h"
#include "server/tile_trace.h"
#include "server/web/web_server.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "tilecast/v1/worker_service.grpc.pb.h"

namespace tilecast::metrics {
class MetricsEndpoint;
}  // namespace tilecast::metrics

namespace tilecast::server {

// One worker's Attach stream. Owned by shared_ptr: the reactor holds its own reference from
// Attach until OnDone (gRPC's lifetime of the call); the coordinator's worker table and any sends
// being flushed hold theirs. Once the call is finished, Send and Close do nothing, so a late
// holder never touches a finished call.
class WorkerConn final : public grpc::ServerBidiReactor<v1::AttachRequest, v1::AttachResponse>,
                         public std::enable_shared_from_this<WorkerConn> {
 public:
  // Creates the reactor and starts reading; the returned pointer is handed to gRPC.
  static WorkerConn* Start(Coordinator::Impl* impl, grpc::CallbackServerContext* context);
  void Send(v1::AttachResponse message) ABSL_LOCKS_EXCLUDED(mu_);
  void Close(const grpc::Status& status) ABSL_LOCKS_EXCLUDED(mu_);
  const std::string& peer() const { return peer_; }

 private:
  WorkerConn(Coordinator::Impl* impl, grpc::CallbackServerContext* context);
  void OnReadDone(bool ok) override ABSL_LOCKS_EXCLUDED(mu_);
  void OnWriteDone(bool ok) override ABSL_LOCKS_EXCLUDED(mu_);
  void OnCancel() override ABSL_LOCKS_EXCLUDED(mu_);
  void OnDone() override;
  // Takes the next message off the outbox and starts writing it; releases mu_ before StartWrite.
  void StartNextWriteAndUnlock() ABSL_UNLOCK_FUNCTION(mu_);

  Coordinator::Impl* const impl_;
  const std::string peer_;
  std::shared_ptr<WorkerConn> self_;  // The reactor's own reference; dropped in OnDone.
  v1::AttachRequest in_;              // Only the read path (one OnReadDone at a time) uses it.
  Mutex mu_;
  std::deque<v1::AttachResponse> outbox_ ABSL_GUARDED_BY(mu_);
  v1::AttachResponse out_ ABSL_GUARDED_BY(mu_);
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool finish_pending_ ABSL_GUARDED_BY(mu_) = false;
  grpc::Status finish_status_ ABSL_GUARDED_BY(mu_);
};

// One WatchJob stream; owned like WorkerConn (its own reference until OnDone, plus the
// coordinator's watcher table and whoever is offering it a snapshot or a tile).
class Watcher final : public grpc::ServerWriteReactor<v1::WatchJobResponse>,
                      public std::enable_shared_from_this<Watcher> {
 public:
  // `replay`: with include_tiles, the job's stored tiles go out first, a page per message.
  static std::shared_ptr<Watcher> Create(Coordinator::Impl* impl, JobNumber job, bool include_tiles,
                                         bool replay, absl::Duration interval);
  // Writes the snapshot unless a write is in flight, and then returns false: the caller offers
  // again at its next tick. While a replay is pending, each snapshot carries its next page (read
  // from the store on the caller's thread, the ticker); a job that ended ends the replay, as its
  // tiles are being dropped.
  bool Offer(const v1::JobStatus& status, bool terminal) ABSL_LOCKS_EXCLUDED(mu_);
  // Queues a copy of a finished tile for the next snapshot (called outside Impl::mu_, except for
  // the rare tile accepted before a replaying watcher registered and stored after its replay
  // read the store: see CountStoredLocked).
  void AddTile(const TileRect& rect, const std::string& rgba, const std::string& worker_id,
               int64_t render_micros) ABSL_LOCKS_EXCLUDED(mu_);
  void Fail(const grpc::Status& status) ABSL_LOCKS_EXCLUDED(mu_);

  const JobNumber job;
  const bool include_tiles;
  const bool replay;
  const absl::Duration interval;

 private:
  Watcher(Coordinator::Impl* impl, JobNumber job, bool include_tiles, bool replay,
          absl::Duration interval);
  void OnWriteDone(bool ok) override ABSL_LOCKS_EXCLUDED(mu_);
  void OnCancel() override ABSL_LOCKS_EXCLUDED(mu_);
  void OnDone() override;
  bool ReplayPending() ABSL_LOCKS_EXCLUDED(mu_);

  Coordinator::Impl* const impl_;
  std::shared_ptr<Watcher> self_;  // The reactor's own reference; dropped in OnDone.
  Mutex mu_;
  v1::WatchJobResponse out_ ABSL_GUARDED_BY(mu_);
  std::vector<v1::TilePixels> preview_ ABSL_GUARDED_BY(mu_);
  size_t preview_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool terminal_sent_ ABSL_GUARDED_BY(mu_) = false;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;  // OnCancel ran.
  bool replay_pending_ ABSL_GUARDED_BY(mu_) = false;
  int32_t replay_after_ ABSL_GUARDED_BY(mu_) = -1;  // Last tile index replayed.
};

class RenderServiceImpl final : public v1::RenderService::CallbackService {
 public:
  explicit RenderServiceImpl(Coordinator::Impl* impl) : impl_(impl) {}
  grpc::ServerUnaryReactor* FindMissingBlobs(grpc::CallbackServerContext* context,
                                             const v1::FindMissingBlobsRequest* request,
                                             v1::FindMissingBlobsResponse* response) override;
  grpc::ServerReadReactor<v1::UploadBlobRequest>* UploadBlob(
      grpc::CallbackServerContext* context, v1::UploadBlobResponse* response) override;
  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* context,
                                      const v1::SubmitJobRequest* request,
                                      v1::SubmitJobResponse* response) override;
  grpc::ServerWriteReactor<v1::WatchJobResponse>* WatchJob(
      grpc::CallbackServerContext* context, const v1::WatchJobRequest* request) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* context,
                                   const v1::GetJobRequest* request,
                                   v1::GetJobResponse* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* context,
                                     const v1::ListJobsRequest* request,
                                     v1::ListJobsResponse* response) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* context,
                                      const v1::CancelJobRequest* request,
                                      v1::CancelJobResponse* response) override;
  grpc::ServerUnaryReactor* SetJobPriority(grpc::CallbackServerContext* context,
                                           const v1::SetJobPriorityRequest* request,
                                           v1::SetJobPriorityResponse* response) override;
  grpc::ServerWriteReactor<v1::FetchImageResponse>* FetchImage(
      grpc::CallbackServerContext* context, const v1::FetchImageRequest* request) override;
  grpc::ServerUnaryReactor* ListWorkers(grpc::CallbackServerContext* context,
                                        const v1::ListWorkersRequest* request,
                                        v1::ListWorkersResponse* response) override;

 private:
  Coordinator::Impl* impl_;
};

class WorkerServiceImpl final : public v1::WorkerService::CallbackService {
 public:
  explicit WorkerServiceImpl(Coordinator::Impl* impl) : impl_(impl) {}
  grpc::ServerBidiReactor<v1::AttachRequest, v1::AttachResponse>* Attach(
      grpc::CallbackServerContext* context) override;
  grpc::ServerWriteReactor<v1::FetchBlobResponse>* FetchBlob(
      grpc::CallbackServerContext* context, const v1::FetchBlobRequest* request) override;

 private:
  Coordinator::Impl* impl_;
};

class Coordinator::Impl {
 public:
  explicit Impl(CoordinatorOptions options);
  ~Impl();
  absl::Status Start();
  void Shutdown() ABSL_LOCKS_EXCLUDED(mu_);
  void StartDrain() ABSL_LOCKS_EXCLUDED(mu_);
  bool WaitIdle(absl::Duration timeout) ABSL_LOCKS_EXCLUDED(mu_);
  int port() const { return port_; }
  int worker_port() const { return worker_server_ != nullptr ? worker_port_ : port_; }
  int metrics_port() const;
  int web_port() const;
  // Who is calling; the first thing every RPC handler asks.
  absl::StatusOr<Principal> Authenticate(const grpc::CallbackServerContext& context,
                                         Api api) const {
    return auth_->Authenticate(context, api);
  }
  std::shared_ptr<grpc::Channel> InProcessChannel() {
    return server_->InProcessChannel(rpc::ChannelArgumentsFor({}));
  }

  // Client-facing operations, each returning the status the RPC finishes with.
  // `caller` (server/auth.h) sees only its own jobs (all of them if admin or viewer) and its
  // own blobs: anything else answers as if it did not exist. A viewer changes nothing.
  absl::Status FindMissingBlobs(const Principal& caller, const v1::FindMissingBlobsRequest& request,
                                v1::FindMissingBlobsResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status SubmitJob(const Principal& caller, const v1::SubmitJobRequest& request,
                         v1::SubmitJobResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status GetJob(const Principal& caller, const v1::GetJobRequest& request,
                      v1::GetJobResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status ListJobs(const Principal& caller, const v1::ListJobsRequest& request,
                        v1::ListJobsResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status CancelJob(const Principal& caller, const v1::CancelJobRequest& request,
                         v1::CancelJobResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status SetJobPriority(const Principal& caller, const v1::SetJobPriorityRequest& request,
                              v1::SetJobPriorityResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status ListWorkers(v1::ListWorkersResponse* response) ABSL_LOCKS_EXCLUDED(mu_);
  // Validates and resolves the image of a COMPLETED job.
  absl::StatusOr<std::filesystem::path> ImagePath(const Principal& caller,
                                                  const std::string& job_id,
                                                  v1::ImageFormat* format) ABSL_LOCKS_EXCLUDED(mu_);
  // A stored file, for the worker on connection `peer` only while it holds a job that uses it.
  absl::StatusOr<std::filesystem::path> BlobPath(const std::string& digest, const std::string& peer)
      ABSL_LOCKS_EXCLUDED(mu_);
  // Upload bookkeeping. `hash` is the SHA-256 of what was received, computed chunk by chunk
  // as the upload arrived, so committing never re-reads the file.
  absl::Status CheckUpload(const std::string& digest, int64_t size_bytes);
  std::filesystem::path NewUploadPath();
  absl::Status CommitUpload(const Principal& caller, const std::filesystem::path& temp,
                            const std::string& digest, const std::string& hash, int64_t size_bytes,
                            bool* stored) ABSL_LOCKS_EXCLUDED(mu_);
  void CountFileServed() ABSL_LOCKS_EXCLUDED(mu_);
  // Payload bytes (CoordinatorStats.bytes_received / bytes_sent), counted by the streams as
  // they go; atomics, so no stream chunk waits for mu_.
  void CountBytesReceived(int64_t bytes) {
    bytes_received_.fetch_add(bytes, std::memory_order_relaxed);
  }
  void CountBytesSent(int64_t bytes) { bytes_sent_.fetch_add(bytes, std::memory_order_relaxed); }
  // What one metrics scrape reads, in one short critical section (server/metrics.h).
  CoordinatorMetricsSnapshot MetricsSnapshot() ABSL_LOCKS_EXCLUDED(mu_);

  // Watchers.
  absl::Status AddWatcher(std::shared_ptr<Watcher> watcher) ABSL_LOCKS_EXCLUDED(mu_);
  void RemoveWatcher(const Watcher* watcher) ABSL_LOCKS_EXCLUDED(mu_);
  bool HasJob(const Principal& caller, const std::string& job_id, JobNumber* number)
      ABSL_LOCKS_EXCLUDED(mu_);
  // A replaying watcher's next page of stored tiles (JobStore::ReadTilePage).
  absl::StatusOr<bool> ReadTilePage(JobNumber job, int32_t after_index, int64_t max_bytes,
                                    const JobStore::TilePageFunction& tile) {
    return store_->ReadTilePage(job, after_index, max_bytes, tile);
  }

  // Worker stream events (from the conn's reactor callbacks).
  void OnWorkerMessage(WorkerConn* conn, v1::AttachRequest& message) ABSL_LOCKS_EXCLUDED(mu_);
  void OnWorkerGone(const WorkerConn* conn, const char* reason, bool stream_done)
      ABSL_LOCKS_EXCLUDED(mu_);

  bool draining() const { return draining_.load(); }

 private:
  // What the coordinator knows about one registered worker.
  struct WorkerRecord {
    std::shared_ptr<WorkerConn> conn;
    std::string id;
    std::string name;
    int threads = 0;
    bool draining = false;
    std::set<JobNumber> known_jobs;
    int64_t tiles_credited = 0;
    v1::WorkerCounters counters;
    std::vector<std::string> cached_bundles;  // From the latest heartbeat.
    absl::Time connect_time;
    absl::Time last_seen;
  };
  struct WatcherEntry {
    std::shared_ptr<Watcher> watcher;
    absl::Time last_sent = absl::InfinitePast();
  };
  // Messages and closes collected under mu_, made after it is released.
  struct Sends {
    std::vector<std::pair<std::shared_ptr<WorkerConn>, v1::AttachResponse>> messages;
    std::vector<std::pair<std::shared_ptr<WorkerConn>, grpc::Status>> closes;
    void Flush();
  };
  // A tile the scheduler accepted, on its way into the job store. Collected under mu_, stored
  // (and copied to the job's preview watchers) without it, then counted under mu_.
  struct AcceptedTile {
    JobNumber job = 0;
    int32_t index = 0;
    WorkerNumber worker = 0;
    std::string worker_id;
    TileRect rect;
    std::string rgba;
    RenderStats rays;
    absl::Duration latency;  // From the accepted holder's assignment to its result.
    absl::Time assigned;     // That assignment.
    int64_t render_micros = 0;
    std::vector<std::shared_ptr<Watcher>> preview_watchers;
    absl::Status stored;
  };
  // Store work for the finisher thread, off every RPC's path.
  struct Purge {
    JobNumber job = 0;
    bool whole_job = false;  // Retention: the record and image too, not only the tiles.
    std::string image_path;
  };

  void RegisterLocked(WorkerConn* conn, const v1::RegisterWorker& reg, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void AcceptResultsLocked(WorkerRecord& worker, WorkerNumber number, v1::TileResults& results,
                           std::vector<AcceptedTile>* accepted, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void BadTileLocked(WorkerRecord& worker, WorkerNumber number, JobRecord& job, int32_t tile,
                     const std::string& problem, Sends* sends) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void WorkerFailedJobLocked(WorkerRecord& worker, WorkerNumber number,
                             const v1::JobFailure& failure, absl::Time now, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StoreTiles(std::vector<AcceptedTile>& accepted);
  void CountStoredLocked(std::vector<AcceptedTile>& accepted, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Writes the job's record to the store; a failure is logged (the job goes on in memory, and
  // after a restart resumes from the last record that was written).
  void PersistLocked(const JobRecord& job) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Memory the coordinator holds for an unfinished job (docs/operations.md, memory budget).
  int64_t JobMemoryBytes(const JobSpec& spec, int64_t tiles) const;
  // The job's tiles in dispatch order: its plan, or the grid of its tile size.
  static std::vector<TileRect> JobTiles(const JobSpec& spec);
  // Why a stored job's tiles cannot be resumed (a record this coordinator did not write), or "".
  static std::string TilesDamage(const JobRecord& job);
  // For an `auto` job of a scene rendered before (--tile-costs): the tiles cut by the last
  // render's costs, in spec->tile_plan; nothing when there are none. Returns the grid tiles
  // that were cut.
  int64_t PlanTilesLocked(JobSpec* spec, int64_t threads) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Adds an accepted tile's render time to its job's cost grid; the last one seals the grid
  // into tile_costs_.
  void RecordTileCostLocked(const JobRecord& job, const TileRect& rect, int64_t render_micros)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Takes over the store's jobs at start: unfinished ones are scheduled again without their
  // stored tiles.
  absl::Status RecoverLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Retention: removes finished jobs past --retain-jobs or --retain-hours.
  void ExpireJobsLocked(absl::Time now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The finisher's work for one job: stored tiles -> image file, band by band.
  absl::Status AssembleImage(JobNumber job, const JobSpec& spec, const std::filesystem::path& path);
  void RunPurge(const Purge& purge);
  void AssignLocked(WorkerNumber number, WorkerRecord& worker, absl::Time now, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void PumpLocked(absl::Time now, Sends* sends) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EndJobLocked(JobRecord& job, JobState to, std::string error, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void RemoveWorkerLocked(WorkerNumber number, bool lost, const char* reason)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void SendLocked(const WorkerRecord& worker, v1::AttachResponse message, Sends* sends)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void FillStatusLocked(const JobRecord& job, v1::JobStatus* status)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The coordinator's counters as ListWorkers reports them (and the metrics derive from).
  v1::CoordinatorStats StatsLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The job if `caller` may see it (its owner, or an admin); nullptr otherwise, so another
  // user's job is indistinguishable from one that does not exist.
  JobRecord* FindVisibleLocked(const Principal& caller, std::string_view job_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The job if `caller` may change it (`doing`, e.g. "cancel"): NOT_FOUND as above, and
  // PERMISSION_DENIED for a viewer, who sees every job and changes none.
  absl::StatusOr<JobRecord*> FindChangeableLocked(const Principal& caller, std::string_view job_id,
                                                  std::string_view doing)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Whether `caller` uploaded the stored blob (or, with --no-auth, whether it is stored).
  bool BlobVisibleLocked(const Principal& caller, const std::string& digest)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void TickerLoop() ABSL_LOCKS_EXCLUDED(mu_);
  void FinisherLoop() ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status ValidateSubmit(const v1::SubmitJobRequest& request, JobSpec* spec);

  CoordinatorOptions options_;
  bool own_data_dir_ = false;
  std::unique_ptr<Authenticator> auth_;
  std::unique_ptr<grpc::Server> server_;         // RenderService (+ WorkerService if shared).
  std::unique_ptr<grpc::Server> worker_server_;  // WorkerService alone, with --worker-listen.
  int worker_port_ = 0;
  std::unique_ptr<RenderServiceImpl> render_service_;
  std::unique_ptr<WorkerServiceImpl> worker_service_;
  int port_ = 0;
  std::atomic<bool> draining_{false};
  std::atomic<uint64_t> upload_seq_{0};
  std::atomic<int64_t> bytes_received_{0};
  std::atomic<int64_t> bytes_sent_{0};
  // Started last in Start and stopped first in Shutdown, each time without mu_ (a scrape takes
  // it, and stopping waits for a scrape in progress).
  std::unique_ptr<metrics::MetricsEndpoint> metrics_;
  std::unique_ptr<TileTrace> tile_trace_;  // --tile-trace; null without it.
  std::unique_ptr<web::WebServer> web_;    // --web-listen; null without it.

  Mutex mu_;
  CondVar cv_;  // Signals job state changes, new finisher work, shutdown.
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  JobTable jobs_ ABSL_GUARDED_BY(mu_);
  TileScheduler scheduler_ ABSL_GUARDED_BY(mu_);
  std::map<WorkerNumber, WorkerRecord> workers_ ABSL_GUARDED_BY(mu_);
  // Every conn that registered, until its stream is done; a number missing from workers_ was
  // removed (lost or closed) and its stragglers are ignored.
  std::map<const WorkerConn*, WorkerNumber> registered_ ABSL_GUARDED_BY(mu_);
  std::multimap<JobNumber, WatcherEntry> watchers_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, int64_t> blobs_ ABSL_GUARDED_BY(mu_);  // Digest -> stored bytes.
  // Who uploaded each blob: a blob exists for a user only if that user uploaded it.
  std::map<std::string, std::set<std::string>> blob_users_ ABSL_GUARDED_BY(mu_);
  std::deque<JobNumber> to_finish_ ABSL_GUARDED_BY(mu_);
  std::deque<Purge> to_purge_ ABSL_GUARDED_BY(mu_);
  // --tile-costs: each running job's measured costs so far (jobs submitted here, not
  // recovered ones, whose earlier tiles' times are gone), and the last completed job's per scene.
  absl::flat_hash_map<JobNumber, TileCostGrid> cost_recorders_ ABSL_GUARDED_BY(mu_);
  TileCostCache tile_costs_ ABSL_GUARDED_BY(mu_);
  // Sum of JobMemoryBytes over unfinished jobs, against options_.memory_budget_bytes.
  int64_t memory_reserved_ ABSL_GUARDED_BY(mu_) = 0;
  absl::Time next_retention_check_ ABSL_GUARDED_BY(mu_) = absl::InfinitePast();
  // Thread-safe on its own; set in Start before any other thread runs.
  std::unique_ptr<JobStore> store_;
  v1::CoordinatorStats stats_ ABSL_GUARDED_BY(mu_);
  // Assignment-to-accepted-result time of every tile counted in stats_.tiles_completed.
  metrics::HistogramCounts tile_latency_ ABSL_GUARDED_BY(mu_){metrics::LatencyBucketsSeconds()};
  std::thread ticker_;
  std::thread finisher_;
};

}  // namespace tilecast::server
