// Coordinator state, worker-facing half: start/stop, workers, scheduling, results; driven by the
// reactors in coordinator_services.cpp and by two threads (ticker: expiry and progress; finisher:
// encoding).
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/wire/wire.h"
#include "server/coordinator_impl.h"
#include "worker/image/image_io.h"

namespace tilecast::server {
namespace {

namespace fs = std::filesystem;

TileScheduler::Options SchedulerOptions(const CoordinatorOptions& o) {
  TileScheduler::Options s;
  s.tile_lease = o.tile_lease;
  s.heartbeat_timeout = o.heartbeat_timeout;
  s.window_target = o.window_target;
  s.max_window = o.max_window;
  s.max_copies = o.duplicates ? 2 : 1;
  return s;
}

}  // namespace
std::string CoordinatorOptions::ToString() const {
  return absl::StrFormat(
      "listen=%s data_dir=%s default_tile=%d max_image_pixels=%d max_bundle_bytes=%d "
      "max_queued_jobs=%d heartbeat_timeout=%s tile_lease=%s duplicates=%s keepalive=%s/%s",
      listen, data_dir.string(), default_tile_size, max_image_pixels, max_bundle_bytes,
      max_unfinished_jobs, absl::FormatDuration(heartbeat_timeout),
      absl::FormatDuration(tile_lease), duplicates ? "on" : "off",
      absl::FormatDuration(keepalive_time), absl::FormatDuration(keepalive_timeout));
}

Coordinator::Impl::Impl(CoordinatorOptions options)
    : options_(std::move(options)), scheduler_(SchedulerOptions(options_)) {}

Coordinator::Impl::~Impl() {
  Shutdown();
  if (own_data_dir_) {
    std::error_code ec;
    fs::remove_all(options_.data_dir, ec);
  }
}

absl::Status Coordinator::Impl::Start() {
  std::error_code ec;
  if (options_.data_dir.empty()) {
    options_.data_dir =
        fs::temp_directory_path() /
        absl::StrCat("tilecast-coordinator-", getpid(), "-", absl::ToUnixNanos(absl::Now()));
    own_data_dir_ = true;
  }
  fs::create_directories(options_.data_dir / "blobs", ec);
  fs::create_directories(options_.data_dir / "images", ec);
  fs::create_directories(options_.data_dir / "uploads", ec);
  if (ec) {
    return absl::FailedPreconditionError(
        absl::StrCat("--data-dir \"", options_.data_dir.string(), "\": ", ec.message()));
  }
  // Files uploaded before a restart stay usable.
  for (const auto& entry : fs::directory_iterator(options_.data_dir / "blobs", ec)) {
    if (rpc::IsHexDigest(entry.path().filename().string())) {
      blobs_.insert(entry.path().filename().string());
    }
  }
  stats_.set_files_stored(int64_t(blobs_.size()));

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  rpc::ConfigureServer(builder, {options_.keepalive_time, options_.keepalive_timeout});
  builder.AddListeningPort(options_.listen, grpc::InsecureServerCredentials(), &port_);
  render_service_ = std::make_unique<RenderServiceImpl>(this);
  worker_service_ = std::make_unique<WorkerServiceImpl>(this);
  builder.RegisterService(render_service_.get());
  builder.RegisterService(worker_service_.get());
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || port_ == 0) {
    return absl::UnavailableError(
        absl::StrCat("--listen ", options_.listen, ": cannot bind (address in use or invalid)"));
  }
  server_->GetHealthCheckService()->SetServingStatus(true);
  ticker_ = std::thread([this] { TickerLoop(); });
  finisher_ = std::thread([this] { FinisherLoop(); });
  spdlog::info("event=coordinator_started port={} {}", port_, options_.ToString());
  return absl::OkStatus();
}

void Coordinator::Impl::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    stopping_ = true;
  }
  cv_.notify_all();
  if (ticker_.joinable()) ticker_.join();
  if (finisher_.joinable()) finisher_.join();
  if (server_ != nullptr) {
    server_->GetHealthCheckService()->SetServingStatus(false);
    // Open streams (workers, watchers) are cancelled at the deadline; their reactors finish.
    server_->Shutdown(rpc::DeadlineAfter(absl::Milliseconds(500)));
    server_->Wait();
  }
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [n, conn] : workers_) conn->Unref();
  workers_.clear();
  for (auto& [n, watcher] : watchers_) watcher->Unref();
  watchers_.clear();
  spdlog::info("event=coordinator_stopped");
}

void Coordinator::Impl::StartDrain() {
  if (draining_.exchange(true)) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    stats_.set_draining(true);
  }
  if (server_ != nullptr) server_->GetHealthCheckService()->SetServingStatus(false);
  spdlog::info("event=coordinator_draining");
}

bool Coordinator::Impl::WaitIdle(absl::Duration timeout) {
  std::unique_lock<std::mutex> lock(mu_);
  return cv_.wait_for(lock, absl::ToChronoMilliseconds(timeout),
                      [&] { return jobs_.CountUnfinished() == 0 || stopping_; });
}

void Coordinator::Impl::Sends::Flush() {
  for (auto& [conn, message] : messages) {
    conn->Send(std::move(message));
    conn->Unref();
  }
  for (auto& [conn, status] : closes) {
    conn->Close(status);
    conn->Unref();
  }
  messages.clear();
  closes.clear();
}

void Coordinator::Impl::SendLocked(WorkerConn* conn, v1::AttachResponse message, Sends* sends) {
  conn->Ref();
  sends->messages.emplace_back(conn, std::move(message));
}

// ---- Workers ------------------------------------------------------------------------------

void Coordinator::Impl::OnWorkerMessage(WorkerConn* conn, v1::AttachRequest& message) {
  Sends sends;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const absl::Time now = options_.clock();
    if (!conn->registered) {
      if (!message.has_register_()) {
        sends.closes.emplace_back(conn, grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                                     "register: must be the first message"));
        conn->Ref();
      } else {
        RegisterLocked(conn, message.register_(), &sends);
      }
    } else if (!workers_.contains(conn->number)) {
      // Declared lost (missed heartbeat) and closed; ignore stragglers until the stream ends.
    } else {
      conn->last_seen = now;
      scheduler_.Touch(conn->number, now);
      switch (message.kind_case()) {
        case v1::AttachRequest::kHeartbeat:
          conn->counters = message.heartbeat().counters();
          break;
        case v1::AttachRequest::kResults:
          ResultsLocked(conn, *message.mutable_results(), &sends);
          break;
        case v1::AttachRequest::kReturnTiles:
          for (const auto& t : message.return_tiles().tiles()) {
            JobRecord* job = jobs_.Find(t.job_id());
            if (job != nullptr &&
                scheduler_.Return(conn->number, TileRef{job->number, t.tile_index()})) {
              stats_.set_tiles_returned(stats_.tiles_returned() + 1);
            }
          }
          PumpLocked(now, &sends);
          break;
        case v1::AttachRequest::kJobFailure:
          if (JobRecord* job = jobs_.Find(message.job_failure().job_id());
              job != nullptr && !IsTerminal(job->state)) {
            spdlog::warn("event=job_failure job={} worker={} code={} error=\"{}\"", job->id,
                         conn->id, message.job_failure().code(), message.job_failure().message());
            EndJobLocked(*job, JobState::kFailed,
                         absl::StrCat("worker ", conn->id, ": ", message.job_failure().message()),
                         &sends);
            PumpLocked(now, &sends);
          }
          break;
        case v1::AttachRequest::kDrain:
          conn->draining = true;
          scheduler_.SetDraining(conn->number);
          spdlog::info("event=worker_draining worker={} in_flight={}", conn->id,
                       scheduler_.InFlight(conn->number));
          break;
        default:
          break;
      }
    }
  }
  sends.Flush();
}

void Coordinator::Impl::RegisterLocked(WorkerConn* conn, const v1::RegisterWorker& reg,
                                       Sends* sends) {
  if (reg.protocol_version() != 1 || reg.threads() < 1) {
    conn->Ref();
    sends->closes.emplace_back(
        conn, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                           reg.threads() < 1 ? "register.threads: must be >= 1"
                                             : "register.protocol_version: must be 1"));
    return;
  }
  if (stopping_) {
    conn->Ref();
    sends->closes.emplace_back(conn, grpc::Status(grpc::StatusCode::UNAVAILABLE, "stopping"));
    return;
  }
  const absl::Time now = options_.clock();
  conn->registered = true;
  conn->number = next_worker_++;
  conn->id = absl::StrCat("w-", conn->number);
  conn->name = reg.name();
  conn->threads = reg.threads();
  conn->connect_time = now;
  conn->last_seen = now;
  conn->Ref();
  workers_[conn->number] = conn;
  scheduler_.AddWorker(conn->number, reg.threads(), std::max(reg.max_in_flight(), reg.threads()),
                       now);
  v1::AttachResponse ack;
  ack.mutable_registered()->set_worker_id(conn->id);
  *ack.mutable_registered()->mutable_heartbeat_timeout() =
      wire::ToProto(options_.heartbeat_timeout);
  SendLocked(conn, std::move(ack), sends);
  spdlog::info("event=worker_registered worker={} name={} peer={} threads={}", conn->id, conn->name,
               conn->peer, conn->threads);
  AssignLocked(conn, now, sends);
}

void Coordinator::Impl::AssignLocked(WorkerConn* conn, absl::Time now, Sends* sends) {
  std::vector<TileScheduler::Assignment> assigned = scheduler_.Assign(conn->number, now);
  if (assigned.empty()) return;
  v1::AttachResponse msg;
  auto* out = msg.mutable_assignments();
  for (const auto& a : assigned) {
    JobRecord* job = jobs_.Find(a.ref.job);
    if (job == nullptr) continue;
    if (job->state == JobState::kQueued) {
      (void)jobs_.Transition(*job, JobState::kRunning, now);
      spdlog::info("event=job_started job={} queued_seconds={:.3f}", job->id,
                   absl::ToDoubleSeconds(now - job->create_time));
    }
    if (conn->known_jobs.insert(job->number).second) {
      auto* spec = out->add_jobs();
      spec->set_job_id(job->id);
      spec->set_bundle_digest(job->spec.bundle_digest);
      spec->mutable_bundle()->set_scene_path(job->spec.scene_path);
      for (const auto& f : job->spec.files) {
        auto* bf = spec->mutable_bundle()->add_files();
        bf->set_path(f.path);
        bf->set_digest(f.digest);
        bf->set_size_bytes(f.size_bytes);
      }
      *spec->mutable_settings() = wire::ToProto(job->spec.settings);
      spec->set_tile_precision(wire::ToProto(job->spec.tile_precision));
    }
    auto* t = out->add_tiles();
    t->set_job_id(job->id);
    t->set_tile_index(a.ref.tile);
    *t->mutable_rect() = wire::ToProto(a.rect);
    *t->mutable_lease_deadline() = wire::ToProto(a.deadline);
  }
  stats_.set_tiles_dispatched(stats_.tiles_dispatched() + int64_t(assigned.size()));
  SendLocked(conn, std::move(msg), sends);
}

void Coordinator::Impl::PumpLocked(absl::Time now, Sends* sends) {
  if (!scheduler_.AnyQueuedTiles() && !options_.duplicates) return;
  for (auto& [n, conn] : workers_) AssignLocked(conn, now, sends);
}

void Coordinator::Impl::ResultsLocked(WorkerConn* conn, v1::TileResults& results, Sends* sends) {
  const absl::Time now = options_.clock();
  std::map<WorkerNumber, v1::AttachResponse> cancels;
  for (v1::TileResult& r : *results.mutable_results()) {
    JobRecord* job = jobs_.Find(r.job_id());
    if (job == nullptr || IsTerminal(job->state)) continue;
    const TileRef ref{job->number, r.tile_index()};
    auto result = scheduler_.Complete(conn->number, ref, now);
    if (result.outcome == TileScheduler::CompleteResult::kDuplicate) {
      stats_.set_duplicate_results(stats_.duplicate_results() + 1);
      continue;
    }
    if (result.outcome != TileScheduler::CompleteResult::kAccepted) continue;
    const TileRect rect = wire::FromProto(r.rect());
    absl::Status pasted =
        assemblers_.at(job->number)->PasteBytes(rect, r.rgba(), job->spec.tile_precision);
    if (!pasted.ok()) {
      EndJobLocked(*job, JobState::kFailed,
                   absl::StrCat("worker ", conn->id, " sent a bad tile: ", pasted.message()),
                   sends);
      continue;
    }
    ++job->tiles_done;
    job->rays += wire::FromProto(r.rays());
    ++job->worker_tiles[conn->id];
    ++conn->tiles_credited;
    auto [wb, we] = watchers_.equal_range(job->number);
    for (auto it = wb; it != we; ++it) {
      if (it->second->include_tiles) it->second->AddTile(rect, r.rgba());
    }
    for (WorkerNumber other : result.other_holders) {
      auto* t = cancels[other].mutable_cancel()->add_tiles();
      t->set_job_id(job->id);
      t->set_tile_index(r.tile_index());
    }
    if (result.job_done) {
      scheduler_.RemoveJob(job->number);
      to_finish_.push_back(job->number);
      cv_.notify_all();
    }
  }
  for (auto& [other, msg] : cancels) {
    auto it = workers_.find(other);
    if (it != workers_.end()) SendLocked(it->second, std::move(msg), sends);
  }
  AssignLocked(conn, now, sends);
}

void Coordinator::Impl::RemoveWorkerLocked(WorkerConn* conn, bool lost, const char* reason) {
  auto it = workers_.find(conn->number);
  if (it == workers_.end() || it->second != conn) return;
  const int64_t requeued = scheduler_.RemoveWorker(conn->number);
  workers_.erase(it);
  stats_.set_tiles_requeued(stats_.tiles_requeued() + requeued);
  if (lost) stats_.set_workers_lost(stats_.workers_lost() + 1);
  spdlog::log(lost ? spdlog::level::warn : spdlog::level::info,
              "event=worker_removed worker={} reason=\"{}\" requeued={}", conn->id, reason,
              requeued);
  conn->Unref();  // The map's reference.
}

void Coordinator::Impl::OnWorkerGone(WorkerConn* conn, const char* reason) {
  Sends sends;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!conn->registered || !workers_.contains(conn->number)) return;
    // A drained worker is not lost, even if assignments sent before its drain message arrived
    // were still in transit when it closed: those are requeued here like any others.
    const bool lost = !conn->draining;
    RemoveWorkerLocked(conn, lost, reason);
    PumpLocked(options_.clock(), &sends);
  }
  sends.Flush();
}

// ---- Background threads -------------------------------------------------------------------

void Coordinator::Impl::TickerLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    cv_.wait_for(lock, absl::ToChronoMilliseconds(options_.tick));
    if (stopping_) break;
    const absl::Time now = options_.clock();
    Sends sends;
    TileScheduler::ExpireResult expired = scheduler_.Expire(now);
    stats_.set_tiles_requeued(stats_.tiles_requeued() + expired.requeued);
    for (WorkerNumber n : expired.lost_workers) {
      auto it = workers_.find(n);
      if (it == workers_.end()) continue;
      WorkerConn* conn = it->second;
      workers_.erase(it);
      stats_.set_workers_lost(stats_.workers_lost() + 1);
      spdlog::warn("event=worker_removed worker={} reason=\"heartbeat missed\"", conn->id);
      // The map's reference moves to the close.
      sends.closes.emplace_back(
          conn, grpc::Status(grpc::StatusCode::UNAVAILABLE, "heartbeat missed; tiles reassigned"));
    }
    for (const auto& [n, ref] : expired.expired_leases) {
      auto wit = workers_.find(n);
      JobRecord* job = jobs_.Find(ref.job);
      if (wit == workers_.end() || job == nullptr) continue;
      spdlog::warn("event=lease_expired worker={} job={} tile={}", wit->second->id, job->id,
                   ref.tile);
      v1::AttachResponse msg;
      auto* t = msg.mutable_cancel()->add_tiles();
      t->set_job_id(job->id);
      t->set_tile_index(ref.tile);
      SendLocked(wit->second, std::move(msg), &sends);
    }
    PumpLocked(now, &sends);
    // Progress for watchers that are due (or whose job just ended).
    std::vector<std::tuple<Watcher*, v1::JobStatus, bool>> offers;
    for (auto& [number, watcher] : watchers_) {
      JobRecord* job = jobs_.Find(number);
      if (job == nullptr) continue;
      const bool terminal = IsTerminal(job->state);
      if (!terminal && now - watcher->last_sent < watcher->interval) continue;
      watcher->last_sent = now;
      v1::JobStatus status;
      FillStatusLocked(*job, &status);
      watcher->Ref();
      offers.emplace_back(watcher, std::move(status), terminal);
    }
    lock.unlock();
    sends.Flush();
    for (auto& [watcher, status, terminal] : offers) {
      watcher->Offer(status, terminal);
      watcher->Unref();
    }
    lock.lock();
  }
}

void Coordinator::Impl::FinisherLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    cv_.wait(lock, [&] { return stopping_ || !to_finish_.empty(); });
    if (stopping_) return;
    const JobNumber number = to_finish_.front();
    to_finish_.pop_front();
    JobRecord* job = jobs_.Find(number);
    auto ait = assemblers_.find(number);
    if (job == nullptr || job->state != JobState::kRunning || ait == assemblers_.end()) continue;
    Image image = ait->second->TakeImage();
    assemblers_.erase(ait);
    const ImageFormat format = job->spec.format;
    const fs::path path =
        options_.data_dir / "images" / absl::StrCat(job->id, ImageFormatExtension(format));
    lock.unlock();
    // Encoding a large image takes a while; no RPC waits on it and mu_ is free meanwhile.
    absl::Status written = WriteImage(image, path, format);
    std::error_code ec;
    const int64_t size = written.ok() ? int64_t(fs::file_size(path, ec)) : 0;
    lock.lock();
    job = jobs_.Find(number);
    if (job == nullptr || job->state != JobState::kRunning) continue;  // Cancelled meanwhile.
    Sends sends;
    if (written.ok()) {
      job->image_path = path.string();
      job->image_size_bytes = size;
      EndJobLocked(*job, JobState::kCompleted, "", &sends);
    } else {
      EndJobLocked(*job, JobState::kFailed, absl::StrCat("writing the image: ", written.message()),
                   &sends);
    }
    lock.unlock();
    sends.Flush();
    lock.lock();
  }
}

// ---- Coordinator --------------------------------------------------------------------------

absl::StatusOr<std::unique_ptr<Coordinator>> Coordinator::Start(CoordinatorOptions options) {
  if (options.default_tile_size < 1) {
    return absl::InvalidArgumentError("--default-tile: must be >= 1");
  }
  if (options.max_unfinished_jobs < 1) {
    return absl::InvalidArgumentError("--max-queued-jobs: must be >= 1");
  }
  auto impl = std::make_unique<Impl>(std::move(options));
  if (absl::Status s = impl->Start(); !s.ok()) return s;
  return std::unique_ptr<Coordinator>(new Coordinator(std::move(impl)));
}

Coordinator::Coordinator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Coordinator::~Coordinator() = default;
int Coordinator::port() const { return impl_->port(); }
std::shared_ptr<grpc::Channel> Coordinator::InProcessChannel() { return impl_->InProcessChannel(); }
void Coordinator::StartDrain() { impl_->StartDrain(); }
bool Coordinator::WaitIdle(absl::Duration timeout) { return impl_->WaitIdle(timeout); }
void Coordinator::Shutdown() { impl_->Shutdown(); }

}  // namespace tilecast::server
