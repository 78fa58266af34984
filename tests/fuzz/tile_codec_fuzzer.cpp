// Fuzzes the tile pixel codec (common/types/tile_codec.h). The first byte picks the precision
// and a channel count offset; the rest is treated both as encoded bytes (decoding any bytes of
// the right size succeeds, a wrong size is an error, and re-encoding what float16 decoded gives
// the same bytes) and as float32 pixels to encode (the round trip is exact for float32 and
// within the documented 2^-11 relative error, after clamping to 65504, for float16).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "common/types/tile_codec.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

using tilecast::TilePrecision;

void CheckDecodeAnyBytes(std::string_view bytes, TilePrecision precision, size_t size_offset) {
  const size_t bytes_per_channel = tilecast::TileBytesPerPixel(precision) / 4;
  const size_t channels = bytes.size() / bytes_per_channel;
  std::vector<float> rgba(channels);
  const absl::Status exact =
      tilecast::DecodeTilePixels(bytes.substr(0, channels * bytes_per_channel), precision, rgba);
  TILECAST_FUZZ_CHECK(exact.ok(), "decoding %zu channels failed: %s", channels,
                      std::string(exact.message()).c_str());
  if (precision == TilePrecision::kFloat16) {
    for (size_t i = 0; i < channels; ++i) {
      if (std::isnan(rgba[i])) continue;  // NaN payloads need not survive.
      const std::string again = tilecast::EncodeTilePixels(std::span(&rgba[i], 1), precision);
      // Infinity decodes fine but re-encodes clamped to 65504, by design.
      if (std::isinf(rgba[i])) continue;
      TILECAST_FUZZ_CHECK(again == bytes.substr(i * 2, 2),
                          "float16 channel %zu (%g) re-encodes "
                          "differently",
                          i, double(rgba[i]));
    }
  }
  // A size that does not match the channel count is rejected, never read past.
  std::vector<float> wrong(channels + 1 + size_offset);
  TILECAST_FUZZ_CHECK(!tilecast::DecodeTilePixels(bytes, precision, wrong).ok(),
                      "decoded %zu bytes into %zu channels", bytes.size(), wrong.size());
}

void CheckRoundTrip(std::string_view bytes, TilePrecision precision) {
  std::vector<float> rgba(bytes.size() / sizeof(float));
  if (!rgba.empty()) std::memcpy(rgba.data(), bytes.data(), rgba.size() * sizeof(float));
  const std::string encoded = tilecast::EncodeTilePixels(rgba, precision);
  TILECAST_FUZZ_CHECK(encoded.size() == rgba.size() * tilecast::TileBytesPerPixel(precision) / 4,
                      "encoded %zu channels into %zu bytes", rgba.size(), encoded.size());
  std::vector<float> decoded(rgba.size());
  TILECAST_FUZZ_CHECK(tilecast::DecodeTilePixels(encoded, precision, decoded).ok(),
                      "cannot decode what was encoded");
  for (size_t i = 0; i < rgba.size(); ++i) {
    const float in = rgba[i], out = decoded[i];
    if (precision == TilePrecision::kFloat32) {
      TILECAST_FUZZ_CHECK(std::memcmp(&in, &out, sizeof(float)) == 0,
                          "float32 channel %zu "
                          "changed bits",
                          i);
      continue;
    }
    if (std::isnan(in)) {
      TILECAST_FUZZ_CHECK(std::isnan(out), "NaN channel %zu decoded as %g", i, double(out));
      continue;
    }
    const float clamped = std::clamp(in, -tilecast::kMaxFloat16, tilecast::kMaxFloat16);
    // Half an ulp of binary16: 2^-11 relative for normals, 2^-25 absolute for subnormals.
    const double bound =
        std::max(std::abs(double(clamped)) * std::ldexp(1.0, -11), std::ldexp(1.0, -25));
    TILECAST_FUZZ_CHECK(std::abs(double(out) - double(clamped)) <= bound,
                        "float16 channel %zu: %.9g became %.9g", i, double(in), double(out));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const TilePrecision precision =
      (data[0] & 1) != 0 ? TilePrecision::kFloat16 : TilePrecision::kFloat32;
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  CheckDecodeAnyBytes(bytes, precision, data[0] >> 1);
  CheckRoundTrip(bytes, precision);
  return 0;
}
