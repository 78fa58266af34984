// WorkerSession: the worker's protocol logic driven by hand with a fake clock. No threads, no
// sleeps, no network: every input is a call, every consequence an action or a message.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "worker/session.h"

namespace tilecast::worker {
namespace {

const absl::Time kT0 = absl::FromUnixSeconds(2'000'000);

WorkerSession::Options TestOptions() {
  WorkerSession::Options o;
  o.coordinator = "coord.test:7070";
  o.name = "w-test";
  o.threads = 2;
  o.max_in_flight = 8;
  o.reconnect_timeout = absl::Seconds(10);
  o.register_timeout = absl::Seconds(5);
  return o;
}

v1::AttachResponse Registered(absl::Duration heartbeat_timeout = absl::Seconds(2)) {
  v1::AttachResponse m;
  m.mutable_registered()->set_worker_id("w-1");
  m.mutable_registered()->mutable_heartbeat_timeout()->set_seconds(
      absl::ToInt64Seconds(heartbeat_timeout));
  return m;
}

// Tiles of `job_id` (tile i covers pixel column i); with_spec sends the JobSpec along.
v1::AttachResponse Assign(const std::string& job_id, std::vector<int> tiles, bool with_spec = true,
                          v1::TilePrecision precision = v1::TILE_PRECISION_FLOAT32) {
  v1::AttachResponse m;
  if (with_spec) {
    v1::JobSpec* spec = m.mutable_assignments()->add_jobs();
    spec->set_job_id(job_id);
    spec->set_bundle_digest("digest-" + job_id);
    spec->mutable_bundle()->set_scene_path("scene.json");
    spec->set_tile_precision(precision);
  }
  for (int t : tiles) {
    v1::TileAssignment* a = m.mutable_assignments()->add_tiles();
    a->set_job_id(job_id);
    a->set_tile_index(t);
    a->mutable_rect()->set_x0(t);
    a->mutable_rect()->set_x1(t + 1);
    a->mutable_rect()->set_y1(1);
  }
  return m;
}

v1::AttachResponse CancelJob(const std::string& job_id) {
  v1::AttachResponse m;
  m.mutable_cancel()->add_job_ids(job_id);
  return m;
}

v1::AttachResponse CancelTile(const std::string& job_id, int tile) {
  v1::AttachResponse m;
  v1::TileRef* ref = m.mutable_cancel()->add_tiles();
  ref->set_job_id(job_id);
  ref->set_tile_index(tile);
  return m;
}

RenderOutcome Rendered(RenderTicket ticket, size_t rgba_bytes = 16) {
  RenderOutcome o;
  o.ticket = ticket;
  o.rgba = std::string(rgba_bytes, 'x');
  o.stats.primary_rays = 10;
  o.render_micros = 5;
  return o;
}

std::vector<v1::AttachRequest> Messages(const SessionActions& a, v1::AttachRequest::KindCase kind) {
  std::vector<v1::AttachRequest> out;
  for (const auto& m : a.messages) {
    if (m.kind_case() == kind) out.push_back(m);
  }
  return out;
}

std::vector<int> ResultTiles(const SessionActions& a) {
  std::vector<int> tiles;
  for (const auto& m : Messages(a, v1::AttachRequest::kResults)) {
    for (const auto& r : m.results().results()) tiles.push_back(r.tile_index());
  }
  return tiles;
}

std::vector<int> ReturnedTiles(const SessionActions& a) {
  std::vector<int> tiles;
  for (const auto& m : Messages(a, v1::AttachRequest::kReturnTiles)) {
    for (const auto& r : m.return_tiles().tiles()) tiles.push_back(r.tile_index());
  }
  return tiles;
}

class WorkerSessionTest : public ::testing::Test {
 protected:
  // Starts, registers and drops the first heartbeat.
  void Connect() {
    session_.Start(now_);
    session_.TakeActions();
    session_.OnMessage(Registered(), now_);
    session_.TakeActions();
  }
  // Tile index of each render action, and remembers ticket -> tile.
  std::vector<int> RenderedTiles(const SessionActions& a) {
    std::vector<int> tiles;
    for (const RenderRequest& r : a.render) {
      tiles.push_back(r.rect.x0);
      tile_of_[r.rect.x0] = r.ticket;
    }
    return tiles;
  }
  RenderTicket Ticket(int tile) { return tile_of_.at(tile); }

  absl::Time now_ = kT0;
  WorkerSession session_{TestOptions(), kT0};
  std::map<int, RenderTicket> tile_of_;
};

TEST_F(WorkerSessionTest, StartOpensAStreamAndRegisters) {
  session_.Start(now_);
  SessionActions a = session_.TakeActions();
  EXPECT_TRUE(a.open_stream);
  ASSERT_EQ(a.messages.size(), 1u);
  const v1::RegisterWorker& reg = a.messages[0].register_();
  EXPECT_EQ(reg.name(), "w-test");
  EXPECT_EQ(reg.threads(), 2);
  EXPECT_EQ(reg.max_in_flight(), 8);
  EXPECT_EQ(reg.protocol_version(), 1);
  EXPECT_FALSE(session_.registered());

  session_.OnMessage(Registered(absl::Seconds(2)), now_);
  EXPECT_TRUE(session_.registered());
  EXPECT_EQ(session_.heartbeat_interval(), absl::Milliseconds(500));  // A quarter of 2 s.
  a = session_.TakeActions();
  ASSERT_EQ(Messages(a, v1::AttachRequest::kHeartbeat).size(), 1u) << "first heartbeat at once";
}

TEST_F(WorkerSessionTest, RegistrationTimeoutCancelsTheStream) {
  session_.Start(now_);
  session_.TakeActions();
  session_.Tick(now_ + absl::Seconds(4));
  EXPECT_FALSE(session_.TakeActions().cancel_stream);
  session_.Tick(now_ + absl::Seconds(5));
  EXPECT_TRUE(session_.TakeActions().cancel_stream);
  session_.OnStreamClosed(absl::CancelledError("cancelled"), now_ + absl::Seconds(5));
  EXPECT_EQ(session_.NextWakeup(), now_ + absl::Seconds(5) + kFirstReconnectDelay);
}

TEST_F(WorkerSessionTest, RendersOnlyTilesWhoseSceneIsReady) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2}), now_);
  SessionActions a = session_.TakeActions();
  ASSERT_EQ(a.build.size(), 1u);
  EXPECT_EQ(a.build[0].job_id, "A");
  EXPECT_EQ(a.build[0].digest, "digest-A");
  EXPECT_TRUE(a.render.empty()) << "rendered before the scene was ready";
  const BuildTicket build_a = a.build[0].ticket;

  // Job B's scene is ready first; its tiles go ahead of A's earlier ones.
  session_.OnMessage(Assign("B", {10, 11, 12}), now_);
  const BuildTicket build_b = session_.TakeActions().build.at(0).ticket;
  session_.OnSceneReady(build_b, nullptr, /*built=*/true, now_);
  EXPECT_EQ(RenderedTiles(session_.TakeActions()), (std::vector<int>{10, 11}));  // Two threads.
  EXPECT_EQ(session_.queued_tiles(), 4);

  session_.OnSceneReady(build_a, nullptr, /*built=*/false, now_);
  EXPECT_TRUE(session_.TakeActions().render.empty()) << "more tiles than render threads";
  // A freed thread takes the oldest ready tile: A's, in dispatch order.
  session_.OnRenderDone(Rendered(Ticket(10)), now_);
  EXPECT_EQ(RenderedTiles(session_.TakeActions()), (std::vector<int>{0}));
  EXPECT_EQ(session_.counters().scene_builds, 1);
  // B built its scene (its first tile is the build); the others found a scene ready.
  EXPECT_EQ(session_.counters().scene_cache_hits, 2);
}

TEST_F(WorkerSessionTest, ReconnectBackoffGrowsToItsCapAndResetsAfterRegistering) {
  session_.Start(now_);
  session_.TakeActions();
  std::vector<absl::Duration> delays;
  for (int attempt = 0; attempt < 7; ++attempt) {
    session_.OnStreamClosed(absl::UnavailableError("connection refused"), now_);
    EXPECT_FALSE(session_.finished());
    const absl::Time reconnect = session_.NextWakeup();
    delays.push_back(reconnect - now_);
    session_.Tick(reconnect - absl::Milliseconds(1));
    EXPECT_FALSE(session_.TakeActions().open_stream) << "reconnected early";
    now_ = reconnect;
    session_.Tick(now_);
    SessionActions a = session_.TakeActions();
    ASSERT_TRUE(a.open_stream);
    ASSERT_EQ(Messages(a, v1::AttachRequest::kRegister).size(), 1u);
  }
  EXPECT_EQ(delays, (std::vector<absl::Duration>{absl::Milliseconds(100), absl::Milliseconds(200),
                                                 absl::Milliseconds(400), absl::Milliseconds(800),
                                                 absl::Milliseconds(1600), absl::Seconds(2),
                                                 absl::Seconds(2)}));
  session_.OnMessage(Registered(), now_);
  session_.OnStreamClosed(absl::UnavailableError("coordinator restarted"), now_);
  EXPECT_EQ(session_.NextWakeup(), now_ + absl::Milliseconds(100));
}

TEST_F(WorkerSessionTest, GivesUpAfterTheReconnectTimeoutNamingTheLastError) {
  session_.Start(now_);
  while (!session_.finished()) {
    session_.TakeActions();
    session_.OnStreamClosed(absl::UnavailableError("connection refused"), now_);
    if (session_.finished()) break;
    now_ = session_.NextWakeup();
    session_.Tick(now_);
    ASSERT_LT(now_, kT0 + absl::Seconds(20)) << "never gave up";
  }
  EXPECT_GT(now_ - kT0, absl::Seconds(10));
  EXPECT_EQ(session_.final_status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(session_.final_status().message(),
            "coordinator coord.test:7070 unreachable for 10s: connection refused");
}

TEST_F(WorkerSessionTest, ReconnectTimeoutCountsFromTheEndOfTheLastRegisteredSession) {
  Connect();
  now_ += absl::Seconds(30);  // A long, healthy session.
  session_.OnStreamClosed(absl::UnavailableError("coordinator went away"), now_);
  EXPECT_FALSE(session_.finished());
  EXPECT_EQ(session_.NextWakeup(), now_ + kFirstReconnectDelay);
}

TEST_F(WorkerSessionTest, HeartbeatsAtTheCadenceWithCounters) {
  Connect();  // Heartbeat interval 500 ms; the first went at kT0.
  session_.Tick(now_ + absl::Milliseconds(499));
  EXPECT_TRUE(Messages(session_.TakeActions(), v1::AttachRequest::kHeartbeat).empty());
  EXPECT_EQ(session_.NextWakeup(), now_ + absl::Milliseconds(500));

  session_.OnMessage(Assign("A", {0, 1, 2}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(0)), now_ + absl::Milliseconds(1));
  session_.TakeActions();

  now_ += absl::Milliseconds(500);
  session_.Tick(now_);
  auto beats = Messages(session_.TakeActions(), v1::AttachRequest::kHeartbeat);
  ASSERT_EQ(beats.size(), 1u);
  EXPECT_EQ(beats[0].heartbeat().tiles_held(), 2);  // One rendering, one queued.
  EXPECT_EQ(beats[0].heartbeat().counters().tiles_rendered(), 1);
  EXPECT_EQ(beats[0].heartbeat().counters().rays(), 10u);
  EXPECT_EQ(beats[0].heartbeat().counters().scene_builds(), 1);

  session_.Tick(now_ + absl::Milliseconds(499));
  EXPECT_TRUE(Messages(session_.TakeActions(), v1::AttachRequest::kHeartbeat).empty());
  session_.Tick(now_ + absl::Milliseconds(500));
  EXPECT_EQ(Messages(session_.TakeActions(), v1::AttachRequest::kHeartbeat).size(), 1u);
}

TEST_F(WorkerSessionTest, LostStreamDropsEverythingAndStopsRenders) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2, 3}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  EXPECT_EQ(RenderedTiles(session_.TakeActions()), (std::vector<int>{0, 1}));

  // The coordinator went silent and keepalive broke the stream: it requeued all four tiles.
  session_.OnStreamClosed(absl::UnavailableError("keepalive watchdog timeout"), now_);
  SessionActions a = session_.TakeActions();
  EXPECT_EQ(std::set<RenderTicket>(a.cancel.begin(), a.cancel.end()),
            (std::set<RenderTicket>{Ticket(0), Ticket(1)}));
  EXPECT_TRUE(a.messages.empty());
  EXPECT_TRUE(a.trim_cache);
  EXPECT_EQ(session_.queued_tiles(), 0);

  now_ = session_.NextWakeup();
  session_.Tick(now_);
  EXPECT_TRUE(session_.TakeActions().open_stream);
  session_.OnMessage(Registered(), now_);
  session_.TakeActions();
  // A render of the old stream finishing late is not sent on the new one.
  session_.OnRenderDone(Rendered(Ticket(0)), now_);
  session_.OnRenderDone(Rendered(Ticket(1)), now_);
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty());
  EXPECT_EQ(session_.counters().tiles_cancelled, 2);
  // The job was forgotten: a tile of it without its spec goes back.
  session_.OnMessage(Assign("A", {2}, /*with_spec=*/false), now_);
  EXPECT_EQ(ReturnedTiles(session_.TakeActions()), (std::vector<int>{2}));
}

// A coordinator killed and restarted (issue 11) knows nothing of the old session's leases: a
// result that was lingering in the batch when the stream broke must not go to the new session
// (it would be rejected, or count against the worker), and the tile is not counted rendered
// twice by the worker either: it is rendered again only if the new coordinator assigns it.
TEST_F(WorkerSessionTest, AResultLingeringWhenTheStreamBreaksIsNotSentOnTheNextSession) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2, 3}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(0)), now_);  // Lingers: tile 1 is still rendering.
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty());
  EXPECT_EQ(session_.counters().tiles_rendered, 1);

  session_.OnStreamClosed(absl::UnavailableError("Socket closed"), now_);
  session_.TakeActions();
  now_ = session_.NextWakeup();
  session_.Tick(now_);
  EXPECT_TRUE(session_.TakeActions().open_stream);
  session_.OnMessage(Registered(), now_);
  session_.Tick(now_ + kResultLinger);
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty());
  // Tile 1 of the old session finishing late is not sent either (its render was cancelled).
  session_.OnRenderDone(Rendered(Ticket(1)), now_);
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty());
  EXPECT_EQ(session_.counters().tiles_rendered, 1);
  EXPECT_EQ(session_.counters().tiles_cancelled, 1);
}

TEST_F(WorkerSessionTest, DrainReturnsQueuedTilesAndClosesAfterRunningOnesFinish) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2, 3}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());

  session_.Drain(now_);
  SessionActions a = session_.TakeActions();
  ASSERT_GE(a.messages.size(), 2u);
  EXPECT_TRUE(a.messages[0].has_drain());
  EXPECT_EQ(ReturnedTiles(a), (std::vector<int>{2, 3}));
  EXPECT_FALSE(a.half_close);

  session_.OnMessage(Assign("A", {4}, /*with_spec=*/false), now_);
  EXPECT_EQ(ReturnedTiles(session_.TakeActions()), (std::vector<int>{4})) << "took a tile";

  session_.OnRenderDone(Rendered(Ticket(0)), now_);
  a = session_.TakeActions();
  EXPECT_FALSE(a.half_close) << "closed with a tile still rendering";
  session_.OnRenderDone(Rendered(Ticket(1)), now_);
  a = session_.TakeActions();
  EXPECT_EQ(ResultTiles(a), (std::vector<int>{0, 1}));
  EXPECT_TRUE(a.half_close);
  ASSERT_FALSE(a.messages.empty());
  ASSERT_TRUE(a.messages.back().has_heartbeat()) << "the final counters go last";
  EXPECT_EQ(a.messages.back().heartbeat().counters().tiles_rendered(), 2);

  session_.OnStreamClosed(absl::OkStatus(), now_);
  EXPECT_TRUE(session_.finished());
  EXPECT_TRUE(session_.final_status().ok());
  EXPECT_FALSE(session_.TakeActions().open_stream);
}

TEST_F(WorkerSessionTest, DrainWhileDisconnectedFinishesAtOnce) {
  session_.Start(now_);
  session_.OnStreamClosed(absl::UnavailableError("connection refused"), now_);
  session_.Drain(now_);
  EXPECT_TRUE(session_.finished());
  EXPECT_TRUE(session_.final_status().ok());
}

TEST_F(WorkerSessionTest, DrainWhileConnectingSaysSoOnceRegisteredAndCloses) {
  session_.Start(now_);
  session_.TakeActions();
  session_.Drain(now_);
  EXPECT_FALSE(session_.finished()) << "the coordinator was never told";
  EXPECT_TRUE(session_.TakeActions().messages.empty()) << "wrote before registering";
  session_.OnMessage(Registered(), now_);
  SessionActions a = session_.TakeActions();
  ASSERT_FALSE(a.messages.empty());
  EXPECT_TRUE(a.messages[0].has_drain());
  EXPECT_TRUE(a.half_close) << "nothing to finish, yet the stream stays open";
}

TEST_F(WorkerSessionTest, AnAnswerOtherThanRegisteredCancelsTheStream) {
  session_.Start(now_);
  session_.TakeActions();
  session_.OnMessage(Assign("A", {0}), now_);
  SessionActions a = session_.TakeActions();
  EXPECT_TRUE(a.cancel_stream);
  EXPECT_TRUE(a.build.empty());
  session_.OnStreamClosed(absl::CancelledError("cancelled"), now_);
  EXPECT_EQ(session_.NextWakeup(), now_ + kFirstReconnectDelay);
}

TEST_F(WorkerSessionTest, CancelDuringSceneBuildNeverRendersTheJob) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2}), now_);
  const BuildTicket build_a = session_.TakeActions().build.at(0).ticket;
  session_.OnMessage(CancelJob("A"), now_);
  EXPECT_TRUE(session_.TakeActions().trim_cache);
  EXPECT_EQ(session_.counters().tiles_cancelled, 3);

  session_.OnSceneReady(build_a, nullptr, /*built=*/true, now_);
  SessionActions a = session_.TakeActions();
  EXPECT_TRUE(a.render.empty()) << "rendered a tile of a cancelled job";
  EXPECT_EQ(session_.queued_tiles(), 0);
  EXPECT_EQ(session_.counters().scene_builds, 1) << "the BVH was built all the same";

  // The same job id sent again (a new stream, or a resubmission) builds anew.
  session_.OnMessage(Assign("A", {0}), now_);
  a = session_.TakeActions();
  ASSERT_EQ(a.build.size(), 1u);
  EXPECT_NE(a.build[0].ticket, build_a);
  session_.OnSceneReady(build_a, nullptr, true, now_);  // The stale build, reported late.
  EXPECT_TRUE(session_.TakeActions().render.empty());
  session_.OnSceneReady(a.build[0].ticket, nullptr, true, now_);
  EXPECT_EQ(RenderedTiles(session_.TakeActions()), (std::vector<int>{0}));
}

TEST_F(WorkerSessionTest, CancelOfATileDropsItQueuedAndStopsItRunning) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2, 3}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  EXPECT_EQ(RenderedTiles(session_.TakeActions()), (std::vector<int>{0, 1}));

  session_.OnMessage(CancelTile("A", 2), now_);  // Queued.
  session_.OnMessage(CancelTile("A", 1), now_);  // Rendering.
  SessionActions a = session_.TakeActions();
  EXPECT_EQ(a.cancel, (std::vector<RenderTicket>{Ticket(1)}));
  EXPECT_EQ(session_.queued_tiles(), 1);

  // The freed thread takes tile 3, never tile 2.
  session_.OnRenderDone(RenderOutcome{Ticket(1), absl::CancelledError("stopped")}, now_);
  EXPECT_EQ(RenderedTiles(session_.TakeActions()), (std::vector<int>{3}));
  EXPECT_EQ(session_.counters().tiles_cancelled, 2);
}

TEST_F(WorkerSessionTest, ATileCancelledWhileRenderingIsNotSentEvenIfItFinishes) {
  Connect();
  session_.OnMessage(Assign("A", {0}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  // Another worker's copy won; this one finished its last row before seeing the cancel.
  session_.OnMessage(CancelTile("A", 0), now_);
  session_.TakeActions();
  session_.OnRenderDone(Rendered(Ticket(0)), now_);
  session_.Tick(now_ + absl::Seconds(1));
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty()) << "sent a duplicate result";
  EXPECT_EQ(session_.counters().tiles_cancelled, 1);
  EXPECT_EQ(session_.counters().tiles_rendered, 0);
}

TEST_F(WorkerSessionTest, ResultsLingerThenGoTogether) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2, 3}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(0)), now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(1)), now_ + absl::Milliseconds(3));
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty()) << "sent without lingering";
  EXPECT_EQ(session_.NextWakeup(), now_ + kResultLinger);
  session_.Tick(now_ + kResultLinger - absl::Microseconds(1));
  EXPECT_TRUE(ResultTiles(session_.TakeActions()).empty());
  session_.Tick(now_ + kResultLinger);
  SessionActions a = session_.TakeActions();
  EXPECT_EQ(ResultTiles(a), (std::vector<int>{0, 1}));
  EXPECT_EQ(Messages(a, v1::AttachRequest::kResults).size(), 1u) << "one message for both";
}

// held_micros: from the assignment's arrival to the end of its render, waiting for the scene
// and a thread included; the coordinator subtracts it from the tile's latency to size the
// worker's window.
TEST_F(WorkerSessionTest, ResultsCarryHowLongTheWorkerHeldEachTile) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1}), now_);
  // The scene is ready 3 ms later; one tile renders until 8 ms, the other after it.
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true,
                        now_ + absl::Milliseconds(3));
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(0)), now_ + absl::Milliseconds(8));
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(1)), now_ + absl::Milliseconds(12));
  session_.Tick(now_ + absl::Milliseconds(12) + kResultLinger);
  std::map<int, v1::TileResult> results;
  for (const auto& m : Messages(session_.TakeActions(), v1::AttachRequest::kResults)) {
    for (const auto& r : m.results().results()) results[r.tile_index()] = r;
  }
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].held_micros(), 8000);
  EXPECT_EQ(results[1].held_micros(), 12000);
  EXPECT_EQ(results[1].render_micros(), 5);
}

TEST_F(WorkerSessionTest, ResultsGoAtOnceWhenTheWorkerIsIdle) {
  Connect();
  session_.OnMessage(Assign("A", {0}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(0)), now_);
  EXPECT_EQ(ResultTiles(session_.TakeActions()), (std::vector<int>{0}));
}

TEST_F(WorkerSessionTest, AFullBatchOf32TilesGoesAtOnce) {
  Connect();
  std::vector<int> tiles;
  for (int i = 0; i < 40; ++i) tiles.push_back(i);
  session_.OnMessage(Assign("A", tiles), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  for (int i = 0; i < 31; ++i) {
    session_.OnRenderDone(Rendered(Ticket(i)), now_);
    SessionActions a = session_.TakeActions();
    RenderedTiles(a);
    ASSERT_TRUE(ResultTiles(a).empty()) << "sent at " << i + 1 << " tiles";
  }
  session_.OnRenderDone(Rendered(Ticket(31)), now_);
  SessionActions a = session_.TakeActions();
  EXPECT_EQ(ResultTiles(a).size(), kResultBatchTiles);
  EXPECT_EQ(Messages(a, v1::AttachRequest::kResults).size(), 1u);
}

TEST_F(WorkerSessionTest, AMebibyteOfPixelsGoesAtOnce) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1, 2, 3}), now_);
  session_.OnSceneReady(session_.TakeActions().build.at(0).ticket, nullptr, true, now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(0), 600 << 10), now_);
  RenderedTiles(session_.TakeActions());
  session_.OnRenderDone(Rendered(Ticket(1), 600 << 10), now_);
  SessionActions a = session_.TakeActions();
  EXPECT_EQ(ResultTiles(a), (std::vector<int>{0, 1}));
}

TEST_F(WorkerSessionTest, ASceneThatFailsFailsTheJobWithItsMessage) {
  Connect();
  session_.OnMessage(Assign("A", {0, 1}), now_);
  const BuildTicket build = session_.TakeActions().build.at(0).ticket;
  session_.OnSceneFailed(build, absl::NotFoundError("mesh \"x.obj\": file not found"), now_);
  SessionActions a = session_.TakeActions();
  auto failures = Messages(a, v1::AttachRequest::kJobFailure);
  ASSERT_EQ(failures.size(), 1u);
  EXPECT_EQ(failures[0].job_failure().job_id(), "A");
  EXPECT_EQ(failures[0].job_failure().code(), int(absl::StatusCode::kNotFound));
  EXPECT_EQ(failures[0].job_failure().message(), "mesh \"x.obj\": file not found");
  EXPECT_TRUE(a.render.empty());
  session_.OnMessage(Assign("A", {2}, /*with_spec=*/false), now_);
  EXPECT_EQ(ReturnedTiles(session_.TakeActions()), (std::vector<int>{2}));
}

TEST_F(WorkerSessionTest, AnUnknownTilePrecisionFailsTheJob) {
  Connect();
  session_.OnMessage(Assign("A", {0}, true, v1::TilePrecision(77)), now_);
  SessionActions a = session_.TakeActions();
  EXPECT_EQ(Messages(a, v1::AttachRequest::kJobFailure).size(), 1u);
  EXPECT_TRUE(a.build.empty());
  EXPECT_EQ(ReturnedTiles(a), (std::vector<int>{0}));
}

}  // namespace
}  // namespace tilecast::worker
