#include "server/band_assembler.h"

#include <algorithm>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace tilecast::server {

BandAssembler::BandAssembler(int width, int height, int tile_size, TilePrecision precision,
                             BandSink sink)
    : width_(width),
      height_(height),
      tile_size_(std::max(tile_size, 1)),
      precision_(precision),
      sink_(std::move(sink)),
      band_(size_t(width) * size_t(std::min(tile_size_, height)) * 4, 0.0f) {}

int64_t BandAssembler::BandBytes(int width, int height, int tile_size) {
  return int64_t(width) * std::min(std::max(tile_size, 1), height) * 4 * int64_t(sizeof(float));
}

absl::Status BandAssembler::Add(const TileRect& rect, std::string_view pixels) {
  // Bands before this tile's are complete once a tile of a later band arrives.
  while (band_y_ < height_ && rect.y0 >= band_y_ + tile_size_) {
    if (absl::Status flushed = FlushBand(); !flushed.ok()) return flushed;
  }
  const int band_rows = std::min(tile_size_, height_ - band_y_);
  if (rect.empty() || rect.x0 < 0 || rect.x1 > width_ || rect.y0 < band_y_ ||
      rect.y1 > band_y_ + band_rows) {
    return absl::DataLossError(
        absl::StrCat("tile [", rect.x0, ",", rect.x1, ") x [", rect.y0, ",", rect.y1,
                     ") is out of row order or outside the band at y ", band_y_));
  }
  tile_.resize(size_t(rect.pixel_count()) * 4);
  if (absl::Status decoded = DecodeTilePixels(pixels, precision_, tile_); !decoded.ok()) {
    return absl::DataLossError(absl::StrCat("tile [", rect.x0, ",", rect.x1, ") x [", rect.y0, ",",
                                            rect.y1, "): ", decoded.message()));
  }
  const size_t row_floats = size_t(rect.width()) * 4;
  for (int y = rect.y0; y < rect.y1; ++y) {
    std::memcpy(&band_[(size_t(y - band_y_) * size_t(width_) + size_t(rect.x0)) * 4],
                &tile_[size_t(y - rect.y0) * row_floats], row_floats * sizeof(float));
  }
  band_pixels_ += rect.pixel_count();
  if (band_pixels_ > int64_t(width_) * band_rows) {
    return absl::DataLossError(absl::StrCat("band at y ", band_y_, ": tiles overlap"));
  }
  return absl::OkStatus();
}

absl::Status BandAssembler::FlushBand() {
  const int rows = std::min(tile_size_, height_ - band_y_);
  if (band_pixels_ != int64_t(width_) * rows) {
    return absl::DataLossError(absl::StrCat("band at y ", band_y_, ": ", band_pixels_, " of ",
                                            int64_t(width_) * rows, " pixels stored"));
  }
  if (absl::Status sent =
          sink_(band_y_, rows, std::span<const float>(band_.data(), size_t(width_) * rows * 4));
      !sent.ok()) {
    return sent;
  }
  band_y_ += rows;
  band_pixels_ = 0;
  return absl::OkStatus();
}

absl::Status BandAssembler::Finish() {
  while (band_y_ < height_) {
    if (absl::Status flushed = FlushBand(); !flushed.ok()) return flushed;
  }
  return absl::OkStatus();
}

}  // namespace tilecast::server
