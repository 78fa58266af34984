#include "server/tile_plan.h"

#include <gtest/gtest.h>

#include <set>
#include <tuple>

#include "server/tile_scheduler.h"

namespace tilecast::server {
namespace {

// A sealed grid where every pixel costs `per_pixel` seconds, plus `hot_seconds` spread over
// `hot`.
TileCostGrid Costs(int width, int height, double per_pixel, const TileRect& hot = {},
                   double hot_seconds = 0.0) {
  TileCostGrid grid(width, height);
  grid.Record({0, 0, width, height}, per_pixel * width * height);
  if (!hot.empty()) grid.Record(hot, hot_seconds);
  grid.Seal();
  return grid;
}

// Every pixel in exactly one tile, and every tile inside one band of `tile_size` rows (what
// BandAssembler needs to assemble the image).
void ExpectPartition(const std::vector<TileRect>& tiles, int width, int height, int tile_size) {
  std::vector<int> covered(size_t(width) * height, 0);
  for (const TileRect& t : tiles) {
    ASSERT_FALSE(t.empty());
    ASSERT_GE(t.x0, 0);
    ASSERT_GE(t.y0, 0);
    ASSERT_LE(t.x1, width);
    ASSERT_LE(t.y1, height);
    EXPECT_EQ(t.y0 / tile_size, (t.y1 - 1) / tile_size) << "tile crosses a band at y " << t.y0;
    for (int y = t.y0; y < t.y1; ++y) {
      for (int x = t.x0; x < t.x1; ++x) ++covered[size_t(y) * width + x];
    }
  }
  for (size_t i = 0; i < covered.size(); ++i) {
    ASSERT_EQ(covered[i], 1) << "pixel " << i % width << "," << i / width;
  }
}

TEST(TileCostGrid, SpreadsATileOverItsPixelsAndSumsRectangles) {
  TileCostGrid grid(20, 12);          // Cells of 8 px: 3 x 2, the last column and row clipped.
  grid.Record({0, 0, 16, 8}, 2.0);    // Two whole cells, 1 s each.
  grid.Record({4, 8, 12, 12}, 4.0);   // Half in cell (0, 1), half in cell (1, 1).
  grid.Record({16, 0, 20, 12}, 0.0);  // Nothing measured: ignored.
  grid.Seal();
  EXPECT_DOUBLE_EQ(grid.total(), 6.0);
  EXPECT_DOUBLE_EQ(grid.RectCost({0, 0, 20, 12}), 6.0);
  EXPECT_DOUBLE_EQ(grid.RectCost({0, 0, 8, 8}), 1.0);
  EXPECT_DOUBLE_EQ(grid.RectCost({0, 8, 8, 12}), 2.0);
  EXPECT_DOUBLE_EQ(grid.RectCost({8, 0, 20, 12}), 3.0);
  EXPECT_DOUBLE_EQ(grid.RectCost({16, 0, 20, 12}), 0.0);
}

TEST(TileCostGrid, FramesOfMoreThanAMillionCellsAreNotMeasured) {
  EXPECT_TRUE(TileCostGrid::Fits(3840, 2160));
  EXPECT_TRUE(TileCostGrid::Fits(8192, 8192));  // 1,048,576 cells.
  EXPECT_FALSE(TileCostGrid::Fits(8193, 8192));
  EXPECT_FALSE(TileCostGrid::Fits(0, 10));
  EXPECT_EQ(TileCostGrid::RecordingBytes(8193, 8192), 0);
  EXPECT_EQ(TileCostGrid::RecordingBytes(16, 9), 2 * 2 * 4);
}

TEST(TileCostCache, KeepsTheMostRecentlyUsedWithinItsBounds) {
  TileCostCache cache(/*max_entries=*/2);
  cache.Put("a", Costs(8, 8, 1.0));
  cache.Put("b", Costs(8, 8, 2.0));
  ASSERT_NE(cache.Find("a"), nullptr);  // Now "b" is the least recently used.
  cache.Put("c", Costs(8, 8, 3.0));
  EXPECT_EQ(cache.size(), 2);
  EXPECT_EQ(cache.Find("b"), nullptr);
  ASSERT_NE(cache.Find("a"), nullptr);
  EXPECT_DOUBLE_EQ(cache.Find("a")->total(), 64.0);
  // A later job of a scene replaces its entry; one that measured nothing removes it.
  cache.Put("a", Costs(8, 8, 0.5));
  EXPECT_DOUBLE_EQ(cache.Find("a")->total(), 32.0);
  cache.Put("a", TileCostGrid(8, 8));
  EXPECT_EQ(cache.Find("a"), nullptr);
  EXPECT_EQ(cache.size(), 1);

  TileCostCache small(/*max_entries=*/10, /*max_bytes=*/200);  // A 40x40 grid takes 288 bytes.
  small.Put("big", Costs(40, 40, 1.0));
  EXPECT_EQ(small.Find("big"), nullptr);
  EXPECT_EQ(small.bytes(), 0);
}

TEST(TileCostCache, KeysTellScenesAndSizesApart) {
  const std::string k = TileCostCache::Key("abc", "scene.json", 640, 360);
  EXPECT_EQ(k, TileCostCache::Key("abc", "scene.json", 640, 360));
  EXPECT_NE(k, TileCostCache::Key("abd", "scene.json", 640, 360));
  EXPECT_NE(k, TileCostCache::Key("abc", "other.json", 640, 360));
  EXPECT_NE(k, TileCostCache::Key("abc", "scene.json", 640, 361));
  EXPECT_NE(TileCostCache::Key("abc", "x", 6, 40), TileCostCache::Key("abc", "x", 64, 0));
}

// Even cost: no tile is over an eighth of a thread's share, so the plan is the grid, costliest
// (the whole tiles) first.
TEST(PlanTilesByCost, EvenCostKeepsTheGrid) {
  const TileCostGrid costs = Costs(640, 360, 1e-6);
  const TilePlan plan = PlanTilesByCost(640, 360, 56, /*threads=*/8, costs);
  EXPECT_EQ(plan.split, 0);
  std::vector<TileRect> grid = OrderTilesCenterOut(640, 360, 56);
  ASSERT_EQ(plan.tiles.size(), grid.size());
  std::set<std::tuple<int, int, int, int>> a, b;
  for (const TileRect& t : plan.tiles) a.insert({t.x0, t.y0, t.x1, t.y1});
  for (const TileRect& t : grid) b.insert({t.x0, t.y0, t.x1, t.y1});
  EXPECT_EQ(a, b);
  for (size_t i = 1; i < plan.tiles.size(); ++i) {
    EXPECT_GE(costs.RectCost(plan.tiles[i - 1]), costs.RectCost(plan.tiles[i]));
  }
  EXPECT_EQ(plan.tiles.front().pixel_count(), 56 * 56);
}

// A glass sphere in one corner: the tiles over it are cut down to 8 px and go first; the rest
// of the frame keeps its tiles.
TEST(PlanTilesByCost, ACostlySpotIsCutDownToEightPixelsAndGoesFirst) {
  const TileRect hot{296, 168, 312, 184};                      // Four 8-px cells.
  const TileCostGrid costs = Costs(640, 360, 1e-6, hot, 2.0);  // 2 s against 0.23 s for the rest.
  const TilePlan plan = PlanTilesByCost(640, 360, 64, /*threads=*/4, costs);
  ExpectPartition(plan.tiles, 640, 360, 64);
  EXPECT_EQ(plan.split, 1);  // The spot lies in one grid tile, [256, 320) x [128, 192).
  // Each of its cells costs 0.5 s, over the limit of 2.23 s / 4 threads / 8.
  int hot_tiles = 0;
  for (size_t i = 0; i < plan.tiles.size(); ++i) {
    const TileRect& t = plan.tiles[i];
    const bool overlaps = t.x0 < hot.x1 && hot.x0 < t.x1 && t.y0 < hot.y1 && hot.y0 < t.y1;
    if (!overlaps) continue;
    ++hot_tiles;
    EXPECT_EQ(t.width(), 8);
    EXPECT_EQ(t.height(), 8);
    EXPECT_LT(i, 4u) << "a tile over the costly spot is dispatched late";
  }
  EXPECT_EQ(hot_tiles, 4);
  // Cutting stops as soon as a part is cheap enough: three quarters of 32 px stay whole, and
  // the hot quarter's four 16-px parts are each cut into four 8-px tiles.
  EXPECT_EQ(plan.tiles.size(), OrderTilesCenterOut(640, 360, 64).size() - 1 + 3 + 16);
}

// Edge tiles narrower than the grid are halved without leaving slivers under 8 px.
TEST(PlanTilesByCost, OddEdgeTilesAreCutWithoutSlivers) {
  for (int width : {100, 101, 87, 90, 17}) {
    const TileCostGrid costs = Costs(width, 50, 1e-6, {0, 0, width, 50}, 100.0);
    const TilePlan plan = PlanTilesByCost(width, 50, 64, /*threads=*/64, costs);
    ExpectPartition(plan.tiles, width, 50, 64);
    for (const TileRect& t : plan.tiles) {
      // Only a side that was never halved may be under 8 px (the image is that narrow).
      if (t.width() < 8) {
        EXPECT_EQ(t.width(), width) << width;
      }
      EXPECT_GE(t.height(), 8) << width;
      EXPECT_LE(t.width(), 15) << width;  // Halved while both halves kept 8 px.
    }
  }
}

// More threads: a smaller share, so more of the frame is cut.
TEST(PlanTilesByCost, MoreThreadsCutMore) {
  TileCostGrid costs(256, 256);
  for (int y = 0; y < 256; y += 8) {
    for (int x = 0; x < 256; x += 8) costs.Record({x, y, x + 8, y + 8}, 1e-3 * (1 + x / 8));
  }
  costs.Seal();
  size_t previous = 0;
  for (int threads : {1, 4, 16, 64, 256}) {
    const TilePlan plan = PlanTilesByCost(256, 256, 64, threads, costs);
    ExpectPartition(plan.tiles, 256, 256, 64);
    EXPECT_GT(plan.tiles.size(), previous) << threads;
    previous = plan.tiles.size();
  }
  EXPECT_EQ(PlanTilesByCost(256, 256, 64, 1, costs).tiles.size(), 16u);
  EXPECT_GT(previous, 256u);
}

}  // namespace
}  // namespace tilecast::server
