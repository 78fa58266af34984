#include "server/frame_assembler.h"

#include <bit>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace tilecast::server {

static_assert(std::endian::native == std::endian::little,
              "tile pixels travel as little-endian float32; add a byte swap for this target");

FrameAssembler::FrameAssembler(int width, int height) : image_(width, height) {}

absl::Status FrameAssembler::Paste(const TileRect& rect, std::span<const float> rgba) {
  return PasteRaw(rect, reinterpret_cast<const char*>(rgba.data()), rgba.size() * sizeof(float));
}

absl::Status FrameAssembler::PasteBytes(const TileRect& rect, std::span<const char> bytes) {
  return PasteRaw(rect, bytes.data(), bytes.size());
}

// `src` may be unaligned (a protobuf bytes field), so rows are copied with memcpy.
absl::Status FrameAssembler::PasteRaw(const TileRect& rect, const char* src, size_t bytes) {
  if (rect.empty() || rect.x0 < 0 || rect.y0 < 0 || rect.x1 > image_.width ||
      rect.y1 > image_.height) {
    return absl::InvalidArgumentError(absl::StrCat("rect: [", rect.x0, ",", rect.x1, ") x [",
                                                   rect.y0, ",", rect.y1, ") is outside the ",
                                                   image_.width, "x", image_.height, " image"));
  }
  const size_t expected = size_t(rect.pixel_count()) * 4 * sizeof(float);
  if (bytes != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("rgba: ", bytes, " bytes, expected ", expected, " for the rect"));
  }
  const size_t row_bytes = size_t(rect.width()) * 4 * sizeof(float);
  for (int y = rect.y0; y < rect.y1; ++y) {
    std::memcpy(image_.pixel(rect.x0, y), src + size_t(y - rect.y0) * row_bytes, row_bytes);
  }
  pixels_written_ += rect.pixel_count();
  return absl::OkStatus();
}

}  // namespace tilecast::server
