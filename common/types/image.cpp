#include "common/types/image.h"

#include <algorithm>
#include <cstring>

namespace tilecast {

void Image::PasteTile(const TileRect& rect, const float* tile_rgba) {
  const size_t row_floats = size_t(rect.width()) * 4;
  for (int y = rect.y0; y < rect.y1; ++y) {
    std::memcpy(pixel(rect.x0, y), tile_rgba + size_t(y - rect.y0) * row_floats,
                row_floats * sizeof(float));
  }
}

std::vector<TileRect> SplitIntoTiles(int width, int height, int tile_w, int tile_h) {
  std::vector<TileRect> tiles;
  if (width <= 0 || height <= 0 || tile_w <= 0 || tile_h <= 0) return tiles;
  for (int y = 0; y < height; y += tile_h) {
    for (int x = 0; x < width; x += tile_w) {
      tiles.push_back({x, y, std::min(x + tile_w, width), std::min(y + tile_h, height)});
    }
  }
  return tiles;
}

}  // namespace tilecast
