// The coordinator's job and lease logic, driven through its in-process channel by scripted fake
// workers (no renderer, no sockets) with a fake clock: heartbeat loss is tested by advancing the
// clock, never by sleeping for the timeout. Every wait is bounded.
#include "server/coordinator.h"

#include <gmock/gmock.h>
#include <google/protobuf/util/message_differencer.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/rpc/digest.h"
#include "common/sync/sync.h"
#include "common/types/tile_codec.h"
#include "common/wire/wire.h"
#include "server/job_store.h"
#include "server/tile_scheduler.h"
#include "tests/service/coordinator_fixture.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/image/image_io.h"

namespace tilecast::server {
namespace {

TEST_F(CoordinatorTest, DuplicateResultFirstWinsAndSecondIsCounted) {
  StartCoordinator(/*duplicates=*/true);
  FakeWorker first(channel_, 4);
  ASSERT_EQ(first.WaitRegistered(), "w-1");
  const std::string job = Submit(16, 8, 8);  // Two tiles, both to w-1.
  const auto tiles = first.WaitAssigned(2);
  ASSERT_EQ(tiles.size(), 2u);
  // An idle worker gets speculative copies of tiles still out.
  FakeWorker second(channel_, 4);
  ASSERT_EQ(second.WaitRegistered(), "w-2");
  const auto copies = second.WaitAssigned(1);
  ASSERT_GE(copies.size(), 1u);
  const v1::TileAssignment& raced = copies[0];
  const v1::TileAssignment& other =
      tiles[0].tile_index() == raced.tile_index() ? tiles[1] : tiles[0];
  const v1::TileAssignment& raced_first =
      tiles[0].tile_index() == raced.tile_index() ? tiles[0] : tiles[1];

  first.SendResult(raced_first, 0.25f);
  EXPECT_TRUE(second.WaitTileCancelled(job, raced.tile_index()));
  second.SendResult(raced, 0.75f);  // Too late: it must not overwrite the first.
  absl::Time deadline = absl::Now() + kWait;
  while (Workers().stats().duplicate_results() < 1 && absl::Now() < deadline) {
  }
  EXPECT_EQ(Workers().stats().duplicate_results(), 1);
  first.SendResult(other, 0.125f);
  const v1::JobStatus done = WaitState(job, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  EXPECT_EQ(done.tiles_done(), 2);
  ASSERT_EQ(done.worker_tiles_size(), 1);
  EXPECT_EQ(done.worker_tiles(0).worker_id(), "w-1");
  EXPECT_EQ(done.worker_tiles(0).tiles(), 2);
  const Image image = Fetch(job);
  ASSERT_EQ(image.width, 16);
  ASSERT_EQ(image.height, 8);
  const int raced_x = raced.rect().x0(), other_x = other.rect().x0();
  EXPECT_EQ(image.rgba[size_t(raced_x) * 4], 0.25f);
  EXPECT_EQ(image.rgba[size_t(other_x) * 4], 0.125f);
}

TEST_F(CoordinatorTest, SilentWorkerIsLostAfterHeartbeatTimeoutAndItsTilesRequeued) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker silent(channel_, 8);
  ASSERT_EQ(silent.WaitRegistered(), "w-1");
  const std::string job = Submit(16, 8, 8);  // Two tiles, both to the only worker.
  ASSERT_EQ(silent.WaitAssigned(2).size(), 2u);
  clock_.Advance(absl::Seconds(4));
  FakeWorker healthy(channel_, 8);  // Registers at t+4s: 2s inside its own timeout at t+7s.
  ASSERT_EQ(healthy.WaitRegistered(), "w-2");
  EXPECT_EQ(healthy.assigned_count(), 0u);  // Nothing queued: both tiles are out.
  clock_.Advance(absl::Seconds(3));         // w-1 silent for 7s > 6s.

  const auto requeued = healthy.WaitAssigned(2);
  ASSERT_EQ(requeued.size(), 2u);
  EXPECT_TRUE(silent.WaitClosed());
  const v1::ListWorkersResponse workers = Workers();
  EXPECT_EQ(workers.stats().workers_lost(), 1);
  EXPECT_EQ(workers.stats().tiles_requeued(), 2);
  ASSERT_EQ(workers.workers_size(), 1);
  EXPECT_EQ(workers.workers(0).worker_id(), "w-2");
  for (const auto& t : requeued) healthy.SendResult(t, 0.5f);
  const v1::JobStatus done = WaitState(job, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  ASSERT_EQ(done.worker_tiles_size(), 1);
  EXPECT_EQ(done.worker_tiles(0).worker_id(), "w-2");
  EXPECT_EQ(done.worker_tiles(0).tiles(), 2);
}

TEST_F(CoordinatorTest, CancelWhileTilesAreOutTellsTheWorkerAndIgnoresLateResults) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker worker(channel_, 2);
  ASSERT_EQ(worker.WaitRegistered(), "w-1");
  const std::string job = Submit(32, 8, 8);  // Four tiles; the window holds two.
  const auto out = worker.WaitAssigned(2);
  ASSERT_EQ(out.size(), 2u);
  {
    grpc::ClientContext ctx;
    v1::CancelJobRequest request;
    request.set_job_id(job);
    v1::CancelJobResponse response;
    ASSERT_TRUE(render_->CancelJob(&ctx, request, &response).ok());
    EXPECT_EQ(response.status().state(), v1::JOB_STATE_CANCELLED);
  }
  EXPECT_TRUE(worker.WaitJobCancelled(job));
  worker.SendResult(out[0], 1.0f);  // Rendered before the cancel arrived: dropped.
  // The worker is free again: a new job's tiles go to it.
  const std::string next = Submit(8, 8, 8);
  const auto all = worker.WaitAssigned(3);
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[2].job_id(), next);
  const v1::JobStatus cancelled = Job(job);
  EXPECT_EQ(cancelled.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(cancelled.tiles_done(), 0);
  EXPECT_EQ(cancelled.tiles_in_flight(), 0);
}

// Stands in for a forger: registered, but draining, so it is never assigned a tile.
void DrainAndWait(FakeWorker& worker, const std::function<v1::ListWorkersResponse()>& workers) {
  v1::AttachRequest drain;
  drain.mutable_drain();
  worker.Send(drain);
  const absl::Time deadline = absl::Now() + kWait;
  auto drained = [&] {
    const v1::ListWorkersResponse listed = workers();
    for (const auto& w : listed.workers()) {
      if (w.state() == v1::WORKER_STATE_DRAINING) return true;
    }
    return false;
  };
  while (!drained() && absl::Now() < deadline) worker.Heartbeat();
  ASSERT_TRUE(drained());
}

v1::AttachRequest JobFailure(const std::string& job, const std::string& message,
                             absl::StatusCode code = absl::StatusCode::kInvalidArgument) {
  v1::AttachRequest msg;
  msg.mutable_job_failure()->set_job_id(job);
  msg.mutable_job_failure()->set_code(int32_t(code));
  msg.mutable_job_failure()->set_message(message);
  return msg;
}

TEST_F(CoordinatorTest, ResultsAndFailuresWithoutALeaseAreRefusedAndTheJobIsUnharmed) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker forger(channel_, 4);
  ASSERT_EQ(forger.WaitRegistered(), "w-1");
  DrainAndWait(forger, [this] { return Workers(); });
  const std::string job = Submit(16, 8, 8);  // Two tiles.
  FakeWorker honest(channel_, 4);
  ASSERT_EQ(honest.WaitRegistered(), "w-2");
  const auto tiles = honest.WaitAssigned(2);
  ASSERT_EQ(tiles.size(), 2u);
  for (const auto& t : tiles) forger.SendResult(t, 1.0f);
  forger.Send(JobFailure(job, "forged failure"));
  const absl::Time deadline = absl::Now() + kWait;
  while (Workers().stats().results_rejected() < 3 && absl::Now() < deadline) forger.Heartbeat();
  EXPECT_EQ(Workers().stats().results_rejected(), 3);
  EXPECT_EQ(Workers().stats().duplicate_results(), 0);
  const v1::JobStatus running = Job(job);
  EXPECT_EQ(running.state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(running.tiles_done(), 0);

  for (const auto& t : tiles) honest.SendResult(t, 0.5f);
  const v1::JobStatus done = WaitState(job, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  ASSERT_EQ(done.worker_tiles_size(), 1);
  EXPECT_EQ(done.worker_tiles(0).worker_id(), "w-2");
  const Image image = Fetch(job);
  ASSERT_EQ(image.rgba.size(), size_t(16 * 8 * 4));
  for (float v : image.rgba) ASSERT_EQ(v, 0.5f);
}

TEST_F(CoordinatorTest, ResultsForEveryTileOfAQueuedJobAreRefusedAndItCompletesLater) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker forger(channel_, 4);
  ASSERT_EQ(forger.WaitRegistered(), "w-1");
  DrainAndWait(forger, [this] { return Workers(); });
  const std::string job = Submit(16, 8, 8);
  const std::vector<TileRect> rects = OrderTilesCenterOut(16, 8, 8);
  for (int i = 0; i < int(rects.size()); ++i) {
    v1::TileAssignment t;
    t.set_job_id(job);
    t.set_tile_index(i);
    *t.mutable_rect() = wire::ToProto(rects[size_t(i)]);
    forger.SendResult(t, 1.0f);
  }
  const absl::Time deadline = absl::Now() + kWait;
  while (Workers().stats().results_rejected() < 2 && absl::Now() < deadline) forger.Heartbeat();
  EXPECT_EQ(Workers().stats().results_rejected(), 2);
  const v1::JobStatus queued = Job(job);
  EXPECT_EQ(queued.state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(queued.tiles_done(), 0);

  FakeWorker honest(channel_, 4);
  ASSERT_EQ(honest.WaitRegistered(), "w-2");
  const auto tiles = honest.WaitAssigned(2);
  ASSERT_EQ(tiles.size(), 2u);
  for (const auto& t : tiles) honest.SendResult(t, 0.5f);
  const v1::JobStatus done = WaitState(job, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  EXPECT_EQ(done.tiles_done(), 2);
}

// A watcher whose client cancels right after reading a message must still finish: if the
// cancel arrived while that write was completing (OnCancel, then OnWriteDone(ok)), the reactor
// used to wait for a next write that a queued job under a still clock never offers, and
// shutdown waited for it forever (a 60-s CI timeout in ~1 of 2,000 runs of a test above).
// Many watchers make that ordering likely in one run; shutdown must end in bounded time.
TEST_F(CoordinatorTest, ShutdownEndsAfterWatchersAreCancelledRightAfterAMessage) {
  StartCoordinator(/*duplicates=*/false);
  const std::string job = Submit(16, 8, 8);  // No worker: it stays queued, sent once per watch.
  for (int i = 0; i < 200; ++i) {
    grpc::ClientContext ctx;
    v1::WatchJobRequest watch;
    watch.set_job_id(job);
    watch.set_interval_ms(20);
    auto reader = render_->WatchJob(&ctx, watch);
    v1::WatchJobResponse progress;
    ASSERT_TRUE(reader->Read(&progress));
    ASSERT_EQ(progress.status().state(), v1::JOB_STATE_QUEUED);
    ctx.TryCancel();
    reader->Finish();
  }
  std::atomic<bool> stopped{false};
  std::thread stopper([&] {
    coordinator_->Shutdown();
    stopped = true;
  });
  const absl::Time deadline = absl::Now() + kWait;
  while (!stopped && absl::Now() < deadline) absl::SleepFor(absl::Milliseconds(10));
  if (!stopped) {
    // The fixture could not tear down a coordinator stuck in Shutdown; end the process.
    std::fprintf(stderr, "FAILED: Coordinator::Shutdown still waiting after %s\n",
                 absl::FormatDuration(kWait).c_str());
    std::abort();
  }
  stopper.join();
}

TEST_F(CoordinatorTest, ABadTileFailsThatAttemptNotTheJob) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker worker(channel_, 4);
  ASSERT_EQ(worker.WaitRegistered(), "w-1");
  const std::string job = Submit(16, 8, 8);
  const auto tiles = worker.WaitAssigned(2);
  ASSERT_EQ(tiles.size(), 2u);
  worker.SendResult(tiles[0], 0.5f, /*rgba_bytes=*/12);
  v1::TileAssignment moved = tiles[1];
  moved.mutable_rect()->set_x0(tiles[1].rect().x0() + 1);  // Not the rectangle assigned.
  worker.SendResult(moved, 0.5f);
  // Both tiles come back to it (the only worker) as new attempts.
  const auto all = worker.WaitAssigned(4);
  ASSERT_EQ(all.size(), 4u);
  EXPECT_EQ(Workers().stats().bad_tiles(), 2);
  EXPECT_EQ(Workers().stats().workers_blocklisted(), 0);
  EXPECT_EQ(Job(job).state(), v1::JOB_STATE_RUNNING);
  worker.SendResult(all[2], 0.5f);
  worker.SendResult(all[3], 0.5f);
  const v1::JobStatus done = WaitState(job, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  for (float v : Fetch(job).rgba) ASSERT_EQ(v, 0.5f);
}

TEST_F(CoordinatorTest, AWorkerThatKeepsSendingBadTilesIsBlocklistedAndTheJobFailsWithNoneLeft) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker worker(channel_, 4);
  ASSERT_EQ(worker.WaitRegistered(), "w-1");
  const std::string job = Submit(8, 8, 8);  // One tile, sent again after each bad attempt.
  for (size_t attempt = 1; attempt <= 3; ++attempt) {
    const auto tiles = worker.WaitAssigned(attempt);
    ASSERT_EQ(tiles.size(), attempt);
    worker.SendResult(tiles.back(), 0.5f, /*rgba_bytes=*/12);
  }
  EXPECT_TRUE(worker.WaitJobCancelled(job));  // Told to drop the job.
  const v1::JobStatus failed = WaitState(job, v1::JOB_STATE_FAILED);
  EXPECT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(failed.error(),
            "every worker was blocklisted for bad tiles; last: worker w-1 sent a bad tile: "
            "rgba: 12 bytes, expected 1024 for the rect");
  EXPECT_EQ(Workers().stats().bad_tiles(), 3);
  EXPECT_EQ(Workers().stats().workers_blocklisted(), 1);
}

TEST_F(CoordinatorTest, AJobFailsWhenASecondWorkerReportsItFailed) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker first(channel_, 4);
  ASSERT_EQ(first.WaitRegistered(), "w-1");
  FakeWorker second(channel_, 4);
  ASSERT_EQ(second.WaitRegistered(), "w-2");
  const std::string job = Submit(16, 8, 8);  // Both tiles to w-1 (window 4).
  ASSERT_EQ(first.WaitAssigned(2).size(), 2u);
  // w-2 was never sent the job: its report is refused.
  second.Send(JobFailure(job, "not mine to fail"));
  absl::Time deadline = absl::Now() + kWait;
  while (Workers().stats().results_rejected() < 1 && absl::Now() < deadline) second.Heartbeat();
  EXPECT_EQ(Workers().stats().results_rejected(), 1);
  EXPECT_EQ(Job(job).state(), v1::JOB_STATE_RUNNING);
  // w-1 cannot load the scene: blocklisted, its tiles go to w-2, the job goes on.
  first.Send(JobFailure(job, "scene.json: cannot load"));
  ASSERT_EQ(second.WaitAssigned(2).size(), 2u);
  EXPECT_EQ(Job(job).state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(Workers().stats().workers_blocklisted(), 1);
  second.Send(JobFailure(job, "scene.json: cannot load either"));
  const v1::JobStatus failed = WaitState(job, v1::JOB_STATE_FAILED);
  EXPECT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(failed.error(), "worker w-1: scene.json: cannot load");
}

// RESOURCE_EXHAUSTED is the worker's own disk (or memory), not the scene: the worker is
// blocklisted and its tiles go to others, but it is not one of the two reports that fail a job.
TEST_F(CoordinatorTest, AWorkersFullDiskRequeuesItsTilesWithoutCountingTowardFailingTheJob) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker full(channel_, 4);
  ASSERT_EQ(full.WaitRegistered(), "w-1");
  FakeWorker broken(channel_, 4);
  ASSERT_EQ(broken.WaitRegistered(), "w-2");
  FakeWorker good(channel_, 4);
  ASSERT_EQ(good.WaitRegistered(), "w-3");
  const std::string job = Submit(16, 8, 8);  // Both tiles to w-1 (window 4).
  ASSERT_EQ(full.WaitAssigned(2).size(), 2u);
  full.Send(JobFailure(job, "worker cache \"/c\": no space left on device writing \"m.obj\"",
                       absl::StatusCode::kResourceExhausted));
  ASSERT_EQ(broken.WaitAssigned(2).size(), 2u);  // Its two tiles, requeued.
  broken.Send(JobFailure(job, "scene.json: cannot load"));
  // One counted report: the job goes on with w-3.
  const auto tiles = good.WaitAssigned(2);
  ASSERT_EQ(tiles.size(), 2u);
  EXPECT_EQ(Job(job).state(), v1::JOB_STATE_RUNNING);
  for (const auto& t : tiles) good.SendResult(t, 1.0f);
  EXPECT_EQ(WaitState(job, v1::JOB_STATE_COMPLETED).state(), v1::JOB_STATE_COMPLETED);
  EXPECT_EQ(Workers().stats().workers_blocklisted(), 2);
}

TEST_F(CoordinatorTest, AFullDiskOnTheOnlyWorkerFailsTheJobWithItsMessage) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker full(channel_, 4);
  ASSERT_EQ(full.WaitRegistered(), "w-1");
  const std::string job = Submit(8, 8, 8);
  ASSERT_EQ(full.WaitAssigned(1).size(), 1u);
  full.Send(JobFailure(job, "worker cache \"/c\": no space left on device writing \"m.obj\"",
                       absl::StatusCode::kResourceExhausted));
  const v1::JobStatus failed = WaitState(job, v1::JOB_STATE_FAILED);
  EXPECT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(failed.error(),
            "worker w-1: worker cache \"/c\": no space left on device writing \"m.obj\"");
}

TEST_F(CoordinatorTest, DrainingWorkerGetsNoNewTilesAndDrainingCoordinatorRejectsJobs) {
  StartCoordinator(/*duplicates=*/false);
  FakeWorker draining(channel_, 4);
  ASSERT_EQ(draining.WaitRegistered(), "w-1");
  v1::AttachRequest drain;
  drain.mutable_drain();
  draining.Send(drain);
  const absl::Time deadline = absl::Now() + kWait;
  while (Workers().workers(0).state() != v1::WORKER_STATE_DRAINING && absl::Now() < deadline) {
    draining.Heartbeat();  // Orders after the drain on the same stream.
  }
  ASSERT_EQ(Workers().workers(0).state(), v1::WORKER_STATE_DRAINING);

  const std::string job = Submit(8, 8, 8);
  FakeWorker active(channel_, 4);
  ASSERT_EQ(active.WaitRegistered(), "w-2");
  const auto tiles = active.WaitAssigned(1);
  ASSERT_EQ(tiles.size(), 1u);
  EXPECT_EQ(draining.assigned_count(), 0u);

  coordinator_->StartDrain();
  {
    grpc::ClientContext ctx;
    v1::SubmitJobRequest request;
    v1::SubmitJobResponse response;
    grpc::Status s = render_->SubmitJob(&ctx, request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_EQ(s.error_message(), "coordinator is draining; submit to another coordinator");
  }
  EXPECT_FALSE(coordinator_->WaitIdle(absl::Milliseconds(1)));  // The job is still running.
  active.SendResult(tiles[0], 0.5f);
  EXPECT_TRUE(coordinator_->WaitIdle(kWait));
  EXPECT_EQ(Job(job).state(), v1::JOB_STATE_COMPLETED);
}

// ---- Durability (issue 11): the job store under --data-dir -------------------------------

class DurableCoordinatorTest : public CoordinatorTest {
 protected:
  void SetUp() override {
    data_dir_ = fs::temp_directory_path() /
                ("tilecast-durable-test-" + std::to_string(getpid()) + "-" +
                 ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(data_dir_);
  }
  void TearDown() override {
    render_.reset();
    channel_.reset();
    coordinator_.reset();
    fs::remove_all(data_dir_);
  }
  void Start(const std::function<void(CoordinatorOptions&)>& configure = nullptr) {
    StartCoordinator(/*duplicates=*/false, [&](CoordinatorOptions& o) {
      o.data_dir = data_dir_;
      if (configure) configure(o);
    });
  }
  // A 16 x 8 job in two tiles of 8 px, as a coordinator would have stored it.
  static JobSpec TwoTileSpec() {
    JobSpec spec;
    spec.bundle_digest = std::string(64, 'a');
    spec.scene_path = "scene.json";
    spec.settings.width = 16;
    spec.settings.height = 8;
    spec.settings.spp = 1;
    spec.tile_size = 8;
    return spec;
  }
  void Restart() {
    render_.reset();
    channel_.reset();
    coordinator_.reset();  // Everything not in the store is gone with it.
    Start();
  }
  // A 16 x 16 job in four tiles of 8 px, of which worker w-1 renders the first two (pixel values
  // 0.25 and 0.5, render times 1500 and 2500 us); then the coordinator restarts. Returns the
  // job id and its four assignments.
  std::pair<std::string, std::vector<v1::TileAssignment>> StoreTwoOfFourTilesThenRestart() {
    FakeWorker worker(channel_, 4);
    EXPECT_EQ(worker.WaitRegistered(), "w-1");
    const std::string job = Submit(16, 16, 8);
    std::vector<v1::TileAssignment> tiles = worker.WaitAssigned(4);
    EXPECT_EQ(tiles.size(), 4u);
    if (tiles.size() < 4) return {job, tiles};
    worker.SendResult(tiles[0], 0.25f, -1, 1500);
    worker.SendResult(tiles[1], 0.5f, -1, 2500);
    const absl::Time deadline = absl::Now() + kWait;
    while (Job(job).tiles_done() < 2 && absl::Now() < deadline) {
    }
    EXPECT_EQ(Job(job).tiles_done(), 2);
    Restart();
    return {job, tiles};
  }
  fs::path data_dir_;
};

TEST_F(DurableCoordinatorTest, ARestartedCoordinatorRendersOnlyTheTilesItHadNotStored) {
  Start();
  const auto stored = StoreTwoOfFourTilesThenRestart();
  ASSERT_FALSE(HasFailure());
  const std::string& job = stored.first;
  const std::vector<v1::TileAssignment>& tiles = stored.second;
  v1::JobStatus recovered = Job(job);
  EXPECT_EQ(recovered.state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(recovered.tiles_done(), 2);
  EXPECT_EQ(Workers().stats().jobs_recovered(), 1);
  EXPECT_EQ(Workers().stats().tiles_recovered(), 2);
  FakeWorker worker(channel_, 4);
  EXPECT_EQ(worker.WaitRegistered(), "w-2");  // Worker numbers continue across the restart.
  const auto rest = worker.WaitAssigned(2);
  ASSERT_EQ(rest.size(), 2u);
  absl::SleepFor(absl::Milliseconds(50));
  EXPECT_EQ(worker.assigned_count(), 2u) << "a stored tile was assigned again";
  for (const auto& t : rest) {
    EXPECT_NE(t.tile_index(), tiles[0].tile_index());
    EXPECT_NE(t.tile_index(), tiles[1].tile_index());
    worker.SendResult(t, 1.0f);
  }
  const v1::JobStatus done = WaitState(job, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  EXPECT_EQ(done.tiles_done(), 4);
  ASSERT_EQ(done.worker_tiles_size(), 2);  // Credited to both workers, each tile once.
  EXPECT_EQ(done.worker_tiles(0).tiles() + done.worker_tiles(1).tiles(), 4);
  const Image image = Fetch(job);
  ASSERT_EQ(image.width, 16);
  EXPECT_EQ(image.pixel(tiles[0].rect().x0(), tiles[0].rect().y0())[0], 0.25f);
  EXPECT_EQ(image.pixel(tiles[1].rect().x0(), tiles[1].rect().y0())[0], 0.5f);
  EXPECT_EQ(image.pixel(rest[0].rect().x0(), rest[0].rect().y0())[0], 1.0f);
  // The finished job and its image survive another restart; a new job gets a new id.
  Restart();
  EXPECT_EQ(Job(job).state(), v1::JOB_STATE_COMPLETED);
  EXPECT_EQ(Fetch(job).width, 16);
  EXPECT_NE(Submit(8, 8, 8), job);
}

TEST_F(DurableCoordinatorTest, ARetriedSubmitWithTheSameRequestIdGetsTheFirstJob) {
  Start();
  const std::string first = Submit(8, 8, 8, "retry-1");
  EXPECT_EQ(Submit(8, 8, 8, "retry-1"), first);
  Restart();  // The key is durable like the job.
  EXPECT_EQ(Submit(8, 8, 8, "retry-1"), first);
  EXPECT_NE(Submit(8, 8, 8, "retry-2"), first);
  EXPECT_EQ(ListJobs(0, "").jobs_size(), 2);
  v1::SubmitJobResponse response;
  grpc::Status bad = TrySubmit(8, 8, 8, "no spaces allowed", &response);
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(bad.error_message(), "request_id: 1..64 characters of [A-Za-z0-9_.-], or empty");
}

TEST_F(DurableCoordinatorTest, AJobOverTheMemoryBudgetIsRefusedWithTheBudgetNamed) {
  Start([](CoordinatorOptions& o) {
    o.memory_budget_bytes = int64_t(4) << 20;
    o.max_image_pixels = int64_t(1) << 30;
  });
  v1::SubmitJobResponse response;
  // 4096 x 4096 in 8-pixel tiles: 262144 tiles of scheduler state alone exceed 4 MiB.
  grpc::Status refused = TrySubmit(4096, 4096, 8, "", &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("memory: the job needs "), std::string::npos);
  EXPECT_NE(refused.error_message().find("more than the whole memory budget of 4 MiB "
                                         "(--memory-budget-mb)"),
            std::string::npos)
      << refused.error_message();
  // Jobs that fit are accepted until the budget is held; the refusal says what is left.
  std::vector<std::string> accepted;
  grpc::Status last;
  for (int i = 0; i < 100 && (last = TrySubmit(1024, 1024, 8, "", &response)).ok(); ++i) {
    accepted.push_back(response.job_id());
  }
  ASSERT_FALSE(accepted.empty());
  EXPECT_EQ(last.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(last.error_message().find("left of the memory budget of 4 MiB"), std::string::npos)
      << last.error_message();
  // No phantom jobs: exactly the accepted ones exist, and cancelling one frees its share.
  EXPECT_EQ(ListJobs(0, "").jobs_size(), int(accepted.size()));
  EXPECT_EQ(Workers().stats().jobs_refused_memory(), 2);
  grpc::ClientContext ctx;
  v1::CancelJobRequest cancel;
  cancel.set_job_id(accepted[0]);
  v1::CancelJobResponse cancelled;
  ASSERT_TRUE(render_->CancelJob(&ctx, cancel, &cancelled).ok());
  EXPECT_TRUE(TrySubmit(1024, 1024, 8, "", &response).ok());
}

TEST_F(DurableCoordinatorTest, ListJobsPagesThroughEveryJobOnceNewestFirst) {
  Start();
  std::vector<std::string> submitted;
  for (int i = 0; i < 5; ++i) submitted.push_back(Submit(8, 8, 8));
  std::vector<std::string> listed;
  std::string token;
  int pages = 0;
  do {
    v1::ListJobsResponse page = ListJobs(2, token);
    EXPECT_LE(page.jobs_size(), 2);
    for (const auto& job : page.jobs()) listed.push_back(job.job_id());
    token = page.next_page_token();
  } while (!token.empty() && ++pages < 10);
  EXPECT_EQ(listed, std::vector<std::string>(submitted.rbegin(), submitted.rend()));
  EXPECT_EQ(pages, 2);  // Pages of 2, 2 and 1; the last has no token.

  grpc::Status status;
  ListJobs(2, "not-a-token", &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(status.error_message(),
            "page_token: not a next_page_token of ListJobs with the same states");
  // A token is for the filter it was issued with.
  const std::string first_token = ListJobs(2, "").next_page_token();
  grpc::ClientContext ctx;
  v1::ListJobsRequest request;
  request.add_states(v1::JOB_STATE_COMPLETED);
  request.set_page_token(first_token);
  v1::ListJobsResponse response;
  EXPECT_EQ(render_->ListJobs(&ctx, request, &response).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  ListJobs(1001, "", &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(status.error_message(), "page_size: must be in [0, 1000] (0: 100)");
}

TEST_F(DurableCoordinatorTest, FinishedJobsBeyondTheRetentionCountAreRemovedWithTheirImages) {
  Start([](CoordinatorOptions& o) {
    o.retain_jobs = 2;
    o.heartbeat_timeout = absl::Hours(1);  // The fake clock runs ahead below.
  });
  FakeWorker worker(channel_, 4);
  ASSERT_EQ(worker.WaitRegistered(), "w-1");
  std::vector<std::string> jobs;
  for (int i = 0; i < 4; ++i) {
    jobs.push_back(Submit(8, 8, 8));
    const auto tiles = worker.WaitAssigned(size_t(i) + 1);
    ASSERT_EQ(tiles.size(), size_t(i) + 1);
    worker.SendResult(tiles.back(), 0.5f);
    ASSERT_EQ(WaitState(jobs.back(), v1::JOB_STATE_COMPLETED).state(), v1::JOB_STATE_COMPLETED);
    clock_.Advance(absl::Seconds(2));  // Retention is checked once a (fake) second.
  }
  const absl::Time deadline = absl::Now() + kWait;
  while (ListJobs(0, "").jobs_size() > 2 && absl::Now() < deadline) {
    clock_.Advance(absl::Seconds(2));
    absl::SleepFor(absl::Milliseconds(10));
  }
  const v1::ListJobsResponse left = ListJobs(0, "");
  ASSERT_EQ(left.jobs_size(), 2);
  EXPECT_EQ(left.jobs(0).job_id(), jobs[3]);
  EXPECT_EQ(left.jobs(1).job_id(), jobs[2]);
  EXPECT_EQ(Workers().stats().jobs_expired(), 2);
  grpc::ClientContext ctx;
  v1::GetJobRequest get;
  get.set_job_id(jobs[0]);
  v1::GetJobResponse response;
  EXPECT_EQ(render_->GetJob(&ctx, get, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  // The image file goes too (once the finisher ran the purge), and the removal is durable.
  const fs::path image = data_dir_ / "images" / (jobs[0] + ".exr");
  const absl::Time file_deadline = absl::Now() + kWait;
  while (fs::exists(image) && absl::Now() < file_deadline) absl::SleepFor(absl::Milliseconds(10));
  EXPECT_FALSE(fs::exists(image));
  EXPECT_TRUE(fs::exists(data_dir_ / "images" / (jobs[3] + ".exr")));
  Restart();
  EXPECT_EQ(ListJobs(0, "").jobs_size(), 2);
}

TEST_F(DurableCoordinatorTest, AJobWhoseImageWasBeingWrittenIsAssembledAgainAtStart) {
  // What a coordinator killed by the finisher leaves: every tile stored, the job still RUNNING,
  // a half-written image beside its final name.
  fs::create_directories(data_dir_ / "images");
  std::string id;
  {
    absl::StatusOr<std::unique_ptr<JobStore>> store = OpenSqliteJobStore(data_dir_ / "jobs.db");
    ASSERT_TRUE(store.ok()) << store.status();
    JobTable table;
    JobSpec spec = TwoTileSpec();
    spec.format = ImageFormat::kExr;
    JobRecord job = table.NewRecord(spec, 2, clock_.Now());
    job.state = JobState::kRunning;
    job.start_time = clock_.Now();
    id = job.id;
    absl::StatusOr<uint64_t> number = (*store)->InsertJob(job);
    ASSERT_TRUE(number.ok());
    const std::vector<float> left(8 * 8 * 4, 0.25f), right(8 * 8 * 4, 0.75f);
    const std::string left_bytes = EncodeTilePixels(left, TilePrecision::kFloat32);
    const std::string right_bytes = EncodeTilePixels(right, TilePrecision::kFloat32);
    const std::vector<StoredTile> tiles = {{0, {0, 0, 8, 8}, "w-1", {}, left_bytes},
                                           {1, {8, 0, 16, 8}, "w-1", {}, right_bytes}};
    ASSERT_TRUE((*store)->PutTiles(*number, tiles).ok());
    std::ofstream(data_dir_ / "images" / (id + ".exr.part")) << "half an image";
  }
  Start();
  const v1::JobStatus done = WaitState(id, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  const Image image = Fetch(id);
  ASSERT_EQ(image.width, 16);
  EXPECT_EQ(image.pixel(0, 0)[0], 0.25f);
  EXPECT_EQ(image.pixel(15, 7)[0], 0.75f);
  EXPECT_FALSE(fs::exists(data_dir_ / "images" / (id + ".exr.part")));
}

// --tile-costs: an `auto` job of a scene rendered before is cut by the last render's measured
// costs, the costliest tiles first; its plan is durable like the job, and the image is the same
// pixels wherever the tiles' edges fall.
TEST_F(DurableCoordinatorTest, AnAutoJobRenderedAgainIsCutByTheLastRendersCosts) {
  Start();
  std::optional<FakeWorker> worker;
  worker.emplace(channel_, 2);
  ASSERT_EQ(worker->WaitRegistered(), "w-1");
  struct Sent {
    v1::PixelRect rect;
    float value;
  };
  std::map<int, Sent> sent;  // Of the job being rendered, by tile number.
  size_t seen = 0;           // The worker's assignments answered so far, over all jobs.
  // Answers up to `count` tiles as they are assigned: a tile in [0, 32) x [0, 32) took 100 ms
  // to render, any other 1 ms. Returns their rectangles in the order they were assigned.
  auto render = [&](size_t count) {
    std::vector<v1::PixelRect> order;
    while (order.size() < count) {
      const auto tiles = worker->WaitAssigned(seen + 1);
      if (tiles.size() <= seen) break;
      for (; seen < tiles.size() && order.size() < count; ++seen) {
        const v1::TileAssignment& t = tiles[seen];
        const bool hot = t.rect().x0() < 32 && t.rect().y0() < 32;
        const float value = 0.001f * float(t.tile_index() + 1);
        sent[t.tile_index()] = {t.rect(), value};
        worker->SendResult(t, value, -1, hot ? 100'000 : 1'000);
        order.push_back(t.rect());
      }
    }
    return order;
  };
  auto is_hot_cell = [](const v1::PixelRect& r) {
    return r.x1() - r.x0() == 8 && r.y1() - r.y0() == 8 && r.x0() < 32 && r.y0() < 32;
  };
  // 128 x 128 on 2 threads: auto gives 32 px, 16 tiles. The first job has nothing to go by.
  const std::string first = Submit(128, 128, 0);
  EXPECT_EQ(Job(first).tile_size(), 32);
  EXPECT_EQ(Job(first).tiles_total(), 16);
  EXPECT_EQ(render(16).size(), 16u);
  ASSERT_EQ(WaitState(first, v1::JOB_STATE_COMPLETED).state(), v1::JOB_STATE_COMPLETED);

  // The second: one thread's share is (15 x 1 + 100) / 2 ms, the limit an eighth of it (7.2 ms),
  // so the hot tile is cut into quarters (25 ms each) and again into 8-px tiles (6.25 ms).
  sent.clear();
  const std::string second = Submit(128, 128, 0);
  EXPECT_EQ(Job(second).tile_size(), 32);
  ASSERT_EQ(Job(second).tiles_total(), 15 + 16);
  const std::vector<v1::PixelRect> before = render(10);
  ASSERT_EQ(before.size(), 10u);
  for (const v1::PixelRect& r : before) {
    EXPECT_TRUE(is_hot_cell(r)) << "not the costliest first: " << r.ShortDebugString();
  }
  const absl::Time deadline = absl::Now() + kWait;
  while (Job(second).tiles_done() < 10 && absl::Now() < deadline) {
  }
  ASSERT_EQ(Job(second).tiles_done(), 10);

  // A restart resumes the planned tiles: only those not stored are rendered, with their rects.
  worker.reset();
  Restart();
  EXPECT_EQ(Job(second).tiles_total(), 31);
  worker.emplace(channel_, 2);
  seen = 0;
  const std::vector<v1::PixelRect> after = render(21);
  ASSERT_EQ(after.size(), 21u);
  for (size_t i = 0; i < 6; ++i) EXPECT_TRUE(is_hot_cell(after[i])) << i;
  const v1::JobStatus done = WaitState(second, v1::JOB_STATE_COMPLETED);
  ASSERT_EQ(done.state(), v1::JOB_STATE_COMPLETED) << done.error();
  absl::SleepFor(absl::Milliseconds(50));
  EXPECT_EQ(worker->assigned_count(), 21u) << "a stored tile was assigned again";
  // Every pixel holds the value sent for the tile that covers it: 31 tiles of three sizes were
  // assembled in place, none twice, none missing.
  ASSERT_EQ(sent.size(), 31u);
  const Image image = Fetch(second);
  ASSERT_EQ(image.width, 128);
  int64_t pixels = 0;
  for (const auto& [index, tile] : sent) {
    const v1::PixelRect& r = tile.rect;
    pixels += int64_t(r.x1() - r.x0()) * (r.y1() - r.y0());
    for (int y = r.y0(); y < r.y1(); ++y) {
      for (int x = r.x0(); x < r.x1(); ++x) {
        ASSERT_EQ(image.pixel(x, y)[0], tile.value) << "tile " << index << " at " << x << "," << y;
      }
    }
  }
  EXPECT_EQ(pixels, 128 * 128);
}

TEST_F(DurableCoordinatorTest, FixedTileSizesAndTileCostsOffKeepTheGrid) {
  for (const bool tile_costs : {true, false}) {
    SCOPED_TRACE(tile_costs);
    Start([&](CoordinatorOptions& o) { o.tile_costs = tile_costs; });
    FakeWorker worker(channel_, 2);
    ASSERT_FALSE(worker.WaitRegistered().empty());
    const std::string first = Submit(64, 64, 0);
    size_t seen = 0;
    while (Job(first).tiles_done() < Job(first).tiles_total()) {
      const auto tiles = worker.WaitAssigned(seen + 1);
      ASSERT_GT(tiles.size(), seen);
      for (; seen < tiles.size(); ++seen) {
        const bool hot = tiles[seen].rect().x0() == 0 && tiles[seen].rect().y0() == 0;
        worker.SendResult(tiles[seen], 0.5f, -1, hot ? 100'000 : 1'000);
      }
      const absl::Time deadline = absl::Now() + kWait;
      while (Job(first).tiles_done() < int64_t(seen) && absl::Now() < deadline) {
      }
    }
    ASSERT_EQ(WaitState(first, v1::JOB_STATE_COMPLETED).state(), v1::JOB_STATE_COMPLETED);
    const int64_t grid = Job(first).tiles_total();
    EXPECT_EQ(Job(Submit(64, 64, 16)).tiles_total(), 16) << "a fixed tile size was cut";
    EXPECT_EQ(Job(Submit(64, 64, 0)).tiles_total() > grid, tile_costs);
    EXPECT_EQ(Job(Submit(64, 72, 0)).tiles_total(), grid + 4) << "another size has no costs";
    render_.reset();
    channel_.reset();
    coordinator_.reset();
    fs::remove_all(data_dir_);
  }
}

// A plan that does not partition the image into tiles of one band each fails its job at start,
// with the reason, instead of rendering for nothing and failing at assembly.
TEST_F(DurableCoordinatorTest, AStoredTilePlanThatDoesNotCoverTheImageFailsTheJob) {
  fs::create_directories(data_dir_);
  std::string id;
  {
    absl::StatusOr<std::unique_ptr<JobStore>> store = OpenSqliteJobStore(data_dir_ / "jobs.db");
    ASSERT_TRUE(store.ok()) << store.status();
    JobTable table;
    JobSpec spec = TwoTileSpec();
    spec.tile_plan = {{0, 0, 8, 8}, {8, 0, 16, 4}};  // [8, 16) x [4, 8) is missing.
    JobRecord job = table.NewRecord(spec, 2, clock_.Now());
    id = job.id;
    ASSERT_TRUE((*store)->InsertJob(job).ok());
  }
  Start();
  const v1::JobStatus failed = Job(id);
  EXPECT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  EXPECT_THAT(failed.error(), ::testing::HasSubstr("tile plan covers 96 pixels of 128"));
}

}  // namespace

// Messages of one WatchJob stream until `enough` holds for the tiles so far or the stream ends
// (each read bounded by the context's deadline). The coordinator offers a watcher a message once
// per interval of its clock, so each read first moves the fake clock past one.
struct WatchStream {
  WatchStream(v1::RenderService::Stub& stub, FakeClock& clock, const std::string& job, bool replay)
      : clock(clock) {
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::WatchJobRequest request;
    request.set_job_id(job);
    request.set_include_tiles(true);
    request.set_replay_tiles(replay);
    request.set_interval_ms(20);
    reader = stub.WatchJob(&context, request);
  }
  bool ReadUntil(const std::function<bool()>& enough) {
    v1::WatchJobResponse message;
    while (!enough()) {
      clock.Advance(absl::Milliseconds(25));
      if (!reader->Read(&message)) return false;
      last = message.status();
      for (const auto& t : message.tiles()) tiles.push_back(t);
    }
    return true;
  }
  FakeClock& clock;
  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReader<v1::WatchJobResponse>> reader;
  std::vector<v1::TilePixels> tiles;
  v1::JobStatus last;
};

float FirstValue(const v1::TilePixels& tile) {
  float value = -1.0f;
  if (tile.rgba().size() >= sizeof(float)) std::memcpy(&value, tile.rgba().data(), sizeof(float));
  return value;
}

TEST_F(DurableCoordinatorTest, AWatcherThatJoinsLateGetsTheStoredTilesFirstAlsoAfterARestart) {
  Start();
  const auto stored = StoreTwoOfFourTilesThenRestart();
  ASSERT_FALSE(HasFailure());
  const std::string& job = stored.first;
  const std::vector<v1::TileAssignment>& tiles = stored.second;
  WatchStream replayed(*render_, clock_, job, /*replay=*/true);
  WatchStream live_only(*render_, clock_, job, /*replay=*/false);
  ASSERT_TRUE(replayed.ReadUntil([&] { return replayed.tiles.size() >= 2; }));
  ASSERT_EQ(replayed.tiles.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const v1::TilePixels& t = replayed.tiles[size_t(i)];
    EXPECT_TRUE(
        google::protobuf::util::MessageDifferencer::Equals(t.rect(), tiles[size_t(i)].rect()))
        << t.rect().ShortDebugString();
    EXPECT_EQ(t.worker_id(), "w-1") << "the stored tile keeps who rendered it";
    EXPECT_EQ(t.render_micros(), 0) << "replayed tiles have no render time";
    EXPECT_EQ(t.rgba().size(), 8u * 8 * 4 * sizeof(float));
    EXPECT_EQ(FirstValue(t), i == 0 ? 0.25f : 0.5f);
  }
  FakeWorker worker(channel_, 4);
  ASSERT_EQ(worker.WaitRegistered(), "w-2");
  const auto rest = worker.WaitAssigned(2);
  ASSERT_EQ(rest.size(), 2u);
  worker.SendResult(rest[0], 1.0f, -1, 777);
  ASSERT_TRUE(replayed.ReadUntil([&] { return replayed.tiles.size() >= 3; }));
  EXPECT_EQ(replayed.tiles[2].worker_id(), "w-2");
  EXPECT_EQ(replayed.tiles[2].render_micros(), 777);
  ASSERT_TRUE(live_only.ReadUntil([&] { return !live_only.tiles.empty(); }));
  ASSERT_EQ(live_only.tiles.size(), 1u) << "a watcher without replay_tiles gets new tiles only";
  EXPECT_EQ(live_only.tiles[0].render_micros(), 777);
  worker.SendResult(rest[1], 1.0f, -1, 888);
  const auto terminal = [](const WatchStream& w) {
    return [&w] { return w.last.state() == v1::JOB_STATE_COMPLETED; };
  };
  EXPECT_TRUE(replayed.ReadUntil(terminal(replayed)));
  EXPECT_TRUE(live_only.ReadUntil(terminal(live_only)));
  EXPECT_EQ(replayed.tiles.size(), 4u);
  EXPECT_EQ(live_only.tiles.size(), 2u);
}

TEST_F(DurableCoordinatorTest, APriorityChangeReordersTheQueueSurvivesARestartAndRefusesBadInput) {
  Start();
  const std::string first = Submit(8, 8, 8);
  const std::string second = Submit(8, 8, 8);
  EXPECT_EQ(Job(first).queue_position(), 0);
  EXPECT_EQ(Job(second).queue_position(), 1);
  const auto set_priority = [&](const std::string& job, int priority, v1::JobStatus* status) {
    grpc::ClientContext ctx;
    v1::SetJobPriorityRequest request;
    request.set_job_id(job);
    request.set_priority(priority);
    v1::SetJobPriorityResponse response;
    grpc::Status s = render_->SetJobPriority(&ctx, request, &response);
    if (status != nullptr) *status = response.status();
    return s;
  };
  v1::JobStatus changed;
  ASSERT_TRUE(set_priority(second, 10, &changed).ok());
  EXPECT_EQ(changed.priority(), 10);
  EXPECT_EQ(changed.queue_position(), 0);
  EXPECT_EQ(Job(first).queue_position(), 1);

  grpc::Status s = set_priority(second, 101, nullptr);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "priority: must be in [-100, 100]");
  s = set_priority("job-none", 1, nullptr);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(s.error_message(), "job_id: no job \"job-none\"");
  {
    grpc::ClientContext ctx;
    v1::CancelJobRequest request;
    request.set_job_id(first);
    v1::CancelJobResponse response;
    ASSERT_TRUE(render_->CancelJob(&ctx, request, &response).ok());
  }
  s = set_priority(first, 1, nullptr);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("is CANCELLED"), std::string::npos) << s.error_message();

  // The store keeps the new priority: after a restart the job still goes before a newer one.
  Restart();
  EXPECT_EQ(Job(second).priority(), 10);
  const std::string third = Submit(8, 8, 8);
  EXPECT_EQ(Job(second).queue_position(), 0);
  EXPECT_EQ(Job(third).queue_position(), 1);
  FakeWorker worker(channel_, 1);
  ASSERT_FALSE(worker.WaitRegistered().empty());
  const auto out = worker.WaitAssigned(1);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].job_id(), second);
}

}  // namespace tilecast::server
