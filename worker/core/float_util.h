// Floating-point helpers for conservative error bounds (pbrt-v4 §6.8 conventions).
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>
#include <glm/glm.hpp>
#include <limits>

namespace tilecast {

// Bound on the relative rounding error of n chained float operations: n*u / (1 - n*u),
// u = 2^-24 (half machine epsilon).
constexpr float Gamma(int n) {
  constexpr float kUnitRoundoff = std::numeric_limits<float>::epsilon() * 0.5f;
  return (float(n) * kUnitRoundoff) / (1.0f - float(n) * kUnitRoundoff);
}

// std::nextafter(v, +-infinity), on the bits (pbrt-v4's NextFloatUp): inline, where libm's is a
// call per component of every ray origin leaving a mesh. Integer comparisons only, so a render
// thread's denormals-are-zero mode cannot change it (tests/core/float_util_test.cpp compares
// both on every float).
inline float NextFloatUp(float v) {
  uint32_t bits = std::bit_cast<uint32_t>(v);
  if ((bits & 0x7fffffffu) >= 0x7f800000u && bits != 0xff800000u) return v;  // NaN, +inf.
  if (bits == 0x80000000u) bits = 0;  // -0 goes up as +0 does.
  bits = (bits >> 31) != 0 ? bits - 1 : bits + 1;
  return std::bit_cast<float>(bits);
}
inline float NextFloatDown(float v) { return -NextFloatUp(-v); }

inline bool AllFinite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Moves a surface point p (with per-component absolute error p_error) off the surface along the
// geometric normal n, to the side that direction w leaves towards, far enough that a ray from the
// result cannot hit the same surface again (pbrt-v4 OffsetRayOrigin). Rays spawned from it use
// tnear = 0. Scale-correct: the offset is proportional to the error bound, never a fixed epsilon.
inline glm::vec3 OffsetRayOrigin(const glm::vec3& p, const glm::vec3& p_error, const glm::vec3& n,
                                 const glm::vec3& w) {
  const float distance = glm::dot(glm::abs(n), p_error);
  glm::vec3 offset = distance * n;
  if (glm::dot(w, n) < 0.0f) offset = -offset;
  glm::vec3 origin = p + offset;
  // Round away from p, so that rounding in the addition above cannot move it back.
  for (int i = 0; i < 3; ++i) {
    if (offset[i] > 0.0f) {
      origin[i] = NextFloatUp(origin[i]);
    } else if (offset[i] < 0.0f) {
      origin[i] = NextFloatDown(origin[i]);
    }
  }
  return origin;
}

}  // namespace tilecast
