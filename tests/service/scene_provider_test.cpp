// SceneProvider with the session and the render pool wired the way the worker wires them: a slow
// scene build of one job must not hold up the tiles of another. Real threads; every wait is on
// an event with a bounded timeout.
#include "worker/scene_provider.h"

#include <gtest/gtest.h>

#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "common/sync/sync.h"
#include "worker/core/render.h"
#include "worker/render_pool.h"
#include "worker/session.h"

namespace tilecast::worker {
namespace {

constexpr absl::Duration kWait = absl::Seconds(20);

absl::StatusOr<SceneCache::Built> EmptyScene() {
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(SceneDesc{});
  if (!scene.ok()) return scene.status();
  return SceneCache::Built{*scene, 1};
}

v1::AttachResponse Assign(const std::string& job_id, int tiles) {
  v1::AttachResponse m;
  v1::JobSpec* spec = m.mutable_assignments()->add_jobs();
  spec->set_job_id(job_id);
  spec->set_bundle_digest("digest-" + job_id);
  spec->mutable_settings()->set_width(tiles);
  spec->mutable_settings()->set_height(1);
  spec->mutable_settings()->set_spp(1);
  spec->set_tile_precision(v1::TILE_PRECISION_FLOAT32);
  for (int t = 0; t < tiles; ++t) {
    v1::TileAssignment* a = m.mutable_assignments()->add_tiles();
    a->set_job_id(job_id);
    a->set_tile_index(t);
    a->mutable_rect()->set_x0(t);
    a->mutable_rect()->set_x1(t + 1);
    a->mutable_rect()->set_y1(1);
  }
  return m;
}

// The pump of worker.cpp in miniature: events go into the session under one lock and its
// actions go to the pool and the provider; it counts the tiles rendered per job.
class MiniWorker {
 public:
  explicit MiniWorker(SceneProvider::BuildFunction build)
      : pool_(1, [this](RenderOutcome o) { OnRenderDone(std::move(o)); }),
        provider_(&cache_, std::move(build), /*threads=*/2,
                  [this](BuildTicket ticket,
                         absl::StatusOr<std::shared_ptr<const RenderScene>> scene, bool built) {
                    Feed([&](WorkerSession& s) {
                      if (scene.ok()) {
                        s.OnSceneReady(ticket, *scene, built, absl::Now());
                      } else {
                        s.OnSceneFailed(ticket, scene.status(), absl::Now());
                      }
                    });
                  }) {
    WorkerSession::Options options;
    options.threads = 1;
    options.max_in_flight = 16;
    MutexLock lock(&mu_);
    session_.emplace(options, absl::Now());
    session_->Start(absl::Now());
    session_->OnMessage(RegisteredMessage(), absl::Now());
    ExecuteLocked();
  }
  ~MiniWorker() {
    provider_.Stop();
    pool_.Stop();
  }

  template <typename F>
  void Feed(F&& f) {
    MutexLock lock(&mu_);
    f(*session_);
    ExecuteLocked();
  }
  // Waits until `tiles` tiles of `job_id` were rendered.
  bool AwaitRendered(const std::string& job_id, int tiles) {
    MutexLock lock(&mu_);
    const auto done = [&]()
                          ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return rendered_[job_id] >= tiles; };
    return mu_.AwaitWithTimeout(absl::Condition(&done), kWait);
  }
  int rendered(const std::string& job_id) {
    MutexLock lock(&mu_);
    return rendered_[job_id];
  }

 private:
  void OnRenderDone(RenderOutcome outcome) {
    MutexLock lock(&mu_);
    if (outcome.status.ok()) ++rendered_[job_of_.at(outcome.ticket)];
    session_->OnRenderDone(std::move(outcome), absl::Now());
    ExecuteLocked();
  }
  static v1::AttachResponse RegisteredMessage() {
    v1::AttachResponse m;
    m.mutable_registered()->mutable_heartbeat_timeout()->set_seconds(600);
    return m;
  }
  void ExecuteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    SessionActions a = session_->TakeActions();
    for (RenderRequest& r : a.render) {
      job_of_[r.ticket] = r.job_id;
      pool_.Submit(std::move(r));
    }
    for (RenderTicket t : a.cancel) pool_.Cancel(t);
    for (SceneRequest& s : a.build) provider_.Request(std::move(s));
  }

  SceneCache cache_{int64_t(1) << 30};
  Mutex mu_;
  std::optional<WorkerSession> session_ ABSL_GUARDED_BY(mu_);
  std::map<RenderTicket, std::string> job_of_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, int> rendered_ ABSL_GUARDED_BY(mu_);
  RenderPool pool_;
  SceneProvider provider_;
};

TEST(SceneProvider, ASlowBuildOfOneJobDoesNotHoldUpAnotherJobsTiles) {
  Notification b_building, release_b;
  std::atomic<bool> b_built{false};
  MiniWorker worker([&](const SceneRequest& request) -> absl::StatusOr<SceneCache::Built> {
    if (request.job_id == "B") {
      b_building.Notify();
      // Stands for a huge BVH: done only when the test says so (or, failing that, at kWait).
      release_b.WaitForNotificationWithTimeout(kWait);
      b_built = true;
    }
    return EmptyScene();
  });
  // B comes first, and its tiles are ahead of A's in dispatch order.
  worker.Feed([](WorkerSession& s) { s.OnMessage(Assign("B", 4), absl::Now()); });
  ASSERT_TRUE(b_building.WaitForNotificationWithTimeout(kWait));
  worker.Feed([](WorkerSession& s) { s.OnMessage(Assign("A", 6), absl::Now()); });

  EXPECT_TRUE(worker.AwaitRendered("A", 6)) << "A's tiles waited for B's scene";
  EXPECT_FALSE(b_built) << "B's build finished before A's tiles were rendered";
  EXPECT_EQ(worker.rendered("B"), 0) << "a tile of B was rendered before its scene was ready";

  release_b.Notify();
  EXPECT_TRUE(worker.AwaitRendered("B", 4));
}

TEST(SceneProvider, ReportsAFailedBuildWithItsStatus) {
  SceneCache cache(1 << 20);
  Notification done;
  absl::Status reported;  // Written before done.Notify(), read after it.
  BuildTicket reported_ticket = 0;
  SceneProvider provider(
      &cache,
      [](const SceneRequest&) -> absl::StatusOr<SceneCache::Built> {
        return absl::InvalidArgumentError("scene.json: line 3: unknown key \"camra\"");
      },
      1,
      [&](BuildTicket ticket, absl::StatusOr<std::shared_ptr<const RenderScene>> scene, bool) {
        reported_ticket = ticket;
        reported = scene.status();
        done.Notify();
      });
  provider.Request(SceneRequest{5, "A", "digest-A", {}});
  ASSERT_TRUE(done.WaitForNotificationWithTimeout(kWait));
  EXPECT_EQ(reported_ticket, 5u);
  EXPECT_EQ(reported, absl::InvalidArgumentError("scene.json: line 3: unknown key \"camra\""));
  EXPECT_EQ(cache.size(), 0) << "a failure was cached";
}

}  // namespace
}  // namespace tilecast::worker
