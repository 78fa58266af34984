#include "server/tile_scheduler.h"

#include <gtest/gtest.h>

#include <deque>
#include <map>
#include <optional>
#include <set>

namespace tilecast::server {
namespace {

const absl::Time kT0 = absl::FromUnixSeconds(1'000'000);

TileScheduler::Options TestOptions() {
  TileScheduler::Options o;
  o.tile_lease = absl::Seconds(10);
  o.heartbeat_timeout = absl::Seconds(3);
  return o;
}

std::vector<TileRect> Tiles(int n) {
  std::vector<TileRect> t;
  for (int i = 0; i < n; ++i) t.push_back({i, 0, i + 1, 1});
  return t;
}

// --default-tile auto: multiples of 8 in [16, 64], never larger for more threads, at least 8
// tiles per thread wherever the image allows it.
TEST(AutoTileSize, StaysInRangeAndShrinksWithMoreThreads) {
  for (auto [w, h] : {std::pair{1, 1}, {7, 3}, {640, 360}, {1920, 1080}, {16384, 16384}}) {
    int previous = 1 << 30;
    for (int64_t threads : {0, 1, 2, 8, 64, 1000, 100000}) {
      const int size = AutoTileSize(w, h, threads);
      EXPECT_GE(size, kSmallestAutoTile) << w << "x" << h << " " << threads;
      EXPECT_LE(size, kLargestAutoTile) << w << "x" << h << " " << threads;
      EXPECT_EQ(size % 8, 0) << w << "x" << h << " " << threads;
      EXPECT_LE(size, previous) << w << "x" << h << " " << threads;
      previous = size;
      if (size > kSmallestAutoTile) {
        EXPECT_GE(TileCount(w, h, size), 8 * std::max<int64_t>(threads, 1))
            << w << "x" << h << " " << threads;
      }
    }
  }
  // No worker yet counts as one thread.
  EXPECT_EQ(AutoTileSize(1920, 1080, 0), AutoTileSize(1920, 1080, 1));
  // The load tests' frame: sqrt(230400 / 32) = 84.9 would give 80 px on 4 threads; the cap keeps
  // 64. On 8 threads sqrt(230400 / 64) = 60 gives 56 px (12 x 7 = 84 tiles >= 64).
  EXPECT_EQ(AutoTileSize(640, 360, 1), 64);
  EXPECT_EQ(AutoTileSize(640, 360, 4), 64);
  EXPECT_EQ(AutoTileSize(640, 360, 8), 56);
  EXPECT_EQ(AutoTileSize(3840, 2160, 1000), 32);
  EXPECT_EQ(AutoTileSize(16384, 16384, 4), 64);
  EXPECT_EQ(AutoTileSize(96, 64, 2), 16);
  // 32,768 pixels on one thread: sqrt(32768 / 8) = 64 exactly; one pixel less gives 56.
  EXPECT_EQ(AutoTileSize(256, 128, 0), 64);
  EXPECT_EQ(AutoTileSize(32767, 1, 0), 56);
}

TEST(OrderTilesCenterOut, CoversEveryPixelOnceCentreFirst) {
  for (int tile : {1, 7, 16, 64, 1000}) {
    auto tiles = OrderTilesCenterOut(64, 48, tile);
    std::vector<int> hits(64 * 48, 0);
    for (const TileRect& t : tiles) {
      EXPECT_LE(t.width(), tile);
      for (int y = t.y0; y < t.y1; ++y)
        for (int x = t.x0; x < t.x1; ++x) ++hits[y * 64 + x];
    }
    for (int h : hits) ASSERT_EQ(h, 1) << "tile " << tile;
    const TileRect& first = tiles.front();
    EXPECT_TRUE(first.x0 <= 32 && 32 <= first.x1 && first.y0 <= 24 && 24 <= first.y1)
        << "tile " << tile;
  }
  EXPECT_EQ(OrderTilesCenterOut(64, 48, 1000).size(), 1u);
  EXPECT_TRUE(OrderTilesCenterOut(0, 48, 8).empty());
}

TEST(TileScheduler, FillsInitialWindowAndPullsMore) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(10));
  s.AddWorker(7, /*threads=*/2, /*max_in_flight=*/8, kT0);
  auto a = s.Assign(7, kT0);
  ASSERT_EQ(a.size(), 4u);  // 2 * threads.
  EXPECT_TRUE(s.Started(1));
  EXPECT_TRUE(s.Assign(7, kT0).empty());  // Window full.
  EXPECT_EQ(s.Complete(7, a[0].ref, kT0).outcome, TileScheduler::CompleteResult::kAccepted);
  EXPECT_EQ(s.Assign(7, kT0).size(), 1u);
  EXPECT_EQ(s.TilesDone(1), 1);
  EXPECT_EQ(s.TilesInFlight(1), 4);
}

TEST(TileScheduler, FasterWorkerGetsMoreTiles) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(400));
  s.AddWorker(1, 1, 64, kT0);
  s.AddWorker(2, 1, 64, kT0);
  std::map<WorkerNumber, std::vector<TileScheduler::Assignment>> held;
  std::map<WorkerNumber, int> done;
  absl::Time now = kT0;
  for (int step = 0; step < 400 && s.TilesDone(1) < 400; ++step) {
    now += absl::Milliseconds(10);
    for (WorkerNumber w : {1, 2}) {
      for (auto& a : s.Assign(w, now)) held[w].push_back(a);
      // Worker 1 finishes 3 tiles per step, worker 2 one.
      for (int k = 0; k < (w == 1 ? 3 : 1) && !held[w].empty(); ++k) {
        s.Complete(w, held[w].front().ref, now);
        held[w].erase(held[w].begin());
        ++done[w];
      }
    }
  }
  EXPECT_EQ(s.TilesDone(1), 400);
  EXPECT_GT(done[1], 2 * done[2]);
  EXPECT_GT(s.Window(1), s.Window(2));
}

TEST(TileScheduler, HigherPriorityFirstEqualPrioritiesShare) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(20));
  s.AddJob(2, 5, Tiles(3));
  s.AddJob(3, 0, Tiles(20));
  EXPECT_EQ(s.QueuedJobs(), (std::vector<JobNumber>{2, 1, 3}));
  s.AddWorker(1, 5, 10, kT0);
  auto a = s.Assign(1, kT0);
  ASSERT_EQ(a.size(), 10u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(a[i].ref.job, 2u);
  int job1 = 0, job3 = 0;
  for (size_t i = 3; i < a.size(); ++i) (a[i].ref.job == 1 ? job1 : job3)++;
  EXPECT_EQ(job1, 4);  // Fair share: alternates, oldest job first on ties.
  EXPECT_EQ(job3, 3);
  EXPECT_TRUE(s.QueuedJobs().empty());
}

TEST(TileScheduler, LostWorkerTilesGoToOthers) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(6));
  s.AddWorker(1, 1, 4, kT0);
  auto a1 = s.Assign(1, kT0);
  ASSERT_EQ(a1.size(), 2u);
  // Worker 2 joins mid-job and gets work at once.
  s.AddWorker(2, 1, 4, kT0 + absl::Seconds(1));
  auto a2 = s.Assign(2, kT0 + absl::Seconds(1));
  EXPECT_EQ(a2.size(), 2u);
  // Worker 1 goes silent; worker 2 keeps heartbeating.
  s.Touch(2, kT0 + absl::Seconds(3));
  auto e = s.Expire(kT0 + absl::Seconds(2));
  EXPECT_TRUE(e.lost_workers.empty());
  e = s.Expire(kT0 + absl::Milliseconds(3500));
  EXPECT_EQ(e.lost_workers, (std::vector<WorkerNumber>{1}));
  EXPECT_EQ(e.requeued, 2);
  EXPECT_FALSE(s.HasWorker(1));
  // Worker 2 finishes its tiles and picks up the rest, including worker 1's (requeued first).
  std::set<int> tiles;
  for (auto& a : a2) s.Complete(2, a.ref, kT0 + absl::Seconds(4)), tiles.insert(a.ref.tile);
  auto next = s.Assign(2, kT0 + absl::Seconds(4));
  ASSERT_GE(next.size(), 2u);
  EXPECT_EQ(next[0].ref.tile, a1[0].ref.tile);
  EXPECT_EQ(next[1].ref.tile, a1[1].ref.tile);
  absl::Time now = kT0 + absl::Seconds(4);
  for (int round = 0; round < 10 && s.TilesDone(1) < 6; ++round) {
    for (auto& a : next) s.Complete(2, a.ref, now), tiles.insert(a.ref.tile);
    next = s.Assign(2, now);
  }
  EXPECT_EQ(s.TilesDone(1), 6);
  EXPECT_EQ(tiles.size(), 6u);
}

TEST(TileScheduler, RemoveWorkerRequeuesImmediately) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(2));
  s.AddWorker(1, 1, 2, kT0);
  ASSERT_EQ(s.Assign(1, kT0).size(), 2u);
  EXPECT_EQ(s.RemoveWorker(1), 2);
  EXPECT_TRUE(s.AnyQueuedTiles());
  s.AddWorker(2, 1, 2, kT0);
  EXPECT_EQ(s.Assign(2, kT0).size(), 2u);
}

TEST(TileScheduler, ExpiredLeaseIsReassignedAndTheLateResultIsRefused) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(1));
  s.AddWorker(1, 1, 1, kT0);
  s.AddWorker(2, 1, 1, kT0);
  auto a = s.Assign(1, kT0);
  ASSERT_EQ(a.size(), 1u);
  EXPECT_EQ(a[0].deadline, kT0 + absl::Seconds(10));
  for (int i = 1; i <= 11; ++i) {
    s.Touch(1, kT0 + absl::Seconds(i));
    s.Touch(2, kT0 + absl::Seconds(i));
  }
  auto e = s.Expire(kT0 + absl::Seconds(11));
  ASSERT_EQ(e.expired_leases.size(), 1u);
  EXPECT_EQ(e.expired_leases[0].first, 1u);
  EXPECT_EQ(e.requeued, 1);
  auto b = s.Assign(2, kT0 + absl::Seconds(11));
  ASSERT_EQ(b.size(), 1u);
  EXPECT_FALSE(b[0].duplicate);
  // The slow worker's result after its lease ended (it was told to drop the tile) is refused:
  // only the current holder's counts.
  EXPECT_EQ(s.CheckResult(1, a[0].ref, a[0].rect), TileScheduler::ResultCheck::kNotHeld);
  EXPECT_EQ(s.Complete(1, a[0].ref, kT0 + absl::Seconds(12)).outcome,
            TileScheduler::CompleteResult::kNotHeld);
  EXPECT_EQ(s.TilesDone(1), 0);
  EXPECT_EQ(s.InFlight(2), 1);
  auto r = s.Complete(2, b[0].ref, kT0 + absl::Seconds(12));
  EXPECT_EQ(r.outcome, TileScheduler::CompleteResult::kAccepted);
  EXPECT_TRUE(r.job_done);
  EXPECT_TRUE(r.other_holders.empty());
}

TEST(TileScheduler, ResultsCountOnlyFromTheLeaseHolderForTheAssignedRect) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(4));
  s.AddWorker(1, 1, 2, kT0);  // Window of 2: holds tiles a[0] and a[1].
  s.AddWorker(2, 1, 1, kT0);
  s.SetDraining(2);  // Registered, but never assigned anything.
  auto a = s.Assign(1, kT0);
  ASSERT_EQ(a.size(), 2u);
  const TileRef held = a[0].ref;
  const TileRef unassigned{1, 3};
  ASSERT_NE(a[1].ref.tile, 3);
  EXPECT_EQ(s.CheckResult(2, held, a[0].rect), TileScheduler::ResultCheck::kNotHeld);
  EXPECT_EQ(s.CheckResult(1, unassigned, TileRect{3, 0, 4, 1}),
            TileScheduler::ResultCheck::kNotHeld);
  EXPECT_EQ(s.CheckResult(1, held, TileRect{0, 0, 2, 1}), TileScheduler::ResultCheck::kWrongRect);
  EXPECT_EQ(s.CheckResult(1, held, a[0].rect), TileScheduler::ResultCheck::kHeld);
  EXPECT_EQ(s.CheckResult(9, held, a[0].rect), TileScheduler::ResultCheck::kNotHeld);
  EXPECT_EQ(s.CheckResult(1, TileRef{1, 4}, a[0].rect), TileScheduler::ResultCheck::kUnknownJob);
  EXPECT_EQ(s.CheckResult(1, TileRef{2, 0}, a[0].rect), TileScheduler::ResultCheck::kUnknownJob);
  // Complete itself refuses a non-holder too, and nothing changes.
  EXPECT_EQ(s.Complete(2, held, kT0).outcome, TileScheduler::CompleteResult::kNotHeld);
  EXPECT_EQ(s.Complete(2, unassigned, kT0).outcome, TileScheduler::CompleteResult::kNotHeld);
  EXPECT_EQ(s.TilesDone(1), 0);
  EXPECT_EQ(s.InFlight(1), 2);
  EXPECT_EQ(s.Complete(1, held, kT0).outcome, TileScheduler::CompleteResult::kAccepted);
  EXPECT_EQ(s.CheckResult(2, held, a[0].rect), TileScheduler::ResultCheck::kDone);
}

TEST(TileScheduler, NoResultCountsForAJobNoTileOfWhichWasAssigned) {
  TileScheduler s(TestOptions());
  s.AddWorker(1, 1, 4, kT0);
  s.SetDraining(1);
  s.AddJob(1, 0, Tiles(3));
  EXPECT_TRUE(s.Assign(1, kT0).empty());
  for (int32_t tile = 0; tile < 3; ++tile) {
    const TileRect rect{tile, 0, tile + 1, 1};
    EXPECT_EQ(s.CheckResult(1, TileRef{1, tile}, rect), TileScheduler::ResultCheck::kNotHeld);
    EXPECT_EQ(s.Complete(1, TileRef{1, tile}, kT0).outcome,
              TileScheduler::CompleteResult::kNotHeld);
  }
  EXPECT_EQ(s.TilesDone(1), 0);
  EXPECT_FALSE(s.Started(1));
  EXPECT_EQ(s.QueuedJobs(), (std::vector<JobNumber>{1}));
}

TEST(TileScheduler, BadTilesAreRetriedThenTheWorkerIsBlocklistedForThatJobOnly) {
  auto o = TestOptions();
  o.bad_tile_limit = 3;
  TileScheduler s(o);
  s.AddJob(1, 0, Tiles(6));
  s.AddWorker(1, 1, 2, kT0);  // Window 2.
  auto a = s.Assign(1, kT0);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_FALSE(s.BadTile(1, a[0].ref));
  EXPECT_FALSE(s.BadTile(1, a[0].ref)) << "no longer held: not counted twice";
  EXPECT_FALSE(s.BadTile(2, a[1].ref)) << "worker 2 never held it";
  EXPECT_EQ(s.InFlight(1), 1);
  // The failed attempt's tile is first in the queue again.
  auto b = s.Assign(1, kT0);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].ref, a[0].ref);
  EXPECT_FALSE(s.BadTile(1, b[0].ref));
  EXPECT_TRUE(s.HasEligibleWorker(1));
  EXPECT_TRUE(s.BadTile(1, a[1].ref)) << "the third bad tile in the job";
  EXPECT_TRUE(s.Blocklisted(1, 1));
  EXPECT_EQ(s.InFlight(1), 0);
  EXPECT_FALSE(s.HasEligibleWorker(1));
  EXPECT_TRUE(s.Assign(1, kT0).empty()) << "no more tiles of job 1 for worker 1";
  // Other jobs still go to it; another worker takes job 1, including the failed tiles.
  s.AddJob(2, 0, Tiles(1));
  auto c = s.Assign(1, kT0);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].ref.job, 2u);
  EXPECT_EQ(s.Complete(1, c[0].ref, kT0).outcome, TileScheduler::CompleteResult::kAccepted);
  s.AddWorker(2, 1, 8, kT0);
  EXPECT_TRUE(s.HasEligibleWorker(1));
  std::set<int32_t> tiles;
  for (int round = 0; round < 10 && s.TilesDone(1) < 6; ++round) {
    for (auto& d : s.Assign(2, kT0)) {
      EXPECT_EQ(d.ref.job, 1u);
      tiles.insert(d.ref.tile);
      EXPECT_EQ(s.Complete(2, d.ref, kT0).outcome, TileScheduler::CompleteResult::kAccepted);
    }
  }
  EXPECT_EQ(s.TilesDone(1), 6);
  EXPECT_EQ(tiles.size(), 6u);
}

TEST(TileScheduler, BlocklistRequeuesHeldTilesAndExcludesDuplicates) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(2));
  s.AddWorker(1, 1, 2, kT0);
  ASSERT_EQ(s.Assign(1, kT0).size(), 2u);
  s.Blocklist(1, 1);
  EXPECT_EQ(s.InFlight(1), 0);
  EXPECT_TRUE(s.AnyQueuedTiles());
  EXPECT_TRUE(s.Assign(1, kT0).empty());
  s.AddWorker(2, 1, 1, kT0);  // Window of 1 for a 1-thread worker with max_in_flight 1.
  auto b = s.Assign(2, kT0);
  ASSERT_EQ(b.size(), 1u);
  // Worker 1 is idle and the other tile is queued, not out: still nothing for it, and no
  // speculative copy of worker 2's tile either.
  EXPECT_TRUE(s.Assign(1, kT0).empty());
  EXPECT_EQ(s.duplicates_dispatched(), 0);
}

TEST(TileScheduler, IdleWorkerTakesDuplicateFirstResultWins) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(3));
  s.AddWorker(1, 2, 4, kT0);
  auto a = s.Assign(1, kT0);
  ASSERT_EQ(a.size(), 3u);  // Queue now empty.
  s.AddWorker(2, 1, 4, kT0 + absl::Seconds(1));
  auto d = s.Assign(2, kT0 + absl::Seconds(1));
  ASSERT_EQ(d.size(), 1u);  // One per thread of the idle worker.
  EXPECT_TRUE(d[0].duplicate);
  EXPECT_EQ(d[0].ref.tile, a.back().ref.tile);  // Newest assignment first.
  EXPECT_EQ(s.duplicates_dispatched(), 1);
  EXPECT_TRUE(s.Assign(2, kT0 + absl::Seconds(1)).empty());  // Not idle any more.
  auto first = s.Complete(2, d[0].ref, kT0 + absl::Seconds(2));
  EXPECT_EQ(first.outcome, TileScheduler::CompleteResult::kAccepted);
  EXPECT_EQ(first.other_holders, (std::vector<WorkerNumber>{1}));
  auto second = s.Complete(1, d[0].ref, kT0 + absl::Seconds(2));
  EXPECT_EQ(second.outcome, TileScheduler::CompleteResult::kDuplicate);
  EXPECT_EQ(s.TilesDone(1), 1);
  EXPECT_EQ(s.InFlight(1), 2);
}

TEST(TileScheduler, NoDuplicatesWhenDisabledOrBusy) {
  auto o = TestOptions();
  o.max_copies = 1;
  TileScheduler s(o);
  s.AddJob(1, 0, Tiles(1));
  s.AddWorker(1, 1, 4, kT0);
  s.AddWorker(2, 1, 4, kT0);
  EXPECT_EQ(s.Assign(1, kT0).size(), 1u);
  EXPECT_TRUE(s.Assign(2, kT0).empty());
}

TEST(TileScheduler, RemoveJobReturnsHoldersAndStopsDispatch) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(10));
  s.AddWorker(1, 1, 2, kT0);
  s.AddWorker(2, 1, 2, kT0);
  s.Assign(1, kT0);
  s.Assign(2, kT0);
  EXPECT_EQ(s.RemoveJob(1), (std::vector<WorkerNumber>{1, 2}));
  EXPECT_EQ(s.InFlight(1), 0);
  EXPECT_TRUE(s.Assign(1, kT0).empty());
  EXPECT_EQ(s.Complete(1, TileRef{1, 0}, kT0).outcome, TileScheduler::CompleteResult::kUnknownJob);
}

TEST(TileScheduler, ReturnedTilesAndDrainingWorkers) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(2));
  s.AddWorker(1, 1, 2, kT0);
  auto a = s.Assign(1, kT0);
  ASSERT_EQ(a.size(), 2u);
  s.SetDraining(1);
  EXPECT_TRUE(s.Return(1, a[1].ref));
  // A tile the worker no longer holds is not returned twice (the coordinator counts returns).
  EXPECT_FALSE(s.Return(1, a[1].ref));
  EXPECT_FALSE(s.Return(2, a[0].ref));  // Never held by worker 2.
  EXPECT_TRUE(s.Assign(1, kT0).empty());
  s.AddWorker(2, 1, 2, kT0);
  auto b = s.Assign(2, kT0);
  ASSERT_FALSE(b.empty());
  EXPECT_EQ(b[0].ref.tile, a[1].ref.tile);
  // Back in the queue, not a speculative copy of a tile someone still holds.
  EXPECT_FALSE(b[0].duplicate);
}

// What the queue-depth metric (tilecast_queue_tiles) reads: tiles neither done nor out, per
// priority, through assignment, completion, a lost worker, duplicates and removed jobs.
TEST(TileScheduler, QueuedTilesByPriorityCountsOnlyTilesWaitingForAWorker) {
  using Queued = std::map<int, int64_t>;
  TileScheduler s(TestOptions());
  s.AddJob(1, 5, Tiles(4));
  const std::vector<int32_t> stored{0};  // Recovered from the store: never dispatched.
  s.AddJob(2, 0, Tiles(3), stored);
  s.AddJob(3, 5, Tiles(2));
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 2}, {5, 6}}));
  s.AddWorker(1, /*threads=*/1, /*max_in_flight=*/2, kT0);
  const auto a = s.Assign(1, kT0);  // One tile of each priority-5 job.
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 2}, {5, 4}}));
  EXPECT_EQ(s.Complete(1, a[0].ref, kT0).outcome, TileScheduler::CompleteResult::kAccepted);
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 2}, {5, 4}}));
  EXPECT_EQ(s.RemoveWorker(1), 1);  // Its other tile waits again.
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 2}, {5, 5}}));
  s.RemoveJob(3);
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 2}, {5, 3}}));
  s.AddWorker(2, /*threads=*/4, /*max_in_flight=*/8, kT0);
  const auto b = s.Assign(2, kT0);
  ASSERT_EQ(b.size(), 5u);
  // Everything is out: the priorities stay listed, at 0, while their jobs are here.
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 0}, {5, 0}}));
  s.AddWorker(3, 1, 4, kT0);
  ASSERT_EQ(s.Assign(3, kT0).size(), 1u);  // A duplicate: nothing more is waiting.
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 0}, {5, 0}}));
  for (const auto& assignment : b) s.Complete(2, assignment.ref, kT0);
  EXPECT_EQ(s.QueuedTilesByPriority(), (Queued{{0, 0}, {5, 0}}));
  s.RemoveJob(1);
  s.RemoveJob(2);
  EXPECT_TRUE(s.QueuedTilesByPriority().empty());
}

// The tile latency metric starts at the accepted holder's own assignment.
TEST(TileScheduler, AcceptedResultCarriesItsAssignmentTime) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(1));
  s.AddWorker(1, 1, 1, kT0);
  const auto a = s.Assign(1, kT0 + absl::Seconds(1));
  ASSERT_EQ(a.size(), 1u);
  s.AddWorker(2, 1, 1, kT0);
  ASSERT_EQ(s.Assign(2, kT0 + absl::Seconds(3)).size(), 1u);  // Its duplicate.
  const auto accepted = s.Complete(2, a[0].ref, kT0 + absl::Seconds(4));
  ASSERT_EQ(accepted.outcome, TileScheduler::CompleteResult::kAccepted);
  EXPECT_EQ(accepted.assigned, kT0 + absl::Seconds(3));
  EXPECT_EQ(s.Complete(1, a[0].ref, kT0 + absl::Seconds(5)).assigned, absl::InfinitePast());
}

TEST(TileScheduler, WindowGrowsForTrivialTiles) {
  TileScheduler s(TestOptions());
  s.AddJob(1, 0, Tiles(100000));
  s.AddWorker(1, 2, 256, kT0);
  EXPECT_EQ(s.Window(1), 4);
  absl::Time now = kT0;
  for (int round = 0; round < 200; ++round) {
    now += absl::Milliseconds(5);
    for (auto& a : s.Assign(1, now)) s.Complete(1, a.ref, now);
  }
  EXPECT_EQ(s.Window(1), 256);
}

// One render thread 10 ms away from the coordinator (each way), rendering a tile in 1 ms, in
// steps of 1 ms: what the worker's window lets it finish in `duration` from a fresh start.
int TilesFinishedByAFarWorker(bool report_times, absl::Duration duration) {
  TileScheduler::Options options = TestOptions();
  options.window_target = absl::Milliseconds(50);
  TileScheduler s(options);
  s.AddJob(1, 0, Tiles(100000));
  s.AddWorker(1, 1, 512, kT0);
  const absl::Duration one_way = absl::Milliseconds(10), render = absl::Milliseconds(1);
  struct InTransit {
    absl::Time at;
    TileRef ref;
    absl::Duration held;
  };
  std::deque<InTransit> to_worker, to_coordinator;
  std::deque<std::pair<TileRef, absl::Time>> queue;  // Arrived, with the arrival time.
  std::optional<std::pair<TileRef, absl::Time>> rendering;
  absl::Time render_end;
  int finished = 0;
  for (absl::Time now = kT0; now < kT0 + duration; now += absl::Milliseconds(1)) {
    for (const auto& a : s.Assign(1, now)) to_worker.push_back({now + one_way, a.ref, {}});
    while (!to_worker.empty() && to_worker.front().at <= now) {
      queue.emplace_back(to_worker.front().ref, now);
      to_worker.pop_front();
    }
    if (rendering && now >= render_end) {
      to_coordinator.push_back({now + one_way, rendering->first, now - rendering->second});
      rendering.reset();
    }
    if (!rendering && !queue.empty()) {
      rendering = queue.front();
      queue.pop_front();
      render_end = now + render;
    }
    while (!to_coordinator.empty() && to_coordinator.front().at <= now) {
      const InTransit& r = to_coordinator.front();
      const auto result =
          report_times ? s.Complete(1, r.ref, now, render, r.held) : s.Complete(1, r.ref, now);
      if (result.outcome == TileScheduler::CompleteResult::kAccepted) ++finished;
      to_coordinator.pop_front();
    }
  }
  return finished;
}

// The completion rate alone under-sizes a far worker's window at the start of a job (a window
// of 2 lets 2 tiles through per 20 ms round trip, and that rate keeps the window small for
// several 100 ms periods); with the worker's render and held times the window covers the round
// trip after the first result.
TEST(TileScheduler, WindowCoversTheRoundTripOfAFarWorker) {
  const int with_times = TilesFinishedByAFarWorker(true, absl::Milliseconds(300));
  const int rate_only = TilesFinishedByAFarWorker(false, absl::Milliseconds(300));
  // 300 ms at 1 ms per tile, less the first round trip and the ramp: >= 240.
  EXPECT_GE(with_times, 240);
  EXPECT_GT(with_times, 2 * rate_only) << "rate only: " << rate_only;
}

}  // namespace
}  // namespace tilecast::server
