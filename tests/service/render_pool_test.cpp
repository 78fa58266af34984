// RenderPool: real threads; every wait is on an event with a bounded timeout.
#include "worker/render_pool.h"

#include <gtest/gtest.h>

#include <cstring>
#include <optional>

#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "common/sync/sync.h"
#include "common/types/tile_codec.h"
#include "worker/core/render.h"

namespace tilecast::worker {
namespace {

constexpr absl::Duration kWait = absl::Seconds(20);

// Collects outcomes from the pool's threads.
class Outcomes {
 public:
  void Add(RenderOutcome outcome) {
    MutexLock lock(&mu_);
    outcomes_.push_back(std::move(outcome));
  }
  // The outcome of `ticket`, waiting for it at most kWait.
  std::optional<RenderOutcome> Await(RenderTicket ticket) {
    MutexLock lock(&mu_);
    const auto has = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return Find(ticket) != nullptr; };
    if (!mu_.AwaitWithTimeout(absl::Condition(&has), kWait)) return std::nullopt;
    return *Find(ticket);
  }

 private:
  const RenderOutcome* Find(RenderTicket ticket) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    for (const RenderOutcome& o : outcomes_) {
      if (o.ticket == ticket) return &o;
    }
    return nullptr;
  }
  Mutex mu_;
  std::vector<RenderOutcome> outcomes_ ABSL_GUARDED_BY(mu_);
};

RenderRequest Request(RenderTicket ticket, TileRect rect = {0, 0, 4, 2}) {
  RenderRequest r;
  r.ticket = ticket;
  r.settings.width = 4;
  r.settings.height = 2;
  r.settings.spp = 1;
  r.rect = rect;
  return r;
}

TEST(RenderPool, RendersThroughRenderTileAndEncodesThePixels) {
  SceneDesc desc;
  desc.background = Rgb(0.25f);
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(desc);
  ASSERT_TRUE(scene.ok()) << scene.status();
  Outcomes outcomes;
  RenderPool pool(2, [&](RenderOutcome o) { outcomes.Add(std::move(o)); });
  RenderRequest request = Request(7);
  request.scene = *scene;
  pool.Submit(request);
  std::optional<RenderOutcome> done = outcomes.Await(7);
  ASSERT_TRUE(done.has_value()) << "no outcome";
  ASSERT_TRUE(done->status.ok()) << done->status;
  ASSERT_EQ(done->rgba.size(), size_t(4 * 2) * 4 * sizeof(float));  // Float32 by default.
  float first_red = 0;
  std::memcpy(&first_red, done->rgba.data(), sizeof(float));
  EXPECT_EQ(first_red, 0.25f) << "the empty scene shows its background";
  EXPECT_EQ(done->stats.primary_rays, 8u);
}

TEST(RenderPool, CancelStopsARunningTile) {
  Notification started;
  std::atomic<bool> saw_cancel{false};
  Outcomes outcomes;
  RenderPool pool(
      1, [&](RenderOutcome o) { outcomes.Add(std::move(o)); },
      [&](const RenderRequest&, const CancelToken& token, std::span<float>, RenderStats*) {
        started.Notify();
        // Stands for a long tile: it ends only when cancelled (or, failing that, at kWait).
        const absl::Time give_up = absl::Now() + kWait;
        while (!token.cancelled() && absl::Now() < give_up) absl::SleepFor(absl::Milliseconds(1));
        saw_cancel = token.cancelled();
        return token.cancelled() ? absl::CancelledError("stopped between rows") : absl::OkStatus();
      });
  pool.Submit(Request(1));
  ASSERT_TRUE(started.WaitForNotificationWithTimeout(kWait));
  pool.Cancel(1);
  std::optional<RenderOutcome> done = outcomes.Await(1);
  ASSERT_TRUE(done.has_value());
  EXPECT_TRUE(saw_cancel) << "the token never reached the running tile";
  EXPECT_EQ(done->status.code(), absl::StatusCode::kCancelled);
  EXPECT_TRUE(done->rgba.empty());
}

TEST(RenderPool, CancelOfAQueuedTileReportsItWithoutRenderingIt) {
  Notification started, release;
  std::atomic<int> renders{0};
  Outcomes outcomes;
  RenderPool pool(
      1, [&](RenderOutcome o) { outcomes.Add(std::move(o)); },
      [&](const RenderRequest& r, const CancelToken&, std::span<float>, RenderStats*) {
        ++renders;
        if (r.ticket == 1) {
          started.Notify();
          release.WaitForNotificationWithTimeout(kWait);
        }
        return absl::OkStatus();
      });
  pool.Submit(Request(1));
  ASSERT_TRUE(started.WaitForNotificationWithTimeout(kWait));
  pool.Submit(Request(2));  // Queued behind 1 on the only thread.
  pool.Cancel(2);
  release.Notify();
  std::optional<RenderOutcome> first = outcomes.Await(1), second = outcomes.Await(2);
  ASSERT_TRUE(first.has_value() && second.has_value());
  EXPECT_TRUE(first->status.ok());
  EXPECT_EQ(second->status.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(renders, 1);
}

}  // namespace
}  // namespace tilecast::worker
