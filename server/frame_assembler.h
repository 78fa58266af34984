// Assembles tile results into one linear float RGBA framebuffer (OSPRay's TileOperation idea).
// Pure logic, no network. Thread-safe: tiles of one job arrive on several workers' streams at once
// and are pasted on those streams' threads, outside the coordinator's lock. Decoding happens
// before the assembler's own lock is taken; the lock covers only the row copies.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "common/types/image.h"
#include "common/types/tile_codec.h"
#include "common/sync/sync.h"

namespace tilecast::server {

class FrameAssembler {
 public:
  FrameAssembler(int width, int height);

  // Copies a tile (rect.pixel_count() * 4 floats, row-major RGBA) into place. INVALID_ARGUMENT
  // for a rect outside the image or a wrong size. Pasting the same rect again overwrites it.
  absl::Status Paste(const TileRect& rect, std::span<const float> rgba) ABSL_LOCKS_EXCLUDED(mu_);
  // Same, from the bytes as they travel on the wire, encoded with `precision` (the one place
  // the coordinator decodes tile pixels).
  absl::Status PasteBytes(const TileRect& rect, std::span<const char> bytes,
                          TilePrecision precision = TilePrecision::kFloat32)
      ABSL_LOCKS_EXCLUDED(mu_);

  int64_t pixels_written() const ABSL_LOCKS_EXCLUDED(mu_);
  Image image() const ABSL_LOCKS_EXCLUDED(mu_);  // A copy of the framebuffer as it is now.
  Image TakeImage() ABSL_LOCKS_EXCLUDED(mu_);    // Moves the framebuffer out (the job is done).

 private:
  absl::Status CheckRect(const TileRect& rect) const;  // Reads only the fixed size.
  absl::Status PasteRaw(const TileRect& rect, const char* src, size_t bytes)
      ABSL_LOCKS_EXCLUDED(mu_);

  const int width_;
  const int height_;
  mutable Mutex mu_;
  Image image_ ABSL_GUARDED_BY(mu_);
  int64_t pixels_written_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace tilecast::server
