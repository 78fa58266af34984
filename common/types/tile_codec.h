// How tile pixels travel between workers and the coordinator: linear RGBA, 4 channels per
// pixel, row-major, each channel either a little-endian IEEE-754 float32 (exact) or a
// little-endian IEEE-754 binary16 (half the bytes, relative error <= 2^-11 per channel).
// Plain bytes in and out, so the core stays free of gRPC and Protobuf.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace tilecast {

enum class TilePrecision { kFloat32, kFloat16 };

// Largest finite binary16 value; larger channels are clamped to it (see EncodeTilePixels).
inline constexpr float kMaxFloat16 = 65504.0f;

// Bytes per RGBA pixel on the wire: 16 for float32, 8 for float16.
size_t TileBytesPerPixel(TilePrecision precision);

// "float32" / "float16".
std::string_view TilePrecisionName(TilePrecision precision);

// Inverse of TilePrecisionName; INVALID_ARGUMENT naming `field` and the valid names otherwise.
absl::StatusOr<TilePrecision> ParseTilePrecision(std::string_view name,
                                                 std::string_view field = "tile_precision");

// Encodes `rgba` (4 floats per pixel). kFloat32 copies the bits. kFloat16 rounds to nearest
// even; magnitudes above kMaxFloat16 are clamped to it first, because binary16 would turn them
// into infinity and one Inf pixel poisons every average taken over the image. The result only
// depends on the input bits, so encoded images stay deterministic.
std::string EncodeTilePixels(std::span<const float> rgba, TilePrecision precision);

// Decodes `bytes` encoded with `precision` into `rgba_out`. INVALID_ARGUMENT naming both sizes
// when `bytes` does not hold exactly rgba_out.size() channels.
absl::Status DecodeTilePixels(std::string_view bytes, TilePrecision precision,
                              std::span<float> rgba_out);

}  // namespace tilecast
