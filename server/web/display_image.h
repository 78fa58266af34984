// The dashboard's picture of a job: its image at display resolution, built tile by tile as
// results land. Each display pixel shows the one image pixel at its centre (nearest sample, not
// an average), so a tile maps to its own block of display pixels with no state shared across
// tiles: tiles can arrive in any order, twice, or after a replay, and the picture is the same.
// Pixels stay linear (binary16 RGBA); the page tone-maps them (docs/dashboard.md).
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/types/image.h"

namespace tilecast::server::web {

struct DisplaySize {
  int width = 0;
  int height = 0;
  int64_t pixel_count() const { return int64_t(width) * height; }
};

// The image scaled to fit `max_side` on its longer side (never enlarged), at least 1x1.
DisplaySize DisplaySizeFor(int width, int height, int max_side);

// The image pixel that display pixel `u` shows along one axis: floor((u + 0.5) * size / display).
int SourceIndex(int u, int size, int display);

// The display pixels whose source pixel lies in the image rectangle: [u0, u1) x [v0, v1), in
// TileRect's fields. Empty when the tile is smaller than a display pixel and holds no centre.
TileRect DisplayRectFor(const TileRect& image_rect, int width, int height, DisplaySize display);

// The display block of one tile: `pixels` is the tile's rect.width() * rect.height() * 4
// channels, little-endian float32 or (with `float16`) binary16. Returns the display rect's
// pixels as binary16 RGBA, row-major; INVALID_ARGUMENT naming `rgba` on a size mismatch.
absl::StatusOr<std::vector<uint16_t>> DecimateTile(const TileRect& rect, std::string_view pixels,
                                                   bool float16, int width, int height,
                                                   DisplaySize display, TileRect* display_rect);

// The same for a whole decoded image (linear float RGBA), as one block.
std::vector<uint16_t> DecimateImage(const Image& image, DisplaySize display);

// IEEE binary16, rounded to nearest even (as OpenEXR's half and numpy's float16 round).
uint16_t FloatToHalf(float value);
float HalfToFloat(uint16_t half);

}  // namespace tilecast::server::web
