// DecodeSrgb and EncodeSrgb8 (image_io.h): built into both the front and the module, which
// reads and writes sRGB files.
#include <array>
#include <cmath>
#include <cstdint>

#include "worker/image/image_io.h"

namespace tilecast {
namespace {

// The 8-bit code of a linear value in (0, 1), in double precision (IEC 61966-2-1).
int ReferenceSrgbCode(double linear) {
  const double encoded =
      linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
  return int(std::lround(encoded * 255.0));
}

// The code is monotonic in the value, so a value's code is the number of the curve's 255
// boundaries at or below it. They are at least 1 / (255 * 12.92) = 3.0e-4 apart (the curve is
// steepest on its linear segment), more than 1 / 4096: a 4096-bucket table of each bucket's
// code at its lower edge leaves at most one boundary to test. Exactly ReferenceSrgbCode, with no
// pow per channel (a pow per channel had been most of the PNG band writer's time, on the
// coordinator's core beside the render threads).
struct SrgbTables {
  static constexpr int kBuckets = 4096;
  // thresholds[k] (k = 1..255): the smallest float whose code is k or more; [256] is never
  // reached (it is above every value below 1).
  std::array<float, 257> thresholds{};
  std::array<uint8_t, kBuckets> bucket_code{};

  SrgbTables() {
    for (int k = 1; k < 256; ++k) {
      // The real boundary, where encoded * 255 is k - 0.5, decoded; then the float steps to the
      // first value that rounds to k.
      const double encoded = (k - 0.5) / 255.0;
      const double boundary =
          encoded <= 0.04045 ? encoded / 12.92 : std::pow((encoded + 0.055) / 1.055, 2.4);
      float candidate = float(boundary);
      while (ReferenceSrgbCode(candidate) >= k) candidate = std::nextafter(candidate, 0.0f);
      while (ReferenceSrgbCode(candidate) < k) candidate = std::nextafter(candidate, 1.0f);
      thresholds[size_t(k)] = candidate;
    }
    thresholds[256] = 2.0f;
    int code = 0;
    for (int bucket = 0; bucket < kBuckets; ++bucket) {
      const float lower_edge = float(bucket) / kBuckets;
      while (code < 255 && thresholds[size_t(code) + 1] <= lower_edge) ++code;
      bucket_code[size_t(bucket)] = uint8_t(code);
    }
  }
};

}  // namespace

float DecodeSrgb(float encoded) {
  return encoded <= 0.04045f ? encoded / 12.92f : std::pow((encoded + 0.055f) / 1.055f, 2.4f);
}

uint8_t EncodeSrgb8(float linear) {
  if (!(linear > 0.0f)) return 0;  // Also maps NaN to black.
  if (linear >= 1.0f) return 255;
  static const SrgbTables tables;
  // linear * 4096 is exact (a power of two), so the bucket is exactly floor(linear * 4096).
  const uint8_t code = tables.bucket_code[size_t(linear * SrgbTables::kBuckets)];
  return uint8_t(code + (linear >= tables.thresholds[size_t(code) + 1] ? 1 : 0));
}

}  // namespace tilecast
