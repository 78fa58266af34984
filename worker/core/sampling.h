// Counter-based random numbers: every value is a pure function of (seed, pixel, sample index,
// dimension), so a pixel gets the same samples whichever tile, thread or worker renders it.
#pragma once

#include <cstdint>

namespace tilecast {

// A 32-bit integer hash with good avalanche (the "lowbias32" finaliser by Chris Wellons).
inline uint32_t HashUint32(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}

// Random stream for one camera sample of one pixel. Dimensions are consumed in a fixed order by
// the ray caster, so the sequence is reproducible.
class SampleStream {
 public:
  SampleStream(uint32_t seed, uint32_t x, uint32_t y, uint32_t sample_index)
      : seed_(seed), x_(x), y_(y), sample_index_(sample_index) {}

  // Uniform in [0, 1), with 24 random bits so the value is exact in float and never 1.
  float Next() {
    if (!started_) {  // Hash lazily: most camera samples (no area lights) never draw a number.
      state_ = HashUint32(seed_ ^ HashUint32(x_ ^ HashUint32(y_ ^ HashUint32(sample_index_))));
      started_ = true;
    }
    state_ = HashUint32(state_ + 0x9e3779b9u);
    return float(state_ >> 8) * 0x1p-24f;
  }

 private:
  uint32_t seed_, x_, y_, sample_index_;
  uint32_t state_ = 0;
  bool started_ = false;
};

// Stratified 2D grid of size cols x rows covering count samples (cols * rows >= count).
struct Strata {
  int cols = 1;
  int rows = 1;
};
inline Strata StrataFor(int count) {
  int cols = 1;
  while (cols * cols < count) ++cols;
  const int rows = (count + cols - 1) / cols;
  return {cols, rows};
}

}  // namespace tilecast

namespace tilecast {

// Kensler's hash-based permutation of [0, length) (Pixar Technical Memo 13-01, "Correlated
// Multi-Jittered Sampling"): a bijection chosen by `pattern`, no tables.
inline uint32_t Permute(uint32_t i, uint32_t length, uint32_t pattern) {
  uint32_t w = length - 1;
  w |= w >> 1;
  w |= w >> 2;
  w |= w >> 4;
  w |= w >> 8;
  w |= w >> 16;
  do {  // Cycle-walk until the value falls inside [0, length).
    i ^= pattern;
    i *= 0xe170893du;
    i ^= pattern >> 16;
    i ^= (i & w) >> 4;
    i ^= pattern >> 8;
    i *= 0x0929eb3fu;
    i ^= pattern >> 23;
    i ^= (i & w) >> 1;
    i *= 1 | pattern >> 27;
    i *= 0x6935fa69u;
    i ^= (i & w) >> 11;
    i *= 0x74dcb303u;
    i ^= (i & w) >> 2;
    i *= 0x9e501cc3u;
    i ^= (i & w) >> 2;
    i *= 0xc860a3dfu;
    i &= w;
    i ^= i >> 5;
  } while (i >= length);
  return (i + pattern) % length;
}

// Kensler's hashed float in [0, 1).
inline float RandomFloat(uint32_t i, uint32_t pattern) {
  i ^= pattern;
  i ^= i >> 17;
  i ^= i >> 10;
  i *= 0xb36534e5u;
  i ^= i >> 12;
  i ^= i >> 21;
  i *= 0x93fc4795u;
  i ^= 0xdf6e307fu;
  i ^= i >> 17;
  i *= 1 | pattern >> 18;
  return float(i >> 8) * 0x1p-24f;
}

// Sample `s` of `count` correlated multi-jittered samples in the unit square: stratified in 2D
// and in each dimension, for any count (not only squares).
inline void CorrelatedMultiJitter(uint32_t s, uint32_t count, uint32_t pattern, float* x,
                                  float* y) {
  const Strata strata = StrataFor(int(count));
  const uint32_t m = uint32_t(strata.cols);
  const uint32_t n = uint32_t(strata.rows);
  s = Permute(s, count, pattern * 0x51633e2du);
  const uint32_t sx = Permute(s % m, m, pattern * 0x68bc21ebu);
  const uint32_t sy = Permute(s / m, n, pattern * 0x02e5be93u);
  const float jx = RandomFloat(s, pattern * 0x967a889bu);
  const float jy = RandomFloat(s, pattern * 0x368cc8b7u);
  *x = (float(s % m) + (float(sy) + jx) / float(n)) / float(m);
  *y = (float(s / m) + (float(sx) + jy) / float(m)) / float(n);
}

}  // namespace tilecast
