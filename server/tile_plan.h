// Tiles cut by what a frame cost before (`--tile-costs`, on by default for `auto` jobs).
//
// A count of tiles cannot see cost: one glass sphere in an 80-px tile can cost 12x the mean
// tile, and at farm scale the costliest tile bounds the job (bench/results/loadtest.md, "Past
// this machine"). Render farms re-render the same scene (look development, a frame again at a
// higher spp, a failed frame), so the coordinator keeps, per scene and image size, the render
// time its workers measured for each region of the last completed job, and cuts the next `auto`
// job's tiles by it: a tile that would cost more than an eighth of one render thread's share of
// the frame is split into quarters on the 8-px grid, down to 8 px, and the costliest tiles go
// first (longest processing time first), so none starts late. Tiles only change where pixels
// are computed, never their values: the image has the same bits either way.
// Pure logic, no network, no clock.
#pragma once

#include <cstdint>
#include <list>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "common/types/image.h"

namespace tilecast::server {

// One frame's render time on a grid of kCell x kCell pixel cells (the edge cells clipped).
// Record() tiles as they complete; Seal() once all are in; then RectCost() reads it.
class TileCostGrid {
 public:
  static constexpr int kCell = 8;
  // Frames of more cells are not measured (8 bytes a cell while sealed: 8 MiB here).
  static constexpr int64_t kMaxCells = int64_t(1) << 20;
  static int64_t CellCount(int width, int height);
  static bool Fits(int width, int height) {
    return width > 0 && height > 0 && CellCount(width, height) <= kMaxCells;
  }
  // Bytes a grid of this frame holds while recording (4 per cell), 0 if it does not fit.
  static int64_t RecordingBytes(int width, int height);

  TileCostGrid(int width, int height);  // Requires Fits(width, height).

  int width() const { return width_; }
  int height() const { return height_; }
  // Spreads `seconds` evenly over the rectangle's pixels (any rectangle, aligned or not).
  void Record(const TileRect& rect, double seconds);
  // Turns the recorded cells into a summed-area table; Record() is no longer allowed.
  void Seal();
  bool sealed() const { return sealed_; }
  double total() const { return total_; }
  // The recorded seconds in the cells the rectangle touches (sealed grids only). Rectangles on
  // the 8-px grid, or ending at the frame's edge, get exactly their own pixels' cost.
  double RectCost(const TileRect& rect) const;
  int64_t bytes() const { return int64_t(cells_.size() * sizeof(float) + sums_.size() * 8); }

 private:
  int width_, height_, columns_, rows_;
  bool sealed_ = false;
  double total_ = 0.0;
  std::vector<float> cells_;  // While recording: row-major, columns_ x rows_.
  std::vector<double> sums_;  // Once sealed: (columns_ + 1) x (rows_ + 1), zero first row/column.
};

// The last completed job's costs per scene, most recent first; bounded in entries and bytes.
class TileCostCache {
 public:
  explicit TileCostCache(int max_entries = 64, int64_t max_bytes = int64_t(64) << 20)
      : max_entries_(max_entries), max_bytes_(max_bytes) {}
  // The scene and frame a cost map describes: the same bundle, scene file and image size. The
  // sample count and depth scale a frame's cost but hardly move where it is spent, and only
  // where matters here, so a preview primes the final render.
  static std::string Key(const std::string& bundle_digest, const std::string& scene_path, int width,
                         int height);
  // Replaces the entry for `key` with a sealed grid (dropped if it recorded nothing).
  void Put(const std::string& key, TileCostGrid grid);
  const TileCostGrid* Find(const std::string& key);  // nullptr if none; marks it recent.
  int size() const { return int(entries_.size()); }
  int64_t bytes() const { return bytes_; }

 private:
  struct Entry {
    std::string key;
    TileCostGrid grid;
  };
  int max_entries_;
  int64_t max_bytes_;
  int64_t bytes_ = 0;
  std::list<Entry> entries_;  // Front: most recently used.
  absl::flat_hash_map<std::string, std::list<Entry>::iterator> by_key_;
};

struct TilePlan {
  std::vector<TileRect> tiles;  // The order to dispatch them in.
  int64_t split = 0;            // Grid tiles that were cut.
};

// The grid of `tile_size` (OrderTilesCenterOut) with every tile whose recorded cost exceeds
// `share_fraction` of one thread's share (costs.total() / threads) cut into quarters, again and
// again while both halves of a side keep at least 8 px; then ordered costliest first (ties keep
// the centre-out order). Requires a sealed grid of the same width and height, tile_size > 0.
// bench/loadtest/analyze.py (cost_aware_tiles) simulates the same policy at farm scale.
TilePlan PlanTilesByCost(int width, int height, int tile_size, int64_t threads,
                         const TileCostGrid& costs, double share_fraction = 0.125);

}  // namespace tilecast::server
