// Worker internals: the pump. It owns the Attach stream and the threads and feeds every event
// into the WorkerSession (session.h), which decides what happens; the pump only carries the
// decisions out. Threads: the pump thread (opens, writes, half-closes and finishes the stream,
// runs the session's timers), one reader per stream, the RenderPool and the SceneProvider's
// threads. The session and the pump's stream state are guarded by mu_; gRPC calls are made
// without holding it.
#include "worker/worker.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <deque>
#include <optional>
#include <system_error>
#include <thread>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "common/metrics/metrics.h"
#include "common/rpc/channel.h"
#include "common/sync/sync.h"
#include "common/wire/wire.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/image/texture_images.h"
#include "worker/metrics.h"
#include "worker/render_pool.h"
#include "worker/scene_cache.h"
#include "worker/scene_provider.h"
#include "worker/session.h"

namespace tilecast::worker {
namespace {

namespace fs = std::filesystem;
using Stream = grpc::ClientReaderWriter<v1::AttachRequest, v1::AttachResponse>;

// Scenes are built two at a time: a second job's scene need not wait for a slow first one, and
// more would compete with the render threads for cores and memory.
constexpr int kSceneBuildThreads = 2;
// How long the pump waits for the channel to connect before opening a stream (a coordinator
// that is down costs each attempt this much, on top of the session's back-off).
constexpr absl::Duration kConnectWait = absl::Milliseconds(500);

}  // namespace

std::string WorkerOptions::ToString() const {
  return absl::StrFormat(
      "coordinator=%s threads=%d max_in_flight=%d cache_mb=%d cache_dir=%s disk_cache_mb=%d "
      "texture_cache_mb=%d name=%s reconnect_timeout=%s drain_timeout=%s health_listen=%s "
      "metrics_listen=%s",
      coordinator, threads, max_in_flight, cache_bytes >> 20, cache_dir.string(),
      disk_cache_bytes >> 20, texture_cache_mb, name, absl::FormatDuration(reconnect_timeout),
      absl::FormatDuration(drain_timeout), health_listen, metrics_listen);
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
  int metrics_port() const { return metrics_ != nullptr ? metrics_->port() : 0; }

 private:
  // Takes the session's actions: renders, cancels and scene requests are handed over at once
  // (they do not block), stream work is left for the pump thread. Called after every input.
  void ExecuteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void PumpLoop();
  void ReadLoop(Stream* stream);
  bool PumpHasWork() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  bool Finished() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return finished_; }
  void OnRenderDone(RenderOutcome outcome);
  void OnSceneDone(BuildTicket ticket, absl::StatusOr<std::shared_ptr<const RenderScene>> scene,
                   bool built);
  // The session owns the tile counters; the scene storage ones are read as the heartbeat goes.
  void AddStorageCounters(v1::AttachRequest& heartbeat) const;
  // What one metrics scrape reads (worker/metrics.h): one short critical section of mu_.
  WorkerMetricsSnapshot MetricsSnapshot() const ABSL_LOCKS_EXCLUDED(mu_);

  // Set up by Start() before any thread runs, read-only afterwards.
  WorkerOptions options_;
  bool own_cache_dir_ = false;
  std::shared_ptr<grpc::Channel> dialled_channel_;  // Null for an in-process channel.
  std::unique_ptr<v1::WorkerService::Stub> stub_;
  std::unique_ptr<grpc::Server> health_server_;
  int health_port_ = 0;
  SceneCache cache_;  // Thread-safe.
  std::unique_ptr<BundleSceneBuilder> builder_;
  std::unique_ptr<RenderPool> pool_;
  std::unique_ptr<SceneProvider> provider_;
  // Started last in Start and stopped first in Stop, each time without mu_ (a scrape takes it,
  // and stopping waits for a scrape in progress).
  std::unique_ptr<metrics::MetricsEndpoint> metrics_;
  // Tile result pixels written on the stream; only the pump thread adds to it.
  std::atomic<int64_t> result_bytes_sent_{0};

  mutable Mutex mu_;
  std::optional<WorkerSession> session_ ABSL_GUARDED_BY(mu_);
  // Stream work for the pump thread, the only one that writes on or finishes the stream.
  std::deque<v1::AttachRequest> outgoing_ ABSL_GUARDED_BY(mu_);
  bool open_stream_ ABSL_GUARDED_BY(mu_) = false;
  bool cancel_stream_ ABSL_GUARDED_BY(mu_) = false;
  bool half_close_ ABSL_GUARDED_BY(mu_) = false;
  bool trim_cache_ ABSL_GUARDED_BY(mu_) = false;
  bool read_ended_ ABSL_GUARDED_BY(mu_) = false;  // The reader saw the stream end.
  // The wake-up time the pump waits for; an input that makes it earlier wakes the pump.
  absl::Time pump_wake_ ABSL_GUARDED_BY(mu_) = absl::InfiniteFuture();
  // The open stream's context, so that Stop() can cancel a blocked Read or Write.
  grpc::ClientContext* context_ ABSL_GUARDED_BY(mu_) = nullptr;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  bool stopped_ ABSL_GUARDED_BY(mu_) = false;  // Stop() ran (or runs) to its end once.
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status final_status_ ABSL_GUARDED_BY(mu_);
  // The metrics the session does not count: render time per tile and the scene lookups.
  metrics::HistogramCounts tile_render_ ABSL_GUARDED_BY(mu_){metrics::LatencyBucketsSeconds()};
  int64_t scene_cache_hits_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t scene_cache_misses_ ABSL_GUARDED_BY(mu_) = 0;

  std::thread pump_thread_;  // Started by Start(), joined by Stop().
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
  ConfigureTextureCache(options_.texture_cache_mb);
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
  std::shared_ptr<grpc::Channel> channel = options_.channel;
  if (channel == nullptr) {
    absl::StatusOr<std::shared_ptr<grpc::Channel>> dialled =
        rpc::MakeChannel(options_.coordinator, options_.security,
                         {options_.keepalive_time, options_.keepalive_timeout});
    if (!dialled.ok()) return dialled.status();
    channel = *std::move(dialled);
  }
  // An in-process channel (the embedded default) has no connectivity state to wait on.
  if (options_.channel == nullptr) dialled_channel_ = channel;
  stub_ = v1::WorkerService::NewStub(channel);
  builder_ = std::make_unique<BundleSceneBuilder>(stub_.get(), options_.cache_dir,
                                                  options_.rpc_timeout, options_.disk_cache_bytes);
  // Before any build: what a killed worker left half written goes, the rest is indexed.
  absl::StatusOr<DiskCache::Recovered> recovered = builder_->disk().Recover();
  if (!recovered.ok()) return recovered.status();
  for (const std::string& path : recovered->removed) {
    spdlog::info("event=disk_cache_leftover_removed dir={} path={}", options_.cache_dir.string(),
                 path);
  }
  spdlog::info(
      "event=disk_cache_ready dir={} files={} bytes={} limit_bytes={} removed={} "
      "removed_bytes={} evicted={}",
      options_.cache_dir.string(), recovered->files, recovered->bytes,
      builder_->disk().limit_bytes(), recovered->removed.size(), recovered->removed_bytes,
      recovered->evicted);
  pool_ = std::make_unique<RenderPool>(
      options_.threads, [this](RenderOutcome outcome) { OnRenderDone(std::move(outcome)); });
  provider_ = std::make_unique<SceneProvider>(
      &cache_, [this](const SceneRequest& request) { return builder_->Build(request); },
      kSceneBuildThreads,
      [this](BuildTicket ticket, absl::StatusOr<std::shared_ptr<const RenderScene>> scene,
             bool built) { OnSceneDone(ticket, std::move(scene), built); });
  {
    MutexLock lock(&mu_);
    const absl::Time now = absl::Now();
    WorkerSession::Options session;
    session.coordinator = options_.coordinator;
    session.name = options_.name;
    session.threads = options_.threads;
    session.max_in_flight = options_.max_in_flight;
    session.reconnect_timeout = options_.reconnect_timeout;
    session.register_timeout = options_.rpc_timeout;
    session_.emplace(std::move(session), now);
    session_->Start(now);
    ExecuteLocked();
  }
  if (!options_.metrics_listen.empty()) {
    absl::StatusOr<std::unique_ptr<metrics::MetricsEndpoint>> endpoint =
        metrics::MetricsEndpoint::Start(options_.metrics_listen, "--metrics-listen",
                                        [this] { return WorkerMetricFamilies(MetricsSnapshot()); });
    if (!endpoint.ok()) return endpoint.status();
    metrics_ = *std::move(endpoint);
  }
  pump_thread_ = std::thread([this] { PumpLoop(); });
  spdlog::info("event=worker_started health_port={} {}", health_port_, options_.ToString());
  return absl::OkStatus();
}

void Worker::Impl::ExecuteLocked() {
  SessionActions actions = session_->TakeActions();
  for (RenderRequest& r : actions.render) pool_->Submit(std::move(r));
  for (RenderTicket t : actions.cancel) pool_->Cancel(t);
  for (SceneRequest& s : actions.build) provider_->Request(std::move(s));
  for (v1::AttachRequest& m : actions.messages) {
    if (m.has_heartbeat()) {  // The session knows jobs, not the cache's contents.
      for (std::string& digest : cache_.Digests(64)) {
        m.mutable_heartbeat()->add_cached_bundles(std::move(digest));
      }
    }
    outgoing_.push_back(std::move(m));
  }
  open_stream_ |= actions.open_stream;
  cancel_stream_ |= actions.cancel_stream;
  half_close_ |= actions.half_close;
  trim_cache_ |= actions.trim_cache;
}

void Worker::Impl::OnRenderDone(RenderOutcome outcome) {
  MutexLock lock(&mu_);
  if (stopping_) return;
  if (outcome.status.ok()) tile_render_.Observe(double(outcome.render_micros) * 1e-6);
  session_->OnRenderDone(std::move(outcome), absl::Now());
  ExecuteLocked();
}

void Worker::Impl::OnSceneDone(BuildTicket ticket,
                               absl::StatusOr<std::shared_ptr<const RenderScene>> scene,
                               bool built) {
  MutexLock lock(&mu_);
  if (stopping_) return;
  // A hit: the cache held the scene (or another job's request was building it); a miss: this
  // request loaded and built it, or failed to.
  if (scene.ok() && !built) {
    ++scene_cache_hits_;
  } else {
    ++scene_cache_misses_;
  }
  if (scene.ok()) {
    session_->OnSceneReady(ticket, *std::move(scene), built, absl::Now());
  } else {
    session_->OnSceneFailed(ticket, scene.status(), absl::Now());
  }
  ExecuteLocked();
}

void Worker::Impl::Drain() {
  {
    MutexLock lock(&mu_);
    if (stopping_ || session_->draining()) return;
    session_->Drain(absl::Now());
    ExecuteLocked();
  }
  if (health_server_ != nullptr) health_server_->GetHealthCheckService()->SetServingStatus(false);
}

absl::Status Worker::Impl::Wait() {
  {
    MutexLock lock(&mu_);
    const bool drained =
        !session_->draining() ||
        mu_.AwaitWithTimeout(absl::Condition(this, &Impl::Finished), options_.drain_timeout);
    if (drained) {
      mu_.Await(absl::Condition(this, &Impl::Finished));
      return final_status_;
    }
  }
  spdlog::warn("event=drain_timeout");
  Stop();
  return absl::DeadlineExceededError("drain did not finish within --drain-timeout");
}

void Worker::Impl::Stop() {
  {
    MutexLock lock(&mu_);
    if (stopped_) return;
    stopped_ = true;
    stopping_ = true;
    // Unblocks the reader's Read and a Write the pump may be blocked in.
    if (context_ != nullptr) context_->TryCancel();
  }
  metrics_.reset();  // Without mu_: it waits for a scrape in progress, which takes mu_.
  if (pump_thread_.joinable()) pump_thread_.join();
  // Tiles in progress are abandoned; the coordinator requeues them when the stream ends.
  if (provider_ != nullptr) provider_->Stop();
  if (pool_ != nullptr) pool_->Stop();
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
  MutexLock lock(&mu_);
  finished_ = true;
}

bool Worker::Impl::PumpHasWork() const {
  return stopping_ || read_ended_ || open_stream_ || cancel_stream_ || half_close_ || trim_cache_ ||
         !outgoing_.empty() || session_->finished() || session_->NextWakeup() < pump_wake_;
}

void Worker::Impl::ReadLoop(Stream* stream) {
  v1::AttachResponse message;
  while (stream->Read(&message)) {
    MutexLock lock(&mu_);
    if (stopping_) continue;  // Drains the stream until the cancel ends it.
    session_->OnMessage(message, absl::Now());
    ExecuteLocked();
  }
  MutexLock lock(&mu_);
  read_ended_ = true;
}

void Worker::Impl::AddStorageCounters(v1::AttachRequest& heartbeat) const {
  v1::WorkerCounters* c = heartbeat.mutable_heartbeat()->mutable_counters();
  c->set_files_fetched(builder_->files_fetched());
  c->set_bytes_fetched(builder_->bytes_fetched());
  c->set_cached_scenes(cache_.size());
  c->set_cache_bytes(cache_.bytes());
  c->set_cache_evictions(cache_.evictions());
  c->set_disk_cache_bytes(builder_->disk().bytes());
  c->set_disk_cache_evictions(builder_->disk().evictions());
}

WorkerMetricsSnapshot Worker::Impl::MetricsSnapshot() const {
  WorkerMetricsSnapshot s;
  s.render_threads = options_.threads;
  // The caches and the builder are thread-safe on their own.
  s.cached_scenes = cache_.size();
  s.scene_cache_bytes = cache_.bytes();
  s.scene_cache_evictions = cache_.evictions();
  s.disk_cache_bytes = builder_->disk().bytes();
  s.disk_cache_evictions = builder_->disk().evictions();
  s.files_fetched = builder_->files_fetched();
  s.bytes_received = builder_->bytes_fetched();
  s.bytes_sent = result_bytes_sent_.load(std::memory_order_relaxed);
  MutexLock lock(&mu_);
  const WorkerSession::Counters& counters = session_->counters();
  s.registered = session_->registered();
  s.render_threads_busy = session_->running_tiles();
  s.tiles_queued = session_->queued_tiles();
  s.tiles_rendered = counters.tiles_rendered;
  s.tiles_cancelled = counters.tiles_cancelled;
  s.rays = counters.rays;
  s.scene_cache_hits = scene_cache_hits_;
  s.scene_cache_misses = scene_cache_misses_;
  s.tile_render = tile_render_;
  return s;
}

void Worker::Impl::PumpLoop() {
  // The stream and its reader belong to this thread: it alone writes, half-closes and finishes
  // the stream, so no two threads ever write at once and Finish never races a Write.
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<Stream> stream;
  std::thread reader;
  bool write_failed = false;
  const auto close_stream = [&]() -> absl::Status {
    {
      MutexLock lock(&mu_);
      context_ = nullptr;
    }
    if (reader.joinable()) reader.join();
    const grpc::Status status = stream->Finish();
    stream.reset();
    context.reset();
    return wire::FromGrpcStatus(status);
  };
  while (true) {
    std::deque<v1::AttachRequest> writes;
    bool open = false, cancel = false, half_close = false, trim = false, closed = false;
    {
      MutexLock lock(&mu_);
      pump_wake_ = session_->NextWakeup();
      mu_.AwaitWithDeadline(absl::Condition(this, &Impl::PumpHasWork), pump_wake_);
      pump_wake_ = absl::InfiniteFuture();
      if (stopping_) break;
      session_->Tick(absl::Now());
      ExecuteLocked();
      if (session_->finished()) {
        final_status_ = session_->final_status();
        break;  // Only after the stream closed (or none was open).
      }
      closed = std::exchange(read_ended_, false);
      if (closed) {
        // What was queued for the closed stream has no reader any more.
        outgoing_.clear();
        cancel_stream_ = half_close_ = false;
      }
      writes.swap(outgoing_);
      open = std::exchange(open_stream_, false);
      cancel = std::exchange(cancel_stream_, false);
      half_close = std::exchange(half_close_, false);
      trim = std::exchange(trim_cache_, false);
    }
    if (trim) cache_.Trim();
    if (closed && stream != nullptr) {
      const absl::Status status = close_stream();
      MutexLock lock(&mu_);
      session_->OnStreamClosed(status, absl::Now());
      ExecuteLocked();
      continue;
    }
    if (cancel && context != nullptr) context->TryCancel();
    if (open) {
      // A channel whose coordinator went away sits in TRANSIENT_FAILURE and fails a new call at
      // once with the old error, reconnecting only on its own back-off (seconds after a
      // restarted coordinator is back). Asking it to connect, and waiting a little for that,
      // makes the stream below start on a fresh connection attempt.
      if (dialled_channel_ != nullptr) {
        dialled_channel_->WaitForConnected(rpc::DeadlineAfter(kConnectWait));
      }
      context = std::make_unique<grpc::ClientContext>();
      // The Attach stream lives as long as the session, so it has no deadline; liveness is
      // covered by heartbeats (coordinator side), HTTP/2 keepalive (both sides) and the
      // session's registration timeout.
      stream = stub_->Attach(context.get());
      write_failed = false;
      {
        MutexLock lock(&mu_);
        context_ = context.get();
        if (stopping_) context->TryCancel();
      }
      reader = std::thread([this, s = stream.get()] { ReadLoop(s); });
    }
    for (v1::AttachRequest& m : writes) {
      if (stream == nullptr || write_failed) break;
      if (m.has_heartbeat()) AddStorageCounters(m);
      int64_t pixel_bytes = 0;
      for (const v1::TileResult& r : m.results().results()) pixel_bytes += int64_t(r.rgba().size());
      if (!stream->Write(m)) {
        // The stream broke; cancelling it makes the reader see the end at once.
        write_failed = true;
        context->TryCancel();
      } else {
        result_bytes_sent_.fetch_add(pixel_bytes, std::memory_order_relaxed);
      }
    }
    if (half_close && stream != nullptr && !write_failed) stream->WritesDone();
  }
  if (stream != nullptr) {
    context->TryCancel();
    close_stream().IgnoreError();  // Stopping: how the stream ended no longer matters.
  }
  MutexLock lock(&mu_);
  finished_ = true;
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
int Worker::metrics_port() const { return impl_->metrics_port(); }

}  // namespace tilecast::worker
