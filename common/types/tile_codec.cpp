#include "common/types/tile_codec.h"

#include <Imath/half.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace tilecast {

static_assert(std::endian::native == std::endian::little,
              "tile pixels travel little-endian; add a byte swap for this target");

namespace {

constexpr size_t kBytesPerChannel[] = {sizeof(float), sizeof(uint16_t)};

size_t BytesPerChannel(TilePrecision precision) { return kBytesPerChannel[int(precision)]; }

}  // namespace

size_t TileBytesPerPixel(TilePrecision precision) { return 4 * BytesPerChannel(precision); }

std::string_view TilePrecisionName(TilePrecision precision) {
  return precision == TilePrecision::kFloat16 ? "float16" : "float32";
}

absl::StatusOr<TilePrecision> ParseTilePrecision(std::string_view name, std::string_view field) {
  if (name == "float32") return TilePrecision::kFloat32;
  if (name == "float16") return TilePrecision::kFloat16;
  return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": unknown tile precision \"",
                                                 std::string(name), "\" (float32 or float16)"));
}

std::string EncodeTilePixels(std::span<const float> rgba, TilePrecision precision) {
  std::string bytes(rgba.size() * BytesPerChannel(precision), '\0');
  if (precision == TilePrecision::kFloat32) {
    // An empty span may have a null data(); memcpy from null is undefined even for 0 bytes.
    if (!bytes.empty()) std::memcpy(bytes.data(), rgba.data(), bytes.size());
    return bytes;
  }
  char* out = bytes.data();
  for (float v : rgba) {
    const Imath::half h(std::clamp(v, -kMaxFloat16, kMaxFloat16));
    const uint16_t bits = h.bits();
    std::memcpy(out, &bits, sizeof(bits));
    out += sizeof(bits);
  }
  return bytes;
}

absl::Status DecodeTilePixels(std::string_view bytes, TilePrecision precision,
                              std::span<float> rgba_out) {
  const size_t expected = rgba_out.size() * BytesPerChannel(precision);
  if (bytes.size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("rgba: ", bytes.size(), " bytes, expected ", expected, " (", rgba_out.size(),
                     " ", std::string(TilePrecisionName(precision)), " channels)"));
  }
  // `bytes` may be unaligned (a protobuf bytes field), hence memcpy.
  if (precision == TilePrecision::kFloat32) {
    // Both may be empty with null data(), which memcpy must not get (found by tests/fuzz).
    if (!bytes.empty()) std::memcpy(rgba_out.data(), bytes.data(), bytes.size());
    return absl::OkStatus();
  }
  const char* in = bytes.data();
  for (float& v : rgba_out) {
    uint16_t bits;
    std::memcpy(&bits, in, sizeof(bits));
    in += sizeof(bits);
    Imath::half h;
    h.setBits(bits);
    v = float(h);
  }
  return absl::OkStatus();
}

}  // namespace tilecast
