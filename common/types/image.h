// Linear float RGBA images and half-open pixel rectangles.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tilecast {

// A half-open pixel rectangle [x0, x1) x [y0, y1). Pixel (0, 0) is the top-left pixel of the
// image; pixel (x, y) covers the continuous square [x, x+1) x [y, y+1), centre at (x+0.5, y+0.5).
struct TileRect {
  int x0 = 0;
  int y0 = 0;
  int x1 = 0;
  int y1 = 0;

  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  int64_t pixel_count() const { return int64_t(width()) * height(); }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  friend bool operator==(const TileRect&, const TileRect&) = default;
};

// Row-major linear float RGBA, 4 floats per pixel, no padding.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> rgba;

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgba(size_t(w) * size_t(h) * 4, 0.0f) {}

  float* pixel(int x, int y) { return &rgba[(size_t(y) * size_t(width) + size_t(x)) * 4]; }
  const float* pixel(int x, int y) const {
    return &rgba[(size_t(y) * size_t(width) + size_t(x)) * 4];
  }
  // Copies a tile buffer (row-major RGBA, rect.width() * rect.height() pixels) into place.
  void PasteTile(const TileRect& rect, const float* tile_rgba);
};

// Splits a width x height image into tiles of at most tile_w x tile_h pixels, in row-major
// order. Edge tiles are clipped to the image.
std::vector<TileRect> SplitIntoTiles(int width, int height, int tile_w, int tile_h);

}  // namespace tilecast
