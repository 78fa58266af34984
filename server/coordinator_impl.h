// Internal to the coordinator: the state behind Coordinator and the gRPC reactors that drive it.
// Locking: Impl::mu_ guards all job/scheduler/worker state. Reactors have their own small mutex
// for their write queue; the order is always mu_ before a reactor mutex, and no gRPC Start*/
// Finish call is made while mu_ is held (sends are collected and flushed after unlocking).
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "common/rpc/channel.h"
#include "server/coordinator.h"
#include "server/frame_assembler.h"
#include "server/job_table.h"
#include "server/tile_scheduler.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "tilecast/v1/worker_service.grpc.pb.h"

namespace tilecast::server {

// Intrusive reference count for reactors that the coordinator state points at: the state holds a
// reference while it may call into the reactor; OnDone drops the reactor's own reference.
class RefCounted {
 public:
  void Ref() { refs_.fetch_add(1, std::memory_order_relaxed); }
  void Unref() {
    if (refs_.fetch_sub(1, std::memory_order_acq_rel) == 1) delete this;
  }

 protected:
  virtual ~RefCounted() = default;

 private:
  std::atomic<int> refs_{1};
};

// One worker's Attach stream.
class WorkerConn final : public RefCounted,
                         public grpc::ServerBidiReactor<v1::AttachRequest, v1::AttachResponse> {
 public:
  WorkerConn(Coordinator::Impl* impl, grpc::CallbackServerContext* context);
  void Send(v1::AttachResponse message);
  void Close(const grpc::Status& status);

  // Guarded by Impl::mu_.
  WorkerNumber number = 0;
  std::string id;
  std::string name;
  std::string peer;
  int threads = 0;
  bool draining = false;
  bool registered = false;
  std::set<JobNumber> known_jobs;
  int64_t tiles_credited = 0;
  v1::WorkerCounters counters;
  absl::Time connect_time;
  absl::Time last_seen;

 private:
  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;
  void StartNextWriteLocked(std::unique_lock<std::mutex>& lock);

  Coordinator::Impl* impl_;
  v1::AttachRequest in_;
  std::mutex mu_;
  std::deque<v1::AttachResponse> outbox_;
  v1::AttachResponse out_;
  bool writing_ = false;
  bool finished_ = false;
  bool finish_pending_ = false;
  grpc::Status finish_status_;
};

// One WatchJob stream.
class Watcher final : public RefCounted, public grpc::ServerWriteReactor<v1::WatchJobResponse> {
 public:
  Watcher(Coordinator::Impl* impl, JobNumber job, bool include_tiles, absl::Duration interval);
  // Writes the snapshot unless a write is in flight (the next tick retries).
  void Offer(const v1::JobStatus& status, bool terminal);
  void AddTile(const TileRect& rect, const std::string& rgba);  // Under Impl::mu_.
  void Fail(const grpc::Status& status);

  const JobNumber job;
  const bool include_tiles;
  const absl::Duration interval;
  absl::Time last_sent = absl::InfinitePast();  // Guarded by Impl::mu_.

 private:
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

  Coordinator::Impl* impl_;
  std::mutex mu_;
  v1::WatchJobResponse out_;
  std::vector<v1::TilePixels> preview_;
  size_t preview_bytes_ = 0;
  bool writing_ = false;
  bool finished_ = false;
  bool terminal_sent_ = false;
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
  void Shutdown();
  void StartDrain();
  bool WaitIdle(absl::Duration timeout);
  int port() const { return port_; }
  std::shared_ptr<grpc::Channel> InProcessChannel() {
    return server_->InProcessChannel(rpc::ChannelArgumentsFor({}));
  }

  // Client-facing operations, each returning the status the RPC finishes with.
  absl::Status FindMissingBlobs(const v1::FindMissingBlobsRequest& request,
                                v1::FindMissingBlobsResponse* response);
  absl::Status SubmitJob(const v1::SubmitJobRequest& request, v1::SubmitJobResponse* response);
  absl::Status GetJob(const v1::GetJobRequest& request, v1::GetJobResponse* response);
  absl::Status ListJobs(const v1::ListJobsRequest& request, v1::ListJobsResponse* response);
  absl::Status CancelJob(const v1::CancelJobRequest& request, v1::CancelJobResponse* response);
  absl::Status ListWorkers(v1::ListWorkersResponse* response);
  // Validates and resolves the image of a COMPLETED job.
  absl::StatusOr<std::filesystem::path> ImagePath(const std::string& job_id,
                                                  v1::ImageFormat* format);
  absl::StatusOr<std::filesystem::path> BlobPath(const std::string& digest);
  // Upload bookkeeping.
  absl::Status CheckUpload(const std::string& digest, int64_t size_bytes);
  std::filesystem::path NewUploadPath();
  absl::Status CommitUpload(const std::filesystem::path& temp, const std::string& digest,
                            int64_t size_bytes, bool* stored);
  void CountFileServed();

  // Watchers.
  absl::Status AddWatcher(Watcher* watcher);
  void RemoveWatcher(Watcher* watcher);
  bool HasJob(const std::string& job_id, JobNumber* number);

  // Worker stream events.
  void OnWorkerMessage(WorkerConn* conn, v1::AttachRequest& message);
  void OnWorkerGone(WorkerConn* conn, const char* reason);

  bool draining() const { return draining_.load(); }

 private:
  using Outgoing = std::vector<std::pair<WorkerConn*, v1::AttachResponse>>;  // Ref'ed conns.
  struct Sends {
    Outgoing messages;
    std::vector<std::pair<WorkerConn*, grpc::Status>> closes;
    void Flush();
  };

  void RegisterLocked(WorkerConn* conn, const v1::RegisterWorker& reg, Sends* sends);
  void ResultsLocked(WorkerConn* conn, v1::TileResults& results, Sends* sends);
  void AssignLocked(WorkerConn* conn, absl::Time now, Sends* sends);
  void PumpLocked(absl::Time now, Sends* sends);
  void EndJobLocked(JobRecord& job, JobState to, std::string error, Sends* sends);
  void RemoveWorkerLocked(WorkerConn* conn, bool lost, const char* reason);
  void SendLocked(WorkerConn* conn, v1::AttachResponse message, Sends* sends);
  void FillStatusLocked(const JobRecord& job, v1::JobStatus* status);
  void TickerLoop();
  void FinisherLoop();
  absl::Status ValidateSubmit(const v1::SubmitJobRequest& request, JobSpec* spec);

  CoordinatorOptions options_;
  bool own_data_dir_ = false;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<RenderServiceImpl> render_service_;
  std::unique_ptr<WorkerServiceImpl> worker_service_;
  int port_ = 0;
  std::atomic<bool> draining_{false};
  std::atomic<uint64_t> upload_seq_{0};

  std::mutex mu_;
  std::condition_variable cv_;  // Signals job state changes, new finisher work, shutdown.
  bool stopping_ = false;
  JobTable jobs_;
  TileScheduler scheduler_;
  std::map<JobNumber, std::unique_ptr<FrameAssembler>> assemblers_;
  std::map<WorkerNumber, WorkerConn*> workers_;  // Ref'ed.
  WorkerNumber next_worker_ = 1;
  std::multimap<JobNumber, Watcher*> watchers_;  // Ref'ed.
  std::set<std::string> blobs_;
  std::deque<JobNumber> to_finish_;
  v1::CoordinatorStats stats_;
  std::thread ticker_;
  std::thread finisher_;
};

}  // namespace tilecast::server
