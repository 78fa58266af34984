// Assembles a finished job's image from its stored tiles, one band of tile rows at a time
// (OSPRay's TileOperation idea, streamed): the tiles arrive in row order (by y0, then x0) and
// each completed band goes to the sink, so the coordinator holds at most width x tile_size
// pixels of any job, whatever its size. Pure logic, no files or network.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "common/types/image.h"
#include "common/types/tile_codec.h"

namespace tilecast::server {

class BandAssembler {
 public:
  // Rows [y, y + rows) of linear float RGBA, width * rows * 4 floats, top band first.
  using BandSink = std::function<absl::Status(int y, int rows, std::span<const float> rgba)>;

  // Bands are `tile_size` rows high (the last one clipped), matching the grid of
  // OrderTilesCenterOut.
  BandAssembler(int width, int height, int tile_size, TilePrecision precision, BandSink sink);

  // Bytes a band takes while it is filled: the memory the coordinator's budget reserves.
  static int64_t BandBytes(int width, int height, int tile_size);

  // Adds one tile, its pixels as stored (encoded with `precision`). DATA_LOSS for a tile out of
  // row order, outside its band, of the wrong size, or a pixel written twice.
  absl::Status Add(const TileRect& rect, std::string_view pixels);
  // Sends the last bands; DATA_LOSS naming the first band with pixels missing.
  absl::Status Finish();

 private:
  absl::Status FlushBand();  // Checks the band is full, sends it, starts the next one.

  const int width_, height_, tile_size_;
  const TilePrecision precision_;
  const BandSink sink_;
  int band_y_ = 0;
  int64_t band_pixels_ = 0;  // Written into the current band so far.
  std::vector<float> band_;
  std::vector<float> tile_;  // Decoded pixels of the tile being added.
};

}  // namespace tilecast::server
