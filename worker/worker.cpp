// Worker internals. Threads: one session thread (connects, registers, reads assignments,
// reconnects), one sender per session (batches results, heartbeats), and the render pool.
// All state is guarded by mu_; gRPC calls are made without holding it.
#include "worker/worker.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <condition_variable>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/types/tile_codec.h"
#include "common/wire/wire.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/core/render_scene.h"
#include "worker/scene/scene_loader.h"
#include "worker/scene_cache.h"

namespace tilecast::worker {
namespace {

namespace fs = std::filesystem;
using Stream = grpc::ClientReaderWriter<v1::AttachRequest, v1::AttachResponse>;

constexpr size_t kMaxResultBatchBytes = 1 << 20;
constexpr size_t kResultBatchTiles = 32;
constexpr absl::Duration kResultLinger = absl::Milliseconds(10);

int64_t GeometryBytes(const SceneDesc& desc) {
  int64_t bytes = 0;
  for (const auto& mesh : desc.meshes) {
    bytes += int64_t(mesh->positions.size() + mesh->normals.size()) * 12 +
             int64_t(mesh->triangles.size()) * 12 + int64_t(mesh->triangle_materials.size()) * 4;
  }
  return bytes + int64_t(desc.spheres.size()) * int64_t(sizeof(SphereDesc));
}

}  // namespace

std::string WorkerOptions::ToString() const {
  return absl::StrFormat(
      "coordinator=%s threads=%d max_in_flight=%d cache_mb=%d cache_dir=%s name=%s "
      "reconnect_timeout=%s drain_timeout=%s health_listen=%s",
      coordinator, threads, max_in_flight, cache_bytes >> 20, cache_dir.string(), name,
      absl::FormatDuration(reconnect_timeout), absl::FormatDuration(drain_timeout), health_listen);
}

class Worker::Impl {
 public:
  explicit Impl(WorkerOptions options)
      : options_(std::move(options)), cache_(options_.cache_bytes) {}
  ~Impl() { Stop(); }

  absl::Status Start();
  void Drain();
  absl::Status Wait();
  void Stop();
  int health_port() const { return health_port_; }

 private:
  struct Job {
    std::string id;
    std::string digest;
    v1::SceneBundle bundle;
    RenderSettings settings;
    TilePrecision tile_precision = TilePrecision::kFloat32;  // Of this job's TileResult.rgba.
    bool failed = false;
    std::shared_ptr<const RenderScene> scene;  // Set at first use; keeps it from eviction.
  };
  struct Task {
    std::shared_ptr<Job> job;
    int32_t tile = 0;
    TileRect rect;
    uint64_t session = 0;
  };
  struct Running {
    Job* job;
    int32_t tile;
    CancelToken* token;
  };

  void SessionLoop();
  bool RunSession(absl::Status* end);
  void HandleLocked(v1::AttachResponse& message);
  void SenderLoop(Stream* stream, uint64_t session, absl::Duration heartbeat);
  void RenderLoop();
  void FailJobLocked(Job& job, const absl::Status& status);
  void DropQueuedLocked(const std::function<bool(const Task&)>& match);
  absl::StatusOr<SceneCache::Built> BuildScene(const Job& job);
  absl::Status FetchFile(const v1::BundleFile& file, const fs::path& dest);
  v1::WorkerCounters Counters();

  WorkerOptions options_;
  bool own_cache_dir_ = false;
  std::unique_ptr<v1::WorkerService::Stub> stub_;
  std::unique_ptr<grpc::Server> health_server_;
  int health_port_ = 0;
  SceneCache cache_;

  std::mutex mu_;
  std::condition_variable work_cv_;
  std::condition_variable send_cv_;
  std::condition_variable done_cv_;
  std::deque<Task> queue_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::set<Running*> running_;
  std::vector<v1::AttachRequest> control_out_;
  std::vector<v1::TileResult> results_out_;
  size_t results_bytes_ = 0;
  absl::Time first_result_time_;
  uint64_t session_ = 0;
  bool session_active_ = false;
  grpc::ClientContext* session_context_ = nullptr;
  bool draining_ = false;
  bool trim_cache_ = false;  // A job ended: let the sender trim the cache (outside mu_).
  bool stopping_ = false;
  bool finished_ = false;
  absl::Status final_status_;
  uint64_t file_seq_ = 0;

  std::atomic<int64_t> tiles_rendered_{0}, tiles_cancelled_{0}, scene_builds_{0}, cache_hits_{0},
      files_fetched_{0}, bytes_fetched_{0};
  std::atomic<uint64_t> rays_{0};

  std::thread session_thread_;
  std::vector<std::thread> render_threads_;
};

absl::Status Worker::Impl::Start() {
  if (options_.coordinator.empty()) {
    return absl::InvalidArgumentError("--coordinator: required (HOST:PORT)");
  }
  if (options_.threads <= 0)
    options_.threads = int(std::max(1u, std::thread::hardware_concurrency()));
  options_.max_in_flight = std::max(options_.max_in_flight, options_.threads);
  if (options_.name.empty()) {
    char host[256] = {};
    gethostname(host, sizeof(host) - 1);
    options_.name = absl::StrCat(host, "-", getpid());
  }
  std::error_code ec;
  if (options_.cache_dir.empty()) {
    options_.cache_dir = fs::temp_directory_path() / absl::StrCat("tilecast-worker-", getpid(), "-",
                                                                  absl::ToUnixNanos(absl::Now()));
    own_cache_dir_ = true;
  }
  fs::create_directories(options_.cache_dir / "files", ec);
  fs::create_directories(options_.cache_dir / "bundles", ec);
  if (ec) {
    return absl::FailedPreconditionError(
        absl::StrCat("--cache-dir \"", options_.cache_dir.string(), "\": ", ec.message()));
  }
  if (!options_.health_listen.empty()) {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    grpc::ServerBuilder builder;
    rpc::ConfigureServer(builder, {options_.keepalive_time, options_.keepalive_timeout});
    builder.AddListeningPort(options_.health_listen, grpc::InsecureServerCredentials(),
                             &health_port_);
    health_server_ = builder.BuildAndStart();
    if (health_server_ == nullptr || health_port_ == 0) {
      return absl::UnavailableError(
          absl::StrCat("--health-listen ", options_.health_listen, ": cannot bind"));
    }
    health_server_->GetHealthCheckService()->SetServingStatus(true);
  }
  stub_ = v1::WorkerService::NewStub(
      options_.channel != nullptr
          ? options_.channel
          : rpc::MakeChannel(options_.coordinator,
                             {options_.keepalive_time, options_.keepalive_timeout}));
  for (int i = 0; i < options_.threads; ++i) render_threads_.emplace_back([this] { RenderLoop(); });
  session_thread_ = std::thread([this] { SessionLoop(); });
  spdlog::info("event=worker_started health_port={} {}", health_port_, options_.ToString());
  return absl::OkStatus();
}

void Worker::Impl::Drain() {
  std::lock_guard<std::mutex> lock(mu_);
  if (draining_ || stopping_) return;
  draining_ = true;
  spdlog::info("event=worker_draining queued={} rendering={}", queue_.size(), running_.size());
  if (health_server_ != nullptr) health_server_->GetHealthCheckService()->SetServingStatus(false);
  if (session_active_) {
    v1::AttachRequest drain;
    drain.mutable_drain();
    control_out_.push_back(std::move(drain));
    v1::AttachRequest back;
    for (const Task& t : queue_) {
      auto* ref = back.mutable_return_tiles()->add_tiles();
      ref->set_job_id(t.job->id);
      ref->set_tile_index(t.tile);
    }
    if (!queue_.empty()) control_out_.push_back(std::move(back));
  }
  queue_.clear();
  send_cv_.notify_all();
  done_cv_.notify_all();
}

absl::Status Worker::Impl::Wait() {
  std::unique_lock<std::mutex> lock(mu_);
  if (draining_) {
    const bool drained = done_cv_.wait_for(lock, absl::ToChronoMilliseconds(options_.drain_timeout),
                                           [&] { return finished_; });
    if (!drained) {
      lock.unlock();
      spdlog::warn("event=drain_timeout");
      Stop();
      return absl::DeadlineExceededError("drain did not finish within --drain-timeout");
    }
  }
  done_cv_.wait(lock, [&] { return finished_; });
  return final_status_;
}

void Worker::Impl::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ && !session_thread_.joinable()) return;
    stopping_ = true;
    if (session_context_ != nullptr) session_context_->TryCancel();
    for (Running* r : running_) r->token->Cancel();
  }
  work_cv_.notify_all();
  send_cv_.notify_all();
  done_cv_.notify_all();
  if (session_thread_.joinable()) session_thread_.join();
  for (auto& t : render_threads_) {
    if (t.joinable()) t.join();
  }
  render_threads_.clear();
  if (health_server_ != nullptr) {
    health_server_->Shutdown(rpc::DeadlineAfter(absl::Milliseconds(200)));
    health_server_->Wait();
    health_server_.reset();
  }
  if (own_cache_dir_) {
    std::error_code ec;
    fs::remove_all(options_.cache_dir, ec);
    own_cache_dir_ = false;
  }
}

void Worker::Impl::SessionLoop() {
  absl::Time last_connected = absl::Now();
  absl::Duration backoff = absl::Milliseconds(100);
  absl::Status last_error;
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopping_ || draining_) break;  // Not connected: nothing to hand back.
    }
    const bool registered = RunSession(&last_error);
    std::unique_lock<std::mutex> lock(mu_);
    if (stopping_ || draining_) break;
    if (registered) {
      last_connected = absl::Now();
      backoff = absl::Milliseconds(100);
    }
    if (absl::Now() - last_connected > options_.reconnect_timeout) {
      final_status_ = absl::UnavailableError(absl::StrCat(
          "coordinator ", options_.coordinator, " unreachable for ",
          absl::FormatDuration(options_.reconnect_timeout), ": ", last_error.message()));
      spdlog::error("event=giving_up error=\"{}\"", std::string(final_status_.message()));
      break;
    }
    work_cv_.wait_for(lock, absl::ToChronoMilliseconds(backoff), [&] { return stopping_; });
    backoff = std::min(backoff * 2, absl::Seconds(2));
  }
  std::lock_guard<std::mutex> lock(mu_);
  finished_ = true;
  stopping_ = true;  // Render threads exit.
  work_cv_.notify_all();
  done_cv_.notify_all();
}

bool Worker::Impl::RunSession(absl::Status* end) {
  grpc::ClientContext context;
  // The Attach stream lives as long as the session, so it has no deadline; liveness is covered
  // by heartbeats (coordinator side) and HTTP/2 keepalive (both sides).
  uint64_t session = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return false;
    session_context_ = &context;
    session = ++session_;
  }
  std::unique_ptr<Stream> stream = stub_->Attach(&context);
  v1::AttachRequest reg;
  reg.mutable_register_()->set_name(options_.name);
  reg.mutable_register_()->set_threads(options_.threads);
  reg.mutable_register_()->set_max_in_flight(options_.max_in_flight);
  reg.mutable_register_()->set_protocol_version(1);
  v1::AttachResponse first;
  bool registered = false;
  // A watchdog cancels the stream if the coordinator does not answer in time.
  std::thread watchdog;
  std::mutex wd_mu;
  std::condition_variable wd_cv;
  bool wd_done = false;
  watchdog = std::thread([&] {
    std::unique_lock<std::mutex> lock(wd_mu);
    if (!wd_cv.wait_for(lock, absl::ToChronoMilliseconds(options_.rpc_timeout),
                        [&] { return wd_done; })) {
      context.TryCancel();
    }
  });
  if (stream->Write(reg) && stream->Read(&first) && first.has_registered()) registered = true;
  {
    std::lock_guard<std::mutex> lock(wd_mu);
    wd_done = true;
  }
  wd_cv.notify_all();
  watchdog.join();

  std::thread sender;
  if (registered) {
    absl::Duration heartbeat_timeout =
        absl::Seconds(first.registered().heartbeat_timeout().seconds()) +
        absl::Nanoseconds(first.registered().heartbeat_timeout().nanos());
    const absl::Duration interval = std::max(absl::Milliseconds(50), heartbeat_timeout / 4);
    spdlog::info("event=registered worker_id={} coordinator={} heartbeat={}",
                 first.registered().worker_id(), options_.coordinator,
                 absl::FormatDuration(interval));
    {
      std::lock_guard<std::mutex> lock(mu_);
      session_active_ = true;
      if (draining_) {  // Drain() ran while connecting.
        v1::AttachRequest drain;
        drain.mutable_drain();
        control_out_.push_back(std::move(drain));
      }
    }
    sender = std::thread(
        [this, s = stream.get(), session, interval] { SenderLoop(s, session, interval); });
    v1::AttachResponse message;
    while (stream->Read(&message)) {
      std::lock_guard<std::mutex> lock(mu_);
      HandleLocked(message);
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    session_active_ = false;
    ++session_;  // Results of this session's tiles are no longer sent.
    for (Running* r : running_) r->token->Cancel();
    queue_.clear();
    jobs_.clear();
    results_out_.clear();
    results_bytes_ = 0;
    control_out_.clear();
  }
  send_cv_.notify_all();
  if (sender.joinable()) sender.join();
  grpc::Status status = stream->Finish();
  {
    std::lock_guard<std::mutex> lock(mu_);
    session_context_ = nullptr;
  }
  *end = wire::FromGrpcStatus(status);
  if (registered) {
    spdlog::log(status.ok() ? spdlog::level::info : spdlog::level::warn,
                "event=session_ended code={} error=\"{}\"", int(status.error_code()),
                status.error_message());
  } else {
    spdlog::debug("event=connect_failed code={} error=\"{}\"", int(status.error_code()),
                  status.error_message());
  }
  return registered;
}

void Worker::Impl::DropQueuedLocked(const std::function<bool(const Task&)>& match) {
  std::deque<Task> kept;
  for (Task& t : queue_) {
    if (match(t)) {
      ++tiles_cancelled_;
    } else {
      kept.push_back(std::move(t));
    }
  }
  queue_.swap(kept);
}

void Worker::Impl::HandleLocked(v1::AttachResponse& message) {
  if (message.has_assignments()) {
    auto& a = *message.mutable_assignments();
    for (auto& spec : *a.mutable_jobs()) {
      auto& job = jobs_[spec.job_id()];
      if (job != nullptr) continue;
      job = std::make_shared<Job>();
      job->id = spec.job_id();
      job->digest = spec.bundle_digest();
      job->bundle = std::move(*spec.mutable_bundle());
      job->settings = wire::FromProto(spec.settings());
      // The coordinator validated the precision, so an unknown value means a newer coordinator;
      // guessing an encoding would give it tiles it decodes wrongly, so the job fails instead.
      absl::StatusOr<TilePrecision> precision =
          wire::FromProto(spec.tile_precision(), "JobSpec.tile_precision");
      if (precision.ok()) {
        job->tile_precision = *precision;
      } else {
        FailJobLocked(*job, precision.status());
      }
    }
    v1::AttachRequest back;
    for (const auto& t : a.tiles()) {
      auto it = jobs_.find(t.job_id());
      if (draining_ || it == jobs_.end() || it->second->failed) {
        auto* ref = back.mutable_return_tiles()->add_tiles();
        ref->set_job_id(t.job_id());
        ref->set_tile_index(t.tile_index());
        continue;
      }
      queue_.push_back(Task{it->second, t.tile_index(), wire::FromProto(t.rect()), session_});
    }
    if (back.has_return_tiles()) {
      control_out_.push_back(std::move(back));
      send_cv_.notify_all();
    }
    work_cv_.notify_all();
  } else if (message.has_cancel()) {
    for (const std::string& id : message.cancel().job_ids()) {
      DropQueuedLocked([&](const Task& t) { return t.job->id == id; });
      for (Running* r : running_) {
        if (r->job->id == id) r->token->Cancel();
      }
      jobs_.erase(id);
    }
    if (message.cancel().job_ids_size() > 0) trim_cache_ = true;
    for (const auto& ref : message.cancel().tiles()) {
      DropQueuedLocked(
          [&](const Task& t) { return t.tile == ref.tile_index() && t.job->id == ref.job_id(); });
      for (Running* r : running_) {
        if (r->tile == ref.tile_index() && r->job->id == ref.job_id()) r->token->Cancel();
      }
    }
    send_cv_.notify_all();
  }
}

v1::WorkerCounters Worker::Impl::Counters() {
  v1::WorkerCounters c;
  c.set_tiles_rendered(tiles_rendered_);
  c.set_tiles_cancelled(tiles_cancelled_);
  c.set_scene_builds(scene_builds_);
  c.set_scene_cache_hits(cache_hits_);
  c.set_files_fetched(files_fetched_);
  c.set_bytes_fetched(bytes_fetched_);
  c.set_cached_scenes(cache_.size());
  c.set_cache_bytes(cache_.bytes());
  c.set_cache_evictions(cache_.evictions());
  c.set_rays(rays_);
  return c;
}

void Worker::Impl::SenderLoop(Stream* stream, uint64_t session, absl::Duration heartbeat) {
  absl::Time next_heartbeat = absl::Now();
  while (true) {
    std::vector<v1::AttachRequest> control;
    v1::AttachRequest results;
    bool drained = false;
    bool trim = false;
    {
      std::unique_lock<std::mutex> lock(mu_);
      // Results linger up to kResultLinger so that several travel in one message: fewer
      // writes and wake-ups on both sides. They go at once when the batch is full, when the
      // worker has nothing else to render (end of a job), and with control messages.
      const auto ready = [&] {
        if (stopping_ || session_ != session || !control_out_.empty()) return true;
        if (draining_ && queue_.empty() && running_.empty()) return true;
        if (results_out_.empty()) return false;
        return results_out_.size() >= kResultBatchTiles || results_bytes_ >= kMaxResultBatchBytes ||
               (queue_.empty() && running_.empty()) ||
               absl::Now() >= first_result_time_ + kResultLinger;
      };
      while (!ready()) {
        absl::Time wake = next_heartbeat;
        if (!results_out_.empty()) wake = std::min(wake, first_result_time_ + kResultLinger);
        if (absl::Now() >= next_heartbeat) break;
        send_cv_.wait_for(lock, absl::ToChronoMicroseconds(wake - absl::Now()));
      }
      if (stopping_ || session_ != session) return;
      control.swap(control_out_);
      size_t bytes = 0, taken = 0;
      for (; taken < results_out_.size() && bytes < kMaxResultBatchBytes; ++taken) {
        bytes += results_out_[taken].rgba().size();
        *results.mutable_results()->add_results() = std::move(results_out_[taken]);
      }
      results_out_.erase(results_out_.begin(), results_out_.begin() + long(taken));
      results_bytes_ -= bytes;
      first_result_time_ = absl::Now();
      drained = draining_ && queue_.empty() && running_.empty() && results_out_.empty();
      trim = std::exchange(trim_cache_, false);
    }
    if (trim) cache_.Trim();
    bool ok = true;
    for (const auto& m : control) ok = ok && stream->Write(m);
    if (ok && results.has_results()) ok = stream->Write(results);
    if (ok && absl::Now() >= next_heartbeat) {
      v1::AttachRequest hb;
      *hb.mutable_heartbeat()->mutable_counters() = Counters();
      {
        std::lock_guard<std::mutex> lock(mu_);
        hb.mutable_heartbeat()->set_tiles_held(int32_t(queue_.size() + running_.size()));
      }
      ok = stream->Write(hb);
      next_heartbeat = absl::Now() + heartbeat;
    }
    if (!ok) return;  // The stream broke; the session thread notices on Read.
    if (drained) {
      // Everything is delivered: say goodbye; the coordinator closes the stream.
      v1::AttachRequest hb;
      *hb.mutable_heartbeat()->mutable_counters() = Counters();
      stream->Write(hb);
      stream->WritesDone();
      spdlog::info("event=drained");
      return;
    }
  }
}

void Worker::Impl::FailJobLocked(Job& job, const absl::Status& status) {
  if (job.failed) return;
  job.failed = true;
  DropQueuedLocked([&](const Task& t) { return t.job.get() == &job; });
  spdlog::error("event=job_failed job={} error=\"{}\"", job.id, std::string(status.message()));
  v1::AttachRequest m;
  m.mutable_job_failure()->set_job_id(job.id);
  m.mutable_job_failure()->set_code(int32_t(status.code()));
  m.mutable_job_failure()->set_message(std::string(status.message()));
  control_out_.push_back(std::move(m));
  send_cv_.notify_all();
}

void Worker::Impl::RenderLoop() {
  while (true) {
    std::unique_lock<std::mutex> lock(mu_);
    work_cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
    if (stopping_) return;
    Task task = std::move(queue_.front());
    queue_.pop_front();
    if (task.session != session_ || task.job->failed) continue;
    CancelToken token;
    Running running{task.job.get(), task.tile, &token};
    running_.insert(&running);
    std::shared_ptr<const RenderScene> scene = task.job->scene;
    lock.unlock();

    absl::Status status;
    bool hit = true;
    if (scene == nullptr) {
      absl::StatusOr<std::shared_ptr<const RenderScene>> got = cache_.Get(
          task.job->digest, [&] { return BuildScene(*task.job); }, &hit);
      if (got.ok()) {
        scene = *got;
      } else {
        status = got.status();
      }
      if (!hit && got.ok()) ++scene_builds_;
    }
    v1::TileResult result;
    RenderStats stats;
    if (status.ok()) {
      if (hit) ++cache_hits_;
      std::vector<float> pixels(size_t(task.rect.pixel_count()) * 4);
      const absl::Time start = absl::Now();
      status = RenderTile(*scene, task.job->settings, task.rect, &token, pixels, &stats);
      result.set_render_micros(absl::ToInt64Microseconds(absl::Now() - start));
      // The one place tile pixels are encoded for the wire.
      if (status.ok()) result.set_rgba(EncodeTilePixels(pixels, task.job->tile_precision));
    }
    lock.lock();
    running_.erase(&running);
    if (task.job->scene == nullptr && scene != nullptr) task.job->scene = scene;
    if (token.cancelled() || status.code() == absl::StatusCode::kCancelled) {
      ++tiles_cancelled_;
    } else if (!status.ok()) {
      if (task.session == session_) FailJobLocked(*task.job, status);
    } else {
      ++tiles_rendered_;
      rays_ += stats.total_rays();
      if (task.session == session_ && session_active_) {
        result.set_job_id(task.job->id);
        result.set_tile_index(task.tile);
        *result.mutable_rect() = wire::ToProto(task.rect);
        *result.mutable_rays() = wire::ToProto(stats);
        if (results_out_.empty()) first_result_time_ = absl::Now();
        results_bytes_ += result.rgba().size();
        results_out_.push_back(std::move(result));
      }
    }
    // Wake the sender only when it has something to decide (see SenderLoop).
    const bool idle = queue_.empty() && running_.empty();
    if (results_out_.size() <= 1 || results_out_.size() >= kResultBatchTiles || idle || draining_ ||
        !control_out_.empty()) {
      send_cv_.notify_all();
    }
  }
}

absl::Status Worker::Impl::FetchFile(const v1::BundleFile& file, const fs::path& dest) {
  std::error_code ec;
  if (fs::exists(dest, ec)) return absl::OkStatus();  // Verified when it was stored.
  fs::path temp;
  {
    std::lock_guard<std::mutex> lock(mu_);
    temp = dest.string() + absl::StrCat(".part", ++file_seq_);
  }
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(options_.rpc_timeout));
  v1::FetchBlobRequest request;
  request.set_digest(file.digest());
  auto reader = stub_->FetchBlob(&context, request);
  std::ofstream out(temp, std::ios::binary | std::ios::trunc);
  rpc::Sha256 hash;
  v1::FetchBlobResponse chunk;
  int64_t received = 0;
  while (reader->Read(&chunk)) {
    out.write(chunk.data().data(), std::streamsize(chunk.data().size()));
    hash.Update(chunk.data().data(), chunk.data().size());
    received += int64_t(chunk.data().size());
  }
  out.close();
  grpc::Status status = reader->Finish();
  const std::string digest = hash.HexDigest();
  if (!status.ok() || !out || digest != file.digest()) {
    fs::remove(temp, ec);
    if (!status.ok()) {
      return absl::Status(wire::FromGrpcStatus(status).code(),
                          absl::StrCat("fetching \"", file.path(),
                                       "\" from the coordinator: ", status.error_message()));
    }
    return absl::DataLossError(absl::StrCat("fetching \"", file.path(), "\": digest mismatch"));
  }
  fs::rename(temp, dest, ec);
  if (ec) return absl::InternalError(absl::StrCat("storing \"", file.path(), "\": ", ec.message()));
  ++files_fetched_;
  bytes_fetched_ += received;
  return absl::OkStatus();
}

absl::StatusOr<SceneCache::Built> Worker::Impl::BuildScene(const Job& job) {
  const absl::Time start = absl::Now();
  const fs::path dir = options_.cache_dir / "bundles" / job.digest;
  std::error_code ec;
  for (const v1::BundleFile& f : job.bundle.files()) {
    const fs::path stored = options_.cache_dir / "files" / f.digest();
    if (absl::Status s = FetchFile(f, stored); !s.ok()) return s;
    const fs::path placed = dir / f.path();
    fs::create_directories(placed.parent_path(), ec);
    if (!fs::exists(placed, ec)) {
      fs::create_hard_link(stored, placed, ec);
      if (ec) fs::copy_file(stored, placed, fs::copy_options::overwrite_existing, ec);
      if (ec)
        return absl::InternalError(absl::StrCat("placing \"", f.path(), "\": ", ec.message()));
    }
  }
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(dir / job.bundle.scene_path());
  if (!desc.ok()) return desc.status();
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(*desc);
  if (!scene.ok()) return scene.status();
  SceneCache::Built built{*scene, GeometryBytes(*desc) + (*scene)->bvh_bytes()};
  spdlog::info("event=scene_built bundle={} scene={} seconds={:.3f} bytes={}",
               job.digest.substr(0, 12), job.bundle.scene_path(),
               absl::ToDoubleSeconds(absl::Now() - start), built.bytes);
  return built;
}

absl::StatusOr<std::unique_ptr<Worker>> Worker::Start(WorkerOptions options) {
  auto impl = std::make_unique<Impl>(std::move(options));
  if (absl::Status s = impl->Start(); !s.ok()) return s;
  return std::unique_ptr<Worker>(new Worker(std::move(impl)));
}

Worker::Worker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Worker::~Worker() = default;
void Worker::Drain() { impl_->Drain(); }
absl::Status Worker::Wait() { return impl_->Wait(); }
int Worker::health_port() const { return impl_->health_port(); }

}  // namespace tilecast::worker
