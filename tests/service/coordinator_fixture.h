// The coordinator test fixture shared by the coordinator's and the dashboard's service tests: a
// coordinator on its in-process channel with a fake clock, scripted fake workers, and helpers to
// submit, watch and fetch jobs. Every wait is bounded.
#pragma once

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/rpc/digest.h"
#include "common/sync/sync.h"
#include "server/coordinator.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/image/image_io.h"

namespace tilecast::server {

namespace fs = std::filesystem;
inline constexpr absl::Duration kWait = absl::Seconds(10);  // Bound on every wait for an event.

class FakeClock {
 public:
  absl::Time Now() const { return absl::FromUnixNanos(nanos_.load()); }
  void Advance(absl::Duration d) { nanos_.fetch_add(absl::ToInt64Nanoseconds(d)); }

 private:
  std::atomic<int64_t> nanos_{absl::ToUnixNanos(absl::FromUnixSeconds(1'700'000'000))};
};

// A worker played by the test: it registers, records what the coordinator sends and sends
// exactly the results the test asks for.
class FakeWorker {
 public:
  // `threads` is also the worker's window: the coordinator starts it at that many tiles.
  // `token`: the join token, for a coordinator that authenticates workers.
  FakeWorker(const std::shared_ptr<grpc::Channel>& channel, int threads,
             const std::string& token = "")
      : stub_(v1::WorkerService::NewStub(channel)) {
    if (!token.empty()) context_.AddMetadata("authorization", "Bearer " + token);
    stream_ = stub_->Attach(&context_);
    v1::AttachRequest reg;
    reg.mutable_register_()->set_name("fake");
    reg.mutable_register_()->set_threads(threads);
    reg.mutable_register_()->set_max_in_flight(threads);
    reg.mutable_register_()->set_protocol_version(1);
    EXPECT_TRUE(stream_->Write(reg));
    reader_ = std::thread([this] {
      v1::AttachResponse msg;
      while (stream_->Read(&msg)) {
        MutexLock lock(&mu_);
        changed_.SignalAll();
        if (msg.has_registered()) id_ = msg.registered().worker_id();
        if (msg.has_assignments()) {
          for (const auto& t : msg.assignments().tiles()) assigned_.push_back(t);
        }
        if (msg.has_cancel()) {
          for (const auto& j : msg.cancel().job_ids()) cancelled_jobs_.push_back(j);
          for (const auto& t : msg.cancel().tiles()) cancelled_tiles_.push_back(t);
        }
      }
      MutexLock lock(&mu_);
      closed_ = true;
      changed_.SignalAll();
    });
  }
  ~FakeWorker() {
    context_.TryCancel();
    reader_.join();
    stream_->Finish();
  }

  std::string WaitRegistered() {
    MutexLock lock(&mu_);
    WaitUntilLocked([&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return !id_.empty(); });
    return id_;
  }
  // Waits until at least `n` tiles were assigned in all; returns them all.
  std::vector<v1::TileAssignment> WaitAssigned(size_t n) {
    MutexLock lock(&mu_);
    auto enough = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return assigned_.size() >= n; };
    WaitUntilLocked(enough);
    return {assigned_.begin(), assigned_.end()};
  }
  size_t assigned_count() {
    MutexLock lock(&mu_);
    return assigned_.size();
  }
  bool WaitJobCancelled(const std::string& job) {
    MutexLock lock(&mu_);
    auto seen = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
      return std::find(cancelled_jobs_.begin(), cancelled_jobs_.end(), job) !=
             cancelled_jobs_.end();
    };
    return WaitUntilLocked(seen);
  }
  bool WaitTileCancelled(const std::string& job, int tile) {
    MutexLock lock(&mu_);
    auto seen = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
      for (const auto& t : cancelled_tiles_) {
        if (t.job_id() == job && t.tile_index() == tile) return true;
      }
      return false;
    };
    return WaitUntilLocked(seen);
  }
  bool WaitClosed() {
    MutexLock lock(&mu_);
    return WaitUntilLocked([&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return closed_; });
  }

  // Sends one finished tile, every pixel `value` (float32 RGBA, as the worker would), with the
  // render time a worker would have measured.
  void SendResult(const v1::TileAssignment& tile, float value, int64_t rgba_bytes = -1,
                  int64_t render_micros = 0) {
    const int64_t pixels =
        int64_t(tile.rect().x1() - tile.rect().x0()) * (tile.rect().y1() - tile.rect().y0());
    std::vector<float> rgba(size_t(pixels) * 4, value);
    v1::AttachRequest msg;
    auto* r = msg.mutable_results()->add_results();
    r->set_job_id(tile.job_id());
    r->set_tile_index(tile.tile_index());
    *r->mutable_rect() = tile.rect();
    std::string bytes(reinterpret_cast<const char*>(rgba.data()), rgba.size() * sizeof(float));
    if (rgba_bytes >= 0) bytes.resize(size_t(rgba_bytes));
    r->set_rgba(bytes);
    r->mutable_rays()->set_primary_rays(pixels);
    r->set_render_micros(render_micros);
    ASSERT_TRUE(stream_->Write(msg));
  }
  void Send(const v1::AttachRequest& msg) { ASSERT_TRUE(stream_->Write(msg)); }
  void Heartbeat() {
    v1::AttachRequest msg;
    msg.mutable_heartbeat();
    Send(msg);
  }

 private:
  // Waits (bounded) until `done` holds; the reader thread signals after every message.
  template <typename Predicate>
  bool WaitUntilLocked(Predicate done) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const absl::Time deadline = absl::Now() + kWait;
    while (!done()) {
      const absl::Duration left = deadline - absl::Now();
      if (left <= absl::ZeroDuration()) return false;
      changed_.WaitWithTimeout(&mu_, left);
    }
    return true;
  }

  std::unique_ptr<v1::WorkerService::Stub> stub_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::AttachRequest, v1::AttachResponse>> stream_;
  std::thread reader_;
  Mutex mu_;  // common/sync/sync.h: visible to the TSAN tier, unlike a bare absl::Mutex.
  CondVar changed_;
  std::string id_ ABSL_GUARDED_BY(mu_);
  std::deque<v1::TileAssignment> assigned_ ABSL_GUARDED_BY(mu_);
  std::vector<std::string> cancelled_jobs_ ABSL_GUARDED_BY(mu_);
  std::vector<v1::TileRef> cancelled_tiles_ ABSL_GUARDED_BY(mu_);
  bool closed_ ABSL_GUARDED_BY(mu_) = false;
};

class CoordinatorTest : public ::testing::Test {
 protected:
  void StartCoordinator(bool duplicates,
                        const std::function<void(CoordinatorOptions&)>& configure = nullptr) {
    CoordinatorOptions options;
    options.listen = "127.0.0.1:0";
    options.tls.insecure_plaintext = true;  // These tests are about scheduling, not security.
    options.no_auth = true;
    options.clock = [this] { return clock_.Now(); };
    options.tick = absl::Milliseconds(5);  // Expiry runs often; time itself is the fake clock.
    options.heartbeat_timeout = absl::Seconds(6);
    options.tile_lease = absl::Seconds(120);
    options.duplicates = duplicates;
    if (configure) configure(options);
    auto started = Coordinator::Start(options);
    ASSERT_TRUE(started.ok()) << started.status();
    coordinator_ = std::move(*started);
    channel_ = coordinator_->InProcessChannel();
    render_ = v1::RenderService::NewStub(channel_);
  }

  // Uploads a stand-in scene file (the coordinator never parses scenes) and submits a job of
  // width x height pixels in tiles of `tile` pixels, as EXR so pixels read back exactly.
  std::string Submit(int width, int height, int tile, const std::string& request_id = "") {
    v1::SubmitJobResponse response;
    grpc::Status s = TrySubmit(width, height, tile, request_id, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return response.job_id();
  }
  grpc::Status TrySubmit(int width, int height, int tile, const std::string& request_id,
                         v1::SubmitJobResponse* response) {
    const std::string scene = "{\"stand-in\": true}";
    const std::string digest = rpc::Sha256Hex(scene);
    {
      grpc::ClientContext ctx;
      Authorize(ctx);
      v1::UploadBlobResponse uploaded;
      auto writer = render_->UploadBlob(&ctx, &uploaded);
      v1::UploadBlobRequest chunk;
      chunk.set_digest(digest);
      chunk.set_size_bytes(int64_t(scene.size()));
      chunk.set_data(scene);
      EXPECT_TRUE(writer->Write(chunk));
      writer->WritesDone();
      grpc::Status s = writer->Finish();
      EXPECT_TRUE(s.ok()) << s.error_message();
    }
    grpc::ClientContext ctx;
    Authorize(ctx);
    v1::SubmitJobRequest request;
    auto* f = request.mutable_bundle()->add_files();
    f->set_path("scene.json");
    f->set_digest(digest);
    f->set_size_bytes(int64_t(scene.size()));
    request.mutable_bundle()->set_scene_path("scene.json");
    request.mutable_settings()->set_width(width);
    request.mutable_settings()->set_height(height);
    request.mutable_settings()->set_spp(1);
    request.mutable_settings()->set_max_depth(1);
    request.set_tile_size(tile);
    request.set_format(v1::IMAGE_FORMAT_EXR);
    request.set_request_id(request_id);
    return render_->SubmitJob(&ctx, request, response);
  }
  v1::ListJobsResponse ListJobs(int page_size, const std::string& token,
                                grpc::Status* status = nullptr) {
    grpc::ClientContext ctx;
    Authorize(ctx);
    v1::ListJobsRequest request;
    request.set_page_size(page_size);
    request.set_page_token(token);
    v1::ListJobsResponse response;
    grpc::Status s = render_->ListJobs(&ctx, request, &response);
    if (status != nullptr) {
      *status = s;
    } else {
      EXPECT_TRUE(s.ok()) << s.error_message();
    }
    return response;
  }

  v1::JobStatus Job(const std::string& id) {
    grpc::ClientContext ctx;
    Authorize(ctx);
    v1::GetJobRequest request;
    request.set_job_id(id);
    v1::GetJobResponse response;
    EXPECT_TRUE(render_->GetJob(&ctx, request, &response).ok());
    return response.status();
  }
  // Polls GetJob until the job is in `state` (the coordinator pushes no event for it here).
  v1::JobStatus WaitState(const std::string& id, v1::JobState state) {
    const absl::Time deadline = absl::Now() + kWait;
    v1::JobStatus status = Job(id);
    while (status.state() != state && absl::Now() < deadline) {
      grpc::ClientContext ctx;
      Authorize(ctx);
      v1::WatchJobRequest watch;  // Waits for the next progress push instead of spinning.
      watch.set_job_id(id);
      watch.set_interval_ms(20);
      auto reader = render_->WatchJob(&ctx, watch);
      v1::WatchJobResponse progress;
      reader->Read(&progress);
      ctx.TryCancel();
      reader->Finish();
      status = Job(id);
    }
    return status;
  }
  v1::ListWorkersResponse Workers() {
    grpc::ClientContext ctx;
    Authorize(ctx);
    v1::ListWorkersResponse response;
    EXPECT_TRUE(render_->ListWorkers(&ctx, v1::ListWorkersRequest(), &response).ok());
    return response;
  }
  Image Fetch(const std::string& id) {
    grpc::ClientContext ctx;
    Authorize(ctx);
    v1::FetchImageRequest request;
    request.set_job_id(id);
    auto reader = render_->FetchImage(&ctx, request);
    std::string bytes;
    v1::FetchImageResponse chunk;
    while (reader->Read(&chunk)) bytes += chunk.data();
    EXPECT_TRUE(reader->Finish().ok());
    const fs::path path = fs::temp_directory_path() /
                          ("tilecast-coordinator-test-" + std::to_string(getpid()) + ".exr");
    std::ofstream(path, std::ios::binary) << bytes;
    absl::StatusOr<Image> image = ReadImage(path);
    fs::remove(path);
    EXPECT_TRUE(image.ok()) << image.status();
    return image.ok() ? *image : Image();
  }

  // The user token the helpers' calls carry (for a coordinator started with a users file).
  void Authorize(grpc::ClientContext& ctx) const {
    if (!token_.empty()) ctx.AddMetadata("authorization", "Bearer " + token_);
  }

  std::string token_;
  FakeClock clock_;
  std::unique_ptr<Coordinator> coordinator_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::RenderService::Stub> render_;
};

}  // namespace tilecast::server
