// Assembles tile results into one linear float RGBA framebuffer (OSPRay's TileOperation idea).
// Pure logic, no network. Not thread-safe; the coordinator calls it under its lock.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "common/types/image.h"
#include "common/types/tile_codec.h"

namespace tilecast::server {

class FrameAssembler {
 public:
  FrameAssembler(int width, int height);

  // Copies a tile (rect.pixel_count() * 4 floats, row-major RGBA) into place. INVALID_ARGUMENT
  // for a rect outside the image or a wrong size. Pasting the same rect again overwrites it.
  absl::Status Paste(const TileRect& rect, std::span<const float> rgba);
  // Same, from the bytes as they travel on the wire, encoded with `precision` (the one place
  // the coordinator decodes tile pixels).
  absl::Status PasteBytes(const TileRect& rect, std::span<const char> bytes,
                          TilePrecision precision = TilePrecision::kFloat32);

  int64_t pixels_written() const { return pixels_written_; }
  const Image& image() const { return image_; }
  Image TakeImage() { return std::move(image_); }

 private:
  absl::Status CheckRect(const TileRect& rect) const;
  absl::Status PasteRaw(const TileRect& rect, const char* src, size_t bytes);

  Image image_;
  int64_t pixels_written_ = 0;
};

}  // namespace tilecast::server
