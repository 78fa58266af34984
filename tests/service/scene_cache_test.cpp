#include "worker/scene_cache.h"

#include <gtest/gtest.h>

namespace tilecast::worker {
namespace {

SceneCache::Builder Build(int64_t bytes, int* calls) {
  return [bytes, calls]() -> absl::StatusOr<SceneCache::Built> {
    ++*calls;
    SceneDesc desc;
    auto scene = BuildRenderScene(desc);
    if (!scene.ok()) return scene.status();
    return SceneCache::Built{*scene, bytes};
  };
}

TEST(SceneCache, HitsDoNotRebuildAndBudgetEvictsLeastRecentlyUsed) {
  SceneCache cache(/*budget_bytes=*/100);
  int calls = 0;
  bool hit = true;
  ASSERT_TRUE(cache.Get("a", Build(40, &calls), &hit).ok());
  EXPECT_FALSE(hit);
  ASSERT_TRUE(cache.Get("a", Build(40, &calls), &hit).ok());
  EXPECT_TRUE(hit);
  EXPECT_EQ(calls, 1);
  ASSERT_TRUE(cache.Get("b", Build(40, &calls), &hit).ok());
  ASSERT_TRUE(cache.Get("a", Build(40, &calls), &hit).ok());  // a is now the most recent.
  ASSERT_TRUE(cache.Get("c", Build(40, &calls), &hit).ok());  // 120 > 100: b goes.
  EXPECT_EQ(cache.size(), 2);
  EXPECT_EQ(cache.bytes(), 80);
  EXPECT_EQ(cache.evictions(), 1);
  ASSERT_TRUE(cache.Get("a", Build(40, &calls), &hit).ok());
  EXPECT_TRUE(hit);
  ASSERT_TRUE(cache.Get("b", Build(40, &calls), &hit).ok());
  EXPECT_FALSE(hit);
}

TEST(SceneCache, ScenesInUseAreNotEvictedUntilTrim) {
  SceneCache cache(50);
  int calls = 0;
  bool hit = false;
  auto held = cache.Get("a", Build(40, &calls), &hit);
  ASSERT_TRUE(held.ok());
  // b is over budget but held by the caller until the temporary result dies; the next insert
  // evicts it.
  ASSERT_TRUE(cache.Get("b", Build(40, &calls), &hit).ok());
  auto held_c = cache.Get("c", Build(40, &calls), &hit);  // b goes; a and c in use: over budget.
  EXPECT_EQ(cache.size(), 2);
  EXPECT_EQ(cache.evictions(), 1);
  held = absl::InternalError("released");
  cache.Trim();
  EXPECT_EQ(cache.size(), 1);
  EXPECT_EQ(cache.bytes(), 40);
}

TEST(SceneCache, FailuresAreNotCached) {
  SceneCache cache(100);
  bool hit = false;
  int calls = 0;
  auto fail = [&]() -> absl::StatusOr<SceneCache::Built> {
    ++calls;
    return absl::InvalidArgumentError("objects[0].radius: must be > 0");
  };
  EXPECT_EQ(cache.Get("x", fail, &hit).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(cache.Get("x", fail, &hit).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(cache.size(), 0);
}

}  // namespace
}  // namespace tilecast::worker
