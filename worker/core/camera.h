// Pinhole camera in render space: the eye sits at the origin (the world is rebased around it).
#pragma once

#include <xmmintrin.h>

#include <cmath>
#include <glm/glm.hpp>
#include <limits>

#include "worker/core/embree_accelerator.h"
#include "worker/core/scene_desc.h"

namespace tilecast {

class Camera {
 public:
  Camera() = default;
  // `desc` must be valid (eye != look_at, up not parallel to the view, 0 < vfov < 180).
  Camera(const CameraDesc& desc, int width, int height);

  // The ray through image position (px, py) in pixel units: (0, 0) is the top-left corner of
  // the image, (width, height) the bottom-right; pixel (x, y) has its centre at (x+0.5, y+0.5).
  // The direction is normalised; the origin is the eye (render-space origin).
  Ray ConstructRayThroughPixel(float px, float py) const {  // Inline: once per camera sample.
    Ray ray;
    ray.origin = glm::vec3(0.0f);
    ray.dir = glm::normalize(top_left_ + px * right_ + py * down_);
    return ray;
  }
  // The rays through (px[i], py[i]) for the lanes of a packet: each lane bit for bit the ray
  // ConstructRayThroughPixel gives (the same operations in the same order; lanes side by side
  // so the compiler can do them in SIMD: square roots and divisions are most of the work).
  void ConstructRaysThroughPixels(const float (&px)[RayPacket::kSize],
                                  const float (&py)[RayPacket::kSize], RayPacket* rays) const {
    constexpr int n = RayPacket::kSize;
    float x[n], y[n], z[n], scale[n];
    for (int i = 0; i < n; ++i) {
      x[i] = top_left_.x + px[i] * right_.x + py[i] * down_.x;
      y[i] = top_left_.y + px[i] * right_.y + py[i] * down_.y;
      z[i] = top_left_.z + px[i] * right_.z + py[i] * down_.z;
    }
    // glm::normalize: v * (1 / sqrt(dot(v, v))), the dot summed x, y, then z.
    for (int i = 0; i < n; ++i)
      scale[i] = 1.0f / std::sqrt(x[i] * x[i] + y[i] * y[i] + z[i] * z[i]);
    for (int i = 0; i < n; ++i) {
      rays->dir_x[i] = x[i] * scale[i];
      rays->dir_y[i] = y[i] * scale[i];
      rays->dir_z[i] = z[i] * scale[i];
    }
    // Stored as vectors: as a loop, GCC makes the zeros a `rep stos`, whose start-up costs more
    // than the stores.
    static_assert(n % 4 == 0);
    const __m128 zero = _mm_setzero_ps();
    const __m128 infinity = _mm_set1_ps(std::numeric_limits<float>::infinity());
    for (int i = 0; i < n; i += 4) {
      _mm_storeu_ps(rays->org_x + i, zero);
      _mm_storeu_ps(rays->org_y + i, zero);
      _mm_storeu_ps(rays->org_z + i, zero);
      _mm_storeu_ps(rays->t_near + i, zero);
      _mm_storeu_ps(rays->t_far + i, infinity);
    }
  }

 private:
  glm::vec3 right_{1, 0, 0};      // Image-plane step per pixel to the right.
  glm::vec3 down_{0, -1, 0};      // Image-plane step per pixel downwards.
  glm::vec3 top_left_{0, 0, -1};  // Direction to the image's top-left corner.
};

}  // namespace tilecast
