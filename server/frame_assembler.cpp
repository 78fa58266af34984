#include "server/frame_assembler.h"

#include <bit>
#include <cstring>
#include <string_view>
#include <vector>

#include "absl/strings/str_cat.h"

namespace tilecast::server {

static_assert(std::endian::native == std::endian::little,
              "tile pixels travel little-endian; add a byte swap for this target");

FrameAssembler::FrameAssembler(int width, int height)
    : width_(width), height_(height), image_(width, height) {}

int64_t FrameAssembler::pixels_written() const {
  MutexLock lock(&mu_);
  return pixels_written_;
}

Image FrameAssembler::image() const {
  MutexLock lock(&mu_);
  return image_;
}

Image FrameAssembler::TakeImage() {
  MutexLock lock(&mu_);
  return std::move(image_);
}

absl::Status FrameAssembler::Paste(const TileRect& rect, std::span<const float> rgba) {
  return PasteRaw(rect, reinterpret_cast<const char*>(rgba.data()), rgba.size() * sizeof(float));
}

absl::Status FrameAssembler::PasteBytes(const TileRect& rect, std::span<const char> bytes,
                                        TilePrecision precision) {
  if (precision == TilePrecision::kFloat32) return PasteRaw(rect, bytes.data(), bytes.size());
  // Float16 is widened into a scratch tile first, so the framebuffer stays float32.
  if (absl::Status s = CheckRect(rect); !s.ok()) return s;
  std::vector<float> decoded(size_t(rect.pixel_count()) * 4);
  if (absl::Status s =
          DecodeTilePixels(std::string_view(bytes.data(), bytes.size()), precision, decoded);
      !s.ok()) {
    return s;
  }
  return Paste(rect, decoded);
}

absl::Status FrameAssembler::CheckRect(const TileRect& rect) const {
  if (rect.empty() || rect.x0 < 0 || rect.y0 < 0 || rect.x1 > width_ || rect.y1 > height_) {
    return absl::InvalidArgumentError(absl::StrCat("rect: [", rect.x0, ",", rect.x1, ") x [",
                                                   rect.y0, ",", rect.y1, ") is outside the ",
                                                   width_, "x", height_, " image"));
  }
  return absl::OkStatus();
}

// `src` may be unaligned (a protobuf bytes field), so rows are copied with memcpy.
absl::Status FrameAssembler::PasteRaw(const TileRect& rect, const char* src, size_t bytes) {
  if (absl::Status s = CheckRect(rect); !s.ok()) return s;
  const size_t expected = size_t(rect.pixel_count()) * 4 * sizeof(float);
  if (bytes != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("rgba: ", bytes, " bytes, expected ", expected, " for the rect"));
  }
  const size_t row_bytes = size_t(rect.width()) * 4 * sizeof(float);
  MutexLock lock(&mu_);
  if (image_.rgba.empty()) {  // TakeImage ran: the job is finished and nothing may change it.
    return absl::FailedPreconditionError("the image was already taken");
  }
  for (int y = rect.y0; y < rect.y1; ++y) {
    std::memcpy(image_.pixel(rect.x0, y), src + size_t(y - rect.y0) * row_bytes, row_bytes);
  }
  pixels_written_ += rect.pixel_count();
  return absl::OkStatus();
}

}  // namespace tilecast::server
