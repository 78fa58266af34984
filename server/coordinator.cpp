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
#include "common/metrics/metrics.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/wire/wire.h"
#include "grpc/health/v1/health.pb.h"
#include "server/band_assembler.h"
#include "server/coordinator_impl.h"
#include "worker/image/image_io.h"

namespace tilecast::server {
namespace {

namespace fs = std::filesystem;

// Reports from this many different workers that they cannot render a job fail it: one worker's
// broken disk or memory does not, a scene that no worker can load does.
constexpr int kWorkerFailuresThatFailAJob = 2;

TileScheduler::Options SchedulerOptions(const CoordinatorOptions& o) {
  TileScheduler::Options s;
  s.tile_lease = o.tile_lease;
  s.heartbeat_timeout = o.heartbeat_timeout;
  s.window_target = o.window_target;
  s.max_window = o.max_window;
  s.max_copies = o.duplicates ? 2 : 1;
  s.bad_tile_limit = o.bad_tile_limit;
  return s;
}

}  // namespace
std::string CoordinatorOptions::ToString() const {
  return absl::StrFormat(
      "listen=%s worker_listen=%s tls=%s worker_ca=%s auth=%s data_dir=%s default_tile=%s "
      "tile_costs=%s "
      "max_image_pixels=%d max_bundle_bytes=%d max_queued_jobs=%d memory_budget_bytes=%d "
      "retain_jobs=%d retain_age=%s store_sync=%s heartbeat_timeout=%s "
      "tile_lease=%s duplicates=%s bad_tile_limit=%d keepalive=%s/%s metrics_listen=%s "
      "web_listen=%s",
      listen.empty() ? "none" : listen, worker_listen.empty() ? "shared" : worker_listen,
      tls.cert_file.empty() ? "off" : "on", tls.client_ca_file.empty() ? "none" : "verify",
      no_auth ? "off" : "tokens", data_dir.string(),
      default_tile_size == 0 ? std::string("auto") : std::to_string(default_tile_size),
      tile_costs ? "on" : "off", max_image_pixels, max_bundle_bytes, max_unfinished_jobs,
      memory_budget_bytes, retain_jobs, absl::FormatDuration(retain_age),
      store_sync_full ? "full" : "normal", absl::FormatDuration(heartbeat_timeout),
      absl::FormatDuration(tile_lease), duplicates ? "on" : "off", bad_tile_limit,
      absl::FormatDuration(keepalive_time), absl::FormatDuration(keepalive_timeout),
      metrics_listen.empty() ? "none" : metrics_listen, web_listen.empty() ? "none" : web_listen);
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
  // Uploads cut off by a stop never complete: their partial files are of no use.
  for (const auto& entry : fs::directory_iterator(options_.data_dir / "uploads", ec)) {
    std::error_code remove_error;
    fs::remove(entry.path(), remove_error);
  }
  // A temporary folder of our own is removed at exit and never found again by a restart, so
  // its store need not survive the process (unless --store-sync full asks for it anyway).
  const StoreSync sync = options_.store_sync_full ? StoreSync::kFull
                         : own_data_dir_          ? StoreSync::kNone
                                                  : StoreSync::kNormal;
  absl::StatusOr<std::unique_ptr<JobStore>> store =
      OpenSqliteJobStore(options_.data_dir / "jobs.db", sync);
  if (!store.ok()) return store.status();
  store_ = *std::move(store);
  // Files uploaded before a restart stay usable, and jobs go on. (No other thread runs yet;
  // the lock is for the analysis, which cannot know that.)
  {
    MutexLock lock(&mu_);
    for (const auto& entry : fs::directory_iterator(options_.data_dir / "blobs", ec)) {
      std::error_code size_error;
      const int64_t size = int64_t(entry.file_size(size_error));
      if (rpc::IsHexDigest(entry.path().filename().string()) && !size_error) {
        blobs_.emplace(entry.path().filename().string(), size);
      }
    }
    stats_.set_files_stored(int64_t(blobs_.size()));
    if (absl::Status recovered = RecoverLocked(); !recovered.ok()) return recovered;
  }

  if (options_.listen.empty() && !options_.worker_listen.empty()) {
    return absl::InvalidArgumentError("--worker-listen: needs --listen for the client API");
  }
  // TLS first: without it a token would cross the network in the clear anyway.
  if (!options_.listen.empty()) {
    if (absl::Status tls = rpc::MakeServerCredentials(options_.tls).status(); !tls.ok()) {
      return tls;
    }
  }
  absl::StatusOr<std::unique_ptr<Authenticator>> auth =
      Authenticator::Create({.no_auth = options_.no_auth,
                             .users_file = options_.users_file,
                             .worker_token_file = options_.worker_token_file,
                             .worker_certificates = !options_.tls.client_ca_file.empty()});
  if (!auth.ok()) return auth.status();
  auth_ = *std::move(auth);
  const bool networked = !options_.listen.empty();
  if (networked && options_.no_auth) {
    spdlog::warn(
        "event=insecure flag=--no-auth: every client that reaches {} can see, cancel and "
        "fetch every job, and anyone can attach as a worker",
        options_.listen);
  }
  if (networked && options_.tls.insecure_plaintext && options_.tls.cert_file.empty()) {
    spdlog::warn(
        "event=insecure flag=--insecure-plaintext: serving without TLS; tokens, scenes "
        "and images cross the network in the clear");
  }

  // gRPC's default health service lists its name but carries no protobuf descriptor; touching
  // the generated one links health.proto in, so reflection (grpcurl) can describe and call it.
  (void)grpc::health::v1::HealthCheckRequest::descriptor();
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  render_service_ = std::make_unique<RenderServiceImpl>(this);
  worker_service_ = std::make_unique<WorkerServiceImpl>(this);
  const bool separate_worker_listener = !options_.worker_listen.empty();
  grpc::ServerBuilder builder;
  rpc::ConfigureServer(builder, {options_.keepalive_time, options_.keepalive_timeout});
  if (networked) {
    rpc::ServerSecurity client_tls = options_.tls;
    // On a shared listener clients connect without certificates; on the worker's own
    // listener a configured worker CA makes them mandatory.
    client_tls.require_client_cert = false;
    if (separate_worker_listener) client_tls.client_ca_file.clear();
    absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials =
        rpc::MakeServerCredentials(client_tls);
    if (!credentials.ok()) return credentials.status();
    builder.AddListeningPort(options_.listen, *credentials, &port_);
  }
  builder.RegisterService(render_service_.get());
  if (!separate_worker_listener) builder.RegisterService(worker_service_.get());
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || (networked && port_ == 0)) {
    return absl::UnavailableError(
        absl::StrCat("--listen ", options_.listen, ": cannot bind (address in use or invalid)"));
  }
  if (separate_worker_listener) {
    rpc::ServerSecurity worker_tls = options_.tls;
    worker_tls.require_client_cert = !worker_tls.client_ca_file.empty();
    absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials =
        rpc::MakeServerCredentials(worker_tls);
    if (!credentials.ok()) return credentials.status();
    grpc::ServerBuilder worker_builder;
    rpc::ConfigureServer(worker_builder, {options_.keepalive_time, options_.keepalive_timeout});
    worker_builder.AddListeningPort(options_.worker_listen, *credentials, &worker_port_);
    worker_builder.RegisterService(worker_service_.get());
    worker_server_ = worker_builder.BuildAndStart();
    if (worker_server_ == nullptr || worker_port_ == 0) {
      return absl::UnavailableError(absl::StrCat("--worker-listen ", options_.worker_listen,
                                                 ": cannot bind (address in use or invalid)"));
    }
    worker_server_->GetHealthCheckService()->SetServingStatus(true);
  }
  if (!options_.tile_trace.empty()) {
    absl::StatusOr<std::unique_ptr<TileTrace>> trace = TileTrace::Open(options_.tile_trace);
    if (!trace.ok()) return trace.status();
    tile_trace_ = *std::move(trace);
  }
  if (!options_.metrics_listen.empty()) {
    // A scrape reads the state under mu_ (MetricsSnapshot) and formats it without the lock.
    absl::StatusOr<std::unique_ptr<metrics::MetricsEndpoint>> endpoint =
        metrics::MetricsEndpoint::Start(options_.metrics_listen, "--metrics-listen", [this] {
          return CoordinatorMetricFamilies(MetricsSnapshot());
        });
    if (!endpoint.ok()) return endpoint.status();
    metrics_ = *std::move(endpoint);
  }
  if (!options_.web_listen.empty()) {
    const bool https = !options_.tls.insecure_plaintext && !options_.tls.cert_file.empty();
    fs::create_directories(options_.data_dir / "web", ec);
    absl::StatusOr<std::unique_ptr<web::WebServer>> web = web::WebServer::Start({
        .listen = options_.web_listen,
        .channel = InProcessChannel(),
        .auth_enabled = auth_->enabled(),
        .authenticate = [this](std::string_view token) -> absl::StatusOr<web::WebUser> {
          absl::StatusOr<Principal> who = auth_->AuthenticateUserToken(token);
          if (!who.ok()) return who.status();
          return web::WebUser{who->name, std::string(RoleName(who->role)), who->read_only()};
        },
        .tls_cert_file = https ? options_.tls.cert_file : fs::path(),
        .tls_key_file = https ? options_.tls.key_file : fs::path(),
        .session_key_file = options_.data_dir / "web-session.key",
        .scratch_dir = options_.data_dir / "web",
    });
    if (!web.ok()) return web.status();
    web_ = *std::move(web);
  }
  server_->GetHealthCheckService()->SetServingStatus(true);
  ticker_ = std::thread([this] { TickerLoop(); });
  finisher_ = std::thread([this] { FinisherLoop(); });
  spdlog::info("event=coordinator_started port={} {}", port_, options_.ToString());
  return absl::OkStatus();
}

absl::Status Coordinator::Impl::RecoverLocked() {
  const absl::Time start = absl::Now();
  absl::StatusOr<std::vector<std::pair<std::string, std::string>>> users = store_->LoadBlobUsers();
  if (!users.ok()) return users.status();
  for (auto& [digest, user] : *users) blob_users_[digest].insert(std::move(user));
  absl::StatusOr<std::vector<RecoveredJob>> jobs = store_->LoadJobs();
  if (!jobs.ok()) return jobs.status();
  int64_t unfinished = 0, tiles = 0;
  for (RecoveredJob& recovered : *jobs) {
    JobRecord& job = jobs_.Insert(std::move(recovered.record));
    if (IsTerminal(job.state)) continue;
    ++unfinished;
    tiles += int64_t(recovered.stored_tiles.size());
    memory_reserved_ += JobMemoryBytes(job.spec, job.tiles_total);
    if (std::string damage = TilesDamage(job); !damage.empty()) {
      // Not a record this coordinator wrote; nothing sensible can be resumed from it.
      (void)jobs_.Transition(job, JobState::kFailed, options_.clock(),
                             absl::StrCat("job store: ", damage));
      PersistLocked(job);
      memory_reserved_ -= JobMemoryBytes(job.spec, job.tiles_total);
      to_purge_.push_back({job.number, false, {}});
      continue;
    }
    if (job.state == JobState::kQueued && job.tiles_done > 0) {
      (void)jobs_.Transition(job, JobState::kRunning, options_.clock());
      PersistLocked(job);
    }
    if (job.tiles_done == job.tiles_total) {
      to_finish_.push_back(job.number);  // Stopped while its image was being written.
    } else {
      scheduler_.AddJob(job.number, job.spec.priority, JobTiles(job.spec), recovered.stored_tiles);
    }
    spdlog::info("event=job_recovered job={} state={} tiles_stored={}/{}", job.id,
                 JobStateName(job.state), job.tiles_done, job.tiles_total);
  }
  stats_.set_jobs_recovered(unfinished);
  stats_.set_tiles_recovered(tiles);
  spdlog::info("event=store_opened file={} jobs={} unfinished={} tiles_recovered={} seconds={:.3f}",
               (options_.data_dir / "jobs.db").string(), jobs_.size(), unfinished, tiles,
               absl::ToDoubleSeconds(absl::Now() - start));
  return absl::OkStatus();
}

void Coordinator::Impl::Shutdown() {
  {
    MutexLock lock(&mu_);
    if (stopping_) return;
    stopping_ = true;
    cv_.SignalAll();
  }
  // Without mu_: stopping waits for a scrape in progress, which takes mu_, and the dashboard's
  // streams end before the gRPC server they watch through.
  if (web_ != nullptr) web_->Stop();
  metrics_.reset();
  if (ticker_.joinable()) ticker_.join();
  if (finisher_.joinable()) finisher_.join();
  if (server_ != nullptr) {
    server_->GetHealthCheckService()->SetServingStatus(false);
    // Open streams (workers, watchers) are cancelled at the deadline; their reactors finish.
    server_->Shutdown(rpc::DeadlineAfter(absl::Milliseconds(500)));
    server_->Wait();
  }
  if (worker_server_ != nullptr) {
    worker_server_->GetHealthCheckService()->SetServingStatus(false);
    worker_server_->Shutdown(rpc::DeadlineAfter(absl::Milliseconds(500)));
    worker_server_->Wait();
  }
  MutexLock lock(&mu_);
  workers_.clear();
  registered_.clear();
  watchers_.clear();
  spdlog::info("event=coordinator_stopped");
}

void Coordinator::Impl::StartDrain() {
  if (draining_.exchange(true)) return;
  {
    MutexLock lock(&mu_);
    stats_.set_draining(true);
  }
  if (server_ != nullptr) server_->GetHealthCheckService()->SetServingStatus(false);
  if (worker_server_ != nullptr) worker_server_->GetHealthCheckService()->SetServingStatus(false);
  spdlog::info("event=coordinator_draining");
}

bool Coordinator::Impl::WaitIdle(absl::Duration timeout) {
  const absl::Time deadline = absl::Now() + timeout;
  MutexLock lock(&mu_);
  while (jobs_.CountUnfinished() != 0 && !stopping_) {
    const absl::Duration left = deadline - absl::Now();
    if (left <= absl::ZeroDuration()) return false;
    cv_.WaitWithTimeout(&mu_, left);
  }
  return true;
}

void Coordinator::Impl::Sends::Flush() {
  for (auto& [conn, message] : messages) conn->Send(std::move(message));
  for (auto& [conn, status] : closes) conn->Close(status);
  messages.clear();
  closes.clear();
}

void Coordinator::Impl::SendLocked(const WorkerRecord& worker, v1::AttachResponse message,
                                   Sends* sends) {
  sends->messages.emplace_back(worker.conn, std::move(message));
}

// ---- Workers ------------------------------------------------------------------------------

void Coordinator::Impl::OnWorkerMessage(WorkerConn* conn, v1::AttachRequest& message) {
  Sends sends;
  std::vector<AcceptedTile> accepted;
  if (message.has_results()) {
    int64_t pixel_bytes = 0;
    for (const v1::TileResult& r : message.results().results())
      pixel_bytes += int64_t(r.rgba().size());
    CountBytesReceived(pixel_bytes);
  }
  {
    MutexLock lock(&mu_);
    const absl::Time now = options_.clock();
    auto registered = registered_.find(conn);
    auto worker =
        registered == registered_.end() ? workers_.end() : workers_.find(registered->second);
    if (registered == registered_.end()) {
      if (!message.has_register_()) {
        sends.closes.emplace_back(conn->shared_from_this(),
                                  grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                               "register: must be the first message"));
      } else {
        RegisterLocked(conn, message.register_(), &sends);
      }
    } else if (worker == workers_.end()) {
      // Declared lost (missed heartbeat) and closed; ignore stragglers until the stream ends.
    } else {
      const WorkerNumber number = worker->first;
      WorkerRecord& record = worker->second;
      record.last_seen = now;
      scheduler_.Touch(number, now);
      switch (message.kind_case()) {
        case v1::AttachRequest::kHeartbeat:
          record.counters = message.heartbeat().counters();
          record.cached_bundles.assign(message.heartbeat().cached_bundles().begin(),
                                       message.heartbeat().cached_bundles().end());
          break;
        case v1::AttachRequest::kResults:
          AcceptResultsLocked(record, number, *message.mutable_results(), &accepted, &sends);
          break;
        case v1::AttachRequest::kReturnTiles:
          for (const auto& t : message.return_tiles().tiles()) {
            JobRecord* job = jobs_.Find(t.job_id());
            if (job != nullptr && scheduler_.Return(number, TileRef{job->number, t.tile_index()})) {
              stats_.set_tiles_returned(stats_.tiles_returned() + 1);
            }
          }
          PumpLocked(now, &sends);
          break;
        case v1::AttachRequest::kJobFailure:
          WorkerFailedJobLocked(record, number, message.job_failure(), now, &sends);
          break;
        case v1::AttachRequest::kDrain:
          record.draining = true;
          scheduler_.SetDraining(number);
          spdlog::info("event=worker_draining worker={} in_flight={}", record.id,
                       scheduler_.InFlight(number));
          break;
        default:
          break;
      }
    }
  }
  // New assignments go out before the pasting, so the worker stays busy meanwhile.
  sends.Flush();
  if (accepted.empty()) return;
  StoreTiles(accepted);
  {
    MutexLock lock(&mu_);
    CountStoredLocked(accepted, &sends);
  }
  sends.Flush();
}

void Coordinator::Impl::RegisterLocked(WorkerConn* conn, const v1::RegisterWorker& reg,
                                       Sends* sends) {
  if (reg.protocol_version() != 1 || reg.threads() < 1) {
    sends->closes.emplace_back(
        conn->shared_from_this(),
        grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                     reg.threads() < 1 ? "register.threads: must be >= 1"
                                       : "register.protocol_version: must be 1"));
    return;
  }
  if (stopping_) {
    sends->closes.emplace_back(conn->shared_from_this(),
                               grpc::Status(grpc::StatusCode::UNAVAILABLE, "stopping"));
    return;
  }
  const absl::Time now = options_.clock();
  // Numbers (and so worker ids) continue across restarts: job records name their renderers.
  absl::StatusOr<uint64_t> next = store_->NextWorkerNumber();
  if (!next.ok()) {
    spdlog::error("event=store_error op=number_worker error=\"{}\"",
                  std::string(next.status().message()));
    sends->closes.emplace_back(
        conn->shared_from_this(),
        grpc::Status(grpc::StatusCode::UNAVAILABLE, std::string(next.status().message())));
    return;
  }
  const WorkerNumber number = *next;
  registered_[conn] = number;
  WorkerRecord& record = workers_[number];
  record.conn = conn->shared_from_this();
  record.id = absl::StrCat("w-", number);
  record.name = reg.name();
  record.threads = reg.threads();
  record.connect_time = now;
  record.last_seen = now;
  scheduler_.AddWorker(number, reg.threads(), std::max(reg.max_in_flight(), reg.threads()), now);
  v1::AttachResponse ack;
  ack.mutable_registered()->set_worker_id(record.id);
  *ack.mutable_registered()->mutable_heartbeat_timeout() =
      wire::ToProto(options_.heartbeat_timeout);
  SendLocked(record, std::move(ack), sends);
  spdlog::info("event=worker_registered worker={} name={} peer={} threads={}", record.id,
               record.name, conn->peer(), record.threads);
  AssignLocked(number, record, now, sends);
}

void Coordinator::Impl::AssignLocked(WorkerNumber number, WorkerRecord& worker, absl::Time now,
                                     Sends* sends) {
  std::vector<TileScheduler::Assignment> assigned = scheduler_.Assign(number, now);
  if (assigned.empty()) return;
  v1::AttachResponse msg;
  auto* out = msg.mutable_assignments();
  for (const auto& a : assigned) {
    JobRecord* job = jobs_.Find(a.ref.job);
    if (job == nullptr) continue;
    if (job->state == JobState::kQueued) {
      (void)jobs_.Transition(*job, JobState::kRunning, now);
      PersistLocked(*job);
      spdlog::info("event=job_started job={} queued_seconds={:.3f}", job->id,
                   absl::ToDoubleSeconds(now - job->create_time));
    }
    if (worker.known_jobs.insert(job->number).second) {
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
  SendLocked(worker, std::move(msg), sends);
}

void Coordinator::Impl::PumpLocked(absl::Time now, Sends* sends) {
  if (!scheduler_.AnyQueuedTiles() && !options_.duplicates) return;
  for (auto& [number, worker] : workers_) AssignLocked(number, worker, now, sends);
}

// A job failure counts only from a worker that was sent the job. It blocklists that worker for
// the job (its tiles go to others); the job fails once a second worker reports it too, or when
// no worker is left that may take it, with the first report as the reason. RESOURCE_EXHAUSTED
// is the worker's own lack of room (its disk cache full, its memory), not the scene's fault:
// it blocklists the worker just the same but does not count toward the second report.
void Coordinator::Impl::WorkerFailedJobLocked(WorkerRecord& worker, WorkerNumber number,
                                              const v1::JobFailure& failure, absl::Time now,
                                              Sends* sends) {
  JobRecord* job = jobs_.Find(failure.job_id());
  if (job != nullptr && IsTerminal(job->state)) return;
  if (job == nullptr || !worker.known_jobs.contains(job->number)) {
    stats_.set_results_rejected(stats_.results_rejected() + 1);
    spdlog::warn("event=job_failure_rejected worker={} job={} reason=\"never sent that job\"",
                 worker.id, std::string(failure.job_id()));
    return;
  }
  if (scheduler_.Blocklisted(number, job->number)) return;  // Already counted.
  spdlog::warn("event=job_failure job={} worker={} code={} error=\"{}\"", job->id, worker.id,
               failure.code(), failure.message());
  const std::string reason = absl::StrCat("worker ", worker.id, ": ", failure.message());
  const bool workers_own = absl::StatusCode(failure.code()) == absl::StatusCode::kResourceExhausted;
  if (!workers_own && job->worker_failures++ == 0) job->first_worker_failure = reason;
  scheduler_.Blocklist(number, job->number);  // Requeues the tiles it held.
  stats_.set_workers_blocklisted(stats_.workers_blocklisted() + 1);
  if (job->worker_failures >= kWorkerFailuresThatFailAJob ||
      !scheduler_.HasEligibleWorker(job->number)) {
    EndJobLocked(*job, JobState::kFailed,
                 job->first_worker_failure.empty() ? reason : job->first_worker_failure, sends);
  }
  PumpLocked(now, sends);
}

// The lease holder sent a result it cannot use: that attempt fails and the tile is queued again.
// Enough of them blocklist the worker for the job; with nobody left to take it, the job fails.
void Coordinator::Impl::BadTileLocked(WorkerRecord& worker, WorkerNumber number, JobRecord& job,
                                      int32_t tile, const std::string& problem, Sends* sends) {
  stats_.set_bad_tiles(stats_.bad_tiles() + 1);
  spdlog::warn("event=bad_tile worker={} job={} tile={} error=\"{}\"", worker.id, job.id, tile,
               problem);
  if (!scheduler_.BadTile(number, TileRef{job.number, tile})) return;
  stats_.set_workers_blocklisted(stats_.workers_blocklisted() + 1);
  spdlog::warn("event=worker_blocklisted worker={} job={} bad_tiles={}", worker.id, job.id,
               options_.bad_tile_limit);
  v1::AttachResponse drop;  // It holds no more tiles of the job; it may forget the job.
  drop.mutable_cancel()->add_job_ids(job.id);
  SendLocked(worker, std::move(drop), sends);
  if (!scheduler_.HasEligibleWorker(job.number)) {
    EndJobLocked(job, JobState::kFailed,
                 absl::StrCat("every worker was blocklisted for bad tiles; last: worker ",
                              worker.id, " sent a bad tile: ", problem),
                 sends);
  }
}

// Scheduler bookkeeping only: which results are first (accepted), which are duplicates, which
// are refused, who should drop their copy, what the worker gets next. A result is used only from
// the worker holding that tile's lease, for the assigned rectangle and with exactly the bytes
// that rectangle takes, so nothing pasted later can fail. The pixels are moved out of the message.
void Coordinator::Impl::AcceptResultsLocked(WorkerRecord& worker, WorkerNumber number,
                                            v1::TileResults& results,
                                            std::vector<AcceptedTile>* accepted, Sends* sends) {
  const absl::Time now = options_.clock();
  std::map<WorkerNumber, v1::AttachResponse> cancels;
  for (v1::TileResult& r : *results.mutable_results()) {
    JobRecord* job = jobs_.Find(r.job_id());
    if (job == nullptr || IsTerminal(job->state)) continue;
    const TileRef ref{job->number, r.tile_index()};
    const TileRect rect = wire::FromProto(r.rect());
    switch (scheduler_.CheckResult(number, ref, rect)) {
      case TileScheduler::ResultCheck::kUnknownJob:
        continue;
      case TileScheduler::ResultCheck::kDone:
        (void)scheduler_.Complete(number, ref, now);  // Releases its lease, if it still had one.
        stats_.set_duplicate_results(stats_.duplicate_results() + 1);
        continue;
      case TileScheduler::ResultCheck::kNotHeld:
        stats_.set_results_rejected(stats_.results_rejected() + 1);
        spdlog::warn("event=result_rejected worker={} job={} tile={} reason=\"no lease\"",
                     worker.id, job->id, r.tile_index());
        continue;
      case TileScheduler::ResultCheck::kWrongRect:
        BadTileLocked(worker, number, *job, r.tile_index(),
                      absl::StrCat("rect: [", rect.x0, ",", rect.x1, ") x [", rect.y0, ",", rect.y1,
                                   ") is not the rectangle assigned for tile ", r.tile_index()),
                      sends);
        continue;
      case TileScheduler::ResultCheck::kHeld:
        break;
    }
    const size_t expected_bytes =
        size_t(rect.pixel_count()) * TileBytesPerPixel(job->spec.tile_precision);
    if (r.rgba().size() != expected_bytes) {
      BadTileLocked(worker, number, *job, r.tile_index(),
                    absl::StrCat("rgba: ", r.rgba().size(), " bytes, expected ", expected_bytes,
                                 " for the rect"),
                    sends);
      continue;
    }
    auto result = scheduler_.Complete(number, ref, now, absl::Microseconds(r.render_micros()),
                                      absl::Microseconds(r.held_micros()));
    if (result.outcome != TileScheduler::CompleteResult::kAccepted) continue;
    AcceptedTile& tile = accepted->emplace_back();
    tile.job = job->number;
    tile.index = r.tile_index();
    tile.worker = number;
    tile.worker_id = worker.id;
    tile.rect = rect;
    tile.rgba = std::move(*r.mutable_rgba());
    tile.rays = wire::FromProto(r.rays());
    tile.latency = std::max(absl::ZeroDuration(), now - result.assigned);
    tile.assigned = result.assigned;
    tile.render_micros = r.render_micros();
    auto [wb, we] = watchers_.equal_range(job->number);
    for (auto it = wb; it != we; ++it) {
      if (it->second.watcher->include_tiles) tile.preview_watchers.push_back(it->second.watcher);
    }
    for (WorkerNumber other : result.other_holders) {
      auto* t = cancels[other].mutable_cancel()->add_tiles();
      t->set_job_id(job->id);
      t->set_tile_index(r.tile_index());
    }
    // Every tile is now accepted; the job completes once the last paste is counted.
    if (result.job_done) scheduler_.RemoveJob(job->number);
  }
  for (auto& [other, msg] : cancels) {
    auto it = workers_.find(other);
    if (it != workers_.end()) SendLocked(it->second, std::move(msg), sends);
  }
  AssignLocked(number, worker, now, sends);
}

// The heavy part, without mu_: store the tiles (one transaction per job and message), copy them
// for preview watchers. A tile counts as done only once it is stored: a coordinator killed
// before that renders it again after its restart.
void Coordinator::Impl::StoreTiles(std::vector<AcceptedTile>& accepted) {
  std::vector<StoredTile> batch;
  for (size_t begin = 0; begin < accepted.size();) {
    size_t end = begin;
    batch.clear();
    for (; end < accepted.size() && accepted[end].job == accepted[begin].job; ++end) {
      const AcceptedTile& t = accepted[end];
      batch.push_back({t.index, t.rect, t.worker_id, t.rays, t.rgba});
    }
    const absl::Status stored = store_->PutTiles(accepted[begin].job, batch);
    for (size_t i = begin; i < end; ++i) accepted[i].stored = stored;
    begin = end;
  }
  for (AcceptedTile& tile : accepted) {
    if (!tile.stored.ok()) continue;
    for (const auto& watcher : tile.preview_watchers) {
      watcher->AddTile(tile.rect, tile.rgba, tile.worker_id, tile.render_micros);
    }
  }
}

void Coordinator::Impl::CountStoredLocked(std::vector<AcceptedTile>& accepted, Sends* sends) {
  for (AcceptedTile& tile : accepted) {
    JobRecord* job = jobs_.Find(tile.job);
    if (job == nullptr || IsTerminal(job->state)) {
      // Cancelled or failed meanwhile: its tiles may have been dropped before these landed.
      if (tile.stored.ok()) to_purge_.push_back({tile.job, false, {}});
      continue;
    }
    if (!tile.stored.ok()) {
      spdlog::error("event=store_error op=put_tiles job={} error=\"{}\"", job->id,
                    std::string(tile.stored.message()));
      EndJobLocked(*job, JobState::kFailed, absl::StrCat("storing tiles: ", tile.stored.message()),
                   sends);
      PumpLocked(options_.clock(), sends);
      continue;
    }
    // Results come only from lease holders, and assigning a tile starts its job, but the
    // completion below must hold in every state: no job may stay QUEUED with all tiles done.
    if (job->state == JobState::kQueued) {
      (void)jobs_.Transition(*job, JobState::kRunning, options_.clock());
      PersistLocked(*job);
    }
    ++job->tiles_done;
    // A replaying watcher that registered after this tile was accepted may have read the store
    // before the tile was in it: it gets the copy here (rare, and at most once per such tile).
    auto [wb, we] = watchers_.equal_range(job->number);
    for (auto it = wb; it != we; ++it) {
      const std::shared_ptr<Watcher>& watcher = it->second.watcher;
      if (watcher->replay && std::find(tile.preview_watchers.begin(), tile.preview_watchers.end(),
                                       watcher) == tile.preview_watchers.end()) {
        watcher->AddTile(tile.rect, tile.rgba, tile.worker_id, tile.render_micros);
      }
    }
    RecordTileCostLocked(*job, tile.rect, tile.render_micros);
    stats_.set_tiles_completed(stats_.tiles_completed() + 1);
    tile_latency_.Observe(absl::ToDoubleSeconds(tile.latency));
    if (tile_trace_ != nullptr) {
      tile_trace_->RecordTile({.job_id = job->id,
                               .index = tile.index,
                               .rect = tile.rect,
                               .worker_id = tile.worker_id,
                               .assigned = tile.assigned,
                               .accepted = options_.clock(),
                               .render_micros = tile.render_micros,
                               .bytes = int64_t(tile.rgba.size())});
    }
    job->rays += tile.rays;
    ++job->worker_tiles[tile.worker_id];
    if (auto worker = workers_.find(tile.worker); worker != workers_.end()) {
      ++worker->second.tiles_credited;
    }
    // Each tile is accepted once, so the count reaches the total only after the last store.
    if (job->tiles_done == job->tiles_total) {
      to_finish_.push_back(job->number);
      cv_.SignalAll();
    }
  }
  if (!to_purge_.empty()) cv_.SignalAll();
}

void Coordinator::Impl::RemoveWorkerLocked(WorkerNumber number, bool lost, const char* reason) {
  auto it = workers_.find(number);
  if (it == workers_.end()) return;
  const int64_t requeued = scheduler_.RemoveWorker(number);
  spdlog::log(lost ? spdlog::level::warn : spdlog::level::info,
              "event=worker_removed worker={} reason=\"{}\" requeued={}", it->second.id, reason,
              requeued);
  workers_.erase(it);
  stats_.set_tiles_requeued(stats_.tiles_requeued() + requeued);
  if (lost) stats_.set_workers_lost(stats_.workers_lost() + 1);
}

void Coordinator::Impl::OnWorkerGone(const WorkerConn* conn, const char* reason, bool stream_done) {
  Sends sends;
  {
    MutexLock lock(&mu_);
    auto registered = registered_.find(conn);
    if (registered == registered_.end()) return;
    const WorkerNumber number = registered->second;
    // After OnDone nothing refers to the conn by address any more.
    if (stream_done) registered_.erase(registered);
    auto worker = workers_.find(number);
    if (worker == workers_.end()) return;
    // A drained worker is not lost, even if assignments sent before its drain message arrived
    // were still in transit when it closed: those are requeued here like any others.
    const bool lost = !worker->second.draining;
    RemoveWorkerLocked(number, lost, reason);
    PumpLocked(options_.clock(), &sends);
  }
  sends.Flush();
}

// ---- Background threads -------------------------------------------------------------------

void Coordinator::Impl::TickerLoop() {
  mu_.Lock();
  while (!stopping_) {
    cv_.WaitWithTimeout(&mu_, options_.tick);
    if (stopping_) break;
    const absl::Time now = options_.clock();
    Sends sends;
    TileScheduler::ExpireResult expired = scheduler_.Expire(now);
    stats_.set_tiles_requeued(stats_.tiles_requeued() + expired.requeued);
    for (WorkerNumber n : expired.lost_workers) {
      auto it = workers_.find(n);
      if (it == workers_.end()) continue;
      spdlog::warn("event=worker_removed worker={} reason=\"heartbeat missed\"", it->second.id);
      sends.closes.emplace_back(
          std::move(it->second.conn),
          grpc::Status(grpc::StatusCode::UNAVAILABLE, "heartbeat missed; tiles reassigned"));
      workers_.erase(it);
      stats_.set_workers_lost(stats_.workers_lost() + 1);
    }
    for (const auto& [n, ref] : expired.expired_leases) {
      auto wit = workers_.find(n);
      JobRecord* job = jobs_.Find(ref.job);
      if (wit == workers_.end() || job == nullptr) continue;
      spdlog::warn("event=lease_expired worker={} job={} tile={}", wit->second.id, job->id,
                   ref.tile);
      v1::AttachResponse msg;
      auto* t = msg.mutable_cancel()->add_tiles();
      t->set_job_id(job->id);
      t->set_tile_index(ref.tile);
      SendLocked(wit->second, std::move(msg), &sends);
    }
    PumpLocked(now, &sends);
    if (now >= next_retention_check_) {
      next_retention_check_ = now + absl::Seconds(1);
      ExpireJobsLocked(now);
    }
    // Progress for watchers that are due (or whose job just ended).
    struct WatcherOffer {
      std::shared_ptr<Watcher> watcher;
      v1::JobStatus status;
      bool terminal;
      absl::Time previously_sent;
    };
    std::vector<WatcherOffer> offers;
    for (auto& [number, entry] : watchers_) {
      JobRecord* job = jobs_.Find(number);
      if (job == nullptr) continue;
      const bool terminal = IsTerminal(job->state);
      if (!terminal && now - entry.last_sent < entry.watcher->interval) continue;
      WatcherOffer& offer = offers.emplace_back();
      offer.watcher = entry.watcher;
      FillStatusLocked(*job, &offer.status);
      offer.terminal = terminal;
      offer.previously_sent = entry.last_sent;
      entry.last_sent = now;
    }
    mu_.Unlock();
    sends.Flush();
    // A watcher still writing its previous snapshot takes none; it is due again at the next tick
    // rather than a whole interval later (with a clock that stands still, as in tests, never).
    std::vector<WatcherOffer> refused;
    for (WatcherOffer& offer : offers) {
      if (!offer.watcher->Offer(offer.status, offer.terminal)) refused.push_back(std::move(offer));
    }
    offers.clear();
    mu_.Lock();
    for (const WatcherOffer& offer : refused) {
      auto [begin, end] = watchers_.equal_range(offer.watcher->job);
      for (auto it = begin; it != end; ++it) {
        if (it->second.watcher == offer.watcher && it->second.last_sent == now)
          it->second.last_sent = offer.previously_sent;
      }
    }
  }
  mu_.Unlock();
}

void Coordinator::Impl::ExpireJobsLocked(absl::Time now) {
  const std::vector<const JobRecord*> finished = jobs_.FinishedOldestFirst();
  const size_t over_count = finished.size() > size_t(options_.retain_jobs)
                                ? finished.size() - size_t(options_.retain_jobs)
                                : 0;
  int64_t expired = 0;
  for (size_t i = 0; i < finished.size(); ++i) {
    const JobRecord& job = *finished[i];
    if (i >= over_count && now - job.end_time < options_.retain_age) break;
    // A client still watching it gets its final state from the watcher's last message.
    to_purge_.push_back({job.number, true, job.image_path});
    jobs_.Erase(job.number);
    ++expired;
  }
  if (expired == 0) return;
  stats_.set_jobs_expired(stats_.jobs_expired() + expired);
  cv_.SignalAll();
}

void Coordinator::Impl::RunPurge(const Purge& purge) {
  const absl::Status dropped =
      purge.whole_job ? store_->DeleteJob(purge.job) : store_->DeleteTiles(purge.job);
  if (!dropped.ok()) {
    spdlog::error("event=store_error op=purge job_number={} error=\"{}\"", purge.job,
                  std::string(dropped.message()));
  }
  if (!purge.image_path.empty()) {
    std::error_code ec;
    fs::remove(purge.image_path, ec);
  }
}

absl::Status Coordinator::Impl::AssembleImage(JobNumber number, const JobSpec& spec,
                                              const fs::path& path) {
  // Written beside its final name and renamed: a coordinator stopped half-way leaves no image
  // that looks finished, and the job (still RUNNING in the store) is assembled again.
  const fs::path partial = path.string() + ".part";
  absl::StatusOr<std::unique_ptr<ImageBandWriter>> writer =
      ImageBandWriter::Open(partial, spec.format, spec.settings.width, spec.settings.height);
  if (!writer.ok()) return writer.status();
  BandAssembler bands(spec.settings.width, spec.settings.height, spec.tile_size,
                      spec.tile_precision, [&](int y, int rows, std::span<const float> rgba) {
                        return (*writer)->WriteRows(y, rows, rgba);
                      });
  absl::Status status = store_->ReadTiles(
      number,
      [&](const TileRect& rect, std::string_view pixels) { return bands.Add(rect, pixels); });
  if (status.ok()) status = bands.Finish();
  const absl::Status closed = (*writer)->Close();
  if (status.ok()) status = closed;
  std::error_code ec;
  if (status.ok()) {
    fs::rename(partial, path, ec);
    if (ec)
      status = absl::InternalError(absl::StrCat("renaming ", partial.string(), ": ", ec.message()));
  }
  if (!status.ok()) fs::remove(partial, ec);
  return status;
}

void Coordinator::Impl::FinisherLoop() {
  mu_.Lock();
  int64_t purged_since_compact = 0;
  while (true) {
    while (!stopping_ && to_finish_.empty() && to_purge_.empty()) {
      if (purged_since_compact > 0) {
        // Idle: give the space of what was dropped back to the file system.
        purged_since_compact = 0;
        mu_.Unlock();
        if (absl::Status s = store_->Compact(); !s.ok()) {
          spdlog::warn("event=store_error op=compact error=\"{}\"", std::string(s.message()));
        }
        mu_.Lock();
        continue;
      }
      cv_.Wait(&mu_);
    }
    if (stopping_) break;
    if (to_finish_.empty()) {
      const Purge purge = std::move(to_purge_.front());
      to_purge_.pop_front();
      mu_.Unlock();
      RunPurge(purge);
      ++purged_since_compact;
      mu_.Lock();
      continue;
    }
    const JobNumber number = to_finish_.front();
    to_finish_.pop_front();
    JobRecord* job = jobs_.Find(number);
    if (job == nullptr || job->state != JobState::kRunning) continue;
    const JobSpec spec = job->spec;
    const fs::path path =
        options_.data_dir / "images" / absl::StrCat(job->id, ImageFormatExtension(spec.format));
    mu_.Unlock();
    // Assembling and encoding a large image takes a while; no RPC waits on it and mu_ is free
    // meanwhile. Every accepted tile was stored before the job was queued here.
    const absl::Time start = absl::Now();
    absl::Status written = AssembleImage(number, spec, path);
    std::error_code ec;
    const int64_t size = written.ok() ? int64_t(fs::file_size(path, ec)) : 0;
    mu_.Lock();
    job = jobs_.Find(number);
    if (job == nullptr || job->state != JobState::kRunning) {  // Cancelled meanwhile.
      fs::remove(path, ec);
      continue;
    }
    spdlog::info("event=image_written job={} bytes={} seconds={:.3f} error=\"{}\"", job->id, size,
                 absl::ToDoubleSeconds(absl::Now() - start), std::string(written.message()));
    Sends sends;
    if (written.ok()) {
      job->image_path = path.string();
      job->image_size_bytes = size;
      EndJobLocked(*job, JobState::kCompleted, "", &sends);
    } else {
      EndJobLocked(*job, JobState::kFailed, absl::StrCat("writing the image: ", written.message()),
                   &sends);
    }
    mu_.Unlock();
    sends.Flush();
    mu_.Lock();
  }
  mu_.Unlock();
}

// ---- Metrics ------------------------------------------------------------------------------

int Coordinator::Impl::metrics_port() const { return metrics_ != nullptr ? metrics_->port() : 0; }
int Coordinator::Impl::web_port() const { return web_ != nullptr ? web_->port() : 0; }

v1::CoordinatorStats Coordinator::Impl::StatsLocked() const {
  v1::CoordinatorStats stats = stats_;
  stats.set_duplicates_dispatched(scheduler_.duplicates_dispatched());
  stats.set_memory_reserved_bytes(memory_reserved_);
  stats.set_bytes_received(bytes_received_.load(std::memory_order_relaxed));
  stats.set_bytes_sent(bytes_sent_.load(std::memory_order_relaxed));
  return stats;
}

CoordinatorMetricsSnapshot Coordinator::Impl::MetricsSnapshot() {
  CoordinatorMetricsSnapshot snapshot;
  snapshot.memory_budget_bytes = options_.memory_budget_bytes;
  // One pass over the jobs and the workers; the scheduler's count is one step per job.
  MutexLock lock(&mu_);
  snapshot.stats = StatsLocked();
  snapshot.queued_tiles_by_priority = scheduler_.QueuedTilesByPriority();
  snapshot.jobs_by_state = jobs_.CountByState();
  for (const auto& [number, worker] : workers_) {
    const int in_flight = scheduler_.InFlight(number);
    snapshot.worker_threads += worker.threads;
    snapshot.tiles_in_flight += in_flight;
    if (worker.draining) {
      ++snapshot.workers_draining;
    } else if (in_flight > 0) {
      ++snapshot.workers_busy;
    } else {
      ++snapshot.workers_idle;
    }
  }
  snapshot.tile_latency = tile_latency_;
  return snapshot;
}

// ---- Coordinator --------------------------------------------------------------------------

absl::StatusOr<std::unique_ptr<Coordinator>> Coordinator::Start(CoordinatorOptions options) {
  if (options.default_tile_size < 0) {
    return absl::InvalidArgumentError("--default-tile: must be >= 1 or auto");
  }
  if (options.max_unfinished_jobs < 1) {
    return absl::InvalidArgumentError("--max-queued-jobs: must be >= 1");
  }
  if (options.memory_budget_bytes < 1) {
    return absl::InvalidArgumentError("--memory-budget-mb: must be >= 1");
  }
  if (options.retain_jobs < 0) return absl::InvalidArgumentError("--retain-jobs: must be >= 0");
  if (options.retain_age < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("--retain-hours: must be >= 0");
  }
  // Every job ends in an image file: OpenImageIO (a module opened on first use, image_io.h)
  // is loaded now, so that no job's completion waits for it, and a coordinator that could not
  // write images refuses to start, saying why.
  if (absl::Status images = LoadImageSupport(); !images.ok()) return images;
  auto impl = std::make_unique<Impl>(std::move(options));
  if (absl::Status s = impl->Start(); !s.ok()) return s;
  return std::unique_ptr<Coordinator>(new Coordinator(std::move(impl)));
}

Coordinator::Coordinator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Coordinator::~Coordinator() = default;
int Coordinator::port() const { return impl_->port(); }
int Coordinator::worker_port() const { return impl_->worker_port(); }
int Coordinator::metrics_port() const { return impl_->metrics_port(); }
int Coordinator::web_port() const { return impl_->web_port(); }
std::shared_ptr<grpc::Channel> Coordinator::InProcessChannel() { return impl_->InProcessChannel(); }
void Coordinator::StartDrain() { impl_->StartDrain(); }
bool Coordinator::WaitIdle(absl::Duration timeout) { return impl_->WaitIdle(timeout); }
void Coordinator::Shutdown() { impl_->Shutdown(); }

}  // namespace tilecast::server
