#include "server/web/display_image.h"

#include <Imath/half.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace tilecast::server::web {

DisplaySize DisplaySizeFor(int width, int height, int max_side) {
  const int longer = std::max(width, height);
  if (longer <= max_side) return {std::max(width, 1), std::max(height, 1)};
  const double scale = double(max_side) / double(longer);
  return {std::max(1, int(std::lround(width * scale))),
          std::max(1, int(std::lround(height * scale)))};
}

int SourceIndex(int u, int size, int display) {
  return int((2 * int64_t(u) + 1) * size / (2 * int64_t(display)));
}

namespace {

// The first display index whose source index is at least `x`: the smallest u with
// (2u + 1) * size >= 2 * display * x.
int FirstDisplayIndex(int x, int size, int display) {
  const int64_t numerator = 2 * int64_t(display) * x - size;
  if (numerator <= 0) return 0;
  const int64_t denominator = 2 * int64_t(size);
  return int(std::min<int64_t>(display, (numerator + denominator - 1) / denominator));
}

}  // namespace

TileRect DisplayRectFor(const TileRect& r, int width, int height, DisplaySize display) {
  return {FirstDisplayIndex(r.x0, width, display.width),
          FirstDisplayIndex(r.y0, height, display.height),
          FirstDisplayIndex(r.x1, width, display.width),
          FirstDisplayIndex(r.y1, height, display.height)};
}

uint16_t FloatToHalf(float value) { return Imath::half(value).bits(); }

float HalfToFloat(uint16_t bits) {
  Imath::half h;
  h.setBits(bits);
  return float(h);
}

absl::StatusOr<std::vector<uint16_t>> DecimateTile(const TileRect& rect, std::string_view pixels,
                                                   bool float16, int width, int height,
                                                   DisplaySize display, TileRect* display_rect) {
  const size_t channel_bytes = float16 ? 2 : 4;
  if (rect.empty() || pixels.size() != size_t(rect.pixel_count()) * 4 * channel_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("rgba: ", pixels.size(), " bytes for a ",
                                                   rect.width(), "x", rect.height(), " tile"));
  }
  const TileRect d = DisplayRectFor(rect, width, height, display);
  *display_rect = d;
  std::vector<uint16_t> out;
  if (d.empty()) return out;
  out.resize(size_t(d.pixel_count()) * 4);
  size_t at = 0;
  for (int v = d.y0; v < d.y1; ++v) {
    const int y = SourceIndex(v, height, display.height) - rect.y0;
    for (int u = d.x0; u < d.x1; ++u) {
      const int x = SourceIndex(u, width, display.width) - rect.x0;
      const size_t source = (size_t(y) * size_t(rect.width()) + size_t(x)) * 4;
      for (int c = 0; c < 4; ++c) {
        if (float16) {
          std::memcpy(&out[at++], pixels.data() + (source + c) * 2, 2);
        } else {
          float f;
          std::memcpy(&f, pixels.data() + (source + c) * 4, 4);
          out[at++] = FloatToHalf(f);
        }
      }
    }
  }
  return out;
}

std::vector<uint16_t> DecimateImage(const Image& image, DisplaySize display) {
  std::vector<uint16_t> out(size_t(display.pixel_count()) * 4);
  size_t at = 0;
  for (int v = 0; v < display.height; ++v) {
    const int y = SourceIndex(v, image.height, display.height);
    for (int u = 0; u < display.width; ++u) {
      const float* p = image.pixel(SourceIndex(u, image.width, display.width), y);
      for (int c = 0; c < 4; ++c) out[at++] = FloatToHalf(p[c]);
    }
  }
  return out;
}

}  // namespace tilecast::server::web
