#include "server/tile_plan.h"

#include <algorithm>
#include <cassert>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "server/tile_scheduler.h"

namespace tilecast::server {

namespace {

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

// Where a side of `length` px starting at `start` is halved: on the 8-px grid from its start,
// both parts at least `smallest` px; `start + length` (not halved) when that cannot be.
int HalfPoint(int start, int length, int smallest) {
  if (length < 2 * smallest) return start + length;
  int half = CeilDiv(length / 2, 8) * 8;
  if (length - half < smallest) half = length / 2 / 8 * 8;  // An odd edge tile: round down.
  return start + half;
}

}  // namespace

int64_t TileCostGrid::CellCount(int width, int height) {
  return int64_t(CeilDiv(std::max(width, 0), kCell)) * CeilDiv(std::max(height, 0), kCell);
}

int64_t TileCostGrid::RecordingBytes(int width, int height) {
  return Fits(width, height) ? CellCount(width, height) * int64_t(sizeof(float)) : 0;
}

TileCostGrid::TileCostGrid(int width, int height)
    : width_(width),
      height_(height),
      columns_(CeilDiv(width, kCell)),
      rows_(CeilDiv(height, kCell)),
      cells_(size_t(columns_) * size_t(rows_), 0.0f) {
  assert(Fits(width, height));
}

void TileCostGrid::Record(const TileRect& rect, double seconds) {
  assert(!sealed_);
  const int x0 = std::max(rect.x0, 0), y0 = std::max(rect.y0, 0);
  const int x1 = std::min(rect.x1, width_), y1 = std::min(rect.y1, height_);
  if (x1 <= x0 || y1 <= y0 || !(seconds > 0.0)) return;
  const double per_pixel = seconds / (double(x1 - x0) * double(y1 - y0));
  for (int cy = y0 / kCell; cy * kCell < y1; ++cy) {
    const int rows = std::min(y1, (cy + 1) * kCell) - std::max(y0, cy * kCell);
    for (int cx = x0 / kCell; cx * kCell < x1; ++cx) {
      const int columns = std::min(x1, (cx + 1) * kCell) - std::max(x0, cx * kCell);
      cells_[size_t(cy) * size_t(columns_) + size_t(cx)] +=
          float(per_pixel * double(rows) * double(columns));
    }
  }
  total_ += seconds;
}

void TileCostGrid::Seal() {
  if (sealed_) return;
  const size_t stride = size_t(columns_) + 1;
  sums_.assign(stride * (size_t(rows_) + 1), 0.0);
  for (int y = 0; y < rows_; ++y) {
    double row = 0.0;
    for (int x = 0; x < columns_; ++x) {
      row += cells_[size_t(y) * size_t(columns_) + size_t(x)];
      sums_[(size_t(y) + 1) * stride + size_t(x) + 1] =
          sums_[size_t(y) * stride + size_t(x) + 1] + row;
    }
  }
  total_ = sums_.back();
  cells_.clear();
  cells_.shrink_to_fit();
  sealed_ = true;
}

double TileCostGrid::RectCost(const TileRect& rect) const {
  assert(sealed_);
  const int cx0 = std::clamp(rect.x0 / kCell, 0, columns_);
  const int cy0 = std::clamp(rect.y0 / kCell, 0, rows_);
  const int cx1 = std::clamp(CeilDiv(rect.x1, kCell), cx0, columns_);
  const int cy1 = std::clamp(CeilDiv(rect.y1, kCell), cy0, rows_);
  const size_t stride = size_t(columns_) + 1;
  auto at = [&](int x, int y) { return sums_[size_t(y) * stride + size_t(x)]; };
  return at(cx1, cy1) - at(cx0, cy1) - at(cx1, cy0) + at(cx0, cy0);
}

std::string TileCostCache::Key(const std::string& bundle_digest, const std::string& scene_path,
                               int width, int height) {
  // The digest is hex and the size digits, so the path, last, cannot make two keys equal.
  return absl::StrCat(bundle_digest, "|", width, "x", height, "|", scene_path);
}

void TileCostCache::Put(const std::string& key, TileCostGrid grid) {
  if (auto it = by_key_.find(key); it != by_key_.end()) {
    bytes_ -= it->second->grid.bytes();
    entries_.erase(it->second);
    by_key_.erase(it);
  }
  grid.Seal();
  if (!(grid.total() > 0.0) || grid.bytes() > max_bytes_) return;
  bytes_ += grid.bytes();
  entries_.push_front({key, std::move(grid)});
  by_key_[key] = entries_.begin();
  while (int(entries_.size()) > max_entries_ || bytes_ > max_bytes_) {
    bytes_ -= entries_.back().grid.bytes();
    by_key_.erase(entries_.back().key);
    entries_.pop_back();
  }
}

const TileCostGrid* TileCostCache::Find(const std::string& key) {
  auto it = by_key_.find(key);
  if (it == by_key_.end()) return nullptr;
  entries_.splice(entries_.begin(), entries_, it->second);
  return &entries_.front().grid;
}

TilePlan PlanTilesByCost(int width, int height, int tile_size, int64_t threads,
                         const TileCostGrid& costs, double share_fraction) {
  assert(costs.sealed() && costs.width() == width && costs.height() == height);
  constexpr int kSmallest = TileCostGrid::kCell;
  const double limit = share_fraction * costs.total() / double(std::max<int64_t>(threads, 1));
  std::vector<TileRect> grid = OrderTilesCenterOut(width, height, tile_size);
  TilePlan plan;
  plan.tiles.reserve(grid.size());
  // Depth first, in the centre-out order of the grid; a split tile's quarters follow it.
  struct Pending {
    TileRect rect;
    bool from_grid;  // Not a quarter of a split tile.
  };
  std::vector<Pending> stack;
  stack.reserve(grid.size());
  for (auto it = grid.rbegin(); it != grid.rend(); ++it) stack.push_back({*it, true});
  while (!stack.empty()) {
    const Pending top = stack.back();
    stack.pop_back();
    const TileRect& t = top.rect;
    const int xm = HalfPoint(t.x0, t.width(), kSmallest);
    const int ym = HalfPoint(t.y0, t.height(), kSmallest);
    if (costs.RectCost(t) <= limit || (xm == t.x1 && ym == t.y1)) {
      plan.tiles.push_back(t);
      continue;
    }
    if (top.from_grid) ++plan.split;
    // A side that is not halved leaves empty parts, which are dropped.
    for (const TileRect& part : {TileRect{t.x0, t.y0, xm, ym}, TileRect{xm, t.y0, t.x1, ym},
                                 TileRect{t.x0, ym, xm, t.y1}, TileRect{xm, ym, t.x1, t.y1}}) {
      if (!part.empty()) stack.push_back({part, false});
    }
  }
  std::vector<double> cost(plan.tiles.size());
  for (size_t i = 0; i < plan.tiles.size(); ++i) cost[i] = costs.RectCost(plan.tiles[i]);
  std::vector<size_t> order(plan.tiles.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return cost[a] > cost[b]; });
  std::vector<TileRect> ordered;
  ordered.reserve(order.size());
  for (size_t i : order) ordered.push_back(plan.tiles[i]);
  plan.tiles = std::move(ordered);
  return plan;
}

}  // namespace tilecast::server
