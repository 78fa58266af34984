// End to end against real processes on 127.0.0.1: a stranger that opens the worker stream can
// neither complete nor fail somebody else's job. Results count only from the worker holding the
// tile's lease, for the assigned rectangle; a holder's bad tiles fail the attempt, then get it
// blocklisted for the job, and the job still ends with the same bits as a clean run.
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "common/rpc/channel.h"
#include "common/wire/wire.h"
#include "server/tile_scheduler.h"
#include "tests/integration/harness.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/image/image_io.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

client::JobRequest Job(const fs::path& scene, int width, int height, int tile) {
  client::JobRequest r;
  r.scene = scene;
  r.width = width;
  r.height = height;
  r.tile_size = tile;
  r.format = "exr";
  return r;
}

// Anyone who can reach the coordinator's port: opens the worker stream and registers, then
// sends whatever it likes. Reads are synchronous and bounded by the stream's deadline.
class Impostor {
 public:
  Impostor(const std::string& address, int window)
      : stub_(v1::WorkerService::NewStub(
            *rpc::MakeChannel(address, rpc::ClientSecurity::Plaintext()))) {
    context_.set_deadline(rpc::DeadlineAfter(ScaledTimeout(absl::Seconds(60))));
    stream_ = stub_->Attach(&context_);
    v1::AttachRequest reg;
    reg.mutable_register_()->set_name("impostor");
    reg.mutable_register_()->set_threads(1);
    reg.mutable_register_()->set_max_in_flight(window);
    reg.mutable_register_()->set_protocol_version(1);
    EXPECT_TRUE(stream_->Write(reg));
    v1::AttachResponse ack;
    EXPECT_TRUE(stream_->Read(&ack));
    EXPECT_TRUE(ack.has_registered());
  }
  ~Impostor() {
    context_.TryCancel();
    (void)stream_->Finish();
  }

  void Drain() {
    v1::AttachRequest drain;
    drain.mutable_drain();
    ASSERT_TRUE(stream_->Write(drain));
  }
  void SendTile(const std::string& job, int tile, const TileRect& rect, size_t rgba_bytes) {
    // Pure red: if any of it were pasted, the image would differ from the local render.
    std::vector<float> rgba(size_t(rect.pixel_count()) * 4, 0.0f);
    for (size_t i = 0; i < rgba.size(); i += 4) rgba[i] = rgba[i + 3] = 1.0f;
    std::string bytes(reinterpret_cast<const char*>(rgba.data()), rgba.size() * sizeof(float));
    bytes.resize(rgba_bytes);
    v1::AttachRequest msg;
    v1::TileResult* r = msg.mutable_results()->add_results();
    r->set_job_id(job);
    r->set_tile_index(tile);
    *r->mutable_rect() = wire::ToProto(rect);
    r->set_rgba(bytes);
    ASSERT_TRUE(stream_->Write(msg));
  }
  void FailJob(const std::string& job) {
    v1::AttachRequest msg;
    msg.mutable_job_failure()->set_job_id(job);
    msg.mutable_job_failure()->set_code(int32_t(absl::StatusCode::kInternal));
    msg.mutable_job_failure()->set_message("forged failure");
    ASSERT_TRUE(stream_->Write(msg));
  }
  // The next message from the coordinator, or nullopt when the stream ended.
  std::optional<v1::AttachResponse> Read() {
    v1::AttachResponse msg;
    if (!stream_->Read(&msg)) return std::nullopt;
    return msg;
  }

 private:
  std::unique_ptr<v1::WorkerService::Stub> stub_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::AttachRequest, v1::AttachResponse>> stream_;
};

TEST(Leases, ForgedResultsAndFailuresForAQueuedJobAreRefusedAndItCompletesWithCleanBits) {
  Cluster cluster;
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  Impostor impostor(cluster.address(), 4);
  impostor.Drain();  // Registered, so it may talk; draining, so it is never assigned a tile.
  ASSERT_TRUE(WaitFor(
      [&] {
        auto w = cluster.FindWorker("impostor");
        return w && w->state() == v1::WORKER_STATE_DRAINING;
      },
      absl::Seconds(10)));
  auto job = client::Submit(Call(cluster), Job(scene, 64, 48, 16));
  ASSERT_TRUE(job.ok()) << job.status();
  // Results for every tile of the job, with the right rectangles, and a failure report.
  const std::vector<TileRect> rects = server::OrderTilesCenterOut(64, 48, 16);
  for (size_t i = 0; i < rects.size(); ++i) {
    impostor.SendTile(job->job_id, int(i), rects[i], size_t(rects[i].pixel_count()) * 16);
  }
  impostor.FailJob(job->job_id);
  const int64_t forged = int64_t(rects.size()) + 1;
  ASSERT_TRUE(
      WaitFor([&] { return cluster.Stats().results_rejected() == forged; }, absl::Seconds(10)))
      << cluster.Stats().DebugString();
  auto queued = cluster.GetJob(job->job_id);
  ASSERT_TRUE(queued.ok());
  EXPECT_EQ(queued->state(), v1::JOB_STATE_QUEUED);  // Not stuck "done": nothing counted.
  EXPECT_EQ(queued->tiles_done(), 0);

  cluster.AddWorker(1, {"--name", "honest"});
  auto done = cluster.WaitForJob(job->job_id);
  ASSERT_TRUE(done.ok()) << done.status();
  ExpectSameAsLocal(cluster, job->job_id, scene);
  ASSERT_EQ(done->worker_tiles_size(), 1);
  auto honest = cluster.FindWorker("honest");
  ASSERT_TRUE(honest.has_value());
  EXPECT_EQ(done->worker_tiles(0).worker_id(), honest->worker_id());
  EXPECT_EQ(cluster.Stats().results_rejected(), forged);
  EXPECT_EQ(cluster.Stats().bad_tiles(), 0);
}

TEST(Leases, AWorkerSendingBadTilesIsBlocklistedAndTheJobCompletesElsewhereWithCleanBits) {
  Cluster cluster({"--no-duplicates"});
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  Impostor impostor(cluster.address(), 1);  // A window of one tile.
  cluster.AddWorker(1, {"--name", "honest"});
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  auto job = client::Submit(Call(cluster), Job(scene, 128, 96, 8));  // 192 tiles.
  ASSERT_TRUE(job.ok()) << job.status();
  // Every tile it is given comes back with a byte missing, until it is told to drop the job.
  int bad_sent = 0;
  bool dropped = false;
  while (!dropped && bad_sent <= 3) {
    std::optional<v1::AttachResponse> msg = impostor.Read();
    ASSERT_TRUE(msg.has_value()) << "stream ended; sent " << bad_sent << cluster.Logs();
    for (const auto& t : msg->assignments().tiles()) {
      const TileRect rect = wire::FromProto(t.rect());
      impostor.SendTile(t.job_id(), t.tile_index(), rect, size_t(rect.pixel_count()) * 16 - 1);
      ++bad_sent;
    }
    for (const auto& id : msg->cancel().job_ids()) dropped = dropped || id == job->job_id;
  }
  EXPECT_TRUE(dropped);
  EXPECT_EQ(bad_sent, 3);
  auto done = cluster.WaitForJob(job->job_id);
  ASSERT_TRUE(done.ok()) << done.status();
  ExpectSameAsLocal(cluster, job->job_id, scene);
  const v1::CoordinatorStats stats = cluster.Stats();
  EXPECT_EQ(stats.bad_tiles(), 3);
  EXPECT_EQ(stats.workers_blocklisted(), 1);
  ASSERT_EQ(done->worker_tiles_size(), 1);
  EXPECT_EQ(done->worker_tiles(0).tiles(), 192);
}

}  // namespace
}  // namespace tilecast::testing
