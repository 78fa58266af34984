// The float helpers that error bounds and ray offsets rest on.
#include "worker/core/float_util.h"

#include <gtest/gtest.h>
#include <pmmintrin.h>
#include <xmmintrin.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace tilecast {
namespace {

// NextFloatUp and NextFloatDown are std::nextafter towards +-infinity, bit for bit, on every
// kind of float: zeros of both signs, subnormals, normals, the largest finite values and the
// infinities, and one float in 4,099 of all 2^32 patterns besides. With denormals flushed and
// treated as zero, as the render threads run (render_tile.cpp), which must not change them.
TEST(FloatUtilTest, NextFloatIsNextafterOnEveryKindOfFloat) {
  const unsigned saved_csr = _mm_getcsr();
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
  std::vector<uint32_t> patterns = {0x00000000u, 0x80000000u, 0x00000001u, 0x80000001u, 0x007fffffu,
                                    0x807fffffu, 0x00800000u, 0x80800000u, 0x3f800000u, 0xbf800000u,
                                    0x7f7fffffu, 0xff7fffffu, 0x7f800000u, 0xff800000u};
  for (uint64_t bits = 0; bits <= 0xffffffffu; bits += 4099) patterns.push_back(uint32_t(bits));
  const float inf = std::numeric_limits<float>::infinity();
  int checked = 0;
  for (const uint32_t bits : patterns) {
    const float v = std::bit_cast<float>(bits);
    if (std::isnan(v)) {
      EXPECT_TRUE(std::isnan(NextFloatUp(v)) && std::isnan(NextFloatDown(v))) << std::hex << bits;
      continue;
    }
    ASSERT_EQ(std::bit_cast<uint32_t>(NextFloatUp(v)),
              std::bit_cast<uint32_t>(std::nextafter(v, inf)))
        << std::hex << bits;
    ASSERT_EQ(std::bit_cast<uint32_t>(NextFloatDown(v)),
              std::bit_cast<uint32_t>(std::nextafter(v, -inf)))
        << std::hex << bits;
    ++checked;
  }
  _mm_setcsr(saved_csr);
  EXPECT_GT(checked, 1000000);
}

}  // namespace
}  // namespace tilecast
